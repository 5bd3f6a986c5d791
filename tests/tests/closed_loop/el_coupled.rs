//! The coupled check of exact linearization on the state estimator
//! (`exact_linearization.coupled`, docs/design.md "Exact linearization in
//! the coupled check") against the generated loop itself: the plant held
//! at rest at the check's worst sample, started a little off, closed with
//! the generated control (6)+(8) (`sim::lookahead_control`: at the instant
//! u acts, or `LOOKAHEAD` past it) on the runtime's `StateEstimator` and
//! `sim::predict` across the delay, integrated with fine RK4 sub-steps.
//! The deviation's late envelope must grow or decay at the rate the check
//! predicts, -ln(rho) / Ts: the linear check and the nonlinear loop are
//! computed independently (the check never runs the generated code).

use jointgen_generated::robots::{kinova, planar2, spong1};
use jointgen_generated::simulation::closed_loop::static_equilibrium;
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::sim::{lookahead_control, predict, rk4_step};
use jointgen_runtime::{Measurements, Reference, RobotModel, StateEstimator};
use jointgen_tests::workspace_dir;

/// Plant sub-steps per period (the plant, not the controller: fine enough
/// that its RK4 is the exact flow to far below the envelope's tolerance).
const SUBSTEPS: usize = 20;

/// The coupled-check row of exact linearization in `design`'s checks.
fn el_coupled_row(design: &jointgen::design::Design) -> &jointgen::design::Check {
    design
        .checks
        .iter()
        .find(|c| {
            c.condition == "coupled"
                && c.variant == Some(jointgen::design::Variant::ExactLinearization)
        })
        .expect("the exact-linearization coupled row")
}

/// The check's worst sample and predicted rate for `robots/NAME.toml`;
/// where the loop is unstable its row names the computed change (half the
/// sample time and delay) with its radius.
fn predicted(name: &str) -> (Vec<f64>, f64) {
    let path = workspace_dir().join(format!("robots/{name}.toml"));
    let robot = jointgen::robot::load(&path, &jointgen::FsFiles).expect("shipped robot");
    let analysis = jointgen::pipeline::analyse(&robot).expect("analysis");
    let row = el_coupled_row(&analysis.design);
    let half = format!("Ts = {} s", robot.design.sample_time / 2.0);
    assert_eq!(row.detail.contains(&half), !row.holds, "{}", row.detail);
    let c = analysis
        .design
        .exact_linearization
        .coupled
        .expect("check and design compute the exact-linearization loop");
    assert_eq!(c.estimator_steps, 1);
    (c.worst_sample, c.slowest_decay)
}

/// max |x - x*| over q, p (rad) in each window of `window` periods.
fn envelope<const N: usize, R: RobotModel<N>>(
    q0: &[f64],
    periods: usize,
    window: usize,
) -> Vec<f64> {
    let params = R::nominal_params();
    let q0 = SVector::<f64, N>::from_fn(|i, _| q0[i]);
    let (rest, u_rest) = static_equilibrium::<N, R>(&params, &q0).expect("equilibrium");
    let mut x = rest;
    for i in 0..N {
        // a small kick on every link and motor: the loop is linear there
        x.q[i] += 1e-5 * (1.0 + i as f64 * 0.37);
        x.p[i] -= 2e-5 * (1.0 - i as f64 * 0.29);
        x.pd[i] -= 1e-4 * (1.0 + i as f64 * 0.21);
    }
    let mut est = StateEstimator::<N, R>::new(rest, u_rest, 1);
    let reference = Reference::hold(q0);
    let (ts, delay) = (R::SAMPLE_TIME, R::DELAY);
    let h = ts / SUBSTEPS as f64;
    let mut u = u_rest;
    let mut out = Vec::new();
    let mut peak = 0.0f64;
    for k in 0..periods {
        // every signal the estimator may read, exact
        let mut y = Measurements::positions(x.q, x.p);
        y.torque = (x.p - x.q).component_mul(&SVector::from(params.stiffness));
        y.motor_torque = x.m;
        let xe = est.step(&y).expect("estimator");
        let x_act = predict::<N, R>(&xe, &u, delay, 1).expect("prediction");
        let u_prev = u;
        u = lookahead_control::<N, R>(&x_act, &reference, &reference).expect("control (6)");
        est.set_applied(&u).expect("finite");
        // the plant over [t_k, t_k+1): u_prev until the delay, then u
        for s in 0..SUBSTEPS {
            let t0 = s as f64 * h;
            let cut = (delay - t0).clamp(0.0, h);
            if cut > 0.0 {
                x = rk4_step::<N, R>(&params, &x, &u_prev, cut).expect("plant");
            }
            if h - cut > 0.0 {
                x = rk4_step::<N, R>(&params, &x, &u, h - cut).expect("plant");
            }
        }
        let dev = (x.q - rest.q).amax().max((x.p - rest.p).amax());
        peak = peak.max(dev);
        if (k + 1) % window == 0 {
            out.push(peak);
            peak = 0.0;
        }
    }
    out
}

/// The rate of the envelope between its last windows, per second.
fn rate(env: &[f64], window_s: f64, from: usize) -> f64 {
    let (a, b) = (env[from], env[env.len() - 1]);
    (a / b).ln() / (window_s * (env.len() - 1 - from) as f64)
}

/// spong1: the check says decaying at 15.3 rad/s (a pair at 45 rad/s; the
/// next mode decays at 39.8 rad/s, so after 0.3 s the pair is what is
/// left); kinova (the shipped 4 kHz, one period of delay, half a period of
/// lookahead): decaying at 37.76 rad/s. Measured: 15.23 / 38.29 rad/s
/// (check 15.31 / 37.76).
/// Tolerance 5 % of the rate: a window's peak samples the pair's
/// oscillation at a phase that moves from window to window (one period
/// per window). planar2: below.
#[test]
fn the_loop_of_the_generated_code_decays_or_grows_as_the_check_says() {
    let (q, want) = predicted("spong1");
    // 1 s in windows of 140 ms (one 45 rad/s period); the rate from 0.28 s
    let env = envelope::<1, spong1::Spong1>(&q, 980, 140);
    let got = rate(&env, 0.14, 2);
    assert!(
        (got - want).abs() <= 0.05 * want.abs(),
        "spong1: simulated {got:.3} rad/s, check {want:.3}"
    );

    let (q, want) = predicted("kinova");
    // 0.35 s at 4 kHz in windows of 25 ms
    let env = envelope::<6, kinova::Kinova>(&q, 1400, 100);
    let got = rate(&env, 0.025, 4);
    assert!(
        (got - want).abs() <= 0.05 * want.abs(),
        "kinova: simulated {got:.3} rad/s, check {want:.3}"
    );
}

/// planar2 ships `lookahead = 0.5`: control (6) half a period past the
/// instant u acts. The check says its slowest mode decays at 45.65 rad/s
/// (29.82 without the lookahead, where this loop's envelope fell at 35.1
/// rad/s). planar2's slow modes lie close together (see above), so the
/// envelope over 0.24 .. 0.5 s (windows of 20 ms) mixes the slowest with
/// faster ones and cannot give the slowest alone: measured 48.17 rad/s
/// (49.0 .. 51.3 with windows of 20 .. 100 ms over 0.6 s). What it can
/// show: the generated loop decays no slower than the check says (5 %,
/// the envelope's phase error) and not at the lookahead-free rate, and not
/// much faster (15 %: no faster mode than the check's 45.65 may dominate
/// past 0.24 s unless the check missed the lookahead).
#[test]
fn planar2s_lookahead_loop_decays_as_the_check_says() {
    const { assert!(planar2::LOOKAHEAD > 0.0, "planar2 ships a lookahead") };
    let (q, want) = predicted("planar2");
    assert!(want > 40.0, "{want}");
    let env = envelope::<2, planar2::Planar2>(&q, 500, 20);
    let got = rate(&env, 0.02, 12);
    assert!(
        got >= 0.95 * want && got <= 1.15 * want,
        "planar2: simulated {got:.3} rad/s, check {want:.3}"
    );
}

/// Without its lookahead kinova's loop is unstable (growing at 14.28
/// rad/s): the failed row names the computed changes, the loop at the
/// worst sample with half a period of lookahead and with half the sample
/// time and delay, and their radii there.
#[test]
fn a_failed_row_names_the_halved_period_and_its_radius() {
    let path = workspace_dir().join("robots/kinova.toml");
    let mut robot = jointgen::robot::load(&path, &jointgen::FsFiles).expect("shipped robot");
    robot.design.exact_linearization.lookahead = 0.0;
    let analysis = jointgen::pipeline::analyse(&robot).expect("analysis");
    let row = el_coupled_row(&analysis.design);
    assert!(!row.holds, "{}", row.detail);
    assert!(row.detail.contains("Ts = 0.000125 s"), "{}", row.detail);
    assert!(row.detail.contains("1.000644"), "{}", row.detail);
    // and the computed lookahead change, which the shipped file takes
    assert!(
        row.detail
            .contains("`[design.exact_linearization] lookahead = 0.5` gives radius 0.990604"),
        "{}",
        row.detail
    );
    let c = analysis
        .design
        .exact_linearization
        .coupled
        .expect("computed");
    assert!(
        (c.slowest_decay + 14.28).abs() < 0.01,
        "{}",
        c.slowest_decay
    );
}
