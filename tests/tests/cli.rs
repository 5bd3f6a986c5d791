//! The command line as outside tools call it (DESIGN.md §5, a contract):
//! exit codes, the JSON keys of `check --json`, `eval` against the
//! reference data, bad input exits 1 and writes nothing, every corpus file
//! is reported without a panic.

use jointgen_tests::toml_files as corpus;
use jointgen_tests::{
    normwise_ratio, read_json, reference_path, reference_rtol, tests_dir, workspace_dir,
};
use serde_json::Value;

struct Run {
    code: u8,
    stdout: String,
    stderr: String,
}

fn jointgen(args: &[&str]) -> Run {
    let mut out = Vec::new();
    let mut err = Vec::new();
    let argv = std::iter::once("jointgen").chain(args.iter().copied());
    let code = jointgen::cli::run_args(argv, &mut out, &mut err);
    Run {
        code,
        stdout: String::from_utf8_lossy(&out).into_owned(),
        stderr: String::from_utf8_lossy(&err).into_owned(),
    }
}

fn robot(name: &str) -> String {
    workspace_dir()
        .join(format!("robots/{name}.toml"))
        .display()
        .to_string()
}

#[test]
fn version_and_usage() {
    let v = jointgen(&["--version"]);
    assert_eq!(v.code, 0);
    assert!(v.stdout.starts_with("jointgen "), "{}", v.stdout);
    assert_eq!(jointgen(&["frobnicate"]).code, 2);
    assert_eq!(
        jointgen(&["eval", &robot("spong1")]).code,
        2,
        "--state is required"
    );
}

#[test]
fn check_json_has_the_contract_keys() {
    let r = jointgen(&["check", &robot("planar2"), "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    for key in [
        "robot",
        "n",
        "joints",
        "warnings",
        "ops",
        "m0",
        "resonance",
        "checks",
        "coupled",
    ] {
        assert!(v.get(key).is_some(), "check --json lacks `{key}`");
    }
    for key in ["M", "h", "control"] {
        assert!(v["ops"][key].as_u64().is_some(), "ops.{key}");
    }
    assert_eq!(v["n"], 2);
    assert_eq!(v["robot"], "planar2");
}

#[test]
fn eval_matches_the_reference_data() {
    for name in ["spong1", "planar2", "planar3", "panda"] {
        let data = reference_path(&format!("dynamics/ref_{name}.json"));
        let r = jointgen(&["eval", &robot(name), "--state", data.to_str().unwrap()]);
        // the reference file has the samples under "samples"; eval reads one
        // object or an array, so feed it the array
        assert_eq!(
            r.code, 1,
            "{name}: a non-state JSON object is an error, not a guess"
        );
        let samples = read_json(&data)["samples"].clone();
        let tmp = std::env::temp_dir().join(format!("jointgen-eval-{name}.json"));
        std::fs::write(&tmp, serde_json::to_string(&samples).unwrap()).unwrap();
        let r = jointgen(&["eval", &robot(name), "--state", tmp.to_str().unwrap()]);
        assert_eq!(r.code, 0, "{name}: {}", r.stderr);
        let out: Value = serde_json::from_str(&r.stdout).unwrap();
        let out = out.as_array().unwrap();
        assert_eq!(out.len(), samples.as_array().unwrap().len());
        for (k, (got, want)) in out.iter().zip(samples.as_array().unwrap()).enumerate() {
            for key in ["M", "h", "qdd", "q3", "q4", "a4", "a5", "a6", "Bd", "u"] {
                let ratio = normwise_ratio(
                    &jointgen_tests::flat(&got[key]),
                    &jointgen_tests::flat(&want[key]),
                    reference_rtol(key),
                );
                assert!(
                    ratio <= 1.0,
                    "{name} sample {k} {key}: {ratio:.3} x tolerance"
                );
            }
        }
    }
}

#[test]
fn eval_without_v_omits_u_and_rejects_wrong_lengths() {
    let tmp = std::env::temp_dir().join("jointgen-eval-nov.json");
    std::fs::write(
        &tmp,
        r#"{"q":[0.1],"qd":[0.0],"p":[0.1],"pd":[0.0],"m":[0.0],"other":1}"#,
    )
    .unwrap();
    let r = jointgen(&["eval", &robot("spong1"), "--state", tmp.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: Value = serde_json::from_str(&r.stdout).unwrap();
    assert!(v.is_object() && v.get("u").is_none() && v.get("a6").is_some());
    std::fs::write(
        &tmp,
        r#"{"q":[0.1, 0.2],"qd":[0.0],"p":[0.1],"pd":[0.0],"m":[0.0]}"#,
    )
    .unwrap();
    let r = jointgen(&["eval", &robot("spong1"), "--state", tmp.to_str().unwrap()]);
    assert_eq!(r.code, 1);
    assert!(
        r.stderr.contains("q: expected 1 numbers, found 2"),
        "{}",
        r.stderr
    );
}

#[test]
fn bad_input_exits_1_and_writes_nothing() {
    let out = std::env::temp_dir().join("jointgen-bad-output.rs");
    let _ = std::fs::remove_file(&out);
    let bad = tests_dir().join("data/bad");
    let first = std::fs::read_dir(&bad)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "toml"))
        .unwrap();
    let r = jointgen(&[
        "generate",
        first.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 1);
    assert!(!out.exists(), "a bad description wrote {}", out.display());
}

#[test]
fn every_bad_description_exits_1_naming_the_file() {
    let files = corpus(&tests_dir().join("data/bad"));
    assert!(
        files.len() >= 60,
        "the bad corpus has {} files",
        files.len()
    );
    for f in files {
        let r = jointgen(&["check", f.to_str().unwrap()]);
        assert_eq!(r.code, 1, "{}: exit {}\n{}", f.display(), r.code, r.stderr);
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        let stem = name.trim_end_matches(".toml");
        assert!(r.stderr.starts_with("error: "), "{name}: {}", r.stderr);
        assert!(
            r.stderr.contains(stem) || r.stderr.contains(".urdf"),
            "{name}: the message does not name the file:\n{}",
            r.stderr
        );
        assert!(
            r.stdout.is_empty(),
            "{name}: stdout must stay empty on bad input"
        );
    }
}

#[test]
fn every_unusual_description_checks() {
    // No exception for the coupled check: strongly coupled unusual robots
    // carry a stable `[design.independent]` tuning (reliability_corpus.rs
    // also runs `generate` on each).
    for f in corpus(&tests_dir().join("data/unusual")) {
        let r = jointgen(&["check", f.to_str().unwrap(), "--json"]);
        assert_eq!(r.code, 0, "{}: exit {}\n{}", f.display(), r.code, r.stderr);
    }
}

#[test]
fn tune_with_changed_plants() {
    // spong1: one joint, fast; the changed plants are reported per plant
    // and the printed command carries the options
    let r = jointgen(&[
        "tune",
        &robot("spong1"),
        "--payload",
        "1.5",
        "--stiffness",
        "0.8",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stdout
            .contains("--payload 1.5 --stiffness 0.8` (rerun it"),
        "{}",
        r.stdout
    );
    for label in [
        "--payload 1.5:",
        "--stiffness 0.8:",
        "--payload 1.5 --stiffness 0.8:",
    ] {
        assert!(
            r.stderr
                .contains(&format!("plant with {label} spectral radius")),
            "{label}: {}",
            r.stderr
        );
    }
    // a scale that is not a positive finite number is a usage error
    for bad in ["0", "-0.5", "inf", "NaN", "x", "1e300", "1e-9"] {
        let r = jointgen(&["tune", &robot("spong1"), &format!("--payload={bad}")]);
        assert_eq!(r.code, 2, "--payload={bad}: {}", r.stderr);
        assert!(r.stdout.is_empty());
    }
}

#[test]
fn tune_searches_the_box_a_description_declares() {
    // spong1 with another `robust` box than the shipped one: tune without
    // flags searches every corner and prints the box again; a flag of the
    // command line takes its place; check --json reports every corner
    let text = std::fs::read_to_string(robot("spong1")).unwrap();
    let shipped = "\nrobust = { J = [0.9, 1.1], G = [0.9, 1.1] }\n";
    assert!(text.contains(shipped), "spong1 ships a box");
    let text = text.replacen(shipped, "\nrobust = { J = [0.9, 1.1], T = 0.5 }\n", 1);
    let dir = std::env::temp_dir().join("jointgen-cli-robust");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("spong1.toml");
    std::fs::write(&path, &text).unwrap();
    let p = path.to_str().unwrap();
    let r = jointgen(&["tune", p]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    for corner in ["J x0.9, T x0.5", "J x1.1, T x0.5"] {
        assert!(
            r.stderr
                .contains(&format!("plant with {corner}: spectral radius")),
            "{corner}: {}",
            r.stderr
        );
    }
    assert!(
        r.stdout
            .contains("\nrobust = { J = [0.9, 1.1], T = [0.5, 0.5] }\n"),
        "{}",
        r.stdout
    );
    let flagged = jointgen(&["tune", p, "--payload", "1.5"]);
    assert_eq!(flagged.code, 0, "{}", flagged.stderr);
    assert!(
        flagged.stderr.contains("plant with --payload 1.5"),
        "{}",
        flagged.stderr
    );
    assert!(
        !flagged.stderr.contains("plant with J x"),
        "{}",
        flagged.stderr
    );
    let c = jointgen(&["check", "--json", p]);
    let v: Value = serde_json::from_str(&c.stdout).unwrap();
    let robust = v["coupled"]["robust"].as_array().expect("coupled.robust");
    let plants: Vec<&str> = robust
        .iter()
        .map(|x| x["plant"].as_str().unwrap())
        .collect();
    assert_eq!(plants, ["J x0.9, T x0.5", "J x1.1, T x0.5"]);
    assert!(
        robust
            .iter()
            .all(|x| x["spectral_radius"].as_f64().is_some())
    );
    // without the box the key is absent (DESIGN.md §5's JSON unchanged)
    let plain = jointgen(&["check", "--json", &robot("planar2")]);
    let v: Value = serde_json::from_str(&plain.stdout).unwrap();
    assert!(v["coupled"].get("robust").is_none());
}

#[test]
fn tune_with_a_box_of_drive_factors() {
    // every corner of the box is a plant of its own, reported by its
    // factors; the printed command carries the box
    let r = jointgen(&[
        "tune",
        &robot("spong1"),
        "--vary",
        "J=0.9..1.1,G=0.9..1.1,T=0.5",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stdout
            .contains("--vary J=0.9..1.1,G=0.9..1.1,T=0.5` (rerun it"),
        "{}",
        r.stdout
    );
    for corner in [
        "J x0.9, G x0.9, T x0.5",
        "J x0.9, G x1.1, T x0.5",
        "J x1.1, G x0.9, T x0.5",
        "J x1.1, G x1.1, T x0.5",
    ] {
        assert!(
            r.stderr
                .contains(&format!("plant with {corner}: spectral radius")),
            "{corner}: {}",
            r.stderr
        );
    }
    assert_eq!(r.stderr.matches("plant with ").count(), 4, "{}", r.stderr);
    // the corners are different plants: their radii differ
    let radii: Vec<f64> = r
        .stderr
        .lines()
        .filter(|l| l.contains("plant with J x"))
        .filter_map(|l| {
            l.split("spectral radius ")
                .nth(1)?
                .split(' ')
                .next()?
                .parse()
                .ok()
        })
        .collect();
    assert_eq!(radii.len(), 4, "{}", r.stderr);
    for (a, ra) in radii.iter().enumerate() {
        for rb in &radii[a + 1..] {
            assert!(
                (ra - rb).abs() > 1e-7,
                "two corners with the same radius: {radii:?}"
            );
        }
    }
    // a bad box, or a box with --payload, is a usage error naming the part
    for (args, says) in [
        (vec!["--vary", "J=1.1..0.9"], "runs backwards"),
        (vec!["--vary", "M=1..2"], "not a factor"),
        (vec!["--vary", "T=0..2"], "not within"),
        (
            vec!["--vary", "K=0.8..1.2", "--payload", "1.5"],
            "cannot be used with",
        ),
    ] {
        let path = robot("spong1");
        let mut argv = vec!["tune", path.as_str()];
        argv.extend(args.iter().copied());
        let r = jointgen(&argv);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(r.stderr.contains(says), "{args:?}: {}", r.stderr);
        assert!(r.stdout.is_empty());
    }
}

#[test]
fn generate_lang_c_writes_a_header_and_a_source_into_a_folder() {
    let r = robot("planar2");
    // -o is required and names a folder
    let no_out = jointgen(&["generate", "--lang", "c", &r]);
    assert_eq!(no_out.code, 2, "{}", no_out.stderr);
    assert!(no_out.stderr.contains("-o DIR"), "{}", no_out.stderr);
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_lang_c");
    let _ = std::fs::remove_dir_all(&dir);
    let file = dir.with_extension("txt");
    std::fs::write(&file, "x").unwrap();
    let on_file = jointgen(&["generate", "--lang", "c", &r, "-o", file.to_str().unwrap()]);
    assert_eq!(on_file.code, 2, "{}", on_file.stderr);
    let ok = jointgen(&["generate", "--lang", "c", &r, "-o", dir.to_str().unwrap()]);
    assert_eq!(ok.code, 0, "{}", ok.stderr);
    let header = std::fs::read_to_string(dir.join("planar2.h")).unwrap();
    let source = std::fs::read_to_string(dir.join("planar2.c")).unwrap();
    for contract in [
        "#define PLANAR2_N 2",
        "#define PLANAR2_OK 0",
        "#define PLANAR2_NON_FINITE_INPUT 1",
        "#define PLANAR2_NON_FINITE_RESULT 2",
        "#define PLANAR2_SINGULAR_MASS_MATRIX 3",
        "#define PLANAR2_NOT_OFFERED 4",
        "int planar2_control(const double x[5 * PLANAR2_N], const double v[PLANAR2_N], double u[PLANAR2_N]);",
        "int planar2_dynamics(const double q[PLANAR2_N], const double qd[PLANAR2_N], double M[PLANAR2_N * PLANAR2_N], double h[PLANAR2_N]);",
        "int planar2_a6_bd(const double x[5 * PLANAR2_N], double a6[PLANAR2_N], double Bd[PLANAR2_N * PLANAR2_N]);",
        "int planar2_controller_step(planar2_controller *c,",
    ] {
        assert!(header.contains(contract), "planar2.h lacks `{contract}`");
    }
    assert!(source.contains("#include \"planar2.h\""));
    for include in source.lines().filter(|l| l.starts_with("#include <")) {
        assert!(
            ["#include <math.h>"].contains(&include),
            "only <math.h> besides the header's <stdint.h> and <stddef.h>: {include}"
        );
    }
    // bad input writes nothing
    let bad = tests_dir().join("data/bad/emit_float.toml");
    let empty = dir.join("bad");
    let b = jointgen(&[
        "generate",
        "--lang",
        "c",
        bad.to_str().unwrap(),
        "-o",
        empty.to_str().unwrap(),
    ]);
    assert_eq!(b.code, 1, "{}", b.stderr);
    assert!(b.stderr.contains("emit.float"), "{}", b.stderr);
    assert!(!empty.exists(), "nothing is written for bad input");
}

#[test]
fn generate_float_f32_emits_a_single_precision_module() {
    let out = jointgen(&["generate", "--float", "f32", &robot("planar2")]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stdout.contains("# Single precision"));
    assert!(out.stdout.contains("use jointgen_runtime::single::"));
    let code_f64: Vec<&str> = out
        .stdout
        .lines()
        .filter(|l| !l.trim_start().starts_with("//") && l.contains("f64"))
        .collect();
    assert!(
        code_f64.is_empty(),
        "f64 in the f32 module's code: {code_f64:?}"
    );
    assert!(
        out.stdout
            .contains("Regenerate: jointgen generate --float f32")
    );
}

#[test]
fn builder_float_f32_writes_the_f32_module() {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("builder_f32");
    let _ = std::fs::remove_dir_all(&dir);
    let outputs = jointgen::Builder::new()
        .robot(robot("planar2"))
        .out_dir(&dir)
        .rerun_if_changed(false)
        .float(jointgen::emit::Float::F32)
        .generate()
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(outputs.len(), 1);
    let text = std::fs::read_to_string(&outputs[0].file).unwrap();
    assert!(text.contains("# Single precision"));
    assert!(text.contains("use jointgen_runtime::single::"));
    assert!(text.contains("impl IndependentController<N, f32> for Controller"));
}

#[test]
fn an_f32_module_leaves_out_what_measured_unfit_and_says_why() {
    // micro: millimetre links and gram masses; its terms lose ~1.6e-2 in f32
    let micro = tests_dir().join("data/unusual/micro.toml");
    let path = micro.to_str().unwrap();
    let out = jointgen(&["generate", "--float", "f32", path]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        out.stderr.contains("`terms` is left out of the f32 module"),
        "{}",
        out.stderr
    );
    assert!(
        out.stdout.contains("- `terms`: "),
        "the module docs give the figure"
    );
    assert!(out.stdout.contains("left out (use the f64 module for it)"));
    assert!(!out.stdout.contains("pub fn terms("));
    assert!(out.stdout.contains("pub fn control("));
    // the f64 module keeps it
    let f64 = jointgen(&["generate", path]);
    assert!(f64.stdout.contains("pub fn terms("));
    // the C f32 module leaves out the same function
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_micro_f32");
    let c = jointgen(&[
        "generate",
        "--lang",
        "c",
        "--float",
        "f32",
        path,
        "-o",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(c.code, 0, "{}", c.stderr);
    let header = std::fs::read_to_string(dir.join("micro.h")).unwrap();
    assert!(header.contains("micro_terms: left out"), "{header}");
    assert!(!header.contains("int micro_terms("));
    assert!(header.contains("int micro_control("));
}

/// `--timings` (docs/scale.md): the phase table on stderr, stdout exactly
/// what it is without the flag, and the phases add up to at most the total.
#[test]
fn timings_print_the_phase_table_on_stderr() {
    let plain = jointgen(&["check", &robot("planar2"), "--json"]);
    let timed = jointgen(&["check", &robot("planar2"), "--json", "--timings"]);
    assert_eq!(timed.code, 0, "{}", timed.stderr);
    assert_eq!(plain.stdout, timed.stdout, "--timings changed stdout");
    let seconds = |r: &Run, phase: &str| -> f64 {
        let line = r
            .stderr
            .lines()
            .find(|l| l.starts_with(phase))
            .unwrap_or_else(|| panic!("no `{phase}` row in:\n{}", r.stderr));
        line[phase.len()..]
            .split_whitespace()
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no seconds in `{line}`"))
    };
    let phases = [
        "import",
        "graph construction",
        "jets",
        "workspace facts",
        "per-axis design",
        "coupled check",
        "emission",
        "formatting",
        "other",
    ];
    let sum: f64 = phases.iter().map(|p| seconds(&timed, p)).sum();
    let total = seconds(&timed, "total");
    // each row is rounded to 0.1 ms
    assert!(sum <= total + 1e-3, "phases {sum} s > total {total} s");
    assert!(seconds(&timed, "coupled check") > 0.0, "{}", timed.stderr);
    assert!(seconds(&timed, "emission") < 1e-4, "check emits nothing");
    let generated = jointgen(&["generate", &robot("spong1"), "--timings"]);
    assert_eq!(generated.code, 0, "{}", generated.stderr);
    assert!(
        seconds(&generated, "formatting") > 0.0,
        "{}",
        generated.stderr
    );
    assert!(generated.stdout.starts_with("// @generated"));
    assert!(
        !plain.stderr.contains("timings"),
        "no table without the flag"
    );
}

#[test]
fn check_closes_exact_linearization_on_the_declared_box() {
    // panda declares `[design.exact_linearization] robust` (J, G +-10 %):
    // design --json reports each corner under exact_linearization.coupled,
    // check --json one informational row each (the exit code stays 0 with
    // a growing corner)
    let c = jointgen(&["check", "--json", &robot("panda")]);
    assert_eq!(c.code, 0, "{}", c.stderr);
    let v: Value = serde_json::from_str(&c.stdout).unwrap();
    let rows: Vec<&Value> = v["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .filter(|c| c["condition"] == "robust")
        .collect();
    assert_eq!(rows.len(), 4);
    assert!(
        rows.iter()
            .all(|c| c["variant"] == "exact_linearization" && c["fatal"] == false)
    );
    assert_eq!(
        rows.iter().filter(|c| c["holds"] == false).count(),
        1,
        "{rows:?}"
    );
    // the independent controllers' box is another key, absent here
    assert!(v["coupled"].get("robust").is_none());
    let d = jointgen(&["design", "--json", &robot("panda")]);
    assert_eq!(d.code, 0, "{}", d.stderr);
    let v: Value = serde_json::from_str(&d.stdout).unwrap();
    let robust = v["exact_linearization"]["coupled"]["robust"]
        .as_array()
        .expect("exact_linearization.coupled.robust");
    let plants: Vec<&str> = robust
        .iter()
        .map(|x| x["plant"].as_str().unwrap())
        .collect();
    assert_eq!(
        plants,
        [
            "J x0.9, G x0.9",
            "J x0.9, G x1.1",
            "J x1.1, G x0.9",
            "J x1.1, G x1.1"
        ]
    );
    let radii: Vec<f64> = robust
        .iter()
        .map(|x| x["spectral_radius"].as_f64().unwrap())
        .collect();
    // measured 0.934319 / 1.005915 / 0.976660 / 0.934110 (robots/panda.toml)
    assert!(
        radii[1] > 1.0 && radii.iter().filter(|r| **r < 1.0).count() == 3,
        "{radii:?}"
    );
    // a malformed box names the file, the field and the line; nothing else
    let text = std::fs::read_to_string(robot("panda")).unwrap();
    let shipped = "\nrobust = { J = [0.9, 1.1], G = [0.9, 1.1] }\n";
    assert!(text.contains(shipped), "panda ships a box");
    let dir = std::env::temp_dir().join("jointgen-cli-el-robust");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(
        workspace_dir().join("robots/panda.urdf"),
        dir.join("panda.urdf"),
    )
    .unwrap();
    let path = dir.join("panda.toml");
    std::fs::write(
        &path,
        text.replacen(shipped, "\nrobust = { J = [1.1, 0.9], W = 2 }\n", 1),
    )
    .unwrap();
    let r = jointgen(&["check", path.to_str().unwrap()]);
    assert_eq!(r.code, 1, "{}", r.stderr);
    assert!(r.stdout.is_empty(), "{}", r.stdout);
    for want in [
        "panda.toml:",
        "design.exact_linearization.robust.J",
        "design.exact_linearization.robust",
        "unknown key `W`",
    ] {
        assert!(r.stderr.contains(want), "{want}: {}", r.stderr);
    }
}
