//! The oracle of the fuzz targets: what jointgen must do with any input.
//! Shared verbatim (through `#[path]`) by the cargo-fuzz targets in
//! `fuzz/fuzz_targets/` and by the stable replay harness
//! `tests/tests/reliability_fuzz.rs`, so a corpus entry is judged by the
//! same rules under libFuzzer (nightly) and under `cargo test` (stable).
//!
//! The rules (docs/reliability.md):
//! - no input panics, overflows the stack or hangs (libFuzzer's `-timeout`);
//! - a rejected description is `Error::Invalid` with at least one
//!   diagnostic, each naming a file and reading as STYLE.md says (lowercase
//!   start, no trailing period, not empty);
//! - a description that loads either generates a module that
//!   `syn::parse_file` accepts, with the `@generated` header, or fails with
//!   `Error::Invalid` / `Error::Design` under the same message rules; never
//!   `Error::Internal` (that is a generator bug or a missing input check).
//!
//! It is deliberately not a checker of *which* message appears: the
//! snapshot corpus (tests/data/bad) does that.

use std::path::{Path, PathBuf};

use jointgen::Error;
use jointgen::pipeline::{self, GenerateOptions};
use jointgen::robot::{self, Files, Robot};

/// The URDF every `urdf = ".."` of a fuzzed TOML description resolves to:
/// two joints `j1` (revolute), `j2` (prismatic) and a fixed tool.
pub const URDF: &str = r#"<?xml version="1.0"?>
<robot name="f">
  <link name="base_link"/>
  <link name="l1">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/><mass value="0.5"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.002"/></inertial>
  </link>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/><parent link="base_link"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-2.0" upper="2.0" effort="10" velocity="1"/>
  </joint>
  <joint name="j2" type="prismatic">
    <origin xyz="0 0 0.3" rpy="0 1.5707963 0"/><parent link="l1"/><child link="l2"/>
    <axis xyz="0 1 0"/><limit lower="-0.2" upper="0.2"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0 0 0.2"/><parent link="l2"/><child link="tool"/>
  </joint>
</robot>
"#;

/// The description the URDF target's input is imported by (`r/f.toml`,
/// importing `f.urdf`): drives for `j1` and `j2`.
pub const URDF_DESCRIPTION: &str = r#"name = "f"
urdf = "f.urdf"
gravity = [0.0, 0.0, -9.81]

[drive.j1]
stiffness = 200.0
motor_inertia = 0.08
motor_damping = 0.2
time_constant = 0.005
gain = 2.0

[drive.j2]
stiffness = 2000.0
motor_inertia = 0.5
motor_damping = 0.2
time_constant = 0.005
gain = 2.0
"#;

/// The pipeline target generates only robots up to this many joints, so
/// one execution stays in the tens of milliseconds (the cost of larger
/// trees is measured by tests/tests/reliability_scale.rs instead).
pub const MAX_PIPELINE_DOF: usize = 3;

/// Every `*.urdf` path reads as the given bytes; anything else is missing.
struct AnyUrdf<'a>(&'a [u8]);

impl Files for AnyUrdf<'_> {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        if path.extension().is_some_and(|e| e == "urdf") {
            Ok(self.0.to_vec())
        } else {
            Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("{} is not a fuzzing input", path.display()),
            ))
        }
    }
}

/// The path a description is read under: `r/NAME.toml` with NAME from its
/// first `name = "..."` line when that is a plain identifier (so the
/// name/file-stem check does not reject every mutant), else `r/fuzz.toml`.
pub fn description_path(bytes: &[u8]) -> PathBuf {
    let text = String::from_utf8_lossy(bytes);
    for line in text.lines() {
        let Some(rest) = line.trim().strip_prefix("name") else {
            continue;
        };
        let Some(value) = rest.trim_start().strip_prefix('=') else {
            continue;
        };
        let value = value.trim().trim_matches('"');
        if !value.is_empty()
            && value.len() <= 64
            && value.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        {
            return PathBuf::from(format!("r/{value}.toml"));
        }
        break;
    }
    PathBuf::from("r/fuzz.toml")
}

/// Panics unless `e` is a well-formed rejection (`Invalid`, or `Design`
/// when `design_ok`).
pub fn judge_error(e: &Error, design_ok: bool) {
    match e {
        Error::Invalid(_) => {}
        Error::Design(_) if design_ok => {}
        other => panic!("unexpected error kind: {other:?}"),
    }
    let diags = e.diagnostics();
    assert!(!diags.is_empty(), "an error without diagnostics: {e:?}");
    for d in diags {
        let m = &d.message;
        assert!(
            !d.file.as_os_str().is_empty(),
            "a diagnostic names no file: {d:?}"
        );
        assert!(!m.trim().is_empty(), "an empty message: {d:?}");
        assert!(!m.ends_with('.'), "trailing period: {d}");
        assert!(lowercase_start(m), "message starts upper-case: {d}");
    }
}

/// STYLE.md: messages start lowercase, except with a symbol or an acronym
/// (`M(q) is not positive definite`, `K_x`, `URDF`): a first word that is
/// not a capitalised plain word.
fn lowercase_start(m: &str) -> bool {
    let word = m.split_whitespace().next().unwrap_or_default();
    let mut chars = word.chars();
    match chars.next() {
        Some(c) if c.is_uppercase() => {
            let rest: Vec<char> = chars.collect();
            // "The ..." or "Joint" fail; "M(q)", "K_x", "M0", "XML" pass
            !rest.is_empty() && !rest.iter().all(|c| c.is_lowercase())
        }
        _ => true,
    }
}

/// Loads a description from bytes; a rejection is judged, an accepted
/// robot returned.
fn load(description: &[u8], urdf: &[u8]) -> Option<Robot> {
    let path = description_path(description);
    match robot::parse(&path, description, &AnyUrdf(urdf)) {
        Ok(r) => Some(r),
        Err(e) => {
            judge_error(&e, false);
            None
        }
    }
}

/// Target `toml_front`: the bytes as a TOML description. Returns whether
/// it loaded.
pub fn toml_front(data: &[u8]) -> bool {
    load(data, URDF.as_bytes()).is_some()
}

/// Target `urdf_front`: the bytes as the URDF of [`URDF_DESCRIPTION`].
/// Returns whether it loaded.
pub fn urdf_front(data: &[u8]) -> bool {
    let files = AnyUrdf(data);
    match robot::parse(Path::new("r/f.toml"), URDF_DESCRIPTION.as_bytes(), &files) {
        Ok(_) => true,
        Err(e) => {
            judge_error(&e, false);
            false
        }
    }
}

/// Target `pipeline`: the bytes as a description, generated when it loads
/// (up to [`MAX_PIPELINE_DOF`] joints). Returns whether a module was
/// generated.
pub fn pipeline(data: &[u8]) -> bool {
    let Some(robot) = load(data, URDF.as_bytes()) else {
        return false;
    };
    if robot.dof() > MAX_PIPELINE_DOF {
        return false;
    }
    match pipeline::generate(&robot, &GenerateOptions::new()) {
        Ok(g) => {
            let source = &g.module.source;
            assert!(
                source.starts_with("// @generated by jointgen from "),
                "no @generated header"
            );
            if let Err(e) = syn::parse_file(source) {
                panic!("the generated module does not parse: {e}");
            }
            true
        }
        Err(e) => {
            judge_error(&e, true);
            false
        }
    }
}
