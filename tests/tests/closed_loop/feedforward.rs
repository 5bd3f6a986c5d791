//! The controllers' reference mode (`reset_reference` / `step_reference`:
//! the model's feedforward along r .. r^(5) plus control (56) of the
//! deviation): its contract, and what it buys in closed loop on the
//! shipped scenarios (docs/scenarios.md, "Feedforward").

use std::path::PathBuf;

use jointgen_generated::robots::planar2::{self, Controller};
use jointgen_generated::simulation::{ControllerKind, Metrics, Options, Report, simulate_file};
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::{Error, Reference, RobotModel, Variant};
use jointgen_tests::workspace_dir;

fn run(robot: &str, name: &str) -> Report {
    let path: PathBuf = workspace_dir()
        .join("robots/scenarios")
        .join(robot)
        .join(format!("{name}.toml"));
    simulate_file(robot, &path, Options::default())
        .unwrap_or_else(|e| panic!("{robot} {name}: {e}"))
}

fn metrics(r: &Report, kind: ControllerKind) -> &Metrics {
    let m = r
        .metrics(kind)
        .unwrap_or_else(|| panic!("{} {}: no {kind:?} run", r.robot, r.scenario));
    assert!(
        !m.diverged,
        "{} {} {kind:?}: diverged: {:?}",
        r.robot, r.scenario, m.divergence
    );
    m
}

/// A moving reference of planar2 at t = 0.3 s of a quintic-like jet.
fn moving() -> Reference<2> {
    Reference {
        r: [
            SVector::from([0.2, 0.5]),
            SVector::from([0.8, -0.4]),
            SVector::from([1.5, 0.7]),
            SVector::from([-3.0, 2.0]),
            SVector::from([10.0, -6.0]),
            SVector::from([-40.0, 25.0]),
        ],
    }
}

fn close(a: &SVector<f64, 2>, b: &SVector<f64, 2>) -> bool {
    (a - b).amax() <= 1e-12 * (1.0 + b.amax())
}

#[test]
fn a_controller_runs_in_one_mode_from_its_reset() {
    let y = SVector::from([0.21, 0.49]);
    let mut c = Controller::new(Variant::Independent);
    c.reset(&y, &y).unwrap();
    assert_eq!(c.step_reference(&y, &moving()), Err(Error::NotOffered));
    c.step(&y, &y).unwrap();
    c.reset_reference(&y, &moving()).unwrap();
    assert_eq!(c.step(&y, &y), Err(Error::NotOffered));
    c.step_reference(&y, &moving()).unwrap();
    // and back
    c.reset(&y, &y).unwrap();
    c.step(&y, &y).unwrap();
}

#[test]
fn a_failed_reference_step_leaves_the_controller_unchanged() {
    let y = SVector::from([0.21, 0.49]);
    let variants: &[Variant] = if Controller::REVERSE_LINEARIZATION_OFFERED {
        &[Variant::Independent, Variant::ReverseLinearization]
    } else {
        &[Variant::Independent]
    };
    for &variant in variants {
        let mut c = Controller::new(variant);
        c.reset_reference(&y, &moving()).unwrap();
        c.step_reference(&y, &moving()).unwrap();
        let before = c.clone();
        let bad_y = SVector::from([f64::NAN, 0.49]);
        assert_eq!(
            c.step_reference(&bad_y, &moving()),
            Err(Error::NonFiniteInput)
        );
        assert_eq!(c, before);
        let mut bad = moving();
        bad.r[3][1] = f64::INFINITY;
        assert_eq!(c.step_reference(&y, &bad), Err(Error::NonFiniteInput));
        assert_eq!(c.reset_reference(&y, &bad), Err(Error::NonFiniteInput));
        assert_eq!(c, before);
    }
}

#[test]
fn commands_in_reference_mode_are_the_drives_commands() {
    let y = SVector::from([0.21, 0.49]);
    let mut c = Controller::new(Variant::Independent);
    c.reset_reference(&y, &moving()).unwrap();
    // at rest on the reference the last command is the feedforward for
    // the instant it acts (the module compensates a delay)
    let advanced = moving().advanced(planar2::DELAY);
    let (_, u_ff) = planar2::Planar2::feedforward(&advanced).unwrap();
    assert!(
        close(&c.last_command(), &u_ff),
        "{:?} vs {u_ff:?}",
        c.last_command()
    );
    let u = c.step_reference(&y, &moving()).unwrap();
    assert!(close(&c.last_command(), &u));
    // a limiter outside: the total command the drive applied
    let applied = SVector::from([u[0] * 0.5, u[1]]);
    c.set_applied(&applied).unwrap();
    assert!(close(&c.last_command(), &applied));
    // every command stays inside the voltage limits
    let far = SVector::from([3.0, -3.0]);
    let u = c.step_reference(&far, &moving()).unwrap();
    for (ui, limit) in u.iter().zip(planar2::VOLTAGE_LIMIT) {
        assert!(ui.abs() <= limit, "{ui} beyond {limit}");
    }
}

/// On the exact model the feedforward leaves the PI observer only the
/// sampling's error: measured max errors with / without (rad) kinova
/// 1.17e-3 / 3.83e-1, panda 2.45e-5 / 1.38e-2, planar2 1.81e-4 / 5.03e-2,
/// planar3 4.52e-4 / 4.84e-1, spong1 2.05e-4 / 2.34e-2 (ratios 114 ..
/// 1071); asserted: 50x, and no divergence.
#[test]
fn feedforward_tracks_the_exact_model_far_better() {
    for robot in ["kinova", "panda", "planar2", "planar3", "spong1"] {
        let r = run(robot, "exact");
        let ff = metrics(&r, ControllerKind::IndependentFeedforward);
        let pi = metrics(&r, ControllerKind::Independent);
        assert!(
            ff.max_error * 50.0 < pi.max_error,
            "{robot}: max error {:e} with feedforward, {:e} without",
            ff.max_error,
            pi.max_error
        );
    }
}

/// panda's cases of issue 13 (scenarios `payload_fast`, `motor_inertia_low`,
/// `motor_inertia_high`, `hand_double`), measured max errors with / without
/// feedforward (rad): 0.75 s move with +50 % payload 9.11e-3 / 6.21e-2
/// (the target, 5e-3, is not reached); J x 0.9 3.75e-3 / 1.37e-2;
/// J x 1.1 2.64e-3 / 1.40e-2; the hand's mass doubled 0.461 / 0.778 (the
/// coupled loop of that plant is unstable: docs/scenarios.md). Asserted
/// with a 30 % margin on the measurement, and that feedforward is the
/// better of the two.
#[test]
fn panda_drive_and_payload_errors_with_feedforward() {
    for (name, bound) in [
        ("payload_fast", 1.2e-2),
        ("motor_inertia_low", 4.9e-3),
        ("motor_inertia_high", 3.5e-3),
        ("hand_double", 0.6),
    ] {
        let r = run("panda", name);
        let ff = metrics(&r, ControllerKind::IndependentFeedforward);
        let pi = metrics(&r, ControllerKind::Independent);
        assert!(ff.max_error < bound, "panda {name}: {:e}", ff.max_error);
        assert!(
            ff.max_error < pi.max_error,
            "panda {name}: {:e} with feedforward, {:e} without",
            ff.max_error,
            pi.max_error
        );
    }
}
