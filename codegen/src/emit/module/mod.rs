//! One Rust module per robot (DESIGN.md §6): the frame from a tera template
//! (`frame.rs.tera`), every item as quote tokens, the whole file through
//! `syn::parse_file` and `prettyplease::unparse`, then the header and the
//! phase comments added.
//!
//! The items come from [`functions`] (the graph functions, table-driven),
//! [`controller`] (the per-axis controller and its gain constants) and
//! [`items`] (the robot constants, the nominal parameters, the module docs).
//!
//! Deterministic to the byte: no hash-map order reaches the output,
//! temporaries are numbered in emission order and floats are written in
//! shortest round-trip form.

pub(super) mod controller;
mod format;
mod functions;
mod hold;
mod items;
mod reference;

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use super::code::float_literal;
use super::names::{comment_text, doc_literal};
use crate::dynamics::plant::Plant;
use crate::dynamics::{ExactLinearization, Feedforward};
use crate::error::{Error, Result};
use crate::robot::{Float, Robot};
use crate::sym::Id;
use crate::timings::{self, Phase};

/// The discrete per-axis controller of one joint, as emitted: the estimator
/// and control (56) (or the reverse-linearization variant) with every
/// constant folded in.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisConstants {
    /// Joint name.
    pub joint: String,
    /// y = p (motor side) instead of y = q.
    pub measured_motor: bool,
    /// M0 of the axis model.
    pub m0: f64,
    /// The (56) controller.
    pub independent: AxisLaw,
    /// The reverse-linearization variant, where (22) holds.
    pub reverse: Option<AxisLaw>,
    /// |u| bound (infinite when none is given).
    pub voltage_limit: f64,
    /// Drive constants K, J, D, T, G (for the reset equilibrium).
    pub drive: [f64; 5],
}

/// One discrete observer-based control law of an axis:
/// `xi- = Phi_e xi + Gamma_e u`, `xi = xi- + Le (y - Ce xi-)`,
/// `rho- = Phi_r rho`, `rho = rho- + Lr (r - rho-_0)`,
/// `u = -Kx xi[0..5] - Kw1 xi[5] - Kw2 rho`.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisLaw {
    /// K_x.
    pub kx: [f64; 5],
    /// K_w1.
    pub kw1: f64,
    /// K_w2.
    pub kw2: [f64; 6],
    /// ZOH model of the extended plant.
    pub phi_e: [[f64; 6]; 6],
    /// Its input column.
    pub gamma_e: [f64; 6],
    /// Current-estimator gain.
    pub le: [f64; 6],
    /// Reference model exp(W2 Ts).
    pub phi_r: [[f64; 6]; 6],
    /// Reference current-estimator gain.
    pub lr: [f64; 6],
    /// Steady state of the extended estimate [x, w] per unit static torque n
    /// at q = 0 (the reset scales it by the model's gravity torque and adds
    /// the measured position to the q and p entries).
    pub reset_per_torque: [f64; 6],
    /// The applied u per unit static torque at that steady state.
    pub reset_u_per_torque: f64,
    /// The delay compensation (`None` without a delay).
    pub delay: Option<crate::design::DelayGains>,
}

/// Everything the emitter needs beyond the description.
pub struct Prepared {
    /// The exact-linearization graph, with the tracking law and gravity added.
    pub elin: ExactLinearization,
    /// Reference variables of the tracking law: `[d][i]`.
    pub reference: [Vec<Id>; 6],
    /// v of (8).
    pub tracking_v: Vec<Id>,
    /// u of (6)+(8).
    pub tracking_u: Vec<Id>,
    /// x_ref and u_ff along the reference (the nominal inverse dynamics).
    pub feedforward: Feedforward,
    /// h(q, 0).
    pub gravity: Vec<Id>,
    /// The simulation plant.
    pub plant: Plant,
    /// Per-axis controllers.
    pub axes: Vec<AxisConstants>,
    /// k0..k4 of (8) per joint.
    pub elin_gains: Vec<[f64; 5]>,
    /// Exact linearization's lookahead (s).
    pub lookahead: f64,
    /// Per joint, the error dynamics' flow over `lookahead`.
    pub lookahead_flow: Vec<[[f64; 5]; 5]>,
    /// The poles they come from, per joint, [re, im].
    pub elin_poles: Vec<Vec<[f64; 2]>>,
    /// The state estimator's gain per joint: 5 rows (q, q', p, p', m) of
    /// 4 columns (link, motor, torque, motor torque).
    pub estimator_gains: Vec<Vec<Vec<f64>>>,
}

/// Text of the generated module.
#[derive(Debug, Clone)]
pub struct Module {
    /// The robot's name.
    pub name: String,
    /// The file contents.
    pub source: String,
    /// Op counts (CasADi's way).
    pub ops: Ops,
    /// Its floating-point type.
    pub float: Float,
    /// For an f32 module: each graph function's measured f32 error and
    /// whether the module offers it (empty for f64).
    pub f32_measurements: Vec<F32Measurement>,
}

/// How one function fares in single precision (see
/// [`crate::emit::precision`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct F32Measurement {
    /// The function.
    pub function: String,
    /// Worst normwise relative difference from f64 over the pool; `None`
    /// for a function not measured (the simulation plant, host-only).
    pub error: Option<f64>,
    /// Whether the f32 module offers it.
    pub offered: bool,
}

/// Op counts of the emitted functions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Ops {
    /// Control (6).
    pub control: usize,
    /// (6) + (8).
    pub control_full: usize,
    /// a6 alone.
    pub a6: usize,
    /// a6 and Bd.
    pub a6_bd: usize,
    /// M and h.
    pub dynamics: usize,
    /// M alone.
    pub mass_matrix: usize,
    /// h alone.
    pub bias: usize,
    /// One step of the independent controller (all axes).
    pub independent_step: usize,
    /// The feedforward x_ref, u_ff along a reference.
    pub feedforward: usize,
}

const FRAME: &str = include_str!("frame.rs.tera");

fn doc(text: &str) -> TokenStream {
    let lit = doc_literal(text);
    quote!(#[doc = #lit])
}

fn docs(lines: &[String]) -> TokenStream {
    lines.iter().map(|l| doc(l)).collect()
}

/// CamelCase type name from a validated robot name.
pub fn type_name(name: &str) -> String {
    let mut out = String::new();
    let mut up = true;
    for ch in super::names::snake(name).chars() {
        if ch == '_' {
            up = true;
        } else if up {
            out.push(ch.to_ascii_uppercase());
            up = false;
        } else {
            out.push(ch);
        }
    }
    if out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, 'R');
    }
    out
}

pub(super) fn lit_array(xs: &[f64]) -> Result<TokenStream> {
    let l = xs
        .iter()
        .map(|&x| float_literal(x))
        .collect::<Result<Vec<_>>>()?;
    Ok(quote!([#(#l),*]))
}

/// Rows of floats as a nested array literal `[[..], ..]`.
pub(super) fn lit_matrix<R: AsRef<[f64]>>(rows: &[R]) -> Result<TokenStream> {
    let rows = rows
        .iter()
        .map(|r| lit_array(r.as_ref()))
        .collect::<Result<Vec<_>>>()?;
    Ok(quote!([#(#rows),*]))
}

/// The whole module.
/// `header_path` is the description as line 1 names it; `regenerate` is the
/// command line 2 gives for regenerating the file; `float` its scalar (an
/// f32 module offers the functions fit for it, see
/// [`crate::emit::precision`]).
pub fn module(
    robot: &Robot,
    prep: &Prepared,
    header_path: &str,
    regenerate: &str,
    float: Float,
) -> Result<Module> {
    let _emission = timings::span(Phase::Emission);
    let mut ops = Ops::default();
    let mut f32_measurements = Vec::new();
    let functions = functions::exact_linearization_functions(
        robot,
        prep,
        &mut ops,
        (float == Float::F32).then_some(&mut f32_measurements),
    )?;
    let mut labels: Vec<String> = prep
        .elin
        .graph
        .labels()
        .iter()
        .map(|(_, t)| t.clone())
        .collect();
    let plant_fn = match float {
        Float::F64 => functions::plant_function(robot, &prep.plant, &mut labels)?,
        Float::F32 => {
            f32_measurements.push(F32Measurement {
                function: "plant".into(),
                error: None,
                offered: false,
            });
            TokenStream::new()
        }
    };
    let nominal = items::nominal_params(robot)?;
    // the reference mode needs `feedforward` and (for y_ref across a delay)
    // `dynamics`
    let offered = |f: &str| {
        f32_measurements
            .iter()
            .any(|m| m.function == f && m.offered)
    };
    let feedforward = float == Float::F64 || (offered("feedforward") && offered("dynamics"));
    let (controller, step_ops) =
        controller::controller_items(robot, prep, &mut labels, feedforward)?;
    ops.independent_step = step_ops;
    let consts = items::constants(robot, prep)?;
    let marker_doc = items::module_docs(robot, prep, &ops, &f32_measurements);
    let ops_items = {
        let [c, cf, a, d] =
            [ops.control, ops.control_full, ops.a6, ops.dynamics].map(Literal::usize_unsuffixed);
        quote!(Ops { control: #c, control_full: #cf, a6: #a, dynamics: #d })
    };
    let scalar = |t: TokenStream| -> Result<String> {
        Ok(match float {
            Float::F64 => t.to_string(),
            Float::F32 => super::precision::to_f32(t)?.to_string(),
        })
    };
    let mut ctx = tera::Context::new();
    ctx.insert("f64", &(float == Float::F64));
    ctx.insert("feedforward", &feedforward);
    ctx.insert("scalar", float.as_str());
    ctx.insert("marker_doc", &marker_doc.to_string());
    ctx.insert("type_name", &type_name(&robot.name));
    ctx.insert("consts", &scalar(consts)?);
    // the graph functions and the plant, most of the text, are printed
    // apart (format.rs); the frame holds a marker where each goes
    let mut pieces = Vec::with_capacity(functions.len() + 1);
    for f in functions {
        pieces.push(scalar(f)?);
    }
    let fn_markers: Vec<String> = (0..pieces.len()).map(format::marker).collect();
    let plant = scalar(plant_fn)?;
    // an f32 module has no plant
    let plant_marker = if plant.trim().is_empty() {
        String::new()
    } else {
        pieces.push(plant);
        format::marker(pieces.len() - 1)
    };
    ctx.insert("functions", &fn_markers.join("\n"));
    ctx.insert("plant", &plant_marker);
    ctx.insert("nominal", &scalar(nominal)?);
    ctx.insert("controller", &scalar(controller)?);
    ctx.insert("ops", &ops_items.to_string());
    let text = tera::Tera::one_off(FRAME, &ctx, false)
        .map_err(|e| Error::Internal(format!("module frame: {e}")))?;
    let formatting = timings::span(Phase::Formatting);
    let pretty = format::format_pieces(&text, &pieces)?;
    drop(formatting);
    let body = items::restore_comments(&pretty, &labels);
    let header = format!(
        "// @generated by jointgen from {} — do not edit\n// Regenerate: {}\n",
        comment_text(header_path),
        comment_text(regenerate)
    );
    Ok(Module {
        name: robot.name.clone(),
        source: header + &body,
        ops,
        float,
        f32_measurements,
    })
}
