//! The coupled check (DESIGN.md §3) on planar two-link arms whose workspace
//! facts are built here from the closed-form M(q) and gravity torque (not
//! from the dynamics stage: independent evidence).

use jointgen::design::{Design, Variant, design};
use jointgen::error::Error;
use jointgen::robot::{CoupledCheckMode, Drive};
use jointgen_tests::design::*;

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

#[test]
fn default_observer_tolerates_inertia_mismatch() {
    // Axis A with its link 50 % heavier than M0: the default PI observer
    // (5 w) keeps the sampled loop stable, one near the resonance (1.2 w,
    // the reference data's pattern) does not (docs/design.md, "Defaults").

    use jointgen::design::Mat;
    use jointgen::design::PoleSet;
    use jointgen::design::{AxisSpec, KxDesign, SampledController, design_axis, extended_plant};
    use jointgen::design::{DEFAULT_CONTROLLER_FACTOR, DEFAULT_OBSERVER_FACTOR};
    use jointgen::design::{JointDrive, sample_radius};
    use jointgen::robot::Measured;
    let p = AXIS_A;
    let model = axis_a(Measured::Link);
    let w = model.resonance();
    let radius = |observer_factor: f64| {
        let spec = AxisSpec {
            kx: KxDesign::Place(
                PoleSet::butterworth(5, DEFAULT_CONTROLLER_FACTOR * w).expect("poles"),
            ),
            observer: PoleSet::butterworth(6, observer_factor * w).expect("poles"),
            reference: PoleSet::butterworth(6, w).expect("poles"),
            ts: 1e-3,
            delay: 0.0,
            kalman: None,
            domain: jointgen::robot::ControllerDomain::Continuous,
        };
        let out = design_axis(&model, &spec).expect("design");
        let ke = Mat::blocks(&[&[out.kx.as_ref(), Some(&Mat::row(&[out.kw1().expect("kw1")]))]]);
        let ctrl = SampledController {
            phi_e: out.discrete.phi_e.clone(),
            gamma_e: out.discrete.gamma_e.clone(),
            le: out.discrete.le.clone().expect("Le"),
            ce: extended_plant(&model).2,
            ke,
            delay: None,
        };
        let d = JointDrive {
            k: p.k,
            j: p.j,
            d: p.d,
            t: p.t,
            g: p.g,
            measured: Measured::Link,
        };
        sample_radius(
            &[vec![1.5 * p.m0]],
            &[vec![0.0]],
            &[vec![0.0]],
            &[d],
            &[ctrl],
            jointgen::design::Sampling::undelayed(1e-3),
        )
        .expect("radius")
    };
    let (fast, slow) = (radius(DEFAULT_OBSERVER_FACTOR), radius(1.2));
    eprintln!("M = 1.5 M0: observer 5 w -> {fast}, 1.2 w -> {slow}");
    // Measured 0.9985 and 1.0009: both a decade of margin from rounding.
    assert!(fast < 0.999 && slow > 1.0005, "{fast} {slow}");
}

#[test]
fn one_joint_at_nominal_inertia_reproduces_the_axis_loop() {
    // With M(q) = M0 and no gravity the full model is the axis model: the
    // coupled radius must equal the largest |z| of eig41_discrete.
    use jointgen::dynamics::WorkspaceFacts;
    let mut robot = two_joint_robot(
        [
            drive(100.0, 0.05, 0.1, 0.01, 1.0),
            drive(100.0, 0.05, 0.1, 0.01, 1.0),
        ],
        vec![Default::default(), Default::default()],
        1e-3,
        CoupledCheckMode::Error,
    );
    robot.joints.truncate(1);
    robot.design.independent.axes.truncate(1);
    let facts = WorkspaceFacts {
        samples: vec![vec![0.0]],
        mass_matrices: vec![vec![vec![0.35]]],
        gravity_stiffness: vec![vec![vec![0.0]]],
        velocity_damping: vec![vec![vec![0.0]]],
        m0_workspace: vec![0.35],
    };
    let d = design(&robot, &facts).expect("design");
    let nominal = d.axes[0]
        .eig41_discrete
        .as_ref()
        .expect("eig")
        .iter()
        .map(|p| p[0].hypot(p[1]))
        .fold(0.0, f64::max);
    let coupled = d.coupled.spectral_radius.expect("radius");
    // Same matrix assembled two ways (the full model's ZOH is computed
    // separately): agreement to rounding of the eigenvalues.
    assert!((nominal - coupled).abs() < 1e-12, "{nominal} vs {coupled}");
}

/// The coupled check samples the full plant on faer's kernels with the
/// block matrix balanced (`Kernels::Fast`); the deterministic kernels
/// (unbalanced) are the reference. At every workspace sample of panda
/// (delayed: both parts of the period) and of the 9-joint tree of 117
/// links the two Phi and Gamma agree to 1e-10 of their largest entry
/// (measured worst 1.9e-12, panda). The bound leaves room because the
/// unbalanced reference loses digits with stiffness: on the bad corpus's
/// 48 000 rad/s drive it is 4.9e-7 off a 60-digit mpmath exponential, the
/// balanced one 5.4e-15 (docs/scale.md).
#[test]
fn fast_kernels_sample_the_full_plant_like_the_deterministic_ones() {
    use jointgen::design::{JointDrive, Kernels, Sampling, linearised_model, zoh_phi_gamma_with};
    use jointgen::robot::{self, FsFiles};
    for path in ["robots/panda.toml", "tests/data/unusual/big_tree.toml"] {
        let full = jointgen_tests::workspace_dir().join(path);
        let robot = robot::load(&full, &FsFiles).unwrap_or_else(|e| panic!("{e}"));
        let facts = jointgen::dynamics::workspace_facts(&robot).expect("facts");
        let drives: Vec<JointDrive> = robot
            .joints
            .iter()
            .map(|j| JointDrive {
                k: j.drive.stiffness,
                j: j.drive.motor_inertia,
                d: j.drive.motor_damping,
                t: j.drive.time_constant,
                g: j.drive.gain,
                measured: j.drive.measured,
            })
            .collect();
        let sampling = Sampling {
            ts: robot.design.sample_time,
            delay: robot.design.delay,
        };
        let mut worst = 0.0f64;
        for s in 0..facts.mass_matrices.len() {
            let (a, b, _) = linearised_model(
                &facts.mass_matrices[s],
                &facts.gravity_stiffness[s],
                &facts.velocity_damping[s],
                &drives,
            )
            .expect("model");
            let steps = [sampling.ts, sampling.ts - sampling.delay, sampling.delay];
            for ts in steps.into_iter().filter(|t| *t > 0.0) {
                let (p0, g0) = zoh_phi_gamma_with(&a, &b, ts, Kernels::Deterministic);
                let (p1, g1) = zoh_phi_gamma_with(&a, &b, ts, Kernels::Fast);
                for (x, y) in [(&p0, &p1), (&g0, &g1)] {
                    let scale = x.as_slice().iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    let diff = x
                        .as_slice()
                        .iter()
                        .zip(y.as_slice())
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    worst = worst.max(diff / scale);
                }
            }
        }
        eprintln!("{path}: fast vs deterministic ZOH, worst {worst:.1e} of the largest entry");
        assert!(worst < 1e-10, "{path}: {worst:e}");
    }
}

/// The number after `label -> ` in a coupled check's advice.
fn advised(detail: &str, label: &str) -> f64 {
    let at = detail
        .find(&format!("{label} -> "))
        .unwrap_or_else(|| panic!("no `{label}` in: {detail}"));
    let rest = &detail[at + label.len() + 4..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(rest.len());
    rest[..end].parse().expect("a radius")
}

/// planar2's design with the PI observer poles of joint i at `o[i]`, K_x
/// (s - c)^5, on `facts`.
fn planar2_design(o: [f64; 2], c: f64, facts: &jointgen::dynamics::WorkspaceFacts) -> Design {
    let axes = [(0.6448, o[0]), (0.0600, o[1])]
        .map(|(m0, o)| {
            axis_settings(
                Some(m0),
                repeated(c, 5),
                repeated(o, 6),
                repeated(-400.0, 6),
            )
        })
        .to_vec();
    let robot = two_joint_robot(planar2_drives(), axes, 1e-3, CoupledCheckMode::Warn);
    design(&robot, facts).expect("valid input")
}

/// A failed check's advice (docs/design.md, "Coupled check"): each change
/// it lists is the loop radius of the changed design at the worst sample.
/// Independent evidence: the changed tunings designed again from their
/// settings, their loops closed on facts holding only that sample.
#[test]
fn the_advice_gives_each_change_its_radius_at_the_worst_sample() {
    let grid = PLANAR2.facts(16);
    let d = planar2_tuning(-150.0, -150.0, CoupledCheckMode::Warn);
    let base = d.coupled.spectral_radius.expect("radius");
    assert!(base > 1.0, "the symmetric tuning is unstable: {base}");
    let worst = d.coupled.worst_sample.clone().expect("a worst sample");
    let s = grid
        .samples
        .iter()
        .position(|q| q == &worst)
        .expect("the worst sample is a grid point");
    let mut one = grid.clone();
    one.samples = vec![grid.samples[s].clone()];
    one.mass_matrices = vec![grid.mass_matrices[s].clone()];
    one.gravity_stiffness = vec![grid.gravity_stiffness[s].clone()];
    one.velocity_damping = vec![grid.velocity_damping[s].clone()];
    let detail = &coupled_row(&d, Variant::Independent).detail;
    assert!(detail.contains("computed at the worst sample"), "{detail}");
    for (label, o, c) in [
        ("observer poles x2", [-300.0, -300.0], -40.0),
        ("observer poles x0.5", [-75.0, -75.0], -40.0),
        ("K_x poles x2", [-150.0, -150.0], -80.0),
        ("K_x poles x0.5", [-150.0, -150.0], -20.0),
        (
            "observer poles staggered x2 (first joint) .. x0.5 (last)",
            [-300.0, -75.0],
            -40.0,
        ),
        (
            "observer poles staggered x0.5 (first joint) .. x2 (last)",
            [-75.0, -300.0],
            -40.0,
        ),
    ] {
        let want = planar2_design(o, c, &one)
            .coupled
            .spectral_radius
            .expect("radius");
        let got = advised(detail, label);
        // printed with 6 decimals
        assert!(
            (got - want).abs() <= 5.1e-7,
            "{label}: advice {got}, the changed design at that sample {want}"
        );
    }
}

/// The case that refutes a fixed sentence: spong1 (one joint, its
/// one-period delay) with K_x Butterworth 25 rad/s and the PI observer at
/// 35 rad/s is unstable hanging (radius 1.00275); the old advice for one
/// joint said to slow the observer down, which makes it worse (17.5 rad/s:
/// 1.0168 at that sample), while a faster one stabilises it (70 rad/s:
/// 0.9903 there, 0.99408 over all samples). The advice must rank what it
/// computed, the faster observer first.
#[test]
fn one_joint_advice_follows_the_computation_not_a_rule() {
    let text = std::fs::read_to_string("../robots/spong1.toml")
        .expect("spong1")
        .replace(
            "robust = { J = [0.9, 1.1], G = [0.9, 1.1] }\n",
            "controller_poles = { butterworth = 25.0 }\nobserver_poles = { butterworth = 35.0 }\ncoupled_check = \"warn\"\n",
        );
    assert!(text.contains("observer_poles = { butterworth = 35.0 }"));
    let robot = jointgen::robot::parse(
        std::path::Path::new("spong1.toml"),
        text.as_bytes(),
        &jointgen::robot::MemFiles::new(),
    )
    .expect("spong1 with a slow observer");
    let a = jointgen::pipeline::analyse(&robot).expect("analysis");
    let base = a.design.coupled.spectral_radius.expect("radius");
    assert!(base > 1.0, "{base}");
    let detail = &coupled_row(&a.design, Variant::Independent).detail;
    let faster = advised(detail, "observer poles x2");
    let slower = advised(detail, "observer poles x0.5");
    assert!(faster < 1.0 && slower > base, "{detail}");
    assert!(
        detail.contains("observer poles x2 is stable at this sample"),
        "{detail}"
    );
    assert!(!detail.contains("slow the PI observer down"), "{detail}");
}
