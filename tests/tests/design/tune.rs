//! `jointgen tune` (`jointgen::design::tune`): it repairs a tuning that
//! fails the coupled check on a strongly coupled two-joint arm (facts from
//! the closed-form planar M(q) and gravity, not from the dynamics stage),
//! its printed TOML is valid description input that reproduces the radius
//! exactly, the search is deterministic, and it says so when no stable
//! tuning exists. No timing asserts.

use std::path::Path;

use jointgen::design::{PlantVariant, design, tune, tune_robust};
use jointgen::design::{Shape, TUNE_MAX_POLE_TS, Tuning};
use jointgen::dynamics::WorkspaceFacts;
use jointgen::robot::{
    self, AxisSettings, ControllerDomain, CoupledCheckMode, Drive, FsFiles, PoleSpec, Robot,
};
use jointgen_tests::design::*;
use jointgen_tests::workspace_dir;

/// planar2's drives (README): J_2 = 0.04 below M_22 = 0.06, |M_12| ~ 0.15.
fn planar2_drives() -> [Drive; 2] {
    [
        drive(200.0, 0.08, 0.2, 0.005, 2.0),
        drive(150.0, 0.04, 0.1, 0.005, 1.5),
    ]
}

/// A deliberately bad tuning: K_x (s+40)^5, both PI observers 6-fold at
/// -500 rad/s (equal speeds; radius 1.0770 in `design_coupled.rs`),
/// reference 6-fold -400, M0 = [0.6448, 0.0600].
fn bad_tuning() -> Vec<AxisSettings> {
    [0.6448, 0.0600]
        .into_iter()
        .map(|m0| {
            axis_settings(
                Some(m0),
                repeated(-40.0, 5),
                repeated(-500.0, 6),
                repeated(-400.0, 6),
            )
        })
        .collect()
}

fn spec(shape: Shape, order: usize, radius: f64) -> PoleSpec {
    match shape {
        // the Kalman observer's reference observer is Butterworth
        Shape::Butterworth | Shape::Kalman => PoleSpec::Butterworth { radius },
        Shape::Real => PoleSpec::List(vec![[-radius, 0.0]; order]),
    }
}

/// The tuning as per-axis settings (what pasting its TOML gives).
fn settings_of(t: &Tuning) -> Vec<AxisSettings> {
    t.axes
        .iter()
        .map(|a| {
            let mut s = axis_settings(
                a.m0_given.then_some(a.m0),
                spec(a.shape[0], 5, a.controller),
                spec(a.shape[1], 6, a.observer),
                spec(a.shape[1], 6, a.reference),
            );
            if !a.m0_given {
                s.m0 = None;
            }
            if a.shape[1] == Shape::Kalman {
                s.observer_poles = None;
                s.observer_kalman = Some(setting(a.observer, "design.independent.observer_kalman"));
            }
            s
        })
        .collect()
}

fn coupled_radius(robot: &robot::Robot, facts: &WorkspaceFacts) -> f64 {
    let d = design(robot, facts).expect("valid input");
    d.coupled.spectral_radius.expect("coupled radius")
}

/// planar2's drives with [`bad_tuning`], sampled at 1 kHz.
fn badly_tuned_planar2() -> Robot {
    two_joint_robot(
        planar2_drives(),
        bad_tuning(),
        1e-3,
        CoupledCheckMode::Error,
    )
}

#[test]
fn tune_repairs_a_bad_tuning_on_a_strongly_coupled_arm() {
    // 16 x 16 grid of the +-pi box: 256 samples, like the dynamics stage.
    let facts = PLANAR2.facts(16);
    let robot = badly_tuned_planar2();
    let before = coupled_radius(&robot, &facts);
    assert!(before > 1.05, "the bad tuning is unstable: {before}");
    assert!(design(&robot, &facts).unwrap().fatal().is_some());

    let t = tune(&robot, &facts).expect("tunes");
    eprintln!("{}", t.summary());
    assert!(t.stable, "{}", t.summary());
    assert_eq!(t.baseline, Ok(before));
    // a real margin, not a borderline pass: decay faster than 5 rad/s
    assert!(t.spectral_radius < 0.995, "radius {}", t.spectral_radius);
    // the given M0 is kept
    assert!(t.axes.iter().all(|a| a.m0_given));
    assert_eq!(t.axes[0].m0, 0.6448);
    // bounds: |s| Ts <= 0.8, observer at least as fast as its controller,
    // controller at most the resonance
    for a in &t.axes {
        for r in [a.controller, a.observer, a.reference] {
            assert!(r * 1e-3 <= TUNE_MAX_POLE_TS + 1e-12, "{a:?}");
        }
        assert!(a.observer >= a.controller, "{a:?}");
        assert!(a.controller <= a.resonance * 1.005, "{a:?}");
    }
    // the reported radius is the design stage's for the printed values
    let mut tuned = robot.clone();
    tuned.design.independent.axes = settings_of(&t);
    let after = design(&tuned, &facts).expect("valid input");
    assert!(after.fatal().is_none());
    assert_eq!(after.coupled.spectral_radius, Some(t.spectral_radius));
    assert_eq!(
        after.coupled.worst_sample.as_deref(),
        Some(&t.worst_sample[..])
    );
}

#[test]
fn tune_is_deterministic() {
    let facts = PLANAR2.facts(16);
    let robot = badly_tuned_planar2();
    let a = tune(&robot, &facts).expect("tunes");
    let b = tune(&robot, &facts).expect("tunes");
    assert_eq!(a, b);
    assert_eq!(a.to_toml(), b.to_toml());
    assert_eq!(a.summary(), b.summary());
}

/// robots/planar2.toml without its `[design.independent]` tables (they
/// are the last in the file).
fn planar2_without_independent() -> String {
    let text = std::fs::read_to_string(workspace_dir().join("robots/planar2.toml")).unwrap();
    let cut = text
        .lines()
        .position(|l| l.starts_with("[design.independent"))
        .expect("planar2 has [design.independent]");
    let mut out: Vec<&str> = text.lines().take(cut).collect();
    // drop the comment block that introduced them
    while out
        .last()
        .is_some_and(|l| l.starts_with('#') || l.is_empty())
    {
        out.pop();
    }
    out.join("\n") + "\n\n"
}

#[test]
fn printed_toml_round_trips_through_the_parser() {
    let path = Path::new("robots/planar2.toml");
    let base = planar2_without_independent();
    let robot = robot::parse(path, base.as_bytes(), &FsFiles).expect("parses");
    assert!(robot.design.independent.axes.iter().all(|a| a.m0.is_none()));
    let facts = jointgen::dynamics::workspace_facts(&robot).expect("facts");
    let t = tune(&robot, &facts).expect("tunes");
    let printed = t.to_toml();
    eprintln!("{printed}");
    assert!(printed.contains("# From `jointgen tune robots/planar2.toml`"));
    assert!(printed.contains(&format!("spectral radius {:.6}", t.spectral_radius)));

    let pasted = robot::parse(path, (base + &printed).as_bytes(), &FsFiles)
        .unwrap_or_else(|e| panic!("printed TOML is not valid input: {e}\n{printed}"));
    // the settings are exactly the tuning's (printed digits = values)
    for (got, want) in pasted.design.independent.axes.iter().zip(settings_of(&t)) {
        assert_eq!(got.m0, None);
        assert_eq!(
            got.controller.as_ref().map(|s| &s.value),
            want.controller.as_ref().map(|s| &s.value)
        );
        assert_eq!(
            got.observer_poles.as_ref().map(|s| &s.value),
            want.observer_poles.as_ref().map(|s| &s.value)
        );
        assert_eq!(
            got.reference_poles.as_ref().map(|s| &s.value),
            want.reference_poles.as_ref().map(|s| &s.value)
        );
    }
    // and they pass the coupled check with exactly the printed radius
    let d = design(&pasted, &facts).expect("valid input");
    assert!(d.fatal().is_none(), "{:?}", d.fatal());
    assert_eq!(d.coupled.spectral_radius, Some(t.spectral_radius));
    assert!(t.spectral_radius < 1.0);
    // pasting and tuning again reproduces the same tables
    let again = tune(&pasted, &facts).expect("tunes");
    assert_eq!(again.to_toml(), printed);
}

#[test]
fn a_discrete_domain_is_searched_and_printed_again() {
    // With controller_domain = "discrete" every candidate's K_x and K_w
    // are designed on the ZOH model; the printed tables keep the key, so
    // pasting them reproduces the radius, and it is the discrete
    // design's (not the continuous one's).
    let path = Path::new("robots/planar2.toml");
    let base = planar2_without_independent();
    let mut robot = robot::parse(path, base.as_bytes(), &FsFiles).expect("parses");
    robot.design.independent.controller_domain = ControllerDomain::Discrete;
    let facts = jointgen::dynamics::workspace_facts(&robot).expect("facts");
    let t = tune(&robot, &facts).expect("tunes");
    let printed = t.to_toml();
    assert!(t.stable, "{}", t.summary());
    assert!(
        printed.contains("\ncontroller_domain = \"discrete\"\n"),
        "{printed}"
    );
    let pasted = robot::parse(path, (base + &printed).as_bytes(), &FsFiles)
        .unwrap_or_else(|e| panic!("printed TOML is not valid input: {e}\n{printed}"));
    assert_eq!(
        pasted.design.independent.controller_domain,
        ControllerDomain::Discrete
    );
    let d = design(&pasted, &facts).expect("valid input");
    assert_eq!(d.coupled.spectral_radius, Some(t.spectral_radius));
    // the same tables designed in continuous time give another radius
    let mut continuous = pasted.clone();
    continuous.design.independent.controller_domain = ControllerDomain::Continuous;
    let other = coupled_radius(&continuous, &facts);
    eprintln!(
        "planar2 tuned in discrete time: {:.6}; the same tables designed in continuous time: {other:.6}",
        t.spectral_radius
    );
    assert!((other - t.spectral_radius).abs() > 1e-9, "{other}");
}

#[test]
fn shipped_planar3_tables_are_what_tune_prints() {
    // robots/planar3.toml carries the output of `jointgen tune
    // robots/planar3.toml` (motor side, delay = Ts, the command-noise bound
    // of 0.8 % of the limits): rerunning it reproduces the tables, they pass
    // the coupled check and keep every joint's predicted command noise
    // within the bound and below 1 V
    let path = workspace_dir().join("robots/planar3.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let robot =
        robot::parse(Path::new("robots/planar3.toml"), text.as_bytes(), &FsFiles).expect("parses");
    assert_eq!(robot.design.delay, robot.design.sample_time);
    let facts = jointgen::dynamics::workspace_facts(&robot).expect("facts");
    let t = tune(&robot, &facts).expect("tunes");
    assert!(t.stable);
    let d = design(&robot, &facts).expect("valid input");
    assert!(d.fatal().is_none(), "{:?}", d.fatal());
    assert_eq!(d.coupled.spectral_radius, Some(t.spectral_radius));
    assert!(
        text.contains(&t.to_toml()),
        "robots/planar3.toml is not up to date with `jointgen tune robots/planar3.toml`:\n{}",
        t.to_toml()
    );
    let rms = d.coupled.u_noise_rms.clone().expect("sensors declared");
    assert_eq!(t.u_noise_rms.as_ref(), Some(&rms));
    let rows: Vec<_> = d
        .checks
        .iter()
        .filter(|c| {
            c.condition == "u_noise" && c.variant == Some(jointgen::design::Variant::Independent)
        })
        .collect();
    assert_eq!(rows.len(), 3);
    assert!(rows.iter().all(|c| c.holds && !c.fatal), "{rows:?}");
    for (u, j) in rms.iter().zip(&robot.joints) {
        let limit = j.drive.voltage_limit.expect("limit");
        assert!(
            *u < 1.0 && *u <= robot.design.independent.max_u_noise * limit,
            "{u}"
        );
    }
}

#[test]
fn a_changed_plant_that_no_tuning_stabilises_is_reported() {
    // planar3 as it was before the real-loop data (link side, no delay, no
    // sensors or voltage limits) at the default Ts = 1 ms: the nominal plant
    // has stable tunings, none is also stable with +50 % on the hand
    // (measured: best radius 1.000712 on that plant); the tuning is printed
    // as unstable
    let path = workspace_dir().join("robots/planar3.toml");
    let text: String = std::fs::read_to_string(&path)
        .unwrap()
        .replace("sample_time = 0.0005", "sample_time = 0.001")
        .replace("delay = 0.0005", "delay = 0.0")
        .replace("measured = \"motor\"", "measured = \"link\"")
        .lines()
        .filter(|l| !l.starts_with("sensors = ") && !l.starts_with("voltage_limit = "))
        .map(|l| format!("{l}\n"))
        .collect();
    let robot =
        robot::parse(Path::new("robots/planar3.toml"), text.as_bytes(), &FsFiles).expect("parses");
    let facts = jointgen::dynamics::workspace_facts(&robot).expect("facts");
    let changed = robot.with_changed_plant(1.5, 1.0);
    let variant = PlantVariant {
        label: "--payload 1.5".into(),
        facts: jointgen::dynamics::workspace_facts(&changed).expect("facts"),
        robot: changed,
    };
    let t = tune_robust(&robot, &facts, &[variant]).expect("tunes");
    assert!(!t.stable);
    assert!(t.spectral_radius < 1.0, "{}", t.spectral_radius);
    assert!(t.robust[0].radius >= 1.0, "{:?}", t.robust);
    let summary = t.summary();
    assert!(
        summary.contains("plant with --payload 1.5: spectral radius")
            && summary.contains("NO TUNING FOUND THAT IS STABLE ON EVERY PLANT"),
        "{summary}"
    );
    assert!(t.to_toml().contains("# UNSTABLE"), "{}", t.to_toml());
}

#[test]
fn no_stable_tuning_is_reported_with_evidence() {
    // A light upper arm and a heavy forearm whose COM sits at the length
    // of the upper arm: folded, the shoulder carries almost nothing (M_11
    // 0.037 kg m^2 on the grid), stretched 2.0 kg m^2, a range of 55x; with
    // planar2's drives no constant M0 serves it, even without the couplings
    // (measured: best radius 1.038, the shoulder alone 1.025).
    let arm = Planar2 {
        m1: 0.1,
        c1: 0.25,
        i1: 0.001,
        l1: 0.5,
        m2: 2.0,
        c2: 0.5,
        i2: 0.01,
    };
    let facts = arm.facts(16);
    let robot = two_joint_robot(
        planar2_drives(),
        vec![AxisSettings::default(); 2],
        1e-3,
        CoupledCheckMode::Error,
    );
    let t = tune(&robot, &facts).expect("tunes");
    let summary = t.summary();
    eprintln!("{summary}");
    if t.stable {
        // not the case this test is about; make it loud
        panic!("expected no stable tuning:\n{summary}");
    }
    assert!(t.spectral_radius >= 1.0);
    assert!(summary.contains("NO STABLE TUNING FOUND"));
    assert!(summary.contains("what would make a stable tuning exist"));
    assert_eq!(t.alone.len(), 2);
    assert!(!t.experiments.is_empty());
    assert!(t.to_toml().contains("# UNSTABLE"));
    assert!(t.to_toml().contains("# coupled_check = \"warn\""));
}

#[test]
fn a_plant_variant_of_another_robot_is_refused() {
    // tune_robust closes the nominal controllers around each variant: a
    // variant with other joints, sensors or samples is a caller's error
    let load = |name: &str| {
        let path = workspace_dir().join(format!("robots/{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        robot::parse(
            Path::new(&format!("robots/{name}.toml")),
            text.as_bytes(),
            &FsFiles,
        )
        .expect("parses")
    };
    let (spong1, planar2) = (load("spong1"), load("planar2"));
    let facts = jointgen::dynamics::workspace_facts(&spong1).expect("facts");
    let other = PlantVariant {
        label: "planar2".into(),
        facts: jointgen::dynamics::workspace_facts(&planar2).expect("facts"),
        robot: planar2,
    };
    match tune_robust(&spong1, &facts, &[other]) {
        Err(e) => assert!(e.to_string().contains("not a changed copy"), "{e}"),
        Ok(_) => panic!("a variant of another robot was accepted"),
    }
}

#[test]
fn kalman_observers_make_planar2_stable_on_the_link_side() {
    // planar2 measured on the link side at delay = Ts within the 2 % noise
    // bound: no pole placement is stable (best radius 1.002797, the reason
    // it ships on the motor side), the Kalman PI observers of the link
    // encoders are (measured 0.998296)
    let path = workspace_dir().join("robots/planar2.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("measured = \"motor\"", "measured = \"link\"");
    let robot =
        robot::parse(Path::new("robots/planar2.toml"), text.as_bytes(), &FsFiles).expect("parses");
    let facts = jointgen::dynamics::workspace_facts(&robot).expect("facts");
    let t = tune(&robot, &facts).expect("tunes");
    eprintln!("{}", t.summary());
    assert!(t.stable, "{}", t.summary());
    assert!(
        t.axes.iter().all(|a| a.shape[1] == Shape::Kalman),
        "{:?}",
        t.axes
    );
    let printed = t.to_toml();
    assert!(
        printed.contains("observer_kalman = { disturbance_noise = "),
        "{printed}"
    );
    // within the bound on every joint
    let rms = t.u_noise_rms.clone().expect("sensors declared");
    for (u, j) in rms.iter().zip(&robot.joints) {
        let limit = j.drive.voltage_limit.expect("limit");
        assert!(
            *u <= robot.design.independent.max_u_noise * limit,
            "{u} of {limit}"
        );
    }
    // pasting the printed tables gives the design `tune` verified
    let i = text.find("# Sensing.").expect("the tuning's comment block");
    let pasted = format!("{}{printed}", &text[..i]);
    let pasted_robot = robot::parse(
        Path::new("robots/planar2.toml"),
        pasted.as_bytes(),
        &FsFiles,
    )
    .expect("parses");
    let d = design(&pasted_robot, &facts).expect("valid input");
    assert!(d.fatal().is_none(), "{:?}", d.fatal());
    assert_eq!(d.coupled.spectral_radius, Some(t.spectral_radius));
}
