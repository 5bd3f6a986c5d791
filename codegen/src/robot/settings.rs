//! `[design]` of DESIGN.md §4 resolved into [`DesignSettings`]: the sample
//! time, `[design.exact_linearization]` and `[design.independent]` with their
//! per-joint overrides (`joint.NAME` tables), each setting kept with its
//! [`Origin`] so the design stage can report located errors.
//!
//! Only what the text itself decides is checked here (pole counts, conjugate
//! pairs, open left half plane, positive radii and weights, exclusive keys).
//! Whether the sample rate can realise a pole, and the defaults derived from
//! each axis's resonance, belong to the design stage.

use toml::de::{DeTable, DeValue};

use super::model::{
    AxisSettings, ControllerDomain, ControllerSpec, CoulombMode, CoupledCheckMode,
    DEFAULT_MAX_U_NOISE, DesignSettings, ExactLinearizationSettings, IndependentSettings,
    PLANT_FACTOR_RANGE, PoleSpec, Setting, VaryFactor,
};
use super::schema::{Reader, Value, join, num};

/// Default controller sample time (s).
pub const DEFAULT_SAMPLE_TIME: f64 = 0.001;

/// Poles of the K_x controller and of the exact-linearization error dynamics.
const CONTROLLER_POLES: usize = 5;
/// Poles of the PI observer and of the reference observer.
const OBSERVER_POLES: usize = 6;
/// Relative tolerance for matching a pole with its conjugate.
const CONJUGATE_TOLERANCE: f64 = 1e-9;

const DESIGN_KEYS: &[&str] = &["sample_time", "delay", "exact_linearization", "independent"];
const EXACT_KEYS: &[&str] = &[
    "poles",
    "coulomb",
    "estimator",
    "lookahead",
    "robust",
    "joint",
];
const ESTIMATOR_KEYS: &[&str] = &["link_torque_noise", "motor_torque_noise"];
const EXACT_JOINT_KEYS: &[&str] = &["poles"];
const INDEPENDENT_KEYS: &[&str] = &[
    "m0",
    "controller_poles",
    "controller_lqr",
    "observer_poles",
    "observer_kalman",
    "reference_poles",
    "coupled_check",
    "max_u_noise",
    "controller_domain",
    "robust",
    "joint",
];
const INDEPENDENT_JOINT_KEYS: &[&str] = &[
    "m0",
    "controller_poles",
    "controller_lqr",
    "observer_poles",
    "observer_kalman",
    "reference_poles",
];

/// The defaults: nothing given.
pub(crate) fn defaults(n: usize) -> DesignSettings {
    DesignSettings {
        sample_time: DEFAULT_SAMPLE_TIME,
        sample_time_at: None,
        delay: 0.0,
        delay_at: None,
        exact_linearization: ExactLinearizationSettings {
            poles: vec![None; n],
            coulomb: CoulombMode::Refuse,
            coulomb_at: None,
            estimator: Default::default(),
            lookahead: 0.0,
            robust: None,
        },
        independent: IndependentSettings {
            axes: vec![AxisSettings::default(); n],
            controller_domain: ControllerDomain::Continuous,
            robust: None,
            coupled_check: CoupledCheckMode::Error,
            max_u_noise: DEFAULT_MAX_U_NOISE,
        },
    }
}

/// Reads `[design]` for the actuated `joints` (in joint order).
/// `not_actuated` says why a name is not an actuated joint (for a
/// `joint.NAME` table naming something else), e.g. "there is no joint `x`";
/// `None` when that is not known (the joints themselves are in error).
pub(crate) fn read(
    r: &mut Reader<'_>,
    design: Option<&Value<'_>>,
    joints: &[String],
    not_actuated: &dyn Fn(&str) -> Option<String>,
) -> DesignSettings {
    let mut s = defaults(joints.len());
    let Some(design) = design else {
        return s;
    };
    let Some(t) = r.table(design, "design") else {
        return s;
    };
    r.check_keys(t, DESIGN_KEYS, "design");
    if let Some(v) = t.get("sample_time") {
        let field = "design.sample_time";
        if let Some(ts) = r.number_where(v, field, "positive", |x| x > 0.0) {
            s.sample_time = ts;
            s.sample_time_at = Some(r.origin(field, &v.span()));
        }
    }
    if let Some(v) = t.get("delay") {
        let field = "design.delay";
        let ts = s.sample_time;
        let rule = format!("between 0 and design.sample_time = {ts} s");
        if let Some(delay) = r.number_where(v, field, &rule, |x| (0.0..=ts).contains(&x)) {
            s.delay = delay;
            s.delay_at = Some(r.origin(field, &v.span()));
        }
    }
    if let Some(v) = t.get("exact_linearization") {
        read_exact(r, v, joints, not_actuated, &mut s.exact_linearization);
    }
    if let Some(v) = t.get("independent") {
        read_independent(r, v, joints, not_actuated, &mut s.independent);
    }
    s
}

/// The `joint.NAME` tables of a section, with the index of the joint.
fn joint_tables<'v, 'i>(
    r: &mut Reader<'_>,
    section: &'v DeTable<'i>,
    prefix: &str,
    joints: &[String],
    not_actuated: &dyn Fn(&str) -> Option<String>,
) -> Vec<(usize, String, &'v DeTable<'i>)> {
    let mut out = Vec::new();
    let Some(v) = section.get("joint") else {
        return out;
    };
    let index: std::collections::BTreeMap<&str, usize> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.as_str(), i))
        .collect();
    let field = join(prefix, "joint");
    let Some(t) = r.table(v, &field) else {
        return out;
    };
    for (name, sub) in t.iter() {
        let name: &str = name.get_ref();
        let jfield = join(&field, name);
        let Some(st) = r.table(sub, &jfield) else {
            continue;
        };
        match index.get(name) {
            Some(&i) => out.push((i, jfield, st)),
            None => {
                let Some(why) = not_actuated(name) else {
                    continue;
                };
                r.err(
                    &sub.span(),
                    &jfield,
                    format!("per-joint settings are only for actuated joints, but {why}"),
                );
            }
        }
    }
    out
}

fn read_exact(
    r: &mut Reader<'_>,
    v: &Value<'_>,
    joints: &[String],
    not_actuated: &dyn Fn(&str) -> Option<String>,
    out: &mut ExactLinearizationSettings,
) {
    let prefix = "design.exact_linearization";
    let Some(t) = r.table(v, prefix) else {
        return;
    };
    r.check_keys(t, EXACT_KEYS, prefix);
    if let Some(global) = poles_setting(r, t, prefix, "poles", CONTROLLER_POLES) {
        for p in &mut out.poles {
            *p = Some(global.clone());
        }
    }
    if let Some(c) = t.get("coulomb") {
        let field = join(prefix, "coulomb");
        if let Some(mode) = read_coulomb(r, c, &field) {
            out.coulomb = mode;
            out.coulomb_at = Some(r.origin(&field, &c.span()));
        }
    }
    if let Some(v) = t.get("estimator") {
        let field = join(prefix, "estimator");
        if let Some(e) = r.table(v, &field) {
            r.check_keys(e, ESTIMATOR_KEYS, &field);
            for (key, slot) in [
                ("link_torque_noise", &mut out.estimator.link_torque_noise),
                ("motor_torque_noise", &mut out.estimator.motor_torque_noise),
            ] {
                if let Some(x) = e
                    .get(key)
                    .and_then(|x| r.number_where(x, &join(&field, key), "positive", |x| x > 0.0))
                {
                    *slot = x;
                }
            }
        }
    }
    if let Some(x) = t.get("lookahead").and_then(|x| {
        r.number_where(
            x,
            &join(prefix, "lookahead"),
            "between 0 and 1 (a fraction of sample_time)",
            |x| (0.0..=1.0).contains(&x),
        )
    }) {
        out.lookahead = x;
    }
    if let Some(v) = t.get("robust") {
        out.robust = read_robust(r, v, &join(prefix, "robust"));
    }
    for (i, field, jt) in joint_tables(r, t, prefix, joints, not_actuated) {
        r.check_keys(jt, EXACT_JOINT_KEYS, &field);
        if let Some(p) = poles_setting(r, jt, &field, "poles", CONTROLLER_POLES)
            && let Some(slot) = out.poles.get_mut(i)
        {
            *slot = Some(p);
        }
    }
}

fn read_coulomb(r: &mut Reader<'_>, v: &Value<'_>, field: &str) -> Option<CoulombMode> {
    let expected = "\"refuse\" | \"omit\" | { tanh = EPS }";
    match v.get_ref() {
        DeValue::String(_) => r.choice(v, field, &["refuse", "omit"]).map(|i| {
            if i == 0 {
                CoulombMode::Refuse
            } else {
                CoulombMode::Omit
            }
        }),
        DeValue::Table(t) => {
            r.check_keys(t, &["tanh"], field);
            match t.get("tanh") {
                Some(e) => r
                    .number_where(e, &join(field, "tanh"), "positive", |x| x > 0.0)
                    .map(|epsilon| CoulombMode::Tanh { epsilon }),
                None => {
                    r.missing(&v.span(), field, "tanh");
                    None
                }
            }
        }
        other => {
            r.err(
                &v.span(),
                field,
                format!("must be {expected}, found a {}", other.type_str()),
            );
            None
        }
    }
}

/// The sections' axis settings that a joint table can override.
fn read_axis(
    r: &mut Reader<'_>,
    t: &DeTable<'_>,
    prefix: &str,
    m0_number: bool,
    n: usize,
) -> (AxisSettings, Option<M0>) {
    let mut a = AxisSettings::default();
    let mut m0 = None;
    if let Some(v) = t.get("m0") {
        let field = join(prefix, "m0");
        if m0_number {
            if let Some(x) = r.number_where(v, &field, "positive", |x| x > 0.0) {
                a.m0 = Some(Setting {
                    value: x,
                    at: r.origin(&field, &v.span()),
                });
            }
        } else {
            m0 = read_m0_list(r, v, &field, n);
        }
    }
    let place = t.get("controller_poles");
    let lqr = t.get("controller_lqr");
    if let (Some(_), Some(l)) = (place, lqr) {
        r.err(
            &l.span(),
            prefix,
            "`controller_poles` and `controller_lqr` are mutually exclusive: give one",
        );
    } else if place.is_some() {
        if let Some(p) = poles_setting(r, t, prefix, "controller_poles", CONTROLLER_POLES) {
            a.controller = Some(Setting {
                value: ControllerSpec::Place(p.value),
                at: p.at,
            });
        }
    } else if let Some(l) = lqr {
        let field = join(prefix, "controller_lqr");
        if let Some(spec) = read_lqr(r, l, &field) {
            a.controller = Some(Setting {
                value: spec,
                at: r.origin(&field, &l.span()),
            });
        }
    }
    match (t.get("observer_poles"), t.get("observer_kalman")) {
        (Some(_), Some(k)) => r.err(
            &k.span(),
            prefix,
            "`observer_poles` and `observer_kalman` are mutually exclusive: give one",
        ),
        (_, Some(k)) => {
            let field = join(prefix, "observer_kalman");
            if let Some(kt) = r.table(k, &field) {
                r.check_keys(kt, &["disturbance_noise"], &field);
                match kt.get("disturbance_noise") {
                    Some(x) => {
                        let key = join(&field, "disturbance_noise");
                        if let Some(v) = r.number_where(x, &key, "positive", |v| v > 0.0) {
                            a.observer_kalman = Some(Setting {
                                value: v,
                                at: r.origin(&field, &k.span()),
                            });
                        }
                    }
                    None => r.missing(&k.span(), &field, "disturbance_noise"),
                }
            }
        }
        _ => a.observer_poles = poles_setting(r, t, prefix, "observer_poles", OBSERVER_POLES),
    }
    a.reference_poles = poles_setting(r, t, prefix, "reference_poles", OBSERVER_POLES);
    (a, m0)
}

/// The global `m0`: `None` for "workspace", else one setting per joint.
type M0 = Option<Vec<Setting<f64>>>;

fn read_m0_list(r: &mut Reader<'_>, v: &Value<'_>, field: &str, n: usize) -> Option<M0> {
    match v.get_ref() {
        DeValue::String(_) => r.choice(v, field, &["workspace"]).map(|_| None),
        DeValue::Array(items) => {
            if items.len() != n {
                r.err(
                    &v.span(),
                    field,
                    format!(
                        "must have one value per actuated joint ({n}), found {}",
                        items.len()
                    ),
                );
                return None;
            }
            let mut out = Vec::with_capacity(n);
            for (i, item) in items.iter().enumerate() {
                let f = format!("{field}[{i}]");
                if let Some(x) = r.number_where(item, &f, "positive", |x| x > 0.0) {
                    out.push(Setting {
                        value: x,
                        at: r.origin(&f, &item.span()),
                    });
                }
            }
            (out.len() == n).then_some(Some(out))
        }
        other => {
            r.err(
                &v.span(),
                field,
                format!(
                    "must be \"workspace\" or a list of {n} numbers, found a {}",
                    other.type_str()
                ),
            );
            None
        }
    }
}

fn read_lqr(r: &mut Reader<'_>, v: &Value<'_>, field: &str) -> Option<ControllerSpec> {
    let t = r.table(v, field)?;
    r.check_keys(t, &["q", "r"], field);
    let q = match t.get("q") {
        Some(qv) => {
            let f = join(field, "q");
            let xs = r.numbers_n(qv, &f, CONTROLLER_POLES)?;
            if let Some(bad) = xs.iter().find(|&&x| x < 0.0) {
                r.err(
                    &qv.span(),
                    &f,
                    format!("weights must be non-negative, found {}", num(*bad)),
                );
                return None;
            }
            let mut q = [0.0; 5];
            q.copy_from_slice(&xs);
            Some(q)
        }
        None => {
            r.missing(&v.span(), field, "q");
            None
        }
    };
    let rr = match t.get("r") {
        Some(rv) => r.number_where(rv, &join(field, "r"), "positive", |x| x > 0.0),
        None => {
            r.missing(&v.span(), field, "r");
            None
        }
    };
    Some(ControllerSpec::Lqr { q: q?, r: rr? })
}

/// `robust = { J = [0.9, 1.1], G = 1.05, .. }`: per factor `[lo, hi]` or
/// one value, each within [`PLANT_FACTOR_RANGE`], `lo <= hi`; at least one.
fn read_robust(
    r: &mut Reader<'_>,
    v: &Value<'_>,
    field: &str,
) -> Option<Setting<Vec<(VaryFactor, f64, f64)>>> {
    let t = r.table(v, field)?;
    let names: Vec<&str> = VaryFactor::ALL.iter().map(|f| f.name()).collect();
    r.check_keys(t, &names, field);
    let (lo_ok, hi_ok) = PLANT_FACTOR_RANGE;
    let mut factors = Vec::new();
    let mut ok = true;
    for factor in VaryFactor::ALL {
        let Some(x) = t.get(factor.name()) else {
            continue;
        };
        let key = join(field, factor.name());
        let rule = format!("within {lo_ok} .. {hi_ok}");
        let within = |x: f64| (lo_ok..=hi_ok).contains(&x);
        let range = match x.get_ref() {
            DeValue::Array(_) => r.numbers_n(x, &key, 2).and_then(|xs| {
                if xs.iter().any(|&v| !within(v)) {
                    r.err(
                        &x.span(),
                        &key,
                        format!("both ends must be {rule}, found {xs:?}"),
                    );
                    None
                } else if xs[0] > xs[1] {
                    r.err(
                        &x.span(),
                        &key,
                        format!("the range runs backwards ({} > {})", num(xs[0]), num(xs[1])),
                    );
                    None
                } else {
                    Some((xs[0], xs[1]))
                }
            }),
            _ => r.number_where(x, &key, &rule, within).map(|v| (v, v)),
        };
        match range {
            Some((lo, hi)) => factors.push((factor, lo, hi)),
            None => ok = false,
        }
    }
    if factors.is_empty() && ok {
        r.err(
            &v.span(),
            field,
            format!("names no factor: give one or more of {}", names.join(", ")),
        );
        return None;
    }
    ok.then(|| Setting {
        value: factors,
        at: r.origin(field, &v.span()),
    })
}

fn read_independent(
    r: &mut Reader<'_>,
    v: &Value<'_>,
    joints: &[String],
    not_actuated: &dyn Fn(&str) -> Option<String>,
    out: &mut IndependentSettings,
) {
    let prefix = "design.independent";
    let Some(t) = r.table(v, prefix) else {
        return;
    };
    r.check_keys(t, INDEPENDENT_KEYS, prefix);
    let n = joints.len();
    let (global, m0) = read_axis(r, t, prefix, false, n);
    for (i, axis) in out.axes.iter_mut().enumerate() {
        *axis = global.clone();
        if let Some(Some(list)) = &m0 {
            axis.m0 = list.get(i).cloned();
        }
    }
    if let Some(c) = t.get("coupled_check") {
        let field = join(prefix, "coupled_check");
        if let Some(i) = r.choice(c, &field, &["error", "warn"]) {
            out.coupled_check = if i == 0 {
                CoupledCheckMode::Error
            } else {
                CoupledCheckMode::Warn
            };
        }
    }
    if let Some(c) = t.get("controller_domain") {
        let field = join(prefix, "controller_domain");
        if let Some(i) = r.choice(c, &field, &["continuous", "discrete"]) {
            out.controller_domain = if i == 0 {
                ControllerDomain::Continuous
            } else {
                ControllerDomain::Discrete
            };
        }
    }
    if let Some(v) = t.get("robust") {
        out.robust = read_robust(r, v, &join(prefix, "robust"));
    }
    if let Some(v) = t.get("max_u_noise")
        && let Some(x) = r.number_where(v, &join(prefix, "max_u_noise"), "positive", |x| x > 0.0)
    {
        out.max_u_noise = x;
    }
    for (i, field, jt) in joint_tables(r, t, prefix, joints, not_actuated) {
        r.check_keys(jt, INDEPENDENT_JOINT_KEYS, &field);
        let (over, _) = read_axis(r, jt, &field, true, n);
        let Some(axis) = out.axes.get_mut(i) else {
            continue;
        };
        if over.m0.is_some() {
            axis.m0 = over.m0;
        }
        if over.controller.is_some() {
            axis.controller = over.controller;
        }
        // a joint's observer replaces the global one, poles or Kalman
        if over.observer_poles.is_some() || over.observer_kalman.is_some() {
            axis.observer_poles = over.observer_poles;
            axis.observer_kalman = over.observer_kalman;
        }
        if over.reference_poles.is_some() {
            axis.reference_poles = over.reference_poles;
        }
    }
}

/// `key` of table `t` as a pole set of order `order`, if present and valid.
fn poles_setting(
    r: &mut Reader<'_>,
    t: &DeTable<'_>,
    prefix: &str,
    key: &str,
    order: usize,
) -> Option<Setting<PoleSpec>> {
    let v = t.get(key)?;
    let field = join(prefix, key);
    let spec = read_poles(r, v, &field, order)?;
    Some(Setting {
        value: spec,
        at: r.origin(&field, &v.span()),
    })
}

fn read_poles(r: &mut Reader<'_>, v: &Value<'_>, field: &str, order: usize) -> Option<PoleSpec> {
    match v.get_ref() {
        DeValue::Table(t) => {
            r.check_keys(t, &["butterworth"], field);
            match t.get("butterworth") {
                Some(w) => r
                    .number_where(
                        w,
                        &join(field, "butterworth"),
                        "positive (a radius in rad/s)",
                        |x| x > 0.0,
                    )
                    .map(|radius| PoleSpec::Butterworth { radius }),
                None => {
                    r.missing(&v.span(), field, "butterworth");
                    None
                }
            }
        }
        DeValue::Array(items) => {
            if items.len() != order {
                r.err(
                    &v.span(),
                    field,
                    format!("must have {order} poles, found {}", items.len()),
                );
                return None;
            }
            let mut poles = Vec::with_capacity(order);
            let mut ok = true;
            for (i, item) in items.iter().enumerate() {
                let f = format!("{field}[{i}]");
                let Some(xs) = r.numbers_n(item, &f, 2) else {
                    ok = false;
                    continue;
                };
                let (re, im) = (
                    xs.first().copied().unwrap_or(0.0),
                    xs.get(1).copied().unwrap_or(0.0),
                );
                if re >= 0.0 {
                    r.err(
                        &item.span(),
                        &f,
                        format!(
                            "pole must have a negative real part (open left half plane), found [{}, {}]",
                            num(re),
                            num(im)
                        ),
                    );
                    ok = false;
                }
                poles.push(([re, im], item.span()));
            }
            if !ok {
                return None;
            }
            if let Some((p, span)) = unpaired(&poles) {
                r.err(
                    &span,
                    field,
                    format!(
                        "complex poles must come in conjugate pairs: [{}, {}] has no partner [{}, {}]",
                        num(p[0]),
                        num(p[1]),
                        num(p[0]),
                        num(-p[1])
                    ),
                );
                return None;
            }
            Some(PoleSpec::List(poles.into_iter().map(|(p, _)| p).collect()))
        }
        other => {
            r.err(
                &v.span(),
                field,
                format!(
                    "must be {{ butterworth = RADIUS }} or a list of {order} [re, im] pairs, found a {}",
                    other.type_str()
                ),
            );
            None
        }
    }
}

/// The first complex pole without a conjugate partner (each partner used once).
fn unpaired<S: Clone>(poles: &[([f64; 2], S)]) -> Option<([f64; 2], S)> {
    let mut used = vec![false; poles.len()];
    for (i, (p, span)) in poles.iter().enumerate() {
        if p[1] == 0.0 || used.get(i).copied().unwrap_or(true) {
            continue;
        }
        let close = |a: f64, b: f64| (a - b).abs() <= CONJUGATE_TOLERANCE * p[0].hypot(p[1]);
        let partner = poles.iter().enumerate().position(|(j, (q, _))| {
            j != i
                && !used.get(j).copied().unwrap_or(true)
                && close(q[0], p[0])
                && close(q[1], -p[1])
        });
        match partner {
            Some(j) => {
                if let Some(u) = used.get_mut(i) {
                    *u = true;
                }
                if let Some(u) = used.get_mut(j) {
                    *u = true;
                }
            }
            None => return Some((*p, span.clone())),
        }
    }
    None
}
