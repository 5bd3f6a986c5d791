//! The coupled check of DESIGN.md §3 and the mass-matrix check.
//!
//! The per-axis design treats every coupling as an unknown signal n_i. Here
//! the full model (1)-(3) is linearised at rest at each workspace sample q*:
//! ```text
//! M(q*) dq'' + (dh/dq) dq + (dh/dq') dq' + K (dq - dp) = 0
//! J dp'' + D dp' - K (dq - dp) = dm,      T dm' + dm = G du
//! ```
//! (at rest q'' = 0 and the Coriolis terms are quadratic in q', so nothing
//! else survives), discretised by ZOH at Ts and closed with every axis's
//! sampled controller: its current-estimator PI observer fed by that axis's
//! measurement (q_i or p_i) and the applied u_i, and `u_i = -Kx x^ - Kw1
//! w1^`. The reference feedforward `-Kw2 w2^` is left out: the reference
//! observer is driven by r alone, so it is a cascade in front of the loop
//! and changes none of the loop's eigenvalues. The largest spectral radius
//! |z| over the samples, and where it occurs, is the result.
//!
//! With a computation delay 0 < tau <= Ts (`[design] delay`), u(k) computed
//! from y(k) reaches the drive at t_k + tau, so u(k-1) is held on
//! [t_k, t_k + tau): the plant samples to `x+ = Phi x + Gamma_0 u(k) +
//! Gamma_1 u(k-1)` with `Gamma_0 = int_0^(Ts-tau) e^(As) ds B` and
//! `Gamma_1 = e^(A(Ts-tau)) int_0^tau e^(As) ds B`, and the loop gains the
//! n held inputs as states (see [`SampledPlant::closed_loop`]). The
//! controllers are the emitted ones: designed for that delay, they predict
//! with both held inputs and control on the estimate predicted to the
//! instant u acts ([`ControllerDelay`](super::axis::ControllerDelay));
//! undelayed controllers in a delayed plant are the same loop with
//! `Kp = Ke`, `ku = 0`.
//!
//! Cost: per sample an n x n LU, one exponential of a 6n x 6n matrix and
//! the eigenvalues of the 11n x 11n loop matrix: O(n^3) with a constant
//! dominated by the eigenvalues (~25 (11n)^3 flops), so O(S n^3) for S
//! samples; panda (n = 7, S = 256) is about 3e9 flops, measured 0.8 s per
//! controller variant at opt-level 3.

use super::axis::{AxisModel, SampledController, sampled_loop};
use super::dense::{Lu, Mat, balance};
use super::spectral;
use super::zoh::{Kernels, expm_with};
use crate::dynamics::WorkspaceFacts;
use crate::robot::Measured;

/// Drive data of one joint as the full linear model needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointDrive {
    /// K.
    pub k: f64,
    /// J.
    pub j: f64,
    /// D.
    pub d: f64,
    /// T.
    pub t: f64,
    /// G.
    pub g: f64,
    /// Sensor side.
    pub measured: Measured,
}

impl From<&AxisModel> for JointDrive {
    /// The drive of an axis model and the side it is measured on.
    fn from(m: &AxisModel) -> Self {
        JointDrive {
            k: m.params.k,
            j: m.params.j,
            d: m.params.d,
            t: m.params.t,
            g: m.params.g,
            measured: m.measured,
        }
    }
}

/// Result of the coupled check.
#[derive(Clone, Debug, PartialEq)]
pub struct CoupledResult {
    /// Largest spectral radius over the samples.
    pub spectral_radius: f64,
    /// The sample where it occurs.
    pub worst_sample: Vec<f64>,
    /// Its index in the facts.
    pub worst_index: usize,
    /// Number of samples evaluated.
    pub samples: usize,
    /// The computation delay the loop was closed with, in s.
    pub delay: f64,
    /// The RMS of each u_i (V) caused by the declared noise of the measured
    /// positions, at the worst sample ([`super::noise::u_noise_rms`]);
    /// `None` when no measured sensor declares any, or the loop is not
    /// stable.
    pub u_noise_rms: Option<Vec<f64>>,
}

/// The continuous full linear model at rest: (A, B, Cy) with state
/// `[q, q', p, p', m]` stacked by kind; `None` if M is singular.
pub fn linearised_model(
    mass: &[Vec<f64>],
    gravity_stiffness: &[Vec<f64>],
    damping: &[Vec<f64>],
    drives: &[JointDrive],
) -> Option<(Mat, Mat, Mat)> {
    let n = drives.len();
    let m = Mat::from_fn(n, n, |i, j| mass[i][j]);
    let kg = Mat::from_fn(n, n, |i, j| gravity_stiffness[i][j]);
    let dv = Mat::from_fn(n, n, |i, j| damping[i][j]);
    let kd = Mat::diag(&drives.iter().map(|d| d.k).collect::<Vec<_>>());
    let lu = Lu::new(&m);
    if lu.is_singular() {
        return None;
    }
    let minv = |x: &Mat| lu.solve(x);
    let mut a = Mat::zeros(5 * n, 5 * n);
    let mut b = Mat::zeros(5 * n, n);
    let id = Mat::identity(n);
    a.set_block(0, n, &id);
    a.set_block(n, 0, &minv(&kg.add(&kd)).scale(-1.0));
    a.set_block(n, n, &minv(&dv).scale(-1.0));
    a.set_block(n, 2 * n, &minv(&kd));
    a.set_block(2 * n, 3 * n, &id);
    for (i, d) in drives.iter().enumerate() {
        a[(3 * n + i, i)] = d.k / d.j;
        a[(3 * n + i, 2 * n + i)] = -d.k / d.j;
        a[(3 * n + i, 3 * n + i)] = -d.d / d.j;
        a[(3 * n + i, 4 * n + i)] = 1.0 / d.j;
        a[(4 * n + i, 4 * n + i)] = -1.0 / d.t;
        b[(4 * n + i, i)] = d.g / d.t;
    }
    let cy = Mat::from_fn(n, 5 * n, |i, j| {
        let col = match drives[i].measured {
            Measured::Link => i,
            Measured::Motor => 2 * n + i,
        };
        if j == col { 1.0 } else { 0.0 }
    });
    (a.is_finite() && b.is_finite()).then_some((a, b, cy))
}

/// How the loop is sampled: period and computation delay, in s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampling {
    /// Ts.
    pub ts: f64,
    /// tau, 0 <= tau <= Ts.
    pub delay: f64,
}

impl Sampling {
    /// Ts without a computation delay.
    pub fn undelayed(ts: f64) -> Sampling {
        Sampling { ts, delay: 0.0 }
    }
}

/// The full linear plant sampled with a computation delay:
/// `x+ = Phi x + Gamma u(k) + Gamma_held u(k-1)`.
#[derive(Clone, Debug)]
pub struct SampledPlant {
    /// Phi = e^(A Ts).
    pub phi: Mat,
    /// Gamma_0: the input of this period, applied for Ts - tau.
    pub gamma: Mat,
    /// Gamma_1: the input of the period before, held for tau; `None`
    /// without a delay (then the loop is exactly the undelayed one).
    pub gamma_held: Option<Mat>,
}

impl SampledPlant {
    /// ZOH of (A, B) at `sampling`, on the deterministic kernels.
    pub fn new(a: &Mat, b: &Mat, sampling: Sampling) -> SampledPlant {
        SampledPlant::with_kernels(a, b, sampling, Kernels::Deterministic)
    }

    /// ZOH of (A, B) at `sampling` on the given kernels.
    pub fn with_kernels(a: &Mat, b: &Mat, sampling: Sampling, k: Kernels) -> SampledPlant {
        let Sampling { ts, delay } = sampling;
        if delay <= 0.0 {
            let (phi, gamma) = zoh_phi_gamma_with(a, b, ts, k);
            return SampledPlant {
                phi,
                gamma,
                gamma_held: None,
            };
        }
        let (phi_late, gamma) = zoh_phi_gamma_with(a, b, ts - delay, k);
        let (phi_early, gamma_early) = zoh_phi_gamma_with(a, b, delay, k);
        SampledPlant {
            phi: phi_late.mul(&phi_early),
            gamma,
            gamma_held: Some(phi_late.mul(&gamma_early)),
        }
    }

    /// True when neither the plant nor a controller has a delay: then the
    /// loop is [`sampled_loop`]'s, without the held inputs as states.
    pub fn is_undelayed(&self, ctrls: &[SampledController]) -> bool {
        self.gamma_held.is_none() && ctrls.iter().all(|c| c.delay.is_none())
    }

    /// The sampled closed loop with one [`SampledController`] per input.
    /// Without a delay in the plant or the controllers it is
    /// [`sampled_loop`] (states `[x, xi^_1, ..]`); otherwise the states are
    /// `[x, u(k-1), xi^_1, ..]` and, with `u_i(k) = -Kp_i xi^_i - ku_i
    /// u_i(k-1)` (Kp = Ke, ku = 0 for an undelayed controller),
    /// ```text
    /// x+      = Phi x + Gamma_0 u(k) + Gamma_1 u(k-1)
    /// u(k-1)+ = u(k)
    /// xi^_i+  = (I - Le Ce)(Phi_e xi^_i + Gn_i u_i(k) + Gh_i u_i(k-1)) + Le Cy_i x+
    /// ```
    /// (Gn = Gamma_e, Gh = 0 for an undelayed controller: it predicts with
    /// the u it computed over the whole period, as the emitted step does).
    pub fn closed_loop(&self, cy: &Mat, ctrls: &[SampledController]) -> Mat {
        if self.is_undelayed(ctrls) {
            return sampled_loop(&self.phi, &self.gamma, cy, ctrls);
        }
        let nx = self.phi.rows();
        let nu = ctrls.len();
        let mut offsets = Vec::with_capacity(nu);
        let mut at = nx + nu;
        for c in ctrls {
            offsets.push(at);
            at += c.phi_e.rows();
        }
        // u(k) as a row over the loop state, per input
        let u_rows: Vec<Mat> = ctrls
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let mut row = Mat::zeros(1, at);
                let (kp, ku) = match &c.delay {
                    Some(d) => (&d.kp, d.ku),
                    None => (&c.ke, 0.0),
                };
                row.set_block(0, offsets[i], &kp.scale(-1.0));
                row[(0, nx + i)] = -ku;
                row
            })
            .collect();
        let mut m = Mat::zeros(at, at);
        // x+ = Phi x + Gamma_1 u(k-1) + Gamma_0 u(k); u_j(k) reaches only
        // controller j's block and u_j(k-1), so each entry gets one product
        let mut x_next = Mat::zeros(nx, at);
        x_next.set_block(0, 0, &self.phi);
        if let Some(held) = &self.gamma_held {
            x_next.set_block(0, nx, held);
        }
        for (j, row) in u_rows.iter().enumerate() {
            let ne = ctrls[j].phi_e.rows();
            let cols = (offsets[j]..offsets[j] + ne).chain([nx + j]);
            for c in cols {
                let rc = row[(0, c)];
                for r in 0..nx {
                    x_next[(r, c)] += self.gamma[(r, j)] * rc;
                }
            }
        }
        m.set_block(0, 0, &x_next);
        // Le_i Cy_i x+ through Cy x+ (Cy selects one state per axis)
        let cy_next = cy.mul(&x_next);
        for (i, ci) in ctrls.iter().enumerate() {
            // the held input of the next period is this period's u_i
            m.set_block(nx + i, 0, &u_rows[i]);
            let ne = ci.phi_e.rows();
            let (now, held) = match &ci.delay {
                Some(d) => (d.gamma_now.clone(), Some(&d.gamma_held)),
                None => (ci.gamma_e.clone(), None),
            };
            let mut predicted = now.mul(&u_rows[i]);
            let mut phi_rows = Mat::zeros(ne, at);
            phi_rows.set_block(0, offsets[i], &ci.phi_e);
            predicted = predicted.add(&phi_rows);
            if let Some(h) = held {
                let mut hold = Mat::zeros(ne, at);
                hold.set_block(0, nx + i, h);
                predicted = predicted.add(&hold);
            }
            let p = Mat::identity(ne).sub(&ci.le.mul(&ci.ce));
            let rows = p
                .mul(&predicted)
                .add(&ci.le.mul(&cy_next.block(i, 0, 1, at)));
            m.set_block(offsets[i], 0, &rows);
        }
        m
    }
}

/// ZOH of (A, B) without the delta-operator block: (Phi, Gamma), on the
/// deterministic kernels.
pub fn zoh_phi_gamma(a: &Mat, b: &Mat, ts: f64) -> (Mat, Mat) {
    zoh_phi_gamma_with(a, b, ts, Kernels::Deterministic)
}

/// [`zoh_phi_gamma`] on the given kernels. On [`Kernels::Fast`] the block
/// matrix is balanced first (`e^X = D e^(D^-1 X D) D^-1`, D a diagonal of
/// powers of two, exact): the full model's `M^-1 K Ts` entries make the
/// 1-norm of X far larger than its eigenvalues, and scaling and squaring
/// costs one squaring per doubling of the norm. Balanced, the exponential
/// is also more accurate on stiff models (docs/scale.md: 5e-15 against
/// 5e-7 unbalanced on a 48 000 rad/s drive).
pub fn zoh_phi_gamma_with(a: &Mat, b: &Mat, ts: f64, k: Kernels) -> (Mat, Mat) {
    let (n, m) = (a.rows(), b.cols());
    let mut big = Mat::zeros(n + m, n + m);
    big.set_block(0, 0, &a.scale(ts));
    big.set_block(0, n, &b.scale(ts));
    let e = match k {
        Kernels::Deterministic => expm_with(&big, k),
        Kernels::Fast => {
            let d = balance(&big);
            let scaled = Mat::from_fn(n + m, n + m, |i, j| big[(i, j)] * d[j] / d[i]);
            let e = expm_with(&scaled, k);
            Mat::from_fn(n + m, n + m, |i, j| e[(i, j)] * d[i] / d[j])
        }
    };
    (e.block(0, 0, n, n), e.block(0, n, n, m))
}

/// Spectral radius of the sampled closed loop at one sample.
pub fn sample_radius(
    mass: &[Vec<f64>],
    gravity_stiffness: &[Vec<f64>],
    damping: &[Vec<f64>],
    drives: &[JointDrive],
    ctrls: &[SampledController],
    sampling: Sampling,
) -> Option<f64> {
    sample_radii_of_variants(mass, gravity_stiffness, damping, drives, &[ctrls], sampling)
        .pop()
        .flatten()
}

/// The spectral radius of every variant's sampled closed loop at one
/// sample: the sampled plant (the exponential, most of the cost besides the
/// eigenvalues) is computed once for all of them, on the fast kernels (the
/// radii come from faer's eigenvalues, CPU-dependent in their last bits
/// already; docs/design.md, "Determinism").
pub fn sample_radii_of_variants(
    mass: &[Vec<f64>],
    gravity_stiffness: &[Vec<f64>],
    damping: &[Vec<f64>],
    drives: &[JointDrive],
    variants: &[&[SampledController]],
    sampling: Sampling,
) -> Vec<Option<f64>> {
    let Some((a, b, cy)) = linearised_model(mass, gravity_stiffness, damping, drives) else {
        return vec![None; variants.len()];
    };
    let plant = SampledPlant::with_kernels(&a, &b, sampling, Kernels::Fast);
    variants
        .iter()
        .map(|ctrls| spectral::spectral_radius(&plant.closed_loop(&cy, ctrls)))
        .collect()
}

/// The spectral radius of every variant at every sample: `[sample][variant]`.
/// The samples are independent, so they are spread over the available
/// cores, each worker taking the next untaken sample; each radius is
/// computed by the same sequential code whatever the thread count or
/// order, and the caller reduces them in sample order, so the result does
/// not depend on either.
fn sample_radii(
    facts: &WorkspaceFacts,
    drives: &[JointDrive],
    variants: &[&[SampledController]],
    sampling: Sampling,
) -> Vec<Vec<Option<f64>>> {
    let count = facts.mass_matrices.len();
    let one = |s: usize| -> Vec<Option<f64>> {
        match (
            facts.mass_matrices.get(s),
            facts.gravity_stiffness.get(s),
            facts.velocity_damping.get(s),
        ) {
            (Some(mass), Some(kg), Some(dv)) => {
                sample_radii_of_variants(mass, kg, dv, drives, variants, sampling)
            }
            _ => vec![None; variants.len()],
        }
    };
    map_on_cores(count, 16, one)
}

/// `(0..count).map(f)` on the available cores (up to 8), each worker taking
/// the next index not yet taken (work of uneven cost, as the samples' QR
/// sweeps to convergence are, keeps every core busy; contiguous halves had
/// kept 1.5 of 2 cores busy on the 120-joint chain's check). Sequential
/// below `min_parallel` items or on one core. The results are in index
/// order whatever the schedule; a worker's panic is re-raised.
pub(crate) fn map_on_cores<T: Send>(
    count: usize,
    min_parallel: usize,
    f: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8)
        .min(count.max(1));
    if threads == 1 || count < min_parallel {
        return (0..count).map(f).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<Option<T>> = (0..count).map(|_| None).collect();
    std::thread::scope(|scope| {
        let (f, next) = (&f, &next);
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(move || {
                    let mut done = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= count {
                            return done;
                        }
                        done.push((k, f(k)));
                    }
                })
            })
            .collect();
        for w in workers {
            let done = w.join().unwrap_or_else(|e| std::panic::resume_unwind(e));
            for (k, v) in done {
                out[k] = Some(v);
            }
        }
    });
    // every index below `count` was taken by exactly one worker
    out.into_iter().flatten().collect()
}

/// Relative tolerance of [`same_feedback`] on Markov parameters (the
/// largest difference over the largest parameter). The two variants'
/// sampled control sequences agree to ~4e-13 of max |u| (docs/design.md,
/// "Reverse linearization"); their Markov parameters, powers of F up to
/// k = 15 spanning 1e5 .. 3e20, agree to 1e-8 at worst (measured on the
/// 7-joint scale chain, 6e-12 on spong1): 1e-6 leaves that rounding two
/// decades, and a different controller differs in its leading digits. A
/// false "same" would still have to pass the radius test of
/// [`coupled_check_variants`].
pub const SAME_FEEDBACK_TOLERANCE: f64 = 1e-6;

/// A sampled controller as a system from its measurement to its command:
/// state `s = [xi^, u(k-1)]`, `s(k+1) = F s(k) + E y(k+1)`, `u(k) = H s(k)`
/// ([`SampledPlant::closed_loop`]'s equations; without a delay `u(k-1)` is
/// a state nothing reads).
fn realization(c: &SampledController) -> (Mat, Mat, Mat) {
    let ne = c.phi_e.rows();
    let (kp, ku, now, held) = match &c.delay {
        Some(d) => (&d.kp, d.ku, &d.gamma_now, Some(&d.gamma_held)),
        None => (&c.ke, 0.0, &c.gamma_e, None),
    };
    let p = Mat::identity(ne).sub(&c.le.mul(&c.ce));
    let mut h = Mat::zeros(1, ne + 1);
    h.set_block(0, 0, &kp.scale(-1.0));
    h[(0, ne)] = -ku;
    let mut f = Mat::zeros(ne + 1, ne + 1);
    f.set_block(0, 0, &p.mul(&c.phi_e));
    if let Some(g) = held {
        f.set_block(0, ne, &p.mul(g));
    }
    let mut input = Mat::zeros(ne + 1, 1);
    input.set_block(0, 0, &p.mul(now));
    input[(ne, 0)] = 1.0;
    let f = f.add(&input.mul(&h));
    let mut e = Mat::zeros(ne + 1, 1);
    e.set_block(0, 0, &c.le);
    (f, e, h)
}

/// True where two sets of per-axis controllers have the same transfer
/// function y_i -> u_i on every axis: equal Markov parameters `H F^k E`, k =
/// 0 .. 2 dim + 1, within [`SAME_FEEDBACK_TOLERANCE`] of their largest.
///
/// Why it matters: the closed loop of a plant with controllers has the
/// eigenvalues of the loop closed with minimal realizations, plus the
/// hidden (uncontrollable or unobservable) modes of each realization, which
/// do not depend on the plant. Two realizations of one transfer function
/// share the first part at every sample, so their coupled loops can differ
/// only by a fixed set of hidden modes ([`coupled_check_variants`] uses
/// this; the PI-observer and reverse-linearization variants are one
/// controller, docs/design.md).
pub fn same_feedback(a: &[SampledController], b: &[SampledController]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    for (ca, cb) in a.iter().zip(b) {
        let (fa, ea, ha) = realization(ca);
        let (fb, eb, hb) = realization(cb);
        let count = 2 * fa.rows().max(fb.rows()) + 2;
        let (mut xa, mut xb) = (ea, eb);
        let (mut scale, mut diff) = (0.0f64, 0.0f64);
        for _ in 0..count {
            let (ma, mb) = (ha.mul(&xa)[(0, 0)], hb.mul(&xb)[(0, 0)]);
            scale = scale.max(ma.abs());
            diff = diff.max((ma - mb).abs());
            xa = fa.mul(&xa);
            xb = fb.mul(&xb);
        }
        if !(scale.is_finite() && diff <= SAME_FEEDBACK_TOLERANCE * scale) {
            return false;
        }
    }
    true
}

/// Relative tolerance on the spectral radius of [`coupled_check_variants`]:
/// two realizations of the same controllers give the same radius up to the
/// rounding of two eigenvalue computations (6e-13 measured on spong1); a
/// hidden mode that matters moves it by far more.
pub const SAME_RADIUS_TOLERANCE: f64 = 1e-9;

/// The coupled check of the independent controllers and, where every axis
/// has one, of the reverse-linearization controllers: (independent,
/// reverse).
///
/// Where the two are the same controller on every axis
/// ([`same_feedback`]), their loops differ at most by hidden modes that do
/// not depend on the sample: rho_ind(s) = max(rho_c(s), h_ind) and
/// rho_rev(s) = max(rho_c(s), h_rev). Then if the reverse loop's radius at
/// the independent loop's worst sample s* equals rho_ind(s*), it is the
/// reverse loop's largest radius too (h_rev <= rho_rev(s*) = max_s
/// rho_ind(s) >= max_s rho_c(s)), and s* is where it occurs: one sample
/// instead of every sample (half the check's cost). Otherwise, and where
/// the controllers differ, the reverse loop is evaluated at every sample
/// (both variants in one pass where possible).
pub fn coupled_check_variants(
    facts: &WorkspaceFacts,
    drives: &[JointDrive],
    independent: Option<(&[SampledController], &[f64])>,
    reverse: Option<&[SampledController]>,
    sampling: Sampling,
) -> (Option<CoupledResult>, Option<CoupledResult>) {
    if let (Some((ind, variances)), Some(rev)) = (independent, reverse)
        && same_feedback(ind, rev)
    {
        let ind_result = coupled_check(facts, drives, ind, sampling, variances);
        let shared = ind_result.as_ref().and_then(|r| {
            let _coupled = crate::timings::span(crate::timings::Phase::CoupledCheck);
            let s = r.worst_index;
            let at = sample_radius(
                facts.mass_matrices.get(s)?,
                facts.gravity_stiffness.get(s)?,
                facts.velocity_damping.get(s)?,
                drives,
                rev,
                sampling,
            )?;
            let same = (at - r.spectral_radius).abs() <= SAME_RADIUS_TOLERANCE * r.spectral_radius;
            same.then(|| CoupledResult {
                spectral_radius: at,
                u_noise_rms: None,
                ..r.clone()
            })
        });
        let rev_result = shared.or_else(|| coupled_check(facts, drives, rev, sampling, &[]));
        return (ind_result, rev_result);
    }
    let mut variants = Vec::new();
    if let Some((ctrls, variances)) = independent {
        variants.push(LoopVariant { ctrls, variances });
    }
    if let Some(ctrls) = reverse {
        variants.push(LoopVariant {
            ctrls,
            variances: &[],
        });
    }
    let mut results = coupled_checks(facts, drives, &variants, sampling).into_iter();
    let ind_result = independent.and_then(|_| results.next().flatten());
    let rev_result = reverse.and_then(|_| results.next().flatten());
    (ind_result, rev_result)
}

/// One controller variant of [`coupled_checks`]: a controller per axis and
/// the noise variance of every axis's measured position (0: ideal; empty:
/// no command-noise evaluation).
#[derive(Clone, Copy, Debug)]
pub struct LoopVariant<'a> {
    /// The sampled controllers, joint order.
    pub ctrls: &'a [SampledController],
    /// The measured positions' noise variances.
    pub variances: &'a [f64],
}

/// The coupled check over all samples; `None` without samples or when a
/// sample's loop could not be evaluated (singular M, failed eigenvalues).
/// `variances[i]` is the noise variance of axis i's measured position
/// (0: ideal); where one is positive the command noise is evaluated at the
/// worst sample.
pub fn coupled_check(
    facts: &WorkspaceFacts,
    drives: &[JointDrive],
    ctrls: &[SampledController],
    sampling: Sampling,
    variances: &[f64],
) -> Option<CoupledResult> {
    coupled_checks(facts, drives, &[LoopVariant { ctrls, variances }], sampling)
        .pop()
        .flatten()
}

/// [`coupled_check`] of several controller variants on the same plant:
/// every sample's sampled plant is computed once for all of them.
pub fn coupled_checks(
    facts: &WorkspaceFacts,
    drives: &[JointDrive],
    variants: &[LoopVariant<'_>],
    sampling: Sampling,
) -> Vec<Option<CoupledResult>> {
    let _coupled = crate::timings::span(crate::timings::Phase::CoupledCheck);
    let ctrls: Vec<&[SampledController]> = variants.iter().map(|v| v.ctrls).collect();
    let radii = sample_radii(facts, drives, &ctrls, sampling);
    variants
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let column = radii.iter().map(|at| at.get(k).copied().flatten());
            variant_result(facts, drives, v, sampling, column)
        })
        .collect()
}

/// One variant's result from its radius at every sample.
fn variant_result(
    facts: &WorkspaceFacts,
    drives: &[JointDrive],
    variant: &LoopVariant<'_>,
    sampling: Sampling,
    radii: impl Iterator<Item = Option<f64>>,
) -> Option<CoupledResult> {
    let LoopVariant { ctrls, variances } = *variant;
    let mut worst: Option<(f64, usize)> = None;
    for (s, r) in radii.enumerate() {
        let r = r?;
        if worst.is_none_or(|(w, _)| r > w) {
            worst = Some((r, s));
        }
    }
    let (spectral_radius, worst_index) = worst?;
    let u_noise_rms = if variances.iter().any(|v| *v > 0.0) && spectral_radius < 1.0 {
        let (a, b, cy) = linearised_model(
            facts.mass_matrices.get(worst_index)?,
            facts.gravity_stiffness.get(worst_index)?,
            facts.velocity_damping.get(worst_index)?,
            drives,
        )?;
        let plant = SampledPlant::new(&a, &b, sampling);
        super::noise::u_noise_rms(&plant, &cy, ctrls, variances)
    } else {
        None
    };
    Some(CoupledResult {
        u_noise_rms,
        delay: sampling.delay,
        spectral_radius,
        worst_sample: facts.samples.get(worst_index).cloned().unwrap_or_default(),
        worst_index,
        samples: facts.mass_matrices.len(),
    })
}

/// Positive definiteness of M(q) at every sample by Cholesky: `Ok(())` or
/// the sample index and the joints whose pivots degenerate (pivot below
/// 1e-12 times the largest diagonal entry, or negative).
pub fn mass_matrix_check(facts: &WorkspaceFacts) -> Result<(), (usize, Vec<usize>)> {
    for (s, m) in facts.mass_matrices.iter().enumerate() {
        let n = m.len();
        let scale = (0..n).fold(0.0f64, |a, i| a.max(m[i][i].abs()));
        let mut l = vec![vec![0.0; n]; n];
        let mut bad = Vec::new();
        for j in 0..n {
            let mut d = m[j][j];
            for x in &l[j][..j] {
                d -= x * x;
            }
            if d.is_nan() || d <= 1e-12 * scale || !d.is_finite() {
                bad.push(j);
                continue;
            }
            let dj = d.sqrt();
            l[j][j] = dj;
            for i in j + 1..n {
                let mut v = m[i][j];
                for (a, b) in l[i][..j].iter().zip(&l[j][..j]) {
                    v -= a * b;
                }
                l[i][j] = v / dj;
            }
        }
        if !bad.is_empty() {
            return Err((s, bad));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::map_on_cores;

    #[test]
    fn work_on_cores_comes_back_in_index_order() {
        // uneven cost, so workers interleave; the result is (0..n).map(f)
        let f = |k: usize| -> u64 {
            let spin = if k.is_multiple_of(7) { 20_000 } else { 10 };
            (0..spin).fold(k as u64, |a, i| a.wrapping_mul(31).wrapping_add(i)) % 1000
                + 1000 * k as u64
        };
        let want: Vec<u64> = (0..257).map(f).collect();
        assert_eq!(map_on_cores(257, 2, f), want);
        assert_eq!(map_on_cores(5, 16, f), (0..5).map(f).collect::<Vec<_>>());
        assert!(map_on_cores(0, 1, f).is_empty());
    }

    #[test]
    #[should_panic(expected = "boom")]
    fn a_workers_panic_is_raised() {
        map_on_cores(64, 2, |k| if k == 40 { panic!("boom") } else { k });
    }
}
