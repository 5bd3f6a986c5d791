//! The build.rs front-end: generate controller modules into `OUT_DIR`.
//!
//! It prints `cargo:rerun-if-changed` for every input (the TOML and the URDF
//! it imports), writes a file only when its content changed (so cargo does
//! not rebuild needlessly), and on failure prints the cause chain and exits
//! the build script with status 1 instead of panicking with a backtrace.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::frontend::{FsFiles, display_path, render_error, write_if_changed};
use crate::pipeline::{self, GenerateOptions};
use crate::robot::{self, Float};

/// Generates one module per robot description, for use in `build.rs`.
///
/// ```no_run
/// // build.rs
/// fn main() {
///     jointgen::Builder::new().robot("robots/arm.toml").run();
/// }
/// ```
#[derive(Debug, Clone)]
#[non_exhaustive]
pub struct Builder {
    robots: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    emit_rerun: bool,
    float: Option<Float>,
}

/// What [`Builder::generate`] produced for one robot.
#[derive(Debug, Clone)]
pub struct Output {
    /// The robot's name (the module name).
    pub name: String,
    /// The file written (or left unchanged).
    pub file: PathBuf,
    /// Every input it was generated from.
    pub inputs: Vec<PathBuf>,
    /// Whether the file was (re)written.
    pub written: bool,
}

impl Default for Builder {
    /// The same as [`Builder::new`] (`cargo:rerun-if-changed` lines on).
    fn default() -> Self {
        Builder::new()
    }
}

impl Builder {
    /// A builder with no robots; `out_dir` defaults to `$OUT_DIR`, and
    /// `cargo:rerun-if-changed` lines are printed.
    pub fn new() -> Self {
        Builder {
            robots: Vec::new(),
            out_dir: None,
            emit_rerun: true,
            float: None,
        }
    }

    /// Emit every module in `float` precision, whatever the descriptions'
    /// `[emit] float` says (default: theirs). An f32 module is reached like
    /// any other (`include_robot!`); its API types are
    /// `jointgen_runtime::single`'s (docs/firmware.md).
    pub fn float(mut self, float: Float) -> Self {
        self.float = Some(float);
        self
    }

    /// Add a robot description (a path relative to the crate's manifest
    /// folder when run from build.rs, where the working directory is that
    /// folder).
    pub fn robot(mut self, path: impl Into<PathBuf>) -> Self {
        self.robots.push(path.into());
        self
    }

    /// Write the modules here instead of `$OUT_DIR`.
    pub fn out_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.out_dir = Some(dir.into());
        self
    }

    /// Whether to print `cargo:rerun-if-changed` lines (default true).
    pub fn rerun_if_changed(mut self, yes: bool) -> Self {
        self.emit_rerun = yes;
        self
    }

    /// Generate every module; `OUT_DIR/<name>.rs` per robot.
    pub fn generate(&self) -> Result<Vec<Output>> {
        let out_dir = match &self.out_dir {
            Some(d) => d.clone(),
            None => std::env::var_os("OUT_DIR")
                .map(PathBuf::from)
                .ok_or_else(|| Error::Io {
                    path: "OUT_DIR".into(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "OUT_DIR is not set: call from build.rs or set Builder::out_dir",
                    ),
                })?,
        };
        let manifest = std::env::var_os("CARGO_MANIFEST_DIR").map(PathBuf::from);
        // generate everything first: a bad description writes nothing
        let mut generated = Vec::new();
        for path in &self.robots {
            let robot = robot::load(path, &FsFiles)?;
            if self.emit_rerun {
                for input in &robot.inputs {
                    println!("cargo:rerun-if-changed={}", input.display());
                }
            }
            for w in &robot.warnings {
                println!("cargo:warning={w}");
            }
            let header = header_path(path, manifest.as_deref());
            let mut options = GenerateOptions::new()
                .header_path(header)
                .regenerate("cargo build (jointgen::Builder in build.rs)");
            if let Some(f) = self.float {
                options = options.float(f);
            }
            let g = pipeline::generate(&robot, &options)?;
            for w in g.design.warnings.iter().chain(&g.warnings) {
                println!("cargo:warning={w}");
            }
            generated.push((robot, g));
        }
        let mut outputs = Vec::new();
        for (robot, g) in generated {
            let file = out_dir.join(format!("{}.rs", robot.name));
            let written = write_if_changed(&file, &g.module.source)?;
            outputs.push(Output {
                name: robot.name.clone(),
                file,
                inputs: robot.inputs.clone(),
                written,
            });
        }
        Ok(outputs)
    }

    /// [`generate`](Self::generate) for build.rs: on error print the cause
    /// chain to stderr and exit with status 1 (no panic backtrace).
    pub fn run(&self) {
        if let Err(e) = self.generate() {
            eprintln!("error: jointgen: {}", render_error(&e));
            std::process::exit(1);
        }
    }
}

/// The description path relative to the crate root where possible.
fn header_path(path: &Path, manifest: Option<&Path>) -> String {
    if let Some(root) = manifest
        && let Ok(abs) = std::fs::canonicalize(path)
        && let Ok(root) = std::fs::canonicalize(root)
        && let Ok(rel) = abs.strip_prefix(&root)
    {
        return display_path(rel);
    }
    match path.file_name() {
        Some(f) if path.is_absolute() => f.to_string_lossy().into_owned(),
        _ => display_path(path),
    }
}
