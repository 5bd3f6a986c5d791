//! Graph + design constants -> source: one Rust module per robot, the index
//! module of a generated tree, the module docs, and the C99 backend (`c`). Pure: returns text, does
//! no IO.

pub mod c;
pub(crate) mod code;
mod index;
mod module;
pub mod names;
pub mod precision;

pub use c::{CModule, Float, c_module};
pub use index::{ALLOWED_LINTS, DENIED_LINTS, index, module_attributes, single_index};
pub use module::{
    AxisConstants, AxisLaw, F32Measurement, Module, Ops, Prepared, module, type_name,
};
