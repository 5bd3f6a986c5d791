//! What a real loop adds to the simulation (`[sensors]`, docs/scenarios.md):
//! quantised encoders, a computation delay, lost periods; and the two
//! controller entry points they need, `set_applied` and `lost_cycle`.

use jointgen_buildrs_example::duo;
use jointgen_generated::robots::planar2;
use jointgen_generated::runtime::{Error, Variant, vector};
use jointgen_generated::simulation::{ControllerKind, Metrics, Options, Scenario, simulate};
use jointgen_tests::workspace_dir;

/// planar2's `exact` scenario with `extra` appended (a `[sensors]` table).
fn planar2_exact(extra: &str) -> Scenario {
    let path = workspace_dir().join("robots/scenarios/planar2/exact.toml");
    let text = std::fs::read_to_string(&path).expect("scenario") + extra;
    Scenario::parse(&text, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn independent(s: &Scenario) -> Metrics {
    let report = simulate("planar2", s, "test.toml", "test", Options::default())
        .unwrap_or_else(|e| panic!("{e}"));
    report
        .metrics(ControllerKind::Independent)
        .cloned()
        .expect("independent run")
}

#[test]
fn losing_one_period_in_200_neither_diverges_nor_corrupts_the_state() {
    let base = independent(&planar2_exact(""));
    let dropped = independent(&planar2_exact("\n[sensors]\ndrop_every = 200\n"));
    eprintln!(
        "planar2 exact, independent: max error {:.3e} -> {:.3e} with 1 period in 200 lost; final {:?} -> {:?}",
        base.max_error, dropped.max_error, base.final_error, dropped.final_error
    );
    assert!(!dropped.diverged, "{dropped:?}");
    // the held command for 1 ms in 200 costs little tracking
    assert!(
        dropped.max_error <= 1.5 * base.max_error + 1e-4,
        "{base:?} {dropped:?}"
    );
    // and the estimates recover: the final (held) error is as small as without losses
    let (f0, f1) = (
        base.final_error.expect("final"),
        dropped.final_error.expect("final"),
    );
    assert!(f1 <= 10.0 * f0 + 1e-6, "final error {f0:e} -> {f1:e}");
}

#[test]
fn quantised_encoders_are_measured_as_command_noise() {
    // planar2's observers read the motor encoders (robots/planar2.toml)
    let s = planar2_exact("\n[sensors]\nmotor_resolution = [3.835e-6, 3.835e-6]\n");
    let m = independent(&s);
    let noise = m.u_noise_rms.expect("quantised: u_noise_rms reported");
    eprintln!("planar2 exact, 2^14 x 100-count motor encoders: u_noise_rms {noise:.3e} V");
    assert!(noise > 0.0 && noise.is_finite(), "{m:?}");
    let per_joint = m.u_noise_rms_per_joint.clone().expect("per joint");
    assert_eq!(per_joint.len(), 2);
    assert!(
        per_joint.iter().all(|u| *u > 0.0 && *u <= noise),
        "{per_joint:?}"
    );
    // a quantised link encoder the controllers do not read changes no u
    let link_only = independent(&planar2_exact(
        "\n[sensors]\nlink_resolution = [5.992e-6, 5.992e-6]\n",
    ));
    assert!(
        link_only.u_noise_rms.expect("reported") < 1e-12,
        "{link_only:?}"
    );
    // ideal sensors report no command noise at all
    assert_eq!(independent(&planar2_exact("")).u_noise_rms, None);
    // the noise (0.19 V RMS) keeps the drives off their 45 V / 10 V limits
    assert!(m.saturated_fraction < 0.01, "{m:?}");
}

#[test]
fn a_delay_in_the_scenario_reaches_the_plant() {
    let base = independent(&planar2_exact(""));
    let late = independent(&planar2_exact("\n[sensors]\ndelay = 0.0001\n"));
    eprintln!(
        "planar2 exact, independent: max error {:.6e} without delay, {:.6e} with 0.1 ms (diverged: {})",
        base.max_error, late.max_error, late.diverged
    );
    // measured: 3.405146e-2 -> 3.405013e-2 rad (4e-5 relative); a delay
    // that never reached the plant would leave the figure to the last bit
    let change = (late.max_error - base.max_error).abs() / base.max_error;
    assert!(
        !late.diverged && change > 1e-6,
        "relative change {change:e}"
    );
}

#[test]
fn sensor_keys_are_validated() {
    for (extra, what) in [
        ("\n[sensors]\ndelay = 0.002\n", "sensors.delay"),
        ("\n[sensors]\ndelay = -1e-4\n", "sensors.delay"),
        ("\n[sensors]\ndrop_every = 1\n", "sensors.drop_every"),
        (
            "\n[sensors]\nlink_resolution = [0.0, 1e-6]\n",
            "sensors.link_resolution",
        ),
        (
            "\n[sensors]\nmotor_resolution = [1e-6]\n",
            "sensors.motor_resolution",
        ),
    ] {
        let err = simulate(
            "planar2",
            &planar2_exact(extra),
            "test.toml",
            "t",
            Options::default(),
        )
        .expect_err(extra);
        assert!(err.to_string().contains(what), "{extra}: {err}");
    }
    // an unknown key is a parse error
    let text = std::fs::read_to_string(workspace_dir().join("robots/scenarios/planar2/exact.toml"))
        .expect("scenario")
        + "\n[sensors]\nlink_resolutoin = [1e-6, 1e-6]\n";
    assert!(Scenario::parse(&text, "t.toml").is_err());
}

#[test]
fn set_applied_replaces_the_command_the_observers_predict_with() {
    let y = vector([0.2, -0.1]);
    let r = vector([0.25, -0.1]);
    let mut a = planar2::Controller::new(Variant::Independent);
    a.reset(&y, &r).expect("reset");
    let u = a.step(&y, &r).expect("step");
    let mut b = a.clone();
    let clipped = u * 0.5;
    b.set_applied(&clipped).expect("finite");
    assert_eq!(b.last_command(), clipped);
    let (ua, ub) = (a.step(&y, &r).expect("step"), b.step(&y, &r).expect("step"));
    assert!((ua - ub).amax() > 1e-9 * ua.amax(), "{ua} {ub}");
    // a non-finite command is refused and changes nothing
    let before = b.clone();
    assert_eq!(
        b.set_applied(&vector([f64::NAN, 0.0])),
        Err(Error::NonFiniteInput)
    );
    assert_eq!(b, before);
}

/// What `lost_cycle` must do on the controller `$c` (a fresh one): keep the
/// estimates at the static equilibrium, move them otherwise, keep the held
/// command. A macro: `estimates` and `last_command` are the modules' own.
macro_rules! check_lost_cycle {
    ($c:expr, $what:expr) => {{
        let what = $what;
        let y = vector([0.2, -0.1]);
        let mut c = $c;
        c.reset(&y, &y).expect("reset");
        let rest = c.estimates();
        c.lost_cycle().expect("lost cycle");
        // reset puts every estimator at the static equilibrium the held
        // command keeps: one period of prediction must not move it
        for (a, b) in c.estimates().iter().flatten().zip(rest.iter().flatten()) {
            assert!(
                (a - b).abs() <= 1e-9 * (1.0 + b.abs()),
                "{what}: {a} vs {b}"
            );
        }
        // away from equilibrium the prediction moves the estimates
        let u = c.step(&vector([0.25, -0.1]), &y).expect("step");
        let before = c.estimates();
        c.lost_cycle().expect("lost cycle");
        let moved = c
            .estimates()
            .iter()
            .flatten()
            .zip(before.iter().flatten())
            .any(|(a, b)| (a - b).abs() > 1e-12);
        assert!(moved, "{what}: u = {u}");
        assert_eq!(c.last_command(), u, "{what}: the held command stays");
    }};
}

#[test]
fn a_lost_cycle_at_equilibrium_keeps_the_estimates_and_moves_them_otherwise() {
    // planar2: motor side, delay-compensating (it predicts with both held
    // inputs); duo (tests/fixtures/buildrs): the undelayed link-side arm,
    // both variants
    check_lost_cycle!(
        planar2::Controller::new(Variant::Independent),
        "planar2 independent"
    );
    for variant in [Variant::Independent, Variant::ReverseLinearization] {
        check_lost_cycle!(duo::Controller::new(variant), format!("duo {variant:?}"));
    }
}

/// Exact linearization (6)+(8) on `R`'s nominal plant with the module's
/// computation delay (u(k) acts from t_k + DELAY, u(k-1) until then), held
/// at `q0` with a smooth 0.5 rad move of every joint from 0.1 s to 1.1 s:
/// the largest |r - q| over 1.5 s, with the state predicted across the delay
/// (`sim::predict`) or not.
fn el_with_delay<const N: usize, R: jointgen_runtime::RobotModel<N>>(
    q0: [f64; N],
    compensated: bool,
) -> f64 {
    use jointgen_runtime::sim::{predict, rk4_step};
    use jointgen_runtime::trajectory::{Move, reference};
    const SUBSTEPS: usize = 20;
    let (ts, delay) = (R::SAMPLE_TIME, R::DELAY);
    let params = R::nominal_params();
    let q = vector(q0);
    let g = R::gravity(&q).expect("gravity");
    let mut x = jointgen_runtime::State::<N>::zeros();
    x.q = q;
    x.p = q + g.component_div(&vector(params.stiffness));
    x.m = g;
    let mut u_prev = g.component_div(&vector(params.gain));
    let moves: [Move; N] = std::array::from_fn(|i| Move {
        start: 0.1,
        duration: 1.0,
        from: q0[i],
        to: q0[i] + 0.5,
    });
    let h = ts / SUBSTEPS as f64;
    let mut worst = 0.0f64;
    for k in 0..(1.5 / ts) as usize {
        let tk = k as f64 * ts;
        let (xc, at) = if compensated {
            let xp = predict::<N, R>(&x, &u_prev, delay, SUBSTEPS).expect("predict");
            (xp, reference(&moves, tk + delay))
        } else {
            (x, reference(&moves, tk))
        };
        let Ok(u) = R::tracking_control(&xc, &at) else {
            return f64::INFINITY;
        };
        for j in 0..SUBSTEPS {
            let acting = if (j as f64 + 0.5) * h < delay {
                &u_prev
            } else {
                &u
            };
            match rk4_step::<N, R>(&params, &x, acting, h) {
                Ok(next) => x = next,
                Err(_) => return f64::INFINITY,
            }
            let e = (reference(&moves, tk + (j + 1) as f64 * h).r[0] - x.q).amax();
            if !e.is_finite() || e > 10.0 {
                return f64::INFINITY;
            }
            worst = worst.max(e);
        }
        u_prev = u;
    }
    worst
}

#[test]
fn exact_linearization_predicts_the_state_across_the_computation_delay() {
    use jointgen_generated::robots::{panda, planar3};
    // every shipped robot declares delay = Ts
    let pose = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let (p_on, p_off) = (
        el_with_delay::<7, panda::Panda>(pose, true),
        el_with_delay::<7, panda::Panda>(pose, false),
    );
    let (q_on, q_off) = (
        el_with_delay::<3, planar3::Planar3>([-0.4, 0.3, 0.2], true),
        el_with_delay::<3, planar3::Planar3>([-0.4, 0.3, 0.2], false),
    );
    eprintln!(
        "exact linearization, one period of delay, max |r - q|: panda {p_on:.3e} predicted, {p_off:.3e} not; planar3 {q_on:.3e} predicted, {q_off:.3e} not"
    );
    // predicted: the sampling error of the undelayed law (control (6) at
    // the instant, without the lookahead panda ships: measured 4.5e-5 and
    // 2.5e-5 rad; panda 3.7e-4 with the default poles)
    assert!(p_on < 2e-4 && q_on < 1e-4, "{p_on} {q_on}");
    // not predicted, the same law lags by one period: measured 3.1x (panda,
    // 1.39e-4 rad; 10x with the default poles, whose law was slower) and 3x
    // (planar3, 7.4e-5 rad) the error
    assert!(p_off > 2.0 * p_on && q_off > 2.0 * q_on, "{p_off} {q_off}");
}

/// The real-loop acceptance of one shipped robot: each of its scenarios
/// exact, payload, friction, payload_friction and stiffness, run with and
/// without 2^20-count link and 2^14 x 100-count motor encoders (the
/// description's delay in both): the PI-observer controller does not
/// diverge, no drive saturates in 1 % of the periods or more, the command
/// noise is below 1 V and within the description's `max_u_noise` of each
/// joint's limit, and the max error is at most 1.5x the one without
/// encoders. `exceptions` lists (scenario, joint, fraction of the limit)
/// where the measured command noise exceeds the bound, with the reason at
/// the call.
fn real_encoders_hold(robot: &str, exceptions: &[(&str, usize, f64)]) {
    let description = workspace_dir().join(format!("robots/{robot}.toml"));
    let model = jointgen::robot::load(&description, &jointgen::robot::FsFiles).expect("loads");
    let fraction = model.design.independent.max_u_noise;
    let limits: Vec<f64> = model
        .joints
        .iter()
        .map(|j| {
            j.drive
                .voltage_limit
                .expect("every shipped joint has a limit")
        })
        .collect();
    let n = limits.len();
    let list = |x: &str| vec![x; n].join(", ");
    let encoders = format!(
        "\n[sensors]\nlink_resolution = [{}]\nmotor_resolution = [{}]\n",
        list("5.992e-6"),
        list("3.835e-6")
    );
    for name in [
        "exact",
        "payload",
        "friction",
        "payload_friction",
        "stiffness",
    ] {
        let path = workspace_dir().join(format!("robots/scenarios/{robot}/{name}.toml"));
        let text = std::fs::read_to_string(&path).expect("scenario");
        let run = |text: &str| {
            let s = Scenario::parse(text, "test.toml").unwrap_or_else(|e| panic!("{e}"));
            simulate(robot, &s, "test.toml", name, Options::default())
                .unwrap_or_else(|e| panic!("{e}"))
                .metrics(ControllerKind::Independent)
                .cloned()
                .expect("independent run")
        };
        let (ideal, real) = (run(&text), run(&(text.clone() + &encoders)));
        let what = format!("{robot} {name}");
        let noise = real.u_noise_rms_per_joint.clone().expect("quantised");
        eprintln!(
            "{what}: max error {:.3e} -> {:.3e}, saturated {:.4}, u noise {:.3?} V",
            ideal.max_error, real.max_error, real.saturated_fraction, noise
        );
        assert!(!real.diverged, "{what}: {real:?}");
        assert!(real.saturated_fraction < 0.01, "{what}: {real:?}");
        assert!(
            real.max_error <= 1.5 * ideal.max_error,
            "{what}: {ideal:?} {real:?}"
        );
        for (i, (u, limit)) in noise.iter().zip(&limits).enumerate() {
            assert!(*u < 1.0, "{what}: joint {i}: {u} V");
            let allowed = exceptions
                .iter()
                .find(|(s, j, _)| *s == name && *j == i)
                .map_or(fraction, |e| e.2);
            assert!(
                *u <= allowed * limit,
                "{what}: joint {i}: {u} V of {limit} V"
            );
        }
    }
}

#[test]
fn planar2_holds_with_real_encoders() {
    real_encoders_hold("planar2", &[]);
}

#[test]
fn planar3_holds_with_real_encoders() {
    real_encoders_hold("planar3", &[]);
}

#[test]
fn spong1_holds_with_real_encoders() {
    real_encoders_hold("spong1", &[]);
}

#[test]
fn panda_holds_with_real_encoders() {
    // panda's bound is 10 % of effort / G (2 % admits no stable tuning:
    // robots/panda.toml). Under friction, joint 7's 0.1 N m Coulomb level
    // makes the quantised and the ideal runs stick and slip at different
    // instants: the command difference is 0.45 V RMS (30 % of its 1.5 V;
    // with the payload 0.189 V, 12.6 %, where the graph functions run
    // their baseline copy and 0.558 V, 37.2 %, where they run the AVX2 + FMA
    // copy (jointgen_runtime::isa): the last-bit difference moves one slip
    // of joint 7; without the payload 0.449 / 0.438 V), not the linear
    // loop's noise (0.13 V in the other scenarios, as `jointgen check`
    // predicts). The bounds cover both copies.
    real_encoders_hold(
        "panda",
        &[("friction", 6, 0.35), ("payload_friction", 6, 0.40)],
    );
}
