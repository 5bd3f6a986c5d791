//! The `jointgen` command line (DESIGN.md §5, a contract): it parses the
//! arguments, calls the pure core ([`crate::pipeline`], [`crate::design`])
//! and prints; files are read and written through [`crate::frontend`].
//! Exit codes: 0 ok, 1 bad input or a fatal check (message on stderr), 2
//! usage. Warnings go to stderr and never change stdout.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde_json::{Value, json};

use crate::design::{self, Vary, plant_variants, variant_flags, vary_variants};
use crate::diagnostic::Diagnostic;
use crate::emit::Float;
use crate::error::{Error, Result};
use crate::frontend::{
    FsFiles, display_path, generate_folder, read_text, render_error, write_if_changed,
};
use crate::pipeline::{self, GenerateOptions};
use crate::robot::{self, JointKind, Robot};
use crate::timings;

/// jointgen: build-time symbolic control synthesis for robots with elastic joints.
#[derive(Debug, Parser)]
#[command(name = "jointgen", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate a description and print the analysis report (joints, masses,
    /// op counts, the checks of the paper incl. the coupled check).
    Check {
        /// The robot description (TOML).
        robot: PathBuf,
        /// Print JSON instead of the readable report.
        #[arg(long)]
        json: bool,
        /// Print the wall-clock time of each pipeline phase on stderr.
        #[arg(long)]
        timings: bool,
    },
    /// Evaluate the derived quantities at the states of a JSON file.
    Eval {
        /// The robot description (TOML).
        robot: PathBuf,
        /// JSON: {"q","qd","p","pd","m"[,"v"]} or an array of them.
        #[arg(long)]
        state: PathBuf,
    },
    /// The linear design per axis.
    Design {
        /// The robot description (TOML).
        robot: PathBuf,
        /// Print the JSON of DESIGN.md §5 (default: a readable summary).
        #[arg(long)]
        json: bool,
    },
    /// Emit the controller module of one robot.
    Generate {
        /// The robot description (TOML).
        robot: PathBuf,
        /// Output file (stdout without it); with `--lang c` the folder
        /// that receives NAME.h and NAME.c (required then).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// The language of the module: rust (DESIGN.md §6) or c (C99).
        #[arg(long, value_enum, default_value_t = Lang::Rust)]
        lang: Lang,
        /// Floating-point precision of the emitted code (default: the
        /// description's `[emit] float`, else f64).
        #[arg(long, value_enum)]
        float: Option<FloatArg>,
        /// Print the wall-clock time of each pipeline phase on stderr.
        #[arg(long)]
        timings: bool,
    },
    /// Regenerate every module of a folder of descriptions and the index module.
    GenerateAll {
        /// Folder of robot descriptions (`*.toml`).
        robots: PathBuf,
        /// Output folder; the tree goes to OUT/robots/.
        out: PathBuf,
    },
    /// Search per-axis controller and observer speeds for the largest
    /// coupled margin; print the [design.independent] tables as TOML.
    Tune {
        /// The robot description (TOML).
        robot: PathBuf,
        /// Also stabilise the plant with the body of the last joint in joint
        /// order (mass and inertia about the COM) scaled by this factor,
        /// e.g. 1.5 for +50 % payload (0.001 .. 1000).
        #[arg(long, value_name = "SCALE", value_parser = positive_scale)]
        payload: Option<f64>,
        /// Also stabilise the plant with every drive stiffness K scaled by
        /// this factor, e.g. 0.8 for K -20 % (0.001 .. 1000; with
        /// --payload: both changes alone and together).
        #[arg(long, value_name = "SCALE", value_parser = positive_scale)]
        stiffness: Option<f64>,
        /// Also stabilise every corner of a box of plant factors, e.g.
        /// J=0.9..1.1,G=0.9..1.1,T=0.5..2,K=0.8..1.2,payload=1..2: each
        /// factor scales that quantity on every joint at once (motor
        /// inertia, drive gain, time constant, stiffness; payload the last
        /// body's mass and inertia), NAME=VALUE a single value (factors
        /// 0.001 .. 1000; not with --payload or --stiffness)
        #[arg(long, value_name = "BOX", value_parser = vary_box, conflicts_with_all = ["payload", "stiffness"])]
        vary: Option<Vary>,
    },
}

/// The languages `generate` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Lang {
    /// A Rust module (DESIGN.md §6).
    Rust,
    /// A C99 header and source.
    C,
}

/// `--float`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FloatArg {
    /// Double precision.
    F64,
    /// Single precision.
    F32,
}

impl From<FloatArg> for Float {
    fn from(f: FloatArg) -> Float {
        match f {
            FloatArg::F64 => Float::F64,
            FloatArg::F32 => Float::F32,
        }
    }
}

/// Run the CLI on the process arguments; returns the exit code.
pub fn main() -> ExitCode {
    let mut out = std::io::stdout().lock();
    let mut err = std::io::stderr().lock();
    ExitCode::from(run_args(std::env::args_os(), &mut out, &mut err))
}

/// Run the CLI on `args` (the first is the program name) writing to the
/// given streams: the whole command line in-process, for tests. Returns the
/// exit code: 0 ok, 1 bad input or a fatal check, 2 usage.
pub fn run_args<I, T>(args: I, stdout: &mut dyn Write, stderr: &mut dyn Write) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let text = e.render().to_string();
            if e.use_stderr() {
                let _ = stderr.write_all(text.as_bytes());
                return 2;
            }
            let _ = stdout.write_all(text.as_bytes());
            return 0;
        }
    };
    let mut io = Io {
        out: stdout,
        err: stderr,
    };
    match run(cli.command, &mut io) {
        Ok(()) => 0,
        Err(e) => {
            let _ = writeln!(io.err, "error: {}", render_error(&e));
            if matches!(e, Error::Usage(_)) { 2 } else { 1 }
        }
    }
}

/// Where a command prints.
struct Io<'a> {
    out: &'a mut dyn Write,
    err: &'a mut dyn Write,
}

impl Io<'_> {
    fn print(&mut self, text: &str) -> Result<()> {
        self.out
            .write_all(text.as_bytes())
            .and_then(|_| self.out.flush())
            .map_err(|e| Error::Io {
                path: "<stdout>".into(),
                source: e,
            })
    }

    fn warn(&mut self, warnings: &[Diagnostic]) {
        for w in warnings {
            let _ = writeln!(self.err, "warning: {w}");
        }
    }

    fn note(&mut self, text: &str) {
        let _ = writeln!(self.err, "{text}");
    }
}

fn load(path: &Path, io: &mut Io) -> Result<Robot> {
    let robot = robot::load(path, &FsFiles)?;
    io.warn(&robot.warnings);
    Ok(robot)
}

fn run(command: Command, io: &mut Io) -> Result<()> {
    let timed = matches!(
        command,
        Command::Check { timings: true, .. } | Command::Generate { timings: true, .. }
    );
    if !timed {
        return dispatch(command, io);
    }
    let (result, figures) = timings::record(|| dispatch(command, io));
    io.note(&figures.table());
    result
}

fn dispatch(command: Command, io: &mut Io) -> Result<()> {
    match command {
        Command::Check { robot, json, .. } => check(&robot, json, io),
        Command::Eval { robot, state } => eval(&robot, &state, io),
        Command::Design { robot, json } => design(&robot, json, io),
        Command::Generate {
            robot,
            output,
            lang,
            float,
            ..
        } => {
            let float = float.map(Float::from);
            match lang {
                Lang::Rust => generate(&robot, output.as_deref(), float, io),
                Lang::C => generate_c(&robot, output.as_deref(), float, io),
            }
        }
        Command::GenerateAll { robots, out } => generate_all(&robots, &out, io),
        Command::Tune {
            robot,
            payload,
            stiffness,
            vary,
        } => tune(&robot, (payload, stiffness), vary.as_ref(), io),
    }
}

/// The command that regenerates the checked-in tree (line 2 of its files).
pub const GENERATE_ALL: &str = "cargo run -p jointgen -- generate-all robots/ generated/src/";

// ---------------------------------------------------------------- check

fn check(path: &Path, json: bool, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let analysis = pipeline::analyse(&robot)?;
    let design = &analysis.design;
    io.warn(&design.warnings);
    let ops = pipeline::op_counts(&robot);
    let (ops_m, ops_h, ops_u) = (ops.mass_matrix, ops.bias, ops.control);
    let m0: Vec<f64> = design.axes.iter().map(|a| a.M0).collect();
    let res = pipeline::resonances(&robot, &m0);
    let design_json = design.to_json();
    if json {
        let joints: Vec<Value> = robot
            .joints
            .iter()
            .map(|j| {
                json!({
                    "name": j.name,
                    "kind": match j.kind { JointKind::Revolute => "revolute", JointKind::Prismatic => "prismatic" },
                    "parent": j.parent.map(|p| robot.joints[p].name.clone()),
                    "link": j.link,
                    "merged_links": j.merged_links,
                    "mass": j.body.mass,
                    "limits": [j.limits.lower, j.limits.upper],
                })
            })
            .collect();
        let out = json!({
            "robot": robot.name,
            "n": robot.dof(),
            "joints": joints,
            "warnings": robot.warnings.iter().chain(&design.warnings).map(|w| w.to_string()).collect::<Vec<_>>(),
            "ops": { "M": ops_m, "h": ops_h, "control": ops_u },
            "m0": m0,
            "resonance": res,
            "checks": design_json.get("checks").cloned().unwrap_or(Value::Null),
            "coupled": design_json.get("coupled").cloned().unwrap_or(Value::Null),
        });
        io.print(&format!(
            "{}\n",
            serde_json::to_string_pretty(&out).unwrap_or_default()
        ))?;
    } else {
        let mut s = String::new();
        s.push_str(&format!(
            "robot `{}`: {} joint(s), {}\n\n",
            robot.name,
            robot.dof(),
            display_path(path)
        ));
        s.push_str("joint             kind       mass (kg)   M0          resonance (rad/s)\n");
        for (i, j) in robot.joints.iter().enumerate() {
            s.push_str(&format!(
                "{:<17} {:<10} {:<11.6} {:<11.6} {:.3}\n",
                j.name,
                match j.kind {
                    JointKind::Revolute => "revolute",
                    JointKind::Prismatic => "prismatic",
                },
                j.body.mass,
                m0.get(i).copied().unwrap_or(f64::NAN),
                res.get(i).copied().unwrap_or(f64::NAN),
            ));
        }
        let total: f64 = robot.joints.iter().map(|j| j.body.mass).sum();
        s.push_str(&format!("total moving mass {total:.6} kg\n\n"));
        s.push_str(&format!(
            "operations (CasADi's count): M {ops_m}, h {ops_h}, control (6) {ops_u}\n\n"
        ));
        s.push_str(&design::render_checks(&design.checks));
        s.push('\n');
        if let (Some(r), Some(w)) = (design.coupled.spectral_radius, &design.coupled.worst_sample) {
            s.push_str(&format!(
                "coupled check: largest spectral radius {r:.6} at q = {w:?}\n"
            ));
        }
        s.push_str(
            "\noutputs: exact linearization uses y = q (no zero dynamics); y = p would give only \
             marginally stable zero dynamics. The method needs h smooth to third order: declared \
             Coulomb friction is refused, omitted or smoothed by tanh as [design.exact_linearization] \
             coulomb says.\n",
        );
        io.print(&s)?;
    }
    match design.fatal() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------- design

fn design(path: &Path, json: bool, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let analysis = pipeline::analyse(&robot)?;
    let design = &analysis.design;
    io.warn(&design.warnings);
    if json {
        let v = design.to_json();
        io.print(&format!(
            "{}\n",
            serde_json::to_string_pretty(&v).unwrap_or_default()
        ))?;
    } else {
        io.print(&design::render_checks(&design.checks))?;
    }
    match design.fatal() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------- tune

/// A plant change factor of `tune`: finite, within [`crate::robot::PLANT_FACTOR_RANGE`].
fn positive_scale(text: &str) -> std::result::Result<f64, String> {
    let (lo, hi) = crate::robot::PLANT_FACTOR_RANGE;
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && (lo..=hi).contains(&v) => Ok(v),
        Ok(v) => Err(format!("the scale must be within {lo} .. {hi}, found {v}")),
        Err(e) => Err(format!("not a number: {e}")),
    }
}

/// The box of `tune --vary` ([`Vary::parse`], factors within
/// [`crate::robot::PLANT_FACTOR_RANGE`]).
fn vary_box(text: &str) -> std::result::Result<Vary, String> {
    Vary::parse(text, crate::robot::PLANT_FACTOR_RANGE)
}

fn tune(
    path: &Path,
    (payload, stiffness): (Option<f64>, Option<f64>),
    vary: Option<&Vary>,
    io: &mut Io,
) -> Result<()> {
    let robot = load(path, io)?;
    let facts = crate::dynamics::workspace::facts(&robot)?;
    let started = std::time::Instant::now();
    let mut variants = plant_variants(&robot, payload, stiffness)?;
    // the description's `robust` box joins the search where the command
    // line names no changed plant of its own
    let declared = robot
        .design
        .independent
        .robust
        .as_ref()
        .filter(|_| vary.is_none() && payload.is_none() && stiffness.is_none())
        .map(|s| Vary {
            factors: s.value.clone(),
        });
    if let Some(v) = vary.or(declared.as_ref()) {
        variants.extend(vary_variants(&robot, v)?);
    }
    let mut tuning = design::tune_robust(&robot, &facts, &variants)?;
    tuning.flags = variant_flags(payload, stiffness) + &vary.map(Vary::flag).unwrap_or_default();
    io.print(&tuning.to_toml())?;
    io.note(tuning.summary().trim_end());
    io.note(&format!(
        "tuned in {:.1} s",
        started.elapsed().as_secs_f64()
    ));
    tuning.require_stable(path)
}

// ---------------------------------------------------------------- eval

fn eval(path: &Path, state: &Path, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let text = read_text(state)?;
    let (states, is_array) = pipeline::parse_states(state, &text, robot.dof())?;
    let results = pipeline::evaluate(&robot, &states)?;
    let value = if is_array {
        Value::Array(results)
    } else {
        results.into_iter().next().unwrap_or(Value::Null)
    };
    io.print(&format!(
        "{}\n",
        serde_json::to_string(&value).unwrap_or_default()
    ))
}

// ---------------------------------------------------------------- generate

fn generate(path: &Path, output: Option<&Path>, float: Option<Float>, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let shown = display_path(path);
    let flag = match float {
        Some(Float::F32) => " --float f32",
        Some(Float::F64) => " --float f64",
        None => "",
    };
    let regenerate = match output {
        Some(o) => format!("jointgen generate{flag} {shown} -o {}", display_path(o)),
        None => format!("jointgen generate{flag} {shown}"),
    };
    let mut options = GenerateOptions::new()
        .header_path(shown)
        .regenerate(regenerate);
    if let Some(f) = float {
        options = options.float(f);
    }
    let generated = pipeline::generate(&robot, &options)?;
    io.warn(&generated.design.warnings);
    io.warn(&generated.warnings);
    match output {
        None => io.print(&generated.module.source),
        Some(file) => write_if_changed(file, &generated.module.source).map(|_| ()),
    }
}

/// `generate --lang c -o DIR`: DIR/NAME.h and DIR/NAME.c, both generated
/// before either is written.
fn generate_c(path: &Path, output: Option<&Path>, float: Option<Float>, io: &mut Io) -> Result<()> {
    let Some(dir) = output else {
        return Err(Error::Usage(
            "`--lang c` writes two files: give the folder with -o DIR".into(),
        ));
    };
    if dir.is_file() {
        return Err(Error::Usage(format!(
            "`--lang c`: -o names a folder, and {} is a file",
            display_path(dir)
        )));
    }
    let robot = load(path, io)?;
    let shown = display_path(path);
    let flag = match float {
        Some(Float::F32) => " --float f32",
        Some(Float::F64) => " --float f64",
        None => "",
    };
    let options = GenerateOptions::new()
        .header_path(shown.clone())
        .regenerate(format!(
            "jointgen generate --lang c{flag} {shown} -o {}",
            display_path(dir)
        ));
    let float = float.unwrap_or(robot.emit.float);
    let generated = pipeline::generate_c(&robot, &options, float)?;
    io.warn(&generated.design.warnings);
    let m = &generated.module;
    std::fs::create_dir_all(dir).map_err(|e| Error::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let stem = m.prefix.trim_end_matches('_');
    for (file, text) in [
        (dir.join(format!("{stem}.h")), &m.header),
        (dir.join(format!("{stem}.c")), &m.source),
    ] {
        if write_if_changed(&file, text)? {
            io.note(&format!("wrote {}", display_path(&file)));
        }
    }
    Ok(())
}

fn generate_all(robots_dir: &Path, out: &Path, io: &mut Io) -> Result<()> {
    // everything is generated before anything is written: bad input writes nothing
    let tree = generate_folder(robots_dir, GENERATE_ALL)?;
    io.warn(&tree.warnings);
    write_tree(&out.join("robots"), &tree.files, io)?;
    write_tree(&out.join("single"), &tree.single_files, io)
}

/// The files of a generated tree into `dir`; `*.rs` files there that the
/// tree does not have (a removed description) are removed.
fn write_tree(
    dir: &Path,
    files: &std::collections::BTreeMap<String, String>,
    io: &mut Io,
) -> Result<()> {
    for (name, contents) in files {
        if write_if_changed(&dir.join(name), contents)? {
            io.note(&format!("wrote {}", display_path(&dir.join(name))));
        }
    }
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if p.extension().is_some_and(|x| x == "rs") && !files.contains_key(name) {
                std::fs::remove_file(&p).map_err(|e| Error::Io {
                    path: p.clone(),
                    source: e,
                })?;
                io.note(&format!("removed stale {}", display_path(&p)));
            }
        }
    }
    Ok(())
}
