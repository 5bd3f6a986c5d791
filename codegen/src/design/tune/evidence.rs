//! The evidence `jointgen tune` prints when no stable tuning exists: how
//! strong the couplings are, each axis alone over its own inertia range, and
//! short searches with one change each (motor inertia, sensor side,
//! stiffness, sample time, M0).

use std::fmt::Write as _;

use super::search::{ALONE_EFFORT, Counters, EXPERIMENT_EFFORT, Plants, Problem, Search, minimise};
use super::{AxisAlone, Experiment, SHAPES, Shape};
use crate::design::axis::AxisModel;
use crate::design::coupled::Sampling;
use crate::dynamics::WorkspaceFacts;
use crate::robot::{ControllerDomain, Robot};

/// The strength of the couplings, one line per joint.
pub(super) fn coupling_lines(
    robot: &Robot,
    facts: &WorkspaceFacts,
    models: &[AxisModel],
) -> Vec<String> {
    let n = models.len();
    let mut out = Vec::new();
    for (i, m) in models.iter().enumerate() {
        let (_, max_mii) = diagonal_range(facts, i);
        let mut worst = (0.0f64, i);
        for j in (0..n).filter(|&j| j != i) {
            let r = facts.mass_matrices.iter().fold(0.0f64, |a, mm| {
                a.max(mm[i][j].abs() / libm::sqrt(mm[i][i] * mm[j][j]))
            });
            if r > worst.0 {
                worst = (r, j);
            }
        }
        let mut l = format!(
            "{}: J = {} {} max M_ii = {:.4}",
            robot.joints[i].name,
            m.params.j,
            if m.params.j < max_mii { "<" } else { ">=" },
            max_mii
        );
        if worst.1 != i {
            let _ = write!(
                l,
                ", largest |M_ij|/sqrt(M_ii M_jj) = {:.3} (with {})",
                worst.0, robot.joints[worst.1].name
            );
        }
        out.push(l);
    }
    out
}

/// Smallest and largest M_ii over the samples.
pub(super) fn diagonal_range(facts: &WorkspaceFacts, i: usize) -> (f64, f64) {
    facts
        .mass_matrices
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), m| {
            (lo.min(m[i][i]), hi.max(m[i][i]))
        })
}

/// The facts of axis i alone: M_ii, the diagonal gravity stiffness and damping.
pub(super) fn axis_facts(facts: &WorkspaceFacts, i: usize) -> WorkspaceFacts {
    let diag = |v: &[Vec<Vec<f64>>]| -> Vec<Vec<Vec<f64>>> {
        v.iter().map(|m| vec![vec![m[i][i]]]).collect()
    };
    WorkspaceFacts {
        samples: facts.samples.clone(),
        mass_matrices: diag(&facts.mass_matrices),
        gravity_stiffness: diag(&facts.gravity_stiffness),
        velocity_damping: diag(&facts.velocity_damping),
        m0_workspace: vec![facts.m0_workspace.get(i).copied().unwrap_or(1.0)],
    }
}

/// The best rho with changed models or sample time, in the pole patterns
/// `shape`, from the structured starts and `x` (evidence; a shorter search
/// than the main one).
pub(super) fn experiment_radius(
    models: &[AxisModel],
    facts: &WorkspaceFacts,
    sampling: Sampling,
    domain: ControllerDomain,
    shape: [Shape; 2],
    order: &[usize],
    x: &[f64],
) -> f64 {
    let Some(plants) = Plants::new(models, facts, sampling, domain) else {
        return f64::INFINITY;
    };
    // the experiments change the models, not the sensors: a Kalman
    // observer's point is searched as Butterworth radii from the starts
    let (shape, x) = if shape[1] == Shape::Kalman {
        return experiment_radius(
            models,
            facts,
            sampling,
            domain,
            [shape[0], Shape::Butterworth],
            order,
            // the controllers kept, the observers at 5x them
            &x[..models.len()]
                .iter()
                .copied()
                .chain(x[..models.len()].iter().map(|v| v + libm::log(5.0)))
                .collect::<Vec<_>>(),
        );
    } else {
        (shape, x)
    };
    let counters = Counters::default();
    let problems = [Problem::new(models, &plants, sampling.ts, shape, &counters)];
    let mut searches: Vec<Search> = problems.iter().map(Search::new).collect();
    for s in &mut searches {
        s.order = order.to_vec();
    }
    minimise(&mut searches, &EXPERIMENT_EFFORT, Some(x)).full.0
}

/// The best rho of one axis alone on `facts` (evidence).
pub(super) fn alone_radius(
    model: AxisModel,
    facts: &WorkspaceFacts,
    sampling: Sampling,
    domain: ControllerDomain,
) -> f64 {
    let Some(plants) = Plants::new(&[model], facts, sampling, domain) else {
        return f64::INFINITY;
    };
    let counters = Counters::default();
    let problems: Vec<Problem> = SHAPES
        .iter()
        .map(|&shape| Problem::new(&[model], &plants, sampling.ts, shape, &counters))
        .collect();
    let mut searches: Vec<Search> = problems.iter().map(Search::new).collect();
    minimise(&mut searches, &ALONE_EFFORT, None).full.0
}

/// Each axis alone over its own inertia range (evidence).
pub(super) fn alone(
    robot: &Robot,
    facts: &WorkspaceFacts,
    models: &[AxisModel],
    ts: f64,
) -> Vec<AxisAlone> {
    models
        .iter()
        .enumerate()
        .map(|(i, model)| {
            let f = axis_facts(facts, i);
            let sampling = Sampling {
                ts,
                delay: robot.design.delay,
            };
            let domain = robot.design.independent.controller_domain;
            let radius = alone_radius(*model, &f, sampling, domain);
            let range = diagonal_range(facts, i);
            let radius_mid = (radius >= 1.0).then(|| {
                let mut m = *model;
                m.params.m0 = libm::sqrt(range.0 * range.1);
                alone_radius(m, &f, sampling, domain)
            });
            AxisAlone {
                joint: robot.joints[i].name.clone(),
                range,
                radius,
                radius_mid,
            }
        })
        .collect()
}

/// Short searches with one change each, from the best candidate (evidence).
pub(super) fn experiments(
    robot: &Robot,
    facts: &WorkspaceFacts,
    models: &[AxisModel],
    ts: f64,
    shape: [Shape; 2],
    order: &[usize],
    x: &[f64],
) -> Vec<Experiment> {
    let n = models.len();
    let light: Vec<usize> = (0..n)
        .filter(|&i| models[i].params.j < diagonal_range(facts, i).1)
        .collect();
    let names = |v: &[usize]| {
        v.iter()
            .map(|&i| robot.joints[i].name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut variants: Vec<(String, Vec<AxisModel>, f64)> = Vec::new();
    if !light.is_empty() {
        let mut m = models.to_vec();
        for &i in &light {
            m[i].params.j *= 4.0;
        }
        variants.push((
            format!(
                "motor inertia J x4 (a higher gear ratio) on {}",
                names(&light)
            ),
            m,
            ts,
        ));
    }
    let mut m = models.to_vec();
    for a in &mut m {
        a.measured = crate::robot::Measured::Motor;
    }
    variants.push(("measured = \"motor\" on every joint".into(), m, ts));
    let mut m = models.to_vec();
    for a in &mut m {
        a.params.k *= 4.0;
    }
    variants.push(("stiffness K x4 on every joint".into(), m, ts));
    variants.push((
        format!(
            "sample time Ts / 4 = {} s (faster observers possible)",
            ts / 4.0
        ),
        models.to_vec(),
        ts / 4.0,
    ));
    let mut m = models.to_vec();
    for (i, a) in m.iter_mut().enumerate() {
        let (lo, hi) = diagonal_range(facts, i);
        a.params.m0 = libm::sqrt(lo * hi);
    }
    variants.push((
        "m0 = sqrt(min M_ii max M_ii) on every joint (in the description)".into(),
        m,
        ts,
    ));
    variants
        .into_iter()
        .map(|(change, m, t)| Experiment {
            change,
            // a faster loop keeps the delay's share of the period
            radius: experiment_radius(
                &m,
                facts,
                Sampling {
                    ts: t,
                    delay: robot.design.delay * t / ts,
                },
                robot.design.independent.controller_domain,
                shape,
                order,
                x,
            ),
        })
        .collect()
}
