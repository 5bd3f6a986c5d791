//! What sensor noise does to the command: the RMS of u caused by white
//! measurement noise, from the sampled closed loop's discrete Lyapunov
//! equation (DESIGN.md §3, "Sensor noise").
//!
//! The loop of [`SampledPlant::closed_loop`] is `z+ = M z + Bn n(k+1)`,
//! `u(k) = U z(k)`, where `n` is the noise on each axis's measured position
//! (it enters the current estimator through its gain, `Bn` holds Le_i in
//! estimator i's rows) and `U` stacks the control rows. With n white of
//! covariance `R = diag(sigma_i^2)` the stationary covariance of z solves
//! `P = M P M' + Bn R Bn'` and `var u_i = U_i P U_i'`. A quantiser of
//! resolution r is the white noise of variance r^2 / 12 (the error is
//! uniform when the signal crosses many counts per period), so this is the
//! prediction of `u_noise_rms` of `simulate` for a `[sensors]` table.

use super::axis::SampledController;
use super::coupled::SampledPlant;
use super::dense::Mat;

/// Doublings of [`discrete_lyapunov`] at most: after k of them the sum
/// holds 2^k terms, enough for a loop whose radius is 1 - 1e-9.
pub const MAX_DOUBLINGS: usize = 40;

/// The solution of `P = A P A' + Q` (A with spectral radius < 1), by
/// doubling (Smith): `P_{k+1} = P_k + A_k P_k A_k'`, `A_{k+1} = A_k^2`,
/// i.e. the series `sum_j A^j Q A'^j` summed 2^k terms at a time. Stops
/// when `A_k` has decayed to 1e-15 of 1 (the remaining terms are below the
/// rounding of P); `None` when it has not after [`MAX_DOUBLINGS`] (radius at
/// or above 1, or too close to it) or a value is not finite.
pub fn discrete_lyapunov(a: &Mat, q: &Mat) -> Option<Mat> {
    let mut ak = a.clone();
    let mut p = q.clone();
    for _ in 0..MAX_DOUBLINGS {
        p = p.add(&ak.mul(&p).mul(&ak.t()));
        if !p.is_finite() {
            return None;
        }
        if ak.max_abs() < 1e-15 {
            return Some(p.add(&p.t()).scale(0.5));
        }
        ak = ak.mul(&ak);
    }
    None
}

impl SampledPlant {
    /// The noise input `Bn` (one column per controller) and the control
    /// rows `U` (one row per controller) of [`SampledPlant::closed_loop`]'s
    /// state, in its layout.
    pub fn noise_io(&self, ctrls: &[SampledController]) -> (Mat, Mat) {
        let nx = self.phi.rows();
        let nu = ctrls.len();
        let delayed = !self.is_undelayed(ctrls);
        let first = if delayed { nx + nu } else { nx };
        let dim = first + ctrls.iter().map(|c| c.phi_e.rows()).sum::<usize>();
        let mut bn = Mat::zeros(dim, nu);
        let mut u = Mat::zeros(nu, dim);
        let mut at = first;
        for (i, c) in ctrls.iter().enumerate() {
            bn.set_block(at, i, &c.le);
            let (kp, ku) = match &c.delay {
                Some(d) if delayed => (&d.kp, d.ku),
                _ => (&c.ke, 0.0),
            };
            u.set_block(i, at, &kp.scale(-1.0));
            if delayed {
                u[(i, nx + i)] = -ku;
            }
            at += c.phi_e.rows();
        }
        (bn, u)
    }
}

/// The stationary RMS of every u_i when axis i's measured position carries
/// white noise of variance `variances[i]`; `None` when the loop is not
/// stable enough for [`discrete_lyapunov`].
pub fn u_noise_rms(
    plant: &SampledPlant,
    cy: &Mat,
    ctrls: &[SampledController],
    variances: &[f64],
) -> Option<Vec<f64>> {
    let m = plant.closed_loop(cy, ctrls);
    let (bn, u) = plant.noise_io(ctrls);
    let q = bn.mul(&Mat::diag(variances)).mul(&bn.t());
    let p = discrete_lyapunov(&m, &q)?;
    let var = u.mul(&p).mul(&u.t());
    Some(
        (0..ctrls.len())
            .map(|i| var[(i, i)].max(0.0).sqrt())
            .collect(),
    )
}
