//! The pure core: `robot -> dynamics -> design -> emit`, no IO. The CLI and
//! the build.rs [`Builder`](crate::Builder) are thin front-ends over these
//! functions: [`analyse`] (what `check` and `design` report), [`generate`]
//! (one module), [`generate_tree`] (the index and the modules of a tree),
//! [`evaluate`] (what `eval` prints) and [`op_counts`].

mod eval;

pub use eval::{EvalState, evaluate, parse_states};

use std::collections::BTreeMap;

use crate::design::axis::AxisModel;
use crate::design::dense::{Lu, Mat};
use crate::design::{self, Design};
use crate::diagnostic::Diagnostic;
use crate::dynamics::elin::coulomb_model;
use crate::dynamics::jets::CoulombModel;
use crate::dynamics::plant::Plant;
use crate::dynamics::tree::CanonicalTree;
use crate::dynamics::workspace;
use crate::dynamics::{ExactLinearization, WorkspaceFacts};
use crate::emit::{self, AxisConstants, AxisLaw, CModule, Float, Module, Prepared};
use crate::error::{Error, Result};
use crate::robot::{Measured, Robot};
use crate::sym::Id;
use crate::timings::{self, Phase};

/// What `check` and `design` report: the workspace facts and the design.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// M(q), dh/dq, dh/dq' at the workspace samples.
    pub facts: WorkspaceFacts,
    /// The linear design with every check.
    pub design: Design,
}

/// Workspace facts (an error where M(q) is not positive definite) and the
/// design of every axis. Failed checks are rows of `design.checks`; only
/// input errors are `Err`.
pub fn analyse(robot: &Robot) -> Result<Analysis> {
    analyse_with(robot, design::Advice::Computed)
}

/// [`analyse`] with the choice of the coupled check's [`design::Advice`].
fn analyse_with(robot: &Robot, advice: design::Advice) -> Result<Analysis> {
    let facts = workspace::facts(robot)?;
    let design = design::design_with(robot, &facts, advice)?;
    Ok(Analysis { facts, design })
}

/// Options of [`generate`].
#[derive(Debug, Clone, Default)]
#[non_exhaustive]
pub struct GenerateOptions {
    /// The description's path as line 1 of the module shows it (relative to
    /// the crate or workspace root); default: the path as given.
    pub header_path: Option<String>,
    /// How the file is regenerated, for line 2 of the module; default:
    /// `jointgen generate <description>`.
    pub regenerate: Option<String>,
    /// The scalar of the module; default: the description's `[emit]
    /// float`.
    pub float: Option<Float>,
}

impl GenerateOptions {
    /// The defaults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Set the description path line 1 shows.
    pub fn header_path(mut self, path: impl Into<String>) -> Self {
        self.header_path = Some(path.into());
        self
    }

    /// Set the regeneration command line 2 shows.
    pub fn regenerate(mut self, command: impl Into<String>) -> Self {
        self.regenerate = Some(command.into());
        self
    }

    /// Emit in `float` precision whatever the description says.
    pub fn float(mut self, float: Float) -> Self {
        self.float = Some(float);
        self
    }
}

/// A generated module and what was learnt on the way.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The module source and its op counts.
    pub module: Module,
    /// The design it embeds.
    pub design: Design,
    /// What the emitter warns about (an f32 module's left-out functions).
    pub warnings: Vec<Diagnostic>,
}

/// The discrete per-axis laws in the emitter's form.
fn axis_constants(robot: &Robot, design: &Design) -> Result<Vec<AxisConstants>> {
    robot
        .joints
        .iter()
        .enumerate()
        .map(|(i, joint)| {
            let g = design
                .gains
                .get(i)
                .and_then(Option::as_ref)
                .ok_or_else(|| {
                    Error::Internal(format!(
                        "no gains for axis `{}` after a passing design",
                        joint.name
                    ))
                })?;
            let m0 = design
                .axes
                .get(i)
                .map(|a| a.M0)
                .ok_or_else(|| Error::Internal(format!("no M0 for axis `{}`", joint.name)))?;
            let d = joint.drive;
            let model = AxisModel::from_drive(m0, &d);
            // Static equilibrium per unit torque n at q = 0 (control (56)):
            // p = n / K, m = n, w1 = n, u = n / G.
            let independent = AxisLaw {
                kx: g.kx,
                kw1: g.kw1,
                kw2: g.kw2,
                phi_e: g.phi_e,
                gamma_e: g.gamma_e,
                le: g.le,
                phi_r: g.phi_r,
                lr: g.lr,
                reset_per_torque: [0.0, 0.0, 1.0 / d.stiffness, 0.0, 1.0, 1.0],
                reset_u_per_torque: 1.0 / d.gain,
                delay: g.delay.clone(),
            };
            let reverse = match &g.reverse {
                None => None,
                Some(r) => Some(AxisLaw {
                    kx: r.kx,
                    kw1: 1.0,
                    kw2: r.kw2,
                    phi_e: r.phi_e,
                    gamma_e: r.gamma_e,
                    le: r.le,
                    phi_r: g.phi_r,
                    lr: g.lr,
                    reset_per_torque: reverse_equilibrium(&model, &joint.name)?,
                    reset_u_per_torque: 1.0 / d.gain,
                    delay: r.delay.clone(),
                }),
            };
            Ok(AxisConstants {
                joint: joint.name.clone(),
                measured_motor: d.measured == Measured::Motor,
                m0,
                independent,
                reverse,
                voltage_limit: d.voltage_limit.unwrap_or(f64::INFINITY),
                drive: [
                    d.stiffness,
                    d.motor_inertia,
                    d.motor_damping,
                    d.time_constant,
                    d.gain,
                ],
            })
        })
        .collect()
}

/// The reverse-linearization estimate at rest per unit static torque n:
/// the observer on `([[A, B], [0, 0]], [C 0])` converges to x-bar = x - S m
/// and w^ = T r-bar, where for constant n eqs (20), (21) read
/// `A (S m) - B (T r-bar) = -N n`, `C (S m) = 0`; x at rest is
/// [0, 0, n / K, 0, n] (q = 0).
fn reverse_equilibrium(model: &AxisModel, joint: &str) -> Result<[f64; 6]> {
    let (a, b, n, c) = (model.a(), model.b(), model.n(), model.c());
    let lhs = Mat::blocks(&[&[Some(&a), Some(&b.scale(-1.0))], &[Some(&c), None]]);
    let rhs = Mat::blocks(&[&[Some(&n.scale(-1.0))], &[Some(&Mat::zeros(1, 1))]]);
    let lu = Lu::new(&lhs);
    if lu.is_singular() {
        return Err(Error::Internal(format!(
            "axis `{joint}`: no steady state of the reverse-linearization estimate"
        )));
    }
    let sol = lu.solve(&rhs);
    let x_rest = [0.0, 0.0, 1.0 / model.params.k, 0.0, 1.0];
    let mut out = [0.0; 6];
    for (k, o) in out.iter_mut().enumerate().take(5) {
        *o = x_rest[k] - sol[(k, 0)];
    }
    out[5] = sol[(5, 0)];
    // entries at rounding level of the solve (1e-16 of the largest) are
    // exact zeros of the equilibrium: print them as 0
    let scale = out.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for x in &mut out {
        if x.abs() <= 1e-12 * scale {
            *x = 0.0;
        }
    }
    Ok(out)
}

/// The design and everything the emitters need, for a robot whose design
/// passes.
fn prepare(robot: &Robot) -> Result<(Prepared, Design)> {
    // the exact-linearization model first: `coulomb = "refuse"` stops here
    let mut elin = ExactLinearization::new(robot)?;
    // a module is written for a warn-mode failure: no advice computed
    let Analysis { design, .. } = analyse_with(robot, design::Advice::WhereFatal)?;
    if let Some(e) = design.fatal() {
        return Err(e);
    }
    let jets = timings::span(Phase::Jets);
    let reference = elin.reference_inputs();
    let (tracking_v, tracking_u) = elin.tracking(&design.exact_linearization.k, &reference);
    let feedforward = elin.feedforward(robot, &reference)?;
    let gravity = elin.gravity();
    drop(jets);
    let plant = {
        let _graph = timings::span(Phase::Graph);
        Plant::new(robot)
    };
    let axes = axis_constants(robot, &design)?;
    let prepared = Prepared {
        elin,
        reference,
        tracking_v,
        tracking_u,
        feedforward,
        gravity,
        plant,
        axes,
        elin_gains: design.exact_linearization.k.clone(),
        lookahead: design.exact_linearization.lookahead,
        lookahead_flow: design.exact_linearization.lookahead_flow.clone(),
        elin_poles: design.exact_linearization.poles.clone(),
        estimator_gains: design
            .exact_linearization
            .estimator
            .iter()
            .map(|e| e.gain.clone())
            .collect(),
    };
    Ok((prepared, design))
}

/// Line 1's description path and line 2's regeneration command.
fn header_lines(
    robot: &Robot,
    options: &GenerateOptions,
    default_command: &str,
) -> (String, String) {
    let header = options
        .header_path
        .clone()
        .unwrap_or_else(|| robot.description.display().to_string());
    let regenerate = options
        .regenerate
        .clone()
        .unwrap_or_else(|| format!("{default_command} {header}"));
    (header, regenerate)
}

/// Generate the module of one robot.
pub fn generate(robot: &Robot, options: &GenerateOptions) -> Result<Generated> {
    let (prepared, design) = prepare(robot)?;
    let (header, regenerate) = header_lines(robot, options, "jointgen generate");
    let float = options.float.unwrap_or(robot.emit.float);
    let module = emit::module(robot, &prepared, &header, &regenerate, float)?;
    let warnings = module
        .f32_measurements
        .iter()
        .filter(|m| !m.offered)
        .filter_map(|m| {
            let e = m.error?;
            Some(Diagnostic::new(
                &robot.description,
                "emit.float",
                format!(
                    "`{}` is left out of the f32 module: its f32 result differs from f64 by \
                     {e:.1e} (relative per output, worst of two groups of {} states, the \
                     anchor's and along smooth moves; at most {:e} is offered)",
                    m.function,
                    emit::precision::F32_POOL,
                    emit::precision::F32_FIT_TOLERANCE
                ),
            ))
        })
        .collect();
    Ok(Generated {
        module,
        design,
        warnings,
    })
}

/// A generated C module (header and source) and the design it embeds.
#[derive(Debug, Clone)]
pub struct GeneratedC {
    /// `NAME.h` and `NAME.c`.
    pub module: CModule,
    /// The design it embeds.
    pub design: Design,
}

/// Generate the C99 module of one robot in `float` precision (the C
/// backend, docs/c-backend.md).
pub fn generate_c(robot: &Robot, options: &GenerateOptions, float: Float) -> Result<GeneratedC> {
    let (prepared, design) = prepare(robot)?;
    let (header, regenerate) = header_lines(robot, options, "jointgen generate --lang c");
    let module = emit::c_module(robot, &prepared, &header, &regenerate, float)?;
    Ok(GeneratedC { module, design })
}

/// The generated tree of DESIGN.md §6 for a set of robots: `mod.rs` (the
/// index with the name -> module dispatch) and one `NAME.rs` per robot,
/// keyed by file name; `regenerate` is the command line 2 of the index
/// gives.
pub fn generate_tree(modules: &[Module], regenerate: &str) -> Result<BTreeMap<String, String>> {
    let mut files = BTreeMap::new();
    for m in modules {
        files.insert(format!("{}.rs", m.name), m.source.clone());
    }
    files.insert("mod.rs".into(), emit::index(modules, regenerate)?);
    Ok(files)
}

/// Operation counts (CasADi's way) of what `jointgen check` reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OpCounts {
    /// M(q).
    pub mass_matrix: usize,
    /// h(q, q').
    pub bias: usize,
    /// Control (6).
    pub control: usize,
}

/// Op counts of M, h and control (6), with Coulomb friction left out of the
/// count where the description refuses it (`check` is unaffected by that
/// choice).
pub fn op_counts(robot: &Robot) -> OpCounts {
    let coulomb = coulomb_model(robot).unwrap_or(CoulombModel::Omit);
    let el = ExactLinearization::from_tree(robot, &CanonicalTree::new(robot), coulomb);
    let g = &el.graph;
    let m: Vec<Id> = el.mass_matrix.iter().flatten().copied().collect();
    OpCounts {
        mass_matrix: g.count_ops(&m).total(),
        bias: g.count_ops(&el.bias).total(),
        control: g.count_ops(&el.u).total(),
    }
}

/// The axis resonances `sqrt(K (1/M0 + 1/J))` (rad/s) for the link
/// inertias `m0`, joint order.
pub fn resonances(robot: &Robot, m0: &[f64]) -> Vec<f64> {
    robot
        .joints
        .iter()
        .zip(m0)
        .map(|(j, &m)| (j.drive.stiffness * (1.0 / m + 1.0 / j.drive.motor_inertia)).sqrt())
        .collect()
}
