//! The state estimator of exact linearization (`jointgen_runtime::
//! StateEstimator`, docs/design.md "State estimator"): convergence from a
//! wrong initial state on the exact model, behaviour under quantised
//! encoders, refused inputs, and exact linearization fed by it.

use jointgen_generated::robots::{panda, planar2};
use jointgen_generated::simulation::closed_loop::static_equilibrium;
use jointgen_generated::simulation::{ControllerKind, Options, simulate_file};
use jointgen_runtime::nalgebra::SVector;
use jointgen_runtime::sim::rk4_step;
use jointgen_runtime::{Error, Measurements, RobotModel, State, StateEstimator, vector};
use jointgen_tests::workspace_dir;

/// RK4 steps per period of the estimator's prediction (what the simulation
/// uses).
const STEPS: usize = jointgen_generated::simulation::closed_loop::ESTIMATOR_STEPS;
/// Plant sub-steps per period.
const SUBSTEPS: usize = 20;

/// |a - b| over the whole state, per component kind: (q, q', p, p', m).
fn errors<const N: usize>(a: &State<N>, b: &State<N>) -> [f64; 5] {
    [
        (a.q - b.q).amax(),
        (a.qd - b.qd).amax(),
        (a.p - b.p).amax(),
        (a.pd - b.pd).amax(),
        (a.m - b.m).amax(),
    ]
}

/// The true plant held at its static equilibrium at `q0` (nominal
/// parameters, the constant command that holds it), the estimator started
/// off by `offset` and fed the exact link and motor positions (quantised to
/// `resolution` = (link, motor) when given): the estimation error after
/// every period for `periods` periods.
fn run<const N: usize, R: RobotModel<N>>(
    q0: [f64; N],
    offset: &dyn Fn(&mut State<N>),
    resolution: Option<(f64, f64)>,
    periods: usize,
) -> Vec<[f64; 5]> {
    let params = R::nominal_params();
    let (mut x, u) = static_equilibrium::<N, R>(&params, &vector(q0)).expect("equilibrium");
    let mut start = x;
    offset(&mut start);
    let mut est = StateEstimator::<N, R>::new(start, u, STEPS);
    let count = |v: f64, r: f64| (v / r).round() * r;
    let h = R::SAMPLE_TIME / SUBSTEPS as f64;
    let mut out = Vec::with_capacity(periods);
    for _ in 0..periods {
        for _ in 0..SUBSTEPS {
            x = rk4_step::<N, R>(&params, &x, &u, h).expect("plant");
        }
        let y = match resolution {
            None => Measurements::positions(x.q, x.p),
            Some((rl, rm)) => Measurements::positions(
                SVector::from_fn(|i, _| count(x.q[i], rl)),
                SVector::from_fn(|i, _| count(x.p[i], rm)),
            ),
        };
        let xe = est.step(&y).expect("estimator step");
        est.set_applied(&u).expect("finite");
        out.push(errors(&xe, &x));
    }
    out
}

#[test]
fn the_estimate_converges_from_a_wrong_initial_state() {
    // off by 0.02 rad and 0.5 rad/s on both sides, 1 N m of motor torque
    fn off<const N: usize>(x: &mut State<N>) {
        x.q.add_scalar_mut(0.02);
        x.qd.add_scalar_mut(0.5);
        x.p.add_scalar_mut(-0.02);
        x.pd.add_scalar_mut(-0.5);
        x.m.add_scalar_mut(1.0);
    }
    let p2 = run::<2, planar2::Planar2>([-1.1, 0.4], &off::<2>, None, 200);
    let pa = run::<7, panda::Panda>(
        [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        &off::<7>,
        None,
        200,
    );
    for (name, e) in [("planar2", &p2), ("panda", &pa)] {
        let first = e[0];
        let at = |k: usize| e[k].iter().copied().fold(0.0, f64::max);
        eprintln!(
            "{name}: estimation error after 1, 10, 50, 200 periods: {:.2e} {:.2e} {:.2e} {:.2e} (first step per kind {first:?})",
            at(0),
            at(9),
            at(49),
            at(199)
        );
        // the measured positions are corrected at once (the velocities
        // take the kick: 20 rad/s on planar2 after the first period), the
        // rest follows at the designed rate, the slowest being the motor
        // torque's own lag e^(-Ts/T) (0.82 planar2, 0.61 panda): measured
        // 4.5e-5 after 50 periods on planar2
        assert!(first[0] < 1e-3 && first[2] < 1e-3, "{name}: {first:?}");
        assert!(at(49) < 1e-4, "{name}: {:?}", e[49]);
        // and stays converged: the prediction is the exact plant
        assert!(at(199) < 1e-9, "{name}: {:?}", e[199]);
    }
}

#[test]
fn quantised_encoders_leave_an_error_below_their_counts() {
    // planar2 at rest with 2^20-count link and 2^14 x 100-count motor
    // encoders, started right: the estimate of the measured positions stays
    // within the counts, the velocities within what a count per period is
    let (rl, rm) = (5.992e-6, 3.835e-6);
    let e = run::<2, planar2::Planar2>([-1.1, 0.4], &|_| {}, Some((rl, rm)), 2000);
    let rms = |k: usize| (e.iter().map(|x| x[k] * x[k]).sum::<f64>() / e.len() as f64).sqrt();
    let worst = |k: usize| e.iter().map(|x| x[k]).fold(0.0, f64::max);
    eprintln!(
        "planar2, quantised: RMS error q {:.2e} q' {:.2e} p {:.2e} p' {:.2e} m {:.2e}; max q {:.2e}",
        rms(0),
        rms(1),
        rms(2),
        rms(3),
        rms(4),
        worst(0)
    );
    assert!(worst(0) <= rl && worst(2) <= rl, "{:?}", e.last());
    assert!(rms(1) < rl / 1e-3 && rms(3) < rl / 1e-3, "velocities");
}

#[test]
fn non_finite_measurements_are_refused_and_change_nothing() {
    type P = planar2::Planar2;
    let params = P::nominal_params();
    let (x, u) = static_equilibrium::<2, P>(&params, &vector([0.3, -0.2])).expect("equilibrium");
    let mut est = StateEstimator::<2, P>::new(x, u, STEPS);
    let before = est;
    let bad = Measurements::positions(vector([f64::NAN, 0.0]), x.p);
    assert_eq!(est.step(&bad), Err(Error::NonFiniteInput));
    assert_eq!(est, before);
    assert_eq!(
        est.set_applied(&vector([0.0, f64::INFINITY])),
        Err(Error::NonFiniteInput)
    );
    assert_eq!(est, before);
    // a signal the robot does not measure is not read: planar2 declares no
    // torque sensor
    let mut y = Measurements::positions(x.q, x.p);
    y.torque = vector([f64::NAN, f64::NAN]);
    assert!(est.step(&y).is_ok());
}

#[test]
fn exact_linearization_on_the_estimator_tracks_within_a_milliradian() {
    // the `sensors` scenarios: 2^20-count link and 2^14 x 100-count motor
    // encoders, one period of delay, one period in 200 lost; exact
    // linearization reads the estimator fed those encoders
    for robot in ["planar2", "panda"] {
        let path = workspace_dir().join(format!("robots/scenarios/{robot}/sensors.toml"));
        let r = simulate_file(robot, &path, Options::default()).expect("runs");
        let m = r.metrics(ControllerKind::ExactLinearization).expect("EL");
        let j = r.to_json();
        assert_eq!(
            j["controllers"]["exact_linearization"]["measurement"],
            "estimator"
        );
        eprintln!(
            "{robot} sensors, EL on the estimator: max error {:.3e} rad, u noise {:?} V",
            m.max_error, m.u_noise_rms
        );
        assert!(!m.diverged && m.max_error < 1e-3, "{robot}: {m:?}");
        assert!(m.saturated_fraction < 0.01, "{robot}: {m:?}");
    }
}
