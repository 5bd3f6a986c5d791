//! The shipped robots (robots/*.toml) load, with the parameters of the
//! reference table (tests/data/reference/README.md), and the Panda's
//! reduction matches the reference values.
//!
//! Not here: bad input (robot_bad.rs), unusual valid input
//! (robot_unusual.rs) and the cross-checks of the reduction against
//! unreduced models (robot_reduction.rs).

use std::path::Path;

use jointgen::robot::{self, FsFiles, JointKind, Mat3, Robot, Vec3};

fn load(path: &str) -> Robot {
    match robot::load(Path::new(path), &FsFiles) {
        Ok(r) => r,
        Err(e) => panic!("{path} does not load:\n{e}"),
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn assert_vec(what: &str, got: &Vec3, want: &Vec3, tol: f64) {
    assert!(
        got.iter().zip(want).all(|(a, b)| close(*a, *b, tol)),
        "{what}: got {got:?}, want {want:?}"
    );
}

fn assert_mat(what: &str, got: &Mat3, want: &Mat3, tol: f64) {
    for (g, w) in got.iter().zip(want) {
        assert_vec(what, g, w, tol);
    }
}

const I3: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

#[test]
fn every_shipped_robot_loads() {
    let mut count = 0;
    for entry in std::fs::read_dir("../robots").expect("robots/ exists") {
        let path = entry.expect("readable entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let r = load(&path.to_string_lossy());
            assert_eq!(
                Some(r.name.as_str()),
                path.file_stem().and_then(|s| s.to_str())
            );
            assert!(r.dof() >= 1);
            assert_eq!(r.inputs.first(), Some(&path));
            count += 1;
        }
    }
    assert!(
        count >= 4,
        "expected spong1, planar2, planar3, panda; found {count} files"
    );
}

/// A planar joint of the reference table: placement, axis z, body.
fn check_planar_joint(
    r: &Robot,
    i: usize,
    name: &str,
    parent: Option<usize>,
    at: f64,
    body: (f64, f64, f64),
) {
    let j = &r.joints[i];
    assert_eq!(j.name, name);
    assert_eq!(j.kind, JointKind::Revolute);
    assert_eq!(j.parent, parent);
    assert_mat(name, &j.placement.rotation, &I3, 1e-15);
    assert_vec(name, &j.placement.translation, &[at, 0.0, 0.0], 1e-15);
    assert_vec(name, &j.axis, &[0.0, 0.0, 1.0], 1e-15);
    let (mass, com_x, izz) = body;
    assert!(close(j.body.mass, mass, 1e-15), "{name} mass");
    assert_vec(name, &j.body.com, &[com_x, 0.0, 0.0], 1e-15);
    assert!(close(j.body.inertia[2][2], izz, 1e-15), "{name} izz");
    assert!(
        close(j.body.inertia[0][0], j.body.inertia[1][1], 1e-15),
        "{name} ixx = iyy"
    );
    assert!(j.merged_links.is_empty());
    assert!(
        close(j.limits.lower, -std::f64::consts::PI, 0.0)
            && close(j.limits.upper, std::f64::consts::PI, 0.0)
    );
}

#[test]
fn spong1_matches_the_reference_table() {
    let r = load("../robots/spong1.toml");
    assert_eq!(r.dof(), 1);
    assert_vec("gravity", &r.gravity, &[0.0, -9.81, 0.0], 0.0);
    check_planar_joint(&r, 0, "joint", None, 0.0, (1.0, 0.5, 0.1));
    let d = r.joints[0].drive;
    let got = [
        d.stiffness,
        d.motor_inertia,
        d.motor_damping,
        d.time_constant,
        d.gain,
    ];
    assert_eq!(got, [100.0, 0.05, 0.1, 0.01, 1.0]);
    // STYLE.md's analytic case: M = m com_x^2 + izz = 0.35.
    let b = r.joints[0].body;
    assert!(close(
        b.mass * b.com[0] * b.com[0] + b.inertia[2][2],
        0.35,
        1e-15
    ));
    assert!(r.warnings.is_empty());
}

#[test]
fn planar2_matches_the_reference_table_and_ships_the_stable_tuning() {
    use jointgen::robot::{ControllerSpec, PoleSpec};
    let r = load("../robots/planar2.toml");
    assert_eq!(r.dof(), 2);
    check_planar_joint(&r, 0, "shoulder", None, 0.0, (2.0, 0.25, 0.05));
    check_planar_joint(&r, 1, "elbow", Some(0), 0.5, (1.0, 0.2, 0.02));
    let drives: Vec<[f64; 5]> = r
        .joints
        .iter()
        .map(|j| {
            let d = j.drive;
            [
                d.stiffness,
                d.motor_inertia,
                d.motor_damping,
                d.time_constant,
                d.gain,
            ]
        })
        .collect();
    assert_eq!(
        drives,
        vec![
            [200.0, 0.08, 0.2, 0.005, 2.0],
            [150.0, 0.04, 0.1, 0.005, 1.5]
        ]
    );

    let fold = |n: usize, s: f64| PoleSpec::List(vec![[s, 0.0]; n]);
    let ind = &r.design.independent;
    let m0: Vec<f64> = ind
        .axes
        .iter()
        .map(|a| a.m0.as_ref().map_or(f64::NAN, |s| s.value))
        .collect();
    assert_eq!(m0, vec![0.6448, 0.0600]);
    // the tuning `jointgen tune` found for the motor side at delay = Ts
    // within the command-noise bound (robots/planar2.toml, "Sensing")
    for (axis, (controller, observer, reference)) in ind
        .axes
        .iter()
        .zip([(-17.8, -446.0, -44.5), (-48.8, -470.0, -122.0)])
    {
        assert_eq!(
            axis.controller.as_ref().map(|s| &s.value),
            Some(&ControllerSpec::Place(fold(5, controller)))
        );
        assert_eq!(
            axis.observer_poles.as_ref().map(|s| &s.value),
            Some(&fold(6, observer))
        );
        assert_eq!(
            axis.reference_poles.as_ref().map(|s| &s.value),
            Some(&fold(6, reference))
        );
    }
    // the real-loop data: limits 2.7x the reference study's peak |u|, a
    // 2^20-count link encoder and a 2^14 x 100-count motor encoder, the
    // observers on the motor encoder, one period of delay
    let encoder = |counts: f64| 2.0 * std::f64::consts::PI / counts;
    for (j, limit) in r.joints.iter().zip([45.0, 10.0]) {
        let d = &j.drive;
        assert_eq!(d.voltage_limit, Some(limit));
        assert_eq!(d.measured, jointgen::robot::Measured::Motor);
        let link = d.sensors.link.expect("link encoder");
        let motor = d.sensors.motor.expect("motor encoder");
        // as written to 4 digits: relative 1e-3
        assert!(
            close(link.resolution / encoder(1048576.0), 1.0, 1e-3),
            "{link:?}"
        );
        assert!(
            close(motor.resolution / encoder(1638400.0), 1.0, 1e-3),
            "{motor:?}"
        );
        assert!(d.sensors.torque.is_none() && d.sensors.motor_torque.is_none());
    }
    assert!(close(r.design.delay, 0.001, 0.0));
    let origin = &ind.axes[1].observer_poles.as_ref().map(|s| s.at.clone());
    let origin = origin.as_ref().expect("set");
    assert_eq!(
        origin.field,
        "design.independent.joint.elbow.observer_poles"
    );
    assert_eq!(origin.file, Path::new("../robots/planar2.toml"));
    assert!(origin.position.is_some());
    for p in &r.design.exact_linearization.poles {
        assert_eq!(p.as_ref().map(|s| &s.value), Some(&fold(5, -60.0)));
    }
    assert!(close(r.design.sample_time, 0.001, 0.0));
}

#[test]
fn planar3_matches_the_reference_table() {
    let r = load("../robots/planar3.toml");
    assert_eq!(r.dof(), 3);
    check_planar_joint(&r, 0, "shoulder", None, 0.0, (2.0, 0.25, 0.05));
    check_planar_joint(&r, 1, "elbow", Some(0), 0.5, (1.0, 0.2, 0.02));
    check_planar_joint(&r, 2, "wrist", Some(1), 0.4, (0.5, 0.15, 0.01));
    let d = r.joints[2].drive;
    assert_eq!(
        [
            d.stiffness,
            d.motor_inertia,
            d.motor_damping,
            d.time_constant,
            d.gain
        ],
        [100.0, 0.02, 0.05, 0.005, 1.0]
    );
    // planar3 ships the per-joint tuning of `jointgen tune` (controller and
    // observer poles per joint) with m0 left to the workspace mean and the
    // exact-linearization poles to their default.
    assert!(r.design.independent.axes.iter().all(|a| a.m0.is_none()
        && a.controller.is_some()
        && a.observer_poles.is_some()
        && a.reference_poles.is_some()));
    assert!(
        r.design
            .exact_linearization
            .poles
            .iter()
            .all(Option::is_none)
    );
}

#[test]
fn panda_reduction_matches_the_reference_values() {
    let r = load("../robots/panda.toml");
    let names: Vec<&str> = r.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "panda_joint1",
            "panda_joint2",
            "panda_joint3",
            "panda_joint4",
            "panda_joint5",
            "panda_joint6",
            "panda_joint7"
        ]
    );
    assert_eq!(
        r.inputs,
        [
            Path::new("../robots/panda.toml"),
            Path::new("../robots/panda.urdf")
        ]
    );
    assert_vec("gravity", &r.gravity, &[0.0, 0.0, -9.81], 0.0);
    for (i, j) in r.joints.iter().enumerate() {
        assert_eq!(j.parent, i.checked_sub(1), "{} is a chain", j.name);
        // Zero friction everywhere, overriding the URDF's damping="0.003".
        assert_eq!(
            (j.friction.viscous, j.friction.coulomb),
            (0.0, 0.0),
            "{}",
            j.name
        );
    }
    let total: f64 = r.joints.iter().map(|j| j.body.mass).sum();
    assert!(close(total, 16.822132, 1e-6), "total moving mass {total}");

    let j7 = &r.joints[6];
    assert!(
        close(j7.body.mass, 1.495522, 1e-6),
        "link-7 body mass {}",
        j7.body.mass
    );
    assert_vec(
        "link-7 body COM",
        &j7.body.com,
        &[0.0017209, 0.0013604, 0.1004853],
        1e-6,
    );
    assert_eq!(j7.link, "panda_link7");
    assert_eq!(
        j7.merged_links,
        [
            "panda_link8",
            "panda_hand",
            "panda_hand_tcp",
            "panda_leftfinger",
            "panda_rightfinger"
        ]
    );

    // Joint 1 hangs from the base (panda_link0, which does not move) 0.333 m up.
    assert_vec(
        "joint 1",
        &r.joints[0].placement.translation,
        &[0.0, 0.0, 0.333],
        1e-15,
    );
    assert_mat("joint 1", &r.joints[0].placement.rotation, &I3, 1e-15);
    // Joint 4's URDF limits.
    assert!(
        close(r.joints[3].limits.lower, -3.0718, 0.0)
            && close(r.joints[3].limits.upper, -0.0698, 0.0)
    );
    // Drives of the reference table.
    let k: Vec<f64> = r.joints.iter().map(|j| j.drive.stiffness).collect();
    assert_eq!(k, [4000.0, 4000.0, 4000.0, 4000.0, 1500.0, 1500.0, 1500.0]);
    let g: Vec<f64> = r.joints.iter().map(|j| j.drive.gain).collect();
    assert_eq!(g, [20.0, 20.0, 20.0, 20.0, 8.0, 8.0, 8.0]);
}

#[test]
fn panda_warnings() {
    let r = load("../robots/panda.toml");
    let text: Vec<String> = r.warnings.iter().map(ToString::to_string).collect();
    jointgen_tests::snapshot_settings("")
        .bind(|| insta::assert_snapshot!("robot_load__panda_warnings", text.join("\n")));
}
