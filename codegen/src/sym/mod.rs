//! The expression graph: a hash-consed DAG of scalar operations in the style
//! of egg (`Id(u32)` indices, a flat node vector whose children precede their
//! parents, hash-consing in one place, folding on insertion), with forward-mode
//! derivatives that keep sharing, an evaluator, operation counts and
//! s-expression printing/parsing for tests.
//!
//! It is deliberately not a computer-algebra system: no expansion, no
//! factoring, no rewriting to a fixed point. The dynamics are built so that
//! what folding on insertion finds is what matters (structural zeros of the
//! joint transforms, constant products, negations absorbed into sums).

mod count;
mod deriv;
mod eval;
mod graph;
mod reassociate;
mod sexpr;

pub use count::OpCount;
pub use eval::Tape;
pub use graph::{Const, Graph, Id, Node};
pub use sexpr::ParseError;

#[cfg(test)]
mod tests;
