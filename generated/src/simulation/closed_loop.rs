//! The closed loop: a robot's generated plant, integrated by the runtime's
//! fixed-step RK4 ([`rk4_step`]) at a sub-step of the control period, under
//! the robot's generated controllers, sampled at the description's sample
//! time with a zero-order hold on u.
//!
//! - Exact linearization: `R::tracking_control` ((6) with (8)) from the full
//!   sampled state x(k) (exact, noise-free: the best case for it) and the
//!   reference jets r..r^(5) at t_k, saturated at `R::VOLTAGE_LIMIT`.
//! - Independent joint control (56) and, where generated, reverse
//!   linearization: `R::controller(variant)`, fed only the measurement y(k)
//!   (q, or p on `MEASURED_MOTOR` joints) plus noise, and r(t_k); the
//!   generated controller saturates and feeds its observers the applied u.
//!
//! - `[sensors]`: the measured q (p) is rounded to the link (motor) encoder's
//!   resolution, then the noise is added; u(k) reaches the plant `delay`
//!   after t_k (u(k-1) held until then, the RK4 sub-step containing the
//!   switch split in two); in a lost period (`drop_every`) no controller
//!   runs, the drive holds the last command and the independent
//!   controllers are told (`lost_cycle`). Exact linearization is fed the
//!   exact state (no estimator is generated for it yet), so only the delay
//!   and lost periods reach it.
//!
//! Every run starts from the same state: the simulated plant at rest at its
//! own static equilibrium at q = r(0) (p = q + K'^-1 h'(q, 0), m = h'(q, 0)
//! of the perturbed plant). The independent controllers are reset with the
//! first measurement. The errors e = r(t) - q(t) are taken at every RK4
//! sub-step. Nothing here models the controllers: it only calls generated code.

use std::boxed::Box;
use std::string::{String, ToString};
use std::vec::Vec;
use std::{format, vec};

use crate::runtime::nalgebra::{SMatrix, SVector};
use crate::runtime::sim::{predict, rk4_step};
use crate::runtime::trajectory::reference;
use crate::runtime::{
    Error, IndependentController, PlantParams, RobotModel, State, Variant, saturate,
};
use crate::runtime::{Measurements, StateEstimator};

use super::noise::Gaussian;
use super::scenario::Fitted;
use super::single::SingleParts;
use super::{ControllerKind, ControllerRun, Integration, Metrics, Trace};

/// Largest `h * lambda` the step rule allows, with lambda the fastest rate
/// of the plant (see [`stiffness_bound`]).
pub const STEP_RATE_PRODUCT: f64 = 0.2;

/// Poses along the reference at which the stiffness bound is evaluated.
const BOUND_POSES: usize = 17;

/// The plant's static equilibrium at link position `q`: at rest, with the
/// spring holding the static link torque of the *simulated* plant,
/// `p = q + K'^-1 h'(q, 0)`, `m = h'(q, 0)` (the Coulomb term vanishes at rest).
/// Returns the state and the command that holds it, `u = m / G`.
pub fn static_equilibrium<const N: usize, R: RobotModel<N>>(
    params: &PlantParams<N>,
    q: &SVector<f64, N>,
) -> Result<(State<N>, SVector<f64, N>), Error> {
    let zero = SVector::<f64, N>::zeros();
    let mut x = State {
        q: *q,
        qd: zero,
        p: *q,
        pd: zero,
        m: zero,
    };
    // q'' = M'^-1 (K' (p - q) - h'(q, 0)) is affine in p: its columns give
    // M'^-1 K' exactly (up to rounding).
    let a0 = R::plant(params, &x, &zero)?.qd;
    let mut a = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut xj = x;
        xj.p[j] += 1.0;
        let col = R::plant(params, &xj, &zero)?.qd - a0;
        a.set_column(j, &col);
    }
    let d = solve(a, -a0).ok_or(Error::NonFiniteResult)?;
    x.p = q + d;
    let k = SVector::<f64, N>::from(params.stiffness);
    let g = SVector::<f64, N>::from(params.gain);
    x.m = k.component_mul(&d);
    let u = x.m.component_div(&g);
    if x.is_finite() {
        Ok((x, u))
    } else {
        Err(Error::NonFiniteResult)
    }
}

/// `M'(q)^-1` of the simulated plant, from its vector field (affine in p).
fn inverse_mass<const N: usize, R: RobotModel<N>>(
    params: &PlantParams<N>,
    q: &SVector<f64, N>,
) -> Result<SMatrix<f64, N, N>, Error> {
    let zero = SVector::<f64, N>::zeros();
    let x = State {
        q: *q,
        qd: zero,
        p: *q,
        pd: zero,
        m: zero,
    };
    let a0 = R::plant(params, &x, &zero)?.qd;
    let mut minv = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut xj = x;
        xj.p[j] += 1.0;
        let col = (R::plant(params, &xj, &zero)?.qd - a0) / params.stiffness[j];
        minv.set_column(j, &col);
    }
    Ok((minv + minv.transpose()) * 0.5)
}

/// Largest eigenvalue of `S^1/2 Minv S^1/2` for a diagonal `S >= 0`.
fn weighted_max_eig<const N: usize>(minv: &SMatrix<f64, N, N>, s: &[f64; N]) -> f64 {
    let w = SMatrix::<f64, N, N>::from_fn(|i, j| s[i].sqrt() * minv[(i, j)] * s[j].sqrt());
    symmetric_max_eigenvalue(w).max(0.0)
}

/// `a x = b` by Gaussian elimination with partial pivoting (nalgebra's LU
/// needs type-level dimensions a const generic cannot give); `None` when `a`
/// is singular.
fn solve<const N: usize>(
    mut a: SMatrix<f64, N, N>,
    mut b: SVector<f64, N>,
) -> Option<SVector<f64, N>> {
    for c in 0..N {
        let p = (c..N).max_by(|&i, &j| a[(i, c)].abs().total_cmp(&a[(j, c)].abs()))?;
        if a[(p, c)] == 0.0 || !a[(p, c)].is_finite() {
            return None;
        }
        a.swap_rows(c, p);
        b.swap_rows(c, p);
        for r in c + 1..N {
            let f = a[(r, c)] / a[(c, c)];
            for k in c..N {
                a[(r, k)] -= f * a[(c, k)];
            }
            b[r] -= f * b[c];
        }
    }
    for c in (0..N).rev() {
        let mut v = b[c];
        for k in c + 1..N {
            v -= a[(c, k)] * b[k];
        }
        b[c] = v / a[(c, c)];
    }
    b.iter().all(|v| v.is_finite()).then_some(b)
}

/// The largest eigenvalue of a symmetric matrix by cyclic Jacobi rotations
/// (converged to rounding for the N <= 10 of robot arms in a few sweeps).
fn symmetric_max_eigenvalue<const N: usize>(mut a: SMatrix<f64, N, N>) -> f64 {
    for _ in 0..30 {
        let off: f64 = (0..N)
            .flat_map(|i| (0..N).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[(i, j)] * a[(i, j)])
            .sum();
        let diag: f64 = (0..N).map(|i| a[(i, i)] * a[(i, i)]).sum();
        if off <= 1e-30 * diag || off == 0.0 {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[(p, q)];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let akp = a[(k, p)];
                    let akq = a[(k, q)];
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let apk = a[(p, k)];
                    let aqk = a[(q, k)];
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
            }
        }
    }
    (0..N).map(|i| a[(i, i)]).fold(f64::NEG_INFINITY, f64::max)
}

/// An upper bound of the fastest rate (1/s) of the simulated plant along the
/// reference: the largest of
/// - the Coulomb smoothing near rest, a damping of `coulomb / coulomb_velocity`
///   (+ viscous) on the links: `lambda_max(C^1/2 M'^-1 C^1/2)`;
/// - the elastic resonance: `omega^2 <= 2 max(lambda_max(K^1/2 M'^-1 K^1/2), K_i/J_i)`
///   (the spring matrix `[K -K; -K K] <= 2 blkdiag(K, K)`);
/// - the motor damping `D_i / J_i` and the electrical pole `1 / T_i`,
///
/// with `M'^-1` at 17 poses evenly spaced in time along r(t).
pub fn stiffness_bound<const N: usize, R: RobotModel<N>>(fitted: &Fitted<N>) -> Result<f64, Error> {
    let p = &fitted.params;
    let c: [f64; N] = core::array::from_fn(|i| p.coulomb[i] / p.coulomb_velocity + p.viscous[i]);
    let mut kj: f64 = 0.0;
    let mut lambda: f64 = 0.0;
    for i in 0..N {
        kj = kj.max(p.stiffness[i] / p.motor_inertia[i]);
        lambda = lambda
            .max(p.motor_damping[i] / p.motor_inertia[i])
            .max(1.0 / p.time_constant[i]);
    }
    for s in 0..BOUND_POSES {
        let t = fitted.duration * s as f64 / (BOUND_POSES - 1) as f64;
        let q = reference(&fitted.moves, t).r[0];
        let minv = inverse_mass::<N, R>(p, &q)?;
        let friction = weighted_max_eig(&minv, &c);
        let spring = weighted_max_eig(&minv, &p.stiffness);
        lambda = lambda.max(friction).max((2.0 * spring.max(kj)).sqrt());
    }
    Ok(lambda)
}

/// The integration settings a scenario gets on robot `R`: at least the
/// requested sub-steps, more where `h * lambda` would exceed
/// [`STEP_RATE_PRODUCT`].
pub fn integration<const N: usize, R: RobotModel<N>>(
    fitted: &Fitted<N>,
    substeps_override: Option<usize>,
) -> Result<Integration, Error> {
    let lambda = stiffness_bound::<N, R>(fitted)?;
    let ts = R::SAMPLE_TIME;
    let requested = substeps_override.unwrap_or(fitted.substeps).max(1);
    let needed = (ts * lambda / STEP_RATE_PRODUCT).ceil() as usize;
    let substeps = requested.max(needed);
    Ok(Integration {
        sample_time: ts,
        requested_substeps: requested,
        substeps,
        step: ts / substeps as f64,
        rate_bound: lambda,
    })
}

/// Error and command statistics, accumulated until divergence.
struct Stats<const N: usize> {
    sum_sq: [f64; N],
    max: [f64; N],
    count: usize,
    peak_u: [f64; N],
    last: [f64; N],
    periods: usize,
    saturated: usize,
    commands: Vec<[f64; N]>,
}

impl<const N: usize> Stats<N> {
    fn new() -> Self {
        Stats {
            sum_sq: [0.0; N],
            max: [0.0; N],
            count: 0,
            peak_u: [0.0; N],
            last: [0.0; N],
            periods: 0,
            saturated: 0,
            commands: Vec::new(),
        }
    }

    fn add_error(&mut self, e: &SVector<f64, N>) {
        for i in 0..N {
            self.sum_sq[i] += e[i] * e[i];
            self.max[i] = self.max[i].max(e[i].abs());
            self.last[i] = e[i].abs();
        }
        self.count += 1;
    }

    fn add_u(&mut self, u: &SVector<f64, N>, limits: &[f64; N]) {
        let mut at_limit = false;
        for i in 0..N {
            self.peak_u[i] = self.peak_u[i].max(u[i].abs());
            // at the limit up to rounding of the saturation
            at_limit |= limits[i].is_finite() && u[i].abs() >= limits[i] * (1.0 - 1e-12);
        }
        self.periods += 1;
        self.saturated += usize::from(at_limit);
        let mut c = [0.0; N];
        c.copy_from_slice(u.as_slice());
        self.commands.push(c);
    }

    fn metrics(&self, diverged: Option<(f64, String)>) -> Metrics {
        let n = self.count.max(1) as f64;
        let rms_per: Vec<f64> = self.sum_sq.iter().map(|s| (s / n).sqrt()).collect();
        let total: f64 = self.sum_sq.iter().sum();
        let (diverged_at, reason) = match diverged {
            Some((t, r)) => (Some(t), Some(r)),
            None => (None, None),
        };
        let finished = diverged_at.is_none();
        Metrics {
            final_error: finished.then(|| self.last.iter().copied().fold(0.0, f64::max)),
            final_error_per_joint: finished.then(|| self.last.to_vec()),
            rms_error: (total / (n * N as f64)).sqrt(),
            max_error: self.max.iter().copied().fold(0.0, f64::max),
            rms_error_per_joint: rms_per,
            max_error_per_joint: self.max.to_vec(),
            peak_u: self.peak_u.to_vec(),
            diverged: diverged_at.is_some(),
            diverged_at,
            divergence: reason,
            samples: self.count,
            saturated_fraction: self.saturated as f64 / self.periods.max(1) as f64,
            u_noise_rms: None,
            u_noise_rms_per_joint: None,
        }
    }
}

/// Why and when a run stopped: (t, reason).
type Stop = (f64, String);

/// The controller of one run.
enum Law<C, E> {
    /// Exact linearization on the exact state.
    Exact,
    /// Exact linearization on the state estimator's estimate.
    Estimated(E),
    /// A sampled controller; `true`: in reference mode (`step_reference`).
    Sampled(C, bool),
}

/// `value` as an encoder of `resolution` counts it (0: not quantised).
fn quantise(value: f64, resolution: f64) -> f64 {
    if resolution > 0.0 {
        (value / resolution).round() * resolution
    } else {
        value
    }
}

/// RK4 steps per period of the state estimator's prediction: what a real
/// loop can afford (panda: 4 plant evaluations, ~1.5 us; with 2 steps the
/// closed-loop figures agree to 4 %: docs/design.md, "State estimator").
pub const ESTIMATOR_STEPS: usize = 1;

/// Every signal the state estimator may read at t_k: link and motor
/// encoders (quantised, plus the noise), the joint torque K (p - q)
/// quantised by the torque sensor's resolution, the motor torque m.
fn measure_all<const N: usize>(
    fitted: &Fitted<N>,
    x: &State<N>,
    noise: &mut Gaussian,
) -> Measurements<N> {
    let k = fitted.params.stiffness;
    let mut y = Measurements::positions(x.q, x.p);
    y.motor_torque = x.m;
    for (i, ki) in k.iter().enumerate() {
        y.link[i] = quantise(x.q[i], fitted.link_resolution[i]) + fitted.noise * noise.sample();
        y.motor[i] = quantise(x.p[i], fitted.motor_resolution[i]) + fitted.noise * noise.sample();
        y.torque[i] = quantise(ki * (x.p[i] - x.q[i]), fitted.torque_resolution[i]);
    }
    y
}

/// The measurement y(k) a sampled controller gets: q (p on motor-side
/// joints) rounded to the encoder's resolution, plus the noise.
fn measure<const N: usize, R: RobotModel<N>>(
    fitted: &Fitted<N>,
    x: &State<N>,
    noise: &mut Gaussian,
) -> SVector<f64, N> {
    SVector::<f64, N>::from_fn(|i, _| {
        let (value, resolution) = if R::MEASURED_MOTOR[i] {
            (x.p[i], fitted.motor_resolution[i])
        } else {
            (x.q[i], fitted.link_resolution[i])
        };
        quantise(value, resolution) + fitted.noise * noise.sample()
    })
}

/// One control period of the plant: RK4 sub-steps of `integ.step`, u_prev
/// applied until `delay`, u from then on (the sub-step containing the
/// switch is split in two). `on_substep` sees every sub-step's end state
/// and time; it returns `Err` to stop.
fn plant_period<const N: usize, R: RobotModel<N>>(
    fitted: &Fitted<N>,
    integ: &Integration,
    tk: f64,
    x: &mut State<N>,
    (u_prev, u): (&SVector<f64, N>, &SVector<f64, N>),
    on_substep: &mut dyn FnMut(f64, &State<N>) -> Result<(), Stop>,
) -> Result<(), Stop> {
    let h = integ.step;
    let delay = fitted.delay;
    for s in 0..integ.substeps {
        let (t0, t1) = (s as f64 * h, (s + 1) as f64 * h);
        let segments: [(f64, &SVector<f64, N>); 2] = if delay <= t0 {
            [(h, u), (0.0, u)]
        } else if delay >= t1 {
            [(h, u_prev), (0.0, u)]
        } else {
            [(delay - t0, u_prev), (t1 - delay, u)]
        };
        for (len, input) in segments {
            if len <= 0.0 {
                continue;
            }
            *x = rk4_step::<N, R>(&fitted.params, x, input, len)
                .map_err(|e| (tk + t1, format!("plant: {e}")))?;
        }
        on_substep(tk + t1, x)?;
    }
    Ok(())
}

/// A tracking law (6)+(8) for the state at the instant u acts, the
/// reference then and `LOOKAHEAD` later: f64 (`sim::lookahead_control`) or
/// an f32 module's behind the f64 interface (control (6) at the instant:
/// the f32 module has no lookahead).
type Tracking<const N: usize> = dyn Fn(
    &State<N>,
    &jointgen_runtime::Reference<N>,
    &jointgen_runtime::Reference<N>,
) -> Result<SVector<f64, N>, Error>;

/// One closed-loop run of `kind` from `x0`; `None` when `R` does not
/// generate that variant. With `single`, the controllers of the robot's
/// f32 module run instead of the f64 ones (`None` where the f32 module
/// leaves the function out).
pub fn run_controller<const N: usize, R: RobotModel<N>>(
    fitted: &Fitted<N>,
    x0: &State<N>,
    integ: &Integration,
    kind: ControllerKind,
    keep_trace: bool,
    single: Option<&SingleParts<N>>,
) -> Option<ControllerRun> {
    let f64_tracking = |x: &State<N>,
                        at: &jointgen_runtime::Reference<N>,
                        ahead: &jointgen_runtime::Reference<N>| {
        jointgen_runtime::sim::lookahead_control::<N, R>(x, at, ahead)
    };
    let tracking: &Tracking<N> = match single {
        None => &f64_tracking,
        Some(s) => match kind {
            ControllerKind::ExactLinearization => s.tracking.as_deref()?,
            _ => &f64_tracking,
        },
    };
    let sampled = |variant: Variant| -> Option<Box<dyn IndependentController<N>>> {
        match single {
            None => Some(Box::new(R::controller(variant)?)),
            Some(s) => (s.controller)(variant),
        }
    };
    // before the start the drive held the equilibrium command m / G
    let u_rest =
        x0.m.component_div(&SVector::<f64, N>::from(fitted.params.gain));
    let mut law = match kind {
        ControllerKind::ExactLinearization if fitted.estimate_state => {
            // started at the nominal equilibrium of r(0), as the sampled
            // controllers are: the estimator does not know the plant's changes
            let q0 = reference(&fitted.moves, 0.0).r[0];
            let start =
                static_equilibrium::<N, R>(&R::nominal_params(), &q0).map_or(*x0, |(x, _)| x);
            let u0 = start
                .m
                .component_div(&SVector::<f64, N>::from(R::nominal_params().gain));
            Law::Estimated(StateEstimator::<N, R>::new(start, u0, ESTIMATOR_STEPS))
        }
        ControllerKind::ExactLinearization => Law::Exact,
        ControllerKind::Independent => Law::Sampled(sampled(Variant::Independent)?, false),
        ControllerKind::ReverseLinearization => {
            Law::Sampled(sampled(Variant::ReverseLinearization)?, false)
        }
        ControllerKind::IndependentFeedforward => {
            Law::Sampled(sampled(Variant::Independent)?, true)
        }
    };
    let ts = integ.sample_time;
    let steps = (fitted.duration / ts).round() as usize;
    let mut noise = Gaussian::new(fitted.seed);
    let mut stats = Stats::<N>::new();
    let mut trace = Trace::default();
    let mut x = *x0;
    let mut diverged = None;
    let record = |trace: &mut Trace, t: f64, r: &SVector<f64, N>, x: &State<N>, u: &[f64]| {
        trace.t.push(t);
        trace.r.push(r.iter().copied().collect());
        trace.q.push(x.q.iter().copied().collect());
        trace.u.push(u.to_vec());
        trace.x.push(
            [&x.q, &x.qd, &x.p, &x.pd, &x.m]
                .iter()
                .flat_map(|v| v.iter().copied())
                .collect(),
        );
    };
    stats.add_error(&(reference(&fitted.moves, 0.0).r[0] - x.q));
    let mut u_prev = u_rest;
    // exact linearization's prediction over the module's delay, at the
    // simulation's own RK4 step
    let predict_steps = (R::DELAY / integ.step).ceil() as usize;
    'run: for k in 0..steps {
        let tk = k as f64 * ts;
        let jet = reference(&fitted.moves, tk);
        let lost = fitted.drop_every.is_some_and(|d| k > 0 && (k + 1) % d == 0);
        let jet_at_delay = (R::DELAY > 0.0).then(|| reference(&fitted.moves, tk + R::DELAY));
        // control (6) is evaluated R::LOOKAHEAD past the instant u acts
        let jet_ahead = reference(&fitted.moves, tk + R::DELAY + R::LOOKAHEAD);
        let u = match &mut law {
            Law::Exact if lost => Ok(u_prev),
            // the command acts from t_k + DELAY: control the state predicted
            // to then (u(k-1) acting meanwhile) against the reference then
            Law::Exact => predict::<N, R>(&x, &u_prev, R::DELAY, predict_steps)
                .and_then(|xp| tracking(&xp, jet_at_delay.as_ref().unwrap_or(&jet), &jet_ahead))
                .map(|u| SVector::<f64, N>::from_fn(|i, _| saturate(u[i], R::VOLTAGE_LIMIT[i]))),
            Law::Estimated(e) if lost => e.predict_only().map(|_| u_prev),
            Law::Estimated(e) => {
                let y = measure_all::<N>(fitted, &x, &mut noise);
                e.step(&y)
                    .and_then(|xe| predict::<N, R>(&xe, &u_prev, R::DELAY, predict_steps))
                    .and_then(|xp| tracking(&xp, jet_at_delay.as_ref().unwrap_or(&jet), &jet_ahead))
                    .map(|u| SVector::<f64, N>::from_fn(|i, _| saturate(u[i], R::VOLTAGE_LIMIT[i])))
            }
            Law::Sampled(c, _) if lost => c.lost_cycle().map(|()| u_prev),
            Law::Sampled(c, false) => {
                let y = measure::<N, R>(fitted, &x, &mut noise);
                let started = if k == 0 {
                    c.reset(&y, &jet.r[0])
                } else {
                    Ok(())
                };
                started.and_then(|()| c.step(&y, &jet.r[0]))
            }
            Law::Sampled(c, true) => {
                let y = measure::<N, R>(fitted, &x, &mut noise);
                let started = if k == 0 {
                    c.reset_reference(&y, &jet)
                } else {
                    Ok(())
                };
                started.and_then(|()| c.step_reference(&y, &jet))
            }
        };
        let u = match u {
            Ok(u) => u,
            Err(e) => {
                diverged = Some((tk, format!("controller: {e}")));
                break 'run;
            }
        };
        if let Law::Estimated(e) = &mut law {
            // the drive applies u (the held one on a lost cycle)
            if let Err(err) = e.set_applied(&u) {
                diverged = Some((tk, format!("estimator: {err}")));
                break 'run;
            }
        }
        stats.add_u(&u, &R::VOLTAGE_LIMIT);
        if keep_trace {
            record(&mut trace, tk, &jet.r[0], &x, u.as_slice());
        }
        let mut on_substep = |t: f64, x: &State<N>| {
            let e = reference(&fitted.moves, t).r[0] - x.q;
            if e.amax() > fitted.divergence_error {
                return Err((
                    t,
                    format!(
                        "|r - q| = {:.3e} above divergence_error = {}",
                        e.amax(),
                        fitted.divergence_error
                    ),
                ));
            }
            stats.add_error(&e);
            Ok(())
        };
        if let Err(stop) =
            plant_period::<N, R>(fitted, integ, tk, &mut x, (&u_prev, &u), &mut on_substep)
        {
            diverged = Some(stop);
            break 'run;
        }
        u_prev = u;
    }
    if keep_trace && diverged.is_none() {
        let t = steps as f64 * ts;
        let r = reference(&fitted.moves, t).r[0];
        let last = trace.u.last().cloned().unwrap_or_else(|| vec![0.0; N]);
        record(&mut trace, t, &r, &x, &last);
    }
    let commands = stats.commands.iter().map(|c| c.to_vec()).collect();
    let measurement = match law {
        Law::Exact => "exact_state",
        Law::Estimated(_) => "estimator",
        Law::Sampled(..) => "sensors",
    };
    Some(ControllerRun {
        measurement,
        kind,
        metrics: stats.metrics(diverged),
        trace: keep_trace.then_some(trace),
        commands,
    })
}

/// The start state of every run, with a check that it is an equilibrium.
pub fn initial_state<const N: usize, R: RobotModel<N>>(
    fitted: &Fitted<N>,
) -> Result<State<N>, String> {
    let q0 = reference(&fitted.moves, 0.0).r[0];
    let (x0, u0) = static_equilibrium::<N, R>(&fitted.params, &q0)
        .map_err(|e| format!("no static equilibrium at r(0): {e}"))?;
    let xd = R::plant(&fitted.params, &x0, &u0).map_err(|e| e.to_string())?;
    let residual = xd.qd.amax().max(xd.pd.amax()).max(xd.m.amax());
    if residual > 1e-6 * (1.0 + x0.m.amax()) {
        return Err(format!(
            "the start state is not at rest (|x'| = {residual:e})"
        ));
    }
    Ok(x0)
}

#[cfg(test)]
mod tests {
    use super::{solve, symmetric_max_eigenvalue};
    use crate::runtime::nalgebra::{SMatrix, SVector};

    #[test]
    fn solve_needs_pivoting_and_reports_singular() {
        // a zero leading pivot: elimination without row exchange fails here
        let a = SMatrix::<f64, 3, 3>::new(0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0);
        let x = SVector::<f64, 3>::new(0.5, -1.0, 2.0);
        let got = solve(a, a * x).expect("regular");
        assert!((got - x).amax() < 1e-14, "{got}");
        let singular = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 4.0);
        assert!(solve(singular, SVector::<f64, 2>::new(1.0, 1.0)).is_none());
    }

    #[test]
    fn jacobi_finds_the_largest_eigenvalue() {
        // eigenvalues 1, 2, 4 rotated by an orthogonal Q
        let c = 0.6;
        let s = 0.8;
        let q = SMatrix::<f64, 3, 3>::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let d = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(1.0, 4.0, 2.0));
        let a = q * d * q.transpose();
        let top = symmetric_max_eigenvalue(a);
        assert!((top - 4.0).abs() < 1e-12, "{top}");
        let diag = SMatrix::<f64, 2, 2>::new(3.0, 0.0, 0.0, -1.0);
        assert!((symmetric_max_eigenvalue(diag) - 3.0).abs() < 1e-15);
    }
}
