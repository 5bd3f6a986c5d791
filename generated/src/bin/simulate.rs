//! `simulate`: run a robot's generated controllers in closed loop on its
//! generated plant under a scenario (robots/scenarios/ROBOT/NAME.toml, see
//! docs/scenarios.md) and print the metrics as JSON; or run a whole scenario
//! tree and print (or write into a document) the Markdown comparison table.
//!
//! ```text
//! cargo run --release -p jointgen-generated --bin simulate -- ROBOT SCENARIO.toml [--plot FILE.svg] [--substeps N]
//! cargo run --release -p jointgen-generated --bin simulate -- --baseline --table robots/scenarios [--update docs/scenarios.md]
//! ```
//!
//! Exit status: 0 when the runs completed (a diverged run is a result), 1
//! for a bad scenario file or a failed setup, 2 for usage errors and
//! unknown robots.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use jointgen_generated::robots;
use jointgen_generated::simulation::{self, Options, SimError, plot, table};

const USAGE: &str =
    "usage: simulate ROBOT SCENARIO.toml [--plot FILE.svg] [--substeps N] [--f32] [--baseline]
       simulate --table DIR [--robots NAME,NAME] [--update FILE.md] [--f32] [--baseline]

--f32: run the robots' f32 controllers (generated/src/single); with --table,
       the table of every run in f64 beside f32
--baseline: the graph functions' baseline copy on every CPU
       (jointgen_runtime::isa::force_baseline): results that do not depend
       on the machine; the tables of the docs are made with it";

enum Command {
    Run {
        robot: String,
        scenario: PathBuf,
        plot: Option<PathBuf>,
        substeps: Option<usize>,
        single: bool,
    },
    Table {
        dir: PathBuf,
        update: Option<PathBuf>,
        robots: Option<Vec<String>>,
        single: bool,
    },
}

fn parse(args: Vec<String>) -> Result<Command, String> {
    let mut positional = Vec::new();
    let mut plot = None;
    let mut substeps = None;
    let mut table = None;
    let mut update = None;
    let mut only = None;
    let mut single = false;
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        let mut value = |flag: &str| it.next().ok_or_else(|| format!("{flag} needs a value"));
        match a.as_str() {
            "--plot" => plot = Some(PathBuf::from(value("--plot")?)),
            "--f32" => single = true,
            "--table" => table = Some(PathBuf::from(value("--table")?)),
            "--update" => update = Some(PathBuf::from(value("--update")?)),
            "--robots" => {
                let v = value("--robots")?;
                let names: Vec<String> = v.split(',').map(|n| n.trim().to_owned()).collect();
                if let Some(bad) = names.iter().find(|n| !robots::ROBOTS.contains(&n.as_str())) {
                    return Err(format!(
                        "--robots: unknown robot `{bad}`; known: {}",
                        robots::ROBOTS.join(" ")
                    ));
                }
                only = Some(names);
            }
            "--substeps" => {
                let v = value("--substeps")?;
                substeps = Some(v.parse::<usize>().ok().filter(|&n| n > 0).ok_or_else(|| {
                    format!("--substeps: expected a positive integer, found `{v}`")
                })?);
            }
            flag if flag.starts_with("--") => return Err(format!("unknown option `{flag}`")),
            _ => positional.push(a),
        }
    }
    match (table, positional.as_slice()) {
        (Some(dir), []) if plot.is_none() && substeps.is_none() => Ok(Command::Table {
            dir,
            update,
            robots: only,
            single,
        }),
        (Some(_), _) => Err("--table takes a directory, --robots and --update only".into()),
        (None, [robot, scenario]) if update.is_none() && only.is_none() => Ok(Command::Run {
            robot: robot.clone(),
            scenario: PathBuf::from(scenario),
            plot,
            substeps,
            single,
        }),
        _ => Err("expected ROBOT SCENARIO.toml, or --table DIR".into()),
    }
}

fn fail(e: &SimError) -> ExitCode {
    eprintln!("error: {e}");
    match e {
        SimError::UnknownRobot(_) => ExitCode::from(2),
        _ => ExitCode::from(1),
    }
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}\n\nrobots: {}", robots::ROBOTS.join(" "));
        return ExitCode::SUCCESS;
    }
    if args.iter().any(|a| a == "--baseline") {
        args.retain(|a| a != "--baseline");
        jointgen_runtime::isa::force_baseline(true);
    }
    let command = match parse(args) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match command {
        Command::Run {
            robot,
            scenario,
            plot: plot_path,
            substeps,
            single,
        } => {
            let options = Options {
                substeps,
                trace: plot_path.is_some(),
                single,
            };
            let report = match simulation::simulate_file(&robot, &scenario, options) {
                Ok(r) => r,
                Err(e) => return fail(&e),
            };
            if let Some(path) = plot_path {
                if let Err(e) = plot::write_svg(&report, &path) {
                    return fail(&e);
                }
                eprintln!("wrote {}", path.display());
            }
            match serde_json::to_string_pretty(&report.to_json()) {
                // a closed pipe (`| head`) is not an error of the run
                Ok(text) => {
                    let _ = writeln!(std::io::stdout(), "{text}");
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(1);
                }
            }
        }
        Command::Table {
            dir,
            update,
            robots: only,
            single,
        } => {
            let mut reports = match table::run_tree(&dir) {
                Ok(r) => r,
                Err(e) => return fail(&e),
            };
            if let Some(only) = &only {
                reports.retain(|r| only.contains(&r.robot));
            }
            let text = if single {
                let options = Options {
                    single: true,
                    ..Options::default()
                };
                let mut f32_reports = match table::run_tree_with(&dir, &options) {
                    Ok(r) => r,
                    Err(e) => return fail(&e),
                };
                if let Some(only) = &only {
                    f32_reports.retain(|r| only.contains(&r.robot));
                }
                table::f32_markdown(&reports, &f32_reports)
            } else {
                table::markdown(&reports)
            };
            match update {
                None => {
                    let _ = write!(std::io::stdout(), "{text}");
                }
                Some(path) => {
                    let doc = match std::fs::read_to_string(&path) {
                        Ok(d) => d,
                        Err(e) => {
                            eprintln!("error: {}: {e}", path.display());
                            return ExitCode::from(1);
                        }
                    };
                    let Some(new) = table::replace_block(&doc, &text) else {
                        eprintln!(
                            "error: {}: no `{}` ... `{}` block to replace",
                            path.display(),
                            table::BEGIN,
                            table::END
                        );
                        return ExitCode::from(1);
                    };
                    if let Err(e) = std::fs::write(&path, new) {
                        eprintln!("error: {}: {e}", path.display());
                        return ExitCode::from(1);
                    }
                    eprintln!("updated {}", path.display());
                }
            }
        }
    }
    ExitCode::SUCCESS
}
