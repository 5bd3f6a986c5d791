//! The humanoid (robots/humanoid/romeo_small.toml, docs/scale.md):
//! Romeo's URDF with two physically impossible inertias, loaded through
//! the opt-in `repair_inertia`; `check` and `generate` run on it (warn
//! mode: its default tuning is unstable on the coupled model, and the file
//! says so) and its module parses.

use std::path::Path;

use jointgen::robot::{self, FsFiles, Robot};

fn load(path: &str) -> Robot {
    robot::load(Path::new(path), &FsFiles).unwrap_or_else(|e| panic!("{path} does not load:\n{e}"))
}

/// romeo_small's two impossible inertias load only through `repair_inertia`
/// (docs/description-format.md): without it they are errors naming the
/// links; with it each repaired link gets a warning with its new moments,
/// and a listed link that needs nothing gets a "nothing to repair" warning.
#[test]
fn impossible_inertias_are_repaired_only_where_asked() {
    let r = load("../robots/humanoid/romeo_small.toml");
    assert_eq!(r.dof(), 31);
    let warnings: Vec<String> = r.warnings.iter().map(|w| w.to_string()).collect();
    for link in ["RShoulderYawLink", "RElbowYawLink"] {
        assert!(
            warnings
                .iter()
                .any(|w| w.contains(link) && w.contains("inertia repaired")),
            "{link}: {warnings:#?}"
        );
    }
    let text = std::fs::read_to_string("../robots/humanoid/romeo_small.toml").expect("read");
    let urdf = std::fs::read("../robots/humanoid/romeo_small.urdf").expect("read");
    let strict = text.replace(
        "repair_inertia = [\"RShoulderYawLink\", \"RElbowYawLink\"]",
        "",
    );
    let files = robot::MemFiles::new().with("romeo_small.urdf", urdf.clone());
    let e = robot::parse(Path::new("romeo_small.toml"), strict.as_bytes(), &files)
        .expect_err("impossible inertias load without repair_inertia");
    let e = e.to_string();
    for link in ["RShoulderYawLink", "RElbowYawLink"] {
        assert!(e.contains(link) && e.contains("triangle inequality"), "{e}");
    }
    let extra = text.replace(
        "repair_inertia = [\"RShoulderYawLink\", \"RElbowYawLink\"]",
        "repair_inertia = [\"RShoulderYawLink\", \"RElbowYawLink\", \"LShoulderYawLink\"]",
    );
    let r = robot::parse(Path::new("romeo_small.toml"), extra.as_bytes(), &files)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        r.warnings
            .iter()
            .any(|w| w.to_string().contains("LShoulderYawLink")
                && w.to_string().contains("nothing to repair")),
        "{:#?}",
        r.warnings
    );
}

/// `check` and `generate` of the humanoid through the CLI: exit 0, the
/// warn-mode warning (radius >= 1, as its file documents), a module that
/// parses, with the repaired inertias' warnings on stderr.
#[test]
fn the_humanoid_checks_and_generates_in_warn_mode() {
    let path = "../robots/humanoid/romeo_small.toml";
    let run = |args: &[&str]| {
        let (mut out, mut err) = (Vec::new(), Vec::new());
        let argv = std::iter::once("jointgen").chain(args.iter().copied());
        let code = jointgen::cli::run_args(argv, &mut out, &mut err);
        (
            code,
            String::from_utf8_lossy(&out).into_owned(),
            String::from_utf8_lossy(&err).into_owned(),
        )
    };
    let (code, out, err) = run(&["check", path, "--json"]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(&out).expect("json");
    let radius = report["coupled"]["spectral_radius"]
        .as_f64()
        .expect("radius");
    assert!(
        radius >= 1.0,
        "the file documents an unstable default tuning: {radius}"
    );
    assert!(
        err.contains("UNSTABLE") && err.contains("inertia repaired"),
        "{err}"
    );
    let (code, module, err) = run(&["generate", path]);
    assert_eq!(code, 0, "{err}");
    if let Err(e) = syn::parse_file(&module) {
        panic!("the module does not parse: {e}");
    }
    assert!(module.contains("pub const N: usize = 31;"), "31 joints");
}
