//! Fixed-step integration of a generated plant model: classical RK4 with the
//! input held constant over the step (the zero-order hold of a sampled
//! controller when the step divides the control period).

use nalgebra::SVector;

use crate::{Error, PlantParams, Reference, RobotModel, State};

/// One RK4 step of length h of `M`'s plant from x with input u.
pub fn rk4_step<const N: usize, M: RobotModel<N>>(
    params: &PlantParams<N>,
    x: &State<N>,
    u: &SVector<f64, N>,
    h: f64,
) -> Result<State<N>, Error> {
    let k1 = M::plant(params, x, u)?;
    let k2 = M::plant(params, &x.add_scaled(0.5 * h, &k1), u)?;
    let k3 = M::plant(params, &x.add_scaled(0.5 * h, &k2), u)?;
    let k4 = M::plant(params, &x.add_scaled(h, &k3), u)?;
    let sum = k1
        .add_scaled(2.0, &k2)
        .add_scaled(2.0, &k3)
        .add_scaled(1.0, &k4);
    let next = x.add_scaled(h / 6.0, &sum);
    if next.is_finite() {
        Ok(next)
    } else {
        Err(Error::NonFiniteResult)
    }
}

/// The state `delay` seconds after `x` while `u_held` acts, from `M`'s plant
/// with its nominal parameters and `steps` RK4 steps (at least one): what a
/// state-feedback controller that samples x at t_k, and whose command acts
/// from t_k + delay on, must control. Exact linearization's compensation of
/// `[design] delay` (docs/design.md, "Computation delay"): evaluate control
/// (6)+(8) at the predicted state and the reference at t_k + delay. Without
/// a delay (`delay <= 0`) it is `x`. Allocation-free; its cost is `4 steps`
/// evaluations of [`RobotModel::plant`].
pub fn predict<const N: usize, M: RobotModel<N>>(
    x: &State<N>,
    u_held: &SVector<f64, N>,
    delay: f64,
    steps: usize,
) -> Result<State<N>, Error> {
    if delay.is_nan() || delay <= 0.0 {
        return Ok(*x);
    }
    let steps = steps.max(1);
    let h = delay / steps as f64;
    let params = M::nominal_params();
    let mut next = *x;
    for _ in 0..steps {
        next = rk4_step::<N, M>(&params, &next, u_held, h)?;
    }
    Ok(next)
}

/// Control (6)+(8) for the command that acts from `x` on, evaluated
/// [`RobotModel::LOOKAHEAD`] later along the designed error dynamics: the
/// sampled-data correction of the held command (docs/design.md,
/// "Lookahead"). `at` is the reference at the instant u acts (x's
/// instant), `ahead` the reference `LOOKAHEAD` after it. With the flat
/// state z = (q, q', q'', q''', q'''') of x ([`RobotModel::terms`]) and the
/// tracking error e = z - r at `at`, each joint's error is carried over
/// the lookahead by the flow of `e^(5) = -k e` (`LOOKAHEAD_FLOW`), and the
/// command is the nominal inverse dynamics ([`RobotModel::feedforward`],
/// control (6)'s inverse) at `z^ = r + e^` of `ahead` with `v = r^(5) - k
/// e^`. With `LOOKAHEAD` = 0 it is [`RobotModel::tracking_control`] at
/// `at`. Allocation-free.
///
/// Why: u is held over the period while control (6) cancels the arm's
/// dynamics only at the instant it is computed; on panda at 1 kHz the
/// held command leaves the coupled loop of exact linearization on the
/// state estimator at a slowest decay of 0.54 rad/s, half a period of
/// lookahead at 28.52 rad/s (`jointgen check`, `exact_linearization.coupled`).
pub fn lookahead_control<const N: usize, M: RobotModel<N>>(
    x: &State<N>,
    at: &Reference<N>,
    ahead: &Reference<N>,
) -> Result<SVector<f64, N>, Error> {
    if M::LOOKAHEAD.is_nan() || M::LOOKAHEAD <= 0.0 {
        return M::tracking_control(x, at);
    }
    let t = M::terms(x)?;
    let z = [x.q, x.qd, t.qdd, t.q3, t.q4];
    let mut carried = Reference::<N>::hold(SVector::zeros());
    let gains = M::LOOKAHEAD_FLOW.iter().zip(M::TRACKING_GAINS.iter());
    for (i, (flow, k)) in gains.enumerate() {
        let at_i = |v: &SVector<f64, N>| v.get(i).copied().unwrap_or(0.0);
        let mut e = [0.0; 5];
        for ((ej, zj), rj) in e.iter_mut().zip(&z).zip(&at.r) {
            *ej = at_i(zj) - at_i(rj);
        }
        let mut v = ahead.r.last().map_or(0.0, at_i);
        for ((row, kj), (out, rj)) in flow.iter().zip(k).zip(carried.r.iter_mut().zip(&ahead.r)) {
            let ej: f64 = row.iter().zip(&e).map(|(f, e)| f * e).sum();
            if let Some(o) = out.get_mut(i) {
                *o = at_i(rj) + ej;
            }
            v -= kj * ej;
        }
        if let Some(o) = carried.r.last_mut().and_then(|top| top.get_mut(i)) {
            *o = v;
        }
    }
    let (_, u) = M::feedforward(&carried)?;
    if u.iter().all(|u| u.is_finite()) {
        Ok(u)
    } else {
        Err(Error::NonFiniteResult)
    }
}
