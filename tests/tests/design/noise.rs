//! The command noise of `design::noise`: the discrete Lyapunov solver
//! against the Kronecker-product solution, and the predicted RMS of u
//! against a Monte Carlo run of the same sampled loop fed white noise.

use jointgen::design::{
    Lu, MAX_DOUBLINGS, Mat, SampledPlant, Sampling, discrete_lyapunov, spectral_radius, u_noise_rms,
};
use jointgen::robot::Measured;
use jointgen_tests::design::{planar2_shoulder, sampled_controller};

/// A deterministic non-normal matrix scaled to spectral radius 0.97.
fn stable_matrix(n: usize) -> Mat {
    let a = Mat::from_fn(n, n, |i, j| {
        if i == j {
            0.97 - 0.05 * i as f64
        } else if j == i + 1 {
            0.6
        } else {
            0.004 * ((3 * i + 7 * j) as f64).sin()
        }
    });
    a.scale(0.97 / spectral_radius(&a).expect("radius"))
}

/// vec(P) = (I - A (x) A)^-1 vec(Q): exact up to one LU.
fn kronecker_solution(a: &Mat, q: &Mat) -> Mat {
    let n = a.rows();
    let big = Mat::from_fn(n * n, n * n, |r, c| {
        let (i, k) = (r / n, r % n);
        let (j, l) = (c / n, c % n);
        let id = if r == c { 1.0 } else { 0.0 };
        id - a[(i, j)] * a[(k, l)]
    });
    let vq = Mat::from_fn(n * n, 1, |r, _| q[(r / n, r % n)]);
    let vp = Lu::new(&big).solve(&vq);
    Mat::from_fn(n, n, |i, k| vp[(i * n + k, 0)])
}

#[test]
fn discrete_lyapunov_matches_the_kronecker_solution() {
    let a = stable_matrix(6);
    let rho = spectral_radius(&a).expect("radius");
    assert!((rho - 0.97).abs() < 1e-9, "{rho}");
    let b = Mat::from_fn(6, 2, |i, j| 1.0 + (i * 2 + j) as f64 * 0.1);
    let q = b.mul(&b.t());
    let p = discrete_lyapunov(&a, &q).expect("stable");
    let exact = kronecker_solution(&a, &q);
    // doubling sums 2^k terms in k steps; the error is rounding, amplified
    // by the conditioning of I - A (x) A (~1 / (1 - rho^2) ~ 20 here)
    let err = p.sub(&exact).max_abs();
    assert!(
        err <= 1e-11 * exact.max_abs(),
        "error {err:e} of {:e}",
        exact.max_abs()
    );
    // the residual of the equation itself
    let res = a.mul(&p).mul(&a.t()).add(&q).sub(&p).max_abs();
    assert!(res <= 1e-12 * p.max_abs(), "residual {res:e}");
}

#[test]
fn discrete_lyapunov_refuses_an_unstable_loop() {
    let a = stable_matrix(4).scale(1.06);
    assert!(spectral_radius(&a).expect("radius") > 1.0);
    assert!(discrete_lyapunov(&a, &Mat::identity(4)).is_none());
    // and a marginal one: |z| = 1 never decays within MAX_DOUBLINGS
    const { assert!(MAX_DOUBLINGS >= 30) };
    assert!(discrete_lyapunov(&Mat::identity(3), &Mat::identity(3)).is_none());
}

/// A small deterministic generator of standard normal numbers
/// (xorshift64* and Box-Muller).
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn next(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// The loop of one planar2-like axis (link side) with its controller fed
/// white noise of standard deviation `sigma`: the predicted RMS of u and
/// the RMS over `steps` periods of a simulation of `z+ = M z + Bn n`.
fn predicted_and_simulated(delay: f64, sigma: f64, steps: usize) -> (f64, f64) {
    let ts = 1e-3;
    let model = planar2_shoulder(Measured::Link);
    let ctrl = sampled_controller(&model, 30.0, 250.0, ts, delay);
    let plant = SampledPlant::new(&model.a(), &model.b(), Sampling { ts, delay });
    let ctrls = [ctrl];
    let predicted = u_noise_rms(&plant, &model.c(), &ctrls, &[sigma * sigma]).expect("stable")[0];
    let m = plant.closed_loop(&model.c(), &ctrls);
    let (bn, u) = plant.noise_io(&ctrls);
    let mut z = Mat::zeros(m.rows(), 1);
    let mut normal = Normal(0x9e37_79b9_7f4a_7c15);
    let burn_in = steps / 20;
    let mut sum = 0.0;
    for k in 0..steps + burn_in {
        z = m.mul(&z).add(&bn.scale(sigma * normal.next()));
        if k >= burn_in {
            let uk = u.mul(&z)[(0, 0)];
            sum += uk * uk;
        }
    }
    (predicted, (sum / steps as f64).sqrt())
}

#[test]
fn the_predicted_command_noise_matches_a_monte_carlo_run() {
    // 2^20-count encoder: r^2 / 12 of r = 5.992e-6 rad
    let sigma = 5.992e-6 / 12f64.sqrt();
    for delay in [0.0, 0.5e-3, 1e-3] {
        let (predicted, simulated) = predicted_and_simulated(delay, sigma, 200_000);
        eprintln!(
            "delay {delay:e} s: RMS u predicted {predicted:.4e} V, simulated {simulated:.4e} V"
        );
        assert!(predicted > 0.0 && predicted.is_finite());
        // 200k periods; the loop forgets within ~1e3 of them, so the
        // sample RMS is within ~2 % of the true one (5 % is 2.5 sigma)
        let rel = (simulated / predicted - 1.0).abs();
        assert!(
            rel < 0.05,
            "delay {delay}: predicted {predicted} simulated {simulated}"
        );
    }
    // linear in the noise's standard deviation
    let (p1, _) = predicted_and_simulated(0.0, 1e-6, 10);
    let (p2, _) = predicted_and_simulated(0.0, 2e-6, 10);
    assert!((p2 / p1 - 2.0).abs() < 1e-9, "{p1} {p2}");
}
