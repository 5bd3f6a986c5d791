//! The exact-linearization model of Section 3 on one graph: M, h, z3 = q'',
//! z4 = q''', z5 = q'''', a4, a5, a6, Bd, control (6) and the tracking law (8).
//!
//! The chain of DESIGN.md §2, with R_k the k-th normalised jet coefficient of
//! the inverse dynamics at q^(k+2) = 0 (see [`super::jets`]):
//!
//! ```text
//! q^(k+2) = M^-1 (K (p^(k) - q^(k)) - k! R_k),   k = 0, 1, 2, 3
//! p''  = J^-1 (m - D p' + K (q - p))
//! p''' = J^-1 (m' - D p'' + K (q' - p')),  m' = T^-1 (G u - m)
//! a6   = q^(5) at u = 0,  Bd = M^-1 K J^-1 T^-1 G
//! u    = G^-1 T J K^-1 M (v - a6) = G^-1 T J K^-1 (M v - K (p'''_0 - q''') + 6 R_3)
//! ```
//!
//! so control (6) needs three solves with one LDL^T factor and no solve for
//! its last step.

use crate::diagnostic::Diagnostic;
use crate::error::{Error, Result};
use crate::robot::{CoulombMode, Robot};
use crate::sym::{Graph, Id};
use crate::timings::{self, Phase};

use super::crba::mass_matrix;
use super::jets::{CoulombModel, JetRnea};
use super::ldl::Ldl;
use super::tree::{CanonicalTree, SymTree};

/// The input variables of the exact-linearization graph, joint order.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// q.
    pub q: Vec<Id>,
    /// q'.
    pub qd: Vec<Id>,
    /// p.
    pub p: Vec<Id>,
    /// p'.
    pub pd: Vec<Id>,
    /// m (motor torque).
    pub m: Vec<Id>,
    /// v (the new input of (7)).
    pub v: Vec<Id>,
}

impl Inputs {
    /// The state x = (q, q', p, p', m) stacked by kind, then v: the order of
    /// the graph's variables 0 .. 6n.
    pub fn all(&self) -> Vec<Id> {
        [&self.q, &self.qd, &self.p, &self.pd, &self.m, &self.v]
            .into_iter()
            .flatten()
            .copied()
            .collect()
    }
}

/// Every quantity of `jointgen eval` as graph outputs.
#[derive(Debug, Clone)]
pub struct ExactLinearization {
    /// The graph holding everything.
    pub graph: Graph,
    /// Degrees of freedom.
    pub n: usize,
    /// Input variables.
    pub inputs: Inputs,
    /// M(q), symmetric (`mass_matrix[i][j]`, the same node for (i, j) and (j, i)).
    pub mass_matrix: Vec<Vec<Id>>,
    /// The LDL^T factor of M.
    pub ldl: Ldl,
    /// h(q, q') of the controller model.
    pub bias: Vec<Id>,
    /// q''.
    pub qdd: Vec<Id>,
    /// q'''.
    pub q3: Vec<Id>,
    /// q''''.
    pub q4: Vec<Id>,
    /// a4 = q''' - M^-1 K p'.
    pub a4: Vec<Id>,
    /// a5 = q'''' - M^-1 K J^-1 m.
    pub a5: Vec<Id>,
    /// a6 = q^(5) at u = 0.
    pub a6: Vec<Id>,
    /// Bd = M^-1 K J^-1 T^-1 G, `bd[i][j]`.
    pub bd: Vec<Vec<Id>>,
    /// Control (6) for the input v.
    pub u: Vec<Id>,
    /// p'' (needed by the tracking law through q'''' only; kept for reports).
    pub pdd: Vec<Id>,
    /// M a6 = K (p'''_0 - q''') - 6 R_3, the right-hand side of the last
    /// step: control (6) uses it without a solve.
    pub m_a6: Vec<Id>,
    /// G^-1 T J K^-1 per joint.
    pub u_scale: Vec<f64>,
}

/// The friction model the exact-linearization controller uses, from the
/// description's `coulomb` choice; `refuse` with declared Coulomb friction is
/// an error naming the joint(s) and the three choices.
pub fn coulomb_model(robot: &Robot) -> Result<CoulombModel> {
    let settings = &robot.design.exact_linearization;
    match settings.coulomb {
        CoulombMode::Omit => Ok(CoulombModel::Omit),
        CoulombMode::Tanh { epsilon } => Ok(CoulombModel::Tanh(epsilon)),
        CoulombMode::Refuse => {
            let with: Vec<&str> = robot
                .joints
                .iter()
                .filter(|j| j.friction.coulomb != 0.0)
                .map(|j| j.name.as_str())
                .collect();
            if with.is_empty() {
                return Ok(CoulombModel::Omit);
            }
            let diags = with
                .iter()
                .map(|name| {
                    Diagnostic::new(
                        robot.description.clone(),
                        format!("friction.{name}.coulomb"),
                        format!(
                            "joint `{name}` declares Coulomb friction, which is not \
                             differentiable: exact linearization needs h smooth to third \
                             order; set `[design.exact_linearization] coulomb` to \
                             \"omit\" (the controller's model leaves it out), \
                             {{ tanh = EPS }} (the model uses coulomb * tanh(q'/EPS)) or \
                             remove it (\"refuse\" is the default)"
                        ),
                    )
                })
                .collect();
            Err(Error::Invalid(crate::diagnostic::Diagnostics(diags)))
        }
    }
}

/// Bd = M^-1 K J^-1 T^-1 G by columns: `M^-1 e_j K_j G_j / (J_j T_j)`,
/// one solve with the LDL^T factor each.
fn decoupling_matrix(g: &mut Graph, ldl: &Ldl, drives: &[crate::robot::Drive]) -> Vec<Vec<Id>> {
    let n = drives.len();
    let zero = g.zero();
    let mut bd = vec![vec![zero; n]; n];
    for (j, d) in drives.iter().enumerate() {
        let mut e = vec![zero; n];
        e[j] = g.constant(d.stiffness * d.gain / (d.motor_inertia * d.time_constant));
        let col = ldl.solve(g, &e);
        for (row, c) in bd.iter_mut().zip(col) {
            row[j] = c;
        }
    }
    bd
}

impl ExactLinearization {
    /// Build the graph for a validated robot.
    pub fn new(robot: &Robot) -> Result<ExactLinearization> {
        let coulomb = coulomb_model(robot)?;
        let tree = CanonicalTree::new(robot);
        Ok(Self::from_tree(robot, &tree, coulomb))
    }

    /// Build the graph from the canonical tree with the given friction model.
    pub fn from_tree(robot: &Robot, tree: &CanonicalTree, coulomb: CoulombModel) -> Self {
        let graph_phase = timings::span(Phase::Graph);
        let n = tree.dof();
        let mut g = Graph::new();
        let vars = |g: &mut Graph, prefix: &str| -> Vec<Id> {
            (0..n).map(|i| g.var(&format!("{prefix}{i}"))).collect()
        };
        let inputs = Inputs {
            q: vars(&mut g, "q"),
            qd: vars(&mut g, "qd"),
            p: vars(&mut g, "p"),
            pd: vars(&mut g, "pd"),
            m: vars(&mut g, "m"),
            v: vars(&mut g, "v"),
        };
        let drives: Vec<_> = robot.joints.iter().map(|j| j.drive).collect();
        let k: Vec<f64> = drives.iter().map(|d| d.stiffness).collect();
        let jm: Vec<f64> = drives.iter().map(|d| d.motor_inertia).collect();
        let dm: Vec<f64> = drives.iter().map(|d| d.motor_damping).collect();
        let tm: Vec<f64> = drives.iter().map(|d| d.time_constant).collect();
        let gm: Vec<f64> = drives.iter().map(|d| d.gain).collect();

        let st = SymTree::constants(&mut g, tree);
        st.joint_trigonometry(&mut g, &inputs.q);
        g.label("M(q): composite rigid body algorithm");
        let mm = mass_matrix(&mut g, &st, &inputs.q);
        g.label("LDL^T factorisation of M(q)");
        let ldl = Ldl::factor(&mut g, &mm);
        let mut jets = JetRnea::new(&mut g, &st, &inputs.q, &inputs.qd, coulomb);
        drop(graph_phase);
        let _jets = timings::span(Phase::Jets);
        let Inputs { q, qd, p, pd, m, v } = inputs.clone();

        // K (a - b) per joint
        let stiff = |g: &mut Graph, a: &[Id], b: &[Id]| -> Vec<Id> {
            (0..n)
                .map(|i| {
                    let d = g.sub(a[i], b[i]);
                    g.scale(k[i], d)
                })
                .collect()
        };
        // K (a - b) - c R
        let rhs = |g: &mut Graph, a: &[Id], b: &[Id], c: f64, r: &[Id]| -> Vec<Id> {
            let s = stiff(g, a, b);
            (0..n)
                .map(|i| {
                    let cr = g.scale(c, r[i]);
                    g.sub(s[i], cr)
                })
                .collect()
        };
        let scale_all = |g: &mut Graph, c: f64, x: &[Id]| -> Vec<Id> {
            x.iter().map(|&xi| g.scale(c, xi)).collect()
        };

        // stage 0: h and q''
        let r0 = jets.stage(&mut g);
        let bias = r0.clone();
        g.label("q'' = M^-1 (K (p - q) - h)");
        let b0 = rhs(&mut g, &p, &q, 1.0, &r0);
        let qdd = ldl.solve(&mut g, &b0);
        let top = scale_all(&mut g, 0.5, &qdd);
        jets.set_top(&mut g, &top);

        // stage 1: q'''
        let r1 = jets.stage(&mut g);
        g.label("q''' = M^-1 (K (p' - q') - R_1)");
        let b1 = rhs(&mut g, &pd, &qd, 1.0, &r1);
        let q3 = ldl.solve(&mut g, &b1);
        let top = scale_all(&mut g, 1.0 / 6.0, &q3);
        jets.set_top(&mut g, &top);

        // p'' = (m - D p' + K (q - p)) / J
        let el = stiff(&mut g, &q, &p);
        let pdd: Vec<Id> = (0..n)
            .map(|i| {
                let dpd = g.scale(dm[i], pd[i]);
                let a = g.sub(m[i], dpd);
                let b = g.add(a, el[i]);
                g.scale(1.0 / jm[i], b)
            })
            .collect();

        // stage 2: q''''
        let r2 = jets.stage(&mut g);
        g.label("q'''' = M^-1 (K (p'' - q'') - 2 R_2)");
        let b2 = rhs(&mut g, &pdd, &qdd, 2.0, &r2);
        let q4 = ldl.solve(&mut g, &b2);
        let top = scale_all(&mut g, 1.0 / 24.0, &q4);
        jets.set_top(&mut g, &top);

        // stage 3: a6 and control (6)
        let r3 = jets.stage(&mut g);
        g.label("M a6 = K (p'''(u = 0) - q''') - 6 R_3");
        // p'''_0 = (-m/T - D p'' + K (q' - p')) / J
        let elv = stiff(&mut g, &qd, &pd);
        let p3_0: Vec<Id> = (0..n)
            .map(|i| {
                let mt = g.scale(-1.0 / tm[i], m[i]);
                let dp = g.scale(dm[i], pdd[i]);
                let a = g.sub(mt, dp);
                let b = g.add(a, elv[i]);
                g.scale(1.0 / jm[i], b)
            })
            .collect();
        let b3 = rhs(&mut g, &p3_0, &q3, 6.0, &r3);
        let a6 = ldl.solve(&mut g, &b3);

        g.label("Bd = M^-1 K J^-1 T^-1 G");
        let bd = decoupling_matrix(&mut g, &ldl, &drives);

        // a4 = q''' - M^-1 K p', a5 = q'''' - M^-1 K J^-1 m
        g.label("a4 = q''' - M^-1 K p', a5 = q'''' - M^-1 K J^-1 m");
        let kpd: Vec<Id> = (0..n).map(|i| g.scale(k[i], pd[i])).collect();
        let s4 = ldl.solve(&mut g, &kpd);
        let a4: Vec<Id> = (0..n).map(|i| g.sub(q3[i], s4[i])).collect();
        let kjm: Vec<Id> = (0..n).map(|i| g.scale(k[i] / jm[i], m[i])).collect();
        let s5 = ldl.solve(&mut g, &kjm);
        let a5: Vec<Id> = (0..n).map(|i| g.sub(q4[i], s5[i])).collect();

        let u_scale: Vec<f64> = (0..n).map(|i| tm[i] * jm[i] / (gm[i] * k[i])).collect();
        let mut out = ExactLinearization {
            graph: g,
            n,
            inputs,
            mass_matrix: mm,
            ldl,
            bias,
            qdd,
            q3,
            q4,
            a4,
            a5,
            a6,
            bd,
            u: Vec::new(),
            pdd,
            m_a6: b3,
            u_scale,
        };
        // u = (T J / (G K)) (M v - K (p'''_0 - q''') + 6 R_3) = (T J/(G K)) (M v - M a6)
        out.u = out.control_for(&v);
        out
    }

    /// The tracking law (8) with gains `k[i] = [k0, k1, k2, k3, k4]` of joint
    /// i, and control (6) applied to it: returns (v, u). `reference[d][i]` is
    /// the d-th derivative of joint i's desired trajectory r, d = 0..=5.
    pub fn tracking(&mut self, k: &[[f64; 5]], reference: &[Vec<Id>; 6]) -> (Vec<Id>, Vec<Id>) {
        let n = self.n;
        let g = &mut self.graph;
        let state: [&Vec<Id>; 5] = [
            &self.inputs.q,
            &self.inputs.qd,
            &self.qdd,
            &self.q3,
            &self.q4,
        ];
        g.label("tracking law (8): v = r^(5) + k4 (r'''' - q'''') + ... + k0 (r - q)");
        let v: Vec<Id> = (0..n)
            .map(|i| {
                let mut acc = reference[5][i];
                for d in (0..5).rev() {
                    let e = g.sub(reference[d][i], state[d][i]);
                    let t = g.scale(k[i][d], e);
                    acc = g.add(acc, t);
                }
                acc
            })
            .collect();
        self.graph
            .label("control (6): u = G^-1 T J K^-1 M (v - a6)");
        let u = self.control_for(&v);
        (v, u)
    }

    /// Variables for the reference jets r, r', .., r^(5) (created on first
    /// call): `result[d][i]` is the d-th derivative for joint i.
    pub fn reference_inputs(&mut self) -> [Vec<Id>; 6] {
        let n = self.n;
        let g = &mut self.graph;
        [0, 1, 2, 3, 4, 5].map(|d| (0..n).map(|i| g.var(&format!("r{d}_{i}"))).collect())
    }

    /// h(q, 0): the gravity torques of the controller model (viscous
    /// friction vanishes at rest; tanh Coulomb too).
    pub fn gravity(&mut self) -> Vec<Id> {
        let zero = self.graph.zero();
        let map: Vec<(Id, Id)> = self.inputs.qd.iter().map(|&v| (v, zero)).collect();
        self.graph.label("gravity torques h(q, 0)");
        self.graph.substitute(&self.bias, &map)
    }

    /// Control (6) for an arbitrary v given as nodes:
    /// `u = G^-1 T J K^-1 (M v - M a6)`, no solve.
    pub fn control_for(&mut self, v: &[Id]) -> Vec<Id> {
        let g = &mut self.graph;
        (0..self.n)
            .map(|i| {
                let mv = g.dot(&self.mass_matrix[i], v);
                let w = g.sub(mv, self.m_a6[i]);
                g.scale(self.u_scale[i], w)
            })
            .collect()
    }
}
