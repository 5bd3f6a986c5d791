//! The linear design: reference data, the checks, the coupled check, `tune`.

mod checks;
mod coupled;
mod delay;
mod discrete;
mod estimator;
mod json;
mod noise;
mod reference;
mod regulator;
mod robust;
mod sampled;
mod tune;
