//! Computed advice for a failed coupled check: which uniform changes of the
//! per-axis speeds lower the spectral radius, computed at the worst sample.
//!
//! A fixed sentence ("slow the observer down") is wrong as often as it is
//! right: on a one-joint arm whose loop is unstable hanging, a faster PI
//! observer can be the fix and a slower one make it worse. So the message
//! names changes that were tried: every axis redesigned with its observer
//! poles (or its K_x poles) scaled by 2 or 1/2, and, with several joints,
//! observer speeds staggered along the joint order; each candidate's loop
//! is closed at the sample where the check found the largest radius. The
//! radius there is a necessary condition only (another sample can be worse
//! after the change), which the message says; `jointgen tune` searches all
//! samples.
//!
//! Cost: per candidate the axis designs and one sampled loop (the
//! exponential and the eigenvalues at one sample), candidates spread over
//! the available cores; docs/design.md, "Advice when it fails", has the
//! measured figures.

use super::axis::{AxisModel, AxisSpec, KxDesign, design_axis};
use super::coupled::{JointDrive, Sampling, map_on_cores, sample_radius};
use super::poles::PoleSet;
use super::{MAX_POLE_TS, independent_controller};
use crate::dynamics::WorkspaceFacts;

/// One change, uniform over the axes: the factor each axis's observer and
/// K_x poles are scaled by.
struct Change {
    what: String,
    observer: Vec<f64>,
    controller: Vec<f64>,
}

/// What a change gave at the worst sample.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Outcome {
    /// The loop's spectral radius there.
    Radius(f64),
    /// The scaled poles cannot be realised (|s| Ts > pi/2) or the design
    /// failed, on this joint.
    NotRealisable(String),
    /// The loop could not be evaluated.
    NotEvaluated,
    /// The change changes no axis: every axis has an LQR K_x (for a K_x
    /// change) or a Kalman observer (for an observer change).
    NotApplicable,
}

/// The candidate changes for n axes.
fn changes(n: usize) -> Vec<Change> {
    let uniform = |f: f64| vec![f; n];
    let mut out = vec![
        Change {
            what: "observer poles x2".into(),
            observer: uniform(2.0),
            controller: uniform(1.0),
        },
        Change {
            what: "observer poles x0.5".into(),
            observer: uniform(0.5),
            controller: uniform(1.0),
        },
        Change {
            what: "K_x poles x2".into(),
            observer: uniform(1.0),
            controller: uniform(2.0),
        },
        Change {
            what: "K_x poles x0.5".into(),
            observer: uniform(1.0),
            controller: uniform(0.5),
        },
    ];
    if n > 1 {
        // 2 at the first joint down to 1/2 at the last, geometric
        let stagger: Vec<f64> = (0..n)
            .map(|k| libm::pow(2.0, 1.0 - 2.0 * k as f64 / (n - 1) as f64))
            .collect();
        let reversed: Vec<f64> = stagger.iter().rev().copied().collect();
        out.push(Change {
            what: "observer poles staggered x2 (first joint) .. x0.5 (last)".into(),
            observer: stagger,
            controller: uniform(1.0),
        });
        out.push(Change {
            what: "observer poles staggered x0.5 (first joint) .. x2 (last)".into(),
            observer: reversed,
            controller: uniform(1.0),
        });
    }
    out
}

fn scaled(p: &PoleSet, f: f64) -> PoleSet {
    PoleSet {
        real: p.real.iter().map(|r| r * f).collect(),
        pairs: p.pairs.iter().map(|(re, im)| (re * f, im * f)).collect(),
    }
}

/// `spec` with its placed poles scaled (an LQR K_x and a Kalman observer
/// are left as they are); `Err(why)` where a scaled pole is beyond the
/// sample rate.
fn scaled_spec(spec: &AxisSpec, observer: f64, controller: f64) -> Result<AxisSpec, String> {
    let mut s = spec.clone();
    if s.kalman.is_none() {
        s.observer = scaled(&spec.observer, observer);
    }
    if let KxDesign::Place(p) = &spec.kx {
        s.kx = KxDesign::Place(scaled(p, controller));
    }
    let fastest = match &s.kx {
        KxDesign::Place(p) => p.max_modulus(),
        KxDesign::Lqr { .. } => 0.0,
    }
    .max(if s.kalman.is_none() {
        s.observer.max_modulus()
    } else {
        0.0
    });
    if fastest * s.ts > MAX_POLE_TS {
        return Err(format!("a pole at |s| Ts = {:.2} > pi/2", fastest * s.ts));
    }
    Ok(s)
}

/// Every candidate change and what it gave at sample `worst`, in the order
/// of [`changes`]; the work is spread over the available cores and does not
/// depend on their number.
pub(super) fn evaluate(
    models: &[(usize, AxisModel)],
    specs: &[AxisSpec],
    names: &[&str],
    facts: &WorkspaceFacts,
    drives: &[JointDrive],
    sampling: Sampling,
    worst: usize,
) -> Vec<(String, Outcome)> {
    let candidates = changes(models.len());
    let one = |c: &Change| -> Outcome {
        let mut ctrls = Vec::with_capacity(models.len());
        let mut changed = false;
        for (k, ((i, model), spec)) in models.iter().zip(specs).enumerate() {
            let name = names.get(*i).copied().unwrap_or("?");
            let scaled = match scaled_spec(spec, c.observer[k], c.controller[k]) {
                Ok(s) => s,
                Err(why) => return Outcome::NotRealisable(format!("joint `{name}`: {why}")),
            };
            changed |= scaled != *spec;
            let spec = scaled;
            match design_axis(model, &spec)
                .ok()
                .as_ref()
                .and_then(independent_controller)
            {
                Some(ctrl) => ctrls.push(ctrl),
                None => {
                    return Outcome::NotRealisable(format!(
                        "joint `{name}`: the axis design fails"
                    ));
                }
            }
        }
        if !changed {
            return Outcome::NotApplicable;
        }
        match (
            facts.mass_matrices.get(worst),
            facts.gravity_stiffness.get(worst),
            facts.velocity_damping.get(worst),
        ) {
            (Some(m), Some(kg), Some(dv)) => sample_radius(m, kg, dv, drives, &ctrls, sampling)
                .map_or(Outcome::NotEvaluated, Outcome::Radius),
            _ => Outcome::NotEvaluated,
        }
    };
    let outcomes = map_on_cores(candidates.len(), 2, |k| one(&candidates[k]));
    candidates
        .into_iter()
        .zip(outcomes)
        .map(|(c, o)| (c.what, o))
        .collect()
}

/// A radius with 6 decimals, or 9 where 6 would round it across 1 (so a
/// stable 0.9999996 does not read 1.000000).
fn radius_text(r: f64) -> String {
    let six = format!("{r:.6}");
    if (r < 1.0) != (six.parse::<f64>().unwrap_or(r) < 1.0) {
        format!("{r:.9}")
    } else {
        six
    }
}

/// The advice sentence: the evaluated changes from the lowest radius up
/// (those that could not be evaluated last), the best named, and what the
/// radius at one sample does and does not show.
pub(super) fn sentence(base: f64, results: &[(String, Outcome)]) -> String {
    let mut rated: Vec<(&str, f64)> = results
        .iter()
        .filter_map(|(w, o)| match o {
            Outcome::Radius(r) => Some((w.as_str(), *r)),
            _ => None,
        })
        .collect();
    rated.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut parts: Vec<String> = rated
        .iter()
        .map(|(w, r)| format!("{w} -> {}", radius_text(*r)))
        .collect();
    for (w, o) in results {
        match o {
            Outcome::NotRealisable(why) => parts.push(format!("{w}: not realisable ({why})")),
            Outcome::NotEvaluated => parts.push(format!("{w}: not evaluated")),
            Outcome::NotApplicable => parts.push(format!(
                "{w}: not applicable (LQR K_x or Kalman observers are not scaled)"
            )),
            Outcome::Radius(_) => {}
        }
    }
    let verdict = match rated.first() {
        Some((w, r)) if *r < 1.0 => format!(
            "{w} is stable at this sample ({}); other samples may still fail: run `jointgen check` after the change",
            radius_text(*r)
        ),
        Some((w, r)) if *r < base => format!(
            "none is stable at this sample; {w} lowers the radius most ({base:.6} -> {r:.6})"
        ),
        _ => "none of these lowers the radius at this sample".to_string(),
    };
    format!(
        "computed at the worst sample (radius {base:.6}), every axis redesigned: {}; {verdict}",
        parts.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sentence_ranks_changes_and_names_the_best() {
        let results = vec![
            ("observer poles x2".to_string(), Outcome::Radius(0.9942)),
            ("observer poles x0.5".to_string(), Outcome::Radius(1.0574)),
            (
                "K_x poles x2".to_string(),
                Outcome::NotRealisable("joint `j`: a pole at |s| Ts = 2.00 > pi/2".into()),
            ),
            ("K_x poles x0.5".to_string(), Outcome::Radius(1.01)),
        ];
        let s = sentence(1.025064, &results);
        let first = s.find("observer poles x2 -> 0.994200").expect(&s);
        let second = s.find("K_x poles x0.5 -> 1.010000").expect(&s);
        let third = s.find("observer poles x0.5 -> 1.057400").expect(&s);
        assert!(first < second && second < third, "{s}");
        assert!(s.contains("K_x poles x2: not realisable"), "{s}");
        assert!(
            s.contains("observer poles x2 is stable at this sample"),
            "{s}"
        );
        let none = sentence(1.5, &[("x".to_string(), Outcome::Radius(1.6))]);
        assert!(none.contains("none of these lowers"), "{none}");
        let better = sentence(1.5, &[("x".to_string(), Outcome::Radius(1.2))]);
        assert!(
            better.contains("x lowers the radius most (1.500000 -> 1.200000)"),
            "{better}"
        );
    }

    #[test]
    fn staggered_factors_run_from_two_to_one_half() {
        let c = changes(3);
        assert_eq!(c.len(), 6);
        let s = &c[4].observer;
        assert!(
            (s[0] - 2.0).abs() < 1e-15 && (s[1] - 1.0).abs() < 1e-15 && (s[2] - 0.5).abs() < 1e-15
        );
        let r = &c[5].observer;
        assert!(
            (r[0] - 0.5).abs() < 1e-15 && (r[1] - 1.0).abs() < 1e-15 && (r[2] - 2.0).abs() < 1e-15
        );
        assert_eq!(changes(1).len(), 4, "no staggering on one joint");
    }

    #[test]
    fn a_radius_never_rounds_across_one() {
        assert_eq!(radius_text(0.9999996), "0.999999600");
        assert_eq!(
            radius_text(1.0000004),
            "1.000000",
            "at or above 1 reads as such"
        );
        assert_eq!(radius_text(0.99), "0.990000");
        let s = sentence(1.2, &[("x".to_string(), Outcome::Radius(0.9999996))]);
        assert!(
            s.contains("x is stable at this sample (0.999999600)"),
            "{s}"
        );
        let na = sentence(1.2, &[("K_x poles x2".to_string(), Outcome::NotApplicable)]);
        assert!(na.contains("K_x poles x2: not applicable"), "{na}");
        assert!(na.contains("none of these lowers"), "{na}");
    }
}
