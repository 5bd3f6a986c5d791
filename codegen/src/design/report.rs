//! What the design stage hands on: the JSON report of `jointgen design
//! --json` (DESIGN.md §5, keys exactly as specified), the CHECK rows and
//! their readable table, and the plain-array constants the emitter uses.
//!
//! Matrices serialize as lists of rows; an entry a fatal check left
//! uncomputable is `null`. Nothing here computes anything.

use std::fmt::Write as _;
use std::path::PathBuf;

use serde::Serialize;

use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::error::Error;

/// A matrix as a list of rows.
pub type Rows = Vec<Vec<f64>>;

/// The whole design of a robot.
#[derive(Clone, Debug, Serialize)]
pub struct Design {
    /// Per axis, in joint order.
    pub axes: Vec<AxisReport>,
    /// Gains of the exact-linearization controller (8).
    pub exact_linearization: ExactLinearizationReport,
    /// The coupled check of the independent controllers.
    pub coupled: CoupledReport,
    /// Every check, each labelled with its equation number.
    pub checks: Vec<Check>,
    /// The description file (for messages).
    #[serde(skip)]
    pub description: PathBuf,
    /// Warnings for stderr (e.g. an unstable coupled loop under
    /// `coupled_check = "warn"`); never part of the JSON.
    #[serde(skip)]
    pub warnings: Vec<Diagnostic>,
    /// Plain-array constants per axis for the emitter (`None` where a
    /// fatal check left the axis incomplete).
    #[serde(skip)]
    pub gains: Vec<Option<AxisGains>>,
}

/// Which side a joint is measured on, as printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MeasuredSide {
    /// y = q.
    Link,
    /// y = p.
    Motor,
}

/// How K_x was designed, as printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Pole placement.
    Place,
    /// LQR.
    Lqr,
}

/// Where K_x was designed, in the JSON report.
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ControllerDomainReport {
    /// On (49).
    Continuous,
    /// On the zero-order-hold model.
    Discrete,
}

/// One axis of `design --json`.
#[derive(Clone, Debug, Serialize)]
#[allow(non_snake_case)]
pub struct AxisReport {
    /// Joint name.
    pub joint: String,
    /// M0.
    pub M0: f64,
    /// Sensor side.
    pub measured: MeasuredSide,
    /// A (5x5).
    pub A: Rows,
    /// B (5x1).
    pub B: Rows,
    /// N (5x1).
    pub N: Rows,
    /// C (1x5).
    pub C: Rows,
    /// "place" or "lqr".
    pub controller: ControllerKind,
    /// "continuous" or "discrete": where K_x and the regulator equations
    /// were solved (`controller_domain`).
    pub controller_domain: ControllerDomainReport,
    /// K_x (1x5).
    pub Kx: Option<Rows>,
    /// L_x (5x1).
    pub Lx: Option<Rows>,
    /// L_w (1x1).
    pub Lw: Option<Rows>,
    /// L_w2 of (55) (6x1).
    pub Lw2: Rows,
    /// K_w1 (1x1).
    pub Kw1: Option<Rows>,
    /// K_w2 (1x6).
    pub Kw2: Option<Rows>,
    /// X = [X1 | X2] (5x7).
    pub X: Option<Rows>,
    /// Sampled-time data.
    pub discrete: DiscreteReport,
    /// Continuous closed-loop eigenvalues of (41), `[re, im]`.
    pub eig41: Option<Vec<[f64; 2]>>,
    /// Eigenvalues of the sampled loop (plant ZOH + current estimator).
    pub eig41_discrete: Option<Vec<[f64; 2]>>,
    /// Present where (22) holds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reverse_linearization: Option<ReverseReport>,
}

/// `discrete` of an axis.
#[derive(Clone, Debug, Serialize)]
#[allow(non_snake_case)]
pub struct DiscreteReport {
    /// Sample time (s).
    pub Ts: f64,
    /// Phi (5x5).
    pub Phi: Rows,
    /// Gamma (5x1).
    pub Gamma: Rows,
    /// Phi_e (6x6).
    pub Phi_e: Rows,
    /// Gamma_e (6x1).
    pub Gamma_e: Rows,
    /// Current-estimator gain of the PI observer (6x1).
    pub Le: Option<Rows>,
    /// Phi_r = expm(W2 Ts) (6x6).
    pub Phi_r: Rows,
    /// Current-estimator gain of the reference observer (6x1).
    pub Lr: Rows,
}

/// `reverse_linearization` of an axis.
#[derive(Clone, Debug, Serialize)]
#[allow(non_snake_case)]
pub struct ReverseReport {
    /// Observer gain (6x1) on `([[A, B], [0, 0]], [C 0])`.
    pub L: Rows,
    /// K_x (1x5).
    pub Kx: Rows,
}

/// `exact_linearization`.
#[derive(Clone, Debug, Serialize)]
pub struct ExactLinearizationReport {
    /// `[k0, k1, k2, k3, k4]` per joint: `prod (s - p_i) = s^5 + k4 s^4 + ... + k0`.
    pub k: Vec<[f64; 5]>,
    /// The 5 poles per joint, `[re, im]`.
    pub poles: Vec<Vec<[f64; 2]>>,
    /// The state estimator per joint (docs/design.md, "State estimator").
    pub estimator: Vec<EstimatorReport>,
    /// `[design.exact_linearization] lookahead` in seconds: control (6) is
    /// evaluated at the flat state this long past the instant u acts
    /// (docs/design.md, "Lookahead").
    pub lookahead: f64,
    /// Per joint, the flow of the designed error dynamics `e^(5) = -k e`
    /// over `lookahead` (5 x 5): the module's `LOOKAHEAD_FLOW`. Not in
    /// the JSON.
    #[serde(skip)]
    pub lookahead_flow: Vec<[[f64; 5]; 5]>,
    /// The coupled check of (6)+(8) on the estimator's estimate (`check`
    /// and `design` compute it; absent from `generate`'s design and where
    /// an axis has no exact-linearization gains).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupled: Option<EstimatedLoopReport>,
}

/// `exact_linearization.coupled`: the loop of exact linearization on the
/// state estimator, closed on the linearised arm at every workspace sample
/// (docs/design.md, "Exact linearization in the coupled check").
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EstimatedLoopReport {
    /// Largest |z| over the samples.
    pub spectral_radius: f64,
    /// Joint positions where it occurs.
    pub worst_sample: Vec<f64>,
    /// The slowest mode's decay rate -ln(radius) / Ts (rad/s; negative:
    /// it grows).
    pub slowest_decay: f64,
    /// RK4 steps per period assumed for the estimator's prediction and
    /// `sim::predict`.
    pub estimator_steps: usize,
    /// RMS of each joint's command (V) from the declared sensors' noise
    /// through the estimator, at the worst sample (absent where the loop is
    /// unstable or nothing is measured with noise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u_noise_rms: Option<Vec<f64>>,
    /// The same loop on every corner of `[design.exact_linearization]
    /// robust` (the law and estimator designed for the nominal plant).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub robust: Vec<RobustRadius>,
}

/// `exact_linearization.estimator[i]`: one joint's estimator gain.
#[derive(Clone, Debug, Serialize)]
pub struct EstimatorReport {
    /// L, 5 rows (q, q', p, p', m) of 4 columns (link, motor, torque,
    /// motor_torque); zero columns for signals not measured.
    pub gain: Rows,
    /// The signals measured, by name.
    pub signals: Vec<&'static str>,
    /// Spectral radius of the estimation error's dynamics (NaN: no gain).
    pub radius: f64,
}

/// The names of the estimator's signals, in column order.
pub const ESTIMATOR_SIGNALS: [&str; 4] = ["link", "motor", "torque", "motor_torque"];

impl From<&super::estimator::EstimatorGain> for EstimatorReport {
    fn from(g: &super::estimator::EstimatorGain) -> Self {
        EstimatorReport {
            gain: g.gain.iter().map(|r| r.to_vec()).collect(),
            signals: ESTIMATOR_SIGNALS
                .iter()
                .zip(g.used)
                .filter(|(_, u)| *u)
                .map(|(n, _)| *n)
                .collect(),
            radius: g.radius,
        }
    }
}

/// `coupled`.
#[derive(Clone, Debug, Serialize)]
pub struct CoupledReport {
    /// Largest |z| of the sampled loop over the workspace samples.
    pub spectral_radius: Option<f64>,
    /// Joint positions where it occurs.
    pub worst_sample: Option<Vec<f64>>,
    /// The computation delay (s) the loop was closed with: `[design] delay`.
    pub delay: f64,
    /// Per joint, the RMS of u (V) that the declared noise of the measured
    /// positions causes, at the worst sample; `None` without such sensors.
    pub u_noise_rms: Option<Vec<f64>>,
    /// With `[design.independent] robust`: the coupled check of the
    /// nominal controllers on every corner of the declared box (absent
    /// from the JSON without one).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub robust: Vec<RobustRadius>,
}

/// The coupled check on one changed plant of `robust`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RobustRadius {
    /// The change, e.g. `J x0.9, G x1.1`.
    pub plant: String,
    /// Largest |z| over the workspace samples (`None`: not computable).
    pub spectral_radius: Option<f64>,
    /// Joint positions where it occurs.
    pub worst_sample: Option<Vec<f64>>,
}

/// Which controller a check is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The PI-observer controller of Section 5.
    Independent,
    /// Reverse linearization (Section 4.1).
    ReverseLinearization,
    /// Exact linearization (Section 3).
    ExactLinearization,
}

impl Variant {
    fn label(self) -> &'static str {
        match self {
            Variant::Independent => "independent",
            Variant::ReverseLinearization => "reverse_linearization",
            Variant::ExactLinearization => "exact_linearization",
        }
    }
}

/// One CHECK row of DESIGN.md §5.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// Joint name, or `None` for robot-wide checks.
    pub axis: Option<String>,
    /// The controller it concerns, if one.
    pub variant: Option<Variant>,
    /// The equation number as in the paper, e.g. "(22)", or "coupled",
    /// "mass_matrix".
    pub condition: String,
    /// Whether the condition holds.
    pub holds: bool,
    /// True exactly when the condition failed and the failure stops the
    /// design (`design`/`generate` exit 1).
    pub fatal: bool,
    /// What was found and, on failure, what it means for the user.
    pub detail: String,
}

/// The delay compensation of one axis's controller (see
/// [`AxisDelay`](super::AxisDelay)) as plain arrays.
#[derive(Clone, Debug, PartialEq)]
pub struct DelayGains {
    /// Gamma_now: the prediction's column for u(k-1).
    pub gamma_now: [f64; 6],
    /// Gamma_held: the prediction's column for u(k-2).
    pub gamma_held: [f64; 6],
    /// Ke Phi_tau: the feedback row on the corrected estimate.
    pub kp: [f64; 6],
    /// Ke Gamma_tau: the feedback on u(k-1).
    pub ku: f64,
    /// Kw2 Phi_r_tau: the reference feedforward row.
    pub kw2p: [f64; 6],
}

/// Plain-array constants of one axis for the emitter.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisGains {
    /// Sample time.
    pub ts: f64,
    /// Measurement row C (e1 or e3).
    pub c: [f64; 5],
    /// K_x.
    pub kx: [f64; 5],
    /// K_w1.
    pub kw1: f64,
    /// K_w2.
    pub kw2: [f64; 6],
    /// X = [X1 | X2] (the steady state x = X w, e.g. for a start at rest).
    pub x: [[f64; 7]; 5],
    /// Phi_e of the extended plant [x, w1].
    pub phi_e: [[f64; 6]; 6],
    /// Gamma_e.
    pub gamma_e: [f64; 6],
    /// Current-estimator gain of the PI observer.
    pub le: [f64; 6],
    /// Phi_r = expm(W2 Ts).
    pub phi_r: [[f64; 6]; 6],
    /// Current-estimator gain of the reference observer.
    pub lr: [f64; 6],
    /// The reverse-linearization variant where (22) holds.
    pub reverse: Option<ReverseGains>,
    /// The delay compensation (`None` without a delay).
    pub delay: Option<DelayGains>,
}

/// Plain-array constants of the reverse-linearization variant. Control:
/// `u = -Kx x^ - w^ - Kw2 w2^` with `[x^, w^]` the current estimate of the
/// observer on `([[A, B], [0, 0]], [C 0])` and `w2^` the reference
/// observer's.
#[derive(Clone, Debug, PartialEq)]
pub struct ReverseGains {
    /// K_x.
    pub kx: [f64; 5],
    /// K_w2 (the same as the PI-observer controller's).
    pub kw2: [f64; 6],
    /// Continuous observer gain L.
    pub l: [f64; 6],
    /// Phi of `[[A, B], [0, 0]]`.
    pub phi_e: [[f64; 6]; 6],
    /// Gamma of it.
    pub gamma_e: [f64; 6],
    /// Current-estimator gain.
    pub le: [f64; 6],
    /// The delay compensation (`None` without a delay).
    pub delay: Option<DelayGains>,
}

impl Design {
    /// The JSON of `jointgen design --json`.
    pub fn to_json(&self) -> serde_json::Value {
        // Serializing plain structs of finite floats cannot fail; a failure
        // would be a bug, reported as JSON null rather than a panic.
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    /// `Error::Design` naming every failed fatal check, or `None`.
    pub fn fatal(&self) -> Option<Error> {
        let diags: Vec<Diagnostic> = self
            .checks
            .iter()
            .filter(|c| c.fatal)
            .map(|c| {
                let field = match (&c.axis, c.condition.as_str()) {
                    (Some(a), _) => format!("joint `{a}`"),
                    (None, "coupled") => "design.independent".to_string(),
                    (None, "robust") => "design.independent.robust".to_string(),
                    (None, _) => String::new(),
                };
                // "(26) axis ...", but "coupled check: the ..." (not "coupled the ...")
                let condition = match c.condition.as_str() {
                    "coupled" => "coupled check:",
                    "robust" => "coupled check on a changed plant:",
                    other => other,
                };
                Diagnostic::new(
                    self.description.clone(),
                    field,
                    format!("{condition} {}", c.detail),
                )
            })
            .collect();
        (!diags.is_empty()).then_some(Error::Design(Diagnostics(diags)))
    }

    /// Like [`Design::fatal`], as a `Result`.
    pub fn require_stable(&self) -> Result<(), Error> {
        match self.fatal() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Plain-array constants of axis `i`, if complete.
    pub fn axis_gains(&self, i: usize) -> Option<&AxisGains> {
        self.gains.get(i).and_then(Option::as_ref)
    }
}

/// The readable table for `jointgen check`: one row per check, labelled
/// with its equation number, then what was found or what a failure means.
pub fn render_checks(checks: &[Check]) -> String {
    let label = |c: &Check| c.axis.clone().unwrap_or_else(|| "-".to_string());
    let wc = checks
        .iter()
        .map(|c| c.condition.len())
        .max()
        .unwrap_or(0)
        .max(9);
    let wa = checks
        .iter()
        .map(|c| label(c).len())
        .max()
        .unwrap_or(0)
        .max(4);
    let wv = checks
        .iter()
        .map(|c| c.variant.map_or(1, |v| v.label().len()))
        .max()
        .unwrap_or(0)
        .max(7);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<wc$}  {:<wa$}  {:<wv$}  {:<6}  detail",
        "condition", "axis", "variant", "status"
    );
    for c in checks {
        let status = match (c.holds, c.fatal) {
            (true, _) => "ok",
            (false, true) => "FAILED",
            (false, false) => "no",
        };
        let _ = writeln!(
            out,
            "{:<wc$}  {:<wa$}  {:<wv$}  {:<6}  {}",
            c.condition,
            label(c),
            c.variant.map_or("-", Variant::label),
            status,
            c.detail
        );
    }
    out
}
