//! The per-axis design of Section 5: model (47)-(51), the state feedback
//! K_x, the PI observer (25), the reference observer (55), K_w from the
//! regulator equations, the sampled-time observers and the
//! reverse-linearization variant of Section 4.1.
//!
//! Pure numerics on one axis: no settings, no defaults, no messages (those
//! are in [`super`]). The axis state is `x = [q q' p p' m]`, the extended
//! state of the PI observer `[x, w1]`, the reference model state
//! `w2 = [r r' r'' r''' r'''' r^(5)]`.

use crate::robot::{ControllerDomain, Drive, Measured};

use super::care::{CareError, CareSolution, solve_care};
use super::checks::{self, Condition22, RankPair, Ranks11, Staircase};
use super::coupled::{SampledPlant, Sampling};
use super::dense::{Lu, Mat};
use super::place::{PlaceError, place_observer, place_observer_discrete, place_poles};
use super::poles::PoleSet;
use super::regulator::{AxisParams, RegulatorProblem, RegulatorSolution};
use super::spectral::{self, C64};
use super::zoh::{Zoh, expm, zoh};

/// One axis of model (49) with its sensor side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisModel {
    /// M0, K, J, D, T, G.
    pub params: AxisParams,
    /// y = q (link) or y = p (motor).
    pub measured: Measured,
}

impl AxisModel {
    /// The axis of a joint's drive (K, J, D, T, G and the sensor side) with
    /// the link inertia `m0`.
    pub fn from_drive(m0: f64, drive: &Drive) -> AxisModel {
        AxisModel {
            params: AxisParams {
                m0,
                k: drive.stiffness,
                j: drive.motor_inertia,
                d: drive.motor_damping,
                t: drive.time_constant,
                g: drive.gain,
            },
            measured: drive.measured,
        }
    }

    /// A of (49).
    pub fn a(&self) -> Mat {
        let AxisParams { m0, k, j, d, t, .. } = self.params;
        Mat::from_rows(&[
            [0.0, 1.0, 0.0, 0.0, 0.0],
            [-k / m0, 0.0, k / m0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0, 0.0],
            [k / j, 0.0, -k / j, -d / j, 1.0 / j],
            [0.0, 0.0, 0.0, 0.0, -1.0 / t],
        ])
    }

    /// N of (49).
    pub fn n(&self) -> Mat {
        Mat::col(&[0.0, -1.0 / self.params.m0, 0.0, 0.0, 0.0])
    }

    /// B of (49).
    pub fn b(&self) -> Mat {
        Mat::col(&[0.0, 0.0, 0.0, 0.0, self.params.g / self.params.t])
    }

    /// C: e1^T (link side) or e3^T (motor side).
    pub fn c(&self) -> Mat {
        match self.measured {
            Measured::Link => Mat::row(&[1.0, 0.0, 0.0, 0.0, 0.0]),
            Measured::Motor => Mat::row(&[0.0, 0.0, 1.0, 0.0, 0.0]),
        }
    }

    /// F of (51).
    pub fn f(&self) -> Mat {
        Mat::row(&[-1.0, 0.0, 0.0, 0.0, 0.0])
    }

    /// The resonance `sqrt(K (1/M0 + 1/J))` (rad/s).
    pub fn resonance(&self) -> f64 {
        let p = self.params;
        (p.k * (1.0 / p.m0 + 1.0 / p.j)).sqrt()
    }
}

/// W2 of (54): the 6x6 shift.
pub fn w2() -> Mat {
    Mat::from_fn(6, 6, |i, j| if j == i + 1 { 1.0 } else { 0.0 })
}

/// H2 of (53).
pub fn h2() -> Mat {
    Mat::row(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
}

/// How K_x is designed.
#[derive(Clone, Debug, PartialEq)]
pub enum KxDesign {
    /// Pole placement.
    Place(PoleSet),
    /// LQR with diagonal Q and scalar R.
    Lqr {
        /// diag Q.
        q: [f64; 5],
        /// R.
        r: f64,
    },
}

/// What the axis design needs besides the model.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisSpec {
    /// K_x design.
    pub kx: KxDesign,
    /// 6 poles of the PI observer (also of the reverse-linearization observer).
    pub observer: PoleSet,
    /// 6 poles of the reference observer.
    pub reference: PoleSet,
    /// Sample time Ts (s).
    pub ts: f64,
    /// Computation delay tau (s), 0 <= tau <= Ts: u(k) reaches the drive at
    /// t_k + tau; with tau > 0 the controller compensates it (see
    /// [`AxisDelay`]).
    pub delay: f64,
    /// Instead of placing `observer`: the PI observer as the steady-state
    /// Kalman filter of the measured sensor (then `observer` is not used
    /// and there is no reverse-linearization variant).
    pub kalman: Option<KalmanObserver>,
    /// Where K_x and the regulator equations are solved: on (49) or on
    /// its zero-order-hold model at `ts` ([`design_kx_discrete`],
    /// [`axis_regulator_discrete`]).
    pub domain: ControllerDomain,
}

/// The noise model of a Kalman PI observer: the coupling torque's internal
/// model w1 (the 6th state of the extended plant) is a random walk of
/// intensity `disturbance_noise` (N m / sqrt(s)), the measured position
/// carries white noise of `variance` (rad^2 or m^2, per sample).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KalmanObserver {
    /// sigma_w.
    pub disturbance_noise: f64,
    /// The sensor's variance (floored by the caller).
    pub variance: f64,
}

impl KalmanObserver {
    /// The continuous gain L (from the dual CARE with Qc = sigma_w^2 e6
    /// e6', Rc = variance Ts) and the sampled current-estimator gain Le
    /// (from the filter Riccati equation with Qd = Qc Ts, R = variance).
    fn gains(&self, ae: &Mat, ce: &Mat, phi_e: &Mat, ts: f64) -> Option<(Mat, Mat)> {
        let n = ae.rows();
        let s2 = self.disturbance_noise * self.disturbance_noise;
        let qc = Mat::from_fn(n, n, |i, j| if i == n - 1 && j == n - 1 { s2 } else { 0.0 });
        let rc = Mat::row(&[self.variance * ts]);
        let l = super::care::solve_care(&ae.t(), &ce.t(), &qc, &rc)
            .ok()
            .map(|c| c.k.t())?;
        let p = super::estimator::filter_riccati(
            phi_e,
            ce,
            &qc.scale(ts),
            &Mat::row(&[self.variance]),
        )?;
        let s = ce.mul(&p).mul(&ce.t())[(0, 0)] + self.variance;
        let le = p.mul(&ce.t()).scale(1.0 / s);
        (l.is_finite() && le.is_finite()).then_some((l, le))
    }
}

/// Why an axis design failed because of its settings (an input error).
#[derive(Clone, Debug, PartialEq)]
pub enum AxisError {
    /// LQR has no stabilizing solution.
    Lqr(CareError),
    /// Pole placement failed although (33) held (should not happen).
    Place(PlaceError),
    /// The discrete Riccati equation of a `controller_domain = "discrete"`
    /// LQR design did not converge to a stabilizing solution.
    DiscreteLqr,
}

/// The structural checks of one axis.
#[derive(Clone, Debug)]
pub struct AxisChecks {
    /// (11).
    pub ranks: Ranks11,
    /// (13).
    pub matching: RankPair,
    /// (22).
    pub reverse_linearization: Condition22,
    /// (26).
    pub observability: Staircase,
    /// (33).
    pub controllability: Staircase,
    /// (38).
    pub compensability: RankPair,
    /// Observability of the reverse-linearization extended system (A, B; 0, 0).
    pub reverse_observability: Staircase,
    /// (30): C N = 0.
    pub cn_zero: bool,
}

/// How an axis's controller compensates a computation delay tau > 0. The
/// extended plant samples to `xi+ = Phi_e xi + Gamma_now u(k) +
/// Gamma_held u(k-1)` (u(k-1) held for tau, u(k) for Ts - tau); the current
/// estimator predicts with both, and the control predicts the estimate to
/// the instant u(k) is applied, `xi(t_k + tau) = Phi_tau xi^ + Gamma_tau
/// u(k-1)`: `u(k) = -Ke (Phi_tau xi^ + Gamma_tau u(k-1)) - Kw2 Phi_r_tau
/// rho^`. On the nominal axis the loop then has the undelayed design's
/// poles (and tau-many zeros).
#[derive(Clone, Debug)]
pub struct AxisDelay {
    /// tau (s).
    pub delay: f64,
    /// Gamma_now = int_0^(Ts-tau) e^(Ae s) ds Be (6x1).
    pub gamma_now: Mat,
    /// Gamma_held = e^(Ae (Ts-tau)) int_0^tau e^(Ae s) ds Be (6x1).
    pub gamma_held: Mat,
    /// Phi_tau = e^(Ae tau) (6x6).
    pub phi_tau: Mat,
    /// Gamma_tau = int_0^tau e^(Ae s) ds Be (6x1).
    pub gamma_tau: Mat,
    /// e^(W2 tau) (6x6), the reference model over the delay.
    pub phi_r_tau: Mat,
}

impl AxisDelay {
    /// The delay data of the extended plant (Ae, Be) and the reference
    /// model at Ts, tau (tau > 0).
    pub fn new(ae: &Mat, be: &Mat, ts: f64, delay: f64) -> AxisDelay {
        let (phi_late, gamma_now) = super::coupled::zoh_phi_gamma(ae, be, ts - delay);
        let (phi_tau, gamma_tau) = super::coupled::zoh_phi_gamma(ae, be, delay);
        AxisDelay {
            delay,
            gamma_held: phi_late.mul(&gamma_tau),
            gamma_now,
            phi_tau,
            gamma_tau,
            phi_r_tau: expm(&w2().scale(delay)),
        }
    }

    /// The controller's delay terms for feedback row `ke`.
    pub fn controller(&self, ke: &Mat) -> ControllerDelay {
        ControllerDelay {
            gamma_now: self.gamma_now.clone(),
            gamma_held: self.gamma_held.clone(),
            kp: ke.mul(&self.phi_tau),
            ku: ke.mul(&self.gamma_tau)[(0, 0)],
        }
    }
}

/// Sampled-time data of one axis.
#[derive(Clone, Debug)]
pub struct AxisDiscrete {
    /// Ts.
    pub ts: f64,
    /// Phi (5x5).
    pub phi: Mat,
    /// Gamma (5x1).
    pub gamma: Mat,
    /// Phi_e (6x6) of the extended plant [x, w1].
    pub phi_e: Mat,
    /// Gamma_e (6x1).
    pub gamma_e: Mat,
    /// Predictor gain Ld (6x1), eig(Phi_e - Ld C_e) = exp(s Ts).
    pub ld: Option<Mat>,
    /// Current-estimator gain Le = Phi_e^-1 Ld.
    pub le: Option<Mat>,
    /// Phi_r = expm(W2 Ts).
    pub phi_r: Mat,
    /// Reference predictor gain.
    pub ldr: Mat,
    /// Reference current-estimator gain Lr = Phi_r^-1 Ldr.
    pub lr: Mat,
    /// The delay compensation (`None` without a delay).
    pub delay: Option<AxisDelay>,
}

/// The reverse-linearization variant (Section 4.1) where (22) holds.
#[derive(Clone, Debug)]
pub struct ReverseLinearization {
    /// Continuous observer gain L (6x1) on `([[A, B], [0, 0]], [C 0])`.
    pub l: Mat,
    /// K_x (the same design of (15)).
    pub kx: Mat,
    /// Phi of the extended plant `[[A, B], [0, 0]]`.
    pub phi_e: Mat,
    /// Gamma of the extended plant.
    pub gamma_e: Mat,
    /// Predictor gain.
    pub ld: Mat,
    /// Current-estimator gain.
    pub le: Mat,
    /// The delay compensation of its plant (`None` without a delay).
    pub delay: Option<AxisDelay>,
}

/// Everything computed for one axis; `None` where a fatal check made an
/// entry uncomputable.
#[derive(Clone, Debug)]
pub struct AxisOutcome {
    /// The model.
    pub model: AxisModel,
    /// The checks.
    pub checks: AxisChecks,
    /// K_x (1x5), `None` when (33) fails.
    pub kx: Option<Mat>,
    /// The CARE solution when K_x is LQR.
    pub care: Option<CareSolution>,
    /// PI observer gain [Lx; Lw] (6x1), `None` when (26) fails.
    pub l: Option<Mat>,
    /// Reference observer gain L_w2 (6x1).
    pub lw2: Mat,
    /// (X, [Kw1 Kw2]) with X = [X1 | X2] (5x7), `None` when (33) or (38) fails.
    pub regulator: Option<RegulatorSolution>,
    /// Sampled-time data.
    pub discrete: AxisDiscrete,
    /// Eigenvalues of (41) (continuous), sorted.
    pub eig41: Option<Vec<C64>>,
    /// Eigenvalues of the sampled loop, sorted.
    pub eig41_discrete: Option<Vec<C64>>,
    /// The reverse-linearization variant where (22) holds.
    pub reverse: Option<ReverseLinearization>,
}

impl AxisOutcome {
    /// Kw1 (scalar).
    pub fn kw1(&self) -> Option<f64> {
        self.regulator.as_ref().map(|r| r.kw[(0, 0)])
    }

    /// Kw2 (1x6).
    pub fn kw2(&self) -> Option<Mat> {
        self.regulator.as_ref().map(|r| r.kw.block(0, 1, 1, 6))
    }
}

/// Runs the checks of one axis.
pub fn axis_checks(model: &AxisModel) -> AxisChecks {
    let (a, b, c, n, f) = (model.a(), model.b(), model.c(), model.n(), model.f());
    let one = Mat::row(&[1.0]);
    let zero = Mat::row(&[0.0]);
    AxisChecks {
        ranks: checks::structural_ranks(&n, &b, &c),
        matching: checks::matching_condition(&b, &n),
        reverse_linearization: checks::reverse_linearization_condition(&a, &b, &c, &n),
        observability: checks::extended_observability(&a, &n, &one, &zero, &c),
        controllability: checks::controllability(&a, &b),
        compensability: checks::compensability(&a, &b, &f, &zero, &n),
        reverse_observability: checks::extended_observability(&a, &b, &one, &zero, &c),
        cn_zero: c.mul(&n).max_abs() == 0.0,
    }
}

/// The extended plant of the PI observer: `([[A, N], [0, 0]], [B; 0], [C 0])`.
pub fn extended_plant(model: &AxisModel) -> (Mat, Mat, Mat) {
    let (ae, ce) = checks::extended_system(
        &model.a(),
        &model.n(),
        &Mat::row(&[1.0]),
        &Mat::row(&[0.0]),
        &model.c(),
    );
    let be = Mat::blocks(&[&[Some(&model.b())], &[Some(&Mat::row(&[0.0]))]]);
    (ae, be, ce)
}

/// The extended plant of the reverse-linearization observer:
/// `([[A, B], [0, 0]], [B; 0], [C 0])`.
pub fn reverse_plant(model: &AxisModel) -> (Mat, Mat, Mat) {
    let (ae, ce) = checks::extended_system(
        &model.a(),
        &model.b(),
        &Mat::row(&[1.0]),
        &Mat::row(&[0.0]),
        &model.c(),
    );
    let be = Mat::blocks(&[&[Some(&model.b())], &[Some(&Mat::row(&[0.0]))]]);
    (ae, be, ce)
}

/// K_x by pole placement or LQR.
pub fn design_kx(
    model: &AxisModel,
    kx: &KxDesign,
) -> Result<(Mat, Option<CareSolution>), AxisError> {
    let (a, b) = (model.a(), model.b());
    match kx {
        KxDesign::Place(p) => Ok((place_poles(&a, &b, p).map_err(AxisError::Place)?, None)),
        KxDesign::Lqr { q, r } => {
            let sol =
                solve_care(&a, &b, &Mat::diag(q), &Mat::row(&[*r])).map_err(AxisError::Lqr)?;
            Ok((sol.k.clone(), Some(sol)))
        }
    }
}

/// K_x on the zero-order-hold model of the axis at `ts`.
///
/// Placement: `eig(Phi - Gamma K) = exp(s_i Ts)` for the requested `s_i`,
/// placed through the delta operator as the observers are
/// ([`place_observer_discrete`]): `Phi - Gamma K = I + Ts (delta - (Gamma /
/// Ts) K)`, so `K` places `eig(delta - (Gamma/Ts) K) = (exp(s_i Ts) - 1) /
/// Ts` on data as well scaled as the continuous problem, and tends to the
/// continuous K_x as Ts -> 0.
///
/// LQR: the discrete Riccati equation of `(Phi, Gamma)` with the weights
/// `Q Ts`, `R Ts` (the continuous cost integrated over one period with x
/// and u held), `K = (R Ts + Gamma' S Gamma)^-1 Gamma' S Phi`. No CARE
/// solution is returned.
pub fn design_kx_discrete(model: &AxisModel, kx: &KxDesign, ts: f64) -> Result<Mat, AxisError> {
    let z = zoh(&model.a(), &model.b(), ts);
    match kx {
        KxDesign::Place(p) => place_poles(&z.delta, &z.gamma.scale(1.0 / ts), &p.to_delta(ts))
            .map_err(AxisError::Place),
        KxDesign::Lqr { q, r } => {
            discrete_lqr(&z, &Mat::diag(q).scale(ts), r * ts).ok_or(AxisError::DiscreteLqr)
        }
    }
}

/// The discrete LQR gain of `(z.phi, z.gamma)` with weights `q` and `r`,
/// through the doubling solver of the filter Riccati equation (its dual).
fn discrete_lqr(z: &Zoh, q: &Mat, r: f64) -> Option<Mat> {
    let rr = Mat::row(&[r]);
    let s = super::estimator::filter_riccati(&z.phi.t(), &z.gamma.t(), q, &rr)?;
    let gs = z.gamma.t().mul(&s);
    let denom = r + gs.mul(&z.gamma)[(0, 0)];
    let k = gs.mul(&z.phi).scale(1.0 / denom);
    (k.is_finite() && denom > 0.0).then_some(k)
}

/// The regulator equations of the axis on its zero-order-hold model at
/// `ts`, with the exosystem (w1 constant, w2 = [r .. r^(5)] the chain W2)
/// sampled exactly: `x(k+1) = Phi x + Gamma u + Phi_xw w(k)`, `w(k+1) =
/// Phi_w w(k)`. The steady state `x = X w` at the sampling instants then
/// solves `(Phi - Gamma Kx) X - X Phi_w - Gamma Kw = -Phi_xw`, solved in
/// its delta form (subtract `X - X`, divide by Ts) `(delta - (Gamma/Ts)
/// Kx) X - X delta_w - (Gamma/Ts) Kw = -Phi_xw / Ts`: the continuous
/// problem's form with every matrix replaced by its sampled one, so
/// [`RegulatorProblem`] solves it and it tends to (36)-(37) as Ts -> 0.
/// The error equation `F X + Ez = 0` is unchanged. For the constant w1
/// (Kw1) both forms agree (the ZOH model has the continuous equilibria).
pub fn axis_regulator_discrete(
    model: &AxisModel,
    kx: &Mat,
    ts: f64,
) -> Result<RegulatorSolution, super::regulator::RegulatorError> {
    let mut w = Mat::zeros(7, 7);
    w.set_block(1, 1, &w2());
    let mut ex = Mat::zeros(5, 7);
    ex.set_block(0, 0, &model.n());
    let mut big = Mat::zeros(12, 12);
    big.set_block(0, 0, &model.a());
    big.set_block(0, 5, &ex);
    big.set_block(5, 5, &w);
    let mut bb = Mat::zeros(12, 1);
    bb.set_block(0, 0, &model.b());
    let z = zoh(&big, &bb, ts);
    let delta = z.delta.block(0, 0, 5, 5);
    let gamma = z.gamma.block(0, 0, 5, 1).scale(1.0 / ts);
    let ex_d = z.delta.block(0, 5, 5, 7);
    let w_d = z.delta.block(5, 5, 7, 7);
    let mut ez = Mat::zeros(1, 7);
    ez.set_block(0, 1, &h2());
    let (f, gz) = (model.f(), Mat::row(&[0.0]));
    RegulatorProblem {
        a: &delta,
        b: &gamma,
        kx,
        f: &f,
        gz: &gz,
        w: &w_d,
        ex: &ex_d,
        ez: &ez,
    }
    .solve()
}

/// The regulator equations of the axis: W = blkdiag(0, W2),
/// Ex = [N H1, 0], Ez = [0, R H2], Gz = 0.
pub fn axis_regulator(
    model: &AxisModel,
    kx: &Mat,
) -> Result<RegulatorSolution, super::regulator::RegulatorError> {
    let mut w = Mat::zeros(7, 7);
    w.set_block(1, 1, &w2());
    let mut ex = Mat::zeros(5, 7);
    ex.set_block(0, 0, &model.n());
    let mut ez = Mat::zeros(1, 7);
    ez.set_block(0, 1, &h2());
    let (a, b, f, gz) = (model.a(), model.b(), model.f(), Mat::row(&[0.0]));
    RegulatorProblem {
        a: &a,
        b: &b,
        kx,
        f: &f,
        gz: &gz,
        w: &w,
        ex: &ex,
        ez: &ez,
    }
    .solve()
}

/// The continuous closed-loop matrix of (41) (11x11): states
/// `[x, e_x, w^]` with `e_x = x^ - x`.
pub fn closed_loop_41(model: &AxisModel, kx: &Mat, kw1: f64, l: &Mat) -> Mat {
    let (a, b, c, n) = (model.a(), model.b(), model.c(), model.n());
    let lx = l.block(0, 0, 5, 1);
    let lw = l.block(5, 0, 1, 1);
    let bk = b.mul(kx);
    let mut m = Mat::zeros(11, 11);
    m.set_block(0, 0, &a.sub(&bk));
    m.set_block(0, 5, &bk.scale(-1.0));
    m.set_block(0, 10, &b.scale(-kw1));
    m.set_block(5, 5, &a.sub(&lx.mul(&c)));
    m.set_block(5, 10, &n);
    m.set_block(10, 5, &lw.mul(&c).scale(-1.0));
    m
}

/// The delay terms of a [`SampledController`]: it predicts with
/// `gamma_now u(k-1) + gamma_held u(k-2)` instead of `gamma_e u(k-1)` and
/// controls with `u = -kp xi^ - ku u(k-1)` instead of `-ke xi^`.
#[derive(Clone, Debug)]
pub struct ControllerDelay {
    /// Gamma_now (ne x 1).
    pub gamma_now: Mat,
    /// Gamma_held (ne x 1).
    pub gamma_held: Mat,
    /// Ke Phi_tau (1 x ne).
    pub kp: Mat,
    /// Ke Gamma_tau.
    pub ku: f64,
}

/// One sampled controller of the closed loop: a current estimator on
/// `(phi_e, gamma_e, ce)` with gain `le`, control `u = -ke xi^`; with
/// `delay`, the delay-compensating form of [`ControllerDelay`].
#[derive(Clone, Debug)]
pub struct SampledController {
    /// Extended-plant Phi.
    pub phi_e: Mat,
    /// Extended-plant Gamma (column).
    pub gamma_e: Mat,
    /// Current-estimator gain (column).
    pub le: Mat,
    /// Measurement row of the extended state.
    pub ce: Mat,
    /// Feedback row on the estimate.
    pub ke: Mat,
    /// The delay compensation (`None`: the undelayed controller).
    pub delay: Option<ControllerDelay>,
}

/// The sampled closed loop: plant `x+ = Phi x + Gamma u`, measurement
/// `y_i = Cy_i x`, one [`SampledController`] per input i:
/// predict `xi- = Phi_e xi^ + Gamma_e u`, correct `xi^+ = xi- + Le (y+ -
/// Ce xi-)`, `u = -Ke xi^` (corrected estimate of the same step, no
/// computation delay). States `[x, xi^_1, .., xi^_k]`.
pub fn sampled_loop(phi: &Mat, gamma: &Mat, cy: &Mat, ctrls: &[SampledController]) -> Mat {
    let nx = phi.rows();
    let offsets: Vec<usize> = ctrls
        .iter()
        .scan(nx, |o, c| {
            let here = *o;
            *o += c.phi_e.rows();
            Some(here)
        })
        .collect();
    let dim = nx + ctrls.iter().map(|c| c.phi_e.rows()).sum::<usize>();
    let mut m = Mat::zeros(dim, dim);
    m.set_block(0, 0, phi);
    for (j, cj) in ctrls.iter().enumerate() {
        let gk = gamma.block(0, j, nx, 1).mul(&cj.ke);
        m.set_block(0, offsets[j], &gk.scale(-1.0));
    }
    // Le_i Cy_i Phi and Le_i Cy_i Gamma_j through Cy Phi and Cy Gamma
    // (Cy selects one state per axis, so these products skip its zeros:
    // O(n nx) instead of O(n nx^2), the same sums)
    let cy_phi = cy.mul(phi);
    let cy_gamma = cy.mul(gamma);
    for (i, ci) in ctrls.iter().enumerate() {
        let ne = ci.phi_e.rows();
        let p = Mat::identity(ne).sub(&ci.le.mul(&ci.ce));
        m.set_block(offsets[i], 0, &ci.le.mul(&cy_phi.block(i, 0, 1, nx)));
        for (j, cj) in ctrls.iter().enumerate() {
            let mut blk = ci
                .le
                .mul(&cy_gamma.block(i, j, 1, 1))
                .mul(&cj.ke)
                .scale(-1.0);
            if i == j {
                blk = blk.add(&p.mul(&ci.phi_e.sub(&ci.gamma_e.mul(&ci.ke))));
            }
            m.set_block(offsets[i], offsets[j], &blk);
        }
    }
    m
}

fn sorted(mut ev: Vec<C64>) -> Vec<C64> {
    spectral::sort_eigenvalues(&mut ev);
    ev
}

/// The sampled current-estimator gain on an extended plant: (Phi, Gamma,
/// Ld, Le) through the delta operator.
pub(crate) fn discrete_observer(
    ae: &Mat,
    be: &Mat,
    ce: &Mat,
    poles: &PoleSet,
    ts: f64,
) -> (Mat, Mat, Option<(Mat, Mat)>) {
    let z = zoh(ae, be, ts);
    let gains = place_observer_discrete(&z.delta, ce, poles, ts)
        .ok()
        .and_then(|ld| {
            let lu = Lu::new(&z.phi);
            (!lu.is_singular()).then(|| {
                let le = lu.solve(&ld);
                (ld, le)
            })
        });
    (z.phi, z.gamma, gains)
}

/// The complete design of one axis.
pub fn design_axis(model: &AxisModel, spec: &AxisSpec) -> Result<AxisOutcome, AxisError> {
    let checks = axis_checks(model);
    let ts = spec.ts;
    let (ae, be, ce) = extended_plant(model);

    // K_x and the regulator equations.
    let (kx, care) = match (checks.controllability.holds(), spec.domain) {
        (false, _) => (None, None),
        (true, ControllerDomain::Continuous) => {
            let (k, c) = design_kx(model, &spec.kx)?;
            (Some(k), c)
        }
        (true, ControllerDomain::Discrete) => {
            (Some(design_kx_discrete(model, &spec.kx, ts)?), None)
        }
    };
    let regulator = match (&kx, checks.compensability.holds(), spec.domain) {
        (Some(k), true, ControllerDomain::Continuous) => axis_regulator(model, k).ok(),
        (Some(k), true, ControllerDomain::Discrete) => axis_regulator_discrete(model, k, ts).ok(),
        _ => None,
    };

    // PI observer where (26) holds: placed poles (continuous L, sampled
    // Le through the delta operator), or the Kalman filter of the sensor.
    let observable = checks.observability.holds();
    let (l, phi_e, gamma_e, pi_gains) = match &spec.kalman {
        Some(k) => {
            let z = zoh(&ae, &be, ts);
            let gains = if observable {
                k.gains(&ae, &ce, &z.phi, ts)
            } else {
                None
            };
            let l = gains.as_ref().map(|g| g.0.clone());
            let pi_gains = gains.map(|(_, le)| (z.phi.mul(&le), le));
            (l, z.phi, z.gamma, pi_gains)
        }
        None => {
            let l = if observable {
                place_observer(&ae, &ce, &spec.observer).ok()
            } else {
                None
            };
            let (phi_e, gamma_e, gains) = discrete_observer(&ae, &be, &ce, &spec.observer, ts);
            (l, phi_e, gamma_e, gains.filter(|_| observable))
        }
    };
    // Reference observer: (W2, H2) is always observable.
    let lw2 = place_observer(&w2(), &h2(), &spec.reference).unwrap_or_else(|_| Mat::zeros(6, 1));

    // Sampled time.
    let phi = phi_e.block(0, 0, 5, 5);
    let gamma = gamma_e.block(0, 0, 5, 1);
    let pi_delay = (spec.delay > 0.0).then(|| AxisDelay::new(&ae, &be, ts, spec.delay));
    let zr = zoh(&w2(), &Mat::zeros(6, 1), ts);
    let phi_r = zr.phi;
    let ldr = place_observer_discrete(&zr.delta, &h2(), &spec.reference, ts)
        .unwrap_or_else(|_| Mat::zeros(6, 1));
    let lr = Lu::new(&phi_r).solve(&ldr);
    debug_assert!(expm(&w2().scale(ts)).sub(&phi_r).max_abs() < 1e-15);

    let eig41 = match (&kx, &regulator, &l) {
        (Some(k), Some(reg), Some(l)) => {
            spectral::eigenvalues(&closed_loop_41(model, k, reg.kw[(0, 0)], l)).map(sorted)
        }
        _ => None,
    };
    let eig41_discrete = match (&kx, &regulator, &pi_gains) {
        (Some(k), Some(reg), Some((_, le))) => {
            let ke = Mat::blocks(&[&[Some(k), Some(&Mat::row(&[reg.kw[(0, 0)]]))]]);
            let ctrl = SampledController {
                phi_e: phi_e.clone(),
                gamma_e: gamma_e.clone(),
                le: le.clone(),
                ce: ce.clone(),
                delay: pi_delay.as_ref().map(|d| d.controller(&ke)),
                ke,
            };
            let sampled = if spec.delay > 0.0 {
                let delayed = Sampling {
                    ts,
                    delay: spec.delay,
                };
                SampledPlant::new(&model.a(), &model.b(), delayed).closed_loop(&model.c(), &[ctrl])
            } else {
                sampled_loop(&phi, &gamma, &model.c(), &[ctrl])
            };
            spectral::eigenvalues(&sampled).map(sorted)
        }
        _ => None,
    };

    // Reverse linearization where (22) holds and its observer exists.
    let reverse = match &kx {
        Some(k)
            if spec.kalman.is_none()
                && checks.reverse_linearization.holds()
                && checks.reverse_observability.holds() =>
        {
            let (ar, br, cr) = reverse_plant(model);
            let lrl = place_observer(&ar, &cr, &spec.observer).ok();
            let (phi_rl, gamma_rl, gains) = discrete_observer(&ar, &br, &cr, &spec.observer, ts);
            match (lrl, gains) {
                (Some(l), Some((ld, le))) => Some(ReverseLinearization {
                    l,
                    kx: k.clone(),
                    phi_e: phi_rl,
                    gamma_e: gamma_rl,
                    ld,
                    le,
                    delay: (spec.delay > 0.0).then(|| AxisDelay::new(&ar, &br, ts, spec.delay)),
                }),
                _ => None,
            }
        }
        _ => None,
    };

    let discrete = AxisDiscrete {
        ts,
        phi,
        gamma,
        phi_e,
        gamma_e,
        ld: pi_gains.as_ref().map(|g| g.0.clone()),
        le: pi_gains.map(|g| g.1),
        phi_r,
        ldr,
        lr,
        delay: pi_delay,
    };
    Ok(AxisOutcome {
        model: *model,
        checks,
        kx,
        care,
        l,
        lw2,
        regulator,
        discrete,
        eig41,
        eig41_discrete,
        reverse,
    })
}
