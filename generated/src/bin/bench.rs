//! `bench`: ns per call of the generated functions of every robot in
//! robots/, measured the way ../shared/reference/anchor/ times the
//! CasADi-generated C (README.md "Performance" has the command):
//!
//! - a pool of 256 inputs from the anchor's 64-bit LCG
//!   (s <- 6364136223846793005 s + 1442695040888963407, seed
//!   0x9E3779B97F4A7C15, advanced before every draw, r = (s >> 11) 2^-53),
//!   per pool entry and joint six draws: q ~ U(-1.5, 1.5), q' ~ U(-1, 1),
//!   p = q + U(-0.01, 0.01), p' ~ U(-1, 1), m ~ U(-10, 10), v ~ U(-5, 5);
//! - call k uses entry k mod 256; every output element is added to one
//!   accumulator, which is printed (results are consumed);
//! - calibration: N = 1000, time N calls; if that took more than 0.05 s,
//!   N = floor(N target / elapsed) + 1, else N <- 4N (at most 8 rounds);
//! - 7 repeats of N calls, each timed as a whole with a monotonic clock;
//!   ns per call = elapsed / N; reported: the median.
//!
//! `control_p99_ns` times single calls one by one (100 000 calls, the
//! median overhead of back-to-back clock reads measured and subtracted) and
//! reports the 99th percentile. The generated functions live in the library
//! crate and are not `#[inline]`, so nothing of them is inlined into the
//! timing loop (the anchor links a separately compiled object, no LTO).
//!
//! ```text
//! cargo run --release -p jointgen-generated --bin bench -- --json [--target S] [ROBOT ...]
//! ```

use std::hint::black_box;
use std::time::Instant;

use jointgen_generated::robots;
use jointgen_generated::runtime::nalgebra::SVector;
use jointgen_generated::runtime::{
    IndependentController, Measurements, Reference, RobotModel, RobotVisitor, State,
    StateEstimator, Variant,
};

const POOL: usize = 256;

/// The anchor's LCG (README of ../shared/reference/anchor).
struct Lcg(u64);

impl Lcg {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let r = (self.0 >> 11) as f64 * (1.0 / 9007199254740992.0);
        lo + (hi - lo) * r
    }
}

fn pool<const N: usize>() -> Vec<(State<N>, SVector<f64, N>)> {
    let mut rng = Lcg(0x9E3779B97F4A7C15);
    (0..POOL)
        .map(|_| {
            let mut x = State::<N>::zeros();
            let mut v = SVector::<f64, N>::zeros();
            for i in 0..N {
                x.q[i] = rng.uniform(-1.5, 1.5);
                x.qd[i] = rng.uniform(-1.0, 1.0);
                x.p[i] = x.q[i] + rng.uniform(-0.01, 0.01);
                x.pd[i] = rng.uniform(-1.0, 1.0);
                x.m[i] = rng.uniform(-10.0, 10.0);
                v[i] = rng.uniform(-5.0, 5.0);
            }
            (x, v)
        })
        .collect()
}

/// Median ns per call of `f(k)` over 7 repeats, with the anchor's calibration.
fn time_calls(target: f64, mut f: impl FnMut(usize) -> f64) -> (f64, f64) {
    let mut acc = 0.0;
    let mut iters: usize = 1000;
    for _ in 0..8 {
        let t0 = Instant::now();
        for k in 0..iters {
            acc += f(k);
        }
        let dt = t0.elapsed().as_secs_f64();
        if dt > 0.05 {
            iters = (iters as f64 * target / dt) as usize + 1;
            break;
        }
        iters *= 4;
    }
    let mut ns = [0.0; 7];
    for r in &mut ns {
        let t0 = Instant::now();
        for k in 0..iters {
            acc += f(k);
        }
        *r = t0.elapsed().as_secs_f64() * 1e9 / iters as f64;
    }
    ns.sort_by(f64::total_cmp);
    (ns[3], acc)
}

/// The 99th percentile of single calls, clock overhead subtracted.
fn p99_calls(mut f: impl FnMut(usize) -> f64) -> (f64, f64, f64) {
    const CALLS: usize = 100_000;
    let mut overhead: Vec<f64> = (0..10_000)
        .map(|_| {
            let a = Instant::now();
            let b = Instant::now();
            (b - a).as_nanos() as f64
        })
        .collect();
    overhead.sort_by(f64::total_cmp);
    let clock = overhead[overhead.len() / 2];
    let mut acc = 0.0;
    let mut samples: Vec<f64> = (0..CALLS)
        .map(|k| {
            let a = Instant::now();
            acc += f(k);
            let b = Instant::now();
            (b - a).as_nanos() as f64 - clock
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    (samples[CALLS * 99 / 100], clock, acc)
}

struct Bench {
    target: f64,
}

#[derive(Debug)]
struct Report {
    control_ns: f64,
    control_p99_ns: f64,
    clock_overhead_ns: f64,
    control_full_ns: f64,
    a6_ns: f64,
    dynamics_ns: f64,
    plant_ns: f64,
    estimator_step_ns: f64,
    independent_step_ns: f64,
    feedforward_ns: f64,
    reference_step_ns: f64,
    lookahead_ns: f64,
    ops_control: usize,
    ops_control_full: usize,
    ops_a6: usize,
    accumulator: f64,
}

impl RobotVisitor for Bench {
    type Output = Report;

    fn visit<const N: usize, R: RobotModel<N>>(self) -> Report {
        let inputs = pool::<N>();
        let at = |k: usize| &inputs[k % POOL];
        let sum = |v: &SVector<f64, N>| v.iter().sum::<f64>();
        let mut acc = 0.0;
        let (control_ns, a) = time_calls(self.target, |k| {
            let (x, v) = at(k);
            R::control(black_box(x), black_box(v)).map_or(0.0, |u| sum(&u))
        });
        acc += a;
        let (control_p99_ns, clock, a) = p99_calls(|k| {
            let (x, v) = at(k);
            R::control(black_box(x), black_box(v)).map_or(0.0, |u| sum(&u))
        });
        acc += a;
        let refs: Vec<Reference<N>> = inputs
            .iter()
            .map(|(x, v)| Reference {
                r: [x.q, x.qd, *v, -*v, x.pd, *v],
            })
            .collect();
        let (control_full_ns, a) = time_calls(self.target, |k| {
            let (x, _) = at(k);
            R::tracking_control(black_box(x), black_box(&refs[k % POOL])).map_or(0.0, |u| sum(&u))
        });
        acc += a;
        // control (6)+(8) with the module's lookahead (`sim::lookahead_control`:
        // terms and feedforward; where LOOKAHEAD is 0 it is tracking_control)
        let (lookahead_ns, a) = time_calls(self.target, |k| {
            let (x, _) = at(k);
            jointgen_runtime::sim::lookahead_control::<N, R>(
                black_box(x),
                black_box(&refs[k % POOL]),
                black_box(&refs[(k + 1) % POOL]),
            )
            .map_or(0.0, |u| sum(&u))
        });
        acc += a;
        let (a6_ns, a) = time_calls(self.target, |k| {
            let (x, _) = at(k);
            R::a6_bd(black_box(x)).map_or(0.0, |(a6, bd)| sum(&a6) + bd.iter().sum::<f64>())
        });
        acc += a;
        let (dynamics_ns, a) = time_calls(self.target, |k| {
            let (x, _) = at(k);
            R::dynamics(black_box(&x.q), black_box(&x.qd))
                .map_or(0.0, |(m, h)| m.iter().sum::<f64>() + sum(&h))
        });
        acc += a;
        // one evaluation of the plant's vector field: exact linearization's
        // prediction across the delay (runtime sim::predict) costs 4 per
        // RK4 step
        let params = R::nominal_params();
        let (plant_ns, a) = time_calls(self.target, |k| {
            let (x, v) = at(k);
            R::plant(black_box(&params), black_box(x), black_box(v))
                .map_or(0.0, |d| sum(&d.qd) + sum(&d.m))
        });
        acc += a;
        // the state estimator of exact linearization (1 RK4 step per period,
        // as the simulation runs it): one step from a pool state (an
        // estimator left to run on unrelated measurements drifts into
        // subnormal and non-finite territory and times that instead)
        let mut est = StateEstimator::<N, R>::new(at(0).0, at(0).1, 1);
        let (estimator_step_ns, a) = time_calls(self.target, |k| {
            let (x, v) = at(k);
            est.reset(*x, *v);
            let y = Measurements::positions(x.q.add_scalar(1e-4), x.p);
            est.step(black_box(&y))
                .map_or(0.0, |xe| sum(&xe.qd) + sum(&xe.m))
        });
        acc += a;
        // one controller fed pool measurements; reset every pool round so the
        // open-loop controller state stays in range
        let mut c = R::controller(Variant::Independent).expect("every robot offers control (56)");
        let (independent_step_ns, a) = time_calls(self.target, |k| {
            let (x, _) = at(k);
            if k % POOL == 0 {
                let _ = c.reset(&x.q, &x.q);
            }
            c.step(black_box(&x.q), black_box(&x.p))
                .map_or(0.0, |u| sum(&u))
        });
        acc += a;
        // the reference's nominal state and command: a pool state's q, q'
        // and its v as r .. r^(5) (q'' .. q'''' of the pool's p', m are
        // not needed: any jet is a valid reference)
        let jet = |k: usize| {
            let (x, v) = at(k);
            Reference {
                r: [x.q, x.qd, x.pd, x.qd, x.pd, *v],
            }
        };
        let (feedforward_ns, a) = time_calls(self.target, |k| {
            R::feedforward(black_box(&jet(k))).map_or(0.0, |(x, u)| sum(&x.m) + sum(&u))
        });
        acc += a;
        // one reference-mode step: feedforward (and, with a delay, dynamics
        // for y_ref) and the
        // per-axis step on the deviation
        let (reference_step_ns, a) = time_calls(self.target, |k| {
            let (x, _) = at(k);
            if k % POOL == 0 {
                let _ = c.reset_reference(&x.q, &jet(k));
            }
            c.step_reference(black_box(&x.p), black_box(&jet(k)))
                .map_or(0.0, |u| sum(&u))
        });
        acc += a;
        Report {
            control_ns,
            control_p99_ns,
            clock_overhead_ns: clock,
            control_full_ns,
            lookahead_ns,
            a6_ns,
            dynamics_ns,
            plant_ns,
            estimator_step_ns,
            independent_step_ns,
            feedforward_ns,
            reference_step_ns,
            ops_control: R::OPS.control,
            ops_control_full: R::OPS.control_full,
            ops_a6: R::OPS.a6,
            accumulator: acc,
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut json = false;
    let mut target = 0.3;
    let mut anchor: Option<String> = None;
    let mut c_bench: Option<String> = None;
    let mut portable: Option<String> = None;
    let mut names: Vec<String> = Vec::new();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--json" => json = true,
            "--anchor" => match args.next() {
                Some(f) => anchor = Some(f),
                None => {
                    eprintln!(
                        "usage: bench --anchor ANCHOR.json (the stdout of the anchor's run.sh)"
                    );
                    std::process::exit(2);
                }
            },
            "--c" => c_bench = args.next(),
            "--portable" => portable = args.next(),
            "--target" => match args.next().and_then(|t| t.parse().ok()) {
                Some(t) => target = t,
                None => {
                    eprintln!("usage: bench [--json] [--target SECONDS] [ROBOT ...]");
                    std::process::exit(2);
                }
            },
            "-h" | "--help" => {
                println!(
                    "usage: bench [--json] [--target SECONDS_PER_REPEAT] [--anchor ANCHOR.json]\n\
                     \x20            [--c C.json] [--portable BENCH.json] [ROBOT ...]\n\n\
                     --anchor: also print a markdown table beside the CasADi C anchor's\n\
                     results (stdout of ../shared/reference/anchor/run.sh) on stderr\n\
                     --c: with --anchor, a table of the generated C (scripts/c-bench.c's\n\
                     JSON per robot) beside the anchor's C\n\
                     --portable: the JSON of this binary built without target-cpu, for a\n\
                     table of portable against this (native) build"
                );
                return;
            }
            name => names.push(name.to_owned()),
        }
    }
    if names.is_empty() {
        names = robots::ROBOTS.iter().map(|s| s.to_string()).collect();
    }
    let mut out = serde_json::Map::new();
    for name in &names {
        let Some(r) = robots::dispatch(name, Bench { target }) else {
            eprintln!(
                "unknown robot `{name}`; known: {}",
                robots::ROBOTS.join(" ")
            );
            std::process::exit(2);
        };
        eprintln!(
            "{name}: control {:.1} ns (p99 {:.1}), control+tracking {:.1} ns, with lookahead {:.1} ns, a6+Bd {:.1} ns, M+h {:.1} ns, independent step {:.1} ns, feedforward {:.1} ns, reference step {:.1} ns, {} ops",
            r.control_ns,
            r.control_p99_ns,
            r.control_full_ns,
            r.lookahead_ns,
            r.a6_ns,
            r.dynamics_ns,
            r.independent_step_ns,
            r.feedforward_ns,
            r.reference_step_ns,
            r.ops_control
        );
        out.insert(
            name.clone(),
            serde_json::json!({
                "control_ns": r.control_ns,
                "control_p99_ns": r.control_p99_ns,
                "clock_overhead_ns": r.clock_overhead_ns,
                "control_full_ns": r.control_full_ns,
                "lookahead_ns": r.lookahead_ns,
                "a6_ns": r.a6_ns,
                "dynamics_ns": r.dynamics_ns,
                "plant_ns": r.plant_ns,
                "estimator_step_ns": r.estimator_step_ns,
                "independent_step_ns": r.independent_step_ns,
                "feedforward_ns": r.feedforward_ns,
                "reference_step_ns": r.reference_step_ns,
                "ops_control": r.ops_control,
                "ops_control_full": r.ops_control_full,
                "ops_a6": r.ops_a6,
                "accumulator": r.accumulator,
            }),
        );
    }
    let v = serde_json::Value::Object(out);
    let read = |file: &str| -> serde_json::Value {
        match std::fs::read_to_string(file)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).map_err(|e| e.to_string()))
        {
            Ok(a) => a,
            Err(e) => {
                eprintln!("{file}: {e}");
                std::process::exit(2);
            }
        }
    };
    if let Some(file) = &anchor {
        let a = read(file);
        eprint!("{}", side_by_side(&names, &v, &a));
        if let Some(c) = &c_bench {
            eprint!("\n{}", c_beside_casadi(&names, &read(c), &a));
        }
    }
    if let Some(file) = &portable {
        eprint!("\n{}", portable_beside_native(&names, &read(file), &v));
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        println!("{v}");
    }
}

/// The README table: ours beside the anchor's medians, ratios jointgen /
/// CasADi (below 1: the generated Rust is faster). The anchor's JSON is the stdout
/// of its run.sh: one entry per robot with `u_ns_median`, `a6Bd_ns_median`
/// and `ops_u`.
fn side_by_side(names: &[String], ours: &serde_json::Value, anchor: &serde_json::Value) -> String {
    use std::fmt::Write;
    let get = |v: &serde_json::Value, k: &str| num(v, &[k]);
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| robot | ops u: jointgen / CasADi | u(x, v) ns: jointgen | CasADi C | jointgen / CasADi | (a6, Bd)(x) ns: jointgen | CasADi C | jointgen / CasADi | independent step ns |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|");
    for name in names {
        let o = &ours[name.as_str()];
        let a = anchor.get(name.as_str()).cloned().unwrap_or_default();
        let (ou, au) = (get(o, "control_ns"), get(&a, "u_ns_median"));
        let (oa, aa) = (get(o, "a6_ns"), get(&a, "a6Bd_ns_median"));
        let _ = writeln!(
            t,
            "| {name} | {} / {} | {} | {} | {} | {} | {} | {} | {} |",
            get(o, "ops_control").map_or("-".into(), |x| format!("{x:.0}")),
            get(&a, "ops_u").map_or("-".into(), |x| format!("{x:.0}")),
            cell(ou),
            cell(au),
            ratio(ou, au),
            cell(oa),
            cell(aa),
            ratio(oa, aa),
            cell(get(o, "independent_step_ns")),
        );
    }
    t
}

fn cell(x: Option<f64>) -> String {
    x.map_or("-".to_string(), |x| format!("{x:.1}"))
}

fn ratio(a: Option<f64>, b: Option<f64>) -> String {
    match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => format!("{:.2}x", a / b),
        _ => "-".to_string(),
    }
}

fn num(v: &serde_json::Value, path: &[&str]) -> Option<f64> {
    path.iter()
        .try_fold(v, |v, k| v.get(*k))
        .and_then(serde_json::Value::as_f64)
}

/// The generated C (scripts/c-bench.c, `gcc -O3 -march=native`) beside the
/// anchor's CasADi C, same protocol, same flags.
fn c_beside_casadi(names: &[String], c: &serde_json::Value, anchor: &serde_json::Value) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| robot | u(x, v) ns: jointgen C | CasADi C | jointgen C / CasADi | (a6, Bd)(x) ns: jointgen C | CasADi C | jointgen C / CasADi | independent step ns (C) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|");
    for name in names {
        let (o, a) = (&c[name.as_str()], &anchor[name.as_str()]);
        let (ou, au) = (num(o, &["control_ns", "median"]), num(a, &["u_ns_median"]));
        let (oa, aa) = (num(o, &["a6_bd_ns", "median"]), num(a, &["a6Bd_ns_median"]));
        let _ = writeln!(
            t,
            "| {name} | {} | {} | {} | {} | {} | {} | {} |",
            cell(ou),
            cell(au),
            ratio(ou, au),
            cell(oa),
            cell(aa),
            ratio(oa, aa),
            cell(num(o, &["step_ns", "median"])),
        );
    }
    t
}

/// The portable build (no target-cpu) beside this one.
fn portable_beside_native(
    names: &[String],
    portable: &serde_json::Value,
    native: &serde_json::Value,
) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| robot | control (6) ns: portable | native | portable / native | independent step ns: portable | native |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|");
    for name in names {
        let (p, n) = (&portable[name.as_str()], &native[name.as_str()]);
        let (pu, nu) = (num(p, &["control_ns"]), num(n, &["control_ns"]));
        let _ = writeln!(
            t,
            "| {name} | {} | {} | {} | {} | {} |",
            cell(pu),
            cell(nu),
            ratio(pu, nu),
            cell(num(p, &["independent_step_ns"])),
            cell(num(n, &["independent_step_ns"])),
        );
    }
    t
}
