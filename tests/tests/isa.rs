//! The two instruction-set copies of every graph function
//! (`jointgen_runtime::isa::dispatch`: the body compiled for AVX2 + FMA
//! where the CPU has them, the baseline copy otherwise) each agree with the
//! reference data, element by element, at every reference state; and the
//! switch between them does switch the code that runs.
//!
//! Its own test binary: it flips the process-wide `isa::force_baseline`,
//! which changes, in their last bits, the results every other test of a
//! process sees.

use jointgen_generated::robots;
use jointgen_runtime::{RobotModel, RobotVisitor, isa};
use jointgen_tests::{flat, read_json, reference_path, rows, state, svec};

/// Every output of the graph functions at reference sample `s`, under the
/// reference file's keys.
fn outputs<const N: usize, R: RobotModel<N>>(
    s: &serde_json::Value,
) -> Vec<(&'static str, Vec<f64>)> {
    let x = state::<N>(s);
    let v = svec::<N>(&s["v"]);
    let (m, h) = R::dynamics(&x.q, &x.qd).unwrap();
    let t = R::terms(&x).unwrap();
    let u = R::control(&x, &v).unwrap();
    let (a6, bd) = R::a6_bd(&x).unwrap();
    vec![
        ("M", rows(&m)),
        ("h", h.iter().copied().collect()),
        ("q4", t.q4.iter().copied().collect()),
        ("a6", t.a6.iter().copied().collect()),
        ("Bd", rows(&t.bd)),
        ("u", u.iter().copied().collect()),
        ("a6", a6.iter().copied().collect()),
        ("Bd", rows(&bd)),
    ]
}

/// Per robot: the worst element-wise error / bound of each copy (the bound
/// of `generated::reference`'s element-wise test: 1e-10 relative, a floor
/// of 1e-13 of the key's largest entry), the failures, and whether any
/// output of the two copies differs.
struct BothCopies;

impl RobotVisitor for BothCopies {
    type Output = ([f64; 2], Vec<String>, bool);

    fn visit<const N: usize, R: RobotModel<N>>(self) -> Self::Output {
        let data = read_json(&reference_path(&format!("dynamics/ref_{}.json", R::NAME)));
        let mut worst = [0.0f64; 2];
        let mut failures = Vec::new();
        let mut differ = false;
        for (k, s) in data["samples"].as_array().unwrap().iter().enumerate() {
            isa::force_baseline(true);
            let baseline = outputs::<N, R>(s);
            isa::force_baseline(false);
            let chosen = outputs::<N, R>(s);
            for (copy, got) in [&baseline, &chosen].into_iter().enumerate() {
                for (key, values) in got {
                    let want = flat(&s[*key]);
                    let scale = want.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                    for (i, (a, b)) in values.iter().zip(&want).enumerate() {
                        let bound = 1e-10 * b.abs() + 1e-13 * scale;
                        let r = (a - b).abs() / bound.max(f64::MIN_POSITIVE);
                        worst[copy] = worst[copy].max(r);
                        if r.is_nan() || r > 1.0 {
                            failures.push(format!(
                                "{} copy {copy} sample {k} {key}[{i}]: {a} vs {b}",
                                R::NAME
                            ));
                        }
                    }
                }
            }
            // bitwise: is this the same machine code or not
            differ |= baseline
                .iter()
                .zip(&chosen)
                .any(|((_, a), (_, b))| a.iter().zip(b).any(|(x, y)| x.to_bits() != y.to_bits()));
        }
        (worst, failures, differ)
    }
}

#[test]
fn both_instruction_set_copies_match_reference_data() {
    let fused = isa::fused_copy_runs();
    eprintln!("the AVX2 + FMA copy runs here: {fused}");
    let mut failures = Vec::new();
    for name in ["spong1", "planar2", "planar3", "panda"] {
        let (worst, f, differ) = robots::dispatch(name, BothCopies).unwrap();
        eprintln!(
            "{name}: worst element-wise error / bound, baseline copy {:.3e}, chosen copy {:.3e}; outputs differ: {differ}",
            worst[0], worst[1]
        );
        failures.extend(f);
        // panda's control law alone fuses thousands of products: with the
        // FMA copy running, some output must round differently
        if fused && name == "panda" {
            assert!(
                differ,
                "force_baseline changed no result: the switch does not switch"
            );
        }
        if !fused {
            assert!(!differ, "{name}: one copy only, yet the results differ");
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
