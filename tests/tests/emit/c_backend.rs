//! The C99 backend (docs/c-backend.md): every robot's C module compiles
//! warnings-clean under `gcc -std=c99 -Wall -Wextra -Werror -pedantic`
//! (at -O2, where gcc's flow analysis warns most), and the harness
//! `tests/fixtures/c/harness.c` running it agrees with the Rust module at
//! the reference states and at random states, returns the same error codes
//! for non-finite input (leaving its outputs untouched), and steps the
//! per-axis controller to the same commands, lost cycle and applied
//! command included. Hostile joint names reach C only in comments and
//! string literals, escaped: with those stripped, the module is the benign
//! one byte for byte, and it compiles with trigraphs enabled.
//!
//! Tolerances: the C and Rust bodies are the same straight-line program in
//! IEEE double without contraction (`-std=c99` turns it off; the tests'
//! Rust has no FMA target feature); only sin and cos come from different
//! libraries (glibc, the libm crate), so the results agree to rounding.
//! They are held to the reference tolerances (reference README: 1e-10 for
//! M, h, q'', 1e-8 for the rest, norm-wise with an absolute floor of 1),
//! the controller's commands to 1e-9, and the worst ratio is printed.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use jointgen::FsFiles;
use jointgen::emit::Float;
use jointgen::pipeline::{GenerateOptions, generate_c};
use jointgen_generated::robots;
use jointgen_runtime::{
    Error, IndependentController, Reference, RobotModel, RobotVisitor, State, Variant,
};
use jointgen_tests::{SplitMix64, normwise_ratio, read_json, reference_path, reference_rtol, rows};

/// The shipped robots: every module of `generated/` (robots/*.toml).
const ROBOTS: &[&str] = robots::ROBOTS;

fn gcc() -> String {
    std::env::var("JOINTGEN_CC").unwrap_or_else(|_| "gcc".into())
}

/// Writes the C module of `robots/NAME.toml` into `dir`.
fn write_c(name: &str, dir: &Path, float: Float) -> jointgen::emit::CModule {
    let path = jointgen_tests::workspace_dir().join(format!("robots/{name}.toml"));
    let robot = jointgen::robot::load(&path, &FsFiles).unwrap_or_else(|e| panic!("{e}"));
    let m = generate_c(&robot, &GenerateOptions::new(), float)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .module;
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(format!("{name}.h")), &m.header).unwrap();
    std::fs::write(dir.join(format!("{name}.c")), &m.source).unwrap();
    m
}

/// The harness for one module, compiled warnings-clean; `extra` flags
/// (e.g. `-trigraphs`).
fn harness(name: &str, dir: &Path, float: Float, extra: &[&str]) -> PathBuf {
    let exe = dir.join(format!("harness_{name}"));
    let upper = name.to_ascii_uppercase();
    let scalar = match float {
        Float::F64 => "double",
        Float::F32 => "float",
    };
    let fixture = jointgen_tests::tests_dir().join("fixtures/c/harness.c");
    let mut cmd = Command::new(gcc());
    cmd.args([
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-pedantic",
        "-O2",
    ])
    .args(extra)
    .arg(format!("-DJG_HEADER=\"{name}.h\""))
    .arg(format!("-DJG(x)={name}_##x"))
    .arg(format!("-DJG_CODE(x)={upper}_##x"))
    .arg(format!("-DJG_SCALAR={scalar}"))
    .arg("-I")
    .arg(dir)
    .arg(&fixture)
    .arg(dir.join(format!("{name}.c")))
    .arg("-lm")
    .arg("-o")
    .arg(&exe);
    if float == Float::F32 {
        cmd.arg("-DJG_NO_PLANT");
        let header = std::fs::read_to_string(dir.join(format!("{name}.h"))).unwrap();
        for f in absent_functions(name, &header) {
            cmd.arg(format!("-DJG_NO_{}", f.to_ascii_uppercase()));
        }
    }
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {} (the C tests need gcc): {e}", gcc()));
    assert!(
        out.status.success(),
        "{name}: gcc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

/// The harness's functions that the module `name` (header text `header`)
/// does not declare: an f32 module leaves out what measured unfit.
fn absent_functions(name: &str, header: &str) -> Vec<&'static str> {
    [
        "control",
        "tracking_control",
        "a6_bd",
        "terms",
        "feedforward",
    ]
    .into_iter()
    .filter(|f| !header.contains(&format!("int {name}_{f}(")))
    .collect()
}

/// The harness command of each function.
fn command_of(function: &str) -> &str {
    match function {
        "tracking_control" => "tracking",
        "a6_bd" => "a6bd",
        other => other,
    }
}

/// Runs the harness on `script`; one parsed line per command.
fn run(exe: &Path, script: &str) -> Vec<(i32, Vec<f64>)> {
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // written from a thread: the harness answers while it reads, and a
    // full stdout pipe would otherwise stall both
    let mut stdin = child.stdin.take().unwrap();
    let input = script.to_owned();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "harness failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let mut it = l.split_whitespace();
            let rc = it.next().unwrap().parse().unwrap();
            let vals = it
                .map(|t| match t {
                    "nan" | "-nan" => f64::NAN,
                    _ => t.parse().unwrap(),
                })
                .collect();
            (rc, vals)
        })
        .collect()
}

/// The C return code of a Rust error.
fn code(e: &Error) -> i32 {
    match e {
        Error::NonFiniteInput => 1,
        Error::NonFiniteResult => 2,
        Error::SingularMassMatrix { .. } => 3,
        Error::NotOffered => 4,
        other => panic!("no C code for {other:?}"),
    }
}

fn text(xs: impl IntoIterator<Item = f64>) -> String {
    xs.into_iter()
        .map(|x| format!("{x:e}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn x_flat<const N: usize>(x: &State<N>) -> Vec<f64> {
    [&x.q, &x.qd, &x.p, &x.pd, &x.m]
        .iter()
        .flat_map(|v| v.iter().copied())
        .collect()
}

/// One command and what the Rust module says it returns.
struct Case {
    command: String,
    key: &'static str,
    want: Result<Vec<f64>, i32>,
}

/// The Rust module's answers for one state.
fn cases_at<const N: usize, R: RobotModel<N>>(
    x: &State<N>,
    v: &[f64; N],
    r: &[[f64; N]; 6],
) -> Vec<Case> {
    let xs = text(x_flat(x));
    let vv = jointgen_runtime::vector(*v);
    let mut reference = Reference::hold(jointgen_runtime::vector(r[0]));
    for (d, rd) in r.iter().enumerate() {
        reference.r[d] = jointgen_runtime::vector(*rd);
    }
    let ok = |r: Result<Vec<f64>, Error>| r.map_err(|e| code(&e));
    vec![
        Case {
            command: format!(
                "dynamics {} {}",
                text(x.q.iter().copied()),
                text(x.qd.iter().copied())
            ),
            key: "M",
            want: ok(R::dynamics(&x.q, &x.qd).map(|(m, h)| {
                let mut o = rows(&m);
                o.extend(h.iter());
                o
            })),
        },
        Case {
            command: format!("control {xs} {}", text(v.iter().copied())),
            key: "u",
            want: ok(R::control(x, &vv).map(|u| u.iter().copied().collect())),
        },
        Case {
            command: format!("tracking {xs} {}", text(r.iter().flatten().copied())),
            key: "u",
            want: ok(R::tracking_control(x, &reference).map(|u| u.iter().copied().collect())),
        },
        Case {
            command: format!("a6bd {xs}"),
            key: "a6",
            want: ok(R::a6_bd(x).map(|(a6, bd)| {
                let mut o: Vec<f64> = a6.iter().copied().collect();
                o.extend(rows(&bd));
                o
            })),
        },
        Case {
            command: format!("terms {xs}"),
            key: "a6",
            want: ok(R::terms(x).map(|t| {
                let mut o = Vec::new();
                for v in [&t.qdd, &t.q3, &t.q4, &t.a4, &t.a5, &t.a6] {
                    o.extend(v.iter());
                }
                o.extend(rows(&t.bd));
                o
            })),
        },
        Case {
            command: format!("feedforward {}", text(r.iter().flatten().copied())),
            key: "u",
            want: ok(R::feedforward(&reference).map(|(x, u)| {
                let mut o = x_flat(&x);
                o.extend(u.iter());
                o
            })),
        },
        Case {
            command: format!("gravity {}", text(x.q.iter().copied())),
            key: "h",
            want: ok(R::gravity(&x.q).map(|g| g.iter().copied().collect())),
        },
        Case {
            command: format!("plant {xs} {}", text(v.iter().copied())),
            key: "qdd",
            want: ok(R::plant(&R::nominal_params(), x, &vv).map(|d| x_flat(&d))),
        },
    ]
}

/// The states: every reference sample (robots the reference data cover),
/// 24 random ones of the anchor's distribution, and one with a NaN entry
/// of each input in turn.
fn cases<const N: usize, R: RobotModel<N>>() -> Vec<Case> {
    let mut out = Vec::new();
    let mut rng = SplitMix64(0xC99);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.unit();
    let path = reference_path(&format!("dynamics/ref_{}.json", R::NAME));
    let mut states: Vec<(State<N>, [f64; N])> = if path.is_file() {
        read_json(&path)["samples"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let v = jointgen_tests::svec::<N>(&s["v"]);
                (jointgen_tests::state::<N>(s), jointgen_runtime::array(&v))
            })
            .collect()
    } else {
        // kinova: no reference data; the random states below only
        Vec::new()
    };
    for _ in 0..24 {
        let mut x = State::<N>::zeros();
        let mut v = [0.0; N];
        for (i, vi) in v.iter_mut().enumerate() {
            x.q[i] = u(-1.5, 1.5);
            x.qd[i] = u(-1.0, 1.0);
            x.p[i] = x.q[i] + u(-0.01, 0.01);
            x.pd[i] = u(-1.0, 1.0);
            x.m[i] = u(-10.0, 10.0);
            *vi = u(-5.0, 5.0);
        }
        states.push((x, v));
    }
    let mut nan = states[0].0;
    nan.pd[N - 1] = f64::NAN;
    states.push((nan, states[0].1));
    let mut nan_v = states[0].1;
    nan_v[0] = f64::NAN;
    states.push((states[0].0, nan_v));
    for (x, v) in &states {
        let mut r = [[0.0; N]; 6];
        for (d, rd) in r.iter_mut().enumerate() {
            for (i, e) in rd.iter_mut().enumerate() {
                *e = if d == 0 {
                    x.q[i] + u(-0.01, 0.01)
                } else {
                    u(-1.0, 1.0)
                };
            }
        }
        out.extend(cases_at::<N, R>(x, v, &r));
    }
    out
}

/// A controller run: reset, 300 steps along a moving reference and a
/// measurement near it, a lost cycle at step 100, an applied command 10 %
/// below the computed one at step 200; the commands at every step. With
/// `reference_mode` the same run through `reset_reference` and
/// `step_reference`, the reference's derivatives given.
fn controller_script<const N: usize, R: RobotModel<N>>(
    variant: Variant,
    reference_mode: bool,
) -> Option<(String, Vec<Vec<f64>>)> {
    let mut c = R::controller(variant)?;
    let y0: [f64; N] = std::array::from_fn(|i| 0.1 * (i as f64 + 1.0));
    // r = y0 + 0.2 (1 - cos 3t) and its derivatives
    let jet = |t: f64| -> Reference<N> {
        let (s, co) = (3.0 * t).sin_cos();
        let d = [
            0.2 * (1.0 - co),
            0.6 * s,
            1.8 * co,
            -5.4 * s,
            -16.2 * co,
            48.6 * s,
        ];
        let mut j = Reference::hold(jointgen_runtime::vector(y0));
        for (k, dk) in d.iter().enumerate() {
            j.r[k] = jointgen_runtime::vector(std::array::from_fn(|i| {
                if k == 0 { y0[i] + dk } else { *dk }
            }));
        }
        j
    };
    let jet_text = |j: &Reference<N>| text(j.r.iter().flat_map(|v| v.iter().copied()));
    let mut script = format!(
        "init {}\n",
        match variant {
            Variant::Independent => 0,
            Variant::ReverseLinearization => 1,
        }
    );
    if reference_mode {
        script.push_str(&format!("resetref {} {}\n", text(y0), jet_text(&jet(0.0))));
        c.reset_reference(&jointgen_runtime::vector(y0), &jet(0.0))
            .unwrap();
    } else {
        script.push_str(&format!("reset {} {}\n", text(y0), text(y0)));
        c.reset(&jointgen_runtime::vector(y0), &jointgen_runtime::vector(y0))
            .unwrap();
    }
    let mut want = Vec::new();
    for k in 0..300 {
        let t = k as f64 * R::SAMPLE_TIME;
        let j = jet(t);
        let r: [f64; N] = jointgen_runtime::array(&j.r[0]);
        let y: [f64; N] = std::array::from_fn(|i| r[i] - 0.01 * (20.0 * t + i as f64).sin());
        if k == 100 {
            script.push_str("lost\n");
            c.lost_cycle().unwrap();
            continue;
        }
        let u = if reference_mode {
            script.push_str(&format!("stepref {} {}\n", text(y), jet_text(&j)));
            c.step_reference(&jointgen_runtime::vector(y), &j).unwrap()
        } else {
            script.push_str(&format!("step {} {}\n", text(y), text(r)));
            c.step(&jointgen_runtime::vector(y), &jointgen_runtime::vector(r))
                .unwrap()
        };
        want.push(u.iter().copied().collect());
        if k == 200 {
            let applied: [f64; N] = std::array::from_fn(|i| 0.9 * u[i]);
            script.push_str(&format!("set {}\n", text(applied)));
            c.set_applied(&jointgen_runtime::vector(applied)).unwrap();
        }
    }
    Some((script, want))
}

struct Agree {
    dir: PathBuf,
}

impl RobotVisitor for Agree {
    type Output = Vec<String>;

    fn visit<const N: usize, R: RobotModel<N>>(self) -> Vec<String> {
        let exe = harness(R::NAME, &self.dir, Float::F64, &[]);
        let mut failures = Vec::new();
        let cases = cases::<N, R>();
        let script: String = cases.iter().map(|c| format!("{}\n", c.command)).collect();
        let got = run(&exe, &script);
        assert_eq!(got.len(), cases.len(), "{}: one line per command", R::NAME);
        let mut worst = 0.0f64;
        for (case, (rc, vals)) in cases.iter().zip(&got) {
            let head = case.command.split(' ').next().unwrap_or("");
            match &case.want {
                Ok(want) => {
                    if *rc != 0 {
                        failures.push(format!("{} {head}: C returned {rc}, Rust Ok", R::NAME));
                        continue;
                    }
                    let ratio = normwise_ratio(vals, want, reference_rtol(case.key));
                    worst = worst.max(ratio);
                    if ratio > 1.0 {
                        failures.push(format!(
                            "{} {head}: C differs from Rust by {ratio:.2} x tolerance",
                            R::NAME
                        ));
                    }
                }
                Err(code) => {
                    if rc != code {
                        failures.push(format!(
                            "{} {head}: C returned {rc}, Rust error code {code}",
                            R::NAME
                        ));
                    }
                    // the harness pre-fills 1234.5 (exact in binary, printed
                    // with 17 digits): anything else was written
                    if vals.iter().any(|&v| v != 1234.5) {
                        failures.push(format!("{} {head}: outputs written on error", R::NAME));
                    }
                }
            }
        }
        for (variant, reference_mode) in [
            (Variant::Independent, false),
            (Variant::ReverseLinearization, false),
            (Variant::Independent, true),
        ] {
            let Some((script, want)) = controller_script::<N, R>(variant, reference_mode) else {
                // not offered: C refuses it with NOT_OFFERED
                let got = run(&exe, "init 1\n");
                if got[0].0 != 4 {
                    failures.push(format!(
                        "{}: init of an unoffered variant gave {}",
                        R::NAME,
                        got[0].0
                    ));
                }
                continue;
            };
            let got = run(&exe, &script);
            let steps: Vec<&(i32, Vec<f64>)> = got
                .iter()
                .filter(|(rc, v)| *rc != 0 || !v.is_empty())
                .collect();
            if got.iter().any(|(rc, _)| *rc != 0) {
                failures.push(format!(
                    "{} {variant:?}: a controller call failed in C",
                    R::NAME
                ));
                continue;
            }
            assert_eq!(steps.len(), want.len(), "{}: one command per step", R::NAME);
            for (k, ((_, u), w)) in steps.iter().zip(&want).enumerate() {
                let ratio = normwise_ratio(u, w, 1e-9);
                worst = worst.max(ratio);
                if ratio > 1.0 {
                    failures.push(format!(
                        "{} {variant:?} step {k}: u differs by {ratio:.2} x tolerance",
                        R::NAME
                    ));
                    break;
                }
            }
        }
        eprintln!(
            "{}: C against Rust, worst error / tolerance {worst:.3e}",
            R::NAME
        );
        failures
    }
}

/// The f32 C module against the f64 Rust module at the same states: codes
/// equal, values within `F32_C_TOLERANCE` norm-wise (absolute floor 1).
struct AgreeF32 {
    dir: PathBuf,
}

/// The f32 C modules' agreement with f64: the generator offers a function
/// in f32 within 1e-4 per output at its own scale (emit::precision); the
/// norm-wise measure with an absolute floor of 1 is looser per entry and
/// tighter for small outputs, so it is held to the same 1e-4.
const F32_C_TOLERANCE: f64 = 1e-4;

impl RobotVisitor for AgreeF32 {
    type Output = Vec<String>;

    fn visit<const N: usize, R: RobotModel<N>>(self) -> Vec<String> {
        let exe = harness(R::NAME, &self.dir, Float::F32, &[]);
        let header = std::fs::read_to_string(self.dir.join(format!("{}.h", R::NAME))).unwrap();
        let absent: Vec<&str> = absent_functions(R::NAME, &header)
            .into_iter()
            .map(command_of)
            .collect();
        // the f32 module's docs name every function it left out and why
        for f in absent_functions(R::NAME, &header) {
            assert!(
                header.contains(&format!("{}_{f}: left out", R::NAME)),
                "{}: {f} is absent without its reason",
                R::NAME
            );
        }
        let cases: Vec<Case> = cases::<N, R>()
            .into_iter()
            .filter(|c| {
                let head = c.command.split(' ').next().unwrap_or("");
                head != "plant" && !absent.contains(&head)
            })
            .collect();
        let script: String = cases.iter().map(|c| format!("{}\n", c.command)).collect();
        let got = run(&exe, &script);
        let mut failures = Vec::new();
        let mut worst = 0.0f64;
        for (case, (rc, vals)) in cases.iter().zip(&got) {
            let head = case.command.split(' ').next().unwrap_or("");
            match &case.want {
                Ok(want) if *rc == 0 => {
                    let ratio = normwise_ratio(vals, want, F32_C_TOLERANCE);
                    worst = worst.max(ratio);
                    if ratio > 1.0 {
                        failures.push(format!(
                            "{} f32 {head}: {ratio:.2} x the f32 tolerance",
                            R::NAME
                        ));
                    }
                }
                Ok(_) => failures.push(format!("{} f32 {head}: C returned {rc}", R::NAME)),
                Err(code) if rc != code => failures.push(format!(
                    "{} f32 {head}: C returned {rc}, Rust error code {code}",
                    R::NAME
                )),
                Err(_) => {}
            }
        }
        eprintln!(
            "{}: f32 C against f64 Rust, worst error / 1e-4 {worst:.3}",
            R::NAME
        );
        failures
    }
}

#[test]
fn f32_c_modules_compile_warnings_clean_and_stay_within_the_f32_bound() {
    let failures: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = ROBOTS
            .iter()
            .map(|&name| {
                s.spawn(move || {
                    let dir = out_dir(&format!("f32/{name}"));
                    write_c(name, &dir, Float::F32);
                    robots::dispatch(name, AgreeF32 { dir }).unwrap_or_else(|| panic!("no {name}"))
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn out_dir(what: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("c_backend/{what}"))
}

#[test]
fn c_modules_compile_warnings_clean_and_agree_with_the_rust_modules() {
    let failures: Vec<String> = std::thread::scope(|s| {
        let handles: Vec<_> = ROBOTS
            .iter()
            .map(|&name| {
                s.spawn(move || {
                    let dir = out_dir(name);
                    write_c(name, &dir, Float::F64);
                    robots::dispatch(name, Agree { dir }).unwrap_or_else(|| panic!("no {name}"))
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// C text without its comments and string literals (the generator never
/// writes `//` comments or character constants).
fn strip_comments_and_strings(c: &str) -> String {
    let mut out = String::new();
    let b = c.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            let end = c[i + 2..].find("*/").map_or(b.len(), |k| i + 2 + k + 2);
            out.push_str("/**/");
            i = end;
        } else if b[i] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            out.push_str("\"\"");
            i = j + 1;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

#[test]
fn hostile_joint_names_reach_c_only_escaped() {
    let hostile_shoulder = "sh*/oul??/der\\\" /* x";
    let hostile_elbow = "el\\bow??= \"); abort(); /*";
    let text = std::fs::read_to_string(jointgen_tests::workspace_dir().join("robots/planar2.toml"))
        .unwrap();
    let toml_str = |s: &str| s.replace('\\', "\\\\").replace('"', "\\\"");
    let (hs, he) = (toml_str(hostile_shoulder), toml_str(hostile_elbow));
    let hostile = text
        .replace("\"shoulder\"", &format!("\"{hs}\""))
        .replace("\"elbow\"", &format!("\"{he}\""))
        .replace("drive.shoulder", &format!("drive.\"{hs}\""))
        .replace("drive.elbow", &format!("drive.\"{he}\""))
        .replace("joint.shoulder", &format!("joint.\"{hs}\""))
        .replace("joint.elbow", &format!("joint.\"{he}\""));
    let options = GenerateOptions::new().header_path("robots/planar2.toml");
    let module = |bytes: &[u8]| {
        let robot = jointgen::robot::parse(
            Path::new("planar2.toml"),
            bytes,
            &jointgen::robot::MemFiles::new(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        generate_c(&robot, &options, Float::F64).unwrap().module
    };
    let benign = module(text.as_bytes());
    let evil = module(hostile.as_bytes());
    let dir = out_dir("hostile");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("planar2.h"), &evil.header).unwrap();
    std::fs::write(dir.join("planar2.c"), &evil.source).unwrap();
    assert!(
        evil.header.contains("sh*\\x5c/oul?\\x3f/der"),
        "the name is in the docs, escaped"
    );
    assert_eq!(
        strip_comments_and_strings(&evil.header),
        strip_comments_and_strings(&benign.header)
    );
    assert_eq!(
        strip_comments_and_strings(&evil.source),
        strip_comments_and_strings(&benign.source)
    );
    harness("planar2", &dir, Float::F64, &["-trigraphs", "-Wtrigraphs"]);
}
