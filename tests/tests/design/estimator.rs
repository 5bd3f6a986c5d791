//! The state estimator's gain (`design::estimator`): the doubling solution
//! of the filter Riccati equation against the plain Riccati recursion, and
//! the gain's shape for the declared sensors.

use jointgen::design::{EstimatorNoise, Lu, Mat, estimator_gain, filter_riccati, zoh};
use jointgen::robot::{Measured, Sensor, Sensors};
use jointgen_tests::design::planar2_shoulder;

/// `P <- Phi (P - P C' (C P C' + R)^-1 C P) Phi' + Q` until it stops moving.
fn riccati_recursion(phi: &Mat, c: &Mat, q: &Mat, r: &Mat) -> Mat {
    let mut p = q.clone();
    for _ in 0..200_000 {
        let s = c.mul(&p).mul(&c.t()).add(r);
        let k = p
            .mul(&c.t())
            .mul(&Lu::new(&s).solve(&Mat::identity(s.rows())));
        let next = phi.mul(&p.sub(&k.mul(c).mul(&p))).mul(&phi.t()).add(q);
        let change = next.sub(&p).max_abs();
        p = next;
        if change <= 1e-16 * p.max_abs() {
            break;
        }
    }
    p
}

#[test]
fn doubling_solves_the_filter_riccati_equation() {
    let m = planar2_shoulder(Measured::Link);
    let z = zoh(&m.a(), &m.b(), 1e-3);
    let c = Mat::from_rows(&[[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]]);
    let r = Mat::diag(&[3.0e-12, 1.2e-12]);
    let bw = Mat::from_fn(5, 2, |i, j| match (i, j) {
        (1, 0) => 1.0 / 0.6448,
        (3, 1) => 1.0 / 0.08,
        _ => 0.0,
    });
    let q = bw.mul(&bw.t()).scale(1e-3);
    let p = filter_riccati(&z.phi, &c, &q, &r).expect("converges");
    let reference = riccati_recursion(&z.phi, &c, &q, &r);
    let err = p.sub(&reference).max_abs();
    eprintln!(
        "filter Riccati: doubling vs recursion {err:e} of {:e}",
        p.max_abs()
    );
    // the recursion converges linearly to its own rounding floor
    assert!(err <= 1e-8 * p.max_abs(), "{err:e}");
    // P is a fixed point of the equation
    let s = c.mul(&p).mul(&c.t()).add(&r);
    let k = p.mul(&c.t()).mul(&Lu::new(&s).solve(&Mat::identity(2)));
    let again = z
        .phi
        .mul(&p.sub(&k.mul(&c).mul(&p)))
        .mul(&z.phi.t())
        .add(&q);
    assert!(again.sub(&p).max_abs() <= 1e-9 * p.max_abs());
}

#[test]
fn the_gain_has_a_column_per_declared_signal() {
    let encoder = Sensor {
        resolution: 5.992e-6,
        noise: 0.0,
    };
    let noise = EstimatorNoise {
        link_torque: 1.0,
        motor_torque: 1.0,
    };
    // no sensors table: the measured position alone
    let bare = estimator_gain(
        &planar2_shoulder(Measured::Motor),
        &Sensors::default(),
        1e-3,
        noise,
    )
    .expect("gain");
    assert_eq!(bare.used, [false, true, false, false]);
    assert!(
        bare.gain
            .iter()
            .all(|r| r[0] == 0.0 && r[2] == 0.0 && r[3] == 0.0)
    );
    // link, motor and a torque sensor
    let sensors = Sensors {
        link: Some(encoder),
        motor: Some(encoder),
        torque: Some(Sensor {
            resolution: 0.01,
            noise: 0.005,
        }),
        motor_torque: None,
    };
    let g =
        estimator_gain(&planar2_shoulder(Measured::Motor), &sensors, 1e-3, noise).expect("gain");
    assert_eq!(g.used, [true, true, true, false]);
    assert!(g.gain.iter().all(|r| r[3] == 0.0));
    assert!(g.gain.iter().any(|r| r[2] != 0.0));
    assert!(g.radius < 1.0, "{}", g.radius);
    // more process noise: a faster (larger) gain on the velocity
    let louder = EstimatorNoise {
        link_torque: 10.0,
        motor_torque: 10.0,
    };
    let fast =
        estimator_gain(&planar2_shoulder(Measured::Motor), &sensors, 1e-3, louder).expect("gain");
    assert!(
        fast.gain[1][0].abs() > g.gain[1][0].abs(),
        "{:?} {:?}",
        fast.gain,
        g.gain
    );
}

#[test]
fn a_kalman_pi_observer_has_the_filter_riccati_gain() {
    use jointgen::design::{
        AxisSpec, KalmanObserver, KxDesign, PoleSet, design_axis, extended_plant, spectral_radius,
    };
    let ts = 1e-3;
    let model = planar2_shoulder(Measured::Motor);
    // the motor encoder of the shipped planar2: 3.835e-6 rad per count
    let variance = 3.835e-6f64.powi(2) / 12.0;
    let kalman = KalmanObserver {
        disturbance_noise: 30.0,
        variance,
    };
    let spec = AxisSpec {
        kx: KxDesign::Place(PoleSet::from_list(&[[-20.0, 0.0]; 5], 5).expect("poles")),
        observer: PoleSet::butterworth(6, 400.0).expect("poles"),
        reference: PoleSet::butterworth(6, 50.0).expect("poles"),
        ts,
        delay: ts,
        kalman: Some(kalman),
        domain: jointgen::robot::ControllerDomain::Continuous,
    };
    let out = design_axis(&model, &spec).expect("design");
    let le = out.discrete.le.clone().expect("Le");
    // the same gain computed here: a-priori P of the filter Riccati equation
    let (ae, be, ce) = extended_plant(&model);
    let z = zoh(&ae, &be, ts);
    let q = Mat::from_fn(6, 6, |i, j| {
        if i == 5 && j == 5 {
            30.0 * 30.0 * ts
        } else {
            0.0
        }
    });
    let p = filter_riccati(&z.phi, &ce, &q, &Mat::row(&[variance])).expect("P");
    let s = ce.mul(&p).mul(&ce.t())[(0, 0)] + variance;
    let expected = p.mul(&ce.t()).scale(1.0 / s);
    assert!(
        le.sub(&expected).max_abs() <= 1e-12 * expected.max_abs(),
        "{le:?} {expected:?}"
    );
    // the estimation error decays, the continuous gain is stabilising too,
    // and there is no reverse-linearization variant
    let err = Mat::identity(6).sub(&le.mul(&ce)).mul(&z.phi);
    assert!(spectral_radius(&err).expect("radius") < 1.0);
    let l = out.l.clone().expect("continuous L");
    let cont = ae.sub(&l.mul(&ce));
    assert!(
        jointgen::design::eigenvalues(&cont)
            .expect("eigenvalues")
            .iter()
            .all(|z| z.re < 0.0)
    );
    assert!(out.reverse.is_none());
    // a larger disturbance intensity: a faster observer, a larger gain
    let faster = design_axis(
        &model,
        &AxisSpec {
            kalman: Some(KalmanObserver {
                disturbance_noise: 300.0,
                variance,
            }),
            ..spec.clone()
        },
    )
    .expect("design");
    let lf = faster.discrete.le.expect("Le");
    assert!(lf[(5, 0)].abs() > le[(5, 0)].abs(), "{lf:?} {le:?}");
}
