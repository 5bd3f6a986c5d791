//! The CHECK rows of the design (DESIGN.md §5), each labelled with its
//! equation number, and the text that says what was found or, on failure,
//! what it means and what to change. Nothing here computes a design.

use super::axis::AxisModel;
use super::axis::AxisOutcome;
use super::coupled::{self, mass_matrix_check};
use super::report::{Check, Variant};
use super::spectral::C64;
use super::{DEFAULT_MAX_POLE_TS, independent_controller};
use crate::dynamics::WorkspaceFacts;

/// The robot-wide `mass_matrix` row: M(q) positive definite at every
/// workspace sample, or the sample and the joints whose columns degenerate.
pub(super) fn mass_matrix_row(facts: &WorkspaceFacts, names: &[&str]) -> Check {
    match mass_matrix_check(facts) {
        Ok(()) => Check {
            axis: None,
            variant: None,
            condition: "mass_matrix".into(),
            holds: true,
            fatal: false,
            detail: format!(
                "M(q) is positive definite at all {} workspace samples",
                facts.mass_matrices.len()
            ),
        },
        Err((s, bad)) => Check {
            axis: None,
            variant: None,
            condition: "mass_matrix".into(),
            holds: false,
            fatal: true,
            detail: format!(
                "M(q) is not positive definite at q = {:?} (sample {s}): the columns of joint(s) {} degenerate (a joint that moves no mass, or dependent axes)",
                facts.samples.get(s).cloned().unwrap_or_default(),
                bad.iter()
                    .map(|&k| format!("`{}`", names.get(k).copied().unwrap_or("?")))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        },
    }
}

/// A fatal row for an axis whose fatal checks all hold but whose
/// controller is still incomplete, because a later numerical step failed
/// (a sample time so long that Phi_e is singular, regulator equations
/// singular to working precision). Without it the design passed and
/// `generate` stopped with an internal error.
pub(super) fn incomplete_axis_row(name: &str, out: &AxisOutcome, ts: f64) -> Option<Check> {
    let c = &out.checks;
    let explained =
        !(c.observability.holds() && c.controllability.holds() && c.compensability.holds());
    if explained || independent_controller(out).is_some() {
        return None;
    }
    let mut missing = Vec::new();
    if out.kx.is_none() {
        missing.push("K_x");
    }
    if out.regulator.is_none() {
        missing.push("K_w (the regulator equations (36), (37) are singular to working precision)");
    }
    if out.l.is_none() {
        missing.push("the PI observer gain of (25)");
    }
    if out.discrete.le.is_none() {
        missing.push("the sampled PI observer gain (Phi_e is singular to working precision, or the placement failed)");
    }
    let p = out.model.params;
    let resonance = out.model.resonance();
    let fastest = (1.0 / p.t).max(resonance);
    let hint = if fastest * ts > 10.0 {
        format!(
            "the sample time Ts = {ts} s is long against the axis dynamics (1/T = {}, resonance {} rad/s): shorten `design.sample_time`, or check the magnitudes: {}",
            fmt_num(1.0 / p.t),
            fmt_num(resonance),
            numeric_hint(name, &out.model)
        )
    } else {
        numeric_hint(name, &out.model)
    };
    Some(Check {
        axis: Some(name.to_string()),
        variant: Some(Variant::Independent),
        condition: "design".into(),
        holds: false,
        fatal: true,
        detail: format!("failed: could not compute {}; {hint}", missing.join(", ")),
    })
}

/// [`numeric_hint`] for a failed condition.
pub(super) fn numeric_failure(condition: &str, name: &str, model: &AxisModel) -> String {
    format!(
        "{condition} holds for every axis with finite positive drive data, so this failure is numerical: {}",
        numeric_hint(name, model)
    )
}

/// A number of a message: fixed six decimals, or scientific notation from
/// 1e9 up (a mode of 1e300 printed 300 digits).
pub(super) fn fmt_num(x: f64) -> String {
    if x.abs() < 5e-7 {
        // no "-0.000000": the sign of a rounding-level value is noise
        "0.000000".to_string()
    } else if x.abs() >= 1e9 {
        format!("{x:.6e}")
    } else {
        format!("{x:.6}")
    }
}

/// A measured figure of a message to 3 significant digits: fixed point
/// from 1e-3 to 1e6, else scientific (`5.99e-6`, `109`, `0.0123`).
pub(super) fn fmt_sig(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !a.is_finite() {
        format!("{x}")
    } else if (1e-3..1e6).contains(&a) {
        let decimals = (2 - libm::floor(libm::log10(a)) as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.2e}")
    }
}

pub(super) fn fmt_c(z: &C64) -> String {
    if z.im == 0.0 {
        fmt_num(z.re)
    } else {
        format!(
            "{} {} {}j",
            fmt_num(z.re),
            if z.im < 0.0 { "-" } else { "+" },
            fmt_num(z.im.abs())
        )
    }
}

/// What to change when (26), (33) or (38) fails, or pole placement does.
/// All hold for every axis with finite positive drive data in exact
/// arithmetic (docs/design.md), so a failure is numerical: the axis data
/// span too many decades for the rank decisions (RANK_TOL = 1e-10).
pub(super) fn numeric_hint(name: &str, model: &AxisModel) -> String {
    let p = model.params;
    format!(
        "the axis model spans too many decades for a numerical design (K/M0 = {:.3e}, K/J = {:.3e}, D/J = {:.3e}, 1/T = {:.3e}, G/T = {:.3e} with M0 = {:.3e}); check the units and magnitudes of `{name}`'s stiffness, motor_inertia, motor_damping, time_constant, gain and of the link masses it moves (or `m0`)",
        p.k / p.m0,
        p.k / p.j,
        p.d / p.j,
        1.0 / p.t,
        p.g / p.t,
        p.m0
    )
}

pub(super) fn fmt_modes(v: &[C64]) -> String {
    v.iter().map(fmt_c).collect::<Vec<_>>().join(", ")
}

pub(super) fn row(
    axis: &str,
    variant: Variant,
    condition: &str,
    holds: bool,
    fatal_kind: bool,
    detail: String,
) -> Check {
    Check {
        axis: Some(axis.to_string()),
        variant: Some(variant),
        condition: condition.to_string(),
        holds,
        fatal: fatal_kind && !holds,
        detail,
    }
}

/// The CHECK rows of one axis.
pub(super) fn axis_check_rows(name: &str, out: &AxisOutcome) -> Vec<Check> {
    let c = &out.checks;
    let ind = Variant::Independent;
    let mut rows = Vec::new();
    rows.push(row(
        name,
        ind,
        "(11)",
        c.ranks.holds(),
        true,
        format!(
            "rank N = {} = p, rank B = {} = r, rank C = {} = m",
            c.ranks.n.0, c.ranks.b.0, c.ranks.c.0
        ),
    ));
    rows.push(row(
        name,
        ind,
        "(13)",
        c.matching.holds(),
        false,
        if c.matching.holds() {
            format!("rank B = rank [B N] = {}", c.matching.left)
        } else {
            format!(
                "rank B = {} < rank [B N] = {} (informational): the coupling n enters at the link, not at the motor input, as for every elastic joint; no direct counteraction (14) exists, which is why the observer-based designs of Sections 4 and 5 are used",
                c.matching.left, c.matching.right
            )
        },
    ));
    let r22 = &c.reverse_linearization;
    let rl_detail = if r22.holds() {
        let zeros = if r22.zeros_plain.is_empty() {
            "no finite invariant zeros".to_string()
        } else {
            format!("common invariant zeros {}", fmt_modes(&r22.zeros_plain))
        };
        if out.reverse.is_some() {
            format!(
                "normal ranks {} = {}, {zeros}: the reverse-linearization variant (Section 4.1) is offered",
                r22.normal_rank_plain, r22.normal_rank_extended
            )
        } else {
            format!(
                "normal ranks {} = {}, {zeros}, but its observer on (A, B; 0, 0) is not observable or K_x is missing: the reverse-linearization variant is not offered",
                r22.normal_rank_plain, r22.normal_rank_extended
            )
        }
    } else {
        match r22.mismatch {
            Some((s, a, b)) => format!(
                "axis {name}: the reverse-linearization variant is not available: (22) rank {a} < {b} at s = {} (an invariant zero from u to y that the nonlinearity input does not share)",
                fmt_c(&s)
            ),
            None => format!(
                "axis {name}: the reverse-linearization variant is not available: (22) normal rank {} < {}",
                r22.normal_rank_plain, r22.normal_rank_extended
            ),
        }
    };
    rows.push(row(
        name,
        Variant::ReverseLinearization,
        "(22)",
        r22.holds(),
        false,
        rl_detail,
    ));
    let o = &c.observability;
    rows.push(row(
        name,
        ind,
        "(26)",
        o.holds(),
        true,
        if o.holds() {
            format!("the extended system (A, N H; 0, W) is observable from y: rank {} = n + s", o.n)
        } else {
            format!(
                "axis {name}: the PI observer cannot estimate the coupling n from the measurement: (26) rank {} < {}; unobservable modes {}; {}",
                o.controllable,
                o.n,
                fmt_modes(&o.uncontrollable_modes),
                numeric_failure("(26)", name, &out.model)
            )
        },
    ));
    rows.push(row(
        name,
        ind,
        "(28)",
        c.ranks.c.1 >= c.ranks.n.1,
        true,
        format!(
            "{} measurement(s) >= {} nonlinearity input(s)",
            c.ranks.c.1, c.ranks.n.1
        ),
    ));
    rows.push(row(
        name,
        ind,
        "(30)",
        c.cn_zero,
        false,
        if c.cn_zero {
            "C N = 0 (a displacement measurement): the high-gain convergence result for the estimate (27) applies".into()
        } else {
            "C N != 0 (informational): no high-gain convergence guarantee for the estimate (27)".into()
        },
    ));
    let s = &c.controllability;
    rows.push(row(
        name,
        ind,
        "(33)",
        s.holds(),
        true,
        if s.holds() {
            format!("(A, B) is controllable: rank {} = n", s.n)
        } else {
            format!(
                "axis {name}: the state feedback K_x cannot place all poles: (33) rank {} < {}; uncontrollable modes {}; {}",
                s.controllable,
                s.n,
                fmt_modes(&s.uncontrollable_modes),
                numeric_failure("(33)", name, &out.model)
            )
        },
    ));
    let k = &c.compensability;
    rows.push(row(
        name,
        ind,
        "(38)",
        k.holds(),
        true,
        if k.holds() {
            format!("rank [A B; F G] = rank [A B N; F G 0] = {}", k.left)
        } else {
            format!(
                "axis {name}: the nonlinearity cannot be compensated: (38) rank {} < {}; {}",
                k.left,
                k.right,
                numeric_failure("(38)", name, &out.model)
            )
        },
    ));
    rows
}

/// What to change when the coupled check fails: `advice`, the changes
/// computed at the worst sample ([`super::advice`]), then a shorter sample
/// time where a joint's resonance is beyond what the defaults can follow
/// (they are capped at |s| Ts = 0.5), and `tune`.
pub(super) fn coupled_hint(
    models: &[(usize, AxisModel)],
    ts: f64,
    names: &[&str],
    advice: &str,
) -> String {
    let mut parts: Vec<String> = Vec::new();
    if !advice.is_empty() {
        parts.push(advice.to_string());
    }
    for (i, m) in models {
        let w = m.resonance();
        if w * ts > DEFAULT_MAX_POLE_TS {
            parts.push(format!(
                "joint `{}` resonates at sqrt(K (1/M0 + 1/J)) = {w:.1} rad/s, too fast for Ts = {ts} s (w Ts = {:.3} > {DEFAULT_MAX_POLE_TS}): shorten `design.sample_time` or check its stiffness and inertias",
                names.get(*i).copied().unwrap_or("?"),
                w * ts
            ));
        }
    }
    parts.push("`jointgen tune` searches for a stable tuning".into());
    parts.join("; ")
}

/// A workspace sample as `shoulder = 0.1234, elbow = -1.5708`.
pub(super) fn sample_text(sample: &[f64], names: &[&str]) -> String {
    sample
        .iter()
        .zip(names)
        .map(|(v, n)| format!("{n} = {v:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

pub(super) fn coupled_detail(
    res: &coupled::CoupledResult,
    stable: bool,
    names: &[&str],
    hint: &str,
) -> String {
    let q = sample_text(&res.worst_sample, names);
    let delay = if res.delay > 0.0 {
        format!(", computation delay {} s", fmt_num(res.delay))
    } else {
        String::new()
    };
    if stable {
        format!(
            "largest spectral radius of the sampled loop {:.6} < 1 at {q} (sample {} of {}{delay}): stable on the linearised full model",
            res.spectral_radius, res.worst_index, res.samples
        )
    } else {
        format!(
            "the independent controllers destabilise each other through the couplings: spectral radius {} >= 1 at {q} (sample {} of {}{delay}); {hint}",
            fmt_num(res.spectral_radius),
            res.worst_index,
            res.samples
        )
    }
}
