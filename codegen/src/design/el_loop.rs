//! The coupled check of exact linearization (6)+(8) fed by the state
//! estimator (docs/design.md, "State estimator"): the model-based
//! controller the module already emits, closed on the linearised, sampled,
//! delayed arm at every workspace sample, as the independent controllers
//! are in [`super::coupled`].
//!
//! The loop is the one a user runs (the runtime's `StateEstimator` docs):
//! at t_k the estimator predicts the last estimate over one period with the
//! nominal model (RK4, u(k-2) for the delay, u(k-1) for the rest) and
//! corrects each joint from its declared signals with `ESTIMATOR_GAIN`;
//! `sim::predict` carries the estimate across the delay with u(k-1) (RK4);
//! control (6)+(8) computes u(k) there, with the reference at rest. At rest
//! the Coriolis terms are quadratic in q' and vanish, so control (6) is
//! linear: `u = Fz z + Fv v` ([`InverseDynamics`], the inverse of the
//! linear model in the flat coordinates z = (q, .., q'''')), with `z = Z x`
//! (`Z` the rows `[I 0 0 0 0] A^k` of the linear model) and `v = -k z` (8).
//! RK4 of the linear model with a held input is the matrix polynomial of
//! [`rk4_linear`], exactly what `rk4_step` computes on it. States `[x,
//! u(k-1), x^]`, 11 n.

use super::coupled::{CoupledResult, JointDrive, SampledPlant, Sampling, linearised_model};
use super::dense::Mat;
use crate::dynamics::WorkspaceFacts;

/// The RK4 steps per period the check assumes for the estimator's
/// prediction and for `sim::predict`: the simulation's
/// (`ESTIMATOR_STEPS`) and what the README's loop uses.
pub const ESTIMATOR_STEPS: usize = 1;

/// Control (6) linearised at rest: the command that gives the linear model
/// the flat derivatives (z, v), `u = Fz z + Fv v`.
#[derive(Clone, Debug)]
pub struct InverseDynamics {
    /// n x 5n, z stacked by order: z0 of every joint, then z1, ..
    pub fz: Mat,
    /// n x n.
    pub fv: Mat,
}

impl InverseDynamics {
    /// At a sample with mass matrix M, dh/dq (`gravity_stiffness`) and
    /// dh/dq' (`damping`):
    /// ```text
    /// tau^(k) = M q^(k+2) + Kg q^(k) + Dv q^(k+1),  p^(k) = q^(k) + K^-1 tau^(k)
    /// m = J p'' + D p' + tau,  m' = J p''' + D p'' + tau',  u = G^-1 (m + T m')
    /// ```
    pub fn at_rest(
        mass: &[Vec<f64>],
        gravity_stiffness: &[Vec<f64>],
        damping: &[Vec<f64>],
        drives: &[JointDrive],
    ) -> InverseDynamics {
        let n = drives.len();
        let m = Mat::from_fn(n, n, |i, j| mass[i][j]);
        let kg = Mat::from_fn(n, n, |i, j| gravity_stiffness[i][j]);
        let dv = Mat::from_fn(n, n, |i, j| damping[i][j]);
        let diag =
            |f: &dyn Fn(&JointDrive) -> f64| Mat::diag(&drives.iter().map(f).collect::<Vec<_>>());
        let k_inv = diag(&|d| 1.0 / d.k);
        let (jd, dd, td) = (diag(&|d| d.j), diag(&|d| d.d), diag(&|d| d.t));
        let g_inv = diag(&|d| 1.0 / d.g);
        // linear maps of (z0, .., z4, v): n x 6n
        let zero = Mat::zeros(n, n);
        let id = Mat::identity(n);
        let orders = |b: [&Mat; 6]| Mat::blocks(&[&b.map(Some)]);
        let tau = |k: usize| {
            let mut b = [&zero; 6];
            b[k] = &kg;
            b[k + 1] = &dv;
            b[k + 2] = &m;
            orders(b)
        };
        let p = |k: usize| {
            let mut b = [&zero; 6];
            b[k] = &id;
            orders(b).add(&k_inv.mul(&tau(k)))
        };
        let motor = jd.mul(&p(2)).add(&dd.mul(&p(1))).add(&tau(0));
        let motor_rate = jd.mul(&p(3)).add(&dd.mul(&p(2))).add(&tau(1));
        let u = g_inv.mul(&motor.add(&td.mul(&motor_rate)));
        InverseDynamics {
            fz: u.block(0, 0, n, 5 * n),
            fv: u.block(0, 5 * n, n, n),
        }
    }
}

/// RK4 of `x' = A x + B u`, u held, over `len` in `steps` equal steps:
/// `x+ = R x + S u` with one step's `R = I + M + M^2/2 + M^3/6 + M^4/24`,
/// `S = h (I + M/2 + M^2/6 + M^3/24) B`, M = A h.
pub fn rk4_linear(a: &Mat, b: &Mat, len: f64, steps: usize) -> (Mat, Mat) {
    let n = a.rows();
    let steps = steps.max(1);
    let h = len / steps as f64;
    let m1 = a.scale(h);
    let m2 = m1.mul(&m1);
    let m3 = m2.mul(&m1);
    let m4 = m3.mul(&m1);
    let id = Mat::identity(n);
    let r1 = id
        .add(&m1)
        .add(&m2.scale(0.5))
        .add(&m3.scale(1.0 / 6.0))
        .add(&m4.scale(1.0 / 24.0));
    let s1 = id
        .add(&m1.scale(0.5))
        .add(&m2.scale(1.0 / 6.0))
        .add(&m3.scale(1.0 / 24.0))
        .mul(b)
        .scale(h);
    let (mut r, mut s) = (Mat::identity(n), Mat::zeros(n, b.cols()));
    for _ in 0..steps {
        s = r1.mul(&s).add(&s1);
        r = r1.mul(&r);
    }
    (r, s)
}

/// What the emitted exact-linearization loop is made of, per joint.
#[derive(Clone, Debug)]
pub struct EstimatedLaw {
    /// (8)'s gains `[k0 .. k4]`: v = -sum k_j z_j at rest.
    pub k: Vec<[f64; 5]>,
    /// ESTIMATOR_GAIN: 5 rows (q, q', p, p', m) by the signals (link q,
    /// motor p, joint torque K (p - q), motor torque m).
    pub gain: Vec<[[f64; 4]; 5]>,
    /// RK4 steps per period of the predictions.
    pub steps: usize,
    /// How far past the instant u acts the flat state is carried along
    /// the designed chain `z^(5) = -k z` before control (6) (s; 0: at the
    /// instant).
    pub lookahead: f64,
}

/// The flow of the designed chains `z_i^(5) = -k_i z_i` over `len`, on z
/// stacked by order (5n x 5n; the identity for `len` = 0).
pub fn chain_flow(k: &[[f64; 5]], len: f64) -> Mat {
    let n = k.len();
    let mut flow = Mat::identity(5 * n);
    for (i, k) in k.iter().enumerate() {
        let e = joint_chain_flow(k, len);
        for (r, row) in e.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                flow[(r * n + i, j * n + i)] = *x;
            }
        }
    }
    flow
}

/// One joint's flow of `e^(5) = -k e` over `len` on (e, e', .., e^(4)):
/// the exponential of the companion matrix, computed on `e_j / w^j` with
/// w = k0^(1/5) (the poles' geometric mean radius), where its entries are
/// of order w (the companion itself spans k0 ~ w^5 to 1); the identity for
/// `len` <= 0.
pub fn joint_chain_flow(k: &[f64; 5], len: f64) -> [[f64; 5]; 5] {
    let mut out = [[0.0; 5]; 5];
    for (i, row) in out.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    if len <= 0.0 || k[0] <= 0.0 {
        return out;
    }
    let w = k[0].powf(0.2);
    // s_j = e_j / w^j: s_j' = w s_(j+1), s_4' = -sum k_j w^(j-4) s_j
    let mut c = Mat::zeros(5, 5);
    for r in 0..4 {
        c[(r, r + 1)] = w;
    }
    for (j, kj) in k.iter().enumerate() {
        c[(4, j)] = -kj * w.powi(j as i32 - 4);
    }
    let (e, _) = super::coupled::zoh_phi_gamma(&c, &Mat::zeros(5, 1), len);
    for (r, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = e[(r, j)] * w.powi(r as i32 - j as i32);
        }
    }
    out
}

/// The sampled loop at one sample: `(design model, plant)` facts, the
/// drives the controller was designed for (`drives`) and those of the arm
/// (`plant_drives`, the same for the nominal check). `None` for a
/// singular M.
pub fn loop_matrix(
    design: [&[Vec<f64>]; 3],
    plant: [&[Vec<f64>]; 3],
    (drives, plant_drives): (&[JointDrive], &[JointDrive]),
    law: &EstimatedLaw,
    sampling: Sampling,
) -> Option<Mat> {
    let n = drives.len();
    let nx = 5 * n;
    let (a, b, _) = linearised_model(design[0], design[1], design[2], drives)?;
    let (pa, pb, _) = linearised_model(plant[0], plant[1], plant[2], plant_drives)?;
    let arm = SampledPlant::new(&pa, &pb, sampling);
    // u = (Fz - Fv K) Z x
    let inv = InverseDynamics::at_rest(design[0], design[1], design[2], drives);
    let mut z_of_x = Mat::zeros(nx, nx);
    let mut power = Mat::identity(nx);
    for k in 0..5 {
        z_of_x.set_block(k * n, 0, &power.block(0, 0, n, nx));
        power = power.mul(&a);
    }
    let mut k_el = Mat::zeros(n, nx);
    for (i, k) in law.k.iter().enumerate() {
        for (order, c) in k.iter().enumerate() {
            k_el[(i, order * n + i)] = *c;
        }
    }
    let chain = chain_flow(&law.k, law.lookahead);
    let feedback = inv.fz.sub(&inv.fv.mul(&k_el)).mul(&chain).mul(&z_of_x);
    // the correction x^ = x^- + G (x - x^-), per joint from its signals
    let mut g = Mat::zeros(nx, nx);
    for (i, (gain, d)) in law.gain.iter().zip(drives).enumerate() {
        let signals: [&[(usize, f64)]; 4] = [
            &[(i, 1.0)],
            &[(2 * n + i, 1.0)],
            &[(2 * n + i, d.k), (i, -d.k)],
            &[(4 * n + i, 1.0)],
        ];
        for (state, row) in gain.iter().enumerate() {
            for (l, signal) in row.iter().zip(signals) {
                for &(col, w) in signal {
                    g[(state * n + i, col)] += l * w;
                }
            }
        }
    }
    let Sampling { ts, delay } = sampling;
    let segment = |len: f64| {
        if len <= 0.0 {
            (Mat::identity(nx), Mat::zeros(nx, n))
        } else {
            let steps = (law.steps as f64 * len / ts).ceil() as usize;
            rk4_linear(&a, &b, len, steps)
        }
    };
    let (r_delay, s_delay) = segment(delay);
    let (r_rest, s_rest) = segment(ts - delay);
    let dim = nx + n + nx;
    let (held, est) = (nx, nx + n);
    // u(k) = F (R_delay x^ + S_delay u(k-1)): sim::predict across the delay
    let mut u = Mat::zeros(n, dim);
    u.set_block(0, est, &feedback.mul(&r_delay));
    u.set_block(0, held, &feedback.mul(&s_delay));
    let mut x_next = Mat::zeros(nx, dim);
    x_next.set_block(0, 0, &arm.phi);
    if let Some(h) = &arm.gamma_held {
        x_next.set_block(0, held, h);
    }
    let x_next = x_next.add(&arm.gamma.mul(&u));
    // the estimator's prediction over the next period: u(k-1) for the
    // delay, u(k) for the rest
    let mut prior = Mat::zeros(nx, dim);
    prior.set_block(0, est, &r_rest.mul(&r_delay));
    prior.set_block(0, held, &r_rest.mul(&s_delay));
    let prior = prior.add(&s_rest.mul(&u));
    let estimate = Mat::identity(nx).sub(&g).mul(&prior).add(&g.mul(&x_next));
    let mut m = Mat::zeros(dim, dim);
    m.set_block(0, 0, &x_next);
    m.set_block(held, 0, &u);
    m.set_block(est, 0, &estimate);
    m.is_finite().then_some(m)
}

/// The RMS of each joint's command caused by white noise on the signals
/// the estimator reads, in the loop of [`loop_matrix`] on the nominal arm
/// at one sample: `variances[i][s]` of joint i's signal s (link q, motor
/// p, joint torque, motor torque; 0 where not measured). The noise enters
/// the estimate through the correction (`x^ += G_s n_s`); the loop's
/// stationary covariance P = M P M^T + B Q B^T (discrete Lyapunov) gives
/// u = U s its variance U P U^T. `None` where the loop is not stable or not
/// evaluated.
pub fn u_noise_rms(
    at: [&[Vec<f64>]; 3],
    drives: &[JointDrive],
    law: &EstimatedLaw,
    sampling: Sampling,
    variances: &[[f64; 4]],
) -> Option<Vec<f64>> {
    let n = drives.len();
    let nx = 5 * n;
    let m = loop_matrix(at, at, (drives, drives), law, sampling)?;
    let (held, est) = (nx, nx + n);
    let mut bn = Mat::zeros(m.rows(), 4 * n);
    let mut q = Mat::zeros(4 * n, 4 * n);
    for (i, (gain, var)) in law.gain.iter().zip(variances).enumerate() {
        for (sig, v) in var.iter().enumerate() {
            q[(4 * i + sig, 4 * i + sig)] = *v;
            for (state, row) in gain.iter().enumerate() {
                bn[(est + state * n + i, 4 * i + sig)] = row[sig];
            }
        }
    }
    let p = super::noise::discrete_lyapunov(&m, &bn.mul(&q).mul(&bn.t()))?;
    let u = m.block(held, 0, n, m.cols());
    let var = u.mul(&p).mul(&u.t());
    (0..n)
        .map(|i| {
            let v = var[(i, i)];
            (v.is_finite() && v >= 0.0).then(|| v.sqrt())
        })
        .collect()
}

/// The largest spectral radius of the loop over the workspace samples on
/// the nominal arm (`None` without samples or where a loop could not be
/// evaluated). The samples go to the cores as in the coupled check.
pub fn coupled_check(
    facts: &WorkspaceFacts,
    drives: &[JointDrive],
    law: &EstimatedLaw,
    sampling: Sampling,
) -> Option<CoupledResult> {
    coupled_check_on((facts, facts), (drives, drives), law, sampling)
}

/// [`coupled_check`] with the law and estimator designed on `design`
/// closed on another plant (its own facts at the same samples and its
/// drives): a corner of `[design.exact_linearization] robust`.
pub fn coupled_check_on(
    (facts, plant_facts): (&WorkspaceFacts, &WorkspaceFacts),
    (drives, plant_drives): (&[JointDrive], &[JointDrive]),
    law: &EstimatedLaw,
    sampling: Sampling,
) -> Option<CoupledResult> {
    let _coupled = crate::timings::span(crate::timings::Phase::CoupledCheck);
    let count = facts.mass_matrices.len();
    let radii = super::coupled::map_on_cores(count, 16, |s| {
        let at = [
            facts.mass_matrices.get(s)?.as_slice(),
            facts.gravity_stiffness.get(s)?.as_slice(),
            facts.velocity_damping.get(s)?.as_slice(),
        ];
        let plant = [
            plant_facts.mass_matrices.get(s)?.as_slice(),
            plant_facts.gravity_stiffness.get(s)?.as_slice(),
            plant_facts.velocity_damping.get(s)?.as_slice(),
        ];
        let m = loop_matrix(at, plant, (drives, plant_drives), law, sampling)?;
        super::spectral::spectral_radius(&m)
    });
    let mut worst: Option<(f64, usize)> = None;
    for (s, r) in radii.into_iter().enumerate() {
        let r = r?;
        if worst.is_none_or(|(w, _)| r > w) {
            worst = Some((r, s));
        }
    }
    let (spectral_radius, worst_index) = worst?;
    Some(CoupledResult {
        spectral_radius,
        worst_sample: facts.samples.get(worst_index).cloned().unwrap_or_default(),
        worst_index,
        samples: count,
        delay: sampling.delay,
        u_noise_rms: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The linear inverse dynamics inverts the coupled check's linear model:
    /// x(z, v)' = A x(z) + B u(z, v) at a panda sample, to 1e-10 of |x'|
    /// (measured 1.3e-12: entries up to K / M ~ 1e5 over values of order 1).
    #[test]
    fn inverse_dynamics_inverts_the_linear_model() {
        let path = std::path::PathBuf::from(format!(
            "{}/../robots/panda.toml",
            env!("CARGO_MANIFEST_DIR")
        ));
        let robot = crate::robot::load(&path, &crate::robot::FsFiles).expect("shipped panda");
        let facts = crate::dynamics::workspace_facts(&robot).expect("shipped panda");
        let models: Vec<super::super::axis::AxisModel> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                super::super::axis::AxisModel::from_drive(facts.mass_matrices[0][i][i], &j.drive)
            })
            .collect();
        let n = models.len();
        let s = 7;
        let (mass, kg, dv) = (
            &facts.mass_matrices[s],
            &facts.gravity_stiffness[s],
            &facts.velocity_damping[s],
        );
        let drives: Vec<_> = models
            .iter()
            .map(super::super::coupled::JointDrive::from)
            .collect();
        let (a, b, _) =
            super::super::coupled::linearised_model(mass, kg, dv, &drives).expect("shipped panda");
        let dec = InverseDynamics::at_rest(mass, kg, dv, &drives);
        let zv: Vec<f64> = (0..6 * n)
            .map(|k| ((k * 37 % 11) as f64 - 5.0) * 0.1)
            .collect();
        let z = |k: usize| Mat::col(&zv[k * n..(k + 1) * n]);
        let m = Mat::from_fn(n, n, |i, j| mass[i][j]);
        let kgm = Mat::from_fn(n, n, |i, j| kg[i][j]);
        let dvm = Mat::from_fn(n, n, |i, j| dv[i][j]);
        let kinv = Mat::diag(&models.iter().map(|a| 1.0 / a.params.k).collect::<Vec<_>>());
        let jd = Mat::diag(&models.iter().map(|a| a.params.j).collect::<Vec<_>>());
        let dd = Mat::diag(&models.iter().map(|a| a.params.d).collect::<Vec<_>>());
        let tau = |k: usize| {
            m.mul(&z(k + 2))
                .add(&kgm.mul(&z(k)))
                .add(&dvm.mul(&z(k + 1)))
        };
        let p = |k: usize| z(k).add(&kinv.mul(&tau(k)));
        let motor = |k: usize| jd.mul(&p(k + 2)).add(&dd.mul(&p(k + 1))).add(&tau(k));
        let x = |k: usize| {
            Mat::blocks(&[
                &[Some(&z(k))],
                &[Some(&z(k + 1))],
                &[Some(&p(k))],
                &[Some(&p(k + 1))],
                &[Some(&motor(k))],
            ])
        };
        let zall = Mat::col(&zv[..5 * n]);
        let u = dec.fz.mul(&zall).add(&dec.fv.mul(&z(5)));
        let lhs = a.mul(&x(0)).add(&b.mul(&u));
        let rhs = x(1);
        let err = lhs.sub(&rhs).max_abs() / rhs.max_abs();
        assert!(err < 1e-10, "{err}");
    }

    /// RK4 of the linear model converges to its exact ZOH as the step
    /// shrinks, at fourth order: a 5-joint panda model over 1 ms in 64
    /// steps agrees with the exponential to 1e-9 of |Phi| (RK4's error
    /// (|A| h)^5 / 120 per step is ~1e-11 there).
    #[test]
    fn rk4_of_the_linear_model_tends_to_its_exponential() {
        let path = std::path::PathBuf::from(format!(
            "{}/../robots/panda.toml",
            env!("CARGO_MANIFEST_DIR")
        ));
        let robot = crate::robot::load(&path, &crate::robot::FsFiles).expect("shipped panda");
        let facts = crate::dynamics::workspace_facts(&robot).expect("facts");
        let drives: Vec<JointDrive> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                (&super::super::axis::AxisModel::from_drive(facts.mass_matrices[0][i][i], &j.drive))
                    .into()
            })
            .collect();
        let (a, b, _) = linearised_model(
            &facts.mass_matrices[3],
            &facts.gravity_stiffness[3],
            &facts.velocity_damping[3],
            &drives,
        )
        .expect("regular M");
        let (phi, gamma) = super::super::coupled::zoh_phi_gamma(&a, &b, 1e-3);
        let (r, s) = rk4_linear(&a, &b, 1e-3, 64);
        let err = r.sub(&phi).max_abs() / phi.max_abs();
        let err_u = s.sub(&gamma).max_abs() / gamma.max_abs();
        assert!(err < 1e-9 && err_u < 1e-9, "{err} {err_u}");
        // one step is not exact: RK4 is what the runtime runs, not the ZOH
        let (r1, _) = rk4_linear(&a, &b, 1e-3, 1);
        assert!(r1.sub(&phi).max_abs() / phi.max_abs() > 1e-6);
    }

    /// The chain's flow is the solution of `e^(5) = -k e`: against 2000
    /// RK4 steps of the chain itself (error ~ (|s| h)^5 / 120 per step,
    /// ~1e-17 here) for five-fold poles at 30 and 400 rad/s and a
    /// Butterworth set at 1000 rad/s, over 0.5 ms, to 1e-11 of the largest
    /// entry of each column (the entries span w^-4 .. w^4).
    #[test]
    fn the_chain_flow_solves_the_error_dynamics() {
        let len = 5e-4;
        let fivefold = |w: f64| {
            [
                w.powi(5),
                5.0 * w.powi(4),
                10.0 * w.powi(3),
                10.0 * w * w,
                5.0 * w,
            ]
        };
        let butterworth = {
            let p = super::super::poles::PoleSet::butterworth(5, 1000.0).expect("poles");
            let c = p.char_poly();
            [c[0], c[1], c[2], c[3], c[4]]
        };
        for k in [fivefold(30.0), fivefold(400.0), butterworth] {
            let flow = joint_chain_flow(&k, len);
            for col in 0..5 {
                let mut e = [0.0; 5];
                e[col] = 1.0;
                let f = |e: &[f64; 5]| {
                    let top = -(0..5).map(|j| k[j] * e[j]).sum::<f64>();
                    [e[1], e[2], e[3], e[4], top]
                };
                let steps = 2000;
                let h = len / steps as f64;
                for _ in 0..steps {
                    let add = |a: &[f64; 5], b: &[f64; 5], s: f64| {
                        core::array::from_fn::<f64, 5, _>(|i| a[i] + s * b[i])
                    };
                    let k1 = f(&e);
                    let k2 = f(&add(&e, &k1, h / 2.0));
                    let k3 = f(&add(&e, &k2, h / 2.0));
                    let k4 = f(&add(&e, &k3, h));
                    e = core::array::from_fn(|i| {
                        e[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                    });
                }
                let scale = e.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for (r, er) in e.iter().enumerate() {
                    let err = (flow[r][col] - er).abs() / scale;
                    assert!(err < 1e-11, "k {k:?} entry ({r}, {col}): {err:e}");
                }
            }
        }
        // no lookahead: the identity
        let id = joint_chain_flow(&butterworth, 0.0);
        let off = (0..5)
            .flat_map(|r| (0..5).map(move |c| (r, c)))
            .map(|(r, c)| (id[r][c] - if r == c { 1.0 } else { 0.0 }).abs())
            .fold(0.0, f64::max);
        assert!(off < 1e-15, "{off}");
    }
}
