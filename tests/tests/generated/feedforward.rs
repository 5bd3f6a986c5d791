//! `feedforward`, the nominal inverse dynamics along a reference, checked
//! two independent ways:
//!
//! - against the reference data (Pinocchio / CasADi, ../shared/reference):
//!   a sample's state x with its q'', q''', q'''' and the v its u gives is
//!   a point of a motion r = q with r'' .. r'''' those and r^(5) = v;
//!   feedforward of that jet must give the sample's p, p', m and u (within
//!   the README's 1e-8 of the derived keys);
//! - against the module's own forward map on every robot (kinova has no
//!   reference data): a state's q'' .. q'''' from `terms` and any v, fed
//!   forward, give back the state and control (6)'s u (relative 1e-9: the
//!   same model, computed with and without the LDL^T solves).

use jointgen_generated::robots;
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::{Reference, RobotModel, RobotVisitor, State};
use jointgen_tests::{SplitMix64, normwise_ratio, read_json, reference_path, state, svec};

fn flat<const N: usize>(parts: &[SVector<f64, N>]) -> Vec<f64> {
    parts.iter().flat_map(|v| v.iter().copied()).collect()
}

fn fields<const N: usize>(x: &State<N>) -> Vec<f64> {
    flat(&[x.q, x.qd, x.p, x.pd, x.m])
}

struct AgainstReferenceData;

impl RobotVisitor for AgainstReferenceData {
    type Output = (f64, usize);

    /// The worst error / tolerance and the number of samples.
    fn visit<const N: usize, R: RobotModel<N>>(self) -> (f64, usize) {
        let data = read_json(&reference_path(&format!("dynamics/ref_{}.json", R::NAME)));
        let samples = data["samples"].as_array().unwrap();
        let mut worst = 0.0f64;
        for s in samples {
            let x = state::<N>(s);
            let jet = Reference {
                r: [
                    x.q,
                    x.qd,
                    svec(&s["qdd"]),
                    svec(&s["q3"]),
                    svec(&s["q4"]),
                    svec(&s["v"]),
                ],
            };
            let (x_ref, u_ff) = R::feedforward(&jet).unwrap();
            let state_ratio = normwise_ratio(&fields(&x_ref), &fields(&x), 1e-8);
            let u_ratio = normwise_ratio(
                u_ff.as_slice(),
                &jointgen_tests::flat(&s["u"]),
                jointgen_tests::reference_rtol("u"),
            );
            worst = worst.max(state_ratio).max(u_ratio);
        }
        (worst, samples.len())
    }
}

#[test]
fn feedforward_gives_the_reference_states_and_commands() {
    for name in ["spong1", "planar2", "planar3", "panda"] {
        let (worst, samples) = robots::dispatch(name, AgainstReferenceData).unwrap();
        eprintln!("{name}: worst error / tolerance {worst:.3e} over {samples} samples");
        assert!(samples > 0, "{name}: no samples");
        assert!(worst <= 1.0, "{name}: error {worst:.3} x tolerance");
    }
}

/// A deterministic state and v: q ~ U(-1.5, 1.5), p = q + U(-0.01,
/// 0.01), velocities ~ U(-1, 1), m ~ U(-5, 5), v ~ U(-5, 5).
fn state_and_v<const N: usize>(rng: &mut SplitMix64) -> (State<N>, SVector<f64, N>) {
    let mut draw = |lo: f64, hi: f64| lo + (hi - lo) * rng.unit();
    let q = SVector::<f64, N>::from_fn(|_, _| draw(-1.5, 1.5));
    let x = State {
        q,
        qd: SVector::from_fn(|_, _| draw(-1.0, 1.0)),
        p: SVector::from_fn(|i, _| q[i] + draw(-0.01, 0.01)),
        pd: SVector::from_fn(|_, _| draw(-1.0, 1.0)),
        m: SVector::from_fn(|_, _| draw(-5.0, 5.0)),
    };
    (x, SVector::from_fn(|_, _| draw(-5.0, 5.0)))
}

struct AgainstForwardMap;

impl RobotVisitor for AgainstForwardMap {
    type Output = f64;

    /// The worst relative error over 32 states: x -> (q, q', and q'',
    /// q''', q'''' by `terms`, v) -> `feedforward` -> x and control (6)'s
    /// u. This direction is well conditioned: the forward map's solves
    /// with M(q) amplify rounding (kinova's wrist, M_66 = 0.00078 kg m^2,
    /// loses 5 digits of q'''' at random poses), the inverse map
    /// multiplies by M and so maps those errors back to rounding size.
    fn visit<const N: usize, R: RobotModel<N>>(self) -> f64 {
        let mut rng = SplitMix64(7);
        let mut worst = 0.0f64;
        for _ in 0..32 {
            let (x, v) = state_and_v::<N>(&mut rng);
            let t = R::terms(&x).unwrap();
            let jet = Reference {
                r: [x.q, x.qd, t.qdd, t.q3, t.q4, v],
            };
            let (back, u_ff) = R::feedforward(&jet).unwrap();
            worst = worst.max(normwise_ratio(&fields(&back), &fields(&x), 1.0));
            let u = R::control(&x, &v).unwrap();
            worst = worst.max(normwise_ratio(u_ff.as_slice(), u.as_slice(), 1.0));
        }
        worst
    }
}

#[test]
fn feedforward_inverts_the_forward_map_on_every_robot() {
    for &name in robots::ROBOTS {
        let worst = robots::dispatch(name, AgainstForwardMap).unwrap();
        eprintln!("{name}: worst relative difference {worst:.3e}");
        assert!(worst <= 1e-9, "{name}: {worst:e}");
    }
}

#[test]
fn advanced_reference_is_exact_for_a_quintic() {
    // r(t) = sum c_k t^k, k <= 5, for two joints
    let c = [
        [0.3, -1.0, 0.5, 2.0, -0.7, 0.9],
        [-1.2, 0.4, -2.5, 0.1, 1.3, -0.6],
    ];
    let at = |t: f64| -> Reference<2> {
        let mut r = [SVector::<f64, 2>::zeros(); 6];
        for (d, v) in r.iter_mut().enumerate() {
            for (i, ci) in c.iter().enumerate() {
                let mut sum = 0.0;
                for (k, &ck) in ci.iter().enumerate().skip(d) {
                    let falling: f64 = (0..d).map(|j| (k - j) as f64).product();
                    sum += ck * falling * t.powi((k - d) as i32);
                }
                v[i] = sum;
            }
        }
        Reference { r }
    };
    let (t, dt) = (0.37, 1e-3);
    let got = at(t).advanced(dt);
    let want = at(t + dt);
    for d in 0..6 {
        let err = normwise_ratio(got.r[d].as_slice(), want.r[d].as_slice(), 1e-14);
        assert!(err <= 1.0, "derivative {d}: {err:.3} x 1e-14");
    }
    // f32 too, at its precision
    let narrow = Reference::<2, f32> {
        r: at(t).r.map(|v| v.map(|a| a as f32)),
    };
    let got = narrow.advanced(dt as f32);
    for d in 0..6 {
        let g: Vec<f64> = got.r[d].iter().map(|&a| f64::from(a)).collect();
        let err = normwise_ratio(&g, want.r[d].as_slice(), 1e-6);
        assert!(err <= 1.0, "f32 derivative {d}: {err:.3} x 1e-6");
    }
}

struct PositionsFromDynamics;

impl RobotVisitor for PositionsFromDynamics {
    type Output = f64;

    /// The worst relative difference over 32 states between feedforward's
    /// p and q + K^-1 (M(q) q'' + h(q, q')) from `dynamics`, which the
    /// reference step uses for y_ref across a delay.
    fn visit<const N: usize, R: RobotModel<N>>(self) -> f64 {
        let mut rng = SplitMix64(11);
        let mut worst = 0.0f64;
        let k = R::nominal_params().stiffness;
        for _ in 0..32 {
            let (x, v) = state_and_v::<N>(&mut rng);
            let t = R::terms(&x).unwrap();
            let jet = Reference {
                r: [x.q, x.qd, t.qdd, t.q3, t.q4, v],
            };
            let (x_ref, _) = R::feedforward(&jet).unwrap();
            let (m, h) = R::dynamics(&jet.r[0], &jet.r[1]).unwrap();
            let tau = m * jet.r[2] + h;
            let p: Vec<f64> = (0..N).map(|i| jet.r[0][i] + tau[i] / k[i]).collect();
            worst = worst.max(normwise_ratio(&p, x_ref.p.as_slice(), 1.0));
        }
        worst
    }
}

#[test]
fn the_measured_reference_from_dynamics_is_feedforwards() {
    for &name in robots::ROBOTS {
        let worst = robots::dispatch(name, PositionsFromDynamics).unwrap();
        eprintln!("{name}: worst relative difference {worst:.3e}");
        assert!(worst <= 1e-12, "{name}: {worst:e}");
    }
}
