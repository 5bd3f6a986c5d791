//! `[design.independent] robust`: the coupled check on every corner of a
//! declared box of changed plants, closed with the nominal design's
//! controllers. Checked against a reconstruction from outside the design
//! stage: the changed robot from `Robot::with_plant_change`, its own
//! workspace facts, and the sampled controllers rebuilt from the gains
//! the emitter writes (`Design::gains`), closed by `coupled_check`.

use jointgen::design::{
    ControllerDelay, JointDrive, Mat, SampledController, Sampling, coupled_check, design,
};
use jointgen::robot::{self, CoupledCheckMode, FsFiles, PlantChange, Robot, VaryFactor};
use jointgen_tests::workspace_dir;

/// robots/NAME.toml with `line` added to its `[design.independent]`.
fn with_line(name: &str, line: &str) -> String {
    let text =
        std::fs::read_to_string(workspace_dir().join(format!("robots/{name}.toml"))).unwrap();
    match text.find("\n[design.independent]\n") {
        Some(at) => {
            let end = at + "\n[design.independent]\n".len();
            format!("{}{line}\n{}", &text[..end], &text[end..])
        }
        None => format!("{text}\n[design.independent]\n{line}\n"),
    }
}

fn parse(name: &str, text: &str) -> Robot {
    let path = workspace_dir().join(format!("robots/{name}.toml"));
    robot::parse(&path, text.as_bytes(), &FsFiles).unwrap_or_else(|e| panic!("{e}"))
}

/// The independent controllers as emitted: from the plain-array gains.
fn emitted_controllers(d: &jointgen::design::Design) -> Vec<SampledController> {
    d.gains
        .iter()
        .map(|g| {
            let g = g.as_ref().expect("every axis has gains");
            let row = |v: &[f64]| Mat::row(v);
            let col = |v: &[f64]| Mat::col(v);
            let mut ce = g.c.to_vec();
            ce.push(0.0);
            let mut ke = g.kx.to_vec();
            ke.push(g.kw1);
            SampledController {
                phi_e: Mat::from_fn(6, 6, |i, j| g.phi_e[i][j]),
                gamma_e: col(&g.gamma_e),
                le: col(&g.le),
                ce: row(&ce),
                ke: row(&ke),
                delay: g.delay.as_ref().map(|dl| ControllerDelay {
                    gamma_now: col(&dl.gamma_now),
                    gamma_held: col(&dl.gamma_held),
                    kp: row(&dl.kp),
                    ku: dl.ku,
                }),
            }
        })
        .collect()
}

#[test]
fn every_corner_is_closed_with_the_emitted_controllers() {
    let text = with_line("planar2", "robust = { J = [0.9, 1.1], G = [0.9, 1.1] }");
    let robot = parse("planar2", &text);
    let box_ = robot.design.independent.robust.as_ref().expect("declared");
    assert_eq!(
        box_.value,
        vec![
            (VaryFactor::MotorInertia, 0.9, 1.1),
            (VaryFactor::Gain, 0.9, 1.1)
        ]
    );
    // the same description without the box: the rows are extra, the
    // nominal check unchanged
    let plain = parse("planar2", &with_line("planar2", ""));
    let facts = jointgen::dynamics::workspace_facts(&robot).unwrap();
    let d = design(&robot, &facts).unwrap();
    let d0 = design(&plain, &facts).unwrap();
    assert_eq!(d.coupled.spectral_radius, d0.coupled.spectral_radius);
    assert!(d0.coupled.robust.is_empty());
    let labels: Vec<&str> = d.coupled.robust.iter().map(|r| r.plant.as_str()).collect();
    assert_eq!(
        labels,
        [
            "J x0.9, G x0.9",
            "J x0.9, G x1.1",
            "J x1.1, G x0.9",
            "J x1.1, G x1.1"
        ]
    );
    let ctrls = emitted_controllers(&d);
    let sampling = Sampling {
        ts: robot.design.sample_time,
        delay: robot.design.delay,
    };
    for (r, (j, g)) in d
        .coupled
        .robust
        .iter()
        .zip([(0.9, 0.9), (0.9, 1.1), (1.1, 0.9), (1.1, 1.1)])
    {
        let changed = robot.with_plant_change(&PlantChange {
            motor_inertia: j,
            gain: g,
            ..PlantChange::NONE
        });
        let cf = jointgen::dynamics::workspace_facts(&changed).unwrap();
        let drives: Vec<JointDrive> = changed
            .joints
            .iter()
            .map(|jt| JointDrive {
                k: jt.drive.stiffness,
                j: jt.drive.motor_inertia,
                d: jt.drive.motor_damping,
                t: jt.drive.time_constant,
                g: jt.drive.gain,
                measured: jt.drive.measured,
            })
            .collect();
        let want = coupled_check(&cf, &drives, &ctrls, sampling, &[]).expect("evaluated");
        let got = r.spectral_radius.expect("evaluated");
        eprintln!(
            "{}: {got:.6} (reconstructed {:.6})",
            r.plant, want.spectral_radius
        );
        // the same loops; the eigenvalue solver's rounding only
        assert!(
            (got - want.spectral_radius).abs() <= 1e-12 * want.spectral_radius,
            "{}: {got} vs {}",
            r.plant,
            want.spectral_radius
        );
        assert_eq!(r.worst_sample.as_deref(), Some(&want.worst_sample[..]));
        // and a changed plant is another loop than the nominal one
        assert!((got - d.coupled.spectral_radius.unwrap()).abs() > 1e-6);
    }
    // one row per corner, failing where the radius is >= 1
    let rows: Vec<_> = d
        .checks
        .iter()
        .filter(|c| c.condition == "robust")
        .collect();
    assert_eq!(rows.len(), 4);
    for (row, r) in rows.iter().zip(&d.coupled.robust) {
        let unstable = r.spectral_radius.unwrap() >= 1.0;
        assert_eq!(row.holds, !unstable, "{}", row.detail);
        assert_eq!(row.fatal, unstable, "{}", row.detail);
        assert!(row.detail.starts_with(&format!("with {}:", r.plant)));
    }
}

#[test]
fn an_unstable_corner_is_an_error_or_in_warn_mode_a_warning() {
    // planar2's shipped tuning loses the J x0.9, G x1.1 and J x1.1, G x0.9
    // corners (measured 1.0058 and 1.0256)
    let text = with_line("planar2", "robust = { J = [0.9, 1.1], G = [0.9, 1.1] }");
    let robot = parse("planar2", &text);
    let facts = jointgen::dynamics::workspace_facts(&robot).unwrap();
    let d = design(&robot, &facts).unwrap();
    let err = d.fatal().expect("an unstable corner is fatal");
    let msg = jointgen::frontend::render_error(&err);
    assert!(
        msg.contains("design.independent.robust")
            && msg.contains("coupled check on a changed plant: with J x0.9, G x1.1"),
        "{msg}"
    );
    let mut warn = robot.clone();
    warn.design.independent.coupled_check = CoupledCheckMode::Warn;
    let d = design(&warn, &facts).unwrap();
    assert!(d.fatal().is_none());
    let warned: Vec<_> = d
        .warnings
        .iter()
        .filter(|w| w.field == "design.independent.robust")
        .collect();
    assert_eq!(warned.len(), 2, "{warned:?}");
}

#[test]
fn tune_searches_the_declared_box_and_prints_it_again() {
    // planar2 without its tables, with the box: the search must hold every
    // corner, and the printed tables keep the box so that `check` of the
    // pasted description verifies it
    let base = {
        let text = with_line("planar2", "");
        let cut = text.find("\n[design.independent]").unwrap();
        text[..cut].to_string() + "\n"
    };
    let described =
        format!("{base}\n[design.independent]\nrobust = {{ J = [0.9, 1.1], G = [0.9, 1.1] }}\n");
    let robot = parse("planar2", &described);
    let facts = jointgen::dynamics::workspace_facts(&robot).unwrap();
    // tune() alone tunes the nominal plant; the CLI adds the declared box
    // (tests/tests/cli.rs); here the box's corners come from the same
    // variants the CLI builds
    let vary = jointgen::design::Vary {
        factors: robot
            .design
            .independent
            .robust
            .as_ref()
            .unwrap()
            .value
            .clone(),
    };
    let variants = jointgen::design::vary_variants(&robot, &vary).unwrap();
    let t = jointgen::design::tune_robust(&robot, &facts, &variants).unwrap();
    assert!(t.stable, "{}", t.summary());
    let printed = t.to_toml();
    assert!(
        printed.contains("\nrobust = { J = [0.9, 1.1], G = [0.9, 1.1] }\n"),
        "{printed}"
    );
    let pasted = parse("planar2", &(base + &printed));
    let d = design(&pasted, &facts).unwrap();
    assert!(d.fatal().is_none(), "{:?}", d.fatal());
    assert_eq!(d.coupled.robust.len(), 4);
    for (r, v) in d.coupled.robust.iter().zip(&t.robust) {
        assert_eq!(r.plant, v.label);
        // tune's search closes the loops on its own kernels: the same
        // radius up to the eigenvalue solver's rounding
        let got = r.spectral_radius.expect("evaluated");
        assert!(
            (got - v.radius).abs() <= 1e-9 * v.radius,
            "{}: {got} vs {}",
            r.plant,
            v.radius
        );
    }
}
