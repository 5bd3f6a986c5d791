//! The state estimator that feeds exact linearization from measurements:
//! it reconstructs x = (q, q', p, p', m) from what a real joint measures
//! (link and motor encoders, a joint-torque sensor, the motor torque) and
//! the commands the drives applied.
//!
//! Each period it predicts with the generated plant at its nominal
//! parameters ([`RobotModel::plant`], RK4; the computation delay honoured:
//! u(k-2) acts for `DELAY`, u(k-1) for the rest of the period), then
//! corrects every joint's five states from that joint's measurements with
//! the constant gain the generator designed ([`RobotModel::ESTIMATOR_GAIN`]:
//! the steady-state Kalman gain of the joint's axis model, docs/design.md,
//! "State estimator"). Its cost is `4 * steps` plant evaluations and O(n)
//! for the corrections; no covariance is propagated. Allocation-free.
//!
//! One period of a real loop, with the delay compensation of control (6):
//! ```text
//! x^ = estimator.step(&y(t_k))?;                      // estimate at t_k
//! let x_act = sim::predict::<N, R>(&x^, &u_prev, R::DELAY, steps)?;
//! u = R::tracking_control(&x_act, &reference(t_k + R::DELAY))?;
//! estimator.set_applied(&u_drive_applied)?;           // after any limiter
//! ```

use core::marker::PhantomData;

use nalgebra::SVector;

use crate::sim::rk4_step;
use crate::{Error, RobotModel, State};

/// What the joints measure at one sampling instant; entries of a signal the
/// robot does not measure (a zero column of [`RobotModel::ESTIMATOR_GAIN`])
/// are not read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements<const N: usize> {
    /// Link positions q (link-side encoders).
    pub link: SVector<f64, N>,
    /// Motor positions p referred to the link side (motor encoders over
    /// the gear ratio).
    pub motor: SVector<f64, N>,
    /// Joint torques K (p - q) (torque sensors in the elastic elements).
    pub torque: SVector<f64, N>,
    /// Motor torques m (from the motor currents).
    pub motor_torque: SVector<f64, N>,
}

impl<const N: usize> Measurements<N> {
    /// Link and motor positions; no torque measurement.
    pub fn positions(link: SVector<f64, N>, motor: SVector<f64, N>) -> Self {
        Measurements {
            link,
            motor,
            torque: SVector::zeros(),
            motor_torque: SVector::zeros(),
        }
    }

    /// The four signals of joint `i` (link, motor, torque, motor torque).
    fn joint(&self, i: usize) -> [Option<f64>; 4] {
        [
            self.link.get(i).copied(),
            self.motor.get(i).copied(),
            self.torque.get(i).copied(),
            self.motor_torque.get(i).copied(),
        ]
    }
}

/// The estimator of [`RobotModel`] `R` (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateEstimator<const N: usize, R> {
    x: State<N>,
    /// u(k-1): acts from t_(k-1) + DELAY.
    u_now: SVector<f64, N>,
    /// u(k-2): acts until t_(k-1) + DELAY.
    u_held: SVector<f64, N>,
    steps: usize,
    model: PhantomData<R>,
}

impl<const N: usize, R: RobotModel<N>> StateEstimator<N, R> {
    /// An estimator at `x0`, the drives holding `u0`, predicting with
    /// `steps` RK4 steps per period (at least 1; the stiff drives of an arm
    /// like the Panda want a step of Ts / 2 or less).
    pub fn new(x0: State<N>, u0: SVector<f64, N>, steps: usize) -> Self {
        StateEstimator {
            x: x0,
            u_now: u0,
            u_held: u0,
            steps: steps.max(1),
            model: PhantomData,
        }
    }

    /// Restart at `x0` with the drives holding `u0`.
    pub fn reset(&mut self, x0: State<N>, u0: SVector<f64, N>) {
        *self = Self::new(x0, u0, self.steps);
    }

    /// The current estimate.
    pub fn estimate(&self) -> &State<N> {
        &self.x
    }

    /// The command applied last (u(k-1) after [`Self::set_applied`]).
    pub fn last_applied(&self) -> SVector<f64, N> {
        self.u_now
    }

    /// x over one period from the estimate with the inputs that acted.
    fn predicted(&self) -> Result<State<N>, Error> {
        let ts = R::SAMPLE_TIME;
        let delay = R::DELAY.clamp(0.0, ts);
        let params = R::nominal_params();
        let mut x = self.x;
        let segments = [(delay, &self.u_held), (ts - delay, &self.u_now)];
        for (len, u) in segments {
            if len <= 0.0 {
                continue;
            }
            let steps = (libm::ceil(self.steps as f64 * len / ts) as usize).max(1);
            let h = len / steps as f64;
            for _ in 0..steps {
                x = rk4_step::<N, R>(&params, &x, u, h)?;
            }
        }
        Ok(x)
    }

    /// The estimate at the new sampling instant from the measurements taken
    /// there: predict one period, correct. Non-finite measurements in a
    /// used signal are refused and change nothing.
    pub fn step(&mut self, y: &Measurements<N>) -> Result<State<N>, Error> {
        for (i, gain) in R::ESTIMATOR_GAIN.iter().enumerate() {
            for (s, v) in y.joint(i).iter().enumerate() {
                if used(gain, s) && !v.is_some_and(f64::is_finite) {
                    return Err(Error::NonFiniteInput);
                }
            }
        }
        let mut x = self.predicted()?;
        let stiffness = R::nominal_params().stiffness;
        for (i, (gain, k)) in R::ESTIMATOR_GAIN.iter().zip(stiffness).enumerate() {
            let (Some(q), Some(p), Some(m)) = (x.q.get(i), x.p.get(i), x.m.get(i)) else {
                continue;
            };
            let expected = [*q, *p, k * (p - q), *m];
            let mut dx = [0.0; 5];
            for (s, (e, v)) in expected.iter().zip(y.joint(i)).enumerate() {
                let Some(v) = v.filter(|_| used(gain, s)) else {
                    continue;
                };
                let innovation = v - e;
                for (d, row) in dx.iter_mut().zip(gain) {
                    *d += row.get(s).copied().unwrap_or(0.0) * innovation;
                }
            }
            for (component, d) in [&mut x.q, &mut x.qd, &mut x.p, &mut x.pd, &mut x.m]
                .into_iter()
                .zip(dx)
            {
                if let Some(c) = component.get_mut(i) {
                    *c += d;
                }
            }
        }
        if !x.is_finite() {
            return Err(Error::NonFiniteResult);
        }
        self.x = x;
        Ok(x)
    }

    /// A period without measurements (a lost cycle): predict only.
    pub fn predict_only(&mut self) -> Result<State<N>, Error> {
        self.x = self.predicted()?;
        Ok(self.x)
    }

    /// The command the drives apply from this period on (after any external
    /// limiter; the held command on a lost cycle). Non-finite: refused.
    pub fn set_applied(&mut self, u: &SVector<f64, N>) -> Result<(), Error> {
        if !u.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFiniteInput);
        }
        self.u_held = self.u_now;
        self.u_now = *u;
        Ok(())
    }
}

/// Whether signal `s` has a non-zero column in one joint's gain.
fn used(gain: &[[f64; 4]; 5], s: usize) -> bool {
    gain.iter().any(|row| row.get(s).is_some_and(|g| *g != 0.0))
}
