//! Closed-loop invariant of Section 3: on the exact model, control (6)
//! makes q^(5) = v. The generated plant (nominal parameters) is integrated
//! with control (6) evaluated at every RK4 stage for a smooth known v(t),
//! from rest at a static equilibrium. Two checks:
//! - local: q^(5)(t), the central difference of the generated q''''(x(t))
//!   along the closed-loop trajectory, equals v(t), with an error second
//!   order in the step;
//! - global: alongside, the chain z1' = z2, ..., z5' = v starts from the
//!   plant's initial jet and is integrated by the same RK4; q(t) must equal
//!   z1(t) to near integration tolerance.

use jointgen_generated::robots;
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::{RobotModel, RobotVisitor, State};

struct QuinticChain {
    /// Duration (s) and RK4 step (s).
    duration: f64,
    step: f64,
}

/// What one closed-loop run measured.
struct Run {
    /// max |q - z1| (rad).
    global: f64,
    /// max |q - q(0)| (rad).
    travel: f64,
    /// max |d q''''/dt - v| / max |v| over the interior steps.
    local: f64,
}

fn v_of<const N: usize>(t: f64) -> SVector<f64, N> {
    // smooth, different per joint, |v| <= 2000 rad/s^5: from rest, a travel
    // of about half a radian in 0.5 s
    SVector::from_fn(|i, _| {
        2000.0 * (3.0 * t + 1.0 + i as f64).sin() * (1.0 + 0.3 * i as f64).recip()
    })
}

type Aug<const N: usize> = (State<N>, [SVector<f64, N>; 5]);

fn deriv<const N: usize, R: RobotModel<N>>(t: f64, a: &Aug<N>) -> Aug<N> {
    let params = R::nominal_params();
    let v = v_of::<N>(t);
    let u = R::control(&a.0, &v).expect("control (6)");
    let xd = R::plant(&params, &a.0, &u).expect("plant");
    let z = &a.1;
    (xd, [z[1], z[2], z[3], z[4], v])
}

fn axpy<const N: usize>(a: &Aug<N>, h: f64, d: &Aug<N>) -> Aug<N> {
    let mut z = a.1;
    for (zi, di) in z.iter_mut().zip(&d.1) {
        *zi += di * h;
    }
    (a.0.add_scaled(h, &d.0), z)
}

impl RobotVisitor for QuinticChain {
    type Output = Run;

    fn visit<const N: usize, R: RobotModel<N>>(self) -> Run {
        // a generic configuration, at rest at the static equilibrium
        // (p = q + K^-1 g(q), m = g(q)): q' = q'' = q''' = q'''' = 0 and the
        // motion comes from v alone (an initial velocity would imply
        // q'''' ~ K D q' / (J M_ii), of order 1e6 rad/s^4 on panda's light
        // distal joints)
        let q = SVector::<f64, N>::from_fn(|i, _| 0.3 - 0.2 * i as f64);
        let g = R::gravity(&q).unwrap();
        let k = R::nominal_params().stiffness;
        let p = SVector::<f64, N>::from_fn(|i, _| q[i] + g[i] / k[i]);
        let zero = SVector::zeros();
        let x0 = State {
            q,
            qd: zero,
            p,
            pd: zero,
            m: g,
        };
        let t0 = R::terms(&x0).unwrap();
        let mut a: Aug<N> = (x0, [x0.q, x0.qd, t0.qdd, t0.q3, t0.q4]);
        let h = self.step;
        let steps = (self.duration / h).round() as usize;
        let mut global = 0.0f64;
        let mut travel = 0.0f64;
        let mut q4 = vec![t0.q4];
        for s in 0..steps {
            let t = s as f64 * h;
            let k1 = deriv::<N, R>(t, &a);
            let k2 = deriv::<N, R>(t + 0.5 * h, &axpy(&a, 0.5 * h, &k1));
            let k3 = deriv::<N, R>(t + 0.5 * h, &axpy(&a, 0.5 * h, &k2));
            let k4 = deriv::<N, R>(t + h, &axpy(&a, h, &k3));
            let mut sum = axpy(&k1, 2.0, &k2);
            sum = axpy(&sum, 2.0, &k3);
            sum = axpy(&sum, 1.0, &k4);
            a = axpy(&a, h / 6.0, &sum);
            global = global.max((a.0.q - a.1[0]).amax());
            travel = travel.max((a.1[0] - x0.q).amax());
            q4.push(R::terms(&a.0).unwrap().q4);
        }
        let mut local = 0.0f64;
        let mut vmax = 0.0f64;
        for s in 1..steps {
            let v = v_of::<N>(s as f64 * h);
            let d5 = (q4[s + 1] - q4[s - 1]) / (2.0 * h);
            local = local.max((d5 - v).amax());
            vmax = vmax.max(v.amax());
        }
        Run {
            global,
            travel,
            local: local / vmax,
        }
    }
}

#[test]
fn control_6_makes_q5_equal_v_on_planar2_panda_and_kinova() {
    for name in ["planar2", "panda", "kinova"] {
        let run = |step| {
            robots::dispatch(
                name,
                QuinticChain {
                    duration: 0.5,
                    step,
                },
            )
            .unwrap()
        };
        let coarse = run(5e-4);
        let fine = run(2.5e-4);
        eprintln!(
            "{name}: |dq''''/dt - v| / |v| = {:.2e} (h = 5e-4 s), {:.2e} (h = 2.5e-4 s); \
             max |q - z1| = {:.3e}, {:.3e} rad over a travel of {:.3} rad",
            coarse.local, fine.local, coarse.global, fine.global, fine.travel
        );
        assert!(fine.travel > 0.1, "{name}: the motion must be non-trivial");
        // Local: the central difference has error h^2 |q^(7)| / 6 (about
        // 1e-8 |v| here) and halving h divides it by about 4 (at least 3 is
        // required) down to the rounding floor of the difference quotient.
        // A wrong a6 or Bd would leave q^(5) - v finite as h shrinks. On
        // panda q'''' is the small difference of terms ~1e7 times larger
        // (stiff drives, light distal links), so the quotient sits at a
        // rounding floor, measured at 1.3e-5 |v| for both steps; the bound
        // is 4x that, and generated_reference.rs shows the terms themselves
        // agree with the independent reference to ~1e-14 per component.
        if name == "planar2" {
            assert!(
                fine.local < 1e-6,
                "{name}: q^(5) - v = {:e} |v|",
                fine.local
            );
            assert!(
                fine.local < coarse.local / 3.0 || fine.local < 1e-9,
                "{name}: the local error does not shrink with the step: {:e} -> {:e}",
                coarse.local,
                fine.local
            );
        } else if name == "panda" {
            assert!(
                fine.local < 5e-5,
                "{name}: q^(5) - v = {:e} |v|",
                fine.local
            );
        } else {
            // kinova: the same rounding floor, higher by the wrist's
            // sensitivity K^2 / (J M_66) = 1e6 / (0.054 x 0.00078) ~ 2.4e10
            // (panda's light joints ~1e9): measured 5.1e-4 |v| at h = 5e-4
            // and 1.07e-3 at h = 2.5e-4 (a floor grows as 1/h); bound 4x.
            // A wrong a6 or Bd leaves an O(1) error.
            assert!(
                fine.local < 4e-3 && coarse.local < 2e-3,
                "{name}: q^(5) - v = {:e}, {:e} |v|",
                coarse.local,
                fine.local
            );
        }
        // Global: the five-fold integral of v is a marginally stable chain
        // that integrates every perturbation of z5 = q''''. On planar2 the
        // difference is the RK4 error: fourth order in h (halving h divides
        // it by about 16; at least 8 is required). On panda the rounding of
        // the motor states (1e-16 relative per step) is amplified by the
        // sensitivity of q'''' to them, K^2 / (J M_ii) ~ 1e9 on the light
        // distal joints, and integrated four more times: a floor of a few
        // 1e-7 rad that grows with the number of steps instead of shrinking.
        // The bound is that floor with headroom; the local check is the
        // sharp one there.
        if name == "planar2" {
            assert!(
                fine.global < coarse.global / 8.0 || fine.global < 1e-11,
                "{name}: the discrepancy does not shrink with the step: {:e} -> {:e}",
                coarse.global,
                fine.global
            );
            assert!(
                fine.global < 1e-9 * fine.travel,
                "{name}: |q - z1| = {:e}",
                fine.global
            );
        } else if name == "panda" {
            assert!(
                fine.global < 2e-6 * fine.travel,
                "{name}: |q - z1| = {:e}",
                fine.global
            );
        } else {
            // kinova: measured 4.8e-6 rad over 0.483 rad (1.0e-5 of the
            // travel) at h = 2.5e-4, 1.1e-5 at 5e-4; bound 4x the finer
            assert!(
                fine.global < 4e-5 * fine.travel,
                "{name}: |q - z1| = {:e}",
                fine.global
            );
        }
    }
}
