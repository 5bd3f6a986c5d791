//! A study, not a feature (compiled only in tests): exact linearization on
//! the state estimator ([`super::el_loop`]) at other sample times, with
//! (8)'s gains placed on each uncoupled axis's ZOH model, and on changed
//! plants. docs/design.md, "Exact linearization in the coupled check",
//! gives the figures; `cargo test --release -p jointgen --lib el_study --
//! --ignored --nocapture` prints them again.

use super::axis::AxisModel;
use super::coupling_study::{radius, setup, worst};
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
        let drives: Vec<_> = st
            .models
            .iter()
            .map(super::coupled::JointDrive::from)
            .collect();
        let noise = st.robot.design.exact_linearization.estimator.into();
        let law = super::el_loop::EstimatedLaw {
            k: st
                .el_poles
                .iter()
                .map(|p| {
                    let c = p.as_ref().expect("poles").char_poly();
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
            steps: 1,
            lookahead: frac * st.sampling.ts,
        };
        for text in [
            "J=0.9",
            "J=1.1",
            "G=0.9",
            "G=1.1",
            "T=0.5",
            "T=2",
            "K=0.8",
            "K=1.2",
            "payload=2",
            "J=0.9..1.1,G=0.9..1.1",
        ] {
            let vary = super::tune::Vary::parse(text, (0.01, 100.0)).expect("box");
            for v in super::tune::vary_variants(&st.robot, &vary).expect("variants") {
                let plant_drives: Vec<_> = st
                    .models
                    .iter()
                    .zip(&v.robot.joints)
                    .map(|(m, j)| {
                        super::coupled::JointDrive::from(&AxisModel::from_drive(
                            m.params.m0,
                            &j.drive,
                        ))
                    })
                    .collect();
                let r = worst(&st, |s| {
                    let at = [
                        st.facts.mass_matrices[s].as_slice(),
                        st.facts.gravity_stiffness[s].as_slice(),
                        st.facts.velocity_damping[s].as_slice(),
                    ];
                    let plant = [
                        v.facts.mass_matrices[s].as_slice(),
                        v.facts.gravity_stiffness[s].as_slice(),
                        v.facts.velocity_damping[s].as_slice(),
                    ];
                    radius(
                        &super::el_loop::loop_matrix(
                            at,
                            plant,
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
        let k: Vec<[f64; 5]> = st
            .el_poles
            .iter()
            .map(|p| {
                let c = p.as_ref().expect("poles").char_poly();
                [c[0], c[1], c[2], c[3], c[4]]
            })
            .collect();
        for &frac in fr {
            let law = super::el_loop::EstimatedLaw {
                k: k.clone(),
                gain: gain.clone(),
                steps: super::el_loop::ESTIMATOR_STEPS,
                lookahead: frac * st.sampling.ts,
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
            eprintln!("{name} lookahead {frac} Ts: {r}");
        }
    }
}
