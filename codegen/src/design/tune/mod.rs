//! `jointgen tune`: per-axis controller and observer speeds for the largest
//! margin of the coupled check (DESIGN.md §3).
//!
//! # What is searched
//! Per joint i two numbers on a logarithmic scale: the radius `rc_i` of the
//! 5 K_x poles and the radius `ro_i` of the 6 PI-observer poles; and, for
//! the whole robot, the pole pattern of each set ([`Shape`]: Butterworth or
//! all poles real at -R). Where every joint declares a sensor for the
//! position it measures, two more combinations have Kalman PI observers
//! ([`Shape::Kalman`]): the observer's coordinate is then the intensity of
//! the coupling torque's random walk, searched in [`KALMAN_RANGE`], with no
//! order against the controller; their starts are every joint at 1, 30 and
//! 1000 N m / sqrt(s) and the Halton points, their reference observers
//! Butterworth. The reference observer (55) is tied to the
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

mod evidence;
mod render;
mod search;
mod variants;

pub use crate::robot::VaryFactor;
pub use variants::{Vary, plant_variants, variant_flags, vary_variants};

use super::axis::AxisModel;
use super::coupled::{SampledPlant, Sampling};
use super::poles::PoleSet;
use crate::diagnostic::{Diagnostic, display_path};
use crate::dynamics::WorkspaceFacts;
use crate::error::Error;
use crate::robot::{
    ControllerDomain, ControllerSpec, CoupledCheckMode, Origin, PoleSpec, Robot, Setting,
};
use evidence::{alone, coupling_lines, experiments};
use render::{round3, toml_float};
use search::{Counters, MAIN_EFFORT, NoiseBound, Plants, Problem, Search, minimise};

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
pub(super) const IMPROVEMENT: f64 = 1e-7;
/// Sweeps per step size at most (each accepted move lowers rho).
pub(super) const MAX_SWEEPS: usize = 40;
/// Rounds of the active-set verification at most.
pub(super) const MAX_ROUNDS: usize = 6;
/// Samples a failed verification adds to the active set, at most.
pub(super) const ADD_PER_ROUND: usize = 8;
/// Threads per candidate at most (n >= 4 only).
pub(super) const MAX_THREADS: usize = 2;

pub(super) const LN2: f64 = std::f64::consts::LN_2;
pub(super) const COARSE: [f64; 2] = [LN2, LN2 / 2.0];
pub(super) const FINE: [f64; 2] = [LN2 / 4.0, LN2 / 8.0];
pub(super) const PERFORMANCE: [f64; 3] = [LN2 / 2.0, LN2 / 4.0, LN2 / 8.0];

/// The pole pattern of a tuned pole set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Shape {
    /// `{ butterworth = R }`.
    Butterworth,
    /// All poles at -R (printed as an explicit list).
    Real,
    /// Observers only: the Kalman PI observer of the measured sensor
    /// (`observer_kalman = { disturbance_noise = R }`: R is the intensity,
    /// N m / sqrt(s), not a radius); its reference observer is Butterworth.
    Kalman,
}

impl Shape {
    pub(super) fn poles(self, order: usize, radius: f64) -> Option<PoleSet> {
        match self {
            Shape::Butterworth | Shape::Kalman => PoleSet::butterworth(order, radius).ok(),
            Shape::Real => PoleSet::from_list(&vec![[-radius, 0.0]; order], order).ok(),
        }
    }

    /// The pattern of the reference observer tied to this observer pattern.
    pub(super) fn reference(self) -> Shape {
        match self {
            Shape::Kalman => Shape::Butterworth,
            other => other,
        }
    }

    /// The name in the summary.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Butterworth => "butterworth",
            Shape::Real => "real",
            Shape::Kalman => "kalman",
        }
    }

    pub(super) fn spec(self, order: usize, radius: f64) -> PoleSpec {
        match self {
            Shape::Butterworth | Shape::Kalman => PoleSpec::Butterworth { radius },
            Shape::Real => PoleSpec::List(vec![[-radius, 0.0]; order]),
        }
    }

    pub(super) fn toml(self, order: usize, radius: f64) -> String {
        match self {
            Shape::Butterworth => format!("{{ butterworth = {} }}", toml_float(radius)),
            Shape::Kalman => format!("{{ disturbance_noise = {} }}", toml_float(radius)),
            Shape::Real => {
                let p = format!("[{}, 0.0]", toml_float(-radius));
                format!("[{}]", vec![p; order].join(", "))
            }
        }
    }
}

/// The four pattern combinations (K_x, observers) the search tries.
pub(super) const SHAPES: [[Shape; 2]; 4] = [
    [Shape::Butterworth, Shape::Butterworth],
    [Shape::Butterworth, Shape::Real],
    [Shape::Real, Shape::Butterworth],
    [Shape::Real, Shape::Real],
];
/// The Kalman-observer combinations, searched besides [`SHAPES`] where
/// every joint declares a sensor for the position it measures.
pub(super) const KALMAN_SHAPES: [[Shape; 2]; 2] = [
    [Shape::Butterworth, Shape::Kalman],
    [Shape::Real, Shape::Kalman],
];
/// The range of `disturbance_noise` a Kalman observer is searched in
/// (N m / sqrt(s)).
pub const KALMAN_RANGE: (f64, f64) = (1e-2, 1e5);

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
    /// Per joint, the RMS of u (V) from the declared sensor noise at that
    /// sample (`None` without such sensors or when unstable).
    pub u_noise_rms: Option<Vec<f64>>,
    /// Its index.
    pub worst_index: usize,
    /// Number of workspace samples.
    pub samples: usize,
    /// rho < 1 (and no other fatal check).
    pub stable: bool,
    /// The description sets `coupled_check = "warn"` (printed again).
    pub warn: bool,
    /// The description's `max_u_noise` where it is not the default (printed
    /// again: the search kept to it).
    pub max_u_noise: Option<f64>,
    /// The description sets `controller_domain = "discrete"` (printed
    /// again: the search designed K_x on the ZOH model).
    pub discrete: bool,
    /// The description's `robust` box (printed again: `check` verifies
    /// it, and `tune` searched it where no changed plant was given).
    pub robust_box: Option<Vec<(VaryFactor, f64, f64)>>,
    /// rho of the description's own settings (`Err`: why there is none).
    pub baseline: Result<f64, String>,
    /// Pole-pattern combinations searched: 4, and 6 with the Kalman
    /// observers where every joint declares its measured sensor.
    pub patterns: usize,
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
    let (plants, ranges) = all_plants(robot, facts, &models, variants)?;
    let counters = Counters::default();
    let kalman = plants.variances.iter().all(Option::is_some);
    let problems: Vec<Problem> = SHAPES
        .iter()
        .chain(KALMAN_SHAPES.iter().filter(|_| kalman))
        .map(|&shape| Problem::new(&models, &plants, ts, shape, &counters))
        .collect();
    let patterns = problems.len();
    let mut searches: Vec<Search> = problems.iter().map(Search::new).collect();

    // The pole patterns are searched as without sensors; the Kalman ones
    // separately (their starts must not crowd the poles' out of the
    // screening), and they win only with a smaller radius.
    let (poles, kalmans) = searches.split_at_mut(SHAPES.len());
    let mut found = minimise(poles, &MAIN_EFFORT, None);
    if !kalmans.is_empty() {
        let other = minimise(kalmans, &MAIN_EFFORT, None);
        let offset = found.starts.len();
        if other.full.0 < found.full.0 - IMPROVEMENT {
            let mut starts = std::mem::take(&mut found.starts);
            starts.extend(other.starts);
            found = search::Found {
                search: SHAPES.len() + other.search,
                best_start: offset + other.best_start,
                starts,
                ..other
            };
        } else {
            found.starts.extend(other.starts);
        }
    }
    let (best_start, starts, best, full) = (found.best_start, found.starts, found.best, found.full);
    let search = &mut searches[found.search];
    let problem = search.p;
    let refined = full.0;
    let (chosen, performance, speedup) = faster_controllers(search, &best, refined, ts);

    // Round, verify with the design stage.
    let axes = rounded_axes(robot, &models, &given, problem, &chosen);
    let design = super::design(&apply(robot, &axes), facts)?;
    if design
        .checks
        .iter()
        .any(|c| c.fatal && !matches!(c.condition.as_str(), "coupled" | "robust"))
    {
        // an axis the independent controller cannot serve at all (the
        // coupled loops, nominal and on the declared box, are what the
        // search and its changed plants report)
        design.require_stable()?;
    }
    let spectral_radius = design.coupled.spectral_radius.unwrap_or(f64::INFINITY);
    let worst_sample = design.coupled.worst_sample.clone().unwrap_or_default();
    let worst_index = facts
        .samples
        .iter()
        .position(|s| *s == worst_sample)
        .unwrap_or(0);
    let robust = variant_radii(search, &axes, &ranges);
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
        description: display_path(&robot.description),
        ts,
        axes,
        spectral_radius,
        worst_sample,
        u_noise_rms: design.coupled.u_noise_rms.clone(),
        worst_index,
        samples: facts.mass_matrices.len(),
        stable,
        warn: robot.design.independent.coupled_check == CoupledCheckMode::Warn,
        max_u_noise: {
            let b = robot.design.independent.max_u_noise;
            (b != crate::robot::DEFAULT_MAX_U_NOISE).then_some(b)
        },
        discrete: robot.design.independent.controller_domain == ControllerDomain::Discrete,
        robust_box: robot
            .design
            .independent
            .robust
            .as_ref()
            .map(|s| s.value.clone()),
        baseline,
        patterns,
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

/// A variant's plants in the search: its label and its index range in
/// [`Plants::plants`].
type VariantRange = (String, usize, usize);

/// The sampled plants of the nominal robot followed by every variant's.
fn all_plants(
    robot: &Robot,
    facts: &WorkspaceFacts,
    models: &[AxisModel],
    variants: &[PlantVariant],
) -> Result<(Plants, Vec<VariantRange>), Error> {
    let file = &robot.description;
    let ts = robot.design.sample_time;
    let n = robot.dof();
    let sampling = Sampling {
        ts,
        delay: robot.design.delay,
    };
    let domain = robot.design.independent.controller_domain;
    let mut plants = Plants::new(models, facts, sampling, domain).ok_or_else(|| {
        Error::invalid(Diagnostic::new(
            file,
            "design.independent",
            "the linearised full model is singular at a workspace sample",
        ))
    })?;
    plants.noise = noise_bounds(robot, models, sampling);
    plants.variances = models
        .iter()
        .zip(&robot.joints)
        .map(|(m, j)| {
            j.drive.sensors.position(m.measured).map(|s| {
                s.variance()
                    .max(super::estimator::POSITION_FLOOR * super::estimator::POSITION_FLOOR)
            })
        })
        .collect();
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
        let more = Plants::new(&changed, &v.facts, sampling, domain).ok_or_else(|| {
            Error::invalid(Diagnostic::new(
                file,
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
    Ok((plants, ranges))
}

/// The command-noise bound of every axis that declares a voltage limit and
/// a non-ideal sensor for its measured position: `max_u_noise` of the
/// limit, on the per-axis loop sampled like the coupled one.
fn noise_bounds(
    robot: &Robot,
    models: &[AxisModel],
    sampling: Sampling,
) -> Vec<Option<NoiseBound>> {
    let fraction = robot.design.independent.max_u_noise;
    models
        .iter()
        .zip(&robot.joints)
        .map(|(m, j)| {
            let limit = j.drive.voltage_limit?;
            let variance = j.drive.sensors.position(m.measured)?.variance();
            (variance > 0.0).then(|| NoiseBound {
                plant: SampledPlant::new(&m.a(), &m.b(), sampling),
                c: m.c(),
                variance,
                bound: fraction * limit,
            })
        })
        .collect()
}

/// Phase 2 of the objective: faster controllers within a comfortable
/// margin. Returns the chosen point, its radius (when it moved) and the
/// factor gained on the geometric mean of the controller radii.
fn faster_controllers(
    search: &mut Search<'_>,
    best: &search::Candidate,
    refined: f64,
    ts: f64,
) -> (Vec<f64>, Option<f64>, f64) {
    let n = search.p.n();
    let mut chosen = best.x.clone();
    let mut performance = None;
    let mut speedup = 1.0;
    if refined >= 1.0 {
        return (chosen, performance, speedup);
    }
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
        let r = search.rescore(best);
        fast = search.faster(r, cap);
    }
    (chosen, performance, speedup)
}

/// The chosen point as printed: radii rounded to three digits.
fn rounded_axes(
    robot: &Robot,
    models: &[AxisModel],
    given: &[bool],
    problem: &Problem<'_>,
    chosen: &[f64],
) -> Vec<AxisTuning> {
    let ts = robot.design.sample_time;
    let (rc, ro) = problem.radii(chosen);
    let cap = TUNE_MAX_POLE_TS / ts;
    robot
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
                observer: if problem.shape[1] == Shape::Kalman {
                    round3(ro[i], f64::INFINITY)
                } else {
                    round3(ro[i], cap)
                },
                reference: round3((REFERENCE_OVER_CONTROLLER * controller).min(cap), cap),
            }
        })
        .collect()
}

/// The printed (rounded) tuning on every variant.
fn variant_radii(
    search: &Search<'_>,
    axes: &[AxisTuning],
    ranges: &[VariantRange],
) -> Vec<VariantRadius> {
    if ranges.is_empty() {
        return Vec::new();
    }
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
        if a.shape[1] == Shape::Kalman {
            st.observer_poles = None;
            st.observer_kalman = Some(Setting {
                value: a.observer,
                at: origin(&a.joint, "observer_kalman"),
            });
        } else {
            st.observer_kalman = None;
            st.observer_poles = Some(Setting {
                value: a.shape[1].spec(6, a.observer),
                at: origin(&a.joint, "observer_poles"),
            });
        }
        st.reference_poles = Some(Setting {
            value: a.shape[1].reference().spec(6, a.reference),
            at: origin(&a.joint, "reference_poles"),
        });
    }
    r
}
