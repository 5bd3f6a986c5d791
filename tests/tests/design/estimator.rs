//! The state estimator's gain (`design::estimator`): the doubling solution
//! of the filter Riccati equation against the plain Riccati recursion, and
//! the gain's shape for the declared sensors.

use jointgen::design::{
    AxisModel, AxisParams, EstimatorNoise, Lu, Mat, estimator_gain, filter_riccati, zoh,
};
use jointgen::robot::{Measured, Sensor, Sensors};

fn planar2_shoulder(measured: Measured) -> AxisModel {
    AxisModel {
        params: AxisParams {
            m0: 0.6448,
            k: 200.0,
            j: 0.08,
            d: 0.2,
            t: 0.005,
            g: 2.0,
        },
        measured,
    }
}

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
