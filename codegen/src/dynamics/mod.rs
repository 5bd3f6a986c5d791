//! Rigid-body and elastic-joint dynamics on the expression graph, and the
//! exact-linearization terms of Section 3 of the paper.
//!
//! Input: a validated [`Robot`](crate::robot::Robot). Output: expression
//! graphs (M(q), h(q, q'), the time derivatives a4, a5, a6, control (6) and
//! (8)) and the numbers the design stage needs at the workspace samples
//! ([`WorkspaceFacts`]). Nothing here does IO or knows about Rust source.
//!
//! Everything is built by recursive algorithms on the graph (CRBA for M,
//! Taylor-mode Newton-Euler jets for h and its time derivatives), never from
//! closed forms expanded by hand.

pub(crate) mod crba;
pub(crate) mod elin;
pub(crate) mod feedforward;
pub(crate) mod jets;
pub(crate) mod ldl;
pub(crate) mod plant;
pub(crate) mod spatial;
pub(crate) mod tree;
pub(crate) mod workspace;

pub use elin::ExactLinearization;
pub use feedforward::Feedforward;
pub use jets::CoulombModel;
pub use plant::{JOINT_PARAMS, Plant};
pub use workspace::{
    PIVOT_TOLERANCE, SAMPLE_COUNT, facts as workspace_facts, samples as workspace_samples,
};
/// Numbers the design stage needs from the dynamics, evaluated at the
/// workspace samples of DESIGN.md §3.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkspaceFacts {
    /// The samples: joint positions in joint order, one `Vec` of n per sample.
    pub samples: Vec<Vec<f64>>,
    /// M(q) at each sample, row-major n x n (`m[i][j]`).
    pub mass_matrices: Vec<Vec<Vec<f64>>>,
    /// dh/dq at q' = 0 (the gravity stiffness) at each sample, row-major n x n.
    pub gravity_stiffness: Vec<Vec<Vec<f64>>>,
    /// dh/dq' at q' = 0 (viscous friction; Coriolis terms vanish at rest),
    /// row-major n x n.
    pub velocity_damping: Vec<Vec<Vec<f64>>>,
    /// Mean of M_ii(q) over the samples, per joint.
    pub m0_workspace: Vec<f64>,
}

#[cfg(test)]
pub(crate) mod tests;
