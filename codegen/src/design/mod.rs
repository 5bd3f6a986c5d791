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

mod advice;
pub(crate) mod axis;
pub(crate) mod care;
pub(crate) mod checks;
pub(crate) mod coupled;
#[cfg(test)]
mod coupling_study;
pub(crate) mod dense;
#[cfg(test)]
mod el_disturbance_study;
pub(crate) mod el_loop;
#[cfg(test)]
mod el_study;
pub(crate) mod estimator;
mod gains;
pub(crate) mod noise;
pub(crate) mod place;
pub(crate) mod poles;
pub(crate) mod regulator;
mod report;
mod robust;
mod rows;
mod settings;
pub(crate) mod spectral;
mod tune;
pub(crate) mod zoh;

use std::f64::consts::FRAC_PI_2;

// The public API of the stage: the design entry point and its report, and
// the linear-design building blocks (pole placement, CARE, regulator
// equations, ZOH, rank tests, the coupled check) that tests and users
// check against reference data. The modules themselves are private.
pub use axis::{
    AxisChecks, AxisDelay, AxisDiscrete, AxisError, AxisModel, AxisOutcome, AxisSpec,
    ControllerDelay, KalmanObserver, KxDesign, ReverseLinearization, SampledController,
    axis_checks, axis_regulator, axis_regulator_discrete, closed_loop_41, design_axis, design_kx,
    design_kx_discrete, extended_plant, h2, reverse_plant, sampled_loop, w2,
};
pub use care::{CareError, CareSolution, care_residual, solve_care, solve_lyapunov};
pub use checks::{
    Condition22, RANK_TOL, RankPair, Ranks11, Staircase, compensability, controllability,
    extended_observability, invariant_zeros, matching_condition, numerical_rank, observability,
    reverse_linearization_condition, structural_ranks, transfer_normal_rank,
};
pub use coupled::{
    CoupledResult, JointDrive, LoopVariant, SAME_FEEDBACK_TOLERANCE, SAME_RADIUS_TOLERANCE,
    SampledPlant, Sampling, coupled_check, coupled_check_variants, coupled_checks,
    linearised_model, mass_matrix_check, same_feedback, sample_radii_of_variants, sample_radius,
    zoh_phi_gamma, zoh_phi_gamma_with,
};
pub use dense::{Lu, Mat, balance};
pub use estimator::{EstimatorGain, EstimatorNoise, estimator_gain, filter_riccati};
pub use noise::{MAX_DOUBLINGS, discrete_lyapunov, u_noise_rms};
pub use place::{PlaceError, place_observer, place_observer_discrete, place_poles};
pub use poles::{PoleError, PoleSet};
pub use regulator::{
    AxisParams, RegulatorError, RegulatorProblem, RegulatorSolution, closed_form_57_corrected,
    closed_form_57_printed,
};
pub use report::{
    AxisGains, AxisReport, Check, ControllerDomainReport, ControllerKind, CoupledReport,
    DelayGains, Design, DiscreteReport, ESTIMATOR_SIGNALS, EstimatedLoopReport, EstimatorReport,
    ExactLinearizationReport, MeasuredSide, ReverseGains, ReverseReport, RobustRadius, Variant,
    render_checks,
};
pub use spectral::{C64, eigenvalues, sort_eigenvalues, spectral_radius};
pub use tune::{
    AxisAlone, AxisTuning, Experiment, PlantVariant, Shape, StartReport, TUNE_MAX_POLE_TS, Tuning,
    VariantRadius, Vary, VaryFactor, plant_variants, tune, tune_robust, variant_flags,
    vary_variants,
};
pub use zoh::{Kernels, Zoh, expm, expm_with, zoh};

use self::gains::{axis_gains, axis_report};
use self::rows::{
    axis_check_rows, coupled_detail, coupled_hint, incomplete_axis_row, mass_matrix_row,
    numeric_hint,
};
use self::settings::{Resolved, at, resolve_settings};
use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::dynamics::WorkspaceFacts;
use crate::error::Error;
use crate::robot::{AxisSettings, ControllerDomain, CoupledCheckMode, Robot};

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
    design_with(robot, facts, Advice::Computed)
}

/// When a failed coupled check computes its advice ([`advice`]: every axis
/// redesigned with a few changes, each loop closed at the worst sample).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Advice {
    /// Always (`check`, `design`).
    Computed,
    /// Only where the failure is fatal: `generate` of a description with
    /// `coupled_check = "warn"` writes its module anyway, and its warning
    /// points to `jointgen check` for the computed changes instead of
    /// spending their cost (romeo_small: 0.13 s) on every build.
    WhereFatal,
}

/// [`design`] with the choice of [`Advice`].
pub fn design_with(robot: &Robot, facts: &WorkspaceFacts, advice: Advice) -> Result<Design, Error> {
    let _design = crate::timings::span(crate::timings::Phase::AxisDesign);
    let file = robot.description.clone();
    let ts = robot.design.sample_time;
    let Resolved {
        models,
        specs,
        el_poles,
    } = resolve_settings(robot, facts)?;
    let outcomes = design_axes(robot, &models, &specs)?;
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
    checks.push(mass_matrix_row(facts, &names));
    let mut warnings = Vec::new();
    let mut coupled = coupled_rows(
        robot,
        facts,
        (&models, &specs),
        &outcomes,
        (&mut checks, &mut warnings),
        advice,
    );
    coupled.robust = robust::robust_rows(robot, &models, &outcomes, (&mut checks, &mut warnings))?;

    // Exact linearization gains.
    let el: Vec<PoleSet> = el_poles.into_iter().flatten().collect();
    let k: Vec<[f64; 5]> = el
        .iter()
        .map(|p| {
            let c = p.char_poly();
            [c[0], c[1], c[2], c[3], c[4]]
        })
        .collect();
    let lookahead = robot.design.exact_linearization.lookahead * ts;
    let mut exact_linearization = ExactLinearizationReport {
        lookahead_flow: k
            .iter()
            .map(|k| el_loop::joint_chain_flow(k, lookahead))
            .collect(),
        k,
        poles: el.iter().map(PoleSet::to_list).collect(),
        estimator: estimator_reports(robot, &models, &mut checks),
        lookahead,
        coupled: None,
    };
    if advice == Advice::Computed && el.len() == robot.dof() && models.len() == robot.dof() {
        exact_linearization.coupled =
            estimated_loop_row(robot, facts, &models, &exact_linearization, &mut checks)?;
    }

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
        coupled,
        checks,
        description: file,
        warnings,
        gains,
    })
}

/// The design of every resolved axis; `Err` for a setting that turned out
/// unrealisable (an LQR design without a stabilising solution or with a
/// pole beyond the sample rate, a failed placement).
fn design_axes(
    robot: &Robot,
    models: &[(usize, AxisModel)],
    specs: &[AxisSpec],
) -> Result<Vec<AxisOutcome>, Error> {
    let file = &robot.description;
    let ts = robot.design.sample_time;
    let default_axis = AxisSettings::default();
    let mut errs = Vec::new();
    let mut outcomes: Vec<AxisOutcome> = Vec::new();
    for ((i, model), spec) in models.iter().zip(specs) {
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
                    let fastest = lqr_fastest_pole(model, kx, spec);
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
                    axis::AxisError::DiscreteLqr => format!(
                        "joint `{}`: the discrete Riccati equation of the lqr design (controller_domain = \"discrete\") has no stabilizing solution within {} doublings; check the weights",
                        joint.name,
                        estimator::MAX_DOUBLINGS
                    ),
                    axis::AxisError::Place(p) => format!(
                        "joint `{}`: K_x pole placement failed: {p}; (A, B) is controllable for every axis with finite positive drive data, so this failure is numerical: {}",
                        joint.name,
                        numeric_hint(&joint.name, model)
                    ),
                };
                match &st.controller {
                    Some(c) => errs.push(at(&c.at, msg)),
                    None => errs.push(Diagnostic::new(file, "design.independent", msg)),
                }
            }
        }
    }
    if !errs.is_empty() {
        return Err(Error::Invalid(Diagnostics(errs)));
    }

    if !errs.is_empty() {
        return Err(Error::Invalid(Diagnostics(errs)));
    }
    Ok(outcomes)
}

/// The coupled check of the independent controllers (a fatal row unless
/// `coupled_check = "warn"`, then a warning) and, informational, of the
/// reverse-linearization variant; returns what `design --json` reports.
fn coupled_rows(
    robot: &Robot,
    facts: &WorkspaceFacts,
    (models, specs): (&[(usize, AxisModel)], &[AxisSpec]),
    outcomes: &[AxisOutcome],
    (checks, warnings): (&mut Vec<Check>, &mut Vec<Diagnostic>),
    advice: Advice,
) -> CoupledReport {
    let ts = robot.design.sample_time;
    let sampling = Sampling {
        ts,
        delay: robot.design.delay,
    };
    let names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    let drives: Vec<JointDrive> = models.iter().map(|(_, m)| m.into()).collect();
    let independent: Option<Vec<SampledController>> =
        outcomes.iter().map(independent_controller).collect();
    let mode = robot.design.independent.coupled_check;
    // what to change, computed at the worst sample when the check fails
    let hint = |res: &coupled::CoupledResult| {
        if advice == Advice::WhereFatal && mode == CoupledCheckMode::Warn {
            let skipped = "`jointgen check` computes which changes of the axes' speeds help";
            return coupled_hint(models, ts, &names, skipped);
        }
        let results = advice::evaluate(
            models,
            specs,
            &names,
            facts,
            &drives,
            sampling,
            res.worst_index,
        );
        coupled_hint(
            models,
            ts,
            &names,
            &advice::sentence(res.spectral_radius, &results),
        )
    };
    let variances: Vec<f64> = models
        .iter()
        .map(|(j, m)| {
            robot.joints[*j]
                .drive
                .sensors
                .position(m.measured)
                .map_or(0.0, |s| s.variance())
        })
        .collect();
    let mut report = CoupledReport {
        spectral_radius: None,
        worst_sample: None,
        delay: sampling.delay,
        u_noise_rms: None,
        robust: Vec::new(),
    };
    let row = |holds: bool, fatal: bool, detail: String| Check {
        axis: None,
        variant: Some(Variant::Independent),
        condition: "coupled".into(),
        holds,
        fatal,
        detail,
    };
    let complete = |c: &Option<Vec<SampledController>>| {
        c.as_ref()
            .is_some_and(|c| c.len() == robot.dof() && !facts.mass_matrices.is_empty())
    };
    let reverse: Option<Vec<SampledController>> = outcomes.iter().map(reverse_controller).collect();
    let (independent_result, reverse_result) = coupled_check_variants(
        facts,
        &drives,
        independent
            .as_deref()
            .filter(|_| complete(&independent))
            .map(|c| (c, variances.as_slice())),
        reverse.as_deref().filter(|_| complete(&reverse)),
        sampling,
    );
    match independent {
        Some(ctrls) if !facts.mass_matrices.is_empty() && ctrls.len() == robot.dof() => {
            match independent_result {
                Some(res) => {
                    let stable = res.spectral_radius < 1.0;
                    let hint = if stable { String::new() } else { hint(&res) };
                    let detail = coupled_detail(&res, stable, &names, &hint);
                    if !stable && mode == CoupledCheckMode::Warn {
                        warnings.push(Diagnostic::new(
                            &robot.description,
                            "design.independent.coupled_check",
                            format!(
                                "WARNING: the independent-joint controllers are UNSTABLE on the linearised full model (coupled_check = \"warn\"): {detail}"
                            ),
                        ));
                    }
                    checks.push(row(stable, !stable && mode == CoupledCheckMode::Error, detail));
                    if let Some(rms) = &res.u_noise_rms {
                        noise_rows(robot, models, rms, checks);
                    }
                    report = CoupledReport {
                        spectral_radius: Some(res.spectral_radius),
                        worst_sample: Some(res.worst_sample.clone()),
                        delay: sampling.delay,
                        u_noise_rms: res.u_noise_rms.clone(),
                        robust: Vec::new(),
                    };
                }
                None => checks.push(row(
                    false,
                    mode == CoupledCheckMode::Error,
                    "the linearised full model could not be evaluated at every workspace sample (singular M(q), non-finite gravity or friction terms: check gravity and the mass properties, or no eigenvalues)".into(),
                )),
            }
        }
        Some(_) => checks.push(row(
            false,
            false,
            "not evaluated: the dynamics stage supplied no workspace samples".into(),
        )),
        None => checks.push(row(
            false,
            false,
            "not evaluated: an axis has no complete controller (see its failed checks)".into(),
        )),
    }
    // The reverse-linearization variant's coupled stability (informational).
    if let Some(res) = reverse_result {
        let stable = res.spectral_radius < 1.0;
        checks.push(Check {
            axis: None,
            variant: Some(Variant::ReverseLinearization),
            condition: "coupled".into(),
            holds: stable,
            fatal: false,
            // the computed advice is the independent loop's; this row
            // names the resonance limits and tune only
            detail: coupled_detail(&res, stable, &names, &coupled_hint(models, ts, &names, "")),
        });
    }
    report
}

/// The coupled check of exact linearization on the state estimator
/// ([`el_loop`]): an informational row and the report's
/// `exact_linearization.coupled`.
fn estimated_loop_row(
    robot: &Robot,
    facts: &WorkspaceFacts,
    models: &[(usize, AxisModel)],
    el: &ExactLinearizationReport,
    checks: &mut Vec<Check>,
) -> Result<Option<EstimatedLoopReport>, Error> {
    let ts = robot.design.sample_time;
    let sampling = Sampling {
        ts,
        delay: robot.design.delay,
    };
    let drives: Vec<JointDrive> = models.iter().map(|(_, m)| m.into()).collect();
    let gain = el
        .estimator
        .iter()
        .map(|e| {
            let mut g = [[0.0; 4]; 5];
            for (row, r) in g.iter_mut().zip(&e.gain) {
                for (v, x) in row.iter_mut().zip(r) {
                    *v = if x.is_finite() { *x } else { 0.0 };
                }
            }
            g
        })
        .collect();
    let law = el_loop::EstimatedLaw {
        k: el.k.clone(),
        gain,
        steps: el_loop::ESTIMATOR_STEPS,
        lookahead: el.lookahead,
    };
    let Some(res) = el_loop::coupled_check(facts, &drives, &law, sampling) else {
        return Ok(None);
    };
    let names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    let decay = -res.spectral_radius.ln() / ts;
    if !decay.is_finite() {
        // a radius of 0 (a dead-beat loop): nothing to report as a rate
        return Ok(None);
    }
    let stable = res.spectral_radius < 1.0;
    let hint = if stable {
        String::new()
    } else {
        let mut hint = lookahead_hint(facts, models, &law, sampling, res.worst_index);
        hint.push_str(&halved_period_hint(
            robot,
            facts,
            models,
            &law,
            sampling,
            res.worst_index,
        ));
        hint
    };
    let q = rows::sample_text(&res.worst_sample, &names);
    checks.push(Check {
        axis: None,
        variant: Some(Variant::ExactLinearization),
        condition: "coupled".into(),
        holds: stable,
        fatal: false,
        detail: format!(
            "exact linearization on the state estimator ({} RK4 step per period), linearised at every workspace sample: largest spectral radius {:.6} at {q} (sample {} of {}), slowest mode {} at {:.2} rad/s{hint}",
            law.steps,
            res.spectral_radius,
            res.worst_index,
            res.samples,
            if stable { "decaying" } else { "growing" },
            decay.abs(),
        ),
    });
    let loop_ = (&law, drives.as_slice(), sampling);
    let u_noise_rms = if stable {
        estimated_loop_noise_rows(robot, facts, models, loop_, res.worst_index, checks)
    } else {
        None
    };
    let robust = robust::estimated_loop_robust_rows(robot, facts, models, loop_, checks)?;
    Ok(Some(EstimatedLoopReport {
        spectral_radius: res.spectral_radius,
        worst_sample: res.worst_sample,
        slowest_decay: decay,
        estimator_steps: law.steps,
        u_noise_rms,
        robust,
    }))
}

/// The command noise of exact linearization on the state estimator from
/// every declared sensor's noise (`el_loop::u_noise_rms`, at the loop's
/// worst sample): one informational `u_noise` row per joint with a voltage
/// limit, against `max_u_noise` of it, as the independent controllers'.
fn estimated_loop_noise_rows(
    robot: &Robot,
    facts: &WorkspaceFacts,
    models: &[(usize, AxisModel)],
    (law, drives, sampling): (&el_loop::EstimatedLaw, &[JointDrive], Sampling),
    worst: usize,
    checks: &mut Vec<Check>,
) -> Option<Vec<f64>> {
    let variances: Vec<[f64; 4]> = models
        .iter()
        .map(|(j, _)| {
            let s = &robot.joints[*j].drive.sensors;
            [s.link, s.motor, s.torque, s.motor_torque].map(|x| x.map_or(0.0, |x| x.variance()))
        })
        .collect();
    if variances.iter().flatten().all(|v| *v <= 0.0) {
        return None;
    }
    let at = [
        facts.mass_matrices.get(worst)?.as_slice(),
        facts.gravity_stiffness.get(worst)?.as_slice(),
        facts.velocity_damping.get(worst)?.as_slice(),
    ];
    let rms = el_loop::u_noise_rms(at, drives, law, sampling, &variances)?;
    let fraction = robot.design.independent.max_u_noise;
    for ((j, _), u) in models.iter().zip(&rms) {
        let joint = &robot.joints[*j];
        let Some(limit) = joint.drive.voltage_limit else {
            continue;
        };
        let bound = fraction * limit;
        let holds = *u <= bound;
        checks.push(Check {
            axis: Some(joint.name.clone()),
            variant: Some(Variant::ExactLinearization),
            condition: "u_noise".into(),
            holds,
            fatal: false,
            detail: format!(
                "RMS of u from the declared sensors' noise through the state estimator (at the coupled check's worst sample) {} V {} {} x voltage_limit = {} V{}",
                rows::fmt_sig(*u),
                if holds { "<=" } else { ">" },
                rows::fmt_sig(fraction),
                rows::fmt_sig(bound),
                if holds {
                    ""
                } else {
                    "; slower (8) poles, a slower estimator (`[design.exact_linearization] estimator`) or finer sensors lower it"
                }
            ),
        });
    }
    Some(rms)
}

/// What half a period of lookahead (docs/design.md, "Lookahead") does to
/// the failed exact-linearization loop at its worst sample, where the
/// description has another one: the same estimator and (8).
fn lookahead_hint(
    facts: &WorkspaceFacts,
    models: &[(usize, AxisModel)],
    law: &el_loop::EstimatedLaw,
    sampling: Sampling,
    sample: usize,
) -> String {
    const HALF: f64 = 0.5;
    if (law.lookahead - HALF * sampling.ts).abs() <= 1e-9 * sampling.ts {
        return String::new();
    }
    let drives: Vec<JointDrive> = models.iter().map(|(_, m)| m.into()).collect();
    let changed = el_loop::EstimatedLaw {
        lookahead: HALF * sampling.ts,
        ..law.clone()
    };
    let radius = match (
        facts.mass_matrices.get(sample),
        facts.gravity_stiffness.get(sample),
        facts.velocity_damping.get(sample),
    ) {
        (Some(m), Some(kg), Some(dv)) => {
            let at = [m.as_slice(), kg.as_slice(), dv.as_slice()];
            el_loop::loop_matrix(at, at, (&drives, &drives), &changed, sampling)
                .and_then(|l| spectral::spectral_radius(&l))
        }
        _ => None,
    };
    match radius {
        Some(r) => format!(
            "; at that sample, `[design.exact_linearization] lookahead = {HALF}` gives radius {r:.6} (slowest mode {} at {:.2} rad/s)",
            if r < 1.0 { "decaying" } else { "growing" },
            (r.ln() / sampling.ts).abs()
        ),
        None => String::new(),
    }
}

/// What half the sample time (and half the delay: the computation in one
/// period) does to the failed exact-linearization loop at its worst sample,
/// computed with the estimator's gains redesigned for it and the same (8)
/// (on panda and kinova the failure is the held command's: docs/design.md,
/// "Exact linearization in the coupled check").
fn halved_period_hint(
    robot: &Robot,
    facts: &WorkspaceFacts,
    models: &[(usize, AxisModel)],
    law: &el_loop::EstimatedLaw,
    sampling: Sampling,
    sample: usize,
) -> String {
    let half = Sampling {
        ts: sampling.ts / 2.0,
        delay: sampling.delay / 2.0,
    };
    let noise = robot.design.exact_linearization.estimator.into();
    let gain: Option<Vec<_>> = models
        .iter()
        .map(|(j, m)| {
            estimator::estimator_gain(m, &robot.joints[*j].drive.sensors, half.ts, noise)
                .ok()
                .map(|g| g.gain)
        })
        .collect();
    let drives: Vec<JointDrive> = models.iter().map(|(_, m)| m.into()).collect();
    let at = (
        facts.mass_matrices.get(sample),
        facts.gravity_stiffness.get(sample),
        facts.velocity_damping.get(sample),
    );
    let radius = match (gain, at) {
        (Some(gain), (Some(m), Some(kg), Some(dv))) => {
            let halved = el_loop::EstimatedLaw {
                gain,
                lookahead: law.lookahead / 2.0,
                ..law.clone()
            };
            let at = [m.as_slice(), kg.as_slice(), dv.as_slice()];
            el_loop::loop_matrix(at, at, (&drives, &drives), &halved, half)
                .and_then(|l| spectral::spectral_radius(&l))
        }
        _ => None,
    };
    match radius {
        Some(r) => format!(
            "; at that sample, Ts = {} s and delay {} s (estimator redesigned) give radius {r:.6} (slowest mode {} at {:.2} rad/s)",
            rows::fmt_num(half.ts),
            rows::fmt_num(half.delay),
            if r < 1.0 { "decaying" } else { "growing" },
            (r.ln() / half.ts).abs()
        ),
        None => String::new(),
    }
}

/// The state estimator of exact linearization, per joint ([`estimator`]):
/// its gain, or zeros and a failed (non-fatal) `estimator` row.
fn estimator_reports(
    robot: &Robot,
    models: &[(usize, AxisModel)],
    checks: &mut Vec<Check>,
) -> Vec<EstimatorReport> {
    let ts = robot.design.sample_time;
    let noise = robot.design.exact_linearization.estimator.into();
    models
        .iter()
        .map(|(j, m)| {
            let joint = &robot.joints[*j];
            match estimator::estimator_gain(m, &joint.drive.sensors, ts, noise) {
                Ok(g) => EstimatorReport::from(&g),
                Err(why) => {
                    checks.push(Check {
                        axis: Some(joint.name.clone()),
                        variant: Some(Variant::ExactLinearization),
                        condition: "estimator".into(),
                        holds: false,
                        fatal: false,
                        detail: format!(
                            "no state estimator for exact linearization: {why}; the module's ESTIMATOR_GAIN row is zero (the estimator then only predicts)"
                        ),
                    });
                    EstimatorReport::from(&estimator::EstimatorGain {
                        gain: [[0.0; estimator::SIGNALS]; 5],
                        used: [false; estimator::SIGNALS],
                        radius: f64::NAN,
                    })
                }
            }
        })
        .collect()
}

/// The largest |s| (rad/s) of an LQR design's closed loop: of `A - B K`,
/// or, designed on the ZOH model, `|ln z| / Ts` of `Phi - Gamma K` (the
/// continuous pole that sampling maps to z).
fn lqr_fastest_pole(model: &AxisModel, kx: &Mat, spec: &AxisSpec) -> f64 {
    let largest = |m: &Mat, f: &dyn Fn(spectral::C64) -> f64| {
        spectral::eigenvalues(m)
            .unwrap_or_default()
            .into_iter()
            .fold(0.0f64, |acc, z| acc.max(f(z)))
    };
    match spec.domain {
        ControllerDomain::Continuous => largest(&model.a().sub(&model.b().mul(kx)), &|z| {
            libm::hypot(z.re, z.im)
        }),
        ControllerDomain::Discrete => {
            let z = zoh::zoh(&model.a(), &model.b(), spec.ts);
            let ts = spec.ts;
            largest(&z.phi.sub(&z.gamma.mul(kx)), &|z| {
                // ln z = ln|z| + i arg z
                libm::hypot(libm::log(libm::hypot(z.re, z.im)), libm::atan2(z.im, z.re)) / ts
            })
        }
    }
}

/// One `u_noise` row per joint that declares a voltage limit and a sensor
/// for its measured position: the command noise the coupled loop predicts
/// at its worst sample against `max_u_noise` of the limit (informational:
/// a design over the bound still works, its drives just see the noise).
fn noise_rows(robot: &Robot, models: &[(usize, AxisModel)], rms: &[f64], checks: &mut Vec<Check>) {
    let fraction = robot.design.independent.max_u_noise;
    for ((j, m), u) in models.iter().zip(rms) {
        let joint = &robot.joints[*j];
        let (Some(limit), Some(sensor)) = (
            joint.drive.voltage_limit,
            joint.drive.sensors.position(m.measured),
        ) else {
            continue;
        };
        let bound = fraction * limit;
        let holds = *u <= bound;
        let side = match m.measured {
            crate::robot::Measured::Link => "link",
            crate::robot::Measured::Motor => "motor",
        };
        checks.push(Check {
            axis: Some(joint.name.clone()),
            variant: Some(Variant::Independent),
            condition: "u_noise".into(),
            holds,
            fatal: false,
            detail: format!(
                "RMS of u from the {side} sensor's noise (resolution {}, noise {}) {} V {} {} x voltage_limit = {} V{}",
                rows::fmt_sig(sensor.resolution),
                rows::fmt_sig(sensor.noise),
                rows::fmt_sig(*u),
                if holds { "<=" } else { ">" },
                rows::fmt_sig(fraction),
                rows::fmt_sig(bound),
                match (holds, m.measured) {
                    (true, _) => "",
                    (false, crate::robot::Measured::Link) => {
                        "; slower observer or controller poles (`jointgen tune` keeps to the bound), a finer sensor, or the motor side (`measured = \"motor\"`) lower it"
                    }
                    (false, crate::robot::Measured::Motor) => {
                        "; slower observer or controller poles (`jointgen tune` keeps to the bound) or a finer sensor lower it"
                    }
                }
            ),
        });
    }
}

pub(crate) fn independent_controller(out: &AxisOutcome) -> Option<SampledController> {
    let kx = out.kx.as_ref()?;
    let kw1 = out.kw1()?;
    let le = out.discrete.le.as_ref()?;
    let (_, _, ce) = axis::extended_plant(&out.model);
    let ke = Mat::blocks(&[&[Some(kx), Some(&Mat::row(&[kw1]))]]);
    Some(SampledController {
        phi_e: out.discrete.phi_e.clone(),
        gamma_e: out.discrete.gamma_e.clone(),
        le: le.clone(),
        ce,
        delay: out.discrete.delay.as_ref().map(|d| d.controller(&ke)),
        ke,
    })
}

fn reverse_controller(out: &AxisOutcome) -> Option<SampledController> {
    let r = out.reverse.as_ref()?;
    let (_, _, ce) = axis::reverse_plant(&out.model);
    let ke = Mat::blocks(&[&[Some(&r.kx), Some(&Mat::row(&[1.0]))]]);
    Some(SampledController {
        phi_e: r.phi_e.clone(),
        gamma_e: r.gamma_e.clone(),
        le: r.le.clone(),
        ce,
        delay: r.delay.as_ref().map(|d| d.controller(&ke)),
        ke,
    })
}

#[cfg(test)]
mod variants_tests;
