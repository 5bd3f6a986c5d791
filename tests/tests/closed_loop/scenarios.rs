//! The closed-loop harness itself (jointgen_generated::simulation): the
//! scenario schema and its errors, that every shipped scenario fits its
//! robot, the start at rest, the integration step rule and its convergence,
//! deterministic noise, divergence handling, and the JSON, SVG and table
//! outputs. Short runs (0.3 .. 1 s of simulated time) keep it cheap.

use std::path::PathBuf;

use jointgen_generated::robots;
use jointgen_generated::runtime::{RobotModel, RobotVisitor};
use jointgen_generated::simulation::scenario::{DEFAULT_SUBSTEPS, Fitted, Scenario, Timing};
use jointgen_generated::simulation::{
    ControllerKind, Options, Report, SimError, plot, simulate, simulate_file, table,
};
use jointgen_tests::workspace_dir;

fn scenarios_dir() -> PathBuf {
    workspace_dir().join("robots/scenarios")
}

fn load(robot: &str, name: &str) -> Scenario {
    Scenario::load(&scenarios_dir().join(robot).join(format!("{name}.toml"))).unwrap()
}

fn run(robot: &str, s: &Scenario, options: Options) -> Report {
    simulate(robot, s, "test", "test", options).unwrap_or_else(|e| panic!("{robot}: {e}"))
}

/// `Scenario::fit` on a robot by name, reduced to what the tests look at.
struct Fit<'a>(&'a Scenario);

#[derive(Debug)]
struct FitSummary {
    mass: Vec<f64>,
    izz: Vec<f64>,
    stiffness: Vec<f64>,
    coulomb: Vec<f64>,
    nominal_mass: Vec<f64>,
    nominal_stiffness: Vec<f64>,
    /// (J, D, T, G) per joint, fitted and nominal.
    drive: Vec<[f64; 4]>,
    nominal_drive: Vec<[f64; 4]>,
}

impl RobotVisitor for Fit<'_> {
    type Output = Result<FitSummary, SimError>;
    fn visit<const N: usize, R: RobotModel<N>>(self) -> Self::Output {
        let nominal = R::nominal_params();
        let timing = Timing {
            sample_time: R::SAMPLE_TIME,
            delay: R::DELAY,
        };
        let f: Fitted<N> = self.0.fit("test", R::NAME, &R::JOINTS, &nominal, timing)?;
        Ok(FitSummary {
            mass: f.params.mass.to_vec(),
            izz: f.params.inertia.iter().map(|i| i[2]).collect(),
            stiffness: f.params.stiffness.to_vec(),
            coulomb: f.params.coulomb.to_vec(),
            nominal_mass: nominal.mass.to_vec(),
            nominal_stiffness: nominal.stiffness.to_vec(),
            drive: drive_data(&f.params),
            nominal_drive: drive_data(&nominal),
        })
    }
}

fn drive_data<const N: usize>(p: &jointgen_runtime::PlantParams<N>) -> Vec<[f64; 4]> {
    (0..N)
        .map(|i| {
            [
                p.motor_inertia[i],
                p.motor_damping[i],
                p.time_constant[i],
                p.gain[i],
            ]
        })
        .collect()
}

fn fit(robot: &str, s: &Scenario) -> Result<FitSummary, SimError> {
    robots::dispatch(robot, Fit(s)).expect("known robot")
}

#[test]
fn every_robot_has_the_standard_scenarios_and_every_scenario_fits() {
    let files = table::scenario_files(&scenarios_dir()).unwrap();
    for robot in robots::ROBOTS {
        for name in table::STANDARD {
            let path = scenarios_dir().join(robot).join(format!("{name}.toml"));
            assert!(path.is_file(), "missing {}", path.display());
        }
    }
    assert!(files.len() >= 5 * robots::ROBOTS.len());
    for (robot, path) in &files {
        let s = Scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            !s.description.is_empty(),
            "{}: no description",
            path.display()
        );
        fit(robot, &s).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn perturbations_reach_the_plant_parameters() {
    let f = fit("planar2", &load("planar2", "payload_friction")).unwrap();
    // +50 % on the forearm: mass 1.0 -> 1.5 kg, izz 0.02 -> 0.03
    assert!((f.mass[1] - 1.5 * f.nominal_mass[1]).abs() < 1e-12, "{f:?}");
    assert!((f.mass[0] - f.nominal_mass[0]).abs() < 1e-12, "{f:?}");
    assert!((f.izz[1] - 0.03).abs() < 1e-12, "{f:?}");
    assert!((f.coulomb[0] - 0.5).abs() < 1e-12 && (f.coulomb[1] - 0.1).abs() < 1e-12);
    let f = fit("panda", &load("panda", "stiffness")).unwrap();
    for (k, k0) in f.stiffness.iter().zip(&f.nominal_stiffness) {
        assert!((k - 0.8 * k0).abs() < 1e-9 * k0, "{f:?}");
    }
}

/// The drive-data scales (docs/scenarios.md, `[plant]`): each multiplies
/// its joint's nominal J, D, T or G and nothing else; zero is refused
/// except for the damping.
#[test]
fn drive_scales_reach_the_plant_parameters() {
    let good = std::fs::read_to_string(scenarios_dir().join("planar2/exact.toml")).unwrap();
    let with = |plant: &str| {
        let text = format!("{good}\n[plant]\n{plant}\n");
        let s = Scenario::parse(&text, "s.toml").unwrap_or_else(|e| panic!("{e}"));
        fit("planar2", &s)
    };
    let f = with(
        "motor_inertia_scale = [0.9, 1.1]\nmotor_damping_scale = [0.0, 2.0]\n\
         time_constant_scale = [0.5, 2.0]\ngain_scale = [1.1, 0.9]",
    )
    .unwrap();
    let factors = [[0.9, 0.0, 0.5, 1.1], [1.1, 2.0, 2.0, 0.9]];
    for (joint, (got, nominal)) in f.drive.iter().zip(&f.nominal_drive).enumerate() {
        for (k, what) in ["J", "D", "T", "G"].iter().enumerate() {
            let want = factors[joint][k] * nominal[k];
            assert!(
                (got[k] - want).abs() <= 1e-12 * nominal[k].abs(),
                "joint {joint} {what}: {} vs {want}",
                got[k]
            );
        }
    }
    // untouched: the nominal values themselves (a relative 1e-15 where a
    // scale of 1 would have been applied)
    let same = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-15 * y.abs())
    };
    assert!(
        same(&f.stiffness, &f.nominal_stiffness),
        "K untouched: {f:?}"
    );
    assert!(same(&f.mass, &f.nominal_mass), "masses untouched: {f:?}");
    for bad in [
        "time_constant_scale = [0.0, 1.0]",
        "gain_scale = [1.0, -1.0]",
        "motor_damping_scale = [-0.5, 1.0]",
        "motor_inertia_scale = [1.0, 0.0]",
    ] {
        let key = bad.split(' ').next().unwrap();
        match with(bad) {
            Err(e @ SimError::Invalid { .. }) => {
                let e = e.to_string();
                assert!(e.contains(&format!("plant.{key}")), "{bad}: {e}");
            }
            other => panic!("{bad}: expected an invalid-scenario error, got {other:?}"),
        }
    }
}

#[test]
fn schema_errors_are_clear() {
    let good = std::fs::read_to_string(scenarios_dir().join("planar2/exact.toml")).unwrap();
    let parse_err = |text: &str| match Scenario::parse(text, "s.toml") {
        Err(e @ SimError::Parse { .. }) => e.to_string(),
        other => panic!("expected a parse error, got {other:?}"),
    };
    // unknown keys, at the top and in a table, named with their line
    let e = parse_err(&format!("{good}\nbogus = 1\n"));
    assert!(e.contains("s.toml") && e.contains("bogus"), "{e}");
    let e = parse_err(&good.replace("[trajectory]", "[trajectory]\nspeed = 2.0"));
    assert!(e.contains("speed") && e.contains("line"), "{e}");
    let e = parse_err(&format!("{good}\n[plant]\npayload = 0.5\n"));
    assert!(e.contains("payload"), "{e}");
    let e = parse_err(&good.replace("duration = 5.0", ""));
    assert!(e.contains("duration"), "{e}");

    let s = Scenario::parse(&good, "s.toml").unwrap();
    let invalid = |robot: &str, s: &Scenario| match fit(robot, s) {
        Err(e @ SimError::Invalid { .. }) => e.to_string(),
        other => panic!("expected an invalid-scenario error, got {other:?}"),
    };
    // wrong robot: joint count
    let e = invalid("planar3", &s);
    assert!(
        e.contains("`joints`") && e.contains("planar3") && e.contains("3 joint"),
        "{e}"
    );
    // unknown joint
    let mut bad = s.clone();
    bad.joints[1] = "knee".into();
    let e = invalid("planar2", &bad);
    assert!(
        e.contains("knee") && e.contains("not joints of `planar2`"),
        "{e}"
    );
    // per-joint arrays of the wrong length, bad values, a move past the end
    let mut bad = s.clone();
    bad.trajectory.from.push(0.0);
    assert!(invalid("planar2", &bad).contains("`trajectory.from`: 3 value(s) for 2 joint(s)"));
    let mut bad = s.clone();
    bad.trajectory.move_time[0] = 0.0;
    assert!(invalid("planar2", &bad).contains("joint `shoulder`: must be > 0"));
    let mut bad = s.clone();
    bad.duration = 1.0;
    assert!(invalid("planar2", &bad).contains("after `duration`"));
    let mut bad = s.clone();
    bad.plant.coulomb = Some(vec![-1.0, 0.0]);
    assert!(invalid("planar2", &bad).contains("plant.coulomb"));
    // unknown robot, missing file
    let e = simulate_file(
        "planar9",
        &scenarios_dir().join("planar2/exact.toml"),
        Options::default(),
    );
    assert!(matches!(e, Err(SimError::UnknownRobot(_))));
    assert!(e.unwrap_err().to_string().contains("planar2"));
    let e = simulate_file(
        "planar2",
        &scenarios_dir().join("planar2/none.toml"),
        Options::default(),
    );
    assert!(matches!(e, Err(SimError::Io { .. })), "{e:?}");
}

/// A scenario that holds still at the start of the robot's `exact`
/// scenario for `duration` seconds.
fn hold(robot: &str, duration: f64) -> Scenario {
    let mut s = load(robot, "exact");
    s.trajectory.to = s.trajectory.from.clone();
    s.trajectory.start = None;
    s.trajectory.move_time = vec![duration / 2.0; s.joints.len()];
    s.duration = duration;
    s
}

#[test]
fn every_controller_starts_at_rest_at_the_equilibrium() {
    // the plant starts at its static equilibrium at r(0) and every
    // controller (the independent ones reset from the first measurement,
    // motor-side on panda) holds it: any inconsistency would show as motion
    for robot in robots::ROBOTS {
        let r = run(robot, &hold(robot, 0.3), Options::default());
        assert!(r.runs.len() >= 2, "{robot}");
        for run in &r.runs {
            let m = &run.metrics;
            assert!(!m.diverged, "{robot} {:?}", run.kind);
            assert!(
                m.max_error < 1e-9,
                "{robot} {:?}: {:e}",
                run.kind,
                m.max_error
            );
        }
    }
}

#[test]
fn the_step_rule_resolves_the_coulomb_smoothing_and_converges() {
    let s = load("planar2", "friction");
    let base = run("planar2", &s, Options::default());
    let i = base.integration;
    // tanh(q'/1e-3) with 0.5 / 0.1 N m is a damping of 500 / 100 N m s/rad
    // near rest: the rule raises the 10 requested sub-steps
    assert_eq!(i.requested_substeps, DEFAULT_SUBSTEPS);
    assert!(i.substeps > DEFAULT_SUBSTEPS, "{i:?}");
    assert!(i.step * i.rate_bound <= 0.2 + 1e-12, "{i:?}");
    assert!((i.step * i.substeps as f64 - i.sample_time).abs() < 1e-15);
    // halving the step changes no metric by more than 1e-4 (relative)
    let fine = run(
        "planar2",
        &s,
        Options {
            substeps: Some(2 * i.substeps),
            ..Options::default()
        },
    );
    for kind in [
        ControllerKind::ExactLinearization,
        ControllerKind::Independent,
    ] {
        let (a, b) = (base.metrics(kind).unwrap(), fine.metrics(kind).unwrap());
        for (x, y) in [(a.rms_error, b.rms_error), (a.max_error, b.max_error)] {
            assert!((x - y).abs() <= 1e-4 * y, "{kind:?}: {x:e} vs {y:e}");
        }
    }
    // without friction the requested step stands
    let exact = run("planar2", &hold("planar2", 0.1), Options::default());
    assert_eq!(exact.integration.substeps, DEFAULT_SUBSTEPS);
}

#[test]
fn noise_is_deterministic_and_reaches_only_the_measurement() {
    let mut s = load("spong1", "noise");
    s.duration = 2.0;
    let a = run("spong1", &s, Options::default());
    let b = run("spong1", &s, Options::default());
    let (pa, pb) = (
        a.metrics(ControllerKind::Independent).unwrap(),
        b.metrics(ControllerKind::Independent).unwrap(),
    );
    assert!((pa.rms_error - pb.rms_error).abs() <= 1e-15 * pa.rms_error);
    assert!((pa.peak_u[0] - pb.peak_u[0]).abs() <= 1e-15 * pa.peak_u[0]);
    s.noise.seed = Some(2);
    let c = run("spong1", &s, Options::default());
    let pc = c.metrics(ControllerKind::Independent).unwrap();
    assert!((pa.peak_u[0] - pc.peak_u[0]).abs() > 1e-6 * pa.peak_u[0]);
    // exact linearization reads the state estimator fed the noisy
    // measurements (without noise or quantisation: the exact state)
    let quiet = {
        let mut q = s.clone();
        q.noise.position = 0.0;
        run("spong1", &q, Options::default())
    };
    let (e1, e2) = (
        c.metrics(ControllerKind::ExactLinearization).unwrap(),
        quiet.metrics(ControllerKind::ExactLinearization).unwrap(),
    );
    let (j1, j2) = (c.to_json(), quiet.to_json());
    assert_eq!(
        j1["controllers"]["exact_linearization"]["measurement"],
        "estimator"
    );
    assert_eq!(
        j2["controllers"]["exact_linearization"]["measurement"],
        "exact_state"
    );
    // the noise reaches its command, and the seed changes it
    assert!((e1.peak_u[0] - e2.peak_u[0]).abs() > 1e-6 * e2.peak_u[0]);
    let ea = a.metrics(ControllerKind::ExactLinearization).unwrap();
    assert!((ea.peak_u[0] - e1.peak_u[0]).abs() > 1e-9 * e1.peak_u[0]);
    assert!(!e1.diverged, "{e1:?}");
    assert!(pc.peak_u[0] > 1.5 * quiet.metrics(ControllerKind::Independent).unwrap().peak_u[0]);
}

#[test]
fn a_diverged_run_reports_finite_metrics_up_to_the_divergence() {
    // panda with K -20 %: exact linearization, which does not know the
    // stiffness, errs by 4.8e-2 rad at its voltage limits (it diverged
    // before the drives had limits); a divergence bound of 1e-2 rad stops it
    let mut s = load("panda", "stiffness");
    s.duration = 0.3;
    s.trajectory.start = None;
    s.trajectory.move_time = vec![0.3; 7];
    s.simulation.divergence_error = Some(1e-2);
    let r = run("panda", &s, Options::default());
    let e = r.metrics(ControllerKind::ExactLinearization).unwrap();
    assert!(
        e.diverged && e.diverged_at.is_some() && e.divergence.is_some(),
        "{e:?}"
    );
    assert!(e.final_error.is_none());
    let all = [e.rms_error, e.max_error]
        .into_iter()
        .chain(e.rms_error_per_joint.iter().copied())
        .chain(e.peak_u.iter().copied());
    assert!(all.into_iter().all(f64::is_finite), "{e:?}");
    assert!(e.max_error <= 1e-2 && e.samples > 0, "{e:?}");
    let json = r.to_json();
    assert_eq!(json["controllers"]["exact_linearization"]["diverged"], true);
    assert!(json["controllers"]["exact_linearization"]["final_error"].is_null());
}

#[test]
fn json_svg_and_table_outputs() {
    let mut s = load("planar2", "payload");
    s.duration = 1.0;
    s.trajectory.start = Some(vec![0.0, 0.0]);
    s.trajectory.move_time = vec![0.8, 0.8];
    let r = run(
        "planar2",
        &s,
        Options {
            trace: true,
            ..Options::default()
        },
    );
    let json = r.to_json();
    assert_eq!(json["robot"], "planar2");
    // planar2 (motor side) has no reverse-linearization variant, spong1 has
    assert!(json["controllers"].get("reverse_linearization").is_none());
    let spong1 = run("spong1", &hold("spong1", 0.05), Options::default()).to_json();
    for (json, key) in [
        (&json, "exact_linearization"),
        (&json, "independent"),
        (&spong1, "reverse_linearization"),
    ] {
        let m = &json["controllers"][key];
        for field in [
            "rms_error",
            "max_error",
            "rms_error_per_joint",
            "max_error_per_joint",
            "peak_u",
            "diverged",
        ] {
            assert!(!m[field].is_null(), "{key}.{field}");
        }
        let n = if key == "reverse_linearization" { 1 } else { 2 };
        assert_eq!(m["rms_error_per_joint"].as_array().unwrap().len(), n);
    }
    let panda = run("panda", &hold("panda", 0.05), Options::default()).to_json();
    assert!(panda["controllers"].get("reverse_linearization").is_none());

    let dir = std::env::temp_dir().join(format!("jointgen-closed-loop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let svg = dir.join("planar2.svg");
    plot::write_svg(&r, &svg).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert!(text.starts_with("<svg") && text.contains("elbow") && text.contains("PI observer"));
    assert!(!text.contains("NaN"));
    // a report without traces cannot be drawn
    let bare = run("planar2", &hold("planar2", 0.05), Options::default());
    assert!(matches!(
        plot::write_svg(&bare, &dir.join("x.svg")),
        Err(SimError::Plot(_))
    ));

    let md = table::markdown(&[r, bare]);
    assert!(
        md.contains("**planar2**") && md.contains("| test | PI observer (56) |"),
        "{md}"
    );
    let doc = format!("intro\n{}\nold\n{}\noutro\n", table::BEGIN, table::END);
    let new = table::replace_block(&doc, &md).unwrap();
    assert!(new.starts_with("intro\n") && new.ends_with(&format!("{}\noutro\n", table::END)));
    assert!(!new.contains("old") && new.contains("**planar2**"));
    assert!(table::replace_block("no markers", &md).is_none());
}
