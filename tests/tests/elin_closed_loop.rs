//! Closed-loop invariant of Section 3: on the exact model, control (6)
//! makes q^(5) = v. The generated plant (nominal parameters) is integrated
//! with control (6) evaluated at every RK4 stage for a smooth known v(t);
//! alongside, the chain z1' = z2, ..., z5' = v starts from the plant's
//! initial jet (q, q', q'', q''', q'''' from the generated `terms`) and is
//! integrated by the same RK4. q(t) must equal z1(t) to near integration
//! tolerance.

use jointgen_generated::robots;
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::{RobotModel, RobotVisitor, State};

struct QuinticChain {
    /// Duration (s) and RK4 step (s).
    duration: f64,
    step: f64,
}

fn v_of<const N: usize>(t: f64) -> SVector<f64, N> {
    // smooth, different per joint, |v| <= 4 rad/s^5 (a travel of about 1 rad in 0.5 s)
    SVector::from_fn(|i, _| 4.0 * (3.0 * t + i as f64).sin() * (1.0 + 0.3 * i as f64).recip())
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
    type Output = (f64, f64);

    fn visit<const N: usize, R: RobotModel<N>>(self) -> (f64, f64) {
        // start near rest at a generic configuration, motors at the static equilibrium
        let q = SVector::<f64, N>::from_fn(|i, _| 0.3 - 0.2 * i as f64);
        let g = R::gravity(&q).unwrap();
        let k = R::nominal_params().stiffness;
        let p = SVector::<f64, N>::from_fn(|i, _| q[i] + g[i] / k[i]);
        // p' = q' and m = g: q'' = q''' = 0 at the start, the motion comes from v
        let qd = SVector::from_fn(|i, _| 0.05 * (i as f64 + 1.0));
        let x0 = State {
            q,
            qd,
            p,
            pd: qd,
            m: g,
        };
        let t0 = R::terms(&x0).unwrap();
        let mut a: Aug<N> = (x0, [x0.q, x0.qd, t0.qdd, t0.q3, t0.q4]);
        let h = self.step;
        let steps = (self.duration / h).round() as usize;
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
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
            worst = worst.max((a.0.q - a.1[0]).amax());
            scale = scale.max((a.1[0] - x0.q).amax());
        }
        (worst, scale)
    }
}

#[test]
fn control_6_makes_q5_equal_v_on_planar2_and_panda() {
    for name in ["planar2", "panda"] {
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
        let (coarse, travel) = run(5e-4);
        let (fine, _) = run(2.5e-4);
        eprintln!(
            "{name}: max |q - z1| = {coarse:.3e} (h = 5e-4 s), {fine:.3e} (h = 2.5e-4 s) over a travel of {travel:.3} rad"
        );
        assert!(travel > 0.1, "{name}: the motion must be non-trivial");
        // If q^(5) = v holds, the only difference between q and z1 is the
        // RK4 error of the two integrations: fourth order in h, so halving h
        // divides it by about 16 (at least 8 is required here), down to a
        // rounding floor near 1e-12 rad. A model error (a wrong a6 or Bd)
        // would not shrink with h.
        let converges = fine < coarse / 8.0 || fine < 1e-11;
        assert!(
            converges,
            "{name}: the discrepancy does not shrink with the step: {coarse:e} -> {fine:e}"
        );
        assert!(
            fine < 1e-8 * travel,
            "{name}: q deviates from the five-fold integral of v by {fine:e}"
        );
    }
}
