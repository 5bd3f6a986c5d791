//! The `jointgen` command line (DESIGN.md §5, a contract): argument parsing,
//! file IO and printing around the pure core. Exit codes: 0 ok, 1 bad input
//! or a fatal check (message on stderr), 2 usage. Warnings go to stderr and
//! never change stdout.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde_json::{Map, Value, json};

use crate::diagnostic::Diagnostic;
use crate::dynamics::ExactLinearization;
use crate::dynamics::elin::coulomb_model;
use crate::dynamics::jets::CoulombModel;
use crate::dynamics::tree::CanonicalTree;
use crate::error::{Error, Result};
use crate::pipeline::{self, GenerateOptions};
use crate::robot::{self, FsFiles, JointKind, Robot};
use crate::sym::{Id, Tape};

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
        /// Output file (stdout without it).
        #[arg(short, long)]
        output: Option<PathBuf>,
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
    },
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
            1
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

fn load(path: &Path, io: &mut Io) -> Result<Robot> {
    let robot = robot::load(path, &FsFiles)?;
    io.warn(&robot.warnings);
    Ok(robot)
}

fn run(command: Command, io: &mut Io) -> Result<()> {
    match command {
        Command::Check { robot, json } => check(&robot, json, io),
        Command::Eval { robot, state } => eval(&robot, &state, io),
        Command::Design { robot, json } => design(&robot, json, io),
        Command::Generate { robot, output } => generate(&robot, output.as_deref(), io),
        Command::GenerateAll { robots, out } => generate_all(&robots, &out, io),
        Command::Tune {
            robot,
            payload,
            stiffness,
        } => tune(&robot, payload, stiffness, io),
    }
}

/// The command that regenerates the checked-in tree (line 2 of its files).
pub const GENERATE_ALL: &str = "cargo run -p jointgen -- generate-all robots/ generated/src/";

/// A path as the generated header shows it: forward slashes, no leading `./`.
pub fn display_path(p: &Path) -> String {
    let s: Vec<String> = p
        .components()
        .filter(|c| !matches!(c, std::path::Component::CurDir))
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    s.join("/")
}

// ---------------------------------------------------------------- check

/// Op counts of M, h and control (6) (with Coulomb friction left out of the
/// count where the description refuses it: `check` is unaffected by it).
fn op_counts(robot: &Robot) -> (usize, usize, usize) {
    let coulomb = coulomb_model(robot).unwrap_or(CoulombModel::Omit);
    let el = ExactLinearization::from_tree(robot, &CanonicalTree::new(robot), coulomb);
    let g = &el.graph;
    let m: Vec<Id> = el.mass_matrix.iter().flatten().copied().collect();
    (
        g.count_ops(&m).total(),
        g.count_ops(&el.bias).total(),
        g.count_ops(&el.u).total(),
    )
}

fn resonance(robot: &Robot, m0: &[f64]) -> Vec<f64> {
    robot
        .joints
        .iter()
        .zip(m0)
        .map(|(j, &m)| (j.drive.stiffness * (1.0 / m + 1.0 / j.drive.motor_inertia)).sqrt())
        .collect()
}

fn check(path: &Path, json: bool, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let analysis = pipeline::analyse(&robot)?;
    let design = &analysis.design;
    io.warn(&design.warnings);
    let (ops_m, ops_h, ops_u) = op_counts(&robot);
    let m0: Vec<f64> = design.axes.iter().map(|a| a.M0).collect();
    let res = resonance(&robot, &m0);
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
        s.push_str(&crate::design::render_checks(&design.checks));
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
        io.print(&crate::design::render_checks(&design.checks))?;
    }
    match design.fatal() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------- tune

/// The range of a plant change factor of `tune`: a payload or stiffness
/// change of more than three decades is a unit error, not a robustness
/// question (and would end in a singular linearised model).
const SCALE_RANGE: (f64, f64) = (1e-3, 1e3);

/// A plant change factor of `tune`: finite, within [`SCALE_RANGE`].
fn positive_scale(text: &str) -> std::result::Result<f64, String> {
    let (lo, hi) = SCALE_RANGE;
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && (lo..=hi).contains(&v) => Ok(v),
        Ok(v) => Err(format!("the scale must be within {lo} .. {hi}, found {v}")),
        Err(e) => Err(format!("not a number: {e}")),
    }
}

fn tune(path: &Path, payload: Option<f64>, stiffness: Option<f64>, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let facts = crate::dynamics::workspace::facts(&robot)?;
    let started = std::time::Instant::now();
    // the changed plants: each change alone and, with both, together
    let mut changes = Vec::new();
    if let Some(p) = payload {
        changes.push((p, 1.0, format!("--payload {p}")));
    }
    if let Some(k) = stiffness {
        changes.push((1.0, k, format!("--stiffness {k}")));
    }
    if let (Some(p), Some(k)) = (payload, stiffness) {
        changes.push((p, k, format!("--payload {p} --stiffness {k}")));
    }
    let mut variants = Vec::new();
    for (p, k, label) in changes {
        let changed = robot.with_changed_plant(p, k);
        let facts = crate::dynamics::workspace::facts(&changed).map_err(|e| match e {
            Error::Invalid(mut ds) => {
                for d in &mut ds.0 {
                    d.message = format!("on the plant with {label}: {}", d.message);
                }
                Error::Invalid(ds)
            }
            other => other,
        })?;
        variants.push(crate::design::PlantVariant {
            label,
            robot: changed,
            facts,
        });
    }
    let mut tuning = crate::design::tune_robust(&robot, &facts, &variants)?;
    tuning.flags = [
        payload.map(|p| format!(" --payload {p}")),
        stiffness.map(|k| format!(" --stiffness {k}")),
    ]
    .into_iter()
    .flatten()
    .collect();
    io.print(&tuning.to_toml())?;
    io.note(tuning.summary().trim_end());
    io.note(&format!(
        "tuned in {:.1} s",
        started.elapsed().as_secs_f64()
    ));
    if tuning.stable {
        Ok(())
    } else {
        Err(Error::Design(
            Diagnostic::new(
                path,
                "design.independent",
                if tuning.spectral_radius < 1.0 {
                    format!(
                        "no tuning found that is stable on every plant: the nominal plant is stable ({:.6}), the largest radius on a changed plant is {:.6} >= 1 (see above for what may make one exist)",
                        tuning.spectral_radius,
                        tuning
                            .robust
                            .iter()
                            .fold(0.0f64, |a, v| a.max(v.radius))
                    )
                } else {
                    format!(
                        "no stable tuning found: the best coupled spectral radius is {:.6} >= 1 (see above for what would make one exist)",
                        tuning.spectral_radius
                    )
                },
            )
            .into(),
        ))
    }
}

// ---------------------------------------------------------------- eval

/// One state of `eval`'s input.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalState {
    /// q, q', p, p', m.
    pub x: [Vec<f64>; 5],
    /// v, if given.
    pub v: Option<Vec<f64>>,
}

/// Parse `eval`'s input: one object or an array of them; other keys are
/// ignored; wrong lengths are an error naming the key.
pub fn parse_states(file: &Path, text: &str, n: usize) -> Result<(Vec<EvalState>, bool)> {
    let bad = |field: String, msg: String| Error::invalid(Diagnostic::new(file, field, msg));
    let value: Value = serde_json::from_str(text).map_err(|e| {
        Error::invalid(
            Diagnostic::new(file, "", format!("not valid JSON: {e}"))
                .at(e.line() as u32, e.column() as u32),
        )
    })?;
    let (items, is_array) = match value {
        Value::Array(a) => (a, true),
        v @ Value::Object(_) => (vec![v], false),
        _ => {
            return Err(bad(
                String::new(),
                "expected a state object or an array of them".into(),
            ));
        }
    };
    let mut out = Vec::new();
    for (k, item) in items.iter().enumerate() {
        let where_ = |key: &str| {
            if is_array {
                format!("[{k}].{key}")
            } else {
                key.to_owned()
            }
        };
        let Value::Object(obj) = item else {
            return Err(bad(where_(""), "expected an object".into()));
        };
        let vector =
            |obj: &Map<String, Value>, key: &str, required: bool| -> Result<Option<Vec<f64>>> {
                match obj.get(key) {
                    None if required => Err(bad(where_(key), "missing".into())),
                    None => Ok(None),
                    Some(Value::Array(a)) => {
                        if a.len() != n {
                            return Err(bad(
                                where_(key),
                                format!("expected {n} numbers, found {}", a.len()),
                            ));
                        }
                        a.iter()
                            .map(|x| {
                                x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                                    bad(where_(key), format!("expected finite numbers, found {x}"))
                                })
                            })
                            .collect::<Result<Vec<f64>>>()
                            .map(Some)
                    }
                    Some(other) => Err(bad(
                        where_(key),
                        format!("expected an array of {n} numbers, found {other}"),
                    )),
                }
            };
        let mut x: [Vec<f64>; 5] = Default::default();
        for (slot, key) in x.iter_mut().zip(["q", "qd", "p", "pd", "m"]) {
            *slot = vector(obj, key, true)?.unwrap_or_default();
        }
        let v = vector(obj, "v", false)?;
        out.push(EvalState { x, v });
    }
    Ok((out, is_array))
}

/// Evaluate every key of DESIGN.md §5 at the given states.
pub fn evaluate(robot: &Robot, states: &[EvalState]) -> Result<Vec<Value>> {
    let el = ExactLinearization::new(robot)?;
    let n = el.n;
    let g = &el.graph;
    let mut outputs: Vec<Id> = el.mass_matrix.iter().flatten().copied().collect();
    for v in [&el.bias, &el.qdd, &el.q3, &el.q4, &el.a4, &el.a5, &el.a6] {
        outputs.extend(v);
    }
    outputs.extend(el.bd.iter().flatten());
    outputs.extend(&el.u);
    let tape = Tape::new(g, &outputs);
    let mut results = Vec::new();
    let mut scratch = Vec::new();
    for (k, s) in states.iter().enumerate() {
        let mut vars: Vec<f64> = s.x.iter().flatten().copied().collect();
        vars.extend(s.v.clone().unwrap_or_else(|| vec![0.0; n]));
        let vals = tape.eval_into(&vars, &mut scratch);
        let mut at = 0;
        let mut take = |len: usize| {
            let v = vals[at..at + len].to_vec();
            at += len;
            v
        };
        let rows = |v: Vec<f64>| -> Vec<Vec<f64>> { v.chunks(n).map(<[f64]>::to_vec).collect() };
        let m = rows(take(n * n));
        let keys = ["h", "qdd", "q3", "q4", "a4", "a5", "a6"];
        let mut obj = Map::new();
        obj.insert("M".into(), json!(m));
        for key in keys {
            obj.insert(key.into(), json!(take(n)));
        }
        obj.insert("Bd".into(), json!(rows(take(n * n))));
        let u = take(n);
        if s.v.is_some() {
            obj.insert("u".into(), json!(u));
        }
        let finite = vals.iter().take(at).all(|x| x.is_finite());
        if !finite {
            let bad: Vec<&str> = obj
                .iter()
                .filter(|(_, v)| !json_finite(v))
                .map(|(k, _)| k.as_str())
                .collect();
            return Err(Error::invalid(Diagnostic::new(
                robot.description.clone(),
                format!("state {k}"),
                format!(
                    "non-finite result in {} (M(q) singular at this q, or the state is too large)",
                    bad.join(", ")
                ),
            )));
        }
        results.push(Value::Object(obj));
    }
    Ok(results)
}

fn json_finite(v: &Value) -> bool {
    match v {
        Value::Array(a) => a.iter().all(json_finite),
        Value::Number(x) => x.as_f64().is_some_and(f64::is_finite),
        Value::Null => false,
        _ => true,
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.to_owned(),
        source: e,
    })
}

fn eval(path: &Path, state: &Path, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let text = read_text(state)?;
    let (states, is_array) = parse_states(state, &text, robot.dof())?;
    let results = evaluate(&robot, &states)?;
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

fn generate(path: &Path, output: Option<&Path>, io: &mut Io) -> Result<()> {
    let robot = load(path, io)?;
    let shown = display_path(path);
    let regenerate = match output {
        Some(o) => format!("jointgen generate {shown} -o {}", display_path(o)),
        None => format!("jointgen generate {shown}"),
    };
    let options = GenerateOptions {
        header_path: Some(shown),
        regenerate: Some(regenerate),
    };
    let generated = pipeline::generate(&robot, &options)?;
    io.warn(&generated.design.warnings);
    match output {
        None => io.print(&generated.module.source),
        Some(file) => write_if_changed(file, &generated.module.source).map(|_| ()),
    }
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

/// Generate every module of `robots_dir` in memory: file name -> contents
/// of the tree under `robots/`. Nothing is written; warnings are dropped.
pub fn generate_tree(robots_dir: &Path) -> Result<std::collections::BTreeMap<String, String>> {
    generate_tree_with_warnings(robots_dir).map(|(files, _)| files)
}

/// [`generate_tree`] and the warnings met on the way.
pub fn generate_tree_with_warnings(
    robots_dir: &Path,
) -> Result<(std::collections::BTreeMap<String, String>, Vec<Diagnostic>)> {
    let mut warnings = Vec::new();
    let mut modules = Vec::new();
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
            let options = GenerateOptions {
                header_path: Some(display_path(&shown)),
                regenerate: Some(GENERATE_ALL.into()),
            };
            pipeline::generate(&robot, &options).map(|g| (robot, g))
        });
        match result {
            Ok((robot, g)) => {
                warnings.extend(robot.warnings.iter().cloned());
                warnings.extend(g.design.warnings.iter().cloned());
                modules.push(g.module);
            }
            Err(e) => errors.push(render_error(&e)),
        }
    }
    if !errors.is_empty() {
        return Err(Error::Invalid(crate::diagnostic::Diagnostics(
            errors
                .into_iter()
                .map(|e| Diagnostic::new(robots_dir, "", e))
                .collect(),
        )));
    }
    Ok((pipeline::generate_tree(&modules), warnings))
}

fn generate_all(robots_dir: &Path, out: &Path, io: &mut Io) -> Result<()> {
    // everything is generated before anything is written: bad input writes nothing
    let (files, warnings) = generate_tree_with_warnings(robots_dir)?;
    io.warn(&warnings);
    let dir = out.join("robots");
    for (name, contents) in &files {
        if write_if_changed(&dir.join(name), contents)? {
            io.note(&format!("wrote {}", display_path(&dir.join(name))));
        }
    }
    // stale modules: *.rs in the tree without a description
    if let Ok(rd) = std::fs::read_dir(&dir) {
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
