//! The checked-in generated tree: fresh, right, allocation-free, and its f32
//! forms close to it.

mod allocation;
mod feedforward;
mod fresh;
mod lookahead;
mod reference;
mod single;
