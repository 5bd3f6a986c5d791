//! `jointgen tune`: per-axis controller and observer speeds for the largest
//! margin of the coupled check (DESIGN.md §3).
//!
//! # What is searched
//! Per joint i two numbers on a logarithmic scale: the radius `rc_i` of the
//! 5 K_x poles and the radius `ro_i` of the 6 PI-observer poles; and, for
//! the whole robot, the pole pattern of each set ([`Shape`]: Butterworth or
//! all poles real at -R). The reference observer (55) is tied to the
//! controller, `rr_i = min(2.5 rc_i, 0.8/Ts)` with the observer's pattern:
//! it is driven by r alone, a cascade in front of the loop, so it changes
//! none of the eigenvalues the coupled check measures. M0 is the
//! description's value where it gives one, else the workspace mean of M_ii
//! (not searched). With `w_i = sqrt(K (1/M0 + 1/J))` the axis resonance the
//! bounds are `0.05 w_i <= rc_i <= w_i`, `max(0.5 w_i, rc_i) <= ro_i` (an
//! observer at least as fast as its controller) and `|s| Ts <= 0.8` for
//! every pole ([`TUNE_MAX_POLE_TS`], a margin below the hard limit pi/2).
//!
//! # Objective
//! Lexicographic. First the smallest coupled spectral radius rho (largest
//! margin 1 - rho), the largest |z| of the sampled loop over the workspace
//! samples, i.e. the fastest worst-case decay `-ln(rho)/Ts`. Then, among
//! candidates with a comfortable margin, `rho <= max(rho*, exp(-5 Ts))` (the
//! slowest mode decays at [`COMFORT_DECAY`] = 5 rad/s or faster, 0.995 at
//! Ts = 1 ms; or the best rho* found if that is larger), the fastest
//! controllers: the largest sum of `ln rc_i`.
//!
//! # Search
//! Deterministic. Screening: for each of the 4 pattern combinations, the
//! design defaults, observer speeds staggered between joints (fastest at
//! the base, fastest at the tip, alternating; equal speeds are unstable on
//! strongly coupled arms) and [`HALTON_STARTS`] Halton points of the box
//! are evaluated; the best [`SCREEN_KEEP`] get a compass search with steps
//! of a factor 2, the best [`KEEP`] of those steps of 2^1/2, and the best
//! one is refined with steps of 2^1/4 and 2^1/8 (coordinate moves on the log
//! radii, first improvement accepted, step halved when a sweep finds none).
//! During the search rho is taken over the first [`SEARCH_SAMPLES`] (24)
//! workspace samples plus every sample a verification on all samples found
//! worse (an active set, refined again after each addition). A candidate is
//! rejected at the first sample (worst first) that shows it is not better,
//! so a rejection costs about one eigenvalue problem; on arms with n >= 4
//! the samples of a candidate are shared among up to 2 threads (the result
//! does not depend on the threads). The printed radii are rounded to three
//! significant digits and the rounded tuning is verified with
//! [`super::design`] on every sample: the radius reported is the one
//! `jointgen check` prints for the pasted tables.

use std::cell::{Cell, RefCell};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};

use super::axis::{AxisModel, AxisSpec, KxDesign, SampledController, design_axis, sampled_loop};
use super::coupled::{JointDrive, linearised_model, zoh_phi_gamma};
use super::dense::Mat;
use super::poles::PoleSet;
use super::{independent_controller, spectral};
use crate::diagnostic::Diagnostic;
use crate::dynamics::WorkspaceFacts;
use crate::dynamics::workspace::{primes, radical_inverse};
use crate::error::Error;
use crate::robot::{ControllerSpec, CoupledCheckMode, Origin, PoleSpec, Robot, Setting};

/// Every tuned pole has `|s| Ts <=` this (the hard limit is pi/2).
pub const TUNE_MAX_POLE_TS: f64 = 0.8;
/// The search evaluates rho on the first this many workspace samples (plus
/// the active set); results are verified on all of them.
pub const SEARCH_SAMPLES: usize = 24;
/// A comfortable margin: the slowest mode decays at least this fast (rad/s).
pub const COMFORT_DECAY: f64 = 5.0;
/// Reference-observer radius over the controller radius.
pub const REFERENCE_OVER_CONTROLLER: f64 = 2.5;
/// Bounds of the controller radius, times the axis resonance.
pub const CONTROLLER_RANGE: (f64, f64) = (0.05, 1.0);
/// Lower bound of the observer radius, times the axis resonance.
pub const OBSERVER_MIN: f64 = 0.5;
/// Quasi-random starts per pattern combination.
pub const HALTON_STARTS: usize = 32;
/// Screened starts that get the first coarse step.
pub const SCREEN_KEEP: usize = 6;
/// Of those, the starts that get the second coarse step.
pub const KEEP: usize = 3;
/// A move must lower rho by more than this to count as an improvement.
const IMPROVEMENT: f64 = 1e-7;
/// Sweeps per step size at most (each accepted move lowers rho).
const MAX_SWEEPS: usize = 40;
/// Rounds of the active-set verification at most.
const MAX_ROUNDS: usize = 6;
/// Samples a failed verification adds to the active set, at most.
const ADD_PER_ROUND: usize = 8;
/// Threads per candidate at most (n >= 4 only).
const MAX_THREADS: usize = 2;

const LN2: f64 = std::f64::consts::LN_2;
const COARSE: [f64; 2] = [LN2, LN2 / 2.0];
const FINE: [f64; 2] = [LN2 / 4.0, LN2 / 8.0];
const PERFORMANCE: [f64; 3] = [LN2 / 2.0, LN2 / 4.0, LN2 / 8.0];

/// The pole pattern of a tuned pole set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Shape {
    /// `{ butterworth = R }`.
    Butterworth,
    /// All poles at -R (printed as an explicit list).
    Real,
}

impl Shape {
    fn poles(self, order: usize, radius: f64) -> Option<PoleSet> {
        match self {
            Shape::Butterworth => PoleSet::butterworth(order, radius).ok(),
            Shape::Real => PoleSet::from_list(&vec![[-radius, 0.0]; order], order).ok(),
        }
    }

    /// The name in the summary.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Butterworth => "butterworth",
            Shape::Real => "real",
        }
    }

    fn spec(self, order: usize, radius: f64) -> PoleSpec {
        match self {
            Shape::Butterworth => PoleSpec::Butterworth { radius },
            Shape::Real => PoleSpec::List(vec![[-radius, 0.0]; order]),
        }
    }

    fn toml(self, order: usize, radius: f64) -> String {
        match self {
            Shape::Butterworth => format!("{{ butterworth = {} }}", toml_float(radius)),
            Shape::Real => {
                let p = format!("[{}, 0.0]", toml_float(-radius));
                format!("[{}]", vec![p; order].join(", "))
            }
        }
    }
}

/// The four pattern combinations (K_x, observers) the search tries.
const SHAPES: [[Shape; 2]; 4] = [
    [Shape::Butterworth, Shape::Butterworth],
    [Shape::Butterworth, Shape::Real],
    [Shape::Real, Shape::Butterworth],
    [Shape::Real, Shape::Real],
];

/// The tuned speeds of one axis (rad/s, as printed).
#[derive(Clone, Debug, PartialEq)]
pub struct AxisTuning {
    /// Joint name.
    pub joint: String,
    /// M0 used.
    pub m0: f64,
    /// The description gives M0 (it is printed again); else the workspace mean.
    pub m0_given: bool,
    /// Resonance `sqrt(K (1/M0 + 1/J))`.
    pub resonance: f64,
    /// Pole patterns of K_x and of both observers.
    pub shape: [Shape; 2],
    /// K_x radius (5 poles).
    pub controller: f64,
    /// PI-observer radius (6 poles).
    pub observer: f64,
    /// Reference-observer radius (6 poles).
    pub reference: f64,
}

/// One start of the search.
#[derive(Clone, Debug, PartialEq)]
pub struct StartReport {
    /// What the start is.
    pub label: String,
    /// rho (search samples) at the start; `None` if it did not make the
    /// cut of the screening (or was not computable).
    pub initial: Option<f64>,
    /// rho after the steps of a factor 2, for the best [`SCREEN_KEEP`].
    pub first: Option<f64>,
    /// rho after the steps of 2^1/2, for the best [`KEEP`] of those.
    pub second: Option<f64>,
}

/// Evidence when no stable tuning was found: a search with one change.
#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    /// What was changed.
    pub change: String,
    /// Best rho found with the change (all samples).
    pub radius: f64,
}

/// Evidence when no stable tuning was found: one axis alone, its couplings
/// removed (M(q) replaced by its diagonal), over its own inertia range.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisAlone {
    /// Joint name.
    pub joint: String,
    /// Smallest and largest M_ii over the samples.
    pub range: (f64, f64),
    /// Best rho of the axis alone with the M0 used.
    pub radius: f64,
    /// When that is >= 1: the best rho with M0 = sqrt(min M_ii max M_ii).
    pub radius_mid: Option<f64>,
}

/// The result of [`tune`].
#[derive(Clone, Debug, PartialEq)]
pub struct Tuning {
    /// Robot name.
    pub robot: String,
    /// The description as given to the loader (for the command to redo it).
    pub description: String,
    /// Sample time Ts.
    pub ts: f64,
    /// Per axis, joint order.
    pub axes: Vec<AxisTuning>,
    /// Coupled spectral radius of the printed tuning, all samples.
    pub spectral_radius: f64,
    /// Where it occurs.
    pub worst_sample: Vec<f64>,
    /// Its index.
    pub worst_index: usize,
    /// Number of workspace samples.
    pub samples: usize,
    /// rho < 1 (and no other fatal check).
    pub stable: bool,
    /// The description sets `coupled_check = "warn"` (printed again).
    pub warn: bool,
    /// rho of the description's own settings (`Err`: why there is none).
    pub baseline: Result<f64, String>,
    /// Every start.
    pub starts: Vec<StartReport>,
    /// The start that was refined (index into `starts`).
    pub best_start: usize,
    /// rho after the refinement (all samples): the smallest rho found.
    pub refined: f64,
    /// rho after the faster-controller phase (all samples), if it moved.
    pub performance: Option<f64>,
    /// Factor on the geometric mean of the controller radii gained by it.
    pub speedup: f64,
    /// The printed tuning on each plant variant of [`tune_robust`] (empty
    /// for [`tune`]); [`Tuning::stable`] requires every radius below 1.
    pub robust: Vec<VariantRadius>,
    /// The command-line options that chose the variants, as the caller
    /// gives them (` --payload 1.5`), for the printed command; empty by
    /// default.
    pub flags: String,
    /// The samples the search used (indices): the first ones, then the
    /// active-set additions; with plant variants, index `(k + 1) S + s` is
    /// sample s of variant k (S samples each).
    pub search_samples: Vec<usize>,
    /// Candidates evaluated.
    pub evaluations: usize,
    /// Coupling indicators, one line per joint (evidence).
    pub coupling: Vec<String>,
    /// When unstable: each axis alone.
    pub alone: Vec<AxisAlone>,
    /// When unstable: searches with changed drive data or settings.
    pub experiments: Vec<Experiment>,
}

/// Searches per-axis controller and observer speeds for the largest margin
/// of the coupled check (module docs). `Err` for input errors (bad drive
/// data, an axis whose own checks fail: not a question of speeds); an
/// unstable best candidate is `Ok` with [`Tuning::stable`] false and the
/// evidence in [`Tuning::summary`].
pub fn tune(robot: &Robot, facts: &WorkspaceFacts) -> Result<Tuning, Error> {
    tune_robust(robot, facts, &[])
}

/// A plant the tuning must stabilise besides the nominal one: the
/// controllers are designed from the description (the nominal model), the
/// coupled loop is closed around `robot` (a changed plant, see
/// [`Robot::with_changed_plant`]) at its workspace facts `facts`.
#[derive(Clone, Debug)]
pub struct PlantVariant {
    /// What changed, as printed (`--payload 1.5 --stiffness 0.8`).
    pub label: String,
    /// The changed robot (its drives give the plant's K, J, D, T, G).
    pub robot: Robot,
    /// Its workspace facts (same samples as the nominal ones).
    pub facts: WorkspaceFacts,
}

/// The coupled radius of the printed tuning on one [`PlantVariant`].
#[derive(Clone, Debug, PartialEq)]
pub struct VariantRadius {
    /// The variant's label.
    pub label: String,
    /// Largest spectral radius over its samples.
    pub radius: f64,
    /// Where (sample index).
    pub worst_index: usize,
}

/// [`tune`] for several plants at once: the objective is the largest
/// spectral radius over the nominal samples and every variant's samples
/// (a robust tuning for a finite set of plants, e.g. with and without a
/// payload). The variants enter the search's active set like samples.
pub fn tune_robust(
    robot: &Robot,
    facts: &WorkspaceFacts,
    variants: &[PlantVariant],
) -> Result<Tuning, Error> {
    let file = robot.description.clone();
    let ts = robot.design.sample_time;
    let n = robot.dof();
    if !(ts.is_finite() && ts > 0.0) || n == 0 || facts.mass_matrices.is_empty() {
        // the design stage says what is wrong, if anything
        super::design(robot, facts)?.require_stable()?;
        return Err(Error::invalid(Diagnostic::new(
            &file,
            "design",
            "nothing to tune: no joints or no workspace samples",
        )));
    }
    let baseline = match super::design(robot, facts) {
        Ok(d) => d
            .coupled
            .spectral_radius
            .ok_or_else(|| "no coupled radius (a failed check)".to_string()),
        Err(e) => Err(format!("not usable: {e}")),
    };
    let (models, given) = axis_models(robot, facts)?;
    let mut plants = Plants::new(&models, facts, ts).ok_or_else(|| {
        Error::invalid(Diagnostic::new(
            &file,
            "design.independent",
            "the linearised full model is singular at a workspace sample",
        ))
    })?;
    // the variants' plants follow the nominal ones: (label, first, end)
    let mut ranges = Vec::new();
    for v in variants {
        let same_joints = v.robot.joints.len() == n
            && v.robot
                .joints
                .iter()
                .zip(&robot.joints)
                .all(|(a, b)| a.name == b.name && a.drive.measured == b.drive.measured);
        if !same_joints || v.facts.mass_matrices.len() != facts.mass_matrices.len() {
            return Err(Error::Internal(format!(
                "tune: the plant with {} is not a changed copy of `{}` (joints, sensors and workspace samples must be the same)",
                v.label, robot.name
            )));
        }
        let changed: Vec<AxisModel> = models
            .iter()
            .zip(&v.robot.joints)
            .map(|(m, j)| AxisModel::from_drive(m.params.m0, &j.drive))
            .collect();
        let more = Plants::new(&changed, &v.facts, ts).ok_or_else(|| {
            Error::invalid(Diagnostic::new(
                &file,
                "design.independent",
                format!(
                    "with {}: the linearised full model is singular at a workspace sample",
                    v.label
                ),
            ))
        })?;
        let first = plants.plants.len();
        plants.plants.extend(more.plants);
        ranges.push((v.label.clone(), first, plants.plants.len()));
    }
    let counters = Counters::default();
    let problems: Vec<Problem> = SHAPES
        .iter()
        .map(|&shape| Problem::new(&models, &plants, ts, shape, &counters))
        .collect();
    let mut searches: Vec<Search> = problems.iter().map(Search::new).collect();

    let found = minimise(&mut searches, &MAIN_EFFORT, None);
    let (best_start, starts, best, full) = (found.best_start, found.starts, found.best, found.full);
    let search = &mut searches[found.search];
    let problem = search.p;
    let refined = full.0;

    // Phase 2: faster controllers within a comfortable margin.
    let mut chosen = best.x.clone();
    let mut performance = None;
    let mut speedup = 1.0;
    if refined < 1.0 {
        let cap = refined.max(libm::exp(-COMFORT_DECAY * ts));
        let mut fast = search.faster(best.clone(), cap);
        for _ in 0..MAX_ROUNDS {
            let f = search.full(&fast.x);
            if f.0 <= cap {
                if fast.x != best.x {
                    let gain: f64 = (0..n).map(|i| fast.x[i] - best.x[i]).sum::<f64>() / n as f64;
                    speedup = libm::exp(gain);
                    performance = Some(f.0);
                    chosen = fast.x;
                }
                break;
            }
            if !search.extend(&f.1, cap) {
                break;
            }
            let r = search.rescore(&best);
            fast = search.faster(r, cap);
        }
    }

    // Round, verify with the design stage.
    let (rc, ro) = problem.radii(&chosen);
    let cap = TUNE_MAX_POLE_TS / ts;
    let axes: Vec<AxisTuning> = robot
        .joints
        .iter()
        .enumerate()
        .map(|(i, joint)| {
            let controller = round3(rc[i], cap);
            AxisTuning {
                joint: joint.name.clone(),
                m0: models[i].params.m0,
                m0_given: given[i],
                resonance: models[i].resonance(),
                shape: problem.shape,
                controller,
                observer: round3(ro[i], cap),
                reference: round3((REFERENCE_OVER_CONTROLLER * controller).min(cap), cap),
            }
        })
        .collect();
    let design = super::design(&apply(robot, &axes), facts)?;
    if design
        .checks
        .iter()
        .any(|c| c.fatal && c.condition != "coupled")
    {
        // an axis the independent controller cannot serve at all
        design.require_stable()?;
    }
    let spectral_radius = design.coupled.spectral_radius.unwrap_or(f64::INFINITY);
    let worst_sample = design.coupled.worst_sample.clone().unwrap_or_default();
    let worst_index = facts
        .samples
        .iter()
        .position(|s| *s == worst_sample)
        .unwrap_or(0);
    // the printed (rounded) tuning on every variant
    let robust: Vec<VariantRadius> = if ranges.is_empty() {
        Vec::new()
    } else {
        let x: Vec<f64> = axes
            .iter()
            .map(|a| libm::log(a.controller))
            .chain(axes.iter().map(|a| libm::log(a.observer)))
            .collect();
        let (_, radii) = search.full(&x);
        ranges
            .iter()
            .map(|(label, first, end)| {
                let (worst_index, radius) = radii[*first..*end].iter().enumerate().fold(
                    (0, f64::NEG_INFINITY),
                    |(wi, w), (k, r)| {
                        if *r > w { (k, *r) } else { (wi, w) }
                    },
                );
                VariantRadius {
                    label: label.clone(),
                    radius,
                    worst_index,
                }
            })
            .collect()
    };
    let stable = spectral_radius < 1.0 && robust.iter().all(|v| v.radius < 1.0);
    // the evidence is about the nominal plant: only when that one fails
    let (coupling, alone, experiments) = if spectral_radius < 1.0 {
        (Vec::new(), Vec::new(), Vec::new())
    } else {
        let x = search.p.clamp(best.x.clone());
        // the experiments search the nominal plant only
        let nominal_order: Vec<usize> = search
            .order
            .iter()
            .copied()
            .filter(|&k| k < facts.mass_matrices.len())
            .collect();
        (
            coupling_lines(robot, facts, &models),
            alone(robot, facts, &models, ts),
            experiments(robot, facts, &models, ts, problem.shape, &nominal_order, &x),
        )
    };
    Ok(Tuning {
        robot: robot.name.clone(),
        description: shown(&robot.description),
        ts,
        axes,
        spectral_radius,
        worst_sample,
        worst_index,
        samples: facts.mass_matrices.len(),
        stable,
        warn: robot.design.independent.coupled_check == CoupledCheckMode::Warn,
        baseline,
        starts,
        best_start,
        refined,
        performance,
        speedup,
        robust,
        flags: String::new(),
        search_samples: search.order_by_index(),
        evaluations: counters.evaluations.get(),
        coupling,
        alone,
        experiments,
    })
}

/// How hard [`minimise`] tries.
struct Effort {
    /// Halton starts per pattern combination.
    halton: usize,
    /// Screened starts that get the steps of a factor 2.
    screen_keep: usize,
    /// Of those, the ones that get the steps of 2^1/2.
    keep: usize,
    /// The refinement's steps.
    fine: &'static [f64],
    /// Active-set rounds at most.
    rounds: usize,
}

/// The main search.
const MAIN_EFFORT: Effort = Effort {
    halton: HALTON_STARTS,
    screen_keep: SCREEN_KEEP,
    keep: KEEP,
    fine: &FINE,
    rounds: MAX_ROUNDS,
};

/// One axis alone (evidence; cheap, n = 1).
const ALONE_EFFORT: Effort = Effort {
    halton: 16,
    screen_keep: 4,
    keep: 2,
    fine: &FINE,
    rounds: MAX_ROUNDS,
};

/// A search with one change (evidence): the best of the structured starts
/// and the tuning found without the change, refined to steps of 2^1/4.
const EXPERIMENT_EFFORT: Effort = Effort {
    halton: 0,
    screen_keep: 1,
    keep: 1,
    fine: &[LN2 / 4.0],
    rounds: 1,
};

/// What [`minimise`] found.
struct Found {
    /// Index of the search (pattern combination).
    search: usize,
    starts: Vec<StartReport>,
    best_start: usize,
    best: Candidate,
    /// rho on all samples and per sample.
    full: (f64, Vec<f64>),
}

/// Phase 1 and the refinement: screen every start of every pattern
/// combination; the best `screen_keep` get the steps of a factor 2, the
/// best `keep` of those the steps of 2^1/2, the best one the fine steps,
/// with the active set.
fn minimise(searches: &mut [Search<'_>], effort: &Effort, extra: Option<&[f64]>) -> Found {
    let mut starts: Vec<StartReport> = Vec::new();
    let mut points: Vec<(usize, Vec<f64>)> = Vec::new();
    let mut screened: Vec<(f64, usize)> = Vec::new();
    for (k, search) in searches.iter_mut().enumerate() {
        let shape = search.p.shape;
        let mut all = search.p.starts(effort.halton);
        if let Some(x) = extra {
            all.push((
                "the tuning found without the change".into(),
                search.p.clamp(x.to_vec()),
            ));
        }
        for (label, x) in all {
            if points.iter().any(|(kk, y)| *kk == k && *y == x) {
                continue;
            }
            // only whether it makes the cut matters
            let cut = match screened.get(effort.screen_keep - 1) {
                Some(c) => c.0,
                None => f64::INFINITY,
            };
            let f = search.screen(&x, cut);
            let i = starts.len();
            starts.push(StartReport {
                label: format!(
                    "K_x {}, observers {}: {label}",
                    shape[0].name(),
                    shape[1].name()
                ),
                initial: f,
                first: None,
                second: None,
            });
            points.push((k, x));
            if let Some(f) = f {
                screened.push((f, i));
                screened.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                screened.truncate(effort.screen_keep);
            }
        }
    }
    let mut results: Vec<(usize, Candidate)> = Vec::new();
    for &(_, i) in &screened {
        let (k, x) = &points[i];
        let c = searches[*k].start(x);
        let c = searches[*k].descend(c, &COARSE[..1], MAX_SWEEPS);
        starts[i].first = Some(c.f);
        results.push((i, c));
    }
    if results.is_empty() {
        // nothing computable: report the first start
        let c = searches[0].start(&points[0].1);
        results.push((0, c));
    }
    results.sort_by(|a, b| a.1.f.total_cmp(&b.1.f).then(a.0.cmp(&b.0)));
    results.truncate(effort.keep);
    for (i, c) in &mut results {
        let search = &mut searches[points[*i].0];
        let r = search.rescore(c);
        *c = search.descend(r, &COARSE[1..], MAX_SWEEPS);
        starts[*i].second = Some(c.f);
    }
    results.sort_by(|a, b| a.1.f.total_cmp(&b.1.f).then(a.0.cmp(&b.0)));
    let (best_start, best) = results.swap_remove(0);
    let k = points[best_start].0;
    let search = &mut searches[k];
    let best = search.rescore(&best);
    let mut best = search.descend(best, effort.fine, MAX_SWEEPS);
    let mut full = search.full(&best.x);
    for _ in 0..effort.rounds {
        if !search.extend(&full.1, best.f) {
            break;
        }
        let r = search.rescore(&best);
        best = search.descend(r, &effort.fine[effort.fine.len() - 1..], MAX_SWEEPS);
        full = search.full(&best.x);
    }
    Found {
        search: k,
        starts,
        best_start,
        best,
        full,
    }
}

/// The axis models (M0 given or the workspace mean) and whether M0 was given.
fn axis_models(
    robot: &Robot,
    facts: &WorkspaceFacts,
) -> Result<(Vec<AxisModel>, Vec<bool>), Error> {
    let mut models = Vec::new();
    let mut given = Vec::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        let (m0, g) = match robot
            .design
            .independent
            .axes
            .get(i)
            .and_then(|s| s.m0.as_ref())
        {
            Some(s) => (s.value, true),
            None => (
                facts.m0_workspace.get(i).copied().unwrap_or(f64::NAN),
                false,
            ),
        };
        let model = AxisModel::from_drive(m0, &joint.drive);
        let w = model.resonance();
        if !(w.is_finite() && w > 0.0 && m0 > 0.0) {
            // bad drive data or M0: the design stage names the field
            super::design(robot, facts)?;
            return Err(Error::invalid(Diagnostic::new(
                &robot.description,
                format!("drive.{}", joint.name),
                "no finite resonance: check the drive data and m0",
            )));
        }
        models.push(model);
        given.push(g);
    }
    Ok((models, given))
}

/// The robot with the tuning as its `[design.independent]` settings.
fn apply(robot: &Robot, axes: &[AxisTuning]) -> Robot {
    let mut r = robot.clone();
    let origin = |joint: &str, key: &str| Origin {
        file: robot.description.clone(),
        field: format!("design.independent.joint.{joint}.{key} (jointgen tune)"),
        position: None,
    };
    for (st, a) in r.design.independent.axes.iter_mut().zip(axes) {
        st.controller = Some(Setting {
            value: ControllerSpec::Place(a.shape[0].spec(5, a.controller)),
            at: origin(&a.joint, "controller_poles"),
        });
        st.observer_poles = Some(Setting {
            value: a.shape[1].spec(6, a.observer),
            at: origin(&a.joint, "observer_poles"),
        });
        st.reference_poles = Some(Setting {
            value: a.shape[1].spec(6, a.reference),
            at: origin(&a.joint, "reference_poles"),
        });
    }
    r
}

/// A path as the user wrote it: forward slashes, no leading `./`.
fn shown(p: &std::path::Path) -> String {
    p.components()
        .filter(|c| !matches!(c, std::path::Component::CurDir))
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

/// `x` rounded to three significant digits, not above `cap`; the value is
/// exactly what its printed digits say.
fn round3(x: f64, cap: f64) -> f64 {
    let e = libm::floor(libm::log10(x)) as i32;
    let decimals = (2 - e).max(0) as usize;
    let scale = libm::pow(10.0, f64::from(2 - e));
    let mut r = libm::round(x * scale) / scale;
    if r > cap {
        r = libm::floor(x * scale) / scale;
    }
    format!("{r:.decimals$}").parse().unwrap_or(r)
}

/// A number as a TOML float: `800.0`, `21.1`.
fn toml_float(x: f64) -> String {
    let s = format!("{x}");
    if s.contains(['.', 'e', 'E', 'i', 'N']) {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML key: bare when it can be.
fn toml_key(k: &str) -> String {
    if !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        k.to_string()
    } else {
        format!("{k:?}")
    }
}

fn fmt_rho(r: Option<f64>) -> String {
    match r {
        Some(r) if r.is_finite() => format!("{r:.6}"),
        _ => "n/a".into(),
    }
}

impl Tuning {
    /// One summary line per changed plant.
    fn plant_lines(&self) -> String {
        let mut s = String::new();
        for v in &self.robust {
            let _ = writeln!(
                s,
                "  plant with {}: spectral radius {:.6}{} (sample {} of {})",
                v.label,
                v.radius,
                if v.radius < 1.0 {
                    " < 1"
                } else {
                    " >= 1: UNSTABLE"
                },
                v.worst_index,
                self.samples
            );
        }
        s
    }

    /// The `[design.independent]` tables as TOML, commented with the
    /// achieved radius and the command that redoes them: paste them in place
    /// of the description's `[design.independent]` tables.
    pub fn to_toml(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# From `jointgen tune {}{}` (rerun it to redo this tuning).",
            self.description, self.flags
        );
        let _ = writeln!(
            s,
            "# Pole radii in rad/s; the reference observer is 2.5x the controller."
        );
        let nominal_stable = self.spectral_radius < 1.0;
        if nominal_stable {
            let _ = writeln!(
                s,
                "# Coupled check: spectral radius {:.6}, the largest over the {} workspace",
                self.spectral_radius, self.samples
            );
            let _ = writeln!(
                s,
                "# samples (sample {}); the slowest mode decays at {:.1} rad/s.",
                self.worst_index,
                -libm::log(self.spectral_radius) / self.ts
            );
        } else {
            let _ = writeln!(
                s,
                "# UNSTABLE: no stable tuning was found. The best has spectral radius {:.6}",
                self.spectral_radius
            );
            let _ = writeln!(
                s,
                "# >= 1 (sample {} of {}): it fails the coupled check; see the evidence that",
                self.worst_index, self.samples
            );
            let _ = writeln!(s, "# `jointgen tune` prints on stderr.");
        }
        for v in &self.robust {
            let _ = writeln!(
                s,
                "# On the plant with {}: spectral radius {:.6} (sample {}){}.",
                v.label,
                v.radius,
                v.worst_index,
                if v.radius < 1.0 { "" } else { ": UNSTABLE" }
            );
        }
        if nominal_stable && !self.stable {
            let _ = writeln!(
                s,
                "# UNSTABLE on a changed plant: the search found no tuning stable on every plant;"
            );
            let _ = writeln!(
                s,
                "# these tables pass `jointgen check` (the nominal plant), not the changed one."
            );
        }
        let _ = writeln!(s, "[design.independent]");
        match (nominal_stable, self.warn) {
            (true, true) => {
                let _ = writeln!(
                    s,
                    "# (the description's coupled_check = \"warn\" is not needed: this tuning passes)"
                );
            }
            (false, true) => {
                let _ = writeln!(
                    s,
                    "# Kept from the description: no stable tuning exists for it (the evidence"
                );
                let _ = writeln!(
                    s,
                    "# is in the summary of `jointgen tune`), so the coupled check only warns."
                );
                let _ = writeln!(s, "coupled_check = \"warn\"");
            }
            (false, false) => {
                let _ = writeln!(
                    s,
                    "# To generate anyway, with a loud warning and the reason in a comment:"
                );
                let _ = writeln!(s, "# coupled_check = \"warn\"");
            }
            (true, false) => {}
        }
        if self.axes.iter().all(|a| !a.m0_given) {
            let _ = writeln!(s, "# m0: the workspace mean of M_ii (the default).");
        }
        for a in &self.axes {
            let _ = writeln!(s);
            let _ = writeln!(s, "[design.independent.joint.{}]", toml_key(&a.joint));
            let _ = writeln!(
                s,
                "# resonance {:.1} rad/s: controller {:.2}x, observer {:.2}x",
                a.resonance,
                a.controller / a.resonance,
                a.observer / a.resonance
            );
            if a.m0_given {
                let _ = writeln!(s, "m0 = {}", toml_float(a.m0));
            }
            let _ = writeln!(s, "controller_poles = {}", a.shape[0].toml(5, a.controller));
            let _ = writeln!(s, "observer_poles = {}", a.shape[1].toml(6, a.observer));
            let _ = writeln!(s, "reference_poles = {}", a.shape[1].toml(6, a.reference));
        }
        s
    }

    /// What was found and tried, for stderr: the radius and worst sample,
    /// the starts, the objective's two phases; when no stable tuning was
    /// found the evidence and what would make a stable tuning exist.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "tune `{}`: {} axes, Ts = {} s, every pole |s| Ts <= {TUNE_MAX_POLE_TS}",
            self.robot,
            self.axes.len(),
            self.ts
        );
        match &self.baseline {
            Ok(r) => {
                let _ = writeln!(
                    s,
                    "the description's own settings: spectral radius {r:.6}{}",
                    if *r < 1.0 { "" } else { " (unstable)" }
                );
            }
            Err(why) => {
                let _ = writeln!(s, "the description's own settings: {why}");
            }
        }
        let first = SEARCH_SAMPLES.min(self.samples);
        let seeded = first * (1 + self.robust.len());
        let extra = &self.search_samples[seeded.min(self.search_samples.len())..];
        let _ = writeln!(
            s,
            "search samples: {} of {}{} (the first {first}{}{})",
            self.search_samples.len(),
            self.samples * (1 + self.robust.len()),
            if self.robust.is_empty() {
                String::new()
            } else {
                format!(
                    ", {} per plant; index k S + s is sample s of plant k, 0 the nominal one",
                    self.samples
                )
            },
            if self.robust.is_empty() {
                ""
            } else {
                " of every plant"
            },
            if extra.is_empty() {
                String::new()
            } else {
                format!(" and, from the verifications, {extra:?}")
            }
        );
        let _ = writeln!(
            s,
            "screened {} starts (4 pole patterns x the defaults, staggered observer speeds, {HALTON_STARTS} Halton points); the best:",
            self.starts.len()
        );
        for (k, st) in self.starts.iter().enumerate() {
            let Some(first) = st.first else {
                continue;
            };
            let _ = writeln!(
                s,
                "  {:<70} rho {} -> {first:.6}{}{}",
                st.label,
                fmt_rho(st.initial),
                st.second.map_or(String::new(), |f| format!(" -> {f:.6}")),
                if k == self.best_start {
                    " (refined)"
                } else {
                    ""
                }
            );
        }
        let _ = writeln!(s, "smallest rho found: {:.6} (all samples)", self.refined);
        if self.refined < 1.0 {
            let cap = self.refined.max(libm::exp(-COMFORT_DECAY * self.ts));
            match self.performance {
                Some(p) => {
                    let _ = writeln!(
                        s,
                        "faster controllers within rho <= {cap:.6}: rho {p:.6}, controllers {:.2}x faster (geometric mean)",
                        self.speedup
                    );
                }
                None => {
                    let _ = writeln!(s, "faster controllers within rho <= {cap:.6}: none found");
                }
            }
        }
        let _ = writeln!(s, "{} candidates evaluated", self.evaluations);
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "joint              resonance  controller          observer            reference"
        );
        for a in &self.axes {
            let _ = writeln!(
                s,
                "{:<18} {:<10.2} {:<8} ({:.2}x)    {:<8} ({:.2}x)  {} ({}/{})",
                a.joint,
                a.resonance,
                toml_float(a.controller),
                a.controller / a.resonance,
                toml_float(a.observer),
                a.observer / a.resonance,
                toml_float(a.reference),
                a.shape[0].name(),
                a.shape[1].name()
            );
        }
        let q = self
            .axes
            .iter()
            .zip(&self.worst_sample)
            .map(|(a, v)| format!("{} = {v:.4}", a.joint))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(s);
        if self.spectral_radius < 1.0 {
            let _ = writeln!(
                s,
                "coupled check: spectral radius {:.6} < 1 (margin {:.6}; slowest decay {:.1} rad/s) at {q} (sample {} of {})",
                self.spectral_radius,
                1.0 - self.spectral_radius,
                -libm::log(self.spectral_radius) / self.ts,
                self.worst_index,
                self.samples
            );
            s.push_str(&self.plant_lines());
            if !self.stable {
                let _ = writeln!(
                    s,
                    "NO TUNING FOUND THAT IS STABLE ON EVERY PLANT: the nominal plant is stable, a changed one is not; milder changes, a shorter design.sample_time (faster observers) or motor-side sensing (`measured = \"motor\"`) may make one exist"
                );
            }
            return s;
        }
        s.push_str(&self.plant_lines());
        let _ = writeln!(
            s,
            "NO STABLE TUNING FOUND: the smallest spectral radius is {:.6} >= 1, at {q} (sample {} of {})",
            self.spectral_radius, self.worst_index, self.samples
        );
        let _ = writeln!(s, "evidence:");
        let _ = writeln!(s, "  every start above ended unstable; the couplings:");
        for l in &self.coupling {
            let _ = writeln!(s, "    {l}");
        }
        let _ = writeln!(
            s,
            "  each axis alone (couplings removed, over its own M_ii range), best rho:"
        );
        for a in &self.alone {
            let _ = write!(
                s,
                "    {:<18} M_ii {:.4} .. {:.4} ({:.1}x): {:.6}",
                a.joint,
                a.range.0,
                a.range.1,
                a.range.1 / a.range.0,
                a.radius
            );
            match a.radius_mid {
                Some(r) => {
                    let _ = writeln!(
                        s,
                        "  UNSTABLE even alone; with m0 = {:.4} (the geometric midpoint): {r:.6}",
                        libm::sqrt(a.range.0 * a.range.1)
                    );
                }
                None => {
                    let _ = writeln!(s);
                }
            }
        }
        let _ = writeln!(
            s,
            "what would make a stable tuning exist (best rho of a shorter search with one change each):"
        );
        for e in &self.experiments {
            let _ = writeln!(
                s,
                "  {:<66} rho {:.6}{}",
                e.change,
                e.radius,
                if e.radius < 1.0 { "  stable" } else { "" }
            );
        }
        let helps: Vec<&str> = self
            .experiments
            .iter()
            .filter(|e| e.radius < 1.0)
            .map(|e| e.change.as_str())
            .collect();
        if helps.is_empty() {
            let _ = writeln!(
                s,
                "  none of these suffices alone: combine them, narrow the joint ranges where M_ii varies most, or measure on the motor side"
            );
        } else {
            let _ = writeln!(s, "  so: {}", helps.join("; or "));
        }
        s
    }
}

/// The strength of the couplings, one line per joint.
fn coupling_lines(robot: &Robot, facts: &WorkspaceFacts, models: &[AxisModel]) -> Vec<String> {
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
fn diagonal_range(facts: &WorkspaceFacts, i: usize) -> (f64, f64) {
    facts
        .mass_matrices
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), m| {
            (lo.min(m[i][i]), hi.max(m[i][i]))
        })
}

/// The facts of axis i alone: M_ii, the diagonal gravity stiffness and damping.
fn axis_facts(facts: &WorkspaceFacts, i: usize) -> WorkspaceFacts {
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
fn experiment_radius(
    models: &[AxisModel],
    facts: &WorkspaceFacts,
    ts: f64,
    shape: [Shape; 2],
    order: &[usize],
    x: &[f64],
) -> f64 {
    let Some(plants) = Plants::new(models, facts, ts) else {
        return f64::INFINITY;
    };
    let counters = Counters::default();
    let problems = [Problem::new(models, &plants, ts, shape, &counters)];
    let mut searches: Vec<Search> = problems.iter().map(Search::new).collect();
    for s in &mut searches {
        s.order = order.to_vec();
    }
    minimise(&mut searches, &EXPERIMENT_EFFORT, Some(x)).full.0
}

/// The best rho of one axis alone on `facts` (evidence).
fn alone_radius(model: AxisModel, facts: &WorkspaceFacts, ts: f64) -> f64 {
    let Some(plants) = Plants::new(&[model], facts, ts) else {
        return f64::INFINITY;
    };
    let counters = Counters::default();
    let problems: Vec<Problem> = SHAPES
        .iter()
        .map(|&shape| Problem::new(&[model], &plants, ts, shape, &counters))
        .collect();
    let mut searches: Vec<Search> = problems.iter().map(Search::new).collect();
    minimise(&mut searches, &ALONE_EFFORT, None).full.0
}

/// Each axis alone over its own inertia range (evidence).
fn alone(robot: &Robot, facts: &WorkspaceFacts, models: &[AxisModel], ts: f64) -> Vec<AxisAlone> {
    models
        .iter()
        .enumerate()
        .map(|(i, model)| {
            let f = axis_facts(facts, i);
            let radius = alone_radius(*model, &f, ts);
            let range = diagonal_range(facts, i);
            let radius_mid = (radius >= 1.0).then(|| {
                let mut m = *model;
                m.params.m0 = libm::sqrt(range.0 * range.1);
                alone_radius(m, &f, ts)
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
fn experiments(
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
            radius: experiment_radius(&m, facts, t, shape, order, x),
        })
        .collect()
}

/// The sampled full plants (Phi, Gamma) at every workspace sample and the
/// measurement matrix: independent of the tuning, computed once.
struct Plants {
    plants: Vec<(Mat, Mat)>,
    cy: Mat,
    /// Samples per plant (S): plant k's sample s is at index k S + s.
    per_plant: usize,
}

impl Plants {
    /// rho at sample `s` (infinite when not computable).
    fn radius_at(&self, s: usize, ctrls: &[SampledController]) -> f64 {
        let (phi, gamma) = &self.plants[s];
        spectral::spectral_radius(&sampled_loop(phi, gamma, &self.cy, ctrls))
            .filter(|r| r.is_finite())
            .unwrap_or(f64::INFINITY)
    }

    fn new(models: &[AxisModel], facts: &WorkspaceFacts, ts: f64) -> Option<Plants> {
        let drives: Vec<JointDrive> = models
            .iter()
            .map(|m| JointDrive {
                k: m.params.k,
                j: m.params.j,
                d: m.params.d,
                t: m.params.t,
                g: m.params.g,
                measured: m.measured,
            })
            .collect();
        let mut plants = Vec::new();
        let mut cy = Mat::zeros(0, 0);
        for (s, mass) in facts.mass_matrices.iter().enumerate() {
            let (a, b, c) = linearised_model(
                mass,
                facts.gravity_stiffness.get(s)?,
                facts.velocity_damping.get(s)?,
                &drives,
            )?;
            plants.push(zoh_phi_gamma(&a, &b, ts));
            cy = c;
        }
        let per_plant = plants.len();
        Some(Plants {
            plants,
            cy,
            per_plant,
        })
    }
}

/// Work done, for the summary.
#[derive(Default)]
struct Counters {
    evaluations: Cell<usize>,
}

/// One search space: per-axis models, the pole patterns, bounds, and a
/// cache of per-axis sampled controllers.
struct Problem<'a> {
    models: Vec<AxisModel>,
    ts: f64,
    plants: &'a Plants,
    shape: [Shape; 2],
    lo: Vec<f64>,
    hi: Vec<f64>,
    threads: usize,
    cache: RefCell<BTreeMap<(usize, u64, u64), Option<SampledController>>>,
    counters: &'a Counters,
}

impl<'a> Problem<'a> {
    fn new(
        models: &[AxisModel],
        plants: &'a Plants,
        ts: f64,
        shape: [Shape; 2],
        counters: &'a Counters,
    ) -> Problem<'a> {
        let n = models.len();
        let cap = libm::log(TUNE_MAX_POLE_TS / ts);
        let mut lo = vec![0.0; 2 * n];
        let mut hi = vec![0.0; 2 * n];
        for (i, m) in models.iter().enumerate() {
            let w = libm::log(m.resonance());
            hi[i] = (w + libm::log(CONTROLLER_RANGE.1)).min(cap);
            lo[i] = (w + libm::log(CONTROLLER_RANGE.0)).min(hi[i]);
            hi[n + i] = cap;
            lo[n + i] = (w + libm::log(OBSERVER_MIN)).min(cap);
        }
        let threads = if n >= 4 {
            std::thread::available_parallelism()
                .map_or(1, usize::from)
                .min(MAX_THREADS)
        } else {
            1
        };
        Problem {
            models: models.to_vec(),
            ts,
            plants,
            shape,
            lo,
            hi,
            threads,
            cache: RefCell::new(BTreeMap::new()),
            counters,
        }
    }

    fn n(&self) -> usize {
        self.models.len()
    }

    /// (rc, ro) of a point.
    fn radii(&self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.n();
        (
            x[..n].iter().map(|v| libm::exp(*v)).collect(),
            x[n..].iter().map(|v| libm::exp(*v)).collect(),
        )
    }

    /// Into the box, with every observer at least as fast as its controller.
    fn clamp(&self, x: Vec<f64>) -> Vec<f64> {
        let n = self.n();
        let mut y: Vec<f64> = x
            .into_iter()
            .enumerate()
            .map(|(k, v)| v.clamp(self.lo[k], self.hi[k]))
            .collect();
        for i in 0..n {
            y[n + i] = y[n + i].max(y[i]).min(self.hi[n + i]);
        }
        y
    }

    /// Inside the box, every observer at least as fast as its controller.
    fn feasible(&self, x: &[f64]) -> bool {
        let n = self.n();
        (0..2 * n).all(|k| x[k] >= self.lo[k] && x[k] <= self.hi[k])
            && (0..n).all(|i| x[n + i] >= x[i])
    }

    /// The starts: the design defaults, staggered observer speeds and
    /// Halton points of the box.
    fn starts(&self, halton: usize) -> Vec<(String, Vec<f64>)> {
        let n = self.n();
        let ts = self.ts;
        let w: Vec<f64> = self.models.iter().map(AxisModel::resonance).collect();
        let rc: Vec<f64> = w
            .iter()
            .map(|w| libm::log(super::DEFAULT_CONTROLLER_FACTOR * w))
            .collect();
        let top = TUNE_MAX_POLE_TS / ts;
        let point = |ro: Vec<f64>| {
            let mut x = rc.clone();
            x.extend(ro.iter().map(|r| libm::log(*r)));
            self.clamp(x)
        };
        let mut out = vec![(
            "design defaults".to_string(),
            point(
                w.iter()
                    .map(|w| {
                        (super::DEFAULT_OBSERVER_FACTOR * w).min(super::DEFAULT_MAX_POLE_TS / ts)
                    })
                    .collect(),
            ),
        )];
        if n == 1 {
            out.push(("fastest observer".into(), point(vec![top])));
        } else {
            // a factor 3 between neighbours, at most 12 from first to last
            let spread = libm::pow(3.0, (n - 1) as f64).min(12.0);
            let ratio = libm::pow(spread, 1.0 / (n - 1) as f64);
            let down: Vec<f64> = (0..n).map(|i| top / libm::pow(ratio, i as f64)).collect();
            let up: Vec<f64> = down.iter().rev().copied().collect();
            out.push((
                "observers staggered, fastest at the base".into(),
                point(down),
            ));
            out.push(("observers staggered, fastest at the tip".into(), point(up)));
            if n > 2 {
                let alternating = (0..n)
                    .map(|i| if i % 2 == 0 { top } else { top / 3.0 })
                    .collect();
                out.push(("observers alternating fast/slow".into(), point(alternating)));
            }
        }
        // Halton: controllers log-uniform in 0.1 .. 1 w_i, observers in their range
        let bases = primes(2 * n);
        for k in 1..=halton as u64 {
            let x: Vec<f64> = (0..2 * n)
                .map(|d| {
                    let u = radical_inverse(k, bases[d]);
                    if d < n {
                        libm::log(w[d]) + libm::log(0.1) + u * libm::log(10.0)
                    } else {
                        self.lo[d] + u * (self.hi[d] - self.lo[d])
                    }
                })
                .collect();
            out.push((format!("Halton point {k}"), self.clamp(x)));
        }
        out
    }

    /// The sampled controllers of a point, `None` if an axis has none.
    fn controllers(&self, x: &[f64]) -> Option<Vec<SampledController>> {
        let n = self.n();
        let mut cache = self.cache.borrow_mut();
        (0..n)
            .map(|i| {
                let key = (i, x[i].to_bits(), x[n + i].to_bits());
                cache
                    .entry(key)
                    .or_insert_with(|| self.controller(i, libm::exp(x[i]), libm::exp(x[n + i])))
                    .clone()
            })
            .collect()
    }

    fn controller(&self, i: usize, rc: f64, ro: f64) -> Option<SampledController> {
        let cap = TUNE_MAX_POLE_TS / self.ts;
        let [sc, so] = self.shape;
        let spec = AxisSpec {
            kx: KxDesign::Place(sc.poles(5, rc)?),
            observer: so.poles(6, ro)?,
            reference: so.poles(6, (REFERENCE_OVER_CONTROLLER * rc).min(cap))?,
            ts: self.ts,
        };
        let out = design_axis(&self.models[i], &spec).ok()?;
        independent_controller(&out)
    }

    /// The radii at `order` if every one is below `bound`, else `None`
    /// (as soon as one is not; also when the point has no controllers).
    /// The answer does not depend on the number of threads.
    fn eval(&self, x: &[f64], order: &[usize], bound: f64) -> Option<Vec<f64>> {
        let c = &self.counters.evaluations;
        c.set(c.get() + 1);
        let ctrls = self.controllers(x)?;
        let plants = self.plants;
        let threads = self.threads.min(order.len() / 2).max(1);
        if threads == 1 {
            let mut out = Vec::with_capacity(order.len());
            for &s in order {
                let r = plants.radius_at(s, &ctrls);
                if r >= bound {
                    return None;
                }
                out.push(r);
            }
            return Some(out);
        }
        // thread t takes positions t, t + threads, ...; any failure stops all
        let stop = AtomicBool::new(false);
        let (ctrls, stop) = (&ctrls, &stop);
        let parts: Vec<Option<Vec<(usize, f64)>>> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    scope.spawn(move || {
                        let mut part = Vec::new();
                        for (pos, &s) in order.iter().enumerate().skip(t).step_by(threads) {
                            if stop.load(Ordering::Relaxed) {
                                return None;
                            }
                            let r = plants.radius_at(s, ctrls);
                            if r >= bound {
                                stop.store(true, Ordering::Relaxed);
                                return None;
                            }
                            part.push((pos, r));
                        }
                        Some(part)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().ok().flatten())
                .collect()
        });
        let mut out = vec![0.0; order.len()];
        for part in parts {
            for (pos, r) in part? {
                out[pos] = r;
            }
        }
        Some(out)
    }
}

/// A point of the search with its rho on the current sample set.
#[derive(Clone, Debug)]
struct Candidate {
    x: Vec<f64>,
    f: f64,
}

fn max(r: &[f64]) -> f64 {
    r.iter().fold(0.0f64, |a, b| a.max(*b))
}

struct Search<'p> {
    p: &'p Problem<'p>,
    /// The search samples, worst first for the latest accepted point.
    order: Vec<usize>,
}

impl<'p> Search<'p> {
    /// Starts with the first [`SEARCH_SAMPLES`] samples of every plant.
    fn new(p: &'p Problem<'p>) -> Search<'p> {
        let per = p.plants.per_plant.max(1);
        let count = p.plants.plants.len();
        Search {
            p,
            order: (0..count).filter(|k| k % per < SEARCH_SAMPLES).collect(),
        }
    }

    /// The search samples: the first ones by index, then the additions.
    fn order_by_index(&self) -> Vec<usize> {
        let (mut base, mut extra): (Vec<usize>, Vec<usize>) = self
            .order
            .iter()
            .partition(|&&s| s % self.p.plants.per_plant.max(1) < SEARCH_SAMPLES);
        base.sort_unstable();
        extra.sort_unstable();
        base.extend(extra);
        base
    }

    /// Puts the samples in worst-first order for these radii (aligned with
    /// the current order); ties by index.
    fn reorder(&mut self, radii: &[f64]) {
        let mut v: Vec<(f64, usize)> = radii.iter().copied().zip(self.order.clone()).collect();
        v.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        self.order = v.into_iter().map(|(_, s)| s).collect();
    }

    /// A candidate at `x` (rho infinite when not computable).
    fn start(&mut self, x: &[f64]) -> Candidate {
        let f = match self.p.eval(x, &self.order, f64::INFINITY) {
            Some(r) => {
                self.reorder(&r);
                max(&r)
            }
            None => f64::INFINITY,
        };
        Candidate { x: x.to_vec(), f }
    }

    /// rho of a start if it is below `cut` (early exit otherwise).
    fn screen(&mut self, x: &[f64], cut: f64) -> Option<f64> {
        let r = self.p.eval(x, &self.order, cut)?;
        self.reorder(&r);
        Some(max(&r))
    }

    /// The candidate re-evaluated on the current sample set.
    fn rescore(&mut self, c: &Candidate) -> Candidate {
        self.start(&c.x)
    }

    /// Moves `c` to `y` if `y` is feasible and its rho stays below `bound`.
    fn try_move(&mut self, c: &mut Candidate, y: Vec<f64>, bound: f64) -> bool {
        if y == c.x || !self.p.feasible(&y) {
            return false;
        }
        match self.p.eval(&y, &self.order, bound) {
            Some(r) => {
                self.reorder(&r);
                c.f = max(&r);
                c.x = y;
                true
            }
            None => false,
        }
    }

    /// Compass search for the smallest rho.
    fn descend(&mut self, mut c: Candidate, steps: &[f64], sweeps: usize) -> Candidate {
        let dims = c.x.len();
        for &h in steps {
            for _ in 0..sweeps {
                let mut moved = false;
                for k in 0..dims {
                    for dir in [1.0, -1.0] {
                        let mut y = c.x.clone();
                        y[k] = (y[k] + dir * h).clamp(self.p.lo[k], self.p.hi[k]);
                        let bound = if c.f.is_finite() {
                            c.f - IMPROVEMENT
                        } else {
                            f64::INFINITY
                        };
                        if self.try_move(&mut c, y, bound) {
                            moved = true;
                            break;
                        }
                    }
                }
                if !moved {
                    break;
                }
            }
        }
        c
    }

    /// Compass search for faster controllers (larger sum of ln rc_i) with
    /// rho below `cap`: each controller up, its observer kept, up or down.
    fn faster(&mut self, mut c: Candidate, cap: f64) -> Candidate {
        let n = self.p.n();
        for &h in &PERFORMANCE {
            for _ in 0..MAX_SWEEPS {
                let mut moved = false;
                for i in 0..n {
                    for obs in [0.0, 1.0, -1.0] {
                        let mut y = c.x.clone();
                        y[i] = (y[i] + h).min(self.p.hi[i]);
                        y[n + i] = (y[n + i] + obs * h).clamp(self.p.lo[n + i], self.p.hi[n + i]);
                        if y[i] == c.x[i] {
                            break;
                        }
                        if self.try_move(&mut c, y, cap) {
                            moved = true;
                            break;
                        }
                    }
                }
                if !moved {
                    break;
                }
            }
        }
        c
    }

    /// rho on every sample: (max, radii by sample index).
    fn full(&self, x: &[f64]) -> (f64, Vec<f64>) {
        let all: Vec<usize> = (0..self.p.plants.plants.len()).collect();
        match self.p.eval(x, &all, f64::INFINITY) {
            Some(r) => (max(&r), r),
            None => (f64::INFINITY, vec![f64::INFINITY; all.len()]),
        }
    }

    /// Adds the samples outside the set whose rho exceeds `f` (at most
    /// [`ADD_PER_ROUND`], the worst, placed first); whether any was added.
    fn extend(&mut self, radii: &[f64], f: f64) -> bool {
        let mut outside: Vec<(f64, usize)> = radii
            .iter()
            .copied()
            .enumerate()
            .filter(|(s, r)| !self.order.contains(s) && *r > f)
            .map(|(s, r)| (r, s))
            .collect();
        outside.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut order: Vec<usize> = outside.iter().take(ADD_PER_ROUND).map(|p| p.1).collect();
        let added = !order.is_empty();
        order.extend(self.order.iter().copied());
        self.order = order;
        added
    }
}
