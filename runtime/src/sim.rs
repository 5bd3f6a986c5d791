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
