//! The JSON contract of `jointgen design --json` (DESIGN.md §5): keys,
//! shapes, null for uncomputable entries, the exact-linearization gains;
//! the readable check table (snapshot); and determinism: two runs give the
//! same bytes, and the emitted constants have fixed bit patterns (they are
//! computed with scalar IEEE kernels and `libm`, never with faer's
//! run-time-dispatched SIMD, so the same bits come out on every CPU).

use std::collections::BTreeSet;

use jointgen::design::{AxisGains, design, render_checks};
use jointgen::robot::{CoupledCheckMode, PoleSpec};
use jointgen_tests::design::*;
use serde_json::Value;

fn planar2_readme() -> (jointgen::robot::Robot, jointgen::dynamics::WorkspaceFacts) {
    let axes = vec![
        axis_settings(
            Some(0.6448),
            repeated(-40.0, 5),
            repeated(-800.0, 6),
            repeated(-400.0, 6),
        ),
        axis_settings(
            Some(0.0600),
            repeated(-40.0, 5),
            repeated(-300.0, 6),
            repeated(-400.0, 6),
        ),
    ];
    let mut robot = two_joint_robot(
        [
            drive(200.0, 0.08, 0.2, 0.005, 2.0),
            drive(150.0, 0.04, 0.1, 0.005, 1.5),
        ],
        axes,
        1e-3,
        CoupledCheckMode::Error,
    );
    robot.design.exact_linearization.poles = vec![
        Some(setting(
            repeated(-40.0, 5),
            "design.exact_linearization.poles",
        )),
        None,
    ];
    (robot, PLANAR2.facts(16))
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object().expect("object").keys().cloned().collect()
}

fn set(list: &[&str]) -> BTreeSet<String> {
    list.iter().map(|s| s.to_string()).collect()
}

fn shape(v: &Value) -> (usize, usize) {
    let rows = v.as_array().expect("rows");
    (rows.len(), rows[0].as_array().expect("row").len())
}

#[test]
fn keys_and_shapes_follow_the_contract() {
    let (robot, facts) = planar2_readme();
    let d = design(&robot, &facts).expect("design");
    let j = d.to_json();
    assert_eq!(
        keys(&j),
        set(&["axes", "exact_linearization", "coupled", "checks"])
    );
    assert_eq!(
        keys(&j["coupled"]),
        set(&["spectral_radius", "worst_sample", "delay", "u_noise_rms"])
    );
    assert_eq!(j["coupled"]["delay"].as_f64(), Some(0.0));
    // the robot declares no sensors: no command-noise figure
    assert!(j["coupled"]["u_noise_rms"].is_null());
    assert_eq!(
        keys(&j["exact_linearization"]),
        set(&["k", "poles", "estimator", "lookahead", "coupled"])
    );
    // lookahead in seconds (this description sets none)
    let lookahead = j["exact_linearization"]["lookahead"].as_f64();
    assert!(lookahead.is_some_and(|s| s.abs() < 1e-300), "{lookahead:?}");
    // exact linearization on the estimator, closed at every sample
    let el = &j["exact_linearization"]["coupled"];
    assert_eq!(
        keys(el),
        set(&[
            "spectral_radius",
            "worst_sample",
            "slowest_decay",
            "estimator_steps"
        ])
    );
    let rho = el["spectral_radius"].as_f64().expect("radius");
    let decay = el["slowest_decay"].as_f64().expect("decay");
    let ts = robot.design.sample_time;
    assert!(rho > 0.0 && rho < 1.0, "{rho}");
    assert!(
        (decay + rho.ln() / ts).abs() <= 1e-12 * decay.abs(),
        "{decay} vs {rho}"
    );
    assert_eq!(el["worst_sample"].as_array().map(Vec::len), Some(2));
    assert_eq!(el["estimator_steps"].as_u64(), Some(1));
    // the state estimator: per joint a 5 x 4 gain, the signals, the radius
    let est = j["exact_linearization"]["estimator"]
        .as_array()
        .expect("array");
    assert_eq!(est.len(), 2);
    for e in est {
        assert_eq!(keys(e), set(&["gain", "signals", "radius"]));
        let rows = e["gain"].as_array().expect("rows");
        assert_eq!(rows.len(), 5);
        assert!(rows.iter().all(|r| r.as_array().map(Vec::len) == Some(4)));
        // no sensors declared: the measured (link) position only
        assert_eq!(e["signals"], serde_json::json!(["link"]));
        let radius = e["radius"].as_f64().expect("radius");
        assert!(radius > 0.0 && radius < 1.0, "{radius}");
    }
    let axis_keys = [
        "joint",
        "M0",
        "measured",
        "A",
        "B",
        "N",
        "C",
        "controller",
        "controller_domain",
        "Kx",
        "Lx",
        "Lw",
        "Lw2",
        "Kw1",
        "Kw2",
        "X",
        "discrete",
        "eig41",
        "eig41_discrete",
        "reverse_linearization",
    ];
    for (i, a) in j["axes"].as_array().expect("axes").iter().enumerate() {
        assert_eq!(keys(a), set(&axis_keys), "axis {i}");
        // an extension of DESIGN.md §5: where K_x was designed (default)
        assert_eq!(a["controller_domain"], "continuous", "axis {i}");
        assert_eq!(
            keys(&a["discrete"]),
            set(&[
                "Ts", "Phi", "Gamma", "Phi_e", "Gamma_e", "Le", "Phi_r", "Lr"
            ])
        );
        assert_eq!(keys(&a["reverse_linearization"]), set(&["L", "Kx"]));
        for (k, s) in [
            ("A", (5, 5)),
            ("B", (5, 1)),
            ("N", (5, 1)),
            ("C", (1, 5)),
            ("Kx", (1, 5)),
            ("Lx", (5, 1)),
            ("Lw", (1, 1)),
            ("Lw2", (6, 1)),
            ("Kw1", (1, 1)),
            ("Kw2", (1, 6)),
            ("X", (5, 7)),
        ] {
            assert_eq!(shape(&a[k]), s, "axis {i} {k}");
        }
        for (k, s) in [
            ("Phi", (5, 5)),
            ("Gamma", (5, 1)),
            ("Phi_e", (6, 6)),
            ("Gamma_e", (6, 1)),
            ("Le", (6, 1)),
            ("Phi_r", (6, 6)),
            ("Lr", (6, 1)),
        ] {
            assert_eq!(shape(&a["discrete"][k]), s, "axis {i} discrete {k}");
        }
        assert_eq!(a["eig41"].as_array().expect("eig41").len(), 11);
        assert_eq!(
            a["eig41_discrete"]
                .as_array()
                .expect("eig41_discrete")
                .len(),
            11
        );
        assert_eq!(a["measured"], "link");
        assert_eq!(a["controller"], "place");
    }
    assert_eq!(j["axes"][0]["joint"], "shoulder");
    assert_eq!(j["axes"][1]["M0"], 0.06);
    for c in j["checks"].as_array().expect("checks") {
        assert_eq!(
            keys(c),
            set(&["axis", "variant", "condition", "holds", "fatal", "detail"])
        );
    }
    // (s + 40)^5: k = [40^5, 5 40^4, 10 40^3, 10 40^2, 5 40] (exact in binary).
    assert_eq!(
        j["exact_linearization"]["k"][0],
        serde_json::json!([102400000.0, 12800000.0, 640000.0, 16000.0, 200.0])
    );
    // Default for the elbow: Butterworth of radius min(w, 0.1/Ts) = 79.06.
    let k1: Vec<f64> = j["exact_linearization"]["k"][1]
        .as_array()
        .expect("k")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect();
    let w = (150.0f64 * (1.0 / 0.06 + 1.0 / 0.04)).sqrt();
    // For a Butterworth polynomial k0 = w^5 (rounding of a product of 5).
    assert!((k1[0] / w.powi(5) - 1.0).abs() < 1e-13);
    // The discrete eigenvalues of each axis include exp(s Ts) of its
    // observer poles: 6-fold -800 -> 0.449.
    let z = (-0.8f64).exp();
    let hits = j["axes"][0]["eig41_discrete"]
        .as_array()
        .expect("eig")
        .iter()
        .filter(|p| (p[0].as_f64().expect("re") - z).hypot(p[1].as_f64().expect("im")) < 0.03)
        .count();
    // A 6-fold pole splits by (backward error)^(1/6): ~1e-2 here.
    assert_eq!(hits, 6);
}

#[test]
fn uncomputable_entries_are_null() {
    let (robot, facts) = planar2_readme();
    let mut d = design(&robot, &facts).expect("design");
    d.axes[0].Kx = None;
    d.axes[0].discrete.Le = None;
    d.coupled.spectral_radius = None;
    let j = d.to_json();
    assert!(j["axes"][0]["Kx"].is_null());
    assert!(j["axes"][0]["discrete"]["Le"].is_null());
    assert!(j["coupled"]["spectral_radius"].is_null());
}

#[test]
fn emitter_arrays_match_the_json() {
    let (robot, facts) = planar2_readme();
    let d = design(&robot, &facts).expect("design");
    let j = d.to_json();
    for i in 0..2 {
        let g: &AxisGains = d.axis_gains(i).expect("complete axis");
        let a = &j["axes"][i];
        assert_eq!(g.kx.to_vec(), mat(&a["Kx"]).as_slice().to_vec());
        assert_eq!(g.kw2.to_vec(), mat(&a["Kw2"]).as_slice().to_vec());
        assert_eq!(g.le.to_vec(), mat(&a["discrete"]["Le"]).as_slice().to_vec());
        assert_eq!(g.lr.to_vec(), mat(&a["discrete"]["Lr"]).as_slice().to_vec());
        assert_eq!(
            g.phi_e.iter().flatten().copied().collect::<Vec<_>>(),
            mat(&a["discrete"]["Phi_e"]).as_slice().to_vec()
        );
        assert_eq!(g.c, [1.0, 0.0, 0.0, 0.0, 0.0]);
        let rl = g.reverse.as_ref().expect("reverse linearization");
        assert_eq!(
            rl.l.to_vec(),
            mat(&a["reverse_linearization"]["L"]).as_slice().to_vec()
        );
    }
}

/// FNV-1a over the bit patterns of every emitted constant of an axis.
fn fingerprint(g: &AxisGains) -> u64 {
    let mut vals: Vec<f64> = vec![g.ts, g.kw1];
    vals.extend(g.c);
    vals.extend(g.kx);
    vals.extend(g.kw2);
    vals.extend(g.x.iter().flatten());
    vals.extend(g.phi_e.iter().flatten());
    vals.extend(g.gamma_e);
    vals.extend(g.le);
    vals.extend(g.phi_r.iter().flatten());
    vals.extend(g.lr);
    if let Some(r) = &g.reverse {
        vals.extend(r.kx);
        vals.extend(r.kw2);
        vals.extend(r.l);
        vals.extend(r.phi_e.iter().flatten());
        vals.extend(r.gamma_e);
        vals.extend(r.le);
    }
    let mut h: u64 = 0xcbf29ce484222325;
    for v in vals {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x100000001b3);
        }
    }
    h
}

#[test]
fn emitted_constants_are_bit_reproducible() {
    let (robot, facts) = planar2_readme();
    let a = design(&robot, &facts).expect("design");
    let b = design(&robot, &facts).expect("design");
    assert_eq!(a.to_json().to_string(), b.to_json().to_string());
    let prints: Vec<u64> = (0..2)
        .map(|i| fingerprint(a.axis_gains(i).expect("gains")))
        .collect();
    eprintln!("fingerprints {prints:#018x?}");
    // Golden bit patterns: a change here means the emitted constants
    // changed (an algorithm or summation order changed, or a
    // platform-dependent kernel crept in). Recompute deliberately.
    assert_eq!(prints, GOLDEN);
    // One value spelled out: K_x[0] of the shoulder.
    assert_eq!(a.axis_gains(0).expect("gains").kx[0].to_bits(), GOLDEN_KX0);
}

const GOLDEN: [u64; 2] = [0xfafd_d14e_ca13_b202, 0xf358_b05b_ea3a_065e];
const GOLDEN_KX0: u64 = 0x4048_979c_a4d3_1d53;

#[test]
fn check_table_snapshot() {
    let (robot, facts) = planar2_readme();
    let d = design(&robot, &facts).expect("design");
    jointgen_tests::snapshot_settings("").bind(|| {
        insta::assert_snapshot!(
            "design_json__check_table_snapshot",
            render_checks(&d.checks)
        )
    });
}

#[test]
fn butterworth_settings_are_used() {
    let (mut robot, facts) = planar2_readme();
    robot.design.independent.axes[0].observer_poles =
        Some(setting(PoleSpec::Butterworth { radius: 300.0 }, "x"));
    let d = design(&robot, &facts).expect("design");
    let ev = d.axes[0].eig41.as_ref().expect("eig41");
    // The observer's Butterworth poles appear in eig41 (radius 300).
    let n300 = ev
        .iter()
        .filter(|p| ((p[0] * p[0] + p[1] * p[1]).sqrt() - 300.0).abs() < 1e-6 * 300.0)
        .count();
    assert_eq!(n300, 6);
}
