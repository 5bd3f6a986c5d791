//! Linear design of Sections 4 and 5 of the paper with faer.

pub mod axis;
pub mod care;
pub mod checks;
pub mod dense;
pub mod place;
pub mod poles;
pub mod regulator;
pub mod spectral;
pub mod zoh;
