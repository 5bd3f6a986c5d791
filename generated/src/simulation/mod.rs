//! Closed-loop simulation of the generated controllers on the generated
//! plant (std only): the experiment of Section 5 of the paper, run with the
//! code jointgen emitted, never with a re-implementation of it.
//!
//! A [`Scenario`] (robots/scenarios/ROBOT/NAME.toml, schema in
//! docs/scenarios.md) says what the experiment is: trajectory, duration, how
//! the simulated plant differs from the description, measurement noise.
//! [`simulate`] runs it on a robot found by name (`robots::dispatch`), for
//! every controller the robot's module generates, and returns a [`Report`]
//! (metrics, optional traces) that [`Report::to_json`] prints and
//! [`plot::write_svg`] draws. [`table`] runs a whole scenario tree and
//! renders the Markdown comparison of docs/scenarios.md.
//!
//! What the closed loop is (sampling, hold, saturation, start state,
//! integration step) is documented in [`closed_loop`].

pub mod closed_loop;
pub mod noise;
pub mod plot;
pub mod scenario;
pub mod single;
pub mod table;

use std::fmt;
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

use crate::robots;
use crate::runtime::{RobotModel, RobotVisitor};

pub use scenario::{Scenario, Sensors, Timing};

/// Why a simulation could not run (a run that diverges is a result, not an
/// error).
#[derive(Debug, Clone, PartialEq)]
pub enum SimError {
    /// A file could not be read or written.
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        message: String,
    },
    /// A scenario file is not valid TOML or not of the schema (unknown keys
    /// included); the message has the line and column.
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A scenario does not fit the robot, or a value is out of range.
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// No generated robot has this name.
    UnknownRobot(String),
    /// The simulation could not start (no static equilibrium, bad plant).
    Setup {
        /// The scenario file.
        path: String,
        /// What failed.
        message: String,
    },
    /// The plot could not be drawn.
    Plot(String),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Io { path, message } => write!(f, "{path}: {message}"),
            SimError::Parse { path, message } => write!(f, "{path}: {message}"),
            SimError::Invalid { path, message } => write!(f, "{path}: {message}"),
            SimError::UnknownRobot(name) => write!(
                f,
                "unknown robot `{name}`; known: {}",
                robots::ROBOTS.join(", ")
            ),
            SimError::Setup { path, message } => write!(f, "{path}: {message}"),
            SimError::Plot(message) => write!(f, "plot: {message}"),
        }
    }
}

impl std::error::Error for SimError {}

/// The controllers a run compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// Section 3: control (6) with the tracking law (8), full state.
    ExactLinearization,
    /// Section 5: control (56) with the PI observer, measurement only.
    Independent,
    /// Section 4.1: reverse linearization, measurement only (where generated).
    ReverseLinearization,
    /// Control (56) in reference mode: the model's feedforward u_ff along
    /// r .. r^(5) plus the PI observer's control of the deviation
    /// (`step_reference`), measurement only.
    IndependentFeedforward,
}

impl ControllerKind {
    /// Every kind, in report order.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::ExactLinearization,
        ControllerKind::Independent,
        ControllerKind::ReverseLinearization,
        ControllerKind::IndependentFeedforward,
    ];

    /// The JSON key.
    pub fn key(self) -> &'static str {
        match self {
            ControllerKind::ExactLinearization => "exact_linearization",
            ControllerKind::Independent => "independent",
            ControllerKind::ReverseLinearization => "reverse_linearization",
            ControllerKind::IndependentFeedforward => "independent_feedforward",
        }
    }

    /// A short label for tables and plots.
    pub fn label(self) -> &'static str {
        match self {
            ControllerKind::ExactLinearization => "exact linearization (6)+(8)",
            ControllerKind::Independent => "PI observer (56)",
            ControllerKind::ReverseLinearization => "reverse linearization",
            ControllerKind::IndependentFeedforward => "PI observer (56) + feedforward",
        }
    }
}

/// What one run measured, over the time before divergence (never NaN).
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// sqrt of the mean of e_i(t)^2 over every joint and RK4 sub-step (rad,
    /// or m for prismatic joints).
    pub rms_error: f64,
    /// max |e_i(t)| over every joint and sub-step.
    pub max_error: f64,
    /// Per joint RMS error.
    pub rms_error_per_joint: Vec<f64>,
    /// Per joint max error.
    pub max_error_per_joint: Vec<f64>,
    /// Per joint max |u| applied.
    pub peak_u: Vec<f64>,
    /// max_i |e_i| at the end of the run, after the hold (`None` when the
    /// run diverged): the steady-state error the controller leaves.
    pub final_error: Option<f64>,
    /// Per joint |e_i| at the end of the run.
    pub final_error_per_joint: Option<Vec<f64>>,
    /// Whether the run stopped early (a non-finite state or command, a
    /// failed generated function, or |e| above the divergence bound).
    pub diverged: bool,
    /// When it stopped (s).
    pub diverged_at: Option<f64>,
    /// Why it stopped.
    pub divergence: Option<String>,
    /// How many error samples the metrics cover.
    pub samples: usize,
    /// The fraction of control periods in which any |u_i| is at its
    /// voltage limit.
    pub saturated_fraction: f64,
    /// RMS over the run of u with the scenario's sensors minus u of the same
    /// run with their quantisation and noise removed (delay and lost periods
    /// kept), the largest over the joints (V); `None` where the scenario
    /// neither quantises nor adds noise.
    pub u_noise_rms: Option<f64>,
    /// The same RMS per joint (V), joint order.
    pub u_noise_rms_per_joint: Option<Vec<f64>>,
}

/// Signals of one run at the control instants (for plots).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// t_k (s).
    pub t: Vec<f64>,
    /// r(t_k) per joint.
    pub r: Vec<Vec<f64>>,
    /// q(t_k) per joint.
    pub q: Vec<Vec<f64>>,
    /// u(k) per joint (the last entry repeats the last command).
    pub u: Vec<Vec<f64>>,
    /// The plant's state x(t_k) = (q, q', p, p', m), stacked by kind.
    pub x: Vec<Vec<f64>>,
}

/// One controller's run.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerRun {
    /// Which controller.
    pub kind: ControllerKind,
    /// Its metrics.
    pub metrics: Metrics,
    /// Its signals, when asked for.
    pub trace: Option<Trace>,
    /// u(k) per control period, until divergence.
    pub commands: Vec<Vec<f64>>,
    /// What the controller read: `"sensors"` (the sampled controllers),
    /// `"estimator"` (exact linearization on the state estimator fed the
    /// sensors) or `"exact_state"`.
    pub measurement: &'static str,
}

/// How the plant was integrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Integration {
    /// The controllers' sample time Ts (s).
    pub sample_time: f64,
    /// RK4 steps per period the scenario (or the caller) asked for.
    pub requested_substeps: usize,
    /// RK4 steps per period used (raised to keep `step * rate_bound <= 0.2`).
    pub substeps: usize,
    /// The RK4 step (s).
    pub step: f64,
    /// Upper bound of the plant's fastest rate along the reference (1/s),
    /// see [`closed_loop::stiffness_bound`].
    pub rate_bound: f64,
}

/// The result of one scenario on one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The robot's name.
    pub robot: String,
    /// The scenario's name (its file stem).
    pub scenario: String,
    /// Joint names.
    pub joints: Vec<String>,
    /// Which joints are prismatic (errors in m).
    pub prismatic: Vec<bool>,
    /// How the plant was integrated.
    pub integration: Integration,
    /// One run per generated controller, in [`ControllerKind::ALL`] order.
    pub runs: Vec<ControllerRun>,
}

impl Report {
    /// The run of one controller, if the robot generates it.
    pub fn run(&self, kind: ControllerKind) -> Option<&ControllerRun> {
        self.runs.iter().find(|r| r.kind == kind)
    }

    /// The metrics of one controller, if the robot generates it.
    pub fn metrics(&self, kind: ControllerKind) -> Option<&Metrics> {
        self.run(kind).map(|r| &r.metrics)
    }

    /// `{"robot", "scenario", "controllers": {KEY: METRICS}, "integration"}`.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::json;
        let mut controllers = serde_json::Map::new();
        for run in &self.runs {
            let m = &run.metrics;
            controllers.insert(
                run.kind.key().to_string(),
                json!({
                    "rms_error": m.rms_error,
                    "max_error": m.max_error,
                    "rms_error_per_joint": m.rms_error_per_joint,
                    "max_error_per_joint": m.max_error_per_joint,
                    "peak_u": m.peak_u,
                    "final_error": m.final_error,
                    "final_error_per_joint": m.final_error_per_joint,
                    "diverged": m.diverged,
                    "diverged_at": m.diverged_at,
                    "divergence": m.divergence,
                    "saturated_fraction": m.saturated_fraction,
                    "u_noise_rms": m.u_noise_rms,
                    "u_noise_rms_per_joint": m.u_noise_rms_per_joint,
                    "measurement": run.measurement,
                }),
            );
        }
        let i = &self.integration;
        json!({
            "robot": self.robot,
            "scenario": self.scenario,
            "joints": self.joints,
            "controllers": controllers,
            "integration": {
                "method": "rk4",
                "sample_time": i.sample_time,
                "substeps": i.substeps,
                "requested_substeps": i.requested_substeps,
                "step": i.step,
                "rate_bound": i.rate_bound,
            },
        })
    }
}

/// The largest per-joint RMS of `a - b` over the periods both cover.
fn command_noise_rms(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<f64> {
    let periods = a.len().min(b.len());
    let joints = a.first().map_or(0, Vec::len);
    (0..joints)
        .map(|i| {
            let sum: f64 = a
                .iter()
                .zip(b)
                .map(|(x, y)| (x[i] - y[i]) * (x[i] - y[i]))
                .sum();
            (sum / periods.max(1) as f64).sqrt()
        })
        .collect()
}

/// Options of [`simulate`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Options {
    /// RK4 steps per control period instead of the scenario's (the stiffness
    /// rule may still raise it).
    pub substeps: Option<usize>,
    /// Keep the signals for plotting.
    pub trace: bool,
    /// Run the robot's f32 controllers (`crate::single`) instead of the
    /// f64 ones (the plant stays f64).
    pub single: bool,
}

struct Visit<'a> {
    scenario: &'a Scenario,
    origin: &'a str,
    name: &'a str,
    options: Options,
}

impl RobotVisitor for Visit<'_> {
    type Output = Result<Report, SimError>;

    fn visit<const N: usize, R: RobotModel<N>>(self) -> Self::Output {
        let timing = Timing {
            sample_time: R::SAMPLE_TIME,
            delay: R::DELAY,
        };
        let fitted = self.scenario.fit::<N>(
            self.origin,
            R::NAME,
            &R::JOINTS,
            &R::nominal_params(),
            timing,
        )?;
        let setup = |message: String| SimError::Setup {
            path: self.origin.to_string(),
            message,
        };
        let integration = closed_loop::integration::<N, R>(&fitted, self.options.substeps)
            .map_err(|e| setup(std::format!("the plant fails along the reference: {e}")))?;
        let x0 = closed_loop::initial_state::<N, R>(&fitted).map_err(setup)?;
        let single = if self.options.single {
            Some(single::parts::<N>(R::NAME).ok_or_else(|| {
                setup(std::format!(
                    "no f32 module of `{}` in crate::single",
                    R::NAME
                ))
            })?)
        } else {
            None
        };
        let mut runs: Vec<ControllerRun> = ControllerKind::ALL
            .iter()
            .filter_map(|&kind| {
                closed_loop::run_controller::<N, R>(
                    &fitted,
                    &x0,
                    &integration,
                    kind,
                    self.options.trace,
                    single.as_ref(),
                )
            })
            .collect();
        let noisy = fitted.noise > 0.0
            || fitted.link_resolution.iter().any(|&r| r > 0.0)
            || fitted.motor_resolution.iter().any(|&r| r > 0.0);
        if noisy {
            // the same runs with ideal sensors, delay and lost periods kept
            let mut ideal = fitted.clone();
            ideal.noise = 0.0;
            ideal.link_resolution = [0.0; N];
            ideal.motor_resolution = [0.0; N];
            for run in &mut runs {
                let clean = closed_loop::run_controller::<N, R>(
                    &ideal,
                    &x0,
                    &integration,
                    run.kind,
                    false,
                    single.as_ref(),
                );
                let per_joint = clean.map(|c| command_noise_rms(&run.commands, &c.commands));
                run.metrics.u_noise_rms = per_joint
                    .as_ref()
                    .map(|v| v.iter().copied().fold(0.0, f64::max));
                run.metrics.u_noise_rms_per_joint = per_joint;
            }
        }
        Ok(Report {
            robot: R::NAME.to_string(),
            scenario: self.name.to_string(),
            joints: R::JOINTS.iter().map(|j| j.to_string()).collect(),
            prismatic: R::PRISMATIC.to_vec(),
            integration,
            runs,
        })
    }
}

/// Run a parsed scenario on the generated robot `robot`; `origin` names the
/// scenario in errors and `name` in the report.
pub fn simulate(
    robot: &str,
    scenario: &Scenario,
    origin: &str,
    name: &str,
    options: Options,
) -> Result<Report, SimError> {
    robots::dispatch(
        robot,
        Visit {
            scenario,
            origin,
            name,
            options,
        },
    )
    .ok_or_else(|| SimError::UnknownRobot(robot.to_string()))?
}

/// Load the scenario file at `path` and run it on `robot`.
pub fn simulate_file(robot: &str, path: &Path, options: Options) -> Result<Report, SimError> {
    if !robots::ROBOTS.contains(&robot) {
        return Err(SimError::UnknownRobot(robot.to_string()));
    }
    let scenario = Scenario::load(path)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    simulate(
        robot,
        &scenario,
        &path.display().to_string(),
        &name,
        options,
    )
}
