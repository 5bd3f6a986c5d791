//! K_x and the regulator equations on the zero-order-hold model
//! (`controller_domain = "discrete"`): the placement against the sampled
//! poles and its continuous limit, the LQR gain against an independent
//! solution of the discrete Riccati equation, K_w1 equal in both domains,
//! the delay-compensated loop, and the setting read from a description.

use jointgen::design::{
    AxisSpec, KxDesign, Mat, PoleSet, design_axis, design_kx, design_kx_discrete, eigenvalues, zoh,
};
use jointgen::robot::{ControllerDomain, Measured};
use jointgen_tests::design::axis_a;

const TS: f64 = 1e-3;

fn spec(kx: KxDesign, delay: f64, domain: ControllerDomain) -> AxisSpec {
    AxisSpec {
        kx,
        observer: PoleSet::butterworth(6, 60.0).expect("poles"),
        reference: PoleSet::butterworth(6, 50.0).expect("poles"),
        ts: TS,
        delay,
        kalman: None,
        domain,
    }
}

/// exp(s Ts) of every pole of `p`.
fn sampled_poles(p: &PoleSet, ts: f64) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = p.real.iter().map(|&s| ((s * ts).exp(), 0.0)).collect();
    for &(re, im) in &p.pairs {
        let m = (re * ts).exp();
        v.push((m * (im * ts).cos(), m * (im * ts).sin()));
        v.push((m * (im * ts).cos(), -m * (im * ts).sin()));
    }
    v
}

fn nearest(eigs: &[jointgen::design::C64], z: (f64, f64)) -> f64 {
    eigs.iter()
        .map(|e| (e.re - z.0).hypot(e.im - z.1))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn placement_puts_phi_minus_gamma_k_at_exp_s_ts() {
    let model = axis_a(Measured::Link);
    // distinct poles: a Butterworth circle, slow and near the resonance
    // (45 rad/s), and an explicit set with two real poles
    let sets = [
        PoleSet::butterworth(5, 20.0).expect("poles"),
        PoleSet::butterworth(5, 40.0).expect("poles"),
        PoleSet::from_list(
            &[
                [-30.0, 0.0],
                [-50.0, 0.0],
                [-25.0, 20.0],
                [-25.0, -20.0],
                [-80.0, 0.0],
            ],
            5,
        )
        .expect("poles"),
    ];
    for ts in [1e-3, 4e-3] {
        let z = zoh(&model.a(), &model.b(), ts);
        for p in &sets {
            let k = design_kx_discrete(&model, &KxDesign::Place(p.clone()), ts).expect("place");
            let eigs = eigenvalues(&z.phi.sub(&z.gamma.mul(&k))).expect("eigenvalues");
            for want in sampled_poles(p, ts) {
                let d = nearest(&eigs, want);
                // placement and a 5 x 5 eigenvalue problem: ~1e-14 measured
                assert!(d < 1e-11, "Ts {ts}: exp(s Ts) = {want:?} missed by {d:e}");
            }
        }
    }
}

#[test]
fn placement_tends_to_the_continuous_gain_as_ts_shrinks() {
    let model = axis_a(Measured::Link);
    let p = PoleSet::butterworth(5, 20.0).expect("poles");
    let (kc, _) = design_kx(&model, &KxDesign::Place(p.clone())).expect("continuous");
    let mut previous = f64::INFINITY;
    for ts in [1e-3, 1e-4, 1e-5] {
        let kd = design_kx_discrete(&model, &KxDesign::Place(p.clone()), ts).expect("discrete");
        let rel = (0..5)
            .map(|j| (kd[(0, j)] - kc[(0, j)]).abs() / kc[(0, j)].abs().max(1e-300))
            .fold(0.0, f64::max);
        eprintln!("Ts = {ts:e}: max relative |Kd - Kc| = {rel:.3e}");
        // first order in Ts: the ZOH's half-period lag times the fastest
        // rate of the model (|s| Ts, 1 / T = 100 1/s), factor 10 margin
        assert!(rel < 10.0 * 100.0 * ts, "Ts = {ts}: {rel:e}");
        assert!(
            rel < previous,
            "Ts = {ts}: not converging ({rel:e} >= {previous:e})"
        );
        previous = rel;
    }
}

#[test]
fn lqr_gain_solves_the_discrete_riccati_equation() {
    let model = axis_a(Measured::Link);
    let (q, r) = ([1e4, 1.0, 1.0, 1.0, 1.0], 1.0);
    let k = design_kx_discrete(&model, &KxDesign::Lqr { q, r }, TS).expect("lqr");
    // Independent: value iteration of the Riccati difference equation
    // from S = Qd until it stops moving (plain products, no doubling).
    let z = zoh(&model.a(), &model.b(), TS);
    let (phi, gamma) = (&z.phi, &z.gamma);
    let qd = Mat::diag(&q).scale(TS);
    let rd = r * TS;
    let mut s = qd.clone();
    let mut iterations = 0;
    loop {
        let gs = gamma.t().mul(&s);
        let denom = rd + gs.mul(gamma)[(0, 0)];
        let kk = gs.mul(phi).scale(1.0 / denom);
        let next = qd
            .add(&phi.t().mul(&s).mul(phi))
            .sub(&kk.t().mul(&kk).scale(denom));
        let change = next.sub(&s).max_abs();
        s = next;
        iterations += 1;
        if change <= 1e-15 * s.max_abs() || iterations > 2_000_000 {
            break;
        }
    }
    let gs = gamma.t().mul(&s);
    let want = gs.mul(phi).scale(1.0 / (rd + gs.mul(gamma)[(0, 0)]));
    let rel = (0..5)
        .map(|j| (k[(0, j)] - want[(0, j)]).abs() / want.max_abs())
        .fold(0.0, f64::max);
    eprintln!("discrete LQR vs value iteration ({iterations} steps): {rel:.3e}");
    assert!(iterations <= 2_000_000, "value iteration did not settle");
    // both converge to the same fixed point; the iteration's stopping
    // rule leaves ~1e-12 relative
    assert!(rel < 1e-9, "{rel:e}");
    // and the loop is stable, as LQR guarantees
    let rho = eigenvalues(&phi.sub(&gamma.mul(&k)))
        .expect("eigenvalues")
        .iter()
        .map(|e| e.re.hypot(e.im))
        .fold(0.0, f64::max);
    assert!(rho < 1.0, "{rho}");
    // with the continuous LQR as the limit (same weights): close at 1 ms
    let (kc, _) = design_kx(&model, &KxDesign::Lqr { q, r }).expect("continuous lqr");
    let drift = (0..5)
        .map(|j| (k[(0, j)] - kc[(0, j)]).abs() / kc[(0, j)].abs().max(1e-300))
        .fold(0.0, f64::max);
    eprintln!("discrete vs continuous LQR at Ts = 1 ms: {drift:.3e} relative");
    assert!(drift < 0.5, "{drift}");
}

#[test]
fn kw1_agrees_in_both_domains_for_the_same_kx() {
    // For the constant coupling w1 the regulator equations are an
    // equilibrium condition, which the ZOH model shares with (49): given
    // the same K_x both domains must give the same K_w1.
    let model = axis_a(Measured::Link);
    let p = PoleSet::butterworth(5, 20.0).expect("poles");
    let kx = design_kx_discrete(&model, &KxDesign::Place(p), TS).expect("place");
    let cont = jointgen::design::axis_regulator(&model, &kx).expect("continuous");
    let disc = jointgen::design::axis_regulator_discrete(&model, &kx, TS).expect("discrete");
    let (a, b) = (cont.kw[(0, 0)], disc.kw[(0, 0)]);
    assert!((a - b).abs() <= 1e-10 * a.abs(), "Kw1 {a} vs {b}");
    // ... but not the same K_w2: the reference terms differ at first order
    let d2 = (1..7)
        .map(|j| (cont.kw[(0, j)] - disc.kw[(0, j)]).abs() / cont.kw[(0, j)].abs().max(1e-300))
        .fold(0.0, f64::max);
    assert!(d2 > 1e-6, "Kw2 should differ: {d2:e}");
    assert!(disc.residual < 1e-12, "residual {:e}", disc.residual);
}

#[test]
fn the_delay_compensated_loop_keeps_the_sampled_poles() {
    // With a computation delay the controller predicts its estimate to
    // the instant u acts; on the exact axis the loop's eigenvalues are
    // then the requested exp(s Ts) (and the observer's, and the delay's
    // zeros), for delays of a quarter, half and a whole period.
    let model = axis_a(Measured::Link);
    let p = PoleSet::butterworth(5, 20.0).expect("poles");
    for delay in [0.25 * TS, 0.5 * TS, TS] {
        let out = design_axis(
            &model,
            &spec(
                KxDesign::Place(p.clone()),
                delay,
                ControllerDomain::Discrete,
            ),
        )
        .expect("design");
        let eigs = out.eig41_discrete.expect("sampled eigenvalues");
        for want in sampled_poles(&p, TS) {
            let d = nearest(&eigs, want);
            assert!(d < 1e-9, "delay {delay}: {want:?} missed by {d:e}");
        }
    }
}

#[test]
fn a_description_selects_the_domain_and_a_bad_value_is_located() {
    use jointgen::robot::{MemFiles, parse};
    use std::path::Path;
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../robots/planar2.toml"
    ))
    .expect("planar2");
    assert!(
        !base.contains("controller_domain"),
        "planar2 sets no domain"
    );
    let with = |value: &str| {
        if base.contains("\n[design.independent]\n") {
            base.replacen(
                "\n[design.independent]\n",
                &format!("\n[design.independent]\ncontroller_domain = {value}\n"),
                1,
            )
        } else {
            format!("{base}\n[design.independent]\ncontroller_domain = {value}\n")
        }
    };
    let load = |text: &str| parse(Path::new("planar2.toml"), text.as_bytes(), &MemFiles::new());
    let robot = load(&with("\"discrete\"")).expect("loads");
    assert_eq!(
        robot.design.independent.controller_domain,
        ControllerDomain::Discrete
    );
    let default = load(&base).expect("loads");
    assert_eq!(
        default.design.independent.controller_domain,
        ControllerDomain::Continuous
    );
    let bad = with("\"zoh\"");
    let err = load(&bad).expect_err("refused");
    let text = jointgen::frontend::render_error(&err);
    let line = bad
        .lines()
        .position(|l| l.starts_with("controller_domain"))
        .expect("line")
        + 1;
    assert!(
        text.contains("design.independent.controller_domain")
            && text.contains(&format!("planar2.toml:{line}:"))
            && text.contains("continuous")
            && text.contains("discrete"),
        "{text}"
    );
}
