//! jointgen: build-time symbolic control synthesis for robots with elastic joints.

pub mod design;
pub mod diagnostic;
pub mod dynamics;
pub mod error;
pub mod robot;
pub mod sym;

pub use diagnostic::{Diagnostic, Diagnostics};
pub use error::{Error, Result};
