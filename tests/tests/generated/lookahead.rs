//! `sim::lookahead_control` (docs/design.md, "Lookahead") against an
//! independent computation: the tracking error's flow integrated here by
//! fine RK4 of `e^(5) = -k e` (not the module's `LOOKAHEAD_FLOW`), the
//! carried flat state fed forward. And without a lookahead it is control
//! (6)+(8) at the instant.

use jointgen_generated::robots::{planar2, spong1};
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::sim::lookahead_control;
use jointgen_runtime::{Reference, RobotModel, State};
use jointgen_tests::{SplitMix64, normwise_ratio};

fn random<const N: usize>(rng: &mut SplitMix64) -> (State<N>, Reference<N>) {
    let mut draw = |lo: f64, hi: f64| lo + (hi - lo) * rng.unit();
    let q = SVector::<f64, N>::from_fn(|_, _| draw(-1.5, 1.5));
    let x = State {
        q,
        qd: SVector::from_fn(|_, _| draw(-1.0, 1.0)),
        p: SVector::from_fn(|i, _| q[i] + draw(-0.01, 0.01)),
        pd: SVector::from_fn(|_, _| draw(-1.0, 1.0)),
        m: SVector::from_fn(|_, _| draw(-5.0, 5.0)),
    };
    // a reference near the state (errors of a few mrad and their rates)
    let mut r = [SVector::<f64, N>::zeros(); 6];
    r[0] = SVector::from_fn(|i, _| q[i] + draw(-3e-3, 3e-3));
    for d in r.iter_mut().skip(1) {
        *d = SVector::from_fn(|_, _| draw(-2.0, 2.0));
    }
    (x, Reference { r })
}

/// The error's flow over `len` by 4000 RK4 steps (error per step ~ (|s|
/// h)^5 / 120 ~ 1e-19 at planar2's 60 rad/s poles).
fn carried(k: &[f64; 5], e: [f64; 5], len: f64) -> [f64; 5] {
    let f = |e: &[f64; 5]| {
        let top = -(0..5).map(|j| k[j] * e[j]).sum::<f64>();
        [e[1], e[2], e[3], e[4], top]
    };
    let steps = 4000;
    let h = len / steps as f64;
    let mut e = e;
    for _ in 0..steps {
        let at = |a: &[f64; 5], b: &[f64; 5], s: f64| core::array::from_fn(|i| a[i] + s * b[i]);
        let k1 = f(&e);
        let k2 = f(&at(&e, &k1, h / 2.0));
        let k3 = f(&at(&e, &k2, h / 2.0));
        let k4 = f(&at(&e, &k3, h));
        e = core::array::from_fn(|i| e[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    e
}

/// planar2 ships half a period of lookahead. Over 32 random states and
/// references (`ahead` an unrelated second reference: the function must
/// take r^(j) at `ahead`), u agrees with the independent computation to
/// 1e-10 relative (measured in the assertion message; the flows agree to
/// ~1e-15, the rest is feedforward's rounding).
#[test]
fn lookahead_control_carries_the_error_along_the_designed_dynamics() {
    type R = planar2::Planar2;
    const N: usize = planar2::N;
    assert!((R::LOOKAHEAD - 0.5 * R::SAMPLE_TIME).abs() < 1e-15);
    let mut rng = SplitMix64(11);
    let mut worst = 0.0f64;
    for _ in 0..32 {
        let (x, at) = random::<N>(&mut rng);
        let (_, ahead) = random::<N>(&mut rng);
        let u = lookahead_control::<N, R>(&x, &at, &ahead).expect("finite");
        let t = R::terms(&x).expect("terms");
        let z = [x.q, x.qd, t.qdd, t.q3, t.q4];
        let mut jet = Reference::<N>::hold(SVector::zeros());
        for (i, k) in R::TRACKING_GAINS.iter().enumerate() {
            let e = carried(
                k,
                core::array::from_fn(|j| z[j][i] - at.r[j][i]),
                R::LOOKAHEAD,
            );
            for (j, ej) in e.iter().enumerate() {
                jet.r[j][i] = ahead.r[j][i] + ej;
            }
            jet.r[5][i] = ahead.r[5][i] - k.iter().zip(&e).map(|(k, e)| k * e).sum::<f64>();
        }
        let (_, want) = R::feedforward(&jet).expect("feedforward");
        worst = worst.max(normwise_ratio(u.as_slice(), want.as_slice(), 1.0));
    }
    assert!(worst < 1e-10, "worst relative error {worst:e}");
}

/// Without a lookahead (spong1) it is control (6)+(8) at `at`; `ahead` is
/// not read.
#[test]
fn without_a_lookahead_it_is_the_tracking_control() {
    type R = spong1::Spong1;
    assert!(R::LOOKAHEAD.abs() < 1e-300);
    let mut rng = SplitMix64(3);
    for _ in 0..8 {
        let (x, at) = random::<1>(&mut rng);
        let (_, ahead) = random::<1>(&mut rng);
        let u = lookahead_control::<1, R>(&x, &at, &ahead).expect("finite");
        let want = R::tracking_control(&x, &at).expect("finite");
        assert!(normwise_ratio(u.as_slice(), want.as_slice(), 1.0) < 1e-15);
    }
}
