//! The closed loop: q^(5) = v under control (6), the scenario files, and the
//! comparison of Section 5.

mod comparison;
mod el_coupled;
mod estimator;
mod exact_linearization;
mod feedforward;
mod real_loop;
mod scenarios;
