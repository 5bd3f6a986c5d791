//! From the description's `[design]` settings to what the per-axis design
//! computes: the axis model of every joint (drive data checked, M0 given or
//! the workspace mean), its pole sets (given, or the defaults of
//! [`super`]'s docs), the exact-linearization poles, and every setting the
//! sample rate cannot realise reported with its file, line and field.

use super::axis::{AxisModel, AxisSpec, KalmanObserver, KxDesign};
use super::poles::{PoleError, PoleSet};
use super::{
    DEFAULT_CONTROLLER_FACTOR, DEFAULT_MAX_POLE_TS, DEFAULT_OBSERVER_FACTOR,
    DEFAULT_REFERENCE_FACTOR, EXACT_LINEARIZATION_MAX_POLE_TS, MAX_POLE_TS,
};
use crate::diagnostic::{Diagnostic, Diagnostics};
use crate::dynamics::WorkspaceFacts;
use crate::error::Error;
use crate::robot::{
    AxisSettings, ControllerSpec, Joint, Measured, Origin, PoleSpec, Robot, Setting,
};

/// The resolved settings of every axis.
pub(super) struct Resolved {
    /// (joint index, axis model) of every axis whose settings are valid.
    pub models: Vec<(usize, AxisModel)>,
    /// Their design specs, aligned with `models`.
    pub specs: Vec<AxisSpec>,
    /// The exact-linearization poles per joint (`None` where invalid).
    pub el_poles: Vec<Option<PoleSet>>,
}

/// Every axis's model and pole sets; `Err` with every invalid setting.
pub(super) fn resolve_settings(robot: &Robot, facts: &WorkspaceFacts) -> Result<Resolved, Error> {
    let mut errs: Vec<Diagnostic> = Vec::new();
    let ts = robot.design.sample_time;
    if !(ts.is_finite() && ts > 0.0) {
        let d = match &robot.design.sample_time_at {
            Some(o) => at(
                o,
                format!("sample time must be a positive number of seconds, found {ts}"),
            ),
            None => Diagnostic::new(
                &robot.description,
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
        let Some(model) = axis_model(robot, facts, i, joint, st, &mut errs) else {
            continue;
        };
        if let Some(spec) = axis_spec(robot, joint, st, &model, &mut errs) {
            models.push((i, model));
            specs.push(spec);
        }
    }
    let el_poles = exact_linearization_poles(robot, &models, &mut errs);
    if !errs.is_empty() {
        return Err(Error::Invalid(Diagnostics(errs)));
    }
    Ok(Resolved {
        models,
        specs,
        el_poles,
    })
}

/// The axis model of joint `i`: its drive data checked, M0 given or the
/// workspace mean; `None` (with the errors) when either is unusable.
fn axis_model(
    robot: &Robot,
    facts: &WorkspaceFacts,
    i: usize,
    joint: &Joint,
    st: &AxisSettings,
    errs: &mut Vec<Diagnostic>,
) -> Option<AxisModel> {
    let file = &robot.description;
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
                file,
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
                    file,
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
    ok.then(|| AxisModel::from_drive(m0, &dr))
}

/// The pole sets of one axis: given, or the defaults scaled by the axis
/// resonance and capped at |s| Ts = [`DEFAULT_MAX_POLE_TS`].
fn axis_spec(
    robot: &Robot,
    joint: &Joint,
    st: &AxisSettings,
    model: &AxisModel,
    errs: &mut Vec<Diagnostic>,
) -> Option<AxisSpec> {
    let file = &robot.description;
    let ts = robot.design.sample_time;
    let w = model.resonance();
    let cap = DEFAULT_MAX_POLE_TS / ts;
    let field = |key: &str| format!("design.independent.joint.{}.{key} (default)", joint.name);
    let kx = match &st.controller {
        None => resolve(
            None,
            5,
            (DEFAULT_CONTROLLER_FACTOR * w).min(cap),
            ts,
            file,
            &field("controller_poles"),
            errs,
        )
        .map(KxDesign::Place),
        Some(s) => match &s.value {
            ControllerSpec::Place(p) => {
                resolve(Some((p, &s.at)), 5, 0.0, ts, file, "", errs).map(KxDesign::Place)
            }
            ControllerSpec::Lqr { q, r } => {
                if q.iter().any(|x| !(x.is_finite() && *x >= 0.0)) || !(r.is_finite() && *r > 0.0) {
                    errs.push(at(
                        &s.at,
                        format!("lqr weights must be q >= 0 and r > 0, found q = {q:?}, r = {r}"),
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
        file,
        &field("observer_poles"),
        errs,
    );
    let reference = resolve(
        st.reference_poles.as_ref().map(|s| (&s.value, &s.at)),
        6,
        (DEFAULT_REFERENCE_FACTOR * w).min(cap),
        ts,
        file,
        &field("reference_poles"),
        errs,
    );
    let kalman = match &st.observer_kalman {
        None => None,
        Some(k) => match joint.drive.sensors.position(model.measured) {
            Some(sensor) => Some(KalmanObserver {
                disturbance_noise: k.value,
                variance: sensor
                    .variance()
                    .max(super::estimator::POSITION_FLOOR * super::estimator::POSITION_FLOOR),
            }),
            None => {
                let side = match model.measured {
                    Measured::Link => "link",
                    Measured::Motor => "motor",
                };
                errs.push(at(
                    &k.at,
                    format!(
                        "a Kalman PI observer needs the noise of the position it measures: declare it in `[drive.{}] sensors = {{ {side} = {{ resolution = .. }} }}`",
                        joint.name
                    ),
                ));
                return None;
            }
        },
    };
    Some(AxisSpec {
        kx: kx?,
        observer: observer?,
        reference: reference?,
        ts,
        delay: robot.design.delay,
        kalman,
        domain: robot.design.independent.controller_domain,
    })
}

/// The five exact-linearization poles per joint: given, or a Butterworth
/// pattern of the axis resonance capped at [`EXACT_LINEARIZATION_MAX_POLE_TS`].
fn exact_linearization_poles(
    robot: &Robot,
    models: &[(usize, AxisModel)],
    errs: &mut Vec<Diagnostic>,
) -> Vec<Option<PoleSet>> {
    let ts = robot.design.sample_time;
    robot
        .joints
        .iter()
        .enumerate()
        .map(|(i, joint)| {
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
            resolve(
                given.map(|s: &Setting<PoleSpec>| (&s.value, &s.at)),
                5,
                w.min(EXACT_LINEARIZATION_MAX_POLE_TS / ts),
                ts,
                &robot.description,
                &field,
                errs,
            )
        })
        .collect()
}

pub(super) fn at(o: &Origin, message: String) -> Diagnostic {
    Diagnostic {
        file: o.file.clone(),
        position: o.position,
        field: o.field.clone(),
        message,
    }
}

/// A pole set from a setting (validated) or the Butterworth default of
/// `default_radius`; checks |s| Ts <= pi/2.
pub(super) fn resolve(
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

/// A number as given, shortest round-trip, with an exponent outside
/// 1e-9..1e16 (`{x}` writes 1e300 as 301 digits).
pub(super) fn plain(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-9..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}
