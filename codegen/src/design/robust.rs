//! `[design.independent] robust`: the coupled check repeated on every
//! corner of a declared box of changed plants (drive data J, G, T, K and
//! the last body's payload scaled on every joint at once, as `tune
//! --vary`), with the controllers designed for the nominal plant: what a
//! description promises about drive data known to +-10 %. A corner with
//! rho >= 1 fails like the nominal check (fatal, or a warning with
//! `coupled_check = "warn"`). `[design.exact_linearization] robust` does
//! the same for exact linearization on the state estimator: informational
//! rows, as its nominal coupled row.

use super::axis::{AxisModel, AxisOutcome};
use super::coupled::{self, JointDrive, Sampling};
use super::independent_controller;
use super::report::{Check, RobustRadius, Variant};
use super::rows::sample_text;
use super::tune::{Vary, vary_variants};
use crate::diagnostic::Diagnostic;
use crate::error::Error;
use crate::robot::{CoupledCheckMode, Robot};

/// One `robust` row per corner (after the nominal coupled row) and what
/// `design --json` reports of them; nothing without a declared box or
/// without complete controllers (the nominal row says why).
pub(super) fn robust_rows(
    robot: &Robot,
    models: &[(usize, AxisModel)],
    outcomes: &[AxisOutcome],
    (checks, warnings): (&mut Vec<Check>, &mut Vec<Diagnostic>),
) -> Result<Vec<RobustRadius>, Error> {
    let Some(setting) = &robot.design.independent.robust else {
        return Ok(Vec::new());
    };
    let Some(ctrls) = outcomes
        .iter()
        .map(independent_controller)
        .collect::<Option<Vec<_>>>()
        .filter(|c| c.len() == robot.dof())
    else {
        return Ok(Vec::new());
    };
    let vary = Vary {
        factors: setting.value.clone(),
    };
    let sampling = Sampling {
        ts: robot.design.sample_time,
        delay: robot.design.delay,
    };
    let mode = robot.design.independent.coupled_check;
    let names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    let mut out = Vec::new();
    for v in vary_variants(robot, &vary)? {
        let drives = changed_drives(models, &v);
        let res = coupled::coupled_check(&v.facts, &drives, &ctrls, sampling, &[]);
        let (holds, detail) = match &res {
            Some(r) => {
                let q = sample_text(&r.worst_sample, &names);
                let stable = r.spectral_radius < 1.0;
                let (verdict, after) = if stable {
                    (
                        format!(
                            "< 1 (slowest decay {:.1} rad/s)",
                            -libm::log(r.spectral_radius) / sampling.ts
                        ),
                        String::new(),
                    )
                } else {
                    (
                        ">= 1".to_string(),
                        ": the controllers designed for the nominal plant are UNSTABLE on this plant; `jointgen tune` searches a tuning stable on every corner of the box".to_string(),
                    )
                };
                (
                    stable,
                    format!(
                        "with {}: spectral radius {:.6} {verdict} at {q} (sample {} of {}){after}",
                        v.label, r.spectral_radius, r.worst_index, r.samples
                    ),
                )
            }
            None => (
                false,
                format!(
                    "with {}: the linearised full model could not be evaluated at every workspace sample",
                    v.label
                ),
            ),
        };
        if !holds && mode == CoupledCheckMode::Warn {
            warnings.push(Diagnostic::new(
                &robot.description,
                "design.independent.robust",
                format!("WARNING: coupled_check = \"warn\": {detail}"),
            ));
        }
        checks.push(Check {
            axis: None,
            variant: Some(Variant::Independent),
            condition: "robust".into(),
            holds,
            fatal: !holds && mode == CoupledCheckMode::Error,
            detail,
        });
        out.push(RobustRadius {
            plant: v.label.clone(),
            spectral_radius: res.as_ref().map(|r| r.spectral_radius),
            worst_sample: res.map(|r| r.worst_sample),
        });
    }
    Ok(out)
}

/// One informational `robust` row of exact linearization on the state
/// estimator per corner of `[design.exact_linearization] robust` (after
/// its nominal coupled row): the law, the estimator and its gains designed
/// for the nominal plant, closed on the changed one (`el_loop`).
pub(super) fn estimated_loop_robust_rows(
    robot: &Robot,
    facts: &crate::dynamics::WorkspaceFacts,
    models: &[(usize, AxisModel)],
    (law, drives, sampling): (&super::el_loop::EstimatedLaw, &[JointDrive], Sampling),
    checks: &mut Vec<Check>,
) -> Result<Vec<RobustRadius>, Error> {
    let Some(setting) = &robot.design.exact_linearization.robust else {
        return Ok(Vec::new());
    };
    let vary = Vary {
        factors: setting.value.clone(),
    };
    let names: Vec<&str> = robot.joints.iter().map(|j| j.name.as_str()).collect();
    let mut out = Vec::new();
    for v in vary_variants(robot, &vary)? {
        let plant_drives = changed_drives(models, &v);
        let res = super::el_loop::coupled_check_on(
            (facts, &v.facts),
            (drives, &plant_drives),
            law,
            sampling,
        );
        let (holds, detail) = match &res {
            Some(r) => {
                let q = sample_text(&r.worst_sample, &names);
                let stable = r.spectral_radius < 1.0;
                let rate = -libm::log(r.spectral_radius) / sampling.ts;
                let verdict = if stable {
                    format!("< 1 (slowest mode decaying at {rate:.2} rad/s)")
                } else {
                    format!(
                        ">= 1 (growing at {:.2} rad/s): the law and estimator designed for the nominal plant are UNSTABLE on this plant (faster (8) poles trade command noise for margin: docs/design.md, \"Poles against the drive data\")",
                        -rate
                    )
                };
                (
                    stable,
                    format!(
                        "exact linearization on the state estimator with {}: largest spectral radius {:.6} {verdict} at {q} (sample {} of {})",
                        v.label, r.spectral_radius, r.worst_index, r.samples
                    ),
                )
            }
            None => (
                false,
                format!(
                    "exact linearization on the state estimator with {}: the loop could not be evaluated at every workspace sample",
                    v.label
                ),
            ),
        };
        checks.push(Check {
            axis: None,
            variant: Some(Variant::ExactLinearization),
            condition: "robust".into(),
            holds,
            fatal: false,
            detail,
        });
        out.push(RobustRadius {
            plant: v.label.clone(),
            spectral_radius: res.as_ref().map(|r| r.spectral_radius),
            worst_sample: res.map(|r| r.worst_sample),
        });
    }
    Ok(out)
}

/// The drives of a changed plant in the axes' order, each axis's M0 kept.
fn changed_drives(models: &[(usize, AxisModel)], v: &super::tune::PlantVariant) -> Vec<JointDrive> {
    models
        .iter()
        .map(|(i, m)| {
            JointDrive::from(&AxisModel::from_drive(
                m.params.m0,
                &v.robot.joints[*i].drive,
            ))
        })
        .collect()
}
