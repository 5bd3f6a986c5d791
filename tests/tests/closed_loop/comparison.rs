//! The comparison of Section 5 of the paper, run with the generated code on
//! the shipped scenarios (robots/scenarios/ROBOT/*.toml, 5 s each, RK4 at
//! the step `simulate` chooses): the claim is that exact linearization
//! (6)+(8) tracks better on the exact model, and the PI-observer control (56)
//! is superior under parameter uncertainty and unknown Coulomb friction.
//!
//! Each assertion below is an ordering that holds, with a margin well inside
//! the measured ratio (stated beside it). Where the ordering does NOT hold,
//! the test says so, asserts what was measured instead (so that a change to
//! the controllers or the tunings that changes the picture is noticed and
//! docs/scenarios.md updated), and gives the reason found. The numbers are
//! those of the table in docs/scenarios.md.

use std::path::PathBuf;

use jointgen_generated::simulation::{ControllerKind, Metrics, Options, Report, simulate_file};
use jointgen_tests::workspace_dir;

fn scenario(robot: &str, name: &str) -> PathBuf {
    workspace_dir()
        .join("robots/scenarios")
        .join(robot)
        .join(format!("{name}.toml"))
}

fn run(robot: &str, name: &str) -> Report {
    simulate_file(robot, &scenario(robot, name), Options::default())
        .unwrap_or_else(|e| panic!("{robot} {name}: {e}"))
}

fn el(r: &Report) -> &Metrics {
    r.metrics(ControllerKind::ExactLinearization)
        .expect("exact linearization is generated for every robot")
}

fn pi(r: &Report) -> &Metrics {
    r.metrics(ControllerKind::Independent)
        .expect("control (56) is generated for every robot")
}

fn final_error(m: &Metrics, what: &str) -> f64 {
    m.final_error
        .unwrap_or_else(|| panic!("{what}: diverged at {:?}", m.diverged_at))
}

/// The PI-observer controller stays bounded and settles: no divergence, a
/// max error below `max`, a final error (after the hold) below `settled`.
fn assert_pi_bounded(r: &Report, max: f64, settled: f64) {
    let m = pi(r);
    let what = format!("{} {}: PI observer", r.robot, r.scenario);
    assert!(!m.diverged, "{what}: diverged: {:?}", m.divergence);
    assert!(m.max_error < max, "{what}: max error {:e}", m.max_error);
    let f = final_error(m, &what);
    assert!(f < settled, "{what}: final error {f:e}");
}

/// On the exact model exact linearization tracks to its sampling error and
/// beats the PI observer by at least `factor` in RMS and max error.
fn assert_exact_model_ordering(r: &Report, el_max: f64, factor: f64) {
    let (e, p) = (el(r), pi(r));
    let what = format!("{} exact", r.robot);
    assert!(!e.diverged, "{what}: EL diverged: {:?}", e.divergence);
    assert!(
        e.max_error < el_max,
        "{what}: EL max error {:e}",
        e.max_error
    );
    assert!(
        factor * e.rms_error < p.rms_error && factor * e.max_error < p.max_error,
        "{what}: EL rms {:e} max {:e}, PI rms {:e} max {:e}",
        e.rms_error,
        e.max_error,
        p.rms_error,
        p.max_error
    );
}

#[test]
fn planar2_section_5_comparison() {
    // planar2 is measured on the motor side, designed for a one-period
    // computation delay and within its command-noise bound
    // (robots/planar2.toml, "Sensing"): a slower shoulder loop (K_x at
    // 17.8 rad/s) than the reference study's link-side tuning.
    // exact: EL max 1.17e-4 rad (the ZOH sampling error, the delay
    // predicted away), PI 5.03e-2; ratio ~430
    let r = run("planar2", "exact");
    assert_exact_model_ordering(&r, 3e-4, 100.0);
    assert_pi_bounded(&r, 0.06, 1e-6);
    // on the motor side (22) fails on both axes (an invariant zero from u
    // to p at the antiresonance that the nonlinearity input does not
    // share): there is no reverse-linearization variant to compare
    assert!(
        r.metrics(ControllerKind::ReverseLinearization).is_none(),
        "planar2 (motor side) generates no reverse-linearization variant"
    );

    // payload (+50 % forearm) and payload + 5 % Coulomb friction: holds in
    // the final, steady-state error (EL keeps an offset of 2.0e-2 rad, k2/k0
    // M^-1 times the torque it does not know; the PI observer estimates it
    // away: 6e-8 and 8e-4 rad) and NOT in RMS (EL/PI 0.71 and 0.73) or max
    // (EL 2.3e-2, PI 1.06e-1 rad): the PI observer's own dynamic tracking
    // error during the move (the W1 = 0 model of n in (52) compensates the
    // coupling torque but not its derivatives, ~5e-2 rad already on the
    // exact model) is larger than EL's static offset.
    for name in ["payload", "payload_friction"] {
        let r = run("planar2", name);
        let (e, p) = (el(&r), pi(&r));
        assert!(
            final_error(p, name) * 10.0 < final_error(e, name),
            "{name}: {e:?} {p:?}"
        );
        assert!(e.rms_error < p.rms_error, "{name}: {e:?} {p:?}");
        assert!(e.max_error < p.max_error, "{name}: {e:?} {p:?}");
        assert_pi_bounded(&r, 0.12, 1e-3);
    }

    // friction at "a few percent" (5 % of the static gravity torques):
    // does NOT hold in RMS, max or final error (EL/PI 0.10, 0.045, 0.51):
    // EL's offset is k2/k0 M^-1 tau_c ~ 5e-4 rad, below the PI observer's
    // dynamic error, and the motor-side loop regulates p: the link stops
    // where friction holds it (1.0e-3 rad). With the reference study's 2 N m
    // (friction_large) it holds in RMS (ratio 2.3) and final error (16),
    // the max errors are equal (4.99e-2 and 4.97e-2).
    let r = run("planar2", "friction");
    let (e, p) = (el(&r), pi(&r));
    assert!(e.rms_error < p.rms_error, "friction: {e:?} {p:?}");
    assert!(final_error(e, "friction") < final_error(p, "friction"));
    assert_pi_bounded(&r, 0.06, 2e-3);
    let r = run("planar2", "friction_large");
    let (e, p) = (el(&r), pi(&r));
    assert!(
        p.rms_error * 1.5 < e.rms_error,
        "friction_large: {e:?} {p:?}"
    );
    assert!(
        (p.max_error - e.max_error).abs() < 0.05 * e.max_error,
        "friction_large: {e:?} {p:?}"
    );
    assert!(final_error(p, "friction_large") * 5.0 < final_error(e, "friction_large"));
    assert_pi_bounded(&r, 0.06, 1e-2);

    // stiffness K -20 %: does NOT hold in RMS, max or final error (EL/PI
    // 0.31, 0.22, 0.47). The motor-side loop drives p to its reference
    // offset by the model's h(q)/K; with the true K 20 % lower the link
    // sags by h(q) (1/K' - 1/K): a steady 5.5e-3 rad on the shoulder (the
    // same at 5, 10 and 20 s), what a link-side sensor would remove.
    let r = run("planar2", "stiffness");
    let (e, p) = (el(&r), pi(&r));
    assert!(e.rms_error < p.rms_error, "stiffness: {e:?} {p:?}");
    assert!(final_error(e, "stiffness") < final_error(p, "stiffness"));
    assert_pi_bounded(&r, 0.06, 1e-2);

    // measurement noise (2e-5 rad on every sensed position, ~20x the motor
    // encoder's quantisation the design is sized for): tracking unchanged,
    // |u| peaks of 19 V (EL 8.7 V), 3.5 V RMS of command noise, the elbow
    // at its 10 V limit in 0.7 % of the periods
    let r = run("planar2", "noise");
    assert_pi_bounded(&r, 0.06, 2e-3);
    assert!(pi(&r).peak_u[0] > 1.5 * el(&r).peak_u[0]);
    assert!(pi(&r).saturated_fraction < 0.01, "{:?}", pi(&r));
}

#[test]
fn panda_section_5_comparison() {
    // exact: EL max 6.85e-7 rad (joint 7, sampling error; (s + 150)^5 with
    // half a period of lookahead, the one-period delay predicted away; 1.96e-4
    // with the default poles), PI 1.38e-2
    let r = run("panda", "exact");
    assert_exact_model_ordering(&r, 5e-6, 1000.0);
    assert_pi_bounded(&r, 0.05, 1e-4);
    assert!(
        r.metrics(ControllerKind::ReverseLinearization).is_none(),
        "panda generates no reverse-linearization variant"
    );

    // payload (+50 % on link 7 with the hand) and payload + friction: the
    // claim holds. EL at the drives' limits (effort / G) in 31 % and 50 % of
    // the periods, max errors 2.71e-2 and 4.70e-2 rad (8.1e-2 and 1.6e-1
    // with the default poles), the PI observer as on the exact model
    // (1.43e-2 both; ratios 1.9 and 3.3)
    for name in ["payload", "payload_friction"] {
        let r = run("panda", name);
        let (e, p) = (el(&r), pi(&r));
        assert!(
            e.diverged || (e.saturated_fraction > 0.2 && p.max_error * 1.5 < e.max_error),
            "{name}: {e:?} {p:?}"
        );
        // no period at a limit (a fraction of ~5000 periods)
        assert!(p.saturated_fraction < 1e-9, "{name}: {p:?}");
        assert_pi_bounded(&r, 0.05, 1e-2);
    }
    // K -20 %: the claim fails for the RMS and max error since the faster
    // poles (EL 2.08e-3 / 9.83e-3 rad, 14.5 % saturated; PI 2.24e-3 /
    // 1.25e-2; with the default poles EL was at 4.8e-2, 69 % saturated)
    let r = run("panda", "stiffness");
    let (e, p) = (el(&r), pi(&r));
    assert!(
        !e.diverged && e.max_error < p.max_error && e.rms_error < p.rms_error,
        "stiffness: {e:?} {p:?}"
    );
    assert!(p.saturated_fraction < 1e-9, "stiffness: {p:?}");
    assert_pi_bounded(&r, 0.05, 1e-2);

    // Coulomb friction (1 N m on joints 1-4, 0.1 N m on 5-7): EL 4.7 %
    // saturated; ratios RMS 3.7, max 1.7, final 4.6
    let r = run("panda", "friction");
    let (e, p) = (el(&r), pi(&r));
    assert!(!e.diverged);
    assert!(p.rms_error * 3.0 < e.rms_error, "friction: {e:?} {p:?}");
    assert!(p.max_error * 1.3 < e.max_error, "friction: {e:?} {p:?}");
    assert!(final_error(p, "friction") * 3.0 < final_error(e, "friction"));
    assert_pi_bounded(&r, 0.05, 1e-2);

    // measurement noise of 2e-5 rad on every sensed position, ~20x the
    // motor encoder's quantisation (3.835e-6 / sqrt 12 = 1.1e-6 rad) the
    // design is sized for: the command noise scales with it (2.3 V RMS
    // against 0.14 V with the encoders), above joint 7's 1.5 V limit, so the
    // drives saturate in 79 % of the periods and the tracking degrades to
    // 0.53 rad; it stays bounded. Reported in docs/scenarios.md, not a
    // target (the `sensors` scenario is the design's case).
    let r = run("panda", "noise");
    let p = pi(&r);
    assert!(!p.diverged, "{p:?}");
    assert!(p.saturated_fraction > 0.5 && p.max_error < 1.0, "{p:?}");
    let r = run("panda", "sensors");
    assert_pi_bounded(&r, 0.05, 1e-3);
    assert!(pi(&r).saturated_fraction < 1e-9, "{:?}", pi(&r));
}

#[test]
fn spong1_and_planar3_ordering_and_boundedness() {
    // On the smaller arms the ordering holds on the exact model (ratios ~900
    // and ~15000) and for the final error under payload and friction, but
    // not in RMS or max: as on planar2 the PI observer's dynamic tracking
    // error exceeds EL's static offsets under these perturbations (see
    // docs/scenarios.md).
    let r = run("spong1", "exact");
    assert_exact_model_ordering(&r, 1e-4, 100.0);
    let r = run("planar3", "exact");
    assert_exact_model_ordering(&r, 2e-4, 100.0);
    for name in [
        "payload",
        "friction",
        "payload_friction",
        "stiffness",
        "noise",
    ] {
        let r = run("spong1", name);
        assert_pi_bounded(&r, 0.08, 1e-3);
        assert!(el(&r).rms_error < pi(&r).rms_error, "spong1 {name}");
    }
    // planar3's PI observers are measured on the motor side and designed for
    // the one-period delay within the command-noise bound
    // (robots/planar3.toml): stable only with a slow elbow loop (K_x at
    // 11.5 rad/s; the coupled radius 0.999168 leaves a mode decaying at 1.7
    // rad/s), so the elbow lags its 0.8 rad move by up to 0.48 rad (0.75
    // rad with the payload) and the errors are still decaying at 5 s (final
    // up to 2.9e-2 rad with the payload; settled by 20 s, see below).
    for name in [
        "payload",
        "friction",
        "payload_friction",
        "stiffness",
        "noise",
    ] {
        let r = run("planar3", name);
        assert_pi_bounded(&r, 0.8, 5e-2);
        assert!(el(&r).rms_error < pi(&r).rms_error, "planar3 {name}");
    }
}

#[test]
fn planar3_pi_observer_settles_under_payload() {
    // planar3's tuning is for the nominal plant (robots/planar3.toml: within
    // the command-noise bound the search robust to +50 % hand mass finds at
    // best radius 1.000059 on the payload plant). Under the payload the loop
    // is slow but not unstable: max 0.75 rad during the move, final 2.9e-2
    // rad at 5 s, 9.3e-9 rad at 20 s; the max is the move's.
    let path = scenario("planar3", "payload");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut long = jointgen_generated::simulation::Scenario::parse(&text, "payload").unwrap();
    let short = run("planar3", "payload");
    assert_pi_bounded(&short, 0.8, 5e-2);
    long.duration = 20.0;
    let long = jointgen_generated::simulation::simulate(
        "planar3",
        &long,
        "planar3 payload (20 s)",
        "payload",
        Options::default(),
    )
    .unwrap();
    let (s, l) = (pi(&short), pi(&long));
    assert!(!l.diverged, "{l:?}");
    assert!(l.max_error <= 1.01 * s.max_error, "{s:?} {l:?}");
    assert!(final_error(l, "planar3 payload (20 s)") < 1e-7, "{l:?}");
    assert!(el(&long).max_error < 0.02, "{:?}", el(&long));
}
