//! The sampled controller of one axis, simulated step by step against the
//! continuous plant (RK4 with 50 substeps per sample, independent of the
//! ZOH matrices): current estimators, no computation delay, `u_k` from the
//! corrected estimates of step k. Shows that constant couplings and
//! constant references are rejected exactly, measures the tracking error
//! the continuous-time K_x, K_w leave in the sampled loop, that the
//! design on the ZOH model (`controller_domain = "discrete"`) tracks
//! polynomial references exactly at the samples and has the requested
//! sampled poles, and checks that the reverse-linearization variant
//! produces the same control sequence.

use jointgen::design::Mat;
use jointgen::design::PoleSet;
use jointgen::design::{
    AxisModel, AxisOutcome, AxisSpec, KxDesign, design_axis, extended_plant, h2, reverse_plant,
};
use jointgen::robot::{ControllerDomain, Measured};
use jointgen_tests::design::axis_a;

const TS: f64 = 1e-3;

fn axis() -> AxisModel {
    axis_a(Measured::Link)
}

fn designed(model: &AxisModel) -> AxisOutcome {
    designed_in(model, ControllerDomain::Continuous)
}

fn designed_in(model: &AxisModel, domain: ControllerDomain) -> AxisOutcome {
    let spec = AxisSpec {
        kx: KxDesign::Place(PoleSet::butterworth(5, 20.0).expect("poles")),
        observer: PoleSet::butterworth(6, 60.0).expect("poles"),
        reference: PoleSet::butterworth(6, 50.0).expect("poles"),
        ts: TS,
        delay: 0.0,
        kalman: None,
        domain,
    };
    design_axis(model, &spec).expect("design")
}

/// One RK4 step of x' = A x + N n + B u.
fn rk4(a: &Mat, nb: &Mat, x: &Mat, n: f64, u: f64, h: f64) -> Mat {
    let f = |x: &Mat| {
        a.mul(x)
            .add(&nb.block(0, 0, 5, 1).scale(n))
            .add(&nb.block(0, 1, 5, 1).scale(u))
    };
    let k1 = f(x);
    let k2 = f(&x.add(&k1.scale(h / 2.0)));
    let k3 = f(&x.add(&k2.scale(h / 2.0)));
    let k4 = f(&x.add(&k3.scale(h)));
    x.add(
        &k1.add(&k2.scale(2.0))
            .add(&k3.scale(2.0))
            .add(&k4)
            .scale(h / 6.0),
    )
}

/// A current estimator: predict with the applied u, correct with y.
struct Estimator {
    phi: Mat,
    gamma: Mat,
    l: Mat,
    c: Mat,
    xi: Mat,
}

impl Estimator {
    fn step(&mut self, u_prev: f64, y: f64) {
        let pred = self.phi.mul(&self.xi).add(&self.gamma.scale(u_prev));
        let innov = y - self.c.mul(&pred)[(0, 0)];
        self.xi = pred.add(&self.l.scale(innov));
    }
}

/// Which controller runs.
#[derive(Clone, Copy, PartialEq)]
enum Variant {
    Independent,
    Reverse,
}

/// Simulates `seconds` with coupling n(t) and reference r(t); returns
/// (t, q, r, u) per sample.
fn simulate(
    model: &AxisModel,
    out: &AxisOutcome,
    variant: Variant,
    seconds: f64,
    n: impl Fn(f64) -> f64,
    r: impl Fn(f64) -> f64,
) -> Vec<(f64, f64, f64, f64)> {
    let a = model.a();
    let nb = Mat::blocks(&[&[Some(&model.n()), Some(&model.b())]]);
    let kx = out.kx.clone().expect("Kx");
    let kw1 = out.kw1().expect("Kw1");
    let kw2 = out.kw2().expect("Kw2");
    let mut plant_est = match variant {
        Variant::Independent => Estimator {
            phi: out.discrete.phi_e.clone(),
            gamma: out.discrete.gamma_e.clone(),
            l: out.discrete.le.clone().expect("Le"),
            c: extended_plant(model).2,
            xi: Mat::zeros(6, 1),
        },
        Variant::Reverse => {
            let rl = out.reverse.as_ref().expect("reverse linearization");
            Estimator {
                phi: rl.phi_e.clone(),
                gamma: rl.gamma_e.clone(),
                l: rl.le.clone(),
                c: reverse_plant(model).2,
                xi: Mat::zeros(6, 1),
            }
        }
    };
    let mut ref_est = Estimator {
        phi: out.discrete.phi_r.clone(),
        gamma: Mat::zeros(6, 1),
        l: out.discrete.lr.clone(),
        c: h2(),
        xi: Mat::zeros(6, 1),
    };
    let mut x = Mat::zeros(5, 1);
    let mut u_prev = 0.0;
    let steps = (seconds / TS).round() as usize;
    let sub = 50;
    let mut log = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * TS;
        let y = model.c().mul(&x)[(0, 0)];
        plant_est.step(u_prev, y);
        ref_est.step(0.0, r(t));
        let xh = plant_est.xi.block(0, 0, 5, 1);
        let wh = plant_est.xi[(5, 0)];
        let feedback = kx.mul(&xh)[(0, 0)];
        let ff = kw2.mul(&ref_est.xi)[(0, 0)];
        let u = match variant {
            Variant::Independent => -feedback - kw1 * wh - ff,
            Variant::Reverse => -feedback - wh - ff,
        };
        log.push((t, x[(0, 0)], r(t), u));
        let h = TS / sub as f64;
        for s in 0..sub {
            x = rk4(&a, &nb, &x, n(t + s as f64 * h), u, h);
        }
        u_prev = u;
    }
    log
}

fn max_error(log: &[(f64, f64, f64, f64)], from: f64) -> f64 {
    log.iter()
        .filter(|e| e.0 >= from)
        .map(|e| (e.1 - e.2).abs())
        .fold(0.0, f64::max)
}

#[test]
fn constant_coupling_and_reference_are_rejected_exactly() {
    let model = axis();
    let out = designed(&model);
    let log = simulate(&model, &out, Variant::Independent, 4.0, |_| 0.7, |_| 0.3);
    let e = max_error(&log, 3.5);
    eprintln!("constant n = 0.7, step r = 0.3: max |q - r| over [3.5, 4] s = {e:.3e}");
    // Integral action: only the decaying transient (slowest pole 6.2 1/s,
    // e^-21 after 3.5 s) and RK4 error remain.
    assert!(e < 1e-6, "{e:e}");
}

#[test]
fn tracking_error_left_by_the_continuous_design() {
    let model = axis();
    let out = designed(&model);
    // A ramp, a parabola and a smooth motion, each with a constant coupling.
    type Case = (&'static str, fn(f64) -> f64, f64);
    let cases: [Case; 3] = [
        ("ramp 1 rad/s", |t| t, 1e-7),
        ("parabola 1 rad/s^2", |t| 0.5 * t * t, 5e-5),
        ("0.5 sin(2 t)", |t| 0.5 * (2.0 * t).sin(), 3e-4),
    ];
    for (name, r, bound) in cases {
        let log = simulate(&model, &out, Variant::Independent, 4.0, |_| 0.7, r);
        let e = max_error(&log, 3.0);
        eprintln!("{name}: max |q - r| over [3, 4] s = {e:.3e} rad");
        // Measured: ramp 7e-9 (exact up to the transient), parabola 9e-6,
        // sine 1.4e-4. The last two are first order in Ts (at Ts = 0.1 ms:
        // 9e-7 and 1.5e-5): the ZOH holds u for a sample while the
        // continuous K_w2 assumes a continuous u. Bounds: ~3-5x these.
        assert!(e < bound, "{name}: {e:e}");
    }
}

#[test]
fn discrete_design_tracks_polynomial_references_exactly_at_the_samples() {
    // K_x and K_w solved on the ZOH model: the steady state x = X w holds
    // at every sampling instant for references of degree <= 5 (the
    // reference model W2), so what is left after the transient is the
    // RK4 error of the simulated plant; the continuous design's errors of
    // the test above are first order in Ts.
    let model = axis();
    let continuous = designed(&model);
    let discrete = designed_in(&model, ControllerDomain::Discrete);
    type Case = (&'static str, fn(f64) -> f64);
    let cases: [Case; 3] = [
        ("ramp 1 rad/s", |t| t),
        ("parabola 1 rad/s^2", |t| 0.5 * t * t),
        ("quintic 0.1 t^5", |t| 0.1 * t.powi(5)),
    ];
    for (name, r) in cases {
        let e_d = max_error(
            &simulate(&model, &discrete, Variant::Independent, 4.0, |_| 0.7, r),
            3.0,
        );
        let e_c = max_error(
            &simulate(&model, &continuous, Variant::Independent, 4.0, |_| 0.7, r),
            3.0,
        );
        let scale = r(4.0).abs();
        eprintln!(
            "{name}: max |q - r| over [3, 4] s: discrete {e_d:.3e}, continuous {e_c:.3e} rad (|r(4)| = {scale})"
        );
        // What remains: the transient (slowest designed |z| = exp(-6.2
        // Ts), e^-18.5 = 9e-9 of the initial error after 3 s) and RK4's
        // error, relative to the size of r.
        assert!(e_d < 1e-7 * (1.0 + scale), "{name}: {e_d:e}");
    }
    // The quintic shows the difference: the continuous K_w2 misses by
    // a first-order-in-Ts error on r'' .. r^(5).
    let quintic = |t: f64| 0.1 * t.powi(5);
    let e_c = max_error(
        &simulate(
            &model,
            &continuous,
            Variant::Independent,
            4.0,
            |_| 0.7,
            quintic,
        ),
        3.0,
    );
    let e_d = max_error(
        &simulate(
            &model,
            &discrete,
            Variant::Independent,
            4.0,
            |_| 0.7,
            quintic,
        ),
        3.0,
    );
    assert!(e_d < 1e-3 * e_c, "discrete {e_d:e} vs continuous {e_c:e}");
}

#[test]
fn discrete_design_has_the_requested_sampled_poles() {
    // The sampled loop of one exact axis is block triangular (separation):
    // its eigenvalues are eig(Phi - Gamma Kx) and the observer's. On the
    // ZOH model the controller's are exactly exp(s_i Ts); the continuous
    // K_x run at Ts moves them.
    let model = axis();
    let wanted: Vec<(f64, f64)> = {
        let p = PoleSet::butterworth(5, 20.0).expect("poles");
        let mut v: Vec<(f64, f64)> = p.real.iter().map(|&s| (s, 0.0)).collect();
        for &(re, im) in &p.pairs {
            v.push((re, im));
            v.push((re, -im));
        }
        v
    };
    let z_of = |(re, im): (f64, f64)| {
        let m = (re * TS).exp();
        (m * (im * TS).cos(), m * (im * TS).sin())
    };
    let nearest = |out: &AxisOutcome, z: (f64, f64)| {
        out.eig41_discrete
            .as_ref()
            .expect("sampled eigenvalues")
            .iter()
            .map(|e| (e.re - z.0).hypot(e.im - z.1))
            .fold(f64::INFINITY, f64::min)
    };
    let discrete = designed_in(&model, ControllerDomain::Discrete);
    let continuous = designed(&model);
    let mut worst_c: f64 = 0.0;
    for &s in &wanted {
        let z = z_of(s);
        let d = nearest(&discrete, z);
        worst_c = worst_c.max(nearest(&continuous, z));
        // distinct poles of a 5th-order placement: rounding of the
        // placement and of the 11 x 11 eigenvalue problem, ~1e-13
        assert!(
            d < 1e-10,
            "pole {s:?}: nearest sampled eigenvalue {d:e} away"
        );
    }
    eprintln!("continuous K_x at Ts: a requested exp(s Ts) is up to {worst_c:.3e} from the loop's");
    assert!(
        worst_c > 1e-6,
        "the continuous design should differ: {worst_c:e}"
    );
}

#[test]
fn reverse_linearization_gives_the_same_control_sequence() {
    // For a single axis both variants have the same closed-loop poles and
    // integral action, which fixes the controller from (y, r) to u
    // uniquely: the control sequences agree to rounding.
    let model = axis();
    let out = designed(&model);
    let n = |t: f64| 0.7 + 0.3 * (5.0 * t).sin();
    let r = |t: f64| 0.5 * (2.0 * t).sin();
    let a = simulate(&model, &out, Variant::Independent, 2.0, n, r);
    let b = simulate(&model, &out, Variant::Reverse, 2.0, n, r);
    let umax = a.iter().map(|e| e.3.abs()).fold(0.0, f64::max);
    let du = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.3 - y.3).abs())
        .fold(0.0, f64::max);
    eprintln!("max |u_PI - u_RL| = {du:.3e} (max |u| = {umax:.3e})");
    // Two different observer realisations of one transfer function: their
    // gains differ by decades, rounding differs at ~1e-10 relative.
    assert!(du < 1e-7 * umax, "{du:e} vs {umax:e}");
}
