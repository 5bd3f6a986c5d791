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

use jointgen_generated::robots::{kinova, panda, planar2, spong1};
use jointgen_generated::simulation::closed_loop::static_equilibrium;
use jointgen_generated::simulation::noise::Gaussian;
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::sim::{lookahead_control, predict, rk4_step};
use jointgen_runtime::{Measurements, PlantParams, Reference, RobotModel, StateEstimator};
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
    envelope_on::<N, R>(R::nominal_params(), q0, periods, window)
}

/// [`envelope`] on the plant `params` (the controller and estimator as
/// generated, for the nominal plant): the deviation between a kicked run
/// and one left at the plant's rest, so that where the nominal law holds a
/// changed plant at an offset (exact linearization has no integral
/// action) the offset, common to both runs, drops out.
fn envelope_on<const N: usize, R: RobotModel<N>>(
    params: PlantParams<N>,
    q0: &[f64],
    periods: usize,
    window: usize,
) -> Vec<f64> {
    let kicked = run_on::<N, R>(&params, q0, periods, 1.0, None);
    let still = run_on::<N, R>(&params, q0, periods, 0.0, None);
    let mut out = Vec::new();
    let mut peak = 0.0f64;
    for (k, (a, b)) in kicked.iter().zip(&still).enumerate() {
        peak = peak.max((a.0 - b.0).amax().max((a.1 - b.1).amax()));
        if (k + 1) % window == 0 {
            out.push(peak);
            peak = 0.0;
        }
    }
    out
}

/// White noise on the link and motor encoders' readings: the generator
/// and each joint's standard deviations (rad).
type EncoderNoise<'a, const N: usize> = (&'a mut Gaussian, [[f64; 2]; N]);

/// (q, p, u) after each period of the generated loop on the plant
/// `params`, started at its rest at `q0` with `kick` times a small kick,
/// the encoders read exactly or with `noise`.
fn run_on<const N: usize, R: RobotModel<N>>(
    params: &PlantParams<N>,
    q0: &[f64],
    periods: usize,
    kick: f64,
    mut noise: Option<EncoderNoise<'_, N>>,
) -> Vec<(SVector<f64, N>, SVector<f64, N>, SVector<f64, N>)> {
    let q0 = SVector::<f64, N>::from_fn(|i, _| q0[i]);
    let (rest, u_rest) = static_equilibrium::<N, R>(params, &q0).expect("equilibrium");
    let mut x = rest;
    for i in 0..N {
        // a small kick on every link and motor: the loop is linear there
        x.q[i] += kick * 1e-5 * (1.0 + i as f64 * 0.37);
        x.p[i] -= kick * 2e-5 * (1.0 - i as f64 * 0.29);
        x.pd[i] -= kick * 1e-4 * (1.0 + i as f64 * 0.21);
    }
    let mut est = StateEstimator::<N, R>::new(rest, u_rest, 1);
    let reference = Reference::hold(q0);
    let (ts, delay) = (R::SAMPLE_TIME, R::DELAY);
    let h = ts / SUBSTEPS as f64;
    let mut u = u_rest;
    let mut out = Vec::with_capacity(periods);
    for _ in 0..periods {
        // every signal the estimator may read, exact
        let mut y = Measurements::positions(x.q, x.p);
        if let Some((g, sigma)) = noise.as_mut() {
            for (i, [link, motor]) in sigma.iter().enumerate() {
                y.link[i] += link * g.sample();
                y.motor[i] += motor * g.sample();
            }
        }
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
                x = rk4_step::<N, R>(params, &x, &u_prev, cut).expect("plant");
            }
            if h - cut > 0.0 {
                x = rk4_step::<N, R>(params, &x, &u, h - cut).expect("plant");
            }
        }
        out.push((x.q, x.p, u));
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

/// `[design.exact_linearization] robust` on spong1 (J and G +-10 %): each
/// corner's entry of `coupled.robust` against the generated loop on that
/// changed plant (the motor inertia and drive gain scaled in the simulated
/// arm; the controller and estimator as generated, for the nominal plant),
/// held at rest at the corner's worst sample and kicked: the envelope's
/// late rate is the entry's -ln(rho) / Ts. Measured: 21.81 / 14.75 / 9.52
/// / 10.64 rad/s against 22.38 / 14.44 / 9.04 / 10.52 (the rows'); 8 %:
/// the window's phase error (above) on slower rates.
#[test]
fn each_declared_corner_is_the_generated_loop_on_that_plant() {
    use jointgen::robot::{Origin, Setting, VaryFactor};
    let path = workspace_dir().join("robots/spong1.toml");
    let mut robot = jointgen::robot::load(&path, &jointgen::FsFiles).expect("shipped robot");
    robot.design.exact_linearization.robust = Some(Setting {
        value: vec![
            (VaryFactor::MotorInertia, 0.9, 1.1),
            (VaryFactor::Gain, 0.9, 1.1),
        ],
        at: Origin {
            file: path.clone(),
            field: "design.exact_linearization.robust".into(),
            position: None,
        },
    });
    let analysis = jointgen::pipeline::analyse(&robot).expect("analysis");
    let c = analysis
        .design
        .exact_linearization
        .coupled
        .expect("computed");
    let rows: Vec<_> = analysis
        .design
        .checks
        .iter()
        .filter(|k| {
            k.condition == "robust"
                && k.variant == Some(jointgen::design::Variant::ExactLinearization)
        })
        .collect();
    assert_eq!(rows.len(), 4);
    let ts = robot.design.sample_time;
    let corners = [(0.9, 0.9), (0.9, 1.1), (1.1, 0.9), (1.1, 1.1)];
    for ((row, r), (j, g)) in rows.iter().zip(&c.robust).zip(corners) {
        assert_eq!(r.plant, format!("J x{j}, G x{g}"));
        let radius = r.spectral_radius.expect("evaluated");
        assert!(!row.fatal, "{}", row.detail);
        assert_eq!(row.holds, radius < 1.0, "{}", row.detail);
        assert!(
            row.detail.contains(&format!("with {}:", r.plant)),
            "{}",
            row.detail
        );
        // another loop than the nominal one
        assert!((radius - c.spectral_radius).abs() > 1e-5, "{radius}");
        let want = -radius.ln() / ts;
        let mut params = spong1::Spong1::nominal_params();
        params.motor_inertia[0] *= j;
        params.gain[0] *= g;
        let q = r.worst_sample.as_ref().expect("evaluated");
        let env = envelope_on::<1, spong1::Spong1>(params, q, 980, 140);
        let got = rate(&env, 0.14, 2);
        eprintln!(
            "spong1 {}: simulated {got:.3} rad/s, check {want:.3}",
            r.plant
        );
        assert!(
            (got - want).abs() <= 0.08 * want.abs(),
            "spong1 {}: simulated {got:.3} rad/s, check {want:.3}",
            r.plant
        );
    }
}

/// panda declares J and G +-10 % (robots/panda.toml): four informational
/// rows, and the generated loop on each corner's plant, kicked at the
/// corner's worst sample, decays where the row says stable and grows where
/// it says unstable (J x0.9, G x1.1), at a rate of the same order.
/// Measured over 40 .. 200 ms: 65.85 / -4.90 / 32.93 / 69.21 rad/s against
/// the rows' 67.94 / -5.90 / 23.62 / 68.16. The fast corners agree within
/// 3 %; panda's slow modes lie close together (and the stable corners
/// reach the rounding floor, ~1e-13 rad, after ~0.3 s), so the envelope
/// cannot isolate the slowest mode as on spong1: at the growing corner the
/// check's loop has two growing pairs, 5.90 rad/s (oscillating at 123.7
/// rad/s) and 3.96 rad/s (at 127.4), and the kick barely excites the first:
/// the envelope grows at 4.9 rad/s here and at 3.92 rad/s, the second
/// pair's rate, over 0.5 .. 1.5 s; J x1.1, G x0.9 still carries faster
/// modes (docs/design.md says so).
#[test]
fn pandas_declared_corners_decay_or_grow_as_their_rows_say() {
    let path = workspace_dir().join("robots/panda.toml");
    let robot = jointgen::robot::load(&path, &jointgen::FsFiles).expect("shipped robot");
    let analysis = jointgen::pipeline::analyse(&robot).expect("analysis");
    let c = analysis
        .design
        .exact_linearization
        .coupled
        .expect("computed");
    // the shipped (s + 150)^5 with half a period of lookahead: issue 13's
    // 10 rad/s bound for the model-based loop, measured 94.30 rad/s (0.54
    // with the default poles)
    assert!(
        (c.slowest_decay - 94.30).abs() < 0.01,
        "{}",
        c.slowest_decay
    );
    let labels: Vec<&str> = c.robust.iter().map(|r| r.plant.as_str()).collect();
    assert_eq!(
        labels,
        [
            "J x0.9, G x0.9",
            "J x0.9, G x1.1",
            "J x1.1, G x0.9",
            "J x1.1, G x1.1"
        ]
    );
    let corners = [(0.9, 0.9), (0.9, 1.1), (1.1, 0.9), (1.1, 1.1)];
    for (r, (j, g)) in c.robust.iter().zip(corners) {
        let radius = r.spectral_radius.expect("evaluated");
        let mut params = panda::Panda::nominal_params();
        for (mj, mg) in params.motor_inertia.iter_mut().zip(&mut params.gain) {
            *mj *= j;
            *mg *= g;
        }
        let q = r.worst_sample.as_ref().expect("evaluated");
        // 0.2 s in windows of 20 ms; the rate from 40 ms (above the
        // rounding floor, ~1e-13 rad, at the stable corners' rates)
        let env = envelope_on::<7, panda::Panda>(params, q, 200, 20);
        let got = rate(&env, 0.02, 2);
        let want = -radius.ln() / robot.design.sample_time;
        eprintln!(
            "panda {}: simulated {got:.3} rad/s, check {want:.3}",
            r.plant
        );
        assert_eq!(
            got > 0.0,
            radius < 1.0,
            "{}: {got} rad/s, radius {radius}",
            r.plant
        );
        // and not another order of rate
        assert!(
            got / want > 0.5 && got / want < 2.0,
            "{}: {got} vs {want}",
            r.plant
        );
    }
}

/// The command noise `check` predicts for exact linearization on the state
/// estimator (`exact_linearization.coupled.u_noise_rms`, the loop's
/// discrete Lyapunov equation at its worst sample) against the generated
/// loop held at rest there with white noise of the declared encoders'
/// variance (resolution^2 / 12) on every link and motor reading: the RMS of
/// u - u_rest per joint over 8000 periods after 1000 to settle. Tolerance
/// 5 %: the sequence is correlated over ~10 periods, so 8000 periods
/// estimate an RMS to ~2 % (measured within 1.5 % on every joint).
fn command_noise_as_predicted<const N: usize, R: RobotModel<N>>(name: &str) {
    let path = workspace_dir().join(format!("robots/{name}.toml"));
    let robot = jointgen::robot::load(&path, &jointgen::FsFiles).expect("shipped robot");
    let analysis = jointgen::pipeline::analyse(&robot).expect("analysis");
    let c = analysis
        .design
        .exact_linearization
        .coupled
        .expect("computed");
    let want = c.u_noise_rms.expect("the shipped robots declare encoders");
    let sigma: [[f64; 2]; N] = std::array::from_fn(|i| {
        let s = &robot.joints[i].drive.sensors;
        [s.link, s.motor].map(|x| x.map_or(0.0, |x| x.variance().sqrt()))
    });
    let mut g = Gaussian::new(20261225);
    let params = R::nominal_params();
    let q0 = SVector::<f64, N>::from_fn(|i, _| c.worst_sample[i]);
    let (_, u_rest) = static_equilibrium::<N, R>(&params, &q0).expect("equilibrium");
    let run = run_on::<N, R>(&params, &c.worst_sample, 9000, 0.0, Some((&mut g, sigma)));
    for i in 0..N {
        let got = (run[1000..]
            .iter()
            .map(|r| (r.2[i] - u_rest[i]).powi(2))
            .sum::<f64>()
            / 8000.0)
            .sqrt();
        eprintln!(
            "{name} joint {i}: simulated {got:.4e} V, check {:.4e} V",
            want[i]
        );
        assert!(
            (got - want[i]).abs() <= 0.05 * want[i],
            "{name} joint {i}: simulated {got:.4e} V, check {:.4e} V",
            want[i]
        );
    }
}

#[test]
fn the_command_noise_of_the_generated_loop_is_the_checks() {
    command_noise_as_predicted::<1, spong1::Spong1>("spong1");
    command_noise_as_predicted::<2, planar2::Planar2>("planar2");
    command_noise_as_predicted::<7, panda::Panda>("panda");
}
