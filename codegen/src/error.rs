//! The one error type of the `jointgen` crate.

use std::path::PathBuf;

use crate::diagnostic::{Diagnostic, Diagnostics};

/// Everything that can go wrong between a description and a generated module.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// The description is invalid: bad syntax, a bad value, a physically
    /// impossible model, or settings the design cannot realise (exit 1).
    #[error("{0}")]
    Invalid(Diagnostics),
    /// A design condition of the paper fails fatally for this robot (exit 1).
    #[error("{0}")]
    Design(Diagnostics),
    /// The command line asks for something that cannot be done (exit 2),
    /// e.g. `generate --lang c` without an output folder.
    #[error("{0}")]
    Usage(String),
    /// The generator produced something it must not emit (a bug or an
    /// extreme description: e.g. a non-finite constant).
    #[error("internal generator error: {0}")]
    Internal(String),
}

impl Error {
    /// An invalid-description error with one diagnostic.
    pub fn invalid(d: Diagnostic) -> Self {
        Error::Invalid(d.into())
    }

    /// The diagnostics carried, if any.
    pub fn diagnostics(&self) -> &[Diagnostic] {
        match self {
            Error::Invalid(d) | Error::Design(d) => &d.0,
            _ => &[],
        }
    }
}

/// Result with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
