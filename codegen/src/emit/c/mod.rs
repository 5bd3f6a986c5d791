//! The C99 backend: one header and one source per robot from the same
//! graphs, the same straight-line programs ([`crate::emit::code::program`])
//! and the same guards as the Rust module. The frame of both files is a
//! tera template (`header.h.tera`, `source.c.tera`); every function body
//! is written from a [`Program`](crate::emit::code::Program) by `body.rs`;
//! names and comments enter only through `names.rs`.
//!
//! The contract (docs/c-backend.md): `NAME_N`, the return codes, x stacked
//! as (q, q', p, p', m), outputs written only on success, no allocation,
//! no state outside the caller's `NAME_controller`, only `<math.h>`,
//! `<stdint.h>` and `<stddef.h>`.

mod body;
mod controller;
pub mod names;

use std::collections::HashMap;
use std::fmt::Write;

use serde::Serialize;

use self::body::{c_body, c_literal};
use self::names::{c_comment, c_ident, c_string};
use super::code::{Guard, program};
use super::module::Prepared;
use super::precision;
use crate::dynamics::plant::JOINT_PARAMS;
use crate::error::{Error, Result};
use crate::robot::{JointKind, Robot};
use crate::sym::{Graph, Id};

pub use crate::robot::Float;

impl Float {
    /// `double` or `float`.
    pub fn c_type(self) -> &'static str {
        match self {
            Float::F64 => "double",
            Float::F32 => "float",
        }
    }

    /// The `<math.h>` function `name` of the type (`sin` / `sinf`).
    pub fn call(self, name: &str) -> String {
        match self {
            Float::F64 => name.to_owned(),
            Float::F32 => format!("{name}f"),
        }
    }
}

/// The two files of a robot's C module.
#[derive(Debug, Clone)]
pub struct CModule {
    /// The robot's name (files `NAME.h`, `NAME.c`).
    pub name: String,
    /// The C identifier prefix of every function and type (`NAME_`).
    pub prefix: String,
    /// `NAME.h`.
    pub header: String,
    /// `NAME.c`.
    pub source: String,
}

const HEADER: &str = include_str!("header.h.tera");
const SOURCE: &str = include_str!("source.c.tera");

/// One function of the header and the source.
#[derive(Debug, Clone, Serialize)]
struct CFunction {
    /// Doc comment lines (already comment-safe).
    docs: Vec<String>,
    /// `int NAME_control(const double x[..], ...)`.
    signature: String,
    /// The body between the braces.
    body: String,
}

/// What a graph function reads and writes.
struct GraphSpec<'a> {
    name: &'static str,
    docs: Vec<String>,
    /// C parameters: (declaration, name).
    params: Vec<(String, String)>,
    /// Arrays checked for finiteness on entry: (expression, length).
    checked: Vec<(String, String)>,
    /// Graph variable name -> C expression.
    bindings: HashMap<String, String>,
    outputs: Vec<Id>,
    /// Output arrays: (parameter, length); their lengths add up to the
    /// outputs, except the plant, whose state derivative copies x' entries.
    out_arrays: Vec<(String, usize)>,
    guards: &'a [Guard],
}

/// Context of one module: the robot's prefixes, n, the float type and the
/// table of phase labels.
struct Ctx {
    /// `planar2_`.
    prefix: String,
    /// `PLANAR2_`.
    upper: String,
    n: usize,
    float: Float,
    labels: Vec<String>,
    /// f32: the functions left out and why (docs of the header).
    left_out: Vec<String>,
    /// f32: the measurement pool of the exact-linearization graph.
    pool: Option<Vec<Vec<Vec<f64>>>>,
}

impl Ctx {
    fn ty(&self) -> &'static str {
        self.float.c_type()
    }

    fn code(&self, what: &str) -> String {
        format!("{}{what}", self.upper)
    }

    /// A graph function: the finite check of the inputs (read in place,
    /// `x[3]`), the straight-line program, the finite check of the outputs,
    /// then the copy into the output arrays. In f32, `None` for a function
    /// the measurement leaves out (`emit::precision`).
    fn graph_fn(&mut self, g: &Graph, spec: &GraphSpec<'_>) -> Result<Option<CFunction>> {
        let base = self.labels.len();
        let prog = program(g, &spec.outputs, spec.guards, base)?;
        if let Some(pool) = &self.pool {
            let parts: Vec<usize> = spec.out_arrays.iter().map(|(_, len)| *len).collect();
            let e = precision::pool_error(&prog, pool, &parts);
            if !precision::offered_in_f32(spec.name, e) {
                self.left_out.push(format!(
                    "{}{}: left out, its f32 result differs from f64 by {e:.1e}",
                    self.prefix, spec.name
                ));
                return Ok(None);
            }
        }
        self.labels
            .extend(g.labels().iter().map(|(_, t)| t.clone()));
        let bind = |v: u32| spec.bindings.get(g.var_name(v)).cloned();
        let singular = self.code("SINGULAR_MASS_MATRIX");
        let (stmts, outs) = c_body(&prog, &bind, &self.labels, &singular, self.float)?;
        let ty = self.ty();
        let mut b = String::new();
        let count = outs.len();
        let _ = writeln!(b, "    {ty} out[{}];", count.max(1));
        let _ = writeln!(b, "    size_t k;");
        for (_, name) in &spec.params {
            let _ = writeln!(b, "    (void){name};");
        }
        if !spec.checked.is_empty() {
            let cond: Vec<String> = spec
                .checked
                .iter()
                .map(|(a, len)| format!("all_finite({a}, {len})"))
                .collect();
            let _ = writeln!(
                b,
                "    if (!({})) return {};",
                cond.join(" && "),
                self.code("NON_FINITE_INPUT")
            );
        }
        let _ = writeln!(b, "    {{");
        b.push_str(&stmts);
        for (k, o) in outs.iter().enumerate() {
            let _ = writeln!(b, "    out[{k}] = {o};");
        }
        let _ = writeln!(b, "    }}");
        let _ = writeln!(
            b,
            "    if (!all_finite(out, {count})) return {};",
            self.code("NON_FINITE_RESULT")
        );
        let mut at = 0;
        for (arr, len) in &spec.out_arrays {
            let _ = writeln!(
                b,
                "    for (k = 0; k < {len}; ++k) {arr}[k] = out[{at} + k];"
            );
            at += len;
        }
        if !spec.out_arrays.is_empty() && at != count {
            return Err(Error::Internal(format!(
                "C backend: {} writes {at} of {count} outputs",
                spec.name
            )));
        }
        let _ = writeln!(b, "    return {};", self.code("OK"));
        let params: Vec<&str> = spec.params.iter().map(|(d, _)| d.as_str()).collect();
        Ok(Some(CFunction {
            docs: spec.docs.iter().map(|l| c_comment(l)).collect(),
            signature: format!("int {}{}({})", self.prefix, spec.name, params.join(", ")),
            body: b,
        }))
    }
}

/// `prefix0 .. prefix{n-1}` bound to `array[offset + i]`.
fn bind_vec(map: &mut HashMap<String, String>, prefix: &str, array: &str, offset: usize, n: usize) {
    for i in 0..n {
        map.insert(format!("{prefix}{i}"), format!("{array}[{}]", offset + i));
    }
}

/// The C module of one robot. `header_path` and `regenerate` as for the
/// Rust module.
pub fn c_module(
    robot: &Robot,
    prep: &Prepared,
    header_path: &str,
    regenerate: &str,
    float: Float,
) -> Result<CModule> {
    let _emission = crate::timings::span(crate::timings::Phase::Emission);
    let n = robot.dof();
    let base = c_ident(&robot.name);
    let mut ctx = Ctx {
        prefix: format!("{base}_"),
        upper: format!("{}_", base.to_ascii_uppercase()),
        n,
        float,
        labels: Vec::new(),
        left_out: Vec::new(),
        pool: (float == Float::F32).then(|| {
            precision::pool(
                &prep.elin.graph,
                n,
                Some(&precision::flat_map(robot, &prep.elin)),
            )
        }),
    };
    let functions = graph_functions(&mut ctx, robot, prep)?;
    let left_out = std::mem::take(&mut ctx.left_out);
    let ctrl = controller::controller(&mut ctx, prep)?;
    let u = ctx.upper.clone();
    let ty = ctx.ty();
    let joints: Vec<String> = robot.joints.iter().map(|j| c_string(&j.name)).collect();
    let joint_docs: Vec<String> = robot
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let kind = match j.kind {
                JointKind::Revolute => "revolute, rad",
                JointKind::Prismatic => "prismatic, m",
            };
            let side = if prep.axes.get(i).is_some_and(|a| a.measured_motor) {
                "measured on the motor side (y = p)"
            } else {
                "measured on the link side (y = q)"
            };
            c_comment(&format!("{i}: `{}` ({kind}), {side}", j.name))
        })
        .collect();
    let lit = |x: f64| -> Result<String> {
        if x.is_finite() {
            c_literal(x, float)
        } else {
            Ok("INFINITY".into())
        }
    };
    let limits = prep
        .axes
        .iter()
        .map(|a| lit(a.voltage_limit))
        .collect::<Result<Vec<_>>>()?;
    let motor: Vec<&str> = prep
        .axes
        .iter()
        .map(|a| if a.measured_motor { "1" } else { "0" })
        .collect();
    let mut tera_ctx = tera::Context::new();
    tera_ctx.insert("robot", &c_comment(&robot.name));
    tera_ctx.insert("description", &c_comment(header_path));
    tera_ctx.insert("regenerate", &c_comment(regenerate));
    tera_ctx.insert("name", &base);
    tera_ctx.insert("name_literal", &c_string(&robot.name));
    tera_ctx.insert(
        "guard",
        &format!("JOINTGEN_{}_H", base.to_ascii_uppercase()),
    );
    tera_ctx.insert("P", &ctx.prefix);
    tera_ctx.insert("U", &u);
    tera_ctx.insert("n", &n);
    tera_ctx.insert("ty", ty);
    tera_ctx.insert("float", float.as_str());
    tera_ctx.insert("joints", &joints.join(", "));
    tera_ctx.insert("joint_docs", &joint_docs);
    tera_ctx.insert("sample_time", &c_literal(robot.design.sample_time, float)?);
    tera_ctx.insert("delay", &c_literal(robot.design.delay, float)?);
    tera_ctx.insert("voltage_limit", &limits.join(", "));
    tera_ctx.insert("measured_motor", &motor.join(", "));
    tera_ctx.insert(
        "pivot_tolerance",
        &c_literal(crate::dynamics::workspace::PIVOT_TOLERANCE, float)?,
    );
    tera_ctx.insert("nominal_params", &nominal_params(robot, float)?);
    tera_ctx.insert("tables", &ctrl.tables);
    tera_ctx.insert("reverse_offered", &ctrl.reverse_offered);
    tera_ctx.insert("functions", &functions);
    tera_ctx.insert("helpers", &ctrl.helpers);
    tera_ctx.insert("delayed", &ctrl.delayed);
    // the reference mode needs feedforward and (y_ref across a delay) dynamics
    let has = |f: &str| {
        functions
            .iter()
            .any(|c| c.signature.starts_with(&format!("int {}{f}(", ctx.prefix)))
    };
    tera_ctx.insert("feedforward", &(has("feedforward") && has("dynamics")));
    tera_ctx.insert(
        "left_out",
        &left_out.iter().map(|l| c_comment(l)).collect::<Vec<_>>(),
    );
    let render = |template: &str, what: &str| {
        tera::Tera::one_off(template, &tera_ctx, false)
            .map_err(|e| Error::Internal(format!("C {what} template: {e:?}")))
    };
    Ok(CModule {
        name: robot.name.clone(),
        prefix: ctx.prefix.clone(),
        header: render(HEADER, "header")?,
        source: render(SOURCE, "source")?,
    })
}

/// `NAME_NOMINAL_PARAMS`'s initialiser.
fn nominal_params(robot: &Robot, float: Float) -> Result<String> {
    let arr = |xs: &[f64]| -> Result<String> {
        let l = xs
            .iter()
            .map(|&x| c_literal(x, float))
            .collect::<Result<Vec<_>>>()?;
        Ok(format!("{{{}}}", l.join(", ")))
    };
    let col = |f: &dyn Fn(&crate::robot::Joint) -> f64| -> Result<String> {
        arr(&robot.joints.iter().map(f).collect::<Vec<_>>())
    };
    let rows = |f: &dyn Fn(&crate::robot::Joint) -> Vec<f64>| -> Result<String> {
        let r = robot
            .joints
            .iter()
            .map(|j| arr(&f(j)))
            .collect::<Result<Vec<_>>>()?;
        Ok(format!("{{{}}}", r.join(", ")))
    };
    let cv = match robot.design.exact_linearization.coulomb {
        crate::robot::CoulombMode::Tanh { epsilon } => epsilon,
        _ => 1e-3,
    };
    let values = [
        col(&|j| j.body.mass)?,
        rows(&|j| j.body.com.to_vec())?,
        rows(&|j| {
            let i = j.body.inertia;
            vec![i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2]]
        })?,
        col(&|j| j.drive.stiffness)?,
        col(&|j| j.drive.motor_inertia)?,
        col(&|j| j.drive.motor_damping)?,
        col(&|j| j.drive.time_constant)?,
        col(&|j| j.drive.gain)?,
        col(&|j| j.friction.viscous)?,
        col(&|j| j.friction.coulomb)?,
        c_literal(cv, float)?,
        arr(&robot.gravity)?,
    ];
    let names = [
        "mass",
        "com",
        "inertia",
        "stiffness",
        "motor_inertia",
        "motor_damping",
        "time_constant",
        "gain",
        "viscous",
        "coulomb",
        "coulomb_velocity",
        "gravity",
    ];
    Ok(names
        .iter()
        .zip(values)
        .map(|(n, v)| format!(".{n} = {v}"))
        .collect::<Vec<_>>()
        .join(",\n    "))
}

/// The C declarations shared by the graph functions' specifications.
struct Decls {
    n: usize,
    ty: &'static str,
    /// `PLANAR2_N`.
    nn: String,
}

impl Decls {
    fn param(&self, decl: &str, name: &str) -> (String, String) {
        (
            decl.replace("{ty}", self.ty).replace("{N}", &self.nn),
            name.to_owned(),
        )
    }

    fn x(&self) -> (String, String) {
        self.param("const {ty} x[5 * {N}]", "x")
    }

    fn x_check(&self) -> (String, String) {
        ("x".into(), format!("5 * {}", self.nn))
    }

    /// q0.., qd0.., p0.., pd0.., m0.. read from x.
    fn state(&self) -> HashMap<String, String> {
        let mut m = HashMap::new();
        for (k, f) in ["q", "qd", "p", "pd", "m"].iter().enumerate() {
            bind_vec(&mut m, f, "x", k * self.n, self.n);
        }
        m
    }
}

/// dynamics and gravity: functions of q (and q').
fn joint_specs<'a>(d: &Decls, prep: &Prepared) -> Vec<GraphSpec<'a>> {
    let (n, el) = (d.n, &prep.elin);
    let mut b = HashMap::new();
    bind_vec(&mut b, "q", "q", 0, n);
    let bq = b.clone();
    bind_vec(&mut b, "qd", "qd", 0, n);
    let mut outputs: Vec<Id> = el.mass_matrix.iter().flatten().copied().collect();
    outputs.extend(&el.bias);
    vec![
        GraphSpec {
            name: "dynamics",
            docs: vec![
                "M(q) (row-major) and h(q, q') of eq. (1): the joint-space inertia matrix".into(),
                "and the Coriolis, centripetal, gravity and viscous friction terms.".into(),
            ],
            params: vec![
                d.param("const {ty} q[{N}]", "q"),
                d.param("const {ty} qd[{N}]", "qd"),
                d.param("{ty} M[{N} * {N}]", "M"),
                d.param("{ty} h[{N}]", "h"),
            ],
            checked: vec![("q".into(), d.nn.clone()), ("qd".into(), d.nn.clone())],
            bindings: b,
            outputs,
            out_arrays: vec![("M".into(), n * n), ("h".into(), n)],
            guards: &[],
        },
        GraphSpec {
            name: "gravity",
            docs: vec!["h(q, 0): the static torques of the controllers' model (gravity).".into()],
            params: vec![
                d.param("const {ty} q[{N}]", "q"),
                d.param("{ty} g[{N}]", "g"),
            ],
            checked: vec![("q".into(), d.nn.clone())],
            bindings: bq,
            outputs: prep.gravity.clone(),
            out_arrays: vec![("g".into(), n)],
            guards: &[],
        },
    ]
}

/// control (6) and the tracking law (8): functions of x and v or r.
fn control_specs<'a>(d: &Decls, prep: &Prepared, guards: &'a [Guard]) -> Vec<GraphSpec<'a>> {
    let n = d.n;
    let mut bv = d.state();
    bind_vec(&mut bv, "v", "v", 0, n);
    let mut br = d.state();
    for k in 0..6 {
        bind_vec(&mut br, &format!("r{k}_"), "r", k * n, n);
    }
    vec![
        GraphSpec {
            name: "control",
            docs: vec![
                "Control (6): u = G^-1 T J K^-1 M(q) (v - a6(x)), which makes q^(5) = v (7)".into(),
                "on the exact model.".into(),
            ],
            params: vec![
                d.x(),
                d.param("const {ty} v[{N}]", "v"),
                d.param("{ty} u[{N}]", "u"),
            ],
            checked: vec![d.x_check(), ("v".into(), d.nn.clone())],
            bindings: bv,
            outputs: prep.elin.u.clone(),
            out_arrays: vec![("u".into(), n)],
            guards,
        },
        GraphSpec {
            name: "tracking_control",
            docs: vec![
                "Control (6) with the tracking law (8); r[d * N + i] is the d-th derivative".into(),
                "(d = 0..5) of joint i's reference.".into(),
            ],
            params: vec![
                d.x(),
                d.param("const {ty} r[6 * {N}]", "r"),
                d.param("{ty} u[{N}]", "u"),
            ],
            checked: vec![d.x_check(), ("r".into(), format!("6 * {}", d.nn))],
            bindings: br,
            outputs: prep.tracking_u.clone(),
            out_arrays: vec![("u".into(), n)],
            guards,
        },
    ]
}

/// a6_bd and terms: the exact-linearization terms at x.
fn terms_specs<'a>(d: &Decls, prep: &Prepared, guards: &'a [Guard]) -> Vec<GraphSpec<'a>> {
    let (n, el) = (d.n, &prep.elin);
    let mut a6_bd = el.a6.clone();
    a6_bd.extend(el.bd.iter().flatten());
    let mut terms = Vec::new();
    for v in [&el.qdd, &el.q3, &el.q4, &el.a4, &el.a5, &el.a6] {
        terms.extend(v);
    }
    terms.extend(el.bd.iter().flatten());
    let names = ["qdd", "q3", "q4", "a4", "a5", "a6"];
    let mut params = vec![d.x()];
    params.extend(
        names
            .iter()
            .map(|s| d.param(&format!("{{ty}} {s}[{{N}}]"), s)),
    );
    params.push(d.param("{ty} Bd[{N} * {N}]", "Bd"));
    let mut arrays: Vec<(String, usize)> = names.iter().map(|s| ((*s).into(), n)).collect();
    arrays.push(("Bd".into(), n * n));
    vec![
        GraphSpec {
            name: "a6_bd",
            docs: vec![
                "a6(x) and the decoupling matrix Bd (row-major) of eq. (5): q^(5) = a6 + Bd u."
                    .into(),
            ],
            params: vec![
                d.x(),
                d.param("{ty} a6[{N}]", "a6"),
                d.param("{ty} Bd[{N} * {N}]", "Bd"),
            ],
            checked: vec![d.x_check()],
            bindings: d.state(),
            outputs: a6_bd,
            out_arrays: vec![("a6".into(), n), ("Bd".into(), n * n)],
            guards,
        },
        GraphSpec {
            name: "terms",
            docs: vec![
                "All exact-linearization terms at x: q'' (4c), q''' (4d), q'''' (4e), a4, a5,"
                    .into(),
                "a6 and Bd (5), row-major.".into(),
            ],
            params,
            checked: vec![d.x_check()],
            bindings: d.state(),
            outputs: terms,
            out_arrays: arrays,
            guards,
        },
    ]
}

/// The nominal inverse dynamics along a reference r[d * N + i].
fn feedforward_spec<'a>(d: &Decls, prep: &Prepared) -> GraphSpec<'a> {
    let n = d.n;
    let mut b = HashMap::new();
    for k in 0..6 {
        bind_vec(&mut b, &format!("r{k}_"), "r", k * n, n);
    }
    let ff = &prep.feedforward;
    let mut outputs: Vec<Id> = ff.state.iter().flatten().copied().collect();
    outputs.extend(&ff.u);
    GraphSpec {
        name: "feedforward",
        docs: vec![
            "The nominal inverse dynamics along a reference (the Rust feedforward):".into(),
            "the state x_ref (stacked like x) and the command u_ff under which the".into(),
            "controllers' model follows q = r; r[d * N + i] is the d-th derivative".into(),
            "(d = 0..5) of joint i's reference.".into(),
        ],
        params: vec![
            d.param("const {ty} r[6 * {N}]", "r"),
            d.param("{ty} x[5 * {N}]", "x"),
            d.param("{ty} u[{N}]", "u"),
        ],
        checked: vec![("r".into(), format!("6 * {}", d.nn))],
        bindings: b,
        outputs,
        out_arrays: vec![("x".into(), 5 * n), ("u".into(), n)],
        guards: &[],
    }
}

/// The functions of the exact-linearization graph and the plant, in the
/// Rust module's order.
fn graph_functions(ctx: &mut Ctx, robot: &Robot, prep: &Prepared) -> Result<Vec<CFunction>> {
    let el = &prep.elin;
    let guards: Vec<Guard> = el
        .ldl
        .d
        .iter()
        .enumerate()
        .map(|(j, &d)| Guard {
            pivot: d,
            scale: el.mass_matrix[j][j],
            joint: j,
        })
        .collect();
    let d = Decls {
        n: ctx.n,
        ty: ctx.ty(),
        nn: format!("{}N", ctx.upper),
    };
    let mut joint = joint_specs(&d, prep).into_iter();
    let gravity = joint.next_back();
    let specs: Vec<GraphSpec> = joint
        .chain(control_specs(&d, prep, &guards))
        .chain(terms_specs(&d, prep, &guards))
        .chain([feedforward_spec(&d, prep)])
        .chain(gravity)
        .collect();
    let mut out = Vec::new();
    for spec in &specs {
        out.extend(ctx.graph_fn(&el.graph, spec)?);
    }
    match ctx.float {
        Float::F64 => out.extend(plant_fn(ctx, robot, prep)?),
        Float::F32 => ctx.left_out.push(format!(
            "{}plant: left out, the simulation plant runs on the host (the f64 module)",
            ctx.prefix
        )),
    }
    Ok(out)
}

/// The simulation plant: x' = f(params, x, u), x' stacked like x.
fn plant_fn(ctx: &mut Ctx, robot: &Robot, prep: &Prepared) -> Result<Option<CFunction>> {
    let n = robot.dof();
    let ty = ctx.ty();
    let u = ctx.upper.clone();
    let plant = &prep.plant;
    let nn = format!("{u}N");
    let mut b = HashMap::new();
    for (k, f) in ["q", "qd", "p", "pd", "m"].iter().enumerate() {
        bind_vec(&mut b, f, "x", k * n, n);
    }
    bind_vec(&mut b, "u", "u", 0, n);
    for i in 0..n {
        for (k, name) in JOINT_PARAMS.iter().enumerate() {
            let e = match k {
                0 => format!("params->mass[{i}]"),
                1..=3 => format!("params->com[{i}][{}]", k - 1),
                4..=9 => format!("params->inertia[{i}][{}]", k - 4),
                _ => format!("params->{name}[{i}]"),
            };
            b.insert(format!("{name}{i}"), e);
        }
    }
    b.insert(
        "inv_coulomb_velocity".into(),
        format!(
            "({} / params->coulomb_velocity)",
            c_literal(1.0, ctx.float)?
        ),
    );
    for (k, a) in ["x", "y", "z"].iter().enumerate() {
        b.insert(format!("gravity_{a}"), format!("params->gravity[{k}]"));
    }
    let guards: Vec<Guard> = plant
        .ldl
        .d
        .iter()
        .enumerate()
        .map(|(j, &d)| Guard {
            pivot: d,
            scale: plant.mass_matrix[j][j],
            joint: j,
        })
        .collect();
    let mut outputs = plant.qdd.clone();
    outputs.extend(&plant.pdd);
    outputs.extend(&plant.md);
    let Some(mut f) = ctx.graph_fn(
        &plant.graph,
        &GraphSpec {
            name: "plant",
            docs: vec![
                "The plant for simulation: x' = f(params, x, u) of the full model (1)-(3),".into(),
                "x' stacked like x; params are not checked on entry (a NaN parameter gives".into(),
                "NON_FINITE_RESULT).".into(),
            ],
            params: vec![
                (
                    format!("const {}plant_params *params", ctx.prefix),
                    "params".into(),
                ),
                (format!("const {ty} x[5 * {nn}]"), "x".into()),
                (format!("const {ty} u[{nn}]"), "u".into()),
                (format!("{ty} xdot[5 * {nn}]"), "xdot".into()),
            ],
            checked: vec![("x".into(), format!("5 * {nn}")), ("u".into(), nn.clone())],
            bindings: b,
            outputs,
            out_arrays: vec![],
            guards: &guards,
        },
    )?
    else {
        return Ok(None);
    };
    // x' = (q' = x.qd, q'', p' = x.pd, p'', m')
    let copy = format!(
        "    for (k = 0; k < {nn}; ++k) {{\n        xdot[k] = x[{nn} + k];\n        xdot[{nn} + k] = out[k];\n        xdot[2 * {nn} + k] = x[3 * {nn} + k];\n        xdot[3 * {nn} + k] = out[{nn} + k];\n        xdot[4 * {nn} + k] = out[2 * {nn} + k];\n    }}\n"
    );
    let ret = format!("    return {u}OK;\n");
    let body = f
        .body
        .strip_suffix(&ret)
        .ok_or_else(|| Error::Internal("C backend: plant body".into()))?
        .to_owned();
    f.body = body + &copy + &ret;
    Ok(Some(f))
}
