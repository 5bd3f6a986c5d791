//! The status of a generated function that can fail.

use core::fmt;

/// Why a generated function returned no result. Every fallible generated
/// function returns `Result<_, Error>`: a caller must handle it, and no NaN
/// ever leaves a function silently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// An input was NaN or infinite.
    NonFiniteInput,
    /// M(q) is singular or nearly so at this configuration: the LDL^T pivot
    /// of this joint (index in joint order) fell below the relative
    /// tolerance documented in the module.
    SingularMassMatrix {
        /// The joint whose pivot failed.
        joint: usize,
    },
    /// The inputs were finite but a result overflowed (e.g. huge velocities).
    NonFiniteResult,
    /// The requested controller variant is not offered for every axis of
    /// this robot (the design's checks ruled it out).
    NotOffered,
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFiniteInput => write!(f, "an input is NaN or infinite"),
            Error::SingularMassMatrix { joint } => {
                write!(
                    f,
                    "the mass matrix is singular at this configuration (pivot of joint {joint})"
                )
            }
            Error::NonFiniteResult => write!(f, "a result is not finite (inputs too large)"),
            Error::NotOffered => write!(f, "this controller variant is not offered for every axis"),
        }
    }
}

impl core::error::Error for Error {}
