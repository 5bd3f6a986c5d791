//! Nominal inverse dynamics along a reference: the state x_ref and the
//! command u_ff under which the controllers' model follows q(t) = r(t)
//! exactly (the inverse of the flat map of Section 3).
//!
//! With `tau(t) = M(r) r'' + h(r, r')` the elastic torque the links need,
//! the model (1)-(3) gives, joint by joint and without a solve:
//!
//! ```text
//! p = r + tau / K,  p' = r' + tau' / K,  p'' = r'' + tau'' / K,  p''' = r''' + tau''' / K
//! m = J p'' + D p' + tau,  m' = J p''' + D p'' + tau',  u = (m + T m') / G
//! ```
//!
//! and the time derivatives of `tau` are the Taylor coefficients of the
//! inverse dynamics along r ([`JetRnea`]): `tau^(k) = k! ID[k]`, `ID[k] =
//! (k+1)(k+2) M(r) r[k+2] + R[k]` with `r[j] = r^(j) / j!`. Four orders
//! reach r^(5), the derivative the command needs.

use crate::error::Result;
use crate::robot::Robot;
use crate::sym::Id;

use super::crba::mass_matrix;
use super::elin::{ExactLinearization, coulomb_model};
use super::jets::JetRnea;
use super::tree::{CanonicalTree, SymTree};

/// The feedforward's outputs on the exact-linearization graph.
#[derive(Debug, Clone)]
pub struct Feedforward {
    /// x_ref = (q, q', p, p', m), `state[k][i]` for field k of joint i.
    pub state: [Vec<Id>; 5],
    /// u_ff.
    pub u: Vec<Id>,
}

impl ExactLinearization {
    /// The nominal state and command along the reference `reference[d][i]`
    /// (variables of [`ExactLinearization::reference_inputs`]).
    ///
    /// # Errors
    /// The friction model's error (`coulomb = "refuse"` with Coulomb
    /// friction), which [`ExactLinearization::new`] has already reported.
    pub fn feedforward(&mut self, robot: &Robot, reference: &[Vec<Id>; 6]) -> Result<Feedforward> {
        let coulomb = coulomb_model(robot)?;
        let tree = CanonicalTree::new(robot);
        let g = &mut self.graph;
        let n = self.n;
        let st = SymTree::constants(g, &tree);
        st.joint_trigonometry(g, &reference[0]);
        g.label("feedforward: M(r) (composite rigid body algorithm)");
        let mm = mass_matrix(g, &st, &reference[0]);
        let mut jets = JetRnea::new(g, &st, &reference[0], &reference[1], coulomb);
        // tau^(k) = k! ((k+1)(k+2) M r[k+2] + R[k]) = M r^(k+2) + k! R[k]
        let mut tau: Vec<Vec<Id>> = Vec::with_capacity(4);
        let mut factorial = 1.0;
        for k in 0..4 {
            if k > 0 {
                factorial *= k as f64;
            }
            let rest = jets.stage(g);
            g.label(&format!(
                "feedforward: elastic torque, derivative {k}: M(r) r^({}) + {factorial} R_{k}",
                k + 2
            ));
            let top = &reference[k + 2];
            tau.push(
                (0..n)
                    .map(|i| {
                        let mr = g.dot(&mm[i], top);
                        let r = g.scale(factorial, rest[i]);
                        g.add(mr, r)
                    })
                    .collect(),
            );
            if k < 3 {
                let scale = 1.0 / ((1..=k + 2).product::<usize>() as f64);
                let normalised: Vec<Id> = top.iter().map(|&t| g.scale(scale, t)).collect();
                jets.set_top(g, &normalised);
            }
        }
        g.label("feedforward: p, p', m and u_ff of the drives");
        let mut p = Vec::with_capacity(n);
        let mut pd = Vec::with_capacity(n);
        let mut m = Vec::with_capacity(n);
        let mut u = Vec::with_capacity(n);
        for (i, joint) in robot.joints.iter().enumerate() {
            let d = &joint.drive;
            // p^(k) = r^(k) + tau^(k) / K
            let side: Vec<Id> = (0..4)
                .map(|k| {
                    let t = g.scale(1.0 / d.stiffness, tau[k][i]);
                    g.add(reference[k][i], t)
                })
                .collect();
            let jp2 = g.scale(d.motor_inertia, side[2]);
            let dp1 = g.scale(d.motor_damping, side[1]);
            let mi = g.sum([jp2, dp1, tau[0][i]]);
            let jp3 = g.scale(d.motor_inertia, side[3]);
            let dp2 = g.scale(d.motor_damping, side[2]);
            let md = g.sum([jp3, dp2, tau[1][i]]);
            let tmd = g.scale(d.time_constant, md);
            let sum = g.add(mi, tmd);
            u.push(g.scale(1.0 / d.gain, sum));
            p.push(side[0]);
            pd.push(side[1]);
            m.push(mi);
        }
        Ok(Feedforward {
            state: [reference[0].clone(), reference[1].clone(), p, pd, m],
            u,
        })
    }
}
