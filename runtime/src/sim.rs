//! Fixed-step integration of a generated plant model: classical RK4 with the
//! input held constant over the step (the zero-order hold of a sampled
//! controller when the step divides the control period).

use nalgebra::SVector;

use crate::{Error, PlantParams, RobotModel, State};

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
