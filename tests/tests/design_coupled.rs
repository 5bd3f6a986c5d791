//! The coupled check (DESIGN.md §3) on planar two-link arms whose workspace
//! facts are built here from the closed-form M(q) and gravity torque (not
//! from the dynamics stage: independent evidence).

mod design_support;

use design_support::*;
use jointgen::design::{Design, Variant, design};
use jointgen::error::Error;
use jointgen::robot::{CoupledCheckMode, Drive};

/// planar2's drives (README).
fn planar2_drives() -> [Drive; 2] {
    [
        drive(200.0, 0.08, 0.2, 0.005, 2.0),
        drive(150.0, 0.04, 0.1, 0.005, 1.5),
    ]
}

/// K_x (s+40)^5 on both joints, reference observer 6-fold -400, PI
/// observers 6-fold at `o1` and `o2`, M0 = [0.6448, 0.0600] (README).
fn planar2_tuning(o1: f64, o2: f64, mode: CoupledCheckMode) -> Design {
    let axes = vec![
        axis_settings(
            Some(0.6448),
            repeated(-40.0, 5),
            repeated(o1, 6),
            repeated(-400.0, 6),
        ),
        axis_settings(
            Some(0.0600),
            repeated(-40.0, 5),
            repeated(o2, 6),
            repeated(-400.0, 6),
        ),
    ];
    let robot = two_joint_robot(planar2_drives(), axes, 1e-3, mode);
    // 16 x 16 grid of the +-pi box: 256 samples like the dynamics stage.
    design(&robot, &PLANAR2.facts(16)).expect("valid input")
}

fn coupled_row(d: &Design, variant: Variant) -> &jointgen::design::Check {
    d.checks
        .iter()
        .find(|c| c.condition == "coupled" && c.variant == Some(variant))
        .expect("coupled row")
}

#[test]
fn readme_tuning_of_planar2_is_stable() {
    let d = planar2_tuning(-800.0, -300.0, CoupledCheckMode::Error);
    let r = d.coupled.spectral_radius.expect("radius");
    eprintln!(
        "planar2, README tuning: spectral radius {r} at {:?}",
        d.coupled.worst_sample
    );
    // Stable with a margin well beyond rounding (the slowest sampled mode
    // decays like exp(-8.8 t)).
    assert!(r < 0.995, "radius {r}");
    assert!(coupled_row(&d, Variant::Independent).holds);
    assert!(d.fatal().is_none());
    assert!(d.require_stable().is_ok());
}

#[test]
fn symmetric_fast_observers_on_planar2_are_flagged() {
    for o in [-500.0, -300.0, -150.0] {
        let d = planar2_tuning(o, o, CoupledCheckMode::Error);
        let r = d.coupled.spectral_radius.expect("radius");
        eprintln!(
            "planar2, symmetric observers {o}: spectral radius {r} at {:?}",
            d.coupled.worst_sample
        );
        // Clearly unstable (the README found no stable symmetric tuning).
        assert!(r > 1.001, "radius {r}");
        let row = coupled_row(&d, Variant::Independent);
        assert!(!row.holds && row.fatal);
        match d.fatal() {
            Some(Error::Design(diags)) => {
                assert!(diags.0.iter().any(|g| g.message.contains("coupled") && g.message.contains("destabilise")))
            }
            other => panic!("expected a design error, got {other:?}"),
        }
        assert!(d.require_stable().is_err());
    }
}

#[test]
fn warn_mode_turns_the_error_into_a_loud_warning() {
    let d = planar2_tuning(-500.0, -500.0, CoupledCheckMode::Warn);
    let row = coupled_row(&d, Variant::Independent);
    assert!(!row.holds && !row.fatal);
    assert!(d.fatal().is_none());
    assert!(d.warnings.iter().any(|w| w.message.contains("UNSTABLE")));
}

#[test]
fn weakly_coupled_arm_passes_with_default_tuning() {
    // A light forearm and motor inertias well above the link inertias.
    let arm = Planar2 {
        m1: 1.0,
        c1: 0.2,
        i1: 0.01,
        l1: 0.4,
        m2: 0.2,
        c2: 0.1,
        i2: 0.002,
    };
    let drives = [
        drive(400.0, 0.5, 0.5, 0.005, 2.0),
        drive(300.0, 0.3, 0.3, 0.005, 2.0),
    ];
    let robot = two_joint_robot(
        drives,
        vec![Default::default(), Default::default()],
        1e-3,
        CoupledCheckMode::Error,
    );
    let d = design(&robot, &arm.facts(16)).expect("valid input");
    let r = d.coupled.spectral_radius.expect("radius");
    eprintln!(
        "weakly coupled arm, defaults: spectral radius {r} at {:?}",
        d.coupled.worst_sample
    );
    assert!(r < 0.999, "radius {r}");
    assert!(
        d.fatal().is_none(),
        "{}",
        jointgen::design::render_checks(&d.checks)
    );
}

#[test]
fn reverse_linearization_has_the_same_feedback_loop() {
    // Same closed-loop poles and integral action fix the single-axis
    // controller y -> u uniquely, so both variants close the same loop.
    let d = planar2_tuning(-800.0, -300.0, CoupledCheckMode::Error);
    let a = d.coupled.spectral_radius.expect("radius");
    let row = coupled_row(&d, Variant::ReverseLinearization);
    assert!(row.holds, "{}", row.detail);
    let b: f64 = row
        .detail
        .split("radius of the sampled loop ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("radius in detail");
    // The detail prints 6 decimals.
    assert!((a - b).abs() < 1e-6, "{a} vs {b}");
}
