//! The computation delay of `[design] delay` in the coupled check: the
//! delayed loop matrix against a step-by-step simulation of the plant (RK4,
//! the input switched at t_k + tau; independent of the matrix exponential),
//! its limits tau = 0 and tau = Ts, and a shipped robot that is stable
//! without a delay and flagged with one.

use jointgen::design::{
    AxisModel, AxisParams, AxisSpec, JointDrive, KxDesign, Mat, PoleSet, SampledController,
    SampledPlant, Sampling, Variant, design_axis, extended_plant, linearised_model, sample_radius,
};
use jointgen::robot::{FsFiles, Measured};
use jointgen_tests::design::*;
use jointgen_tests::workspace_dir;

const TS: f64 = 1e-3;

/// planar2's drives with their axis models at M0 = `m0`.
fn planar2_axes() -> Vec<(AxisModel, JointDrive)> {
    [
        (0.6448, 200.0, 0.08, 0.2, 0.005, 2.0),
        (0.06, 150.0, 0.04, 0.1, 0.005, 1.5),
    ]
    .into_iter()
    .map(|(m0, k, j, d, t, g)| {
        let model = AxisModel {
            params: AxisParams { m0, k, j, d, t, g },
            measured: Measured::Link,
        };
        (model, JointDrive::from(&model))
    })
    .collect()
}

/// The sampled controller of one axis: K_x (s + 40)^5, PI observer 6-fold
/// at -200, reference observer at -400 (planar2's pattern).
fn controller(model: &AxisModel) -> SampledController {
    let spec = AxisSpec {
        kx: KxDesign::Place(PoleSet::from_list(&[[-40.0, 0.0]; 5], 5).expect("poles")),
        observer: PoleSet::from_list(&[[-200.0, 0.0]; 6], 6).expect("poles"),
        reference: PoleSet::from_list(&[[-400.0, 0.0]; 6], 6).expect("poles"),
        ts: TS,
        delay: 0.0,
        kalman: None,
        domain: jointgen::robot::ControllerDomain::Continuous,
    };
    let out = design_axis(model, &spec).expect("design");
    SampledController {
        phi_e: out.discrete.phi_e.clone(),
        gamma_e: out.discrete.gamma_e.clone(),
        le: out.discrete.le.clone().expect("Le"),
        ce: extended_plant(model).2,
        ke: Mat::blocks(&[&[out.kx.as_ref(), Some(&Mat::row(&[out.kw1().expect("kw1")]))]]),
        delay: None,
    }
}

/// One workspace sample of planar2 (closed-form M and gravity stiffness).
fn planar2_plant(q: [f64; 2]) -> (Mat, Mat, Mat) {
    let m: Vec<Vec<f64>> = PLANAR2.mass(q).iter().map(|r| r.to_vec()).collect();
    let kg: Vec<Vec<f64>> = PLANAR2
        .gravity_stiffness(q)
        .iter()
        .map(|r| r.to_vec())
        .collect();
    let drives: Vec<JointDrive> = planar2_axes().into_iter().map(|(_, d)| d).collect();
    linearised_model(&m, &kg, &[vec![0.0; 2], vec![0.0; 2]], &drives).expect("model")
}

/// x' = A x + B u over `dt` with `substeps` RK4 steps and u constant.
fn rk4(a: &Mat, b: &Mat, x: &Mat, u: &Mat, dt: f64, substeps: usize) -> Mat {
    let h = dt / substeps as f64;
    let bu = b.mul(u);
    let f = |x: &Mat| a.mul(x).add(&bu);
    let mut x = x.clone();
    for _ in 0..substeps {
        let k1 = f(&x);
        let k2 = f(&x.add(&k1.scale(h / 2.0)));
        let k3 = f(&x.add(&k2.scale(h / 2.0)));
        let k4 = f(&x.add(&k3.scale(h)));
        x = x.add(
            &k1.add(&k2.scale(2.0))
                .add(&k3.scale(2.0))
                .add(&k4)
                .scale(h / 6.0),
        );
    }
    x
}

#[test]
fn delayed_loop_matrix_matches_a_simulation_of_the_delayed_loop() {
    let (a, b, cy) = planar2_plant([0.3, -0.7]);
    let ctrls: Vec<SampledController> = planar2_axes().iter().map(|(m, _)| controller(m)).collect();
    let (nx, ne) = (a.rows(), ctrls[0].phi_e.rows());
    for delay in [0.25e-3, 0.6e-3, TS] {
        let plant = SampledPlant::new(&a, &b, Sampling { ts: TS, delay });
        let loop_matrix = plant.closed_loop(&cy, &ctrls);
        assert_eq!(loop_matrix.rows(), nx + 2 + 2 * ne);
        // a state away from rest: displaced link 0, a moving motor 1, wrong estimates
        let mut s = Mat::zeros(loop_matrix.rows(), 1);
        s[(0, 0)] = 0.01;
        s[(8, 0)] = -0.2;
        s[(nx, 0)] = 0.3; // u(k-1) of joint 0
        s[(nx + 2 + 1, 0)] = 0.05; // q'^ of axis 0
        s[(nx + 2 + ne + 5, 0)] = 0.1; // w1^ of axis 1
        // the simulation, from the same state
        let mut x = s.block(0, 0, nx, 1);
        let mut u_prev = s.block(nx, 0, 2, 1);
        let mut xi: Vec<Mat> = (0..2).map(|i| s.block(nx + 2 + i * ne, 0, ne, 1)).collect();
        let steps = 40;
        for _ in 0..steps {
            let u = Mat::from_fn(2, 1, |i, _| -ctrls[i].ke.mul(&xi[i])[(0, 0)]);
            let early = rk4(&a, &b, &x, &u_prev, delay, 200);
            x = rk4(&a, &b, &early, &u, TS - delay, 200);
            for (i, c) in ctrls.iter().enumerate() {
                let predicted = c.phi_e.mul(&xi[i]).add(&c.gamma_e.scale(u[(i, 0)]));
                let y = cy.block(i, 0, 1, nx).mul(&x)[(0, 0)];
                let innovation = y - c.ce.mul(&predicted)[(0, 0)];
                xi[i] = predicted.add(&c.le.scale(innovation));
            }
            u_prev = u;
        }
        let mut z = s.clone();
        for _ in 0..steps {
            z = loop_matrix.mul(&z);
        }
        let simulated = Mat::blocks(&[
            &[Some(&x)],
            &[Some(&u_prev)],
            &[Some(&xi[0])],
            &[Some(&xi[1])],
        ]);
        // RK4 at h = Ts/200 has a local error ~ (h w)^5 with w ~ 200 rad/s:
        // far below 1e-9 of the state's size.
        let scale = z.max_abs().max(s.max_abs());
        let err = simulated.sub(&z).max_abs();
        eprintln!("delay {delay}: |simulated - loop matrix| = {err:.3e} (scale {scale:.3e})");
        assert!(
            err <= 1e-8 * scale,
            "delay {delay}: {err:e} > 1e-8 x {scale:e}"
        );
    }
}

#[test]
fn a_vanishing_delay_gives_the_undelayed_loop() {
    // The radius is continuous in tau, and tau = 0 is the loop of the
    // emitted design without a delay (same code path as before the key).
    let m = vec![vec![1.2, 0.3], vec![0.3, 0.1]];
    let kg = vec![vec![-3.0, -1.0], vec![-1.0, -1.0]];
    let z = vec![vec![0.0; 2]; 2];
    let (models, drives): (Vec<AxisModel>, Vec<JointDrive>) = planar2_axes().into_iter().unzip();
    let ctrls: Vec<SampledController> = models.iter().map(controller).collect();
    let radius = |delay: f64| {
        sample_radius(&m, &kg, &z, &drives, &ctrls, Sampling { ts: TS, delay }).expect("radius")
    };
    let (r0, r_tiny) = (radius(0.0), radius(1e-12));
    eprintln!("rho(0) = {r0}, rho(1e-12 s) = {r_tiny}");
    assert!((r0 - r_tiny).abs() <= 1e-9 * r0, "{r0} {r_tiny}");
    // and a delay of a full period changes the loop (not silently ignored)
    assert!((radius(TS) - r0).abs() > 1e-4, "{} {r0}", radius(TS));
}

#[test]
fn a_full_period_of_delay_holds_the_whole_input_one_period() {
    let (a, b, _) = planar2_plant([0.0, 0.0]);
    let full = SampledPlant::new(&a, &b, Sampling { ts: TS, delay: TS });
    let none = SampledPlant::new(&a, &b, Sampling::undelayed(TS));
    let held = full.gamma_held.as_ref().expect("held input");
    assert!(
        full.gamma.max_abs() <= 1e-300,
        "Gamma_0 {:e}",
        full.gamma.max_abs()
    );
    let scale = none.gamma.max_abs();
    assert!(held.sub(&none.gamma).max_abs() <= 1e-12 * scale);
    assert!(full.phi.sub(&none.phi).max_abs() <= 1e-12 * none.phi.max_abs());
    assert!(none.gamma_held.is_none());
}

#[test]
fn planar2_of_the_reference_study_is_stable_without_delay_and_flagged_with_a_full_period() {
    // duo (tests/fixtures/buildrs) is robots/planar2.toml as it was before
    // the shipped robots declared a delay: the reference study's link-side
    // tuning, no delay. The shipped planar2 is tuned for delay = Ts on the
    // motor side instead (robots/planar2.toml, "Sensing").
    let path = jointgen_tests::tests_dir().join("fixtures/buildrs/robots/duo.toml");
    let robot = jointgen::robot::load(&path, &FsFiles).expect("duo loads");
    assert_eq!(robot.design.delay, 0.0, "duo declares no delay");
    let coupled = |robot: &jointgen::robot::Robot| {
        let analysis = jointgen::pipeline::analyse(robot).expect("analysis");
        let d = analysis.design;
        let row = d
            .checks
            .iter()
            .find(|c| c.condition == "coupled" && c.variant == Some(Variant::Independent))
            .cloned()
            .expect("coupled row");
        (
            d.coupled.spectral_radius.expect("radius"),
            d.coupled.delay,
            row,
        )
    };
    let (r0, delay0, row0) = coupled(&robot);
    assert!(r0 < 1.0 && row0.holds && !row0.fatal, "{r0} {row0:?}");
    assert_eq!(delay0, 0.0);
    // a quarter period: the compensating controllers keep the loop stable
    // (without the compensation the radius is 1.00585: the RK4 test above
    // checks that loop, tests/fixtures/buildrs its closed-loop growth)
    let mut quarter = robot.clone();
    quarter.design.delay = 0.25 * robot.design.sample_time;
    let (rq, _, rowq) = coupled(&quarter);
    // a full period: even compensated, this tuning is too fast for it
    let mut late = robot.clone();
    late.design.delay = robot.design.sample_time;
    let (r1, delay1, row1) = coupled(&late);
    eprintln!("duo coupled radius: delay 0 {r0}, Ts/4 {rq}, Ts {r1}");
    assert!(rq < 1.0 && rowq.holds, "{rq} {rowq:?}");
    assert!(r1 > 1.0 && !row1.holds && row1.fatal, "{r1} {row1:?}");
    assert_eq!(delay1, late.design.delay);
    assert!(
        row1.detail.contains("computation delay 0.001000 s"),
        "{}",
        row1.detail
    );
    // the shipped planar2 declares the full period and is stable at it
    let shipped = jointgen::robot::load(&workspace_dir().join("robots/planar2.toml"), &FsFiles)
        .expect("planar2 loads");
    assert_eq!(shipped.design.delay, shipped.design.sample_time);
    let (rs, delays, rows) = coupled(&shipped);
    assert!(
        rs < 1.0 && rows.holds && delays == shipped.design.delay,
        "{rs} {rows:?}"
    );
}
