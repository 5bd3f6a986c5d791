//! Robot descriptions in, validated model out: the TOML format of DESIGN.md
//! §4, URDF import, fixed-joint merging and validation.

pub mod model;

pub use model::*;
