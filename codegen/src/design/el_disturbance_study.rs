//! A study, not a feature (compiled only in tests): exact linearization on
//! a state estimator that also estimates disturbances per joint, an input
//! disturbance (u + d_u) and/or a link torque d_l (M q'' + h + K (q - p) =
//! d_l), each a random walk, the command corrected for them. Does it give
//! the model-based loop the robustness to drive data that it lacks
//! (docs/design.md, "Lookahead")? `cargo test --release -p jointgen --lib
//! el_disturbance_study -- --ignored --nocapture` prints the radii.
//!
//! The correction: with p_e = p + d_l / K and m_e = m + d_l the disturbed
//! arm is the nominal model in (q, q', p_e, p_e', m_e) driven by u + d_u +
//! d_l / G (constant d), so u = control(x_e) - d_u - d_l / G.

use super::axis::AxisModel;
use super::coupled::{JointDrive, SampledPlant, Sampling, linearised_model};
use super::coupling_study::{
    SINGLE_CHANGES, Setup, arm_at, drives_of, radius, setup, variants_of, worst,
};
use super::dense::{Mat, inverse};
use super::el_loop::{InverseDynamics, chain_flow, rk4_linear};
use super::estimator::{EstimatorNoise, filter_riccati};

/// Which disturbances the estimator carries (random-walk intensities, V /
/// sqrt(s) for the input, N m / sqrt(s) for the link; `None`: not
/// estimated).
#[derive(Clone, Copy, Debug)]
struct Disturbances {
    input: Option<f64>,
    link: Option<f64>,
    /// The link torque enters each joint's prediction through 1 / M0 (an
    /// acceleration per joint, d_l / M0_i, the torque M diag(1/M0) d_l in
    /// the correction) instead of through M^-1.
    per_joint: bool,
}

impl Disturbances {
    fn count(self) -> usize {
        usize::from(self.input.is_some()) + usize::from(self.link.is_some())
    }
}

/// The joint's estimator gain on (q, q', p, p', m, [d_u], [d_l]): rows by
/// the 4 signals (zero columns where not measured).
fn gain_with_disturbance(
    model: &AxisModel,
    sensors: &crate::robot::Sensors,
    ts: f64,
    noise: EstimatorNoise,
    dist: Disturbances,
) -> Vec<[f64; 4]> {
    let p = model.params;
    let ns = 5 + dist.count();
    let mut a = Mat::zeros(ns, ns);
    a.set_block(0, 0, &model.a());
    let mut col = 5;
    let mut walks = Vec::new();
    if let Some(s) = dist.input {
        a.set_block(0, col, &model.b());
        walks.push((col, s));
        col += 1;
    }
    if let Some(s) = dist.link {
        a[(1, col)] = 1.0 / p.m0;
        walks.push((col, s));
    }
    let z = super::zoh::zoh(&a, &Mat::zeros(ns, 1), ts);
    let sig = |s: Option<crate::robot::Sensor>, f: f64| s.map(|s| s.variance().sqrt().max(f));
    let sigmas = [
        sig(sensors.link, super::estimator::POSITION_FLOOR),
        sig(sensors.motor, super::estimator::POSITION_FLOOR),
        sig(sensors.torque, super::estimator::TORQUE_FLOOR),
        sig(sensors.motor_torque, super::estimator::TORQUE_FLOOR),
    ];
    let rows = |s: usize, c: usize| match (s, c) {
        (0, 0) | (1, 2) | (3, 4) => 1.0,
        (2, 0) => -p.k,
        (2, 2) => p.k,
        _ => 0.0,
    };
    let used: Vec<usize> = (0..4).filter(|&s| sigmas[s].is_some()).collect();
    let c = Mat::from_fn(used.len(), ns, |r, col| rows(used[r], col));
    let r = Mat::diag(
        &used
            .iter()
            .map(|&s| sigmas[s].map_or(0.0, |x| x * x))
            .collect::<Vec<_>>(),
    );
    let mut q = Mat::zeros(ns, ns);
    q[(1, 1)] = (noise.link_torque / p.m0).powi(2);
    q[(3, 3)] = (noise.motor_torque / p.j).powi(2);
    for (c, s) in walks {
        q[(c, c)] = s * s;
    }
    let q = q.scale(ts);
    let pp = filter_riccati(&z.phi, &c, &q, &r).expect("riccati");
    let s = c.mul(&pp).mul(&c.t()).add(&r);
    let l = pp.mul(&c.t()).mul(&inverse(&s).expect("innovation"));
    let mut out = vec![[0.0; 4]; ns];
    for (k, &sg) in used.iter().enumerate() {
        for (st, row) in out.iter_mut().enumerate() {
            row[sg] = l[(st, k)];
        }
    }
    out
}

/// The estimator's correction: per joint (each joint's own axis gain on its
/// own signals, [`gain_with_disturbance`]) or one Kalman gain on the whole
/// linearised arm at the sample (every joint's signals correct every state:
/// the coupled drift and the link torques through M^-1 are in its model).
#[derive(Clone, Copy)]
enum EstimatorGain<'a> {
    PerJoint(&'a [Vec<[f64; 4]>]),
    Coupled {
        sensors: &'a [crate::robot::Sensors],
        noise: EstimatorNoise,
    },
}

/// The signals of joint i as (state column, weight) sums: link encoder,
/// motor encoder, joint torque K (p - q), motor torque m.
fn signals(n: usize, i: usize, k: f64) -> [Vec<(usize, f64)>; 4] {
    [
        vec![(i, 1.0)],
        vec![(2 * n + i, 1.0)],
        vec![(2 * n + i, k), (i, -k)],
        vec![(4 * n + i, 1.0)],
    ]
}

/// The per-joint gains as the correction matrix (na x 5n) on the measured
/// plant state.
fn per_joint_correction(gains: &[Vec<[f64; 4]>], drives: &[JointDrive], dist: Disturbances) -> Mat {
    let n = drives.len();
    let ns = 5 + dist.count();
    let mut g = Mat::zeros(ns * n, 5 * n);
    for (i, (gain, d)) in gains.iter().zip(drives).enumerate() {
        for (state, row) in gain.iter().enumerate().take(ns) {
            for (l, signal) in row.iter().zip(signals(n, i, d.k)) {
                for (c, w) in signal {
                    g[(state * n + i, c)] += l * w;
                }
            }
        }
    }
    g
}

/// The steady Kalman gain of the augmented linear model `aa` (x, then the
/// disturbances, n each) at one sample, every declared signal of every
/// joint, as the correction matrix (na x 5n) on the measured plant state.
/// Process noise as the per-joint design's, coupled: the link torque noise
/// enters q'' through M^-1, the motor's p'' through 1/J, each disturbance
/// a random walk of its intensity.
fn coupled_correction(
    aa: &Mat,
    m: &Mat,
    drives: &[JointDrive],
    sensors: &[crate::robot::Sensors],
    noise: EstimatorNoise,
    dist: Disturbances,
    ts: f64,
) -> Mat {
    let n = drives.len();
    let (nx, na) = (5 * n, aa.rows());
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
    for (i, (d, s)) in drives.iter().zip(sensors).enumerate() {
        let sig = |s: Option<crate::robot::Sensor>, f: f64| s.map(|s| s.variance().sqrt().max(f));
        let sigmas = [
            sig(s.link, super::estimator::POSITION_FLOOR),
            sig(s.motor, super::estimator::POSITION_FLOOR),
            sig(s.torque, super::estimator::TORQUE_FLOOR),
            sig(s.motor_torque, super::estimator::TORQUE_FLOOR),
        ];
        for (signal, sigma) in signals(n, i, d.k).into_iter().zip(sigmas) {
            if let Some(sigma) = sigma {
                rows.push((signal, sigma));
            }
        }
    }
    let c = Mat::from_fn(rows.len(), na, |r, col| {
        rows[r]
            .0
            .iter()
            .filter(|(c, _)| *c == col)
            .map(|(_, w)| w)
            .sum()
    });
    let r = Mat::diag(&rows.iter().map(|(_, s)| s * s).collect::<Vec<_>>());
    let minv = inverse(m).expect("regular M");
    let mut q = Mat::zeros(na, na);
    let torque_noise = minv.mul(&minv.t()).scale(noise.link_torque.powi(2));
    q.set_block(n, n, &torque_noise);
    for (i, d) in drives.iter().enumerate() {
        q[(3 * n + i, 3 * n + i)] = (noise.motor_torque / d.j).powi(2);
    }
    let walks = [dist.input, dist.link].into_iter().flatten();
    for (w, sigma) in walks.enumerate() {
        for i in 0..n {
            let c = nx + w * n + i;
            q[(c, c)] = sigma * sigma;
        }
    }
    let phi = super::zoh::zoh(aa, &Mat::zeros(na, 1), ts).phi;
    let pp = filter_riccati(&phi, &c, &q.scale(ts), &r).expect("riccati");
    let s = c.mul(&pp).mul(&c.t()).add(&r);
    let l = pp.mul(&c.t()).mul(&inverse(&s).expect("innovation"));
    l.mul(&c.block(0, 0, rows.len(), nx))
}

/// The loop at one sample: states [x, u(k-1), x^, d^]. The estimator
/// predicts with the nominal linear model driven by the disturbance
/// estimates (RK4, one step per period), control (6) at the lookahead on
/// the equivalent state, corrected (module docs).
#[allow(clippy::too_many_arguments)]
fn loop_with_disturbance(
    design: [&[Vec<f64>]; 3],
    plant: [&[Vec<f64>]; 3],
    (drives, plant_drives): (&[JointDrive], &[JointDrive]),
    k: &[[f64; 5]],
    (gains, m0_inv): (EstimatorGain, Vec<f64>),
    dist: Disturbances,
    lookahead: f64,
    sampling: Sampling,
) -> Mat {
    let n = drives.len();
    let nx = 5 * n;
    let na = nx + dist.count() * n;
    let (a, b, _) = linearised_model(design[0], design[1], design[2], drives).expect("M");
    let (pa, pb, _) = linearised_model(plant[0], plant[1], plant[2], plant_drives).expect("M");
    let arm = SampledPlant::new(&pa, &pb, sampling);
    let inv = InverseDynamics::at_rest(design[0], design[1], design[2], drives);
    let mut z_of_x = Mat::zeros(nx, nx);
    let mut power = Mat::identity(nx);
    for o in 0..5 {
        z_of_x.set_block(o * n, 0, &power.block(0, 0, n, nx));
        power = power.mul(&a);
    }
    let mut k_el = Mat::zeros(n, nx);
    for (i, k) in k.iter().enumerate() {
        for (o, c) in k.iter().enumerate() {
            k_el[(i, o * n + i)] = *c;
        }
    }
    let f = inv
        .fz
        .sub(&inv.fv.mul(&k_el))
        .mul(&chain_flow(k, lookahead))
        .mul(&z_of_x);
    let mut aa = Mat::zeros(na, na);
    aa.set_block(0, 0, &a);
    let mut ba = Mat::zeros(na, n);
    ba.set_block(0, 0, &b);
    let mut fa = Mat::zeros(n, na);
    fa.set_block(0, 0, &f);
    let mut col = nx;
    if dist.input.is_some() {
        aa.set_block(0, col, &b);
        fa.set_block(0, col, &Mat::identity(n).scale(-1.0));
        col += n;
    }
    if dist.link.is_some() {
        let m = Mat::from_fn(n, n, |i, j| design[0][i][j]);
        let minv = inverse(&m).expect("regular M");
        let m0_inv = Mat::diag(&m0_inv);
        // the torque the estimate stands for
        let torque = if dist.per_joint {
            m.mul(&m0_inv)
        } else {
            Mat::identity(n)
        };
        aa.set_block(n, col, &minv.mul(&torque));
        // x_e = x + E d_l: p += d_l / K, m += d_l; u -= d_l / G
        let mut e = Mat::zeros(nx, n);
        for (i, d) in drives.iter().enumerate() {
            e[(2 * n + i, i)] = 1.0 / d.k;
            e[(4 * n + i, i)] = 1.0;
        }
        let g_inv = Mat::diag(&drives.iter().map(|d| 1.0 / d.g).collect::<Vec<_>>());
        fa.set_block(0, col, &f.mul(&e).sub(&g_inv).mul(&torque));
    }
    let g = match gains {
        EstimatorGain::PerJoint(gains) => per_joint_correction(gains, drives, dist),
        EstimatorGain::Coupled { sensors, noise } => {
            let m = Mat::from_fn(n, n, |i, j| design[0][i][j]);
            coupled_correction(&aa, &m, drives, sensors, noise, dist, sampling.ts)
        }
    };
    let mut cx = Mat::zeros(nx, na);
    cx.set_block(0, 0, &Mat::identity(nx));
    let Sampling { ts, delay } = sampling;
    let seg = |len: f64| {
        if len <= 0.0 {
            (Mat::identity(na), Mat::zeros(na, n))
        } else {
            rk4_linear(&aa, &ba, len, (len / ts).ceil() as usize)
        }
    };
    let (rd, sd) = seg(delay);
    let (rr, sr) = seg(ts - delay);
    let dim = nx + n + na;
    let (held, est) = (nx, nx + n);
    let mut u = Mat::zeros(n, dim);
    u.set_block(0, est, &fa.mul(&rd));
    u.set_block(0, held, &fa.mul(&sd));
    let mut x_next = Mat::zeros(nx, dim);
    x_next.set_block(0, 0, &arm.phi);
    if let Some(h) = &arm.gamma_held {
        x_next.set_block(0, held, h);
    }
    let x_next = x_next.add(&arm.gamma.mul(&u));
    let mut prior = Mat::zeros(na, dim);
    prior.set_block(0, est, &rr.mul(&rd));
    prior.set_block(0, held, &rr.mul(&sd));
    let prior = prior.add(&sr.mul(&u));
    let estimate = prior.add(&g.mul(&x_next.sub(&cx.mul(&prior))));
    let mut m = Mat::zeros(dim, dim);
    m.set_block(0, 0, &x_next);
    m.set_block(held, 0, &u);
    m.set_block(est, 0, &estimate);
    m
}

fn run(
    st: &Setup,
    variant: Option<&super::tune::PlantVariant>,
    dist: Disturbances,
    frac: f64,
    coupled: bool,
) -> String {
    let (drives, plant_drives) = (drives_of(st, None), drives_of(st, variant));
    let noise: EstimatorNoise = st.robot.design.exact_linearization.estimator.into();
    let gains: Vec<_> = st
        .models
        .iter()
        .zip(&st.robot.joints)
        .map(|(m, j)| gain_with_disturbance(m, &j.drive.sensors, st.sampling.ts, noise, dist))
        .collect();
    let k: Vec<[f64; 5]> = st
        .el_poles
        .iter()
        .map(|p| {
            let c = p.as_ref().expect("poles").char_poly();
            [c[0], c[1], c[2], c[3], c[4]]
        })
        .collect();
    let sensors: Vec<_> = st.robot.joints.iter().map(|j| j.drive.sensors).collect();
    let facts = variant.map_or(&st.facts, |v| &v.facts);
    worst(st, |s| {
        let (at, plant) = (arm_at(&st.facts, s), arm_at(facts, s));
        radius(&loop_with_disturbance(
            at,
            plant,
            (&drives, &plant_drives),
            &k,
            (
                if coupled {
                    EstimatorGain::Coupled {
                        sensors: &sensors,
                        noise,
                    }
                } else {
                    EstimatorGain::PerJoint(&gains)
                },
                st.models.iter().map(|m| 1.0 / m.params.m0).collect(),
            ),
            dist,
            frac * st.sampling.ts,
            st.sampling,
        ))
    })
}

/// The nominal loop and every single change of issue 13's box, panda at
/// half a period of lookahead and without, for an input disturbance, a
/// link torque, and both.
#[test]
#[ignore]
fn exact_linearization_with_disturbance_states() {
    let st = setup("panda", None, None);
    let variants = variants_of(&st, &SINGLE_CHANGES);
    let d = |input, link, per_joint| Disturbances {
        input,
        link,
        per_joint,
    };
    let cases = [
        ("input 1000", d(Some(1000.0), None, false)),
        ("link 10", d(None, Some(10.0), false)),
        ("link 1000", d(None, Some(1000.0), false)),
        ("link per joint 10", d(None, Some(10.0), true)),
        ("link per joint 1000", d(None, Some(1000.0), true)),
        ("both per joint 1000", d(Some(1000.0), Some(1000.0), true)),
    ];
    for frac in [0.0, 0.5] {
        for (label, dist) in cases {
            eprintln!(
                "panda {label} lookahead {frac} nominal: {}",
                run(&st, None, dist, frac, false)
            );
            for v in &variants {
                eprintln!(
                    "panda {label} lookahead {frac} {}: {}",
                    v.label,
                    run(&st, Some(v), dist, frac, false)
                );
            }
        }
    }
}

/// The same box with one Kalman gain on the whole linearised arm at each
/// sample (ideal scheduling: the gain of the sample's own model), panda and
/// kinova, without and with half a period of lookahead.
#[test]
#[ignore]
fn exact_linearization_with_a_coupled_estimator() {
    let only: Option<String> = std::env::var("JG_STUDY_ROBOT").ok();
    for robot in ["panda", "kinova"] {
        if only.as_deref().is_some_and(|o| o != robot) {
            continue;
        }
        let st = setup(robot, None, None);
        let variants = variants_of(&st, &SINGLE_CHANGES);
        let d = |input, link| Disturbances {
            input,
            link,
            per_joint: false,
        };
        let cases = [
            ("none", d(None, None)),
            ("input 1000", d(Some(1000.0), None)),
            ("link 1000", d(None, Some(1000.0))),
            ("both 1000", d(Some(1000.0), Some(1000.0))),
        ];
        for frac in [0.0, 0.5] {
            for (label, dist) in cases {
                eprintln!(
                    "{robot} coupled {label} lookahead {frac} nominal: {}",
                    run(&st, None, dist, frac, true)
                );
                for v in &variants {
                    eprintln!(
                        "{robot} coupled {label} lookahead {frac} {}: {}",
                        v.label,
                        run(&st, Some(v), dist, frac, true)
                    );
                }
            }
        }
    }
}
