//! The per-axis controller of Section 5 in C: the gain tables of every
//! axis and variant (`static const`, indexed by joint), the caller-owned
//! `NAME_controller` and its `init`, `reset`, `step`, `set_applied` and
//! `lost_cycle`, mirroring the Rust `Controller`. The step is the Rust
//! step's graph (`emit::module::controller::step_graph`), written from the
//! same program; its coefficient variables read the tables.

use std::collections::HashMap;
use std::fmt::Write;

use super::body::{c_body, c_literal};
use super::{CFunction, Ctx, Float};
use crate::emit::code::program;
use crate::emit::module::controller::{Which, step_graph};
use crate::emit::module::{AxisLaw, Prepared};
use crate::error::{Error, Result};

/// What the controller adds to the module.
pub(super) struct Controller {
    /// The `static const` tables.
    pub tables: String,
    /// Static helpers (the variants' steps), defined before the public
    /// controller functions of `source.c.tera`.
    pub helpers: Vec<CFunction>,
    /// Whether the reverse-linearization variant is offered.
    pub reverse_offered: bool,
    /// Whether the design compensates a computation delay.
    pub delayed: bool,
}

/// One table: `static const T NAME[N]..` from per-joint rows.
fn table(
    out: &mut Vec<(String, String)>,
    ty: &str,
    name: &str,
    dims: &str,
    rows: &[String],
    doc: &str,
) {
    let mut text = String::new();
    let _ = writeln!(text, "/* {doc} */");
    let _ = writeln!(text, "static const {ty} {name}{dims} = {{");
    for r in rows {
        let _ = writeln!(text, "    {r},");
    }
    let _ = writeln!(text, "}};");
    out.push((name.to_owned(), text));
}

fn vec_lit(xs: &[f64], float: Float) -> Result<String> {
    let l = xs
        .iter()
        .map(|&x| c_literal(x, float))
        .collect::<Result<Vec<_>>>()?;
    Ok(format!("{{{}}}", l.join(", ")))
}

fn mat_lit(rows: &[[f64; 6]; 6], float: Float) -> Result<String> {
    let r = rows
        .iter()
        .map(|r| vec_lit(r, float))
        .collect::<Result<Vec<_>>>()?;
    Ok(format!("{{{}}}", r.join(", ")))
}

/// The tables of one variant (`prefix` "" or "REVERSE_").
fn variant_tables(
    out: &mut Vec<(String, String)>,
    ctx: &Ctx,
    prefix: &str,
    laws: &[&AxisLaw],
    delayed: bool,
) -> Result<()> {
    let (ty, f) = (ctx.ty(), ctx.float);
    let nn = format!("[{}N]", ctx.upper);
    let per = |g: &dyn Fn(&AxisLaw) -> Result<String>| -> Result<Vec<String>> {
        laws.iter().map(|l| g(l)).collect()
    };
    table(
        out,
        ty,
        &format!("{prefix}KX"),
        &format!("{nn}[5]"),
        &per(&|l| vec_lit(&l.kx, f))?,
        "K_x per joint",
    );
    table(
        out,
        ty,
        &format!("{prefix}KW1"),
        &nn,
        &per(&|l| c_literal(l.kw1, f))?,
        "K_w1 per joint",
    );
    table(
        out,
        ty,
        &format!("{prefix}KW2"),
        &format!("{nn}[6]"),
        &per(&|l| vec_lit(&l.kw2, f))?,
        "K_w2 per joint",
    );
    table(
        out,
        ty,
        &format!("{prefix}PHI_E"),
        &format!("{nn}[6][6]"),
        &per(&|l| mat_lit(&l.phi_e, f))?,
        "Phi_e: the ZOH model of the extended plant",
    );
    table(
        out,
        ty,
        &format!("{prefix}GAMMA_E"),
        &format!("{nn}[6]"),
        &per(&|l| vec_lit(&l.gamma_e, f))?,
        "Gamma_e: its input column",
    );
    table(
        out,
        ty,
        &format!("{prefix}LE"),
        &format!("{nn}[6]"),
        &per(&|l| vec_lit(&l.le, f))?,
        "L_e: the current estimator's gain",
    );
    table(
        out,
        ty,
        &format!("{prefix}PHI_R"),
        &format!("{nn}[6][6]"),
        &per(&|l| mat_lit(&l.phi_r, f))?,
        "Phi_r: the reference model exp(W2 Ts)",
    );
    table(
        out,
        ty,
        &format!("{prefix}LR"),
        &format!("{nn}[6]"),
        &per(&|l| vec_lit(&l.lr, f))?,
        "L_r: the reference estimator's gain",
    );
    table(
        out,
        ty,
        &format!("{prefix}RESET"),
        &format!("{nn}[6]"),
        &per(&|l| vec_lit(&l.reset_per_torque, f))?,
        "steady-state estimate per unit static torque",
    );
    table(
        out,
        ty,
        &format!("{prefix}RESET_U"),
        &nn,
        &per(&|l| c_literal(l.reset_u_per_torque, f))?,
        "steady-state u per unit static torque",
    );
    if delayed {
        let d = |l: &AxisLaw| {
            l.delay
                .clone()
                .ok_or_else(|| Error::Internal("C backend: a delay on some axes only".into()))
        };
        table(
            out,
            ty,
            &format!("{prefix}DELAY_GAMMA_NOW"),
            &format!("{nn}[6]"),
            &per(&|l| vec_lit(&d(l)?.gamma_now, f))?,
            "delay: the prediction's column for u(k-1), applied for Ts - DELAY",
        );
        table(
            out,
            ty,
            &format!("{prefix}DELAY_GAMMA_HELD"),
            &format!("{nn}[6]"),
            &per(&|l| vec_lit(&d(l)?.gamma_held, f))?,
            "delay: the prediction's column for u(k-2), held for DELAY",
        );
        table(
            out,
            ty,
            &format!("{prefix}DELAY_KP"),
            &format!("{nn}[6]"),
            &per(&|l| vec_lit(&d(l)?.kp, f))?,
            "delay: [K_x, K_w1] exp(A_e DELAY)",
        );
        table(
            out,
            ty,
            &format!("{prefix}DELAY_KU"),
            &nn,
            &per(&|l| c_literal(d(l)?.ku, f))?,
            "delay: feedback on u(k-1), still applied during DELAY",
        );
        table(
            out,
            ty,
            &format!("{prefix}DELAY_KW2"),
            &format!("{nn}[6]"),
            &per(&|l| vec_lit(&d(l)?.kw2p, f))?,
            "delay: K_w2 exp(W2 DELAY)",
        );
    }
    Ok(())
}

/// The step graph's variables -> C expressions (the tables, the state,
/// y and r).
fn step_bindings(n: usize, which: Which, delayed: bool) -> HashMap<String, String> {
    let vp = which.var_prefix();
    let tp = match which {
        Which::Independent => "",
        Which::Reverse => "REVERSE_",
    };
    let mut b = HashMap::new();
    for i in 0..n {
        for k in 0..6 {
            b.insert(format!("xi{i}_{k}"), format!("c->xi[{i}][{k}]"));
            b.insert(format!("rho{i}_{k}"), format!("c->rho[{i}][{k}]"));
        }
        b.insert(format!("u{i}"), format!("c->u[{i}]"));
        if delayed {
            b.insert(format!("u_held{i}"), format!("c->u_held[{i}]"));
        }
        b.insert(format!("y{i}"), format!("y[{i}]"));
        b.insert(format!("r{i}"), format!("r[{i}]"));
        for k in 0..5 {
            b.insert(format!("{vp}neg_kx{i}_{k}"), format!("(-{tp}KX[{i}][{k}])"));
        }
        b.insert(format!("{vp}neg_kw1_{i}"), format!("(-{tp}KW1[{i}])"));
        b.insert(format!("{vp}neg_ku{i}"), format!("(-{tp}DELAY_KU[{i}])"));
        for r in 0..6 {
            b.insert(
                format!("{vp}neg_kw2_{i}_{r}"),
                format!("(-{tp}KW2[{i}][{r}])"),
            );
            b.insert(
                format!("{vp}neg_kp{i}_{r}"),
                format!("(-{tp}DELAY_KP[{i}][{r}])"),
            );
            b.insert(
                format!("{vp}neg_kw2p{i}_{r}"),
                format!("(-{tp}DELAY_KW2[{i}][{r}])"),
            );
            for (v, t) in [
                ("gamma_e", "GAMMA_E"),
                ("le", "LE"),
                ("lr", "LR"),
                ("gamma_now", "DELAY_GAMMA_NOW"),
                ("gamma_held", "DELAY_GAMMA_HELD"),
            ] {
                b.insert(format!("{vp}{v}{i}_{r}"), format!("{tp}{t}[{i}][{r}]"));
            }
            for col in 0..6 {
                b.insert(
                    format!("{vp}phi_e{i}_{r}_{col}"),
                    format!("{tp}PHI_E[{i}][{r}][{col}]"),
                );
                b.insert(
                    format!("{vp}phi_r{i}_{r}_{col}"),
                    format!("{tp}PHI_R[{i}][{r}][{col}]"),
                );
            }
        }
    }
    b
}

/// One variant's step: `static int step_VARIANT(c, y, r, u)`.
fn step_fn(ctx: &mut Ctx, prep: &Prepared, which: Which, laws: &[&AxisLaw]) -> Result<CFunction> {
    let n = ctx.n;
    let delayed = laws.iter().any(|l| l.delay.is_some());
    let (g, outs) = step_graph(prep, which, laws);
    let base = ctx.labels.len();
    ctx.labels.extend(g.labels().iter().map(|(_, t)| t.clone()));
    let prog = program(&g, &outs, &[], base)?;
    let bindings = step_bindings(n, which, delayed);
    let bind = |v: u32| bindings.get(g.var_name(v)).cloned();
    let (stmts, outputs) = c_body(&prog, &bind, &ctx.labels, "-1", ctx.float)?;
    let ty = ctx.ty();
    let u = &ctx.upper;
    let mut b = String::new();
    let _ = writeln!(b, "    {ty} xi[{u}N][6];");
    let _ = writeln!(b, "    {ty} rho[{u}N][6];");
    let _ = writeln!(b, "    {ty} un[{u}N];");
    let _ = writeln!(b, "    size_t i, k;");
    let _ = writeln!(b, "    {{");
    b.push_str(&stmts);
    for i in 0..n {
        for k in 0..6 {
            let _ = writeln!(b, "    xi[{i}][{k}] = {};", outputs[6 * i + k]);
            let _ = writeln!(b, "    rho[{i}][{k}] = {};", outputs[6 * n + 6 * i + k]);
        }
    }
    for (i, a) in prep.axes.iter().enumerate() {
        let v = &outputs[12 * n + i];
        if a.voltage_limit.is_finite() {
            let l = c_literal(a.voltage_limit, ctx.float)?;
            let _ = writeln!(b, "    un[{i}] = saturate({v}, {l});");
        } else {
            let _ = writeln!(b, "    un[{i}] = {v};");
        }
    }
    let _ = writeln!(b, "    }}");
    let _ = writeln!(
        b,
        "    if (!(all_finite(un, {u}N) && all_finite(&xi[0][0], 6 * {u}N) && all_finite(&rho[0][0], 6 * {u}N)))\n        return (all_finite(y, {u}N) && all_finite(r, {u}N)) ? {u}NON_FINITE_RESULT : {u}NON_FINITE_INPUT;"
    );
    let _ = writeln!(b, "    for (i = 0; i < {u}N; ++i) {{");
    let _ = writeln!(b, "        for (k = 0; k < 6; ++k) {{");
    let _ = writeln!(b, "            c->xi[i][k] = xi[i][k];");
    let _ = writeln!(b, "            c->rho[i][k] = rho[i][k];");
    let _ = writeln!(b, "        }}");
    if delayed {
        let _ = writeln!(b, "        c->u_held[i] = c->u[i];");
    }
    let _ = writeln!(b, "        c->u[i] = un[i];");
    let _ = writeln!(b, "        u[i] = un[i];");
    let _ = writeln!(b, "    }}");
    let _ = writeln!(b, "    return {u}OK;");
    let (name, title) = match which {
        Which::Independent => (
            "step_independent",
            "control (56) with the PI observer (25) and the reference observer (55)",
        ),
        Which::Reverse => (
            "step_reverse_linearization",
            "reverse-linearization variant (Section 4.1)",
        ),
    };
    Ok(CFunction {
        docs: vec![format!(
            "One sampled step of the {title}; {} operations.",
            prog.ops
        )],
        signature: format!(
            "static int {name}({p}controller *c, const {ty} y[{u}N], const {ty} r[{u}N], {ty} u[{u}N])",
            p = ctx.prefix
        ),
        body: b,
    })
}

/// Whether `code` reads table `name` (`name[` not preceded by an
/// identifier character: `KW2` is not read by `DELAY_KW2[0]`).
fn reads_table(code: &str, name: &str) -> bool {
    let pat = format!("{name}[");
    code.match_indices(&pat).any(|(at, _)| {
        !code[..at]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_')
    })
}

/// The controller's tables and functions.
pub(super) fn controller(ctx: &mut Ctx, prep: &Prepared) -> Result<Controller> {
    let mut tables = Vec::new();
    let mut helpers = Vec::new();
    let mut reverse_offered = false;
    let delayed = prep.axes.iter().any(|a| a.independent.delay.is_some());
    for which in [Which::Independent, Which::Reverse] {
        let laws: Option<Vec<&AxisLaw>> = prep.axes.iter().map(|a| which.law(a)).collect();
        let Some(laws) = laws else { continue };
        let prefix = match which {
            Which::Independent => "",
            Which::Reverse => {
                reverse_offered = true;
                "REVERSE_"
            }
        };
        variant_tables(&mut tables, ctx, prefix, &laws, delayed)?;
        helpers.push(step_fn(ctx, prep, which, &laws)?);
    }
    let stiffness: Vec<f64> = prep.axes.iter().map(|a| a.drive[0]).collect();
    table(
        &mut tables,
        ctx.ty(),
        "STIFFNESS",
        &format!("[{}N]", ctx.upper),
        &stiffness
            .iter()
            .map(|&k| c_literal(k, ctx.float))
            .collect::<Result<Vec<_>>>()?,
        "drive stiffness K per joint (the reset's static equilibrium)",
    );
    // the tables something reads: the steps' coefficients, and what the
    // reset and lost_cycle of the source template read
    let mut read: Vec<String> = Vec::new();
    for p in ["", "REVERSE_"] {
        let gamma = if delayed {
            "DELAY_GAMMA_NOW"
        } else {
            "GAMMA_E"
        };
        for t in [
            "PHI_E",
            "PHI_R",
            "RESET",
            "RESET_U",
            gamma,
            "DELAY_GAMMA_HELD",
        ] {
            read.push(format!("{p}{t}"));
        }
    }
    read.push("STIFFNESS".into());
    let referenced = |name: &str| {
        read.iter().any(|r| r == name)
            || helpers
                .iter()
                .any(|h: &CFunction| reads_table(&h.body, name))
    };
    let tables = tables
        .into_iter()
        .filter(|(name, _)| referenced(name))
        .map(|(_, text)| text)
        .collect::<Vec<_>>()
        .join("\n");
    Ok(Controller {
        tables,
        helpers,
        reverse_offered,
        delayed,
    })
}
