//! The comparison table of docs/scenarios.md: every scenario of a tree
//! `DIR/ROBOT/NAME.toml` run on its robot (the folder name), rendered as
//! Markdown, and written between two marker lines of a document.

use std::format;
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::vec::Vec;

use super::{ControllerKind, Options, Report, SimError, simulate_file};

/// The line before the generated table in a document.
pub const BEGIN: &str = "<!-- simulate --table: begin (generated, do not edit) -->";
/// The line after it.
pub const END: &str = "<!-- simulate --table: end -->";

/// The scenarios every robot should have, in table order; others follow
/// alphabetically.
pub const STANDARD: [&str; 5] = [
    "exact",
    "payload",
    "friction",
    "payload_friction",
    "stiffness",
];

fn io(path: &Path, e: std::io::Error) -> SimError {
    SimError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>, SimError> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| io(dir, e))?
        .map(|e| e.map(|e| e.path()).map_err(|e| io(dir, e)))
        .collect::<Result<_, _>>()?;
    out.sort();
    Ok(out)
}

/// The scenario files of a tree, `(robot, path)`, robots alphabetically and
/// each robot's scenarios in [`STANDARD`] order, then the others.
pub fn scenario_files(dir: &Path) -> Result<Vec<(String, PathBuf)>, SimError> {
    let mut files = Vec::new();
    for robot_dir in sorted_entries(dir)? {
        if !robot_dir.is_dir() {
            continue;
        }
        let robot = robot_dir
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut scenarios: Vec<PathBuf> = sorted_entries(&robot_dir)?
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        let rank = |p: &PathBuf| {
            let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned());
            stem.and_then(|s| STANDARD.iter().position(|n| *n == s))
                .unwrap_or(STANDARD.len())
        };
        scenarios.sort_by_key(|p| (rank(p), p.clone()));
        files.extend(scenarios.into_iter().map(|p| (robot.clone(), p)));
    }
    Ok(files)
}

/// Run every scenario of the tree (no traces).
pub fn run_tree(dir: &Path) -> Result<Vec<Report>, SimError> {
    run_tree_with(dir, &Options::default())
}

/// Run every scenario of the tree with `options`.
pub fn run_tree_with(dir: &Path, options: &Options) -> Result<Vec<Report>, SimError> {
    scenario_files(dir)?
        .iter()
        .map(|(robot, path)| simulate_file(robot, path, *options))
        .collect()
}

/// The f32 table: every run of `f64` beside the same run with the f32
/// controllers (`f32`, the same scenarios in the same order): max error,
/// peak |u|, and whether it diverged.
pub fn f32_markdown(f64: &[Report], f32: &[Report]) -> String {
    let mut s = String::new();
    s += "| robot | scenario | controller | max error f64 | max error f32 | f32 / f64 | peak \\|u\\| f64 | peak \\|u\\| f32 | diverged (f32) |\n";
    s += "|---|---|---|---:|---:|---:|---:|---:|---|\n";
    for (a, b) in f64.iter().zip(f32) {
        for run in &a.runs {
            let Some(other) = b.runs.iter().find(|r| r.kind == run.kind) else {
                s += &format!(
                    "| {} | {} | {} | {} | not in the f32 module | - | - | - | - |\n",
                    a.robot,
                    a.scenario,
                    run.kind.label(),
                    sci(run.metrics.max_error)
                );
                continue;
            };
            let (m, o) = (&run.metrics, &other.metrics);
            let peak = |m: &super::Metrics| m.peak_u.iter().copied().fold(0.0, f64::max);
            let diverged = match o.diverged_at {
                Some(t) => format!("at {t:.3} s"),
                None => "no".to_string(),
            };
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {diverged} |\n",
                a.robot,
                a.scenario,
                run.kind.label(),
                sci(m.max_error),
                sci(o.max_error),
                ratio_text(o.max_error / m.max_error),
                peak(m),
                peak(o),
            );
        }
    }
    s
}

fn sci(x: f64) -> String {
    format!("{x:.2e}")
}

/// A ratio: 3 decimals, scientific from 1000 on.
fn ratio_text(x: f64) -> String {
    if x.abs() >= 1000.0 {
        format!("{x:.1e}")
    } else {
        format!("{x:.3}")
    }
}

/// The Markdown tables of `reports`: per robot, one row per scenario and
/// controller, and a summary of the orderings the paper claims.
pub fn markdown(reports: &[Report]) -> String {
    let mut s = String::new();
    let mut robots: Vec<&str> = reports.iter().map(|r| r.robot.as_str()).collect();
    robots.dedup();
    for robot in robots {
        let rs: Vec<&Report> = reports.iter().filter(|r| r.robot == robot).collect();
        let unit = match (
            rs.first().is_some_and(|r| r.prismatic.iter().any(|&p| p)),
            rs.first().is_some_and(|r| r.prismatic.iter().any(|&p| !p)),
        ) {
            (true, true) => "rad or m",
            (true, false) => "m",
            _ => "rad",
        };
        let step = rs
            .first()
            .map(|r| r.integration.sample_time)
            .unwrap_or_default();
        s += &format!("**{robot}** (Ts = {} ms; errors in {unit})\n\n", step * 1e3);
        s += "| scenario | controller | RMS error | max error | final error | peak \\|u\\| | u noise RMS | saturated | diverged | RK4 step |\n";
        s += "|---|---|---:|---:|---:|---:|---:|---:|---|---:|\n";
        for r in &rs {
            for run in &r.runs {
                let m = &run.metrics;
                let peak = m.peak_u.iter().copied().fold(0.0, f64::max);
                let diverged = match m.diverged_at {
                    Some(t) => format!("at {t:.3} s"),
                    None => "no".to_string(),
                };
                // every controller is fed the sensors (exact linearization
                // through the state estimator)
                let noise = match m.u_noise_rms {
                    None => "-".to_string(),
                    Some(v) => format!("{v:.3}"),
                };
                s += &format!(
                    "| {} | {} | {} | {} | {} | {peak:.3} | {noise} | {:.1} % | {} | {:.1} µs |\n",
                    r.scenario,
                    run.kind.label(),
                    sci(m.rms_error),
                    sci(m.max_error),
                    m.final_error.map_or_else(|| "-".to_string(), sci),
                    100.0 * m.saturated_fraction,
                    diverged,
                    r.integration.step * 1e6
                );
            }
        }
        s += "\n";
    }
    for (other, name) in [
        (ControllerKind::Independent, "PI observer"),
        (
            ControllerKind::IndependentFeedforward,
            "PI observer + feedforward",
        ),
    ] {
        s += &ratio_table(reports, other, name);
        s += "\n";
    }
    s
}

/// Exact linearization's errors over `other`'s, per robot and scenario.
fn ratio_table(reports: &[Report], other: ControllerKind, name: &str) -> String {
    let mut s = format!("Ratios exact linearization / {name} (> 1: the {name} tracks better):\n\n");
    s += "| robot | scenario | RMS ratio | max ratio | final ratio | better (RMS) |\n";
    s += "|---|---|---:|---:|---:|---|\n";
    for r in reports {
        let (Some(el), Some(pi)) = (
            r.metrics(ControllerKind::ExactLinearization),
            r.metrics(other),
        ) else {
            continue;
        };
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::INFINITY };
        let better = if el.diverged && !pi.diverged {
            format!("{name} (EL diverged)")
        } else if pi.diverged && !el.diverged {
            format!("exact linearization ({name} diverged)")
        } else if el.rms_error < pi.rms_error {
            "exact linearization".to_string()
        } else {
            name.to_string()
        };
        let fin = match (el.final_error, pi.final_error) {
            (Some(a), Some(b)) => ratio_text(ratio(a, b)),
            _ => "-".to_string(),
        };
        s += &format!(
            "| {} | {} | {} | {} | {fin} | {} |\n",
            r.robot,
            r.scenario,
            ratio_text(ratio(el.rms_error, pi.rms_error)),
            ratio_text(ratio(el.max_error, pi.max_error)),
            better
        );
    }
    s
}

/// `doc` with the text between [`BEGIN`] and [`END`] replaced by `table`.
pub fn replace_block(doc: &str, table: &str) -> Option<String> {
    let b = doc.find(BEGIN)? + BEGIN.len();
    let e = doc[b..].find(END)? + b;
    Some(format!(
        "{}\n\n{}\n{}",
        &doc[..b],
        table.trim_end(),
        &doc[e..]
    ))
}
