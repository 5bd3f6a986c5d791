//! The state estimator that feeds exact linearization from measurements
//! (DESIGN.md §3, docs/design.md "State estimator").
//!
//! Control (6)+(8) needs the whole state x = (q, q', p, p', m). The
//! estimator the runtime runs (`jointgen_runtime::StateEstimator`) predicts
//! with the nonlinear plant of the generated module (RK4 over Ts with the
//! inputs that acted, the computation delay included), so the couplings
//! through M(q) and h(q, q') are in the prediction, and corrects each
//! joint's five states from that joint's own measurements with a constant
//! gain: `x_i^ = x_i^- + L_i (y_i - C_i x_i^-)`. The step is one plant
//! evaluation per RK4 stage plus O(n) for the corrections; no covariance
//! is propagated (a dense 5n x 5n update would be O(n^3) per step).
//!
//! L_i is the steady-state current-estimator (Kalman) gain of the joint's
//! axis model (49) at M0, sampled by ZOH at Ts, with
//! - measurements: the signals the joint declares (`[drive.NAME] sensors`:
//!   link q, motor p, joint torque K (p - q), motor torque m), each with
//!   the variance `resolution^2 / 12 + noise^2`, floored at
//!   [`POSITION_FLOOR`]^2 / [`TORQUE_FLOOR`]^2 (an ideal sensor is trusted
//!   that much, and the Riccati equation stays well posed); without a
//!   `sensors` table, the measured position alone at the floor;
//! - process noise: white torques of intensity `link_torque` (N m sqrt(s),
//!   on the link, through 1/M0) and `motor_torque` (on the motor, through
//!   1/J): what the nominal model does not know (coupling errors, friction,
//!   drive data off by +-10 %), `Q = Ts Bw diag(.)^2 Bw'`.
//!
//! The gain comes from the filter's discrete Riccati equation `P = Phi P
//! Phi' - Phi P C' (C P C' + R)^-1 C P Phi' + Q` (a-priori P) solved by the
//! structure-preserving doubling algorithm, `L = P C' (C P C' + R)^-1`:
//! deterministic dense kernels only, so the emitted bytes are the same on
//! every CPU.

use super::axis::AxisModel;
use super::dense::{Mat, inverse};
use super::zoh::zoh;
use crate::robot::{EstimatorSettings, Measured, Sensors};

/// The signals an estimator gain has a column for, in this order: link
/// position q, motor position p, joint torque K (p - q), motor torque m.
pub const SIGNALS: usize = 4;
/// The smallest standard deviation a position measurement is given (rad or
/// m): an ideal sensor.
pub const POSITION_FLOOR: f64 = 1e-7;
/// The smallest standard deviation a torque measurement is given (N m or N).
pub const TORQUE_FLOOR: f64 = 1e-4;
/// Doublings at most; the iteration converges quadratically.
pub const MAX_DOUBLINGS: usize = 60;

/// Process-noise intensities of the estimator (N m sqrt(s)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorNoise {
    /// On the link (enters q'' through 1/M0).
    pub link_torque: f64,
    /// On the motor (enters p'' through 1/J).
    pub motor_torque: f64,
}

impl From<EstimatorSettings> for EstimatorNoise {
    /// The description's `[design.exact_linearization] estimator`.
    fn from(s: EstimatorSettings) -> Self {
        EstimatorNoise {
            link_torque: s.link_torque_noise,
            motor_torque: s.motor_torque_noise,
        }
    }
}

/// One joint's estimator gain: `gain[state][signal]` (states q, q', p, p',
/// m; signals as [`SIGNALS`]; zero columns for signals not measured), and
/// the eigenvalues' largest modulus of the estimation error's dynamics
/// `(I - L C) Phi`.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorGain {
    /// L, 5 x [`SIGNALS`].
    pub gain: [[f64; SIGNALS]; 5],
    /// Which signals are used.
    pub used: [bool; SIGNALS],
    /// Spectral radius of the error dynamics (< 1).
    pub radius: f64,
}

/// The a-priori covariance of the filter Riccati equation by doubling (the
/// control DARE's SDA on the dual, A = Phi', B = C'): `None` when it does
/// not converge (an undetectable axis) or a value is not finite.
pub fn filter_riccati(phi: &Mat, c: &Mat, q: &Mat, r: &Mat) -> Option<Mat> {
    let n = phi.rows();
    let rinv = inverse(r)?;
    let mut a = phi.t();
    let mut g = c.t().mul(&rinv).mul(c);
    let mut h = q.clone();
    let id = Mat::identity(n);
    for _ in 0..MAX_DOUBLINGS {
        let w = inverse(&id.add(&g.mul(&h)))?;
        let aw = a.mul(&w);
        let a_next = aw.mul(&a);
        let g_next = g.add(&aw.mul(&g).mul(&a.t()));
        let h_next = h.add(&a.t().mul(&h).mul(&w).mul(&a));
        if !(a_next.is_finite() && g_next.is_finite() && h_next.is_finite()) {
            return None;
        }
        let change = h_next.sub(&h).max_abs();
        let scale = h_next.max_abs();
        a = a_next;
        g = g_next;
        h = h_next;
        if change <= 1e-14 * scale {
            return Some(h.add(&h.t()).scale(0.5));
        }
    }
    None
}

/// The measurement rows of the signals, in [`SIGNALS`] order.
fn signal_rows(k: f64) -> [[f64; 5]; SIGNALS] {
    [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [-k, 0.0, k, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
    ]
}

/// The standard deviations of the signals a joint measures (`None`: not
/// measured), floored.
fn signal_sigmas(sensors: &Sensors, measured: Measured) -> [Option<f64>; SIGNALS] {
    let floor = |s: Option<crate::robot::Sensor>, f: f64| s.map(|s| s.variance().sqrt().max(f));
    if sensors.is_empty() {
        let mut out = [None; SIGNALS];
        out[match measured {
            Measured::Link => 0,
            Measured::Motor => 1,
        }] = Some(POSITION_FLOOR);
        return out;
    }
    [
        floor(sensors.link, POSITION_FLOOR),
        floor(sensors.motor, POSITION_FLOOR),
        floor(sensors.torque, TORQUE_FLOOR),
        floor(sensors.motor_torque, TORQUE_FLOOR),
    ]
}

/// The estimator gain of one joint (module docs); `Err` says why there is
/// none.
pub fn estimator_gain(
    model: &AxisModel,
    sensors: &Sensors,
    ts: f64,
    noise: EstimatorNoise,
) -> Result<EstimatorGain, String> {
    let p = model.params;
    let sigmas = signal_sigmas(sensors, model.measured);
    let rows = signal_rows(p.k);
    let used: Vec<usize> = (0..SIGNALS).filter(|&s| sigmas[s].is_some()).collect();
    let c = Mat::from_fn(used.len(), 5, |r, col| rows[used[r]][col]);
    let r = Mat::diag(
        &used
            .iter()
            .map(|&s| sigmas[s].map_or(0.0, |x| x * x))
            .collect::<Vec<_>>(),
    );
    let z = zoh(&model.a(), &model.b(), ts);
    let bw = Mat::from_fn(5, 2, |i, j| match (i, j) {
        (1, 0) => 1.0 / p.m0,
        (3, 1) => 1.0 / p.j,
        _ => 0.0,
    });
    let w = Mat::diag(&[
        noise.link_torque * noise.link_torque,
        noise.motor_torque * noise.motor_torque,
    ]);
    let q = bw.mul(&w).mul(&bw.t()).scale(ts);
    let pp = filter_riccati(&z.phi, &c, &q, &r).ok_or_else(|| {
        "the estimator's Riccati equation has no stabilising solution".to_string()
    })?;
    let s = c.mul(&pp).mul(&c.t()).add(&r);
    let l = pp
        .mul(&c.t())
        .mul(&inverse(&s).ok_or("singular innovation covariance")?);
    let err = Mat::identity(5).sub(&l.mul(&c)).mul(&z.phi);
    let radius = super::spectral::spectral_radius(&err).unwrap_or(f64::INFINITY);
    if !(l.is_finite() && radius < 1.0) {
        return Err(format!(
            "the estimator's error dynamics are not stable (radius {radius})"
        ));
    }
    let mut gain = [[0.0; SIGNALS]; 5];
    let mut used_flags = [false; SIGNALS];
    for (k, &sig) in used.iter().enumerate() {
        used_flags[sig] = true;
        for (st, row) in gain.iter_mut().enumerate() {
            row[sig] = l[(st, k)];
        }
    }
    Ok(EstimatorGain {
        gain,
        used: used_flags,
        radius,
    })
}
