//! The f32 measurement pool (`emit::precision::pool`): its second group
//! are states of smooth motions, mapped to x by the model. Checked here
//! through the graph itself: at those states q''' and q'''' stay within
//! what the moves can produce (0.8 rad over 1.5 s with the C^4
//! smoothstep), which they would not if p' or m were mapped wrongly, and
//! the anchor's states are far outside, which is why the group exists.

use jointgen::dynamics::ExactLinearization;
use jointgen::emit::precision::{F32_POOL, flat_map, pool};
use jointgen::robot::FsFiles;
use jointgen::sym::Tape;
use jointgen_tests::workspace_dir;

/// The largest |d^k/dt^k| of 0.8 * s(t / 1.5) over the move, with s the
/// smoothstep 126 t^5 - 420 t^6 + 540 t^7 - 315 t^8 + 70 t^9 (a fine grid).
fn bound(k: usize) -> f64 {
    let c = [0.0, 0.0, 0.0, 0.0, 0.0, 126.0, -420.0, 540.0, -315.0, 70.0];
    let mut worst: f64 = 0.0;
    for step in 0..=10_000 {
        let t = step as f64 / 10_000.0;
        let mut sum = 0.0;
        for (e, &ce) in c.iter().enumerate() {
            if e >= k {
                let falling: f64 = (0..k).map(|j| (e - j) as f64).product();
                sum += ce * falling * t.powi((e - k) as i32);
            }
        }
        worst = worst.max(sum.abs());
    }
    0.8 * worst / 1.5f64.powi(k as i32)
}

#[test]
fn trajectory_states_lie_on_smooth_motions_and_the_anchor_states_do_not() {
    let (b3, b4) = (bound(3), bound(4));
    for name in ["spong1", "panda", "kinova"] {
        let path = workspace_dir().join(format!("robots/{name}.toml"));
        let robot = jointgen::robot::load(&path, &FsFiles).unwrap();
        let el = ExactLinearization::new(&robot).unwrap();
        let groups = pool(&el.graph, robot.dof(), Some(&flat_map(&robot, &el)));
        assert_eq!(groups.len(), 2, "{name}");
        assert!(groups.iter().all(|g| g.len() == F32_POOL), "{name}");
        let (t3, t4) = (Tape::new(&el.graph, &el.q3), Tape::new(&el.graph, &el.q4));
        let largest =
            |tape: &Tape, x: &[f64]| tape.eval(x).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let (mut q3, mut q4) = (0.0f64, 0.0f64);
        for x in &groups[1] {
            q3 = q3.max(largest(&t3, x));
            q4 = q4.max(largest(&t4, x));
        }
        let (mut a3, mut a4) = (0.0f64, 0.0f64);
        for x in &groups[0] {
            a3 = a3.max(largest(&t3, x));
            a4 = a4.max(largest(&t4, x));
        }
        eprintln!(
            "{name}: trajectory max |q'''| {q3:.3e} (bound {b3:.3e}), |q''''| {q4:.3e} (bound {b4:.3e}); anchor {a3:.3e}, {a4:.3e}"
        );
        // the map is exact up to the rounding of the model's own terms
        // (q'''' is a small difference of terms ~K / (M J) larger)
        assert!(q3 <= b3 * (1.0 + 1e-9), "{name}: q''' {q3} > {b3}");
        assert!(q4 <= b4 * (1.0 + 1e-6), "{name}: q'''' {q4} > {b4}");
        // the moves are not trivial: the bound is nearly reached
        assert!(q3 > 0.2 * b3 && q4 > 0.2 * b4, "{name}: {q3} {q4}");
        // and the anchor's deflections give a4 .. a6 orders larger
        assert!(a4 > 100.0 * b4, "{name}: anchor q'''' {a4}");
    }
}
