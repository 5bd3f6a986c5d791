//! A study, not a feature (compiled only in tests): exact linearization on
//! the state estimator ([`super::el_loop`]) at other sample times, with
//! (8)'s gains placed on each uncoupled axis's ZOH model, and on changed
//! plants. docs/design.md, "Exact linearization in the coupled check",
//! gives the figures; `cargo test --release -p jointgen --lib el_study --
//! --ignored --nocapture` prints them again.

use super::axis::AxisModel;
use super::coupling_study::{SINGLE_CHANGES, arm_at, drives_of, radius, setup, variants_of, worst};
use super::dense::{Lu, Mat};

/// The exact-linearization gains k (v = -k z) that make the sampled,
/// uncoupled axis at M0 have the poles exp(s Ts): the discrete K_x placed
/// on its ZOH model, carried back through the linearised law
/// `u = (Fz - Fv k) Z x` (Z: z of x on the axis model).
fn el_gains_discrete(model: &AxisModel, poles: &super::poles::PoleSet, ts: f64) -> Vec<f64> {
    let kd =
        super::axis::design_kx_discrete(model, &super::axis::KxDesign::Place(poles.clone()), ts)
            .expect("discrete placement");
    let one = vec![vec![model.params.m0]];
    let zero = vec![vec![0.0]];
    let dec = super::el_loop::InverseDynamics::at_rest(&one, &zero, &zero, &[model.into()]);
    let a = model.a();
    let mut z = Mat::zeros(5, 5);
    let mut pow = Mat::identity(5);
    for k in 0..5 {
        z.set_block(k, 0, &pow.block(0, 0, 1, 5));
        pow = pow.mul(&a);
    }
    let zinv = Lu::new(&z).solve(&Mat::identity(5));
    let k = dec.fz.add(&kd.mul(&zinv)).scale(1.0 / dec.fv[(0, 0)]);
    (0..5).map(|j| k[(0, j)]).collect()
}

/// Exact linearization on the state estimator (`el_loop`, what the design
/// reports) at the shipped sample times and shorter ones, with (8)'s gains
/// from the continuous poles and placed on each uncoupled axis's ZOH model.
#[test]
#[ignore]
fn exact_linearization_on_the_estimator_radii() {
    let cases: [(&str, Option<(f64, f64)>); 9] = [
        ("spong1", None),
        ("planar2", None),
        ("planar3", None),
        ("panda", None),
        ("panda", Some((5e-4, 5e-4))),
        ("panda", Some((2.5e-4, 2.5e-4))),
        ("kinova", None),
        ("kinova", Some((1.25e-4, 1.25e-4))),
        ("kinova", Some((2.5e-5, 2.5e-5))),
    ];
    for (name, timing) in cases {
        let st = setup(name, None, timing);
        let drives: Vec<_> = st
            .models
            .iter()
            .map(super::coupled::JointDrive::from)
            .collect();
        let noise = st.robot.design.exact_linearization.estimator.into();
        let gain: Vec<_> = st
            .models
            .iter()
            .zip(&st.robot.joints)
            .map(|(m, j)| {
                super::estimator::estimator_gain(m, &j.drive.sensors, st.sampling.ts, noise)
                    .expect("estimator gain")
                    .gain
            })
            .collect();
        for discrete in [false, true] {
            let k = st
                .models
                .iter()
                .zip(&st.el_poles)
                .map(|(m, p)| {
                    let p = p.as_ref().expect("exact-linearization poles");
                    let c = if discrete {
                        el_gains_discrete(m, p, st.sampling.ts)
                    } else {
                        p.char_poly()
                    };
                    [c[0], c[1], c[2], c[3], c[4]]
                })
                .collect();
            let law = super::el_loop::EstimatedLaw {
                k,
                gain: gain.clone(),
                steps: super::el_loop::ESTIMATOR_STEPS,
                lookahead: 0.0,
            };
            let r = worst(&st, |s| {
                let at = [
                    st.facts.mass_matrices[s].as_slice(),
                    st.facts.gravity_stiffness[s].as_slice(),
                    st.facts.velocity_damping[s].as_slice(),
                ];
                radius(
                    &super::el_loop::loop_matrix(at, at, (&drives, &drives), &law, st.sampling)
                        .expect("loop"),
                )
            });
            eprintln!("{name} Ts {} discrete (8) {discrete}: {r}", st.sampling.ts);
        }
    }
}

/// Exact linearization on the estimator with the nominal law on changed
/// plants (issue 13's box: J, G +-10 %, T x0.5 .. x2, K +-20 %, payload x2),
/// one factor at a time and the four J-G corners: panda at 1 ms and 0.5 ms,
/// and at 1 ms and kinova at its 0.25 ms with half a period of lookahead.
#[test]
#[ignore]
fn exact_linearization_on_changed_plants() {
    let cases = [
        ("panda", None, 0.0),
        ("panda", Some((5e-4, 5e-4)), 0.0),
        ("panda", None, 0.5),
        ("kinova", None, 0.5),
    ];
    for (name, timing, frac) in cases {
        let st = setup(name, None, timing);
        let drives = drives_of(&st, None);
        let shipped: Vec<_> = st.el_poles.iter().flatten().cloned().collect();
        let law = law_with(&st, &shipped, frac);
        let variants = variants_of(
            &st,
            &[&SINGLE_CHANGES[..], &["J=0.9..1.1,G=0.9..1.1"]].concat(),
        );
        for v in &variants {
            let plant_drives = drives_of(&st, Some(v));
            let r = worst(&st, |s| {
                radius(
                    &super::el_loop::loop_matrix(
                        arm_at(&st.facts, s),
                        arm_at(&v.facts, s),
                        (&drives, &plant_drives),
                        &law,
                        st.sampling,
                    )
                    .expect("loop"),
                )
            });
            eprintln!(
                "{name} Ts {} lookahead {frac} Ts {}: {r}",
                st.sampling.ts, v.label
            );
        }
    }
}

/// Control (6) at the flat state carried along the designed chain past the
/// instant u acts (`EstimatedLaw::lookahead`, `[design.exact_linearization]
/// lookahead`), the sampled-data correction of the held command: worst
/// radius against the lookahead in periods, every robot as described
/// otherwise (planar2's own lookahead replaced).
#[test]
#[ignore]
fn exact_linearization_with_lookahead() {
    let all: &[f64] = &[0.0, 0.25, 0.4, 0.5, 0.6, 0.75, 1.0];
    let fracs: [(&str, &[f64]); 5] = [
        ("spong1", all),
        ("planar2", all),
        ("planar3", all),
        ("panda", all),
        ("kinova", &[0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 1.0]),
    ];
    for (name, fr) in fracs {
        let st = setup(name, None, None);
        let drives = drives_of(&st, None);
        let shipped: Vec<_> = st.el_poles.iter().flatten().cloned().collect();
        for &frac in fr {
            let law = law_with(&st, &shipped, frac);
            let r = worst(&st, |s| {
                let at = arm_at(&st.facts, s);
                radius(
                    &super::el_loop::loop_matrix(at, at, (&drives, &drives), &law, st.sampling)
                        .expect("loop"),
                )
            });
            eprintln!("{name} lookahead {frac} Ts: {r}");
        }
    }
}

/// The worst radius over the samples of exact linearization on the
/// estimator with `law` on each plant (`None`: the nominal one), the
/// samples on the available cores.
fn worst_on_plants(
    st: &super::coupling_study::Setup,
    law: &super::el_loop::EstimatedLaw,
    plants: &[Option<&super::tune::PlantVariant>],
) -> Vec<f64> {
    let drives = drives_of(st, None);
    plants
        .iter()
        .map(|v| {
            let plant_drives = drives_of(st, *v);
            let facts = v.map_or(&st.facts, |v| &v.facts);
            let radii = super::coupled::map_on_cores(st.facts.mass_matrices.len(), 16, |s| {
                let m = super::el_loop::loop_matrix(
                    arm_at(&st.facts, s),
                    arm_at(facts, s),
                    (&drives, &plant_drives),
                    law,
                    st.sampling,
                )
                .expect("loop");
                radius(&m)
            });
            radii.into_iter().fold(0.0f64, f64::max)
        })
        .collect()
}

/// The law of `st` with (8)'s gains from `poles` (one set per joint) and
/// the lookahead `frac` periods.
fn law_with(
    st: &super::coupling_study::Setup,
    poles: &[super::poles::PoleSet],
    frac: f64,
) -> super::el_loop::EstimatedLaw {
    let noise = st.robot.design.exact_linearization.estimator.into();
    super::el_loop::EstimatedLaw {
        k: poles
            .iter()
            .map(|p| {
                let c = p.char_poly();
                [c[0], c[1], c[2], c[3], c[4]]
            })
            .collect(),
        gain: st
            .models
            .iter()
            .zip(&st.robot.joints)
            .map(|(m, j)| {
                super::estimator::estimator_gain(m, &j.drive.sensors, st.sampling.ts, noise)
                    .expect("gain")
                    .gain
            })
            .collect(),
        steps: super::el_loop::ESTIMATOR_STEPS,
        lookahead: frac * st.sampling.ts,
    }
}

/// (8)'s poles against the drive data: Butterworth poles of one radius on
/// every joint (the default caps them at 0.1 / Ts, below most of panda's
/// and kinova's axis resonances, so control (6) cancels most of each
/// axis's own dynamics and a wrong J, G or K leaves a residual of the order
/// of the designed gains), nominal and on every single change of issue
/// 13's box and the J-G corners, without and with half a period of
/// lookahead. `JG_STUDY_ROBOT` picks one robot.
#[test]
#[ignore]
fn exact_linearization_pole_radius_against_drive_data() {
    let only: Option<String> = std::env::var("JG_STUDY_ROBOT").ok();
    for name in ["panda", "kinova"] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let st = setup(name, None, None);
        let ts = st.sampling.ts;
        let res: Vec<String> = st
            .models
            .iter()
            .map(|m| format!("{:.0}", m.resonance()))
            .collect();
        eprintln!("{name}: axis resonances {} rad/s", res.join(" "));
        let variants = variants_of(
            &st,
            &[&SINGLE_CHANGES[..], &["J=0.9..1.1,G=0.9..1.1"]].concat(),
        );
        let plants: Vec<_> = std::iter::once(None)
            .chain(variants.iter().map(Some))
            .collect();
        for radius_ts in [0.05, 0.1, 0.15, 0.2, 0.3, 0.5] {
            let poles = vec![
                super::poles::PoleSet::butterworth(5, radius_ts / ts).expect("poles");
                st.models.len()
            ];
            for frac in [0.0, 0.5] {
                let radii = worst_on_plants(&st, &law_with(&st, &poles, frac), &plants);
                let worst_all = radii.iter().copied().fold(0.0f64, f64::max);
                let line: Vec<String> = plants
                    .iter()
                    .zip(&radii)
                    .map(|(v, r)| format!("{} {r:.6}", v.map_or("nominal", |v| v.label.as_str())))
                    .collect();
                eprintln!(
                    "{name} poles {:.0} rad/s lookahead {frac}: worst {worst_all:.6} ({:.2} rad/s); {}",
                    radius_ts / ts,
                    -worst_all.ln() / ts,
                    line.join(", ")
                );
            }
        }
    }
}

/// Candidate (8) poles on issue 13's whole box (every corner of J, G +-10
/// %, T x0.5 .. x2, K +-20 %, payload x1 .. x2, 32 plants) and nominal:
/// Butterworth (`b`) or five real poles (`r`) per joint at the radius
/// `min(c w_i, cap / Ts)` (w_i the axis resonance), and the lookahead.
/// `JG_STUDY_ROBOT` picks one robot, `JG_STUDY_CANDIDATES` =
/// "shape:c:cap:frac;..." the candidates, `JG_STUDY_BOX` other boxes (`tune
/// --vary` syntax, ';' between boxes), `JG_STUDY_VERBOSE` every plant's
/// radius.
#[test]
#[ignore]
fn exact_linearization_candidates_on_the_box() {
    let only: Option<String> = std::env::var("JG_STUDY_ROBOT").ok();
    let cands: Vec<(String, [f64; 3])> = std::env::var("JG_STUDY_CANDIDATES")
        .unwrap_or_else(|_| "b:100:0.3:0.5;b:100:0.5:0.5;r:3:0.5:0.5".to_string())
        .split(';')
        .map(|c| {
            let (shape, rest) = c.split_once(':').expect("shape:c:cap:frac");
            let v: Vec<f64> = rest
                .split(':')
                .map(|x| x.parse().expect("number"))
                .collect();
            (shape.to_string(), [v[0], v[1], v[2]])
        })
        .collect();
    for name in ["panda", "kinova"] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let st = setup(name, None, None);
        let ts = st.sampling.ts;
        let boxes = std::env::var("JG_STUDY_BOX").unwrap_or_else(|_| {
            "J=0.9..1.1,G=0.9..1.1,T=0.5..2,K=0.8..1.2,payload=1..2".to_string()
        });
        let variants = variants_of(&st, &boxes.split(';').collect::<Vec<_>>());
        let plants: Vec<_> = std::iter::once(None)
            .chain(variants.iter().map(Some))
            .collect();
        for (shape, [c, cap, frac]) in &cands {
            let poles: Vec<_> = st
                .models
                .iter()
                .map(|m| {
                    let r = (c * m.resonance()).min(cap / ts);
                    match shape.as_str() {
                        "b" => super::poles::PoleSet::butterworth(5, r),
                        _ => super::poles::PoleSet::from_list(&[[-r, 0.0]; 5], 5),
                    }
                    .expect("poles")
                })
                .collect();
            let radii = worst_on_plants(&st, &law_with(&st, &poles, *frac), &plants);
            let (wi, worst_all) = radii
                .iter()
                .copied()
                .enumerate()
                .fold((0, 0.0f64), |a, b| if b.1 > a.1 { b } else { a });
            let unstable = radii.iter().filter(|r| **r >= 1.0).count();
            if std::env::var("JG_STUDY_VERBOSE").is_ok() {
                for (v, r) in plants.iter().zip(&radii) {
                    eprintln!("  {}: {r:.6}", v.map_or("nominal", |v| v.label.as_str()));
                }
            }
            let radii_txt: Vec<String> = poles
                .iter()
                .map(|p| format!("{:.0}", p.max_modulus()))
                .collect();
            eprintln!(
                "{name} {shape} c {c} cap {cap} lookahead {frac} (radii {}): nominal {:.6} ({:.2} rad/s), worst {worst_all:.6} at {}, {unstable} of {} unstable",
                radii_txt.join(" "),
                radii[0],
                -radii[0].ln() / ts,
                plants[wi].map_or("nominal", |v| v.label.as_str()),
                plants.len()
            );
        }
    }
}
