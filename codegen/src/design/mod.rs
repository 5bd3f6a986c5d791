//! Linear design of Sections 4 and 5 of the paper: the structural checks,
//! the per-axis independent-joint controller (K_x, the PI observer, the
//! reference observer, K_w from the regulator equations), its sampled-time
//! form, the reverse-linearization variant, the exact-linearization gains
//! and the coupled check on the full linearised model.
//!
//! Entry point: [`design`]. Everything here is a pure function of the
//! validated [`Robot`] and the [`WorkspaceFacts`] of the dynamics stage; no
//! IO, no Rust source. The user documentation (methods, defaults,
//! tolerances, the (57) finding, determinism) is `docs/design.md`.
//!
//! # Defaults
//! With `w_i = sqrt(K (1/M0 + 1/J))` the resonance of axis i and Ts the
//! sample time, every default pole set is a Butterworth pattern
//! ([`PoleSet::butterworth`]) of radius
//! - K_x (5 poles): `0.4 w_i` ([`DEFAULT_CONTROLLER_FACTOR`]),
//! - PI observer (6): `5 w_i` (12.5x the controller),
//! - reference observer (6): `1.0 w_i` (2.5x the controller),
//!
//! each capped at `0.5 / Ts` (so |s| Ts <= 0.5); exact linearization (5 per
//! joint): radius `min(w_i, 0.1 / Ts)`. M0 defaults to
//! [`WorkspaceFacts::m0_workspace`]. The PI observer is deliberately much
//! faster than the "3x the controller" of the reference data: with a
//! mass mismatch M_ii(q) != M0 of -30 % .. +100 % a single axis closed with
//! an observer near the resonance (1.2 w_i) is unstable, with 5 w_i it is
//! stable (measured; `docs/design.md`, "Defaults"). Any pole with |s| Ts > pi/2 is an input
//! error: the sample rate cannot realise it.
//!
//! # Sampled time
//! The controller runs at Ts with a zero-order hold on u and no computation
//! delay: at step k the observers predict with the u applied at k-1,
//! correct with the measurement of step k, and `u_k` uses these corrected
//! estimates. K_x and K_w are designed in continuous time (the paper's
//! design); the observers are discrete current estimators with poles
//! `exp(s Ts)`.

pub mod axis;
pub mod care;
pub mod checks;
pub mod coupled;
pub mod dense;
pub mod place;
pub mod poles;
pub mod regulator;
pub mod report;
pub mod spectral;
pub mod tune;
pub mod zoh;

use std::f64::consts::FRAC_PI_2;

pub use care::{CareSolution, solve_care};
pub use place::{place_observer, place_observer_discrete, place_poles};
pub use poles::PoleSet;
pub use regulator::{solve_regulator_equations, solve_regulator_equations_static};
pub use report::{
    AxisGains, AxisReport, Check, ControllerKind, CoupledReport, Design, DiscreteReport,
    ExactLinearizationReport, MeasuredSide, ReverseGains, ReverseReport, Variant, render_checks,
};
pub use tune::{PlantVariant, Tuning, VariantRadius, tune, tune_robust};

use self::axis::{AxisModel, AxisOutcome, AxisSpec, KxDesign, SampledController, design_axis};
use self::coupled::{JointDrive, coupled_check, mass_matrix_check};
use self::dense::Mat;
use self::poles::PoleError;
use self::spectral::C64;
use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::dynamics::WorkspaceFacts;
use crate::error::Error;
use crate::robot::{
    AxisSettings, ControllerSpec, CoupledCheckMode, Measured, Origin, PoleSpec, Robot, Setting,
};

/// Default K_x Butterworth radius over the axis resonance.
pub const DEFAULT_CONTROLLER_FACTOR: f64 = 0.4;
/// Default PI-observer radius over the axis resonance (12.5x the controller;
/// see the module docs for why not 3x).
pub const DEFAULT_OBSERVER_FACTOR: f64 = 5.0;
/// Default reference-observer radius over the axis resonance (2.5x the controller).
pub const DEFAULT_REFERENCE_FACTOR: f64 = 1.0;
/// Defaults are capped so that |s| Ts <= this.
pub const DEFAULT_MAX_POLE_TS: f64 = 0.5;
/// Default exact-linearization radius cap, as |s| Ts.
pub const EXACT_LINEARIZATION_MAX_POLE_TS: f64 = 0.1;
/// Any pole with |s| Ts above this is an input error.
pub const MAX_POLE_TS: f64 = FRAC_PI_2;

/// The linear design of every axis, the exact-linearization gains, the
/// checks and the coupled check. `Err` only for input errors
/// ([`Error::Invalid`]: a setting the design cannot realise, or data that
/// is not physical); failed design conditions are rows of
/// [`Design::checks`], and [`Design::fatal`] turns them into an error.
pub fn design(robot: &Robot, facts: &WorkspaceFacts) -> Result<Design, Error> {
    let mut errs: Vec<Diagnostic> = Vec::new();
    let file = robot.description.clone();
    let ts = robot.design.sample_time;
    if !(ts.is_finite() && ts > 0.0) {
        let d = match &robot.design.sample_time_at {
            Some(o) => at(
                o,
                format!("sample time must be a positive number of seconds, found {ts}"),
            ),
            None => Diagnostic::new(
                &file,
                "design.sample_time",
                format!("sample time must be positive, found {ts}"),
            ),
        };
        return Err(Error::invalid(d));
    }
    let default_axis = AxisSettings::default();
    let mut models = Vec::new();
    let mut specs = Vec::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        let st = robot
            .design
            .independent
            .axes
            .get(i)
            .unwrap_or(&default_axis);
        let dr = joint.drive;
        let mut ok = true;
        for (name, v, positive) in [
            ("stiffness", dr.stiffness, true),
            ("motor_inertia", dr.motor_inertia, true),
            ("motor_damping", dr.motor_damping, false),
            ("time_constant", dr.time_constant, true),
            ("gain", dr.gain, true),
        ] {
            if !(v.is_finite() && (v > 0.0 || (!positive && v == 0.0))) {
                let need = if positive { "positive" } else { "non-negative" };
                errs.push(Diagnostic::new(
                    &file,
                    format!("drive.{}.{name}", joint.name),
                    format!("must be {need} and finite, found {v}"),
                ));
                ok = false;
            }
        }
        let m0 = match &st.m0 {
            Some(s) => {
                if !(s.value.is_finite() && s.value > 0.0) {
                    errs.push(at(
                        &s.at,
                        format!(
                            "m0 of joint `{}` must be positive, found {}",
                            joint.name, s.value
                        ),
                    ));
                    ok = false;
                }
                s.value
            }
            None => match facts.m0_workspace.get(i) {
                Some(&v) if v.is_finite() && v > 0.0 => v,
                other => {
                    errs.push(Diagnostic::new(
                        &file,
                        format!("design.independent.joint.{}.m0", joint.name),
                        format!(
                            "no usable workspace mean of M_ii for joint `{}` (found {:?}): give m0 explicitly",
                            joint.name, other
                        ),
                    ));
                    ok = false;
                    1.0
                }
            },
        };
        if !ok {
            continue;
        }
        let model = AxisModel::from_drive(m0, &dr);
        let w = model.resonance();
        let cap = DEFAULT_MAX_POLE_TS / ts;
        let field = |key: &str| format!("design.independent.joint.{}.{key} (default)", joint.name);
        let kx = match &st.controller {
            None => resolve(
                None,
                5,
                (DEFAULT_CONTROLLER_FACTOR * w).min(cap),
                ts,
                &file,
                &field("controller_poles"),
                &mut errs,
            )
            .map(KxDesign::Place),
            Some(s) => match &s.value {
                ControllerSpec::Place(p) => {
                    resolve(Some((p, &s.at)), 5, 0.0, ts, &file, "", &mut errs).map(KxDesign::Place)
                }
                ControllerSpec::Lqr { q, r } => {
                    if q.iter().any(|x| !(x.is_finite() && *x >= 0.0))
                        || !(r.is_finite() && *r > 0.0)
                    {
                        errs.push(at(
                            &s.at,
                            format!(
                                "lqr weights must be q >= 0 and r > 0, found q = {q:?}, r = {r}"
                            ),
                        ));
                        None
                    } else {
                        Some(KxDesign::Lqr { q: *q, r: *r })
                    }
                }
            },
        };
        let observer = resolve(
            st.observer_poles.as_ref().map(|s| (&s.value, &s.at)),
            6,
            (DEFAULT_OBSERVER_FACTOR * w).min(cap),
            ts,
            &file,
            &field("observer_poles"),
            &mut errs,
        );
        let reference = resolve(
            st.reference_poles.as_ref().map(|s| (&s.value, &s.at)),
            6,
            (DEFAULT_REFERENCE_FACTOR * w).min(cap),
            ts,
            &file,
            &field("reference_poles"),
            &mut errs,
        );
        if let (Some(kx), Some(observer), Some(reference)) = (kx, observer, reference) {
            models.push((i, model));
            specs.push(AxisSpec {
                kx,
                observer,
                reference,
                ts,
            });
        }
    }
    // Exact-linearization poles.
    let mut el_poles = Vec::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        let given = robot
            .design
            .exact_linearization
            .poles
            .get(i)
            .and_then(Option::as_ref);
        let w = models
            .iter()
            .find(|(k, _)| *k == i)
            .map_or(1.0, |(_, m)| m.resonance());
        let field = format!(
            "design.exact_linearization.joint.{}.poles (default)",
            joint.name
        );
        let p = resolve(
            given.map(|s: &Setting<PoleSpec>| (&s.value, &s.at)),
            5,
            w.min(EXACT_LINEARIZATION_MAX_POLE_TS / ts),
            ts,
            &file,
            &field,
            &mut errs,
        );
        el_poles.push(p);
    }
    if !errs.is_empty() {
        return Err(Error::Invalid(Diagnostics(errs)));
    }

    // Per-axis designs.
    let mut outcomes: Vec<AxisOutcome> = Vec::new();
    for ((i, model), spec) in models.iter().zip(&specs) {
        let joint = &robot.joints[*i];
        let st = robot
            .design
            .independent
            .axes
            .get(*i)
            .unwrap_or(&default_axis);
        match design_axis(model, spec) {
            Ok(out) => {
                if let (Some(c), Some(kx)) = (&st.controller, &out.kx)
                    && matches!(spec.kx, KxDesign::Lqr { .. })
                {
                    let fastest = spectral::eigenvalues(&model.a().sub(&model.b().mul(kx)))
                        .unwrap_or_default()
                        .iter()
                        .fold(0.0f64, |m, z| m.max(libm::hypot(z.re, z.im)));
                    if fastest * ts > MAX_POLE_TS {
                        errs.push(at(
                            &c.at,
                            format!(
                                "the lqr design of joint `{}` puts a closed-loop pole at |s| = {fastest:.4} rad/s, |s| Ts = {:.3} > pi/2: the sample rate cannot realise it; lower the weights or the sample time",
                                joint.name,
                                fastest * ts
                            ),
                        ));
                    }
                }
                outcomes.push(out);
            }
            Err(e) => {
                let msg = match e {
                    axis::AxisError::Lqr(c) => format!("joint `{}`: {c}", joint.name),
                    axis::AxisError::Place(p) => format!(
                        "joint `{}`: K_x pole placement failed: {p}; (A, B) is controllable for every axis with finite positive drive data, so this failure is numerical: {}",
                        joint.name,
                        numeric_hint(&joint.name, model)
                    ),
                };
                match &st.controller {
                    Some(c) => errs.push(at(&c.at, msg)),
                    None => errs.push(Diagnostic::new(&file, "design.independent", msg)),
                }
            }
        }
    }
    if !errs.is_empty() {
        return Err(Error::Invalid(Diagnostics(errs)));
    }

    let names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    let mut checks = Vec::new();
    for (out, (i, _)) in outcomes.iter().zip(&models) {
        if !out.checks.ranks.holds() {
            // (11) fails only for degenerate data, which validation excludes;
            // still an input error when it happens.
            return Err(Error::invalid(Diagnostic::new(
                &file,
                format!("drive.{}", names[*i]),
                format!("(11) fails: ranks of N, B, C are {:?}", out.checks.ranks),
            )));
        }
        checks.extend(axis_check_rows(names[*i], out));
        checks.extend(incomplete_axis_row(names[*i], out, ts));
    }

    // Mass matrix.
    let mut warnings = Vec::new();
    match mass_matrix_check(facts) {
        Ok(()) => checks.push(Check {
            axis: None,
            variant: None,
            condition: "mass_matrix".into(),
            holds: true,
            fatal: false,
            detail: format!("M(q) is positive definite at all {} workspace samples", facts.mass_matrices.len()),
        }),
        Err((s, bad)) => checks.push(Check {
            axis: None,
            variant: None,
            condition: "mass_matrix".into(),
            holds: false,
            fatal: true,
            detail: format!(
                "M(q) is not positive definite at q = {:?} (sample {s}): the columns of joint(s) {} degenerate (a joint that moves no mass, or dependent axes)",
                facts.samples.get(s).cloned().unwrap_or_default(),
                bad.iter().map(|&k| format!("`{}`", names.get(k).copied().unwrap_or("?"))).collect::<Vec<_>>().join(", ")
            ),
        }),
    }

    // Coupled check.
    let drives: Vec<JointDrive> = models
        .iter()
        .map(|(_, m)| JointDrive {
            k: m.params.k,
            j: m.params.j,
            d: m.params.d,
            t: m.params.t,
            g: m.params.g,
            measured: m.measured,
        })
        .collect();
    let independent: Option<Vec<SampledController>> =
        outcomes.iter().map(independent_controller).collect();
    let mode = robot.design.independent.coupled_check;
    let mut coupled_report = CoupledReport {
        spectral_radius: None,
        worst_sample: None,
    };
    match independent {
        Some(ctrls) if !facts.mass_matrices.is_empty() && ctrls.len() == robot.dof() => {
            match coupled_check(facts, &drives, &ctrls, ts) {
                Some(res) => {
                    let stable = res.spectral_radius < 1.0;
                    let detail = coupled_detail(&res, stable, &names, &coupled_hint(&models, ts, &names));
                    if !stable && mode == CoupledCheckMode::Warn {
                        warnings.push(Diagnostic::new(
                            &file,
                            "design.independent.coupled_check",
                            format!(
                                "WARNING: the independent-joint controllers are UNSTABLE on the linearised full model (coupled_check = \"warn\"): {detail}"
                            ),
                        ));
                    }
                    checks.push(Check {
                        axis: None,
                        variant: Some(Variant::Independent),
                        condition: "coupled".into(),
                        holds: stable,
                        fatal: !stable && mode == CoupledCheckMode::Error,
                        detail,
                    });
                    coupled_report = CoupledReport {
                        spectral_radius: Some(res.spectral_radius),
                        worst_sample: Some(res.worst_sample.clone()),
                    };
                }
                None => checks.push(Check {
                    axis: None,
                    variant: Some(Variant::Independent),
                    condition: "coupled".into(),
                    holds: false,
                    fatal: mode == CoupledCheckMode::Error,
                    detail: "the linearised full model could not be evaluated at every workspace sample (singular M(q), non-finite gravity or friction terms: check gravity and the mass properties, or no eigenvalues)".into(),
                }),
            }
        }
        Some(_) => checks.push(Check {
            axis: None,
            variant: Some(Variant::Independent),
            condition: "coupled".into(),
            holds: false,
            fatal: false,
            detail: "not evaluated: the dynamics stage supplied no workspace samples".into(),
        }),
        None => checks.push(Check {
            axis: None,
            variant: Some(Variant::Independent),
            condition: "coupled".into(),
            holds: false,
            fatal: false,
            detail: "not evaluated: an axis has no complete controller (see its failed checks)".into(),
        }),
    }
    // The reverse-linearization variant's coupled stability (informational).
    let reverse: Option<Vec<SampledController>> = outcomes.iter().map(reverse_controller).collect();
    if let Some(ctrls) = reverse
        && ctrls.len() == robot.dof()
        && !facts.mass_matrices.is_empty()
        && let Some(res) = coupled_check(facts, &drives, &ctrls, ts)
    {
        let stable = res.spectral_radius < 1.0;
        checks.push(Check {
            axis: None,
            variant: Some(Variant::ReverseLinearization),
            condition: "coupled".into(),
            holds: stable,
            fatal: false,
            detail: coupled_detail(&res, stable, &names, &coupled_hint(&models, ts, &names)),
        });
    }

    // Exact linearization gains.
    let el: Vec<PoleSet> = el_poles.into_iter().flatten().collect();
    let exact_linearization = ExactLinearizationReport {
        k: el
            .iter()
            .map(|p| {
                let c = p.char_poly();
                [c[0], c[1], c[2], c[3], c[4]]
            })
            .collect(),
        poles: el.iter().map(PoleSet::to_list).collect(),
    };

    let axes = outcomes
        .iter()
        .zip(&models)
        .zip(&specs)
        .map(|((out, (i, _)), spec)| axis_report(names[*i], out, spec))
        .collect();
    let gains = outcomes.iter().map(axis_gains).collect();
    Ok(Design {
        axes,
        exact_linearization,
        coupled: coupled_report,
        checks,
        description: file,
        warnings,
        gains,
    })
}

fn at(o: &Origin, message: String) -> Diagnostic {
    Diagnostic {
        file: o.file.clone(),
        position: o.position,
        field: o.field.clone(),
        message,
    }
}

/// A pole set from a setting (validated) or the Butterworth default of
/// `default_radius`; checks |s| Ts <= pi/2.
fn resolve(
    given: Option<(&PoleSpec, &Origin)>,
    order: usize,
    default_radius: f64,
    ts: f64,
    file: &std::path::Path,
    default_field: &str,
    errs: &mut Vec<Diagnostic>,
) -> Option<PoleSet> {
    let here = |msg: String| match given {
        Some((_, o)) => at(o, msg),
        None => Diagnostic::new(file, default_field, msg),
    };
    let set: Result<PoleSet, PoleError> = match given {
        Some((PoleSpec::Butterworth { radius }, _)) => PoleSet::butterworth(order, *radius),
        Some((PoleSpec::List(list), _)) => PoleSet::from_list(list, order),
        None => PoleSet::butterworth(order, default_radius),
    };
    match set {
        Err(e) => {
            errs.push(here(e.to_string()));
            None
        }
        Ok(p) => {
            let worst = p
                .to_list()
                .into_iter()
                .max_by(|a, b| libm::hypot(a[0], a[1]).total_cmp(&libm::hypot(b[0], b[1])));
            if let Some(w) = worst {
                let sts = libm::hypot(w[0], w[1]) * ts;
                if sts > MAX_POLE_TS {
                    errs.push(here(format!(
                        "pole [{}, {}] has |s| Ts = {} > pi/2 at Ts = {ts} s: the sample rate cannot realise it (|s| must stay below {:.1} rad/s); use slower poles or a shorter sample time",
                        plain(w[0]),
                        plain(w[1]),
                        if sts >= 1e9 { format!("{sts:.3e}") } else { format!("{sts:.3}") },
                        MAX_POLE_TS / ts
                    )));
                    return None;
                }
            }
            Some(p)
        }
    }
}

/// A fatal row for an axis whose fatal checks all hold but whose
/// controller is still incomplete, because a later numerical step failed
/// (a sample time so long that Phi_e is singular, regulator equations
/// singular to working precision). Without it the design passed and
/// `generate` stopped with an internal error.
fn incomplete_axis_row(name: &str, out: &AxisOutcome, ts: f64) -> Option<Check> {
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
fn numeric_failure(condition: &str, name: &str, model: &AxisModel) -> String {
    format!(
        "{condition} holds for every axis with finite positive drive data, so this failure is numerical: {}",
        numeric_hint(name, model)
    )
}

/// A number as given, shortest round-trip, with an exponent outside
/// 1e-9..1e16 (`{x}` writes 1e300 as 301 digits).
fn plain(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-9..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// A number of a message: fixed six decimals, or scientific notation from
/// 1e9 up (a mode of 1e300 printed 300 digits).
fn fmt_num(x: f64) -> String {
    if x.abs() < 5e-7 {
        // no "-0.000000": the sign of a rounding-level value is noise
        "0.000000".to_string()
    } else if x.abs() >= 1e9 {
        format!("{x:.6e}")
    } else {
        format!("{x:.6}")
    }
}

fn fmt_c(z: &C64) -> String {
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
fn numeric_hint(name: &str, model: &AxisModel) -> String {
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

fn fmt_modes(v: &[C64]) -> String {
    v.iter().map(fmt_c).collect::<Vec<_>>().join(", ")
}

fn row(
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
fn axis_check_rows(name: &str, out: &AxisOutcome) -> Vec<Check> {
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

/// What to change when the coupled check fails: observer speeds that
/// differ between joints (several joints), a slower observer (one joint),
/// and a shorter sample time where a joint's resonance is beyond what the
/// defaults can follow (they are capped at |s| Ts = 0.5).
fn coupled_hint(models: &[(usize, AxisModel)], ts: f64, names: &[&str]) -> String {
    let mut hint = if models.len() > 1 {
        "make the observer speeds differ between joints (2.5-10x) or slow them down".to_string()
    } else {
        "with one joint the coupling is the linearised gravity and friction of h(q, q'): slow the PI observer down (`observer_poles`) or make K_x faster (`controller_poles`)".to_string()
    };
    for (i, m) in models {
        let w = m.resonance();
        if w * ts > DEFAULT_MAX_POLE_TS {
            hint.push_str(&format!(
                "; joint `{}` resonates at sqrt(K (1/M0 + 1/J)) = {w:.1} rad/s, too fast for Ts = {ts} s (w Ts = {:.3} > {DEFAULT_MAX_POLE_TS}): shorten `design.sample_time` or check its stiffness and inertias",
                names.get(*i).copied().unwrap_or("?"),
                w * ts
            ));
        }
    }
    hint.push_str("; `jointgen tune` searches for a stable tuning");
    hint
}

fn coupled_detail(
    res: &coupled::CoupledResult,
    stable: bool,
    names: &[&str],
    hint: &str,
) -> String {
    let q = res
        .worst_sample
        .iter()
        .zip(names)
        .map(|(v, n)| format!("{n} = {v:.4}"))
        .collect::<Vec<_>>()
        .join(", ");
    if stable {
        format!(
            "largest spectral radius of the sampled loop {:.6} < 1 at {q} (sample {} of {}): stable on the linearised full model",
            res.spectral_radius, res.worst_index, res.samples
        )
    } else {
        format!(
            "the independent controllers destabilise each other through the couplings: spectral radius {} >= 1 at {q} (sample {} of {}); {hint}",
            fmt_num(res.spectral_radius),
            res.worst_index,
            res.samples
        )
    }
}

fn independent_controller(out: &AxisOutcome) -> Option<SampledController> {
    let kx = out.kx.as_ref()?;
    let kw1 = out.kw1()?;
    let le = out.discrete.le.as_ref()?;
    let (_, _, ce) = axis::extended_plant(&out.model);
    Some(SampledController {
        phi_e: out.discrete.phi_e.clone(),
        gamma_e: out.discrete.gamma_e.clone(),
        le: le.clone(),
        ce,
        ke: Mat::blocks(&[&[Some(kx), Some(&Mat::row(&[kw1]))]]),
    })
}

fn reverse_controller(out: &AxisOutcome) -> Option<SampledController> {
    let r = out.reverse.as_ref()?;
    let (_, _, ce) = axis::reverse_plant(&out.model);
    Some(SampledController {
        phi_e: r.phi_e.clone(),
        gamma_e: r.gamma_e.clone(),
        le: r.le.clone(),
        ce,
        ke: Mat::blocks(&[&[Some(&r.kx), Some(&Mat::row(&[1.0]))]]),
    })
}

fn pairs(v: &[C64]) -> Vec<[f64; 2]> {
    v.iter().map(|z| [z.re, z.im]).collect()
}

fn axis_report(name: &str, out: &AxisOutcome, spec: &AxisSpec) -> AxisReport {
    let m = &out.model;
    let d = &out.discrete;
    AxisReport {
        joint: name.to_string(),
        M0: m.params.m0,
        measured: match m.measured {
            Measured::Link => MeasuredSide::Link,
            Measured::Motor => MeasuredSide::Motor,
        },
        A: m.a().to_rows(),
        B: m.b().to_rows(),
        N: m.n().to_rows(),
        C: m.c().to_rows(),
        controller: match spec.kx {
            KxDesign::Place(_) => ControllerKind::Place,
            KxDesign::Lqr { .. } => ControllerKind::Lqr,
        },
        Kx: out.kx.as_ref().map(Mat::to_rows),
        Lx: out.l.as_ref().map(|l| l.block(0, 0, 5, 1).to_rows()),
        Lw: out.l.as_ref().map(|l| l.block(5, 0, 1, 1).to_rows()),
        Lw2: out.lw2.to_rows(),
        Kw1: out.kw1().map(|k| vec![vec![k]]),
        Kw2: out.kw2().map(|k| k.to_rows()),
        X: out.regulator.as_ref().map(|r| r.x.to_rows()),
        discrete: DiscreteReport {
            Ts: d.ts,
            Phi: d.phi.to_rows(),
            Gamma: d.gamma.to_rows(),
            Phi_e: d.phi_e.to_rows(),
            Gamma_e: d.gamma_e.to_rows(),
            Le: d.le.as_ref().map(Mat::to_rows),
            Phi_r: d.phi_r.to_rows(),
            Lr: d.lr.to_rows(),
        },
        eig41: out.eig41.as_deref().map(pairs),
        eig41_discrete: out.eig41_discrete.as_deref().map(pairs),
        reverse_linearization: out.reverse.as_ref().map(|r| ReverseReport {
            L: r.l.to_rows(),
            Kx: r.kx.to_rows(),
        }),
    }
}

fn arr<const N: usize>(m: &Mat) -> [f64; N] {
    let mut out = [0.0; N];
    for (o, v) in out.iter_mut().zip(m.as_slice()) {
        *o = *v;
    }
    out
}

fn arr2<const R: usize, const C: usize>(m: &Mat) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for (i, r) in out.iter_mut().enumerate() {
        for (j, v) in r.iter_mut().enumerate() {
            *v = m[(i, j)];
        }
    }
    out
}

fn axis_gains(out: &AxisOutcome) -> Option<AxisGains> {
    let kx = out.kx.as_ref()?;
    let reg = out.regulator.as_ref()?;
    let le = out.discrete.le.as_ref()?;
    let kw2 = reg.kw.block(0, 1, 1, 6);
    let all_finite = [kx, &reg.kw, &reg.x, le, &out.discrete.lr]
        .iter()
        .all(|m| m.is_finite());
    if !all_finite {
        return None;
    }
    Some(AxisGains {
        ts: out.discrete.ts,
        c: arr(&out.model.c()),
        kx: arr(kx),
        kw1: reg.kw[(0, 0)],
        kw2: arr(&kw2),
        x: arr2(&reg.x),
        phi_e: arr2(&out.discrete.phi_e),
        gamma_e: arr(&out.discrete.gamma_e),
        le: arr(le),
        phi_r: arr2(&out.discrete.phi_r),
        lr: arr(&out.discrete.lr),
        reverse: out.reverse.as_ref().map(|r| ReverseGains {
            kx: arr(&r.kx),
            kw2: arr(&kw2),
            l: arr(&r.l),
            phi_e: arr2(&r.phi_e),
            gamma_e: arr(&r.gamma_e),
            le: arr(&r.le),
        }),
    })
}
