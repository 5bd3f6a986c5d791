//! A study, not a feature (compiled only in tests): ways of compensating
//! the coupling through M(q) in the loop of the independent controllers
//! (issue 13 item 2), each closed on the same linearised,
//! sampled, delayed arm as the coupled check ([`super::coupled`]), so that
//! their radii compare with the check's. docs/design.md, "Coupling
//! compensation: what was measured", gives the figures and what they
//! mean; `cargo test --release -p jointgen --lib coupling_study --
//! --ignored --nocapture` prints them again.
//!
//! A. **Flat decoupling of the per-axis designs.** Every axis keeps its PI
//!    observer and law `u~_i = -Ke xi^_i` on model (49), now a virtual
//!    command; the model's flat state `z_i = (q, .., q'''')` and `q^(5) =
//!    v_i` under `u~_i` follow from the estimate, and the arm's inverse
//!    dynamics along them (the generated `feedforward`, linearised here)
//!    gives `u = Fz z + Fv v + G^-1 w1^` (w1 taken as a link torque the
//!    model does not know). A motor-side measurement is corrected by the
//!    coupling the model predicts, `p_i - (tau_i(z) - M0_i q_i'') / K_i`.
//! B. **Flat decoupling with per-axis flat observers.** The same inverse
//!    dynamics, but each axis's observer and law live on the chain
//!    `z^(5) = v + d` (an extended-state observer with the axis's observer
//!    poles; `v = -c(s) z - d^` with c the characteristic polynomial of the
//!    axis's `A - B Kx`), link encoder measured.
//! B'. **B with each observer's gain placed on its own axis's drift**
//!    (`chain_controller_drift`): what the inverse dynamics leaves when it
//!    is evaluated at the estimate, exact on the uncoupled plant.
//! C. **K_w on the model's coupling torque.** The per-axis controllers as
//!    designed, `-Kw1 w1^` replaced (fully or half) by `-Kw1 w_i(x^)`, the
//!    coupling torque `tau_i - M0_i (M^-1 (tau - Kg q - Dv q'))_i` the model
//!    gives from every axis's estimate.
//!
//! At rest the Coriolis terms are quadratic in q' and drop out, so the
//! inverse dynamics is linear in (z, v) with M(q*), dh/dq and dh/dq'
//! ([`Decoupler::at_sample`], checked against the linear model by
//! `inverse_dynamics_inverts_the_linear_model`).

use super::axis::{AxisModel, SampledController, extended_plant};
use super::coupled::{JointDrive, SampledPlant, Sampling, zoh_phi_gamma};
use super::dense::{Lu, Mat};
use crate::dynamics::WorkspaceFacts;
use crate::robot::Measured;

/// One axis's flat maps on its extended model `[q q' p p' m w1]`.
#[derive(Clone, Debug)]
pub struct AxisFlat {
    /// `z = Z xi` (5 x 6): rows `e1' Ae^k`, k = 0..4.
    pub z: Mat,
    /// `e1' Ae^5` (1 x 6).
    pub c5: Mat,
    /// `e1' Ae^4 Be`: the axis's `q^(5)` per unit of command.
    pub bd: f64,
    /// Phi_tau, Gamma_tau of the extended plant over the computation
    /// delay: the controller's prediction `xi_p = Phi_tau xi^ + Gamma_tau
    /// u~(k-1)` (identity and zero without a delay).
    pub phi_tau: Mat,
    /// Gamma_tau.
    pub gamma_tau: Mat,
}

impl AxisFlat {
    /// The flat maps of `model`'s extended plant, with the prediction over
    /// `delay` (s).
    pub fn new(model: &AxisModel, delay: f64) -> AxisFlat {
        let (ae, be, _) = extended_plant(model);
        let mut rows = Vec::with_capacity(6);
        let mut r = Mat::row(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        for _ in 0..6 {
            rows.push(r.clone());
            r = r.mul(&ae);
        }
        let z = Mat::from_fn(5, 6, |i, j| rows[i][(0, j)]);
        let bd = rows[4].mul(&be)[(0, 0)];
        let (phi_tau, gamma_tau) = if delay > 0.0 {
            zoh_phi_gamma(&ae, &be, delay)
        } else {
            (Mat::identity(6), Mat::zeros(6, 1))
        };
        AxisFlat {
            z,
            c5: rows[5].clone(),
            bd,
            phi_tau,
            gamma_tau,
        }
    }
}

/// The arm's inverse dynamics linearised at rest at one sample, and the
/// motor-side measurement correction.
#[derive(Clone, Debug)]
pub struct Decoupler {
    /// `u = Fz z + Fv v` (n x 5n, z stacked by order: z0 of every joint,
    /// then z1, ...).
    pub fz: Mat,
    /// Fv (n x n).
    pub fv: Mat,
    /// `G^-1` (n x n): each axis's w1 taken as a torque on its link that
    /// the model does not know (w1' = 0), so the command supplies it.
    pub fw: Mat,
    /// `(tau(z) - M0 q'') / K` (n x 5n): what a motor-side measurement
    /// sees of the coupling.
    pub correction: Mat,
}

impl Decoupler {
    /// At a sample with mass matrix M, dh/dq (`gravity_stiffness`) and
    /// dh/dq' (`damping`), the drives K, J, D, T, G of `models` (their M0
    /// for the correction).
    pub fn at_sample(
        mass: &[Vec<f64>],
        gravity_stiffness: &[Vec<f64>],
        damping: &[Vec<f64>],
        models: &[AxisModel],
    ) -> Decoupler {
        let n = models.len();
        let drives: Vec<_> = models
            .iter()
            .map(super::coupled::JointDrive::from)
            .collect();
        let inv =
            super::el_loop::InverseDynamics::at_rest(mass, gravity_stiffness, damping, &drives);
        // (tau - M0 q'') / K over z: K^-1 [Kg, Dv, M - M0, 0, 0]
        let mut correction = Mat::zeros(n, 5 * n);
        for (i, a) in models.iter().enumerate() {
            for j in 0..n {
                let m0 = if i == j { a.params.m0 } else { 0.0 };
                correction[(i, j)] = gravity_stiffness[i][j] / a.params.k;
                correction[(i, n + j)] = damping[i][j] / a.params.k;
                correction[(i, 2 * n + j)] = (mass[i][j] - m0) / a.params.k;
            }
        }
        Decoupler {
            fz: inv.fz,
            fv: inv.fv,
            fw: Mat::diag(&models.iter().map(|a| 1.0 / a.params.g).collect::<Vec<_>>()),
            correction,
        }
    }
}

/// The sampled closed loop of the decoupled controllers on `plant`, states
/// `[x, u(k-1), u~(k-1), xi^_1, .., xi^_n]`:
/// ```text
/// xi_p,i  = Phi_tau,i xi^_i + Gamma_tau,i u~_i(k-1)   (prediction to t_k + tau)
/// u~_i(k) = -Ke_i xi_p,i
/// u(k)    = Fz z + Fv v,  z_i = Z_i xi_p,i,  v_i = c5_i xi_p,i + bd_i u~_i(k)
/// x+      = Phi x + Gamma_0 u(k) + Gamma_1 u(k-1)
/// xi-_i   = Phi_e xi^_i + Gamma_now u~_i(k) + Gamma_held u~_i(k-1)
/// xi^_i+  = (I - Le Ce) xi-_i + Le (Cy_i x+ - [motor side] corr_i(Z xi-))
/// ```
/// (Gamma_now = Gamma_e, Gamma_held = 0 for an undelayed controller.)
pub fn decoupled_loop(
    plant: &SampledPlant,
    cy: &Mat,
    ctrls: &[SampledController],
    flats: &[AxisFlat],
    dec: &Decoupler,
    measured: &[Measured],
) -> Mat {
    let nx = plant.phi.rows();
    let n = ctrls.len();
    let (up, tp) = (nx, nx + n);
    let offsets: Vec<usize> = (0..n).map(|i| nx + 2 * n + 6 * i).collect();
    let dim = nx + 2 * n + 6 * n;
    // xi_p,i as rows over the loop state
    let predicted: Vec<Mat> = (0..n)
        .map(|i| {
            let mut r = Mat::zeros(6, dim);
            r.set_block(0, offsets[i], &flats[i].phi_tau);
            r.set_block(0, tp + i, &flats[i].gamma_tau);
            r
        })
        .collect();
    let virtual_u: Vec<Mat> = (0..n)
        .map(|i| ctrls[i].ke.mul(&predicted[i]).scale(-1.0))
        .collect();
    // u(k) = sum_i H_i xi_p,i, H_i = Fz_i Z_i + Fv_i (c5_i - bd_i Ke_i)
    let mut u = Mat::zeros(n, dim);
    for i in 0..n {
        let fz_i = Mat::from_fn(n, 5, |r, k| dec.fz[(r, k * n + i)]);
        let fv_i = dec.fv.block(0, i, n, 1);
        let flat = &flats[i];
        let mut h = fz_i
            .mul(&flat.z)
            .add(&fv_i.mul(&flat.c5.sub(&ctrls[i].ke.scale(flat.bd))));
        for r in 0..n {
            h[(r, 5)] += dec.fw[(r, i)];
        }
        u = u.add(&h.mul(&predicted[i]));
    }
    let mut x_next = Mat::zeros(nx, dim);
    x_next.set_block(0, 0, &plant.phi);
    if let Some(held) = &plant.gamma_held {
        x_next.set_block(0, up, held);
    }
    x_next = x_next.add(&plant.gamma.mul(&u));
    let mut a_priori = Vec::with_capacity(n);
    for (i, c) in ctrls.iter().enumerate() {
        let (now, held) = match &c.delay {
            Some(d) => (d.gamma_now.clone(), d.gamma_held.clone()),
            None => (c.gamma_e.clone(), Mat::zeros(6, 1)),
        };
        let mut r = now.mul(&virtual_u[i]);
        let mut own = Mat::zeros(6, dim);
        own.set_block(0, offsets[i], &c.phi_e);
        own.set_block(0, tp + i, &held);
        r = r.add(&own);
        a_priori.push(r);
    }
    // z of the a-priori estimates, stacked by order (5n x dim)
    let mut z_prior = Mat::zeros(5 * n, dim);
    for (j, prior) in a_priori.iter().enumerate() {
        let zj = flats[j].z.mul(prior);
        for k in 0..5 {
            z_prior.set_block(k * n + j, 0, &zj.block(k, 0, 1, dim));
        }
    }
    let correction = dec.correction.mul(&z_prior);
    let cy_next = cy.mul(&x_next);
    let mut m = Mat::zeros(dim, dim);
    m.set_block(0, 0, &x_next);
    m.set_block(up, 0, &u);
    for (i, c) in ctrls.iter().enumerate() {
        m.set_block(tp + i, 0, &virtual_u[i]);
        let mut y = cy_next.block(i, 0, 1, dim);
        if measured[i] == Measured::Motor {
            y = y.sub(&correction.block(i, 0, 1, dim));
        }
        let p = Mat::identity(6).sub(&c.le.mul(&c.ce));
        let rows = p.mul(&a_priori[i]).add(&c.le.mul(&y));
        m.set_block(offsets[i], 0, &rows);
    }
    m
}

// The study's other loops and designs.

/// u_i = -Kx_i x_p,i - Kw_i w_i(model, x_p of all axes); observers fed u.
fn model_w_loop(
    plant: &SampledPlant,
    cy: &Mat,
    ctrls: &[SampledController],
    flats: &[AxisFlat],
    w: &Mat,
    blend: f64,
) -> Mat {
    let nx = plant.phi.rows();
    let n = ctrls.len();
    let up = nx;
    let offsets: Vec<usize> = (0..n).map(|i| nx + n + 6 * i).collect();
    let dim = nx + n + 6 * n;
    let predicted: Vec<Mat> = (0..n)
        .map(|i| {
            let mut r = Mat::zeros(6, dim);
            r.set_block(0, offsets[i], &flats[i].phi_tau);
            r.set_block(0, up + i, &flats[i].gamma_tau);
            r
        })
        .collect();
    // x_p stacked by kind (5n x dim)
    let mut xp = Mat::zeros(5 * n, dim);
    for (i, pi) in predicted.iter().enumerate() {
        for k in 0..5 {
            xp.set_block(k * n + i, 0, &pi.block(k, 0, 1, dim));
        }
    }
    let wm = w.mul(&xp);
    let mut u = Mat::zeros(n, dim);
    for i in 0..n {
        let ke = &ctrls[i].ke;
        let kx = ke.block(0, 0, 1, 5);
        let kw = ke[(0, 5)];
        let mut row = kx.mul(&predicted[i].block(0, 0, 5, dim)).scale(-1.0);
        row = row.sub(&predicted[i].block(5, 0, 1, dim).scale(kw * (1.0 - blend)));
        row = row.sub(&wm.block(i, 0, 1, dim).scale(kw * blend));
        u.set_block(i, 0, &row);
    }
    let mut x_next = Mat::zeros(nx, dim);
    x_next.set_block(0, 0, &plant.phi);
    if let Some(h) = &plant.gamma_held {
        x_next.set_block(0, up, h);
    }
    x_next = x_next.add(&plant.gamma.mul(&u));
    let cy_next = cy.mul(&x_next);
    let mut m = Mat::zeros(dim, dim);
    m.set_block(0, 0, &x_next);
    m.set_block(up, 0, &u);
    for (i, c) in ctrls.iter().enumerate() {
        let (now, held) = match &c.delay {
            Some(d) => (d.gamma_now.clone(), d.gamma_held.clone()),
            None => (c.gamma_e.clone(), Mat::zeros(6, 1)),
        };
        let mut pr = now.mul(&u.block(i, 0, 1, dim));
        let mut own = Mat::zeros(6, dim);
        own.set_block(0, offsets[i], &c.phi_e);
        own.set_block(0, up + i, &held);
        pr = pr.add(&own);
        let p = Mat::identity(6).sub(&c.le.mul(&c.ce));
        m.set_block(
            offsets[i],
            0,
            &p.mul(&pr).add(&c.le.mul(&cy_next.block(i, 0, 1, dim))),
        );
    }
    m
}

fn w_matrix(mass: &[Vec<f64>], kg: &[Vec<f64>], dv: &[Vec<f64>], models: &[AxisModel]) -> Mat {
    let n = models.len();
    let m = Mat::from_fn(n, n, |i, j| mass[i][j]);
    let minv = Lu::new(&m).solve(&Mat::identity(n));
    let kd = Mat::diag(&models.iter().map(|a| a.params.k).collect::<Vec<_>>());
    let m0 = Mat::diag(&models.iter().map(|a| a.params.m0).collect::<Vec<_>>());
    let kgm = Mat::from_fn(n, n, |i, j| kg[i][j]);
    let dvm = Mat::from_fn(n, n, |i, j| dv[i][j]);
    // tau over x: [-K, 0, K, 0, 0]; q'' = M^-1 (tau - Kg q - Dv q')
    let zero = Mat::zeros(n, n);
    let tau = Mat::blocks(&[&[
        Some(&kd.scale(-1.0)),
        Some(&zero),
        Some(&kd),
        Some(&zero),
        Some(&zero),
    ]]);
    let rest = Mat::blocks(&[&[
        Some(&kgm),
        Some(&dvm),
        Some(&zero),
        Some(&zero),
        Some(&zero),
    ]]);
    let qdd = minv.mul(&tau.sub(&rest));
    tau.sub(&m0.mul(&qdd))
}

/// The characteristic polynomial of `a`, constant term first (Faddeev-
/// LeVerrier; exact enough for 5 x 5).
fn char_poly(a: &Mat) -> Vec<f64> {
    let n = a.rows();
    let mut c = vec![0.0; n + 1];
    c[n] = 1.0;
    let mut m = Mat::zeros(n, n);
    for k in 1..=n {
        m = a.mul(&m).add(&Mat::identity(n).scale(c[n - k + 1]));
        let am = a.mul(&m);
        let tr: f64 = (0..n).map(|i| am[(i, i)]).sum();
        c[n - k] = -tr / k as f64;
    }
    c
}

/// The chain `z^(5) = v + d` with d constant, measured z0: (Ae, Be, Ce).
fn chain_plant() -> (Mat, Mat, Mat) {
    let ae = Mat::from_fn(6, 6, |i, j| if j == i + 1 { 1.0 } else { 0.0 });
    let be = Mat::col(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let ce = Mat::row(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    (ae, be, ce)
}

/// The chain's flat maps: z is its first five states.
fn chain_flat(delay: f64) -> AxisFlat {
    let (ae, be, _) = chain_plant();
    let (phi_tau, gamma_tau) = if delay > 0.0 {
        zoh_phi_gamma(&ae, &be, delay)
    } else {
        (Mat::identity(6), Mat::zeros(6, 1))
    };
    AxisFlat {
        z: Mat::from_fn(5, 6, |i, j| if i == j { 1.0 } else { 0.0 }),
        c5: Mat::zeros(1, 6),
        bd: 1.0,
        phi_tau,
        gamma_tau,
    }
}

/// Study B's controller of one axis: its K_x poles as `v = -c(s) z - d^`,
/// its observer poles on the chain, its delay compensation.
fn chain_controller(
    model: &AxisModel,
    kx: &Mat,
    spec: &super::axis::AxisSpec,
) -> SampledController {
    let c = char_poly(&model.a().sub(&model.b().mul(kx)));
    let ke = Mat::row(&[c[0], c[1], c[2], c[3], c[4], 1.0]);
    let (ae, be, ce) = chain_plant();
    let poles = &spec.observer;
    let (phi_e, gamma_e, gains) = super::axis::discrete_observer(&ae, &be, &ce, poles, spec.ts);
    let (_, le) = gains.expect("the chain is observable from q");
    let delay = (spec.delay > 0.0)
        .then(|| super::axis::AxisDelay::new(&ae, &be, spec.ts, spec.delay).controller(&ke));
    SampledController {
        phi_e,
        gamma_e,
        le,
        ce,
        ke,
        delay,
    }
}

/// One robot's design as the coupled check sees it.
pub(super) struct Setup {
    pub(super) robot: crate::robot::Robot,
    pub(super) el_poles: Vec<Option<super::poles::PoleSet>>,
    pub(super) facts: crate::dynamics::WorkspaceFacts,
    pub(super) models: Vec<AxisModel>,
    specs: Vec<super::axis::AxisSpec>,
    outcomes: Vec<super::axis::AxisOutcome>,
    ctrls: Vec<SampledController>,
    pub(super) sampling: Sampling,
}

/// `robots/NAME.toml` designed as described, optionally with every joint
/// measured on `side` and at another sample time and delay.
pub(super) fn setup(name: &str, side: Option<Measured>, timing: Option<(f64, f64)>) -> Setup {
    let path = std::path::PathBuf::from(format!(
        "{}/../robots/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ));
    let mut robot = crate::robot::load(&path, &crate::robot::FsFiles).expect("shipped robot");
    if let Some(s) = side {
        for j in &mut robot.joints {
            j.drive.measured = s;
        }
    }
    if let Some((ts, delay)) = timing {
        robot.design.sample_time = ts;
        robot.design.delay = delay;
    }
    let facts = crate::dynamics::workspace_facts(&robot).expect("facts");
    let r = super::settings::resolve_settings(&robot, &facts).expect("settings");
    let outcomes = super::design_axes(&robot, &r.models, &r.specs).expect("axes");
    let ctrls = outcomes
        .iter()
        .map(|o| super::independent_controller(o).expect("complete axis"))
        .collect();
    Setup {
        sampling: Sampling {
            ts: robot.design.sample_time,
            delay: robot.design.delay,
        },
        robot,
        el_poles: r.el_poles,
        models: r.models.iter().map(|(_, m)| *m).collect(),
        specs: r.specs,
        facts,
        outcomes,
        ctrls,
    }
}

/// The sampled plant and measurement rows at sample `s`, or at the
/// uncoupled plant (M = diag(M0), dh = 0) with `uncoupled`.
fn plant_at(st: &Setup, s: usize, uncoupled: bool) -> (SampledPlant, Mat, [Vec<Vec<f64>>; 3]) {
    let n = st.models.len();
    let facts = if uncoupled {
        let m = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if i == j { st.models[i].params.m0 } else { 0.0 })
                    .collect()
            })
            .collect();
        [m, vec![vec![0.0; n]; n], vec![vec![0.0; n]; n]]
    } else {
        [
            st.facts.mass_matrices[s].clone(),
            st.facts.gravity_stiffness[s].clone(),
            st.facts.velocity_damping[s].clone(),
        ]
    };
    let drives: Vec<_> = st
        .models
        .iter()
        .map(super::coupled::JointDrive::from)
        .collect();
    let (a, b, cy) = super::coupled::linearised_model(&facts[0], &facts[1], &facts[2], &drives)
        .expect("regular M");
    (SampledPlant::new(&a, &b, st.sampling), cy, facts)
}

pub(super) fn radius(m: &Mat) -> f64 {
    super::spectral::spectral_radius(m).expect("eigenvalues")
}

/// Study A's loop at sample `s`.
fn flat_decoupled(st: &Setup, s: usize, uncoupled: bool) -> f64 {
    let (plant, cy, [m, kg, dv]) = plant_at(st, s, uncoupled);
    let flats: Vec<AxisFlat> = st
        .models
        .iter()
        .map(|m| AxisFlat::new(m, st.sampling.delay))
        .collect();
    let dec = Decoupler::at_sample(&m, &kg, &dv, &st.models);
    let measured: Vec<Measured> = st.models.iter().map(|m| m.measured).collect();
    radius(&decoupled_loop(
        &plant, &cy, &st.ctrls, &flats, &dec, &measured,
    ))
}

/// Study B's loop at sample `s`.
fn chain_decoupled(st: &Setup, ctrls: &[SampledController], s: usize, uncoupled: bool) -> f64 {
    let (plant, cy, [m, kg, dv]) = plant_at(st, s, uncoupled);
    let flats: Vec<AxisFlat> = st
        .models
        .iter()
        .map(|_| chain_flat(st.sampling.delay))
        .collect();
    let mut dec = Decoupler::at_sample(&m, &kg, &dv, &st.models);
    dec.fw = Mat::zeros(st.models.len(), st.models.len());
    let measured = vec![Measured::Link; st.models.len()];
    radius(&decoupled_loop(&plant, &cy, ctrls, &flats, &dec, &measured))
}

/// Study C's loop at sample `s`.
fn model_w(st: &Setup, s: usize, blend: f64) -> f64 {
    let (plant, cy, [m, kg, dv]) = plant_at(st, s, false);
    let flats: Vec<AxisFlat> = st
        .models
        .iter()
        .map(|m| AxisFlat::new(m, st.sampling.delay))
        .collect();
    let w = w_matrix(&m, &kg, &dv, &st.models);
    radius(&model_w_loop(&plant, &cy, &st.ctrls, &flats, &w, blend))
}

/// The independent loop at sample `s` (the coupled check's).
fn independent(st: &Setup, s: usize, uncoupled: bool) -> f64 {
    let (plant, cy, _) = plant_at(st, s, uncoupled);
    radius(&plant.closed_loop(&cy, &st.ctrls))
}

/// M, dh/dq and dh/dq' of `facts` at sample `s` (the linearised arm).
pub(super) fn arm_at(facts: &WorkspaceFacts, s: usize) -> [&[Vec<f64>]; 3] {
    [
        facts.mass_matrices[s].as_slice(),
        facts.gravity_stiffness[s].as_slice(),
        facts.velocity_damping[s].as_slice(),
    ]
}

/// The drives of a changed plant (`None`: the nominal ones), each axis's
/// M0 kept.
pub(super) fn drives_of(st: &Setup, v: Option<&super::tune::PlantVariant>) -> Vec<JointDrive> {
    match v {
        None => st.models.iter().map(JointDrive::from).collect(),
        Some(v) => st
            .models
            .iter()
            .zip(&v.robot.joints)
            .map(|(m, j)| JointDrive::from(&AxisModel::from_drive(m.params.m0, &j.drive)))
            .collect(),
    }
}

/// Issue 13's drive-data changes one at a time (`tune --vary` syntax).
pub(super) const SINGLE_CHANGES: [&str; 9] = [
    "J=0.9",
    "J=1.1",
    "G=0.9",
    "G=1.1",
    "T=0.5",
    "T=2",
    "K=0.8",
    "K=1.2",
    "payload=2",
];

/// Every changed plant of the `tune --vary` boxes `texts`.
pub(super) fn variants_of(st: &Setup, texts: &[&str]) -> Vec<super::tune::PlantVariant> {
    let mut variants = Vec::new();
    for text in texts {
        let vary = super::tune::Vary::parse(text, (0.01, 100.0)).expect("box");
        variants.extend(super::tune::vary_variants(&st.robot, &vary).expect("variants"));
    }
    variants
}

/// Worst radius over the samples, with its sample, and as a decay rate.
pub(super) fn worst(st: &Setup, f: impl Fn(usize) -> f64) -> String {
    let (r, s) = (0..st.facts.mass_matrices.len())
        .map(|s| (f(s), s))
        .fold((0.0f64, 0), |a, b| if b.0 > a.0 { b } else { a });
    format!("{r:.6} ({:.2} rad/s, sample {s})", -r.ln() / st.sampling.ts)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// The study's loops are the coupled check's where they must be: C with
/// nothing replaced is the independent loop at every sample, and A on the
/// uncoupled plant (nothing to compensate, every axis's model exact) is
/// the independent loop there. 1e-9: two eigenvalue computations of
/// differently assembled matrices (the check's own SAME_RADIUS_TOLERANCE).
#[test]
fn study_loops_are_the_coupled_checks_where_nothing_is_compensated() {
    for side in [Measured::Motor, Measured::Link] {
        let st = setup("planar2", Some(side), None);
        for s in (0..st.facts.mass_matrices.len()).step_by(16) {
            let (c, i) = (model_w(&st, s, 0.0), independent(&st, s, false));
            assert!(rel(c, i) < 1e-9, "{side:?} sample {s}: {c} vs {i}");
        }
        let (a, i) = (flat_decoupled(&st, 0, true), independent(&st, 0, true));
        assert!(rel(a, i) < 1e-9, "{side:?} uncoupled: {a} vs {i}");
    }
}

/// Prints the study's figures (docs/design.md): slow (panda, kinova).
#[test]
#[ignore]
fn coupling_compensation_radii() {
    for name in ["planar2", "planar3", "panda", "kinova"] {
        for side in [Measured::Motor, Measured::Link] {
            let st = setup(name, Some(side), None);
            eprintln!(
                "{name} {side:?}: independent {}, A {}",
                worst(&st, |s| independent(&st, s, false)),
                worst(&st, |s| flat_decoupled(&st, s, false))
            );
            if side == Measured::Link {
                let chain: Vec<_> = st
                    .outcomes
                    .iter()
                    .zip(&st.specs)
                    .map(|(o, sp)| chain_controller(&o.model, o.kx.as_ref().expect("kx"), sp))
                    .collect();
                eprintln!(
                    "{name} B: {}, uncoupled plant {}",
                    worst(&st, |s| chain_decoupled(&st, &chain, s, false)),
                    worst(&st, |s| chain_decoupled(&st, &chain, s, true))
                );
            } else {
                for blend in [0.5, 1.0] {
                    eprintln!(
                        "{name} C x{blend}: {}",
                        worst(&st, |s| model_w(&st, s, blend))
                    );
                }
            }
        }
    }
}

/// B on panda's uncoupled plant as the sample time shrinks (no delay):
/// in exact arithmetic the arm with the inverse dynamics is the chain, so
/// the answer would be the chain loops', printed beside it.
#[test]
#[ignore]
fn chain_decoupling_as_ts_shrinks() {
    for ts in [1e-3, 1e-4, 1e-5] {
        let st = setup("panda", Some(Measured::Link), Some((ts, 0.0)));
        let chain: Vec<_> = st
            .outcomes
            .iter()
            .zip(&st.specs)
            .map(|(o, sp)| chain_controller(&o.model, o.kx.as_ref().expect("kx"), sp))
            .collect();
        let (ae, be, ce) = chain_plant();
        let (pc, gc) = zoh_phi_gamma(&ae.block(0, 0, 5, 5), &be.block(0, 0, 5, 1), ts);
        let alone = chain
            .iter()
            .map(|c| {
                radius(&super::axis::sampled_loop(
                    &pc,
                    &gc,
                    &ce.block(0, 0, 1, 5),
                    std::slice::from_ref(c),
                ))
            })
            .fold(0.0f64, f64::max);
        let r = chain_decoupled(&st, &chain, 0, true);
        eprintln!(
            "Ts {ts}: B on the uncoupled plant {r:.6} ({:.2} rad/s); chain loops alone {:.2} rad/s",
            -r.ln() / ts,
            -alone.ln() / ts
        );
    }
}

/// Why B fails, in continuous time on one uncoupled axis (panda's joint 7,
/// resonance 482 rad/s): the inverse dynamics evaluated at the estimate
/// leaves `A5 (z - z^)` in the arm's flat dynamics (A5: the arm's own
/// drift, `-5.6e8 q' - 1.2e8 q'' - 2.3e5 q''' - 505 q''''` there), which an
/// observer of the bare chain does not model: its loop has a mode growing
/// at ~60 rad/s. The same loop with the observer on the chain *with* that
/// drift has exactly the designed poles (separation), so the inverse
/// dynamics and the loop assembly are right and the observer model is
/// what fails. Tolerance 1e-6 of the largest pole: eigenvalues of an
/// 11 x 11 loop whose entries span 1e-10 .. 1e16, balanced.
#[test]
fn a_chain_observer_misses_the_drift_the_inverse_dynamics_leaves() {
    let st = setup("panda", Some(Measured::Link), Some((1e-3, 0.0)));
    let i = 6;
    let m = &st.models[i];
    let one = vec![vec![m.params.m0]];
    let zero = vec![vec![0.0]];
    let drive = [super::coupled::JointDrive::from(m)];
    let (a, b, _) = super::coupled::linearised_model(&one, &zero, &zero, &drive).expect("M > 0");
    let dec = Decoupler::at_sample(&one, &zero, &zero, &st.models[i..=i]);
    // x = X z on this axis, and the drift A5 = -Fz / Fv
    let p = m.params;
    let x_of_z = Mat::from_rows(&[
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, p.m0 / p.k, 0.0, 0.0],
        [0.0, 1.0, 0.0, p.m0 / p.k, 0.0],
        [0.0, p.d, p.m0 + p.j, p.d * p.m0 / p.k, p.j * p.m0 / p.k],
    ]);
    let drift = dec.fz.scale(-1.0 / dec.fv[(0, 0)]);
    let c = char_poly(
        &m.a()
            .sub(&m.b().mul(st.outcomes[i].kx.as_ref().expect("kx"))),
    );
    let ke = Mat::row(&[c[0], c[1], c[2], c[3], c[4], 1.0]);
    let (chain, be, ce) = chain_plant();
    let mut with_drift = chain.clone();
    with_drift.set_block(4, 0, &drift);
    let poles = &st.specs[i].observer;
    // the observer predicts with what the arm does under the command,
    // z^(5) = A5 z^ + Bd u = v; its gain is placed on `gain_model`
    let slowest = |gain_model: &Mat| -> f64 {
        let l = super::place::place_observer(gain_model, &ce, poles).expect("observable");
        // states [x, xi^]: x' = A x + B u, u = Fz xi^_z - Fv ke xi^,
        // xi^' = Ae xi^ + Be v + L (q - xi^_0), v = -ke xi^
        let mut fu = Mat::zeros(1, 6);
        fu.set_block(0, 0, &dec.fz);
        let fu = fu.sub(&dec.fv.mul(&ke));
        let mut lq = Mat::zeros(6, 5);
        lq.set_block(0, 0, &l);
        let mut acl = Mat::zeros(11, 11);
        acl.set_block(0, 0, &a);
        acl.set_block(0, 5, &b.mul(&fu));
        acl.set_block(5, 0, &lq);
        acl.set_block(5, 5, &chain.sub(&be.mul(&ke)).sub(&l.mul(&ce)));
        super::spectral::eigenvalues(&acl)
            .expect("eigenvalues")
            .iter()
            .map(|e| e.re)
            .fold(f64::MIN, f64::max)
    };
    let _ = x_of_z;
    let designed = super::spectral::eigenvalues(
        &m.a()
            .sub(&m.b().mul(st.outcomes[i].kx.as_ref().expect("kx"))),
    )
    .expect("eigenvalues")
    .iter()
    .chain(
        poles
            .to_list()
            .iter()
            .map(|p| super::spectral::C64 { re: p[0], im: p[1] })
            .collect::<Vec<_>>()
            .iter(),
    )
    .map(|e| e.re)
    .fold(f64::MIN, f64::max);
    let bare = slowest(&chain);
    let exact = slowest(&with_drift);
    assert!(bare > 30.0, "the bare chain observer's loop: {bare}");
    assert!(
        (exact - designed).abs() < 1e-6 * 500.0,
        "{exact} vs designed {designed}"
    );
}

/// Study B': B with each axis's observer gain placed on its own sampled
/// arm (the chain with the uncoupled axis's drift A5, which the inverse
/// dynamics evaluated at the estimate leaves), predicting with what the
/// arm does under the held command: `z^- = Phi_d z^ + Gamma_d (v - A5 z^)`.
/// No delay compensation (undelayed only).
fn chain_controller_drift(
    model: &AxisModel,
    kx: &Mat,
    spec: &super::axis::AxisSpec,
) -> SampledController {
    let one = vec![vec![model.params.m0]];
    let zero = vec![vec![0.0]];
    let dec = Decoupler::at_sample(&one, &zero, &zero, std::slice::from_ref(model));
    let drift = dec.fz.scale(-1.0 / dec.fv[(0, 0)]);
    let c = char_poly(&model.a().sub(&model.b().mul(kx)));
    let ke = Mat::row(&[c[0], c[1], c[2], c[3], c[4], 1.0]);
    let (mut ae, be, ce) = chain_plant();
    ae.set_block(4, 0, &drift);
    let (phi_d, gamma_d, gains) =
        super::axis::discrete_observer(&ae, &be, &ce, &spec.observer, spec.ts);
    let (_, le) = gains.expect("observable");
    let mut a5 = Mat::zeros(1, 6);
    a5.set_block(0, 0, &drift);
    SampledController {
        phi_e: phi_d.sub(&gamma_d.mul(&a5)),
        gamma_e: gamma_d,
        le,
        ce,
        ke,
        delay: None,
    }
}

#[test]
#[ignore]
fn drift_observer_radii() {
    for name in ["planar2", "planar3", "panda", "kinova"] {
        let st = setup(name, Some(Measured::Link), Some((1e-3, 0.0)));
        let ctrls: Vec<_> = st
            .outcomes
            .iter()
            .zip(&st.specs)
            .map(|(o, sp)| chain_controller_drift(&o.model, o.kx.as_ref().expect("kx"), sp))
            .collect();
        eprintln!(
            "{name} B' (no delay): {}, uncoupled {}",
            worst(&st, |s| chain_decoupled(&st, &ctrls, s, false)),
            worst(&st, |s| chain_decoupled(&st, &ctrls, s, true))
        );
    }
}
