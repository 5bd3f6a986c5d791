//! Linear design of Sections 4 and 5 of the paper with faer.

pub mod dense;
pub mod place;
pub mod poles;
pub mod spectral;
pub mod zoh;
pub mod care;
pub mod checks;
pub mod regulator;
