//! What the two front-ends ([`crate::cli`] and [`crate::Builder`]) share,
//! and the only module besides them that touches the file system: reading
//! descriptions ([`FsFiles`]), writing a file only when its content changed,
//! rendering an error with its cause chain, and generating every
//! description of a folder in memory.
//!
//! The stages (`robot`, `sym`, `dynamics`, `design`, `emit`) and
//! [`crate::pipeline`] never import this module (the tidy test checks it);
//! they take their inputs as values and return text.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::error::{Error, Result};
use crate::pipeline::{self, GenerateOptions};
use crate::robot::{self, Files, Float};

pub use crate::diagnostic::display_path;

/// The file system (`std::fs::read`), the [`Files`] of the front-ends.
#[derive(Debug, Clone, Copy, Default)]
pub struct FsFiles;

impl Files for FsFiles {
    fn read(&self, path: &Path) -> std::io::Result<Vec<u8>> {
        std::fs::read(path)
    }
}

/// The error as printed: every diagnostic on its own line, the cause chain
/// after the message.
pub fn render_error(e: &Error) -> String {
    let mut s = e.to_string();
    let mut src = std::error::Error::source(e);
    while let Some(c) = src {
        s.push_str(&format!("\ncaused by: {c}"));
        src = c.source();
    }
    s
}

/// Write `contents` unless the file already holds exactly them; returns
/// whether it wrote.
pub fn write_if_changed(path: &Path, contents: &str) -> Result<bool> {
    if std::fs::read(path).is_ok_and(|old| old == contents.as_bytes()) {
        return Ok(false);
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::Io {
            path: dir.to_owned(),
            source: e,
        })?;
    }
    std::fs::write(path, contents).map_err(|e| Error::Io {
        path: path.to_owned(),
        source: e,
    })?;
    Ok(true)
}

/// A text file, as an [`Error::Io`] when it cannot be read.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.to_owned(),
        source: e,
    })
}

/// The descriptions of a folder (`*.toml`, not subfolders), sorted.
pub fn descriptions(dir: &Path) -> Result<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).map_err(|e| Error::Io {
        path: dir.to_owned(),
        source: e,
    })?;
    let mut out: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    out.sort();
    Ok(out)
}

/// A generated tree in memory and what was learnt on the way.
#[derive(Debug, Clone, Default)]
pub struct GeneratedFolder {
    /// File name -> contents of the tree under `robots/` (DESIGN.md §6).
    pub files: BTreeMap<String, String>,
    /// File name -> contents of the f32 tree under `single/` (the same
    /// robots with `[emit] float = "f32"`, docs/firmware.md).
    pub single_files: BTreeMap<String, String>,
    /// The warnings of every description and design, in file order.
    pub warnings: Vec<Diagnostic>,
}

/// Generate every description of `robots_dir` in memory, the index module
/// included; `regenerate` is the command line 2 of every file names.
/// Nothing is written. Every description is tried: the error names each
/// one that fails.
pub fn generate_folder(robots_dir: &Path, regenerate: &str) -> Result<GeneratedFolder> {
    let mut warnings = Vec::new();
    let mut modules = Vec::new();
    let mut single_modules = Vec::new();
    let mut errors = Vec::new();
    // line 1 names the description relative to the folder holding robots/
    // (the workspace root): `robots/NAME.toml`, whatever the working directory
    let folder = robots_dir
        .canonicalize()
        .ok()
        .and_then(|d| d.file_name().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("robots"));
    for path in descriptions(robots_dir)? {
        let shown = path
            .file_name()
            .map_or_else(|| path.clone(), |f| folder.join(f));
        let result = robot::load(&path, &FsFiles).and_then(|robot| {
            let options = GenerateOptions::new()
                .header_path(display_path(&shown))
                .regenerate(regenerate);
            let f64 = pipeline::generate(&robot, &options.clone().float(Float::F64))?;
            let f32 = pipeline::generate(&robot, &options.float(Float::F32))?;
            Ok((robot, f64, f32))
        });
        match result {
            Ok((robot, g, single)) => {
                warnings.extend(robot.warnings.iter().cloned());
                warnings.extend(g.design.warnings.iter().cloned());
                warnings.extend(single.warnings.iter().cloned());
                modules.push(g.module);
                single_modules.push(single.module);
            }
            Err(e) => errors.push(render_error(&e)),
        }
    }
    if !errors.is_empty() {
        return Err(Error::Invalid(Diagnostics(
            errors
                .into_iter()
                .map(|e| Diagnostic::new(robots_dir, "", e))
                .collect(),
        )));
    }
    let files = pipeline::generate_tree(&modules, regenerate)?;
    let mut single_files: BTreeMap<String, String> = single_modules
        .iter()
        .map(|m| (format!("{}.rs", m.name), m.source.clone()))
        .collect();
    single_files.insert(
        "mod.rs".into(),
        crate::emit::single_index(&single_modules, regenerate)?,
    );
    Ok(GeneratedFolder {
        files,
        single_files,
        warnings,
    })
}
