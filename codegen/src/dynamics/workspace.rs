//! Workspace samples (DESIGN.md §3) and the numbers the design stage needs
//! at them.
//!
//! The samples are the first 256 points (indices 1..=256; index 0 is the
//! corner of the box) of the Halton sequence in n dimensions with the first n
//! primes as bases, mapped affinely onto the joint-limit box. Deterministic,
//! low-discrepancy, and cheap; the cost of everything done per sample is
//! linear in the number of samples.

use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::error::{Error, Result};
use crate::robot::Robot;
use crate::sym::{Graph, Id, Tape};

use super::WorkspaceFacts;
use super::crba::mass_matrix;
use super::jets::{CoulombModel, JetRnea};
use super::tree::{CanonicalTree, SymTree};

/// Number of workspace samples.
pub const SAMPLE_COUNT: usize = 256;

/// Relative pivot below which M(q) counts as singular: d_j <= 1e-9 M_jj.
pub const PIVOT_TOLERANCE: f64 = 1e-9;

/// The first `n` primes (the Halton bases; also used by `jointgen tune`).
pub(crate) fn primes(n: usize) -> Vec<u64> {
    let mut p: Vec<u64> = Vec::new();
    let mut c = 2u64;
    while p.len() < n {
        if p.iter().all(|&q| !c.is_multiple_of(q)) {
            p.push(c);
        }
        c += 1;
    }
    p
}

/// The radical inverse of `index` in `base` (the Halton sequence).
pub(crate) fn radical_inverse(mut index: u64, base: u64) -> f64 {
    let inv = 1.0 / base as f64;
    let mut f = inv;
    let mut r = 0.0;
    while index > 0 {
        r += f * (index % base) as f64;
        index /= base;
        f *= inv;
    }
    r
}

/// The workspace samples of a robot: joint positions, joint order.
pub fn samples(robot: &Robot) -> Vec<Vec<f64>> {
    let n = robot.dof();
    let bases = primes(n);
    (1..=SAMPLE_COUNT as u64)
        .map(|k| {
            robot
                .joints
                .iter()
                .zip(&bases)
                .map(|(j, &b)| {
                    let u = radical_inverse(k, b);
                    j.limits.lower + (j.limits.upper - j.limits.lower) * u
                })
                .collect()
        })
        .collect()
}

/// M(q), dh/dq and dh/dq' at rest at every workspace sample; an error naming
/// the joints whose columns degenerate where M(q) is not positive definite.
pub fn facts(robot: &Robot) -> Result<WorkspaceFacts> {
    let _facts = crate::timings::span(crate::timings::Phase::WorkspaceFacts);
    let tree = CanonicalTree::new(robot);
    let n = tree.dof();
    let mut g = Graph::new();
    let q: Vec<Id> = (0..n).map(|i| g.var(&format!("q{i}"))).collect();
    let qd: Vec<Id> = (0..n).map(|i| g.var(&format!("qd{i}"))).collect();
    let st = SymTree::constants(&mut g, &tree);
    let mm = mass_matrix(&mut g, &st, &q);
    let mut jets = JetRnea::new(&mut g, &st, &q, &qd, CoulombModel::Omit);
    let h = jets.stage(&mut g);
    let dh_dq = g.jacobian(&h, &q);
    let dh_dqd = g.jacobian(&h, &qd);
    let mut outputs: Vec<Id> = mm.iter().flatten().copied().collect();
    outputs.extend(dh_dq.iter().flatten());
    outputs.extend(dh_dqd.iter().flatten());
    let tape = Tape::new(&g, &outputs);
    let samples = samples(robot);
    let mut facts = WorkspaceFacts {
        samples: Vec::with_capacity(samples.len()),
        mass_matrices: Vec::new(),
        gravity_stiffness: Vec::new(),
        velocity_damping: Vec::new(),
        m0_workspace: vec![0.0; n],
    };
    let mut vars = vec![0.0; 2 * n];
    let mut scratch = Vec::new();
    let nn = n * n;
    for s in samples {
        vars[..n].copy_from_slice(&s);
        let out = tape.eval_into(&vars, &mut scratch);
        let mat = |off: usize| -> Vec<Vec<f64>> {
            (0..n)
                .map(|i| out[off + i * n..off + (i + 1) * n].to_vec())
                .collect()
        };
        let m = mat(0);
        check_positive_definite(robot, &s, &m)?;
        for (i, m0) in facts.m0_workspace.iter_mut().enumerate() {
            *m0 += m[i][i];
        }
        facts.mass_matrices.push(m);
        facts.gravity_stiffness.push(mat(nn));
        facts.velocity_damping.push(mat(2 * nn));
        facts.samples.push(s);
    }
    let count = facts.samples.len().max(1) as f64;
    for m0 in &mut facts.m0_workspace {
        *m0 /= count;
    }
    Ok(facts)
}

/// LDL^T of a numeric M; on a pivot d_j <= PIVOT_TOLERANCE M_jj (or a
/// non-finite entry) an error naming the joints whose columns degenerate:
/// the joints with weight in the eigenvector of the smallest eigenvalue.
fn check_positive_definite(robot: &Robot, q: &[f64], m: &[Vec<f64>]) -> Result<()> {
    let n = m.len();
    let mut l = vec![vec![0.0; n]; n];
    let mut d = vec![0.0; n];
    let mut bad = m.iter().flatten().any(|x| !x.is_finite());
    for j in 0..n {
        if bad {
            break;
        }
        let s: f64 = (0..j).map(|k| l[j][k] * l[j][k] * d[k]).sum();
        d[j] = m[j][j] - s;
        let pivot_ok = d[j] > PIVOT_TOLERANCE * m[j][j].abs() && d[j] > 0.0;
        if !pivot_ok {
            bad = true;
            break;
        }
        for i in j + 1..n {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k] * d[k]).sum();
            l[i][j] = (m[i][j] - s) / d[j];
        }
    }
    if !bad {
        return Ok(());
    }
    let at: Vec<String> = q.iter().map(|x| format!("{x:.4}")).collect();
    if m.iter().flatten().any(|x| !x.is_finite()) {
        // overflow, not degeneracy: "give the links mass" would mislead
        return Err(Error::Invalid(Diagnostics(vec![Diagnostic::new(
            robot.description.clone(),
            "mass_matrix",
            format!(
                "M(q) is not finite at the workspace sample q = [{}]: the mass properties \
                 overflow; check the units and magnitudes of the masses, centres of mass, \
                 inertias and joint origins",
                at.join(", ")
            ),
        )])));
    }
    let joints = degenerate_joints(m);
    let names: Vec<String> = joints
        .iter()
        .map(|&i| format!("`{}`", robot.joints[i].name))
        .collect();
    Err(Error::Invalid(Diagnostics(vec![Diagnostic::new(
        robot.description.clone(),
        "mass_matrix",
        format!(
            "M(q) is not positive definite at the workspace sample q = [{}]: the columns of \
             joint(s) {} degenerate (a joint that moves no mass or inertia, or joints whose \
             motions coincide); give the links mass and inertia or fix the axes",
            at.join(", "),
            names.join(", ")
        ),
    )])))
}

/// Joints with a significant share of the eigenvector of M's smallest
/// eigenvalue (faer's symmetric eigensolver).
fn degenerate_joints(m: &[Vec<f64>]) -> Vec<usize> {
    let n = m.len();
    let finite = m.iter().flatten().all(|x| x.is_finite());
    if !finite {
        return (0..n).collect();
    }
    let a = faer::Mat::from_fn(n, n, |i, j| m[i][j]);
    let Ok(evd) = a.self_adjoint_eigen(faer::Side::Lower) else {
        return (0..n).collect();
    };
    let u = evd.U();
    let col: Vec<f64> = (0..n).map(|i| u[(i, 0)].abs()).collect();
    let max = col.iter().copied().fold(0.0, f64::max);
    (0..n).filter(|&i| col[i] >= 0.1 * max).collect()
}
