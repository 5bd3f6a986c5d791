//! Dynamics against the reference data for the planar arms (built by hand
//! here, independent of the description parser), and internal consistency.

use serde_json::Value;

use super::ExactLinearization;
use crate::robot::*;

/// A planar arm of the reference README: (joint x-offset, mass, com_x, izz, ixx=iyy).
fn planar(name: &str, links: &[(f64, f64, f64, f64, f64)], drives: &[[f64; 5]]) -> Robot {
    let joints = links
        .iter()
        .zip(drives)
        .enumerate()
        .map(|(i, (&(off, mass, cx, izz, ixy), d))| Joint {
            name: format!("joint{}", i + 1),
            kind: JointKind::Revolute,
            parent: if i == 0 { None } else { Some(i - 1) },
            placement: Placement {
                rotation: Placement::IDENTITY.rotation,
                translation: [off, 0.0, 0.0],
            },
            axis: [0.0, 0.0, 1.0],
            limits: Limits {
                lower: -std::f64::consts::PI,
                upper: std::f64::consts::PI,
            },
            body: Inertia {
                mass,
                com: [cx, 0.0, 0.0],
                inertia: [[ixy, 0.0, 0.0], [0.0, ixy, 0.0], [0.0, 0.0, izz]],
            },
            link: format!("link{}", i + 1),
            merged_links: vec![],
            drive: Drive {
                stiffness: d[0],
                motor_inertia: d[1],
                motor_damping: d[2],
                time_constant: d[3],
                gain: d[4],
                voltage_limit: None,
                measured: Measured::Link,
                sensors: Default::default(),
            },
            friction: Friction::default(),
        })
        .collect();
    Robot {
        name: name.into(),
        description: format!("{name}.toml").into(),
        inputs: vec![],
        gravity: [0.0, -9.81, 0.0],
        joints,
        emit: Default::default(),
        design: DesignSettings {
            sample_time: 0.001,
            sample_time_at: None,
            delay: 0.0,
            delay_at: None,
            exact_linearization: ExactLinearizationSettings::default(),
            independent: IndependentSettings::default(),
        },
        warnings: vec![],
    }
}

pub(crate) fn reference_robot(name: &str) -> Robot {
    let l1 = (0.0, 2.0, 0.25, 0.05, 0.03);
    let l2 = (0.5, 1.0, 0.2, 0.02, 0.012);
    let l3 = (0.4, 0.5, 0.15, 0.01, 0.006);
    let d1 = [200.0, 0.08, 0.2, 0.005, 2.0];
    let d2 = [150.0, 0.04, 0.1, 0.005, 1.5];
    let d3 = [100.0, 0.02, 0.05, 0.005, 1.0];
    match name {
        "spong1" => planar(
            name,
            &[(0.0, 1.0, 0.5, 0.1, 0.06)],
            &[[100.0, 0.05, 0.1, 0.01, 1.0]],
        ),
        "planar2" => planar(name, &[l1, l2], &[d1, d2]),
        "planar3" => planar(name, &[l1, l2, l3], &[d1, d2, d3]),
        _ => unreachable!(),
    }
}

fn flat(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flat).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        _ => panic!("not numeric"),
    }
}

/// max|x - ref| <= rtol * max(max|ref|, 1) (reference README).
fn close(got: &[f64], want: &[f64], rtol: f64) -> Result<(), String> {
    assert_eq!(got.len(), want.len());
    let scale = want.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let err = got
        .iter()
        .zip(want)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    if err <= rtol * scale {
        Ok(())
    } else {
        Err(format!("error {err:e} > {rtol:e} * {scale:e}"))
    }
}

fn check_against_reference(name: &str) {
    let robot = reference_robot(name);
    let el = ExactLinearization::new(&robot).unwrap();
    let path = format!("../tests/data/reference/dynamics/ref_{name}.json");
    let data: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let n = el.n;
    for (si, s) in data["samples"].as_array().unwrap().iter().enumerate() {
        let mut vars = flat(&s["x"]);
        vars.extend(flat(&s["v"]));
        let quantities: Vec<(&str, Vec<super::super::sym::Id>, f64)> = vec![
            (
                "M",
                el.mass_matrix.iter().flatten().copied().collect(),
                1e-10,
            ),
            ("h", el.bias.clone(), 1e-10),
            ("qdd", el.qdd.clone(), 1e-10),
            ("q3", el.q3.clone(), 1e-8),
            ("q4", el.q4.clone(), 1e-8),
            ("a4", el.a4.clone(), 1e-8),
            ("a5", el.a5.clone(), 1e-8),
            ("a6", el.a6.clone(), 1e-8),
            ("Bd", el.bd.iter().flatten().copied().collect(), 1e-8),
            ("u", el.u.clone(), 1e-8),
        ];
        for (key, ids, rtol) in quantities {
            let got = el.graph.eval(&ids, &vars);
            let want = flat(&s[key]);
            if let Err(e) = close(&got, &want, rtol) {
                panic!("{name} sample {si} {key}: {e}\n got {got:?}\nwant {want:?}");
            }
        }
        let _ = n;
    }
}

#[test]
fn spong1_matches_reference() {
    check_against_reference("spong1");
}

#[test]
fn planar2_matches_reference() {
    check_against_reference("planar2");
}

#[test]
fn planar3_matches_reference() {
    check_against_reference("planar3");
}

/// spong1 has a closed form: one link (m = 1, c = 0.5, izz = 0.1) about a
/// vertical-plane axis, M = izz + m c^2 = 0.35, h = m g c cos q, so every
/// derivative of the chain can be written by hand.
#[test]
fn spong1_matches_its_closed_form() {
    let robot = reference_robot("spong1");
    let el = ExactLinearization::new(&robot).unwrap();
    let (kk, jj, dd, tt, gg) = (100.0, 0.05, 0.1, 0.01, 1.0);
    let (mm, mgc) = (0.35, 9.81 * 0.5);
    let mut worst = 0.0f64;
    for k in 0..50 {
        let f = k as f64;
        let (q, qd, p, pd, m, v) = (
            (0.37 * f).sin() * 1.5,
            (0.91 * f).cos(),
            (0.37 * f).sin() * 1.5 + 0.01 * (1.3 * f).sin(),
            (0.53 * f).sin(),
            10.0 * (0.29 * f).cos(),
            5.0 * (0.71 * f).sin(),
        );
        let (s, c) = (q.sin(), q.cos());
        let h = mgc * c;
        let qdd = (kk * (p - q) - h) / mm;
        let q3 = (kk * (pd - qd) + mgc * s * qd) / mm;
        let pdd = (m - dd * pd + kk * (q - p)) / jj;
        let q4 = (kk * (pdd - qdd) + mgc * (c * qd * qd + s * qdd)) / mm;
        let p3 = (-m / tt - dd * pdd + kk * (qd - pd)) / jj;
        let a6 = (kk * (p3 - q3) + mgc * (-s * qd.powi(3) + 3.0 * c * qd * qdd + s * q3)) / mm;
        let bd = kk * gg / (jj * tt * mm);
        let u = (v - a6) / bd;
        let got = el.graph.eval(
            &[
                el.mass_matrix[0][0],
                el.bias[0],
                el.qdd[0],
                el.q3[0],
                el.q4[0],
                el.a6[0],
                el.bd[0][0],
                el.u[0],
            ],
            &[q, qd, p, pd, m, v],
        );
        for (g, w) in got.iter().zip([mm, h, qdd, q3, q4, a6, bd, u]) {
            worst = worst.max((g - w).abs() / w.abs().max(1.0));
        }
    }
    // the hand-written chain and the graph round differently: 1e-12 relative
    // leaves room for the cancellations in a6 (|a6| ~ 1e5 here)
    assert!(worst < 1e-12, "worst relative deviation {worst:e}");
}
