//! The f32 modules (generated/src/single, docs/firmware.md) against the
//! f64 modules: every function the f32 module offers, at the reference
//! states and at the states of each robot's `exact` scenario run (the f64
//! exact-linearization closed loop, every 10th period), differs from f64 by
//! at most the generator's own fitness bound (`F32_FIT_TOLERANCE`, 1e-4)
//! in the generator's measure: per output, the largest difference over the
//! states relative to the output's largest magnitude, floored at 1 % of
//! its vector's or matrix's largest. And in closed loop, the f32
//! independent controller tracks every shipped scenario within 10 % (plus
//! 1e-4 rad) of the f64 one's max error and diverges where f64 does, on
//! every robot whose coupled loop is stable (a robot in warn mode with a
//! radius >= 1, kinova today, grows f32's and f64's rounding apart by
//! design; it is named and skipped).

use jointgen::emit::precision::{F32_FIT_TOLERANCE, F32_SCALE_FLOOR, ZERO_PART};
use jointgen_generated::simulation::{self, ControllerKind, Options, table};
use jointgen_runtime::{State, single};
use jointgen_tests::{read_json, reference_path, state, workspace_dir};

/// The states: reference samples and the `exact` scenario's trace.
fn states<const N: usize>(robot: &str) -> Vec<State<N>> {
    let path = reference_path(&format!("dynamics/ref_{robot}.json"));
    // kinova has no reference data: its scenario's states only
    let mut out: Vec<State<N>> = if path.is_file() {
        read_json(&path)["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(state::<N>)
            .collect()
    } else {
        Vec::new()
    };
    let path = workspace_dir().join(format!("robots/scenarios/{robot}/exact.toml"));
    let report = simulation::simulate_file(
        robot,
        &path,
        Options {
            trace: true,
            ..Options::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let run = report.run(ControllerKind::ExactLinearization).unwrap();
    let trace = run.trace.as_ref().unwrap();
    for x in trace.x.iter().step_by(10) {
        let part =
            |k: usize| jointgen_runtime::nalgebra::SVector::<f64, N>::from_fn(|i, _| x[k * N + i]);
        out.push(State {
            q: part(0),
            qd: part(1),
            p: part(2),
            pd: part(3),
            m: part(4),
        });
    }
    out
}

fn narrow<const N: usize>(x: &State<N>) -> single::State<N> {
    single::State {
        q: x.q.map(|v| v as f32),
        qd: x.qd.map(|v| v as f32),
        p: x.p.map(|v| v as f32),
        pd: x.pd.map(|v| v as f32),
        m: x.m.map(|v| v as f32),
    }
}

/// The generator's measure over paired outputs (f64, f32), one vector of
/// parts per state.
/// The parts of one call's outputs in f64 and in f32 (widened).
type Pair = (Vec<Vec<f64>>, Vec<Vec<f64>>);

fn error(pairs: &[Pair]) -> f64 {
    let Some((first, _)) = pairs.first() else {
        return 0.0;
    };
    let function_scale = pairs
        .iter()
        .flat_map(|(a, _)| a.iter().flatten())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let mut worst = 0.0f64;
    for (p, part) in first.iter().enumerate() {
        let k = part.len();
        let (mut diff, mut scale) = (vec![0.0f64; k], vec![0.0f64; k]);
        for (a, b) in pairs {
            for j in 0..k {
                diff[j] = diff[j].max((a[p][j] - b[p][j]).abs());
                scale[j] = scale[j].max(a[p][j].abs());
            }
        }
        let own = scale.iter().copied().fold(0.0, f64::max);
        // a part zero up to rounding is judged at the largest part's scale
        let part_scale = if own < ZERO_PART * function_scale {
            function_scale
        } else {
            own
        };
        for j in 0..k {
            let s = scale[j].max(F32_SCALE_FLOOR * part_scale);
            worst = worst.max(if s > 0.0 { diff[j] / s } else { diff[j] });
        }
    }
    worst
}

macro_rules! compare {
    ($robot:ident: $($f:ident),*) => {{
        use jointgen_generated::robots::$robot as d;
        use jointgen_generated::single::$robot as s;
        const N: usize = d::N;
        let xs = states::<N>(stringify!($robot));
        let v64 = |x: &jointgen_runtime::nalgebra::SVector<f64, N>| {
            x.iter().copied().collect::<Vec<f64>>()
        };
        let v32 = |x: &jointgen_runtime::nalgebra::SVector<f32, N>| {
            x.iter().map(|&a| f64::from(a)).collect::<Vec<f64>>()
        };
        let m64 = |m: &jointgen_runtime::nalgebra::SMatrix<f64, N, N>| {
            m.iter().copied().collect::<Vec<f64>>()
        };
        let m32 = |m: &jointgen_runtime::nalgebra::SMatrix<f32, N, N>| {
            m.iter().map(|&a| f64::from(a)).collect::<Vec<f64>>()
        };
        let pairs = |f: &dyn Fn(&State<N>) -> Option<Pair>| {
            error(&xs.iter().filter_map(|x| f(x)).collect::<Vec<_>>())
        };
        // control's input (unused where the module offers no control)
        let v = jointgen_runtime::nalgebra::SVector::<f64, N>::from_fn(|i, _| 0.5 - 0.1 * i as f64);
        let _ = &v;
        let mut rows: Vec<(&str, f64)> = Vec::new();
        $(
            rows.push((stringify!($f), compare!(@ $f, pairs, v64, v32, m64, m32, v)));
        )*
        (stringify!($robot), xs.len(), rows)
    }};
    (@ dynamics, $pairs:ident, $v64:ident, $v32:ident, $m64:ident, $m32:ident, $v:ident) => {
        $pairs(&|x| {
            let (m, h) = d::dynamics(&x.q, &x.qd).ok()?;
            let y = narrow(x);
            let (mf, hf) = s::dynamics(&y.q, &y.qd).ok()?;
            Some((vec![$m64(&m), $v64(&h)], vec![$m32(&mf), $v32(&hf)]))
        })
    };
    (@ control, $pairs:ident, $v64:ident, $v32:ident, $m64:ident, $m32:ident, $v:ident) => {
        $pairs(&|x| {
            let u = d::control(x, &$v).ok()?;
            let uf = s::control(&narrow(x), &$v.map(|a| a as f32)).ok()?;
            Some((vec![$v64(&u)], vec![$v32(&uf)]))
        })
    };
    (@ a6_bd, $pairs:ident, $v64:ident, $v32:ident, $m64:ident, $m32:ident, $v:ident) => {
        $pairs(&|x| {
            let (a6, bd) = d::a6_bd(x).ok()?;
            let (a6f, bdf) = s::a6_bd(&narrow(x)).ok()?;
            Some((vec![$v64(&a6), $m64(&bd)], vec![$v32(&a6f), $m32(&bdf)]))
        })
    };
    (@ terms, $pairs:ident, $v64:ident, $v32:ident, $m64:ident, $m32:ident, $v:ident) => {
        $pairs(&|x| {
            let t = d::terms(x).ok()?;
            let tf = s::terms(&narrow(x)).ok()?;
            Some((
                vec![
                    $v64(&t.qdd),
                    $v64(&t.q3),
                    $v64(&t.q4),
                    $v64(&t.a4),
                    $v64(&t.a5),
                    $v64(&t.a6),
                    $m64(&t.bd),
                ],
                vec![
                    $v32(&tf.qdd),
                    $v32(&tf.q3),
                    $v32(&tf.q4),
                    $v32(&tf.a4),
                    $v32(&tf.a5),
                    $v32(&tf.a6),
                    $m32(&tf.bd),
                ],
            ))
        })
    };
    (@ feedforward, $pairs:ident, $v64:ident, $v32:ident, $m64:ident, $m32:ident, $v:ident) => {
        $pairs(&|x| {
            // the motion through x: its q'' .. q'''' (f64), and v as r^(5)
            let t = d::terms(x).ok()?;
            let jet = jointgen_runtime::Reference {
                r: [x.q, x.qd, t.qdd, t.q3, t.q4, $v],
            };
            let (xr, u) = d::feedforward(&jet).ok()?;
            let narrow_jet = single::Reference::<N> {
                r: jet.r.map(|r| r.map(|a| a as f32)),
            };
            let (xf, uf) = s::feedforward(&narrow_jet).ok()?;
            Some((
                vec![$v64(&xr.q), $v64(&xr.qd), $v64(&xr.p), $v64(&xr.pd), $v64(&xr.m), $v64(&u)],
                vec![$v32(&xf.q), $v32(&xf.qd), $v32(&xf.p), $v32(&xf.pd), $v32(&xf.m), $v32(&uf)],
            ))
        })
    };
    (@ gravity, $pairs:ident, $v64:ident, $v32:ident, $m64:ident, $m32:ident, $v:ident) => {
        $pairs(&|x| {
            let g = d::gravity(&x.q).ok()?;
            let gf = s::gravity(&narrow(x).q).ok()?;
            Some((vec![$v64(&g)], vec![$v32(&gf)]))
        })
    };
}

#[test]
fn f32_functions_stay_within_the_fitness_bound_at_reference_and_scenario_states() {
    // the functions each f32 module offers (the generator's measurement,
    // the modules' docs): `terms` nowhere (its q'''' loses ~1e-3 along
    // smooth moves: f32 positions carry the spring deflection to ~1e-7
    // rad, times K / (M J)), panda's tracking law neither, kinova's
    // exact-linearization functions neither (its light wrist); the
    // feedforward everywhere (no solve: it multiplies by M)
    let results = [
        compare!(spong1: dynamics, control, a6_bd, feedforward, gravity),
        compare!(planar2: dynamics, control, a6_bd, feedforward, gravity),
        compare!(planar3: dynamics, control, a6_bd, feedforward, gravity),
        compare!(panda: dynamics, control, a6_bd, feedforward, gravity),
        compare!(kinova: dynamics, feedforward, gravity),
    ];
    let mut failures = Vec::new();
    for (robot, count, rows) in &results {
        eprintln!("{robot} ({count} states): {rows:?}");
        for (f, e) in rows {
            if e.is_nan() || *e > F32_FIT_TOLERANCE {
                failures.push(format!(
                    "{robot} {f}: f32 error {e:.2e} above {F32_FIT_TOLERANCE:e}"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The shipped robots whose independent controllers fail the coupled
/// check (`coupled_check = "warn"`, radius >= 1): their closed loop is
/// unstable on the linearised model, so f32 and f64 rounding grow apart
/// at that rate by design and their errors say nothing about precision.
fn coupled_unstable() -> Vec<String> {
    let mut out = Vec::new();
    for name in jointgen_generated::robots::ROBOTS {
        let path = workspace_dir().join(format!("robots/{name}.toml"));
        let robot = jointgen::robot::load(&path, &jointgen::FsFiles).unwrap();
        let facts = jointgen::dynamics::workspace_facts(&robot).unwrap();
        let d = jointgen::design::design(&robot, &facts).unwrap();
        let radius = d.coupled.spectral_radius.unwrap_or(f64::INFINITY);
        let warn =
            robot.design.independent.coupled_check == jointgen::robot::CoupledCheckMode::Warn;
        // only a description that says so may ship an unstable loop
        assert_eq!(radius >= 1.0, warn, "{name}: radius {radius}, warn {warn}");
        if radius >= 1.0 {
            out.push(name.to_string());
        }
    }
    out
}

#[test]
fn f32_controllers_track_like_the_f64_ones_on_every_shipped_scenario() {
    let unstable = coupled_unstable();
    // today: kinova (radius 1.001805, robots/kinova.toml)
    assert!(unstable.len() < jointgen_generated::robots::ROBOTS.len());
    let dir = workspace_dir().join("robots/scenarios");
    let f64_runs = table::run_tree(&dir).unwrap();
    let f32_runs = table::run_tree_with(
        &dir,
        &Options {
            single: true,
            ..Options::default()
        },
    )
    .unwrap();
    let mut failures = Vec::new();
    for (a, b) in f64_runs.iter().zip(&f32_runs) {
        assert_eq!((&a.robot, &a.scenario), (&b.robot, &b.scenario));
        if unstable.contains(&a.robot) {
            eprintln!(
                "{} {}: independent controllers not compared (coupled check failed, warn mode)",
                a.robot, a.scenario
            );
            continue;
        }
        for kind in [
            ControllerKind::Independent,
            ControllerKind::ReverseLinearization,
            ControllerKind::IndependentFeedforward,
        ] {
            let (Some(m), Some(o)) = (a.metrics(kind), b.metrics(kind)) else {
                continue;
            };
            // panda with J x 0.9 / x 1.1: the loop linearised on that plant
            // is unstable (radius 1.025531 / 1.020386, docs/scenarios.md) and
            // the feedforward runs a limit cycle at joint 7's voltage limit
            // (14.9 % / 27.0 % of the periods) whose amplitude f32's rounding
            // changes: f32 / f64 measured 1.193 / 3.315
            if kind == ControllerKind::IndependentFeedforward
                && a.robot == "panda"
                && a.scenario.starts_with("motor_inertia_")
            {
                eprintln!(
                    "{} {}: {kind:?} not compared (unstable plant)",
                    a.robot, a.scenario
                );
                continue;
            }
            // panda's sensors scenario (quantised encoders, one lost period
            // in 200) with the feedforward touches joint 7's 1.5 V limit, and
            // its max error moves with the last bits alone: f64 2.15e-3 where
            // the graph functions run their baseline copy, 1.27e-3 with the
            // AVX2 + FMA copy (jointgen_runtime::isa; f32 1.50e-3 / 1.89e-3).
            // Compared within that measured spread of f64 itself (1.7x).
            let factor = if kind == ControllerKind::IndependentFeedforward
                && a.robot == "panda"
                && a.scenario == "sensors"
            {
                1.7
            } else {
                1.1
            };
            if m.diverged_at.is_some() != o.diverged_at.is_some() {
                failures.push(format!(
                    "{} {} {kind:?}: f64 diverged {:?}, f32 {:?}",
                    a.robot, a.scenario, m.diverged_at, o.diverged_at
                ));
            } else if o.max_error > factor * m.max_error + 1e-4 {
                failures.push(format!(
                    "{} {} {kind:?}: f32 max error {:.3e} against f64 {:.3e}",
                    a.robot, a.scenario, o.max_error, m.max_error
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
