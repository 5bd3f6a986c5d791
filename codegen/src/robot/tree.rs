//! The kinematic tree as a description states it, before validation and
//! reduction: every link and joint (fixed ones included) with the place each
//! value was written, whether it came from inline TOML or from a URDF.
//!
//! Not the model handed to later stages (that is [`super::model`]): names are
//! still strings, fixed joints are still there and nothing is checked yet.

use std::path::{Path, PathBuf};

use super::model::{Friction, Inertia, Limits, Placement, Vec3};
use crate::diagnostic::Diagnostic;

/// A place in a file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Loc {
    /// The file.
    pub file: PathBuf,
    /// 1-based line and column, when known.
    pub position: Option<(u32, u32)>,
}

impl Loc {
    /// A place without a position.
    pub fn file(file: &Path) -> Loc {
        Loc {
            file: file.to_path_buf(),
            position: None,
        }
    }

    /// A diagnostic at this place.
    pub fn diag(&self, field: impl Into<String>, message: impl Into<String>) -> Diagnostic {
        Diagnostic {
            file: self.file.clone(),
            position: self.position,
            field: field.into(),
            message: message.into(),
        }
    }

    /// `line:column`, or an empty string.
    pub fn short(&self) -> String {
        match self.position {
            Some((l, c)) => format!("{l}:{c}"),
            None => String::new(),
        }
    }
}

/// A value with the place it was written.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct At<T> {
    pub value: T,
    pub at: Loc,
}

/// Joint types as written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum KindSpec {
    Revolute,
    /// URDF `continuous`: revolute without limits.
    Continuous,
    Prismatic,
    Fixed,
}

impl KindSpec {
    pub fn is_fixed(self) -> bool {
        self == KindSpec::Fixed
    }
}

/// A URDF `<mimic>`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Mimic {
    pub leader: String,
    pub multiplier: f64,
    pub offset: f64,
    pub at: Loc,
}

/// One link as written.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LinkSpec {
    pub name: String,
    /// Where the link is defined.
    pub at: Loc,
    /// Field prefix for messages, e.g. "link `upper`".
    pub field: String,
    /// Mass properties in the link frame (URDF inertial rotation applied).
    pub inertia: Inertia,
    /// Where the mass was written (for the mass check).
    pub mass_at: Loc,
    /// Where the inertia tensor was written (for the physical checks).
    pub tensor_at: Loc,
    /// The tensor as written, before an inertial `rpy` rotates it (messages
    /// name its entries).
    pub tensor_as_written: [[f64; 3]; 3],
    /// A value of this link could not be read: skip the physical checks.
    pub poisoned: bool,
}

/// One joint as written.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct JointSpec {
    pub name: String,
    pub at: Loc,
    /// Field prefix for messages, e.g. "joint `elbow`".
    pub field: String,
    pub kind: KindSpec,
    pub parent: At<String>,
    pub child: At<String>,
    /// Joint frame at q = 0 in the parent link frame.
    pub origin: Placement,
    /// Axis as written (normalised after validation).
    pub axis: At<Vec3>,
    pub limits: Option<At<Limits>>,
    /// URDF `<dynamics damping friction>`, defaults 0.
    pub friction: Friction,
    pub friction_at: Option<Loc>,
    pub mimic: Option<Mimic>,
    /// A value of this joint could not be read: skip the physical checks.
    pub poisoned: bool,
}

/// A description's links and joints.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Tree {
    pub links: Vec<LinkSpec>,
    pub joints: Vec<JointSpec>,
    /// Whether the root is the implicit `base` of an inline description.
    pub implicit_base: bool,
}
