//! The search of `jointgen tune` (the module docs of [`super`] say what it
//! does): the sampled full plants, the search space of one pole-pattern
//! combination, the compass search with its active set of samples, and the
//! effort levels of the main search and the evidence searches.

use std::cell::{Cell, RefCell};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};

use super::super::axis::{
    AxisModel, AxisSpec, KalmanObserver, KxDesign, SampledController, design_axis,
};
use super::super::coupled::{JointDrive, SampledPlant, Sampling, linearised_model};
use super::super::dense::Mat;
use super::super::noise::u_noise_rms;
use super::super::{independent_controller, spectral};
use super::{
    ADD_PER_ROUND, COARSE, CONTROLLER_RANGE, FINE, HALTON_STARTS, IMPROVEMENT, KALMAN_RANGE, KEEP,
    LN2, MAX_ROUNDS, MAX_SWEEPS, MAX_THREADS, OBSERVER_MIN, PERFORMANCE, REFERENCE_OVER_CONTROLLER,
    SCREEN_KEEP, SEARCH_SAMPLES, Shape, StartReport, TUNE_MAX_POLE_TS,
};
use crate::dynamics::WorkspaceFacts;
use crate::dynamics::workspace::{primes, radical_inverse};
use crate::robot::ControllerDomain;

/// How hard [`minimise`] tries.
pub(super) struct Effort {
    /// Halton starts per pattern combination.
    pub(super) halton: usize,
    /// Screened starts that get the steps of a factor 2.
    pub(super) screen_keep: usize,
    /// Of those, the ones that get the steps of 2^1/2.
    pub(super) keep: usize,
    /// The refinement's steps.
    pub(super) fine: &'static [f64],
    /// Active-set rounds at most.
    pub(super) rounds: usize,
}

/// The main search.
pub(super) const MAIN_EFFORT: Effort = Effort {
    halton: HALTON_STARTS,
    screen_keep: SCREEN_KEEP,
    keep: KEEP,
    fine: &FINE,
    rounds: MAX_ROUNDS,
};

/// One axis alone (evidence; cheap, n = 1).
pub(super) const ALONE_EFFORT: Effort = Effort {
    halton: 16,
    screen_keep: 4,
    keep: 2,
    fine: &FINE,
    rounds: MAX_ROUNDS,
};

/// A search with one change (evidence): the best of the structured starts
/// and the tuning found without the change, refined to steps of 2^1/4.
pub(super) const EXPERIMENT_EFFORT: Effort = Effort {
    halton: 0,
    screen_keep: 1,
    keep: 1,
    fine: &[LN2 / 4.0],
    rounds: 1,
};

/// What [`minimise`] found.
pub(super) struct Found {
    /// Index of the search (pattern combination).
    pub(super) search: usize,
    pub(super) starts: Vec<StartReport>,
    pub(super) best_start: usize,
    pub(super) best: Candidate,
    /// rho on all samples and per sample.
    pub(super) full: (f64, Vec<f64>),
}

/// Phase 1 and the refinement: screen every start of every pattern
/// combination; the best `screen_keep` get the steps of a factor 2, the
/// best `keep` of those the steps of 2^1/2, the best one the fine steps,
/// with the active set.
pub(super) fn minimise(
    searches: &mut [Search<'_>],
    effort: &Effort,
    extra: Option<&[f64]>,
) -> Found {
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

/// The sampled full plants (Phi, Gamma) at every workspace sample and the
/// measurement matrix: independent of the tuning, computed once.
pub(super) struct Plants {
    pub(super) plants: Vec<SampledPlant>,
    pub(super) cy: Mat,
    /// Samples per plant (S): plant k's sample s is at index k S + s.
    pub(super) per_plant: usize,
    /// How they are sampled.
    pub(super) sampling: Sampling,
    /// Per axis, the command-noise bound the tuning keeps to (`None`: the
    /// joint declares no voltage limit or no sensor for its measured
    /// position, or the sensor is ideal).
    pub(super) noise: Vec<Option<NoiseBound>>,
    /// Per axis, the variance of its measured position's sensor (floored;
    /// `None`: no sensor): what a Kalman observer is designed for.
    pub(super) variances: Vec<Option<f64>>,
    /// Where the candidates' K_x and regulator equations are solved (the
    /// description's `controller_domain`).
    pub(super) domain: ControllerDomain,
}

/// The command-noise constraint of one axis: the per-axis loop (plant at
/// M0, its own controller) fed white noise of the measured sensor's
/// variance must give `RMS u <= bound` ([`crate::design::noise`]). The
/// per-axis loop leaves out the couplings; the verification reports the
/// coupled loop's figure.
pub(super) struct NoiseBound {
    pub(super) plant: SampledPlant,
    pub(super) c: Mat,
    pub(super) variance: f64,
    /// V.
    pub(super) bound: f64,
}

impl NoiseBound {
    /// The axis's command-noise RMS with `ctrl` (infinite when the
    /// per-axis loop is not stable).
    pub(super) fn rms(&self, ctrl: &SampledController) -> f64 {
        u_noise_rms(
            &self.plant,
            &self.c,
            std::slice::from_ref(ctrl),
            &[self.variance],
        )
        .map_or(f64::INFINITY, |v| v[0])
    }

    pub(super) fn holds(&self, ctrl: &SampledController) -> bool {
        self.rms(ctrl) <= self.bound
    }
}

impl Plants {
    /// rho at sample `s` (infinite when not computable).
    pub(super) fn radius_at(&self, s: usize, ctrls: &[SampledController]) -> f64 {
        spectral::spectral_radius(&self.plants[s].closed_loop(&self.cy, ctrls))
            .filter(|r| r.is_finite())
            .unwrap_or(f64::INFINITY)
    }

    pub(super) fn new(
        models: &[AxisModel],
        facts: &WorkspaceFacts,
        sampling: Sampling,
        domain: ControllerDomain,
    ) -> Option<Plants> {
        let drives: Vec<JointDrive> = models.iter().map(JointDrive::from).collect();
        let mut plants = Vec::new();
        let mut cy = Mat::zeros(0, 0);
        for (s, mass) in facts.mass_matrices.iter().enumerate() {
            let (a, b, c) = linearised_model(
                mass,
                facts.gravity_stiffness.get(s)?,
                facts.velocity_damping.get(s)?,
                &drives,
            )?;
            plants.push(SampledPlant::new(&a, &b, sampling));
            cy = c;
        }
        let per_plant = plants.len();
        Some(Plants {
            plants,
            cy,
            per_plant,
            sampling,
            noise: Vec::new(),
            variances: Vec::new(),
            domain,
        })
    }
}

/// Work done, for the summary.
#[derive(Default)]
pub(super) struct Counters {
    pub(super) evaluations: Cell<usize>,
}

/// One search space: per-axis models, the pole patterns, bounds, and a
/// cache of per-axis sampled controllers.
pub(super) struct Problem<'a> {
    pub(super) models: Vec<AxisModel>,
    pub(super) ts: f64,
    pub(super) plants: &'a Plants,
    pub(super) shape: [Shape; 2],
    pub(super) lo: Vec<f64>,
    pub(super) hi: Vec<f64>,
    pub(super) threads: usize,
    pub(super) cache: RefCell<BTreeMap<(usize, u64, u64), Option<SampledController>>>,
    pub(super) counters: &'a Counters,
}

impl<'a> Problem<'a> {
    pub(super) fn new(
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
            if shape[1] == Shape::Kalman {
                // the Kalman observer's intensity, not a radius
                hi[n + i] = libm::log(KALMAN_RANGE.1);
                lo[n + i] = libm::log(KALMAN_RANGE.0);
            } else {
                hi[n + i] = cap;
                lo[n + i] = (w + libm::log(OBSERVER_MIN)).min(cap);
            }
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

    pub(super) fn n(&self) -> usize {
        self.models.len()
    }

    /// (rc, ro) of a point.
    pub(super) fn radii(&self, x: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let n = self.n();
        (
            x[..n].iter().map(|v| libm::exp(*v)).collect(),
            x[n..].iter().map(|v| libm::exp(*v)).collect(),
        )
    }

    /// Into the box, with every observer at least as fast as its controller.
    pub(super) fn clamp(&self, x: Vec<f64>) -> Vec<f64> {
        let n = self.n();
        let mut y: Vec<f64> = x
            .into_iter()
            .enumerate()
            .map(|(k, v)| v.clamp(self.lo[k], self.hi[k]))
            .collect();
        if self.shape[1] != Shape::Kalman {
            for i in 0..n {
                y[n + i] = y[n + i].max(y[i]).min(self.hi[n + i]);
            }
        }
        y
    }

    /// Inside the box, every observer at least as fast as its controller
    /// (a Kalman observer's coordinate is its intensity: no such order).
    pub(super) fn feasible(&self, x: &[f64]) -> bool {
        let n = self.n();
        (0..2 * n).all(|k| x[k] >= self.lo[k] && x[k] <= self.hi[k])
            && (self.shape[1] == Shape::Kalman || (0..n).all(|i| x[n + i] >= x[i]))
    }

    /// The starts: the design defaults, staggered observer speeds and
    /// Halton points of the box.
    pub(super) fn starts(&self, halton: usize) -> Vec<(String, Vec<f64>)> {
        let n = self.n();
        let ts = self.ts;
        let w: Vec<f64> = self.models.iter().map(AxisModel::resonance).collect();
        let rc: Vec<f64> = w
            .iter()
            .map(|w| libm::log(crate::design::DEFAULT_CONTROLLER_FACTOR * w))
            .collect();
        let top = TUNE_MAX_POLE_TS / ts;
        let point = |ro: Vec<f64>| {
            let mut x = rc.clone();
            x.extend(ro.iter().map(|r| libm::log(*r)));
            self.clamp(x)
        };
        if self.shape[1] == Shape::Kalman {
            // intensities: every joint alike at three levels, then Halton
            let mut out: Vec<(String, Vec<f64>)> = [1.0, 30.0, 1000.0]
                .iter()
                .map(|&sw| {
                    (
                        format!("Kalman observers at {sw} N m/s^0.5"),
                        point(vec![sw; n]),
                    )
                })
                .collect();
            out.extend(self.halton_points(halton, &w));
            return out;
        }
        let mut out = vec![(
            "design defaults".to_string(),
            point(
                w.iter()
                    .map(|w| {
                        (crate::design::DEFAULT_OBSERVER_FACTOR * w)
                            .min(crate::design::DEFAULT_MAX_POLE_TS / ts)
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
        out.extend(self.halton_points(halton, &w));
        out
    }

    /// Halton points: controllers log-uniform in 0.1 .. 1 w_i, observers in
    /// their range.
    fn halton_points(&self, halton: usize, w: &[f64]) -> Vec<(String, Vec<f64>)> {
        let n = self.n();
        let bases = primes(2 * n);
        (1..=halton as u64)
            .map(|k| {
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
                (format!("Halton point {k}"), self.clamp(x))
            })
            .collect()
    }

    /// The sampled controllers of a point, `None` if an axis has none.
    pub(super) fn controllers(&self, x: &[f64]) -> Option<Vec<SampledController>> {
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

    pub(super) fn controller(&self, i: usize, rc: f64, ro: f64) -> Option<SampledController> {
        let cap = TUNE_MAX_POLE_TS / self.ts;
        let [sc, so] = self.shape;
        let kalman = match so {
            Shape::Kalman => Some(KalmanObserver {
                disturbance_noise: ro,
                variance: (*self.plants.variances.get(i)?)?,
            }),
            _ => None,
        };
        let spec = AxisSpec {
            kx: KxDesign::Place(sc.poles(5, rc)?),
            // a Kalman observer's poles are its own: this set is not used
            observer: so.poles(6, if kalman.is_some() { cap } else { ro })?,
            reference: so
                .reference()
                .poles(6, (REFERENCE_OVER_CONTROLLER * rc).min(cap))?,
            ts: self.ts,
            // the controllers compensate the delay the plants are sampled with
            delay: self.plants.sampling.delay,
            kalman,
            domain: self.plants.domain,
        };
        let out = design_axis(&self.models[i], &spec).ok()?;
        let ctrl = independent_controller(&out)?;
        match self.plants.noise.get(i) {
            Some(Some(bound)) if !bound.holds(&ctrl) => None,
            _ => Some(ctrl),
        }
    }

    /// The radii at `order` if every one is below `bound`, else `None`
    /// (as soon as one is not; also when the point has no controllers).
    /// The answer does not depend on the number of threads.
    pub(super) fn eval(&self, x: &[f64], order: &[usize], bound: f64) -> Option<Vec<f64>> {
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
pub(super) struct Candidate {
    pub(super) x: Vec<f64>,
    pub(super) f: f64,
}

pub(super) fn max(r: &[f64]) -> f64 {
    r.iter().fold(0.0f64, |a, b| a.max(*b))
}

pub(super) struct Search<'p> {
    pub(super) p: &'p Problem<'p>,
    /// The search samples, worst first for the latest accepted point.
    pub(super) order: Vec<usize>,
}

impl<'p> Search<'p> {
    /// Starts with the first [`SEARCH_SAMPLES`] samples of every plant.
    pub(super) fn new(p: &'p Problem<'p>) -> Search<'p> {
        let per = p.plants.per_plant.max(1);
        let count = p.plants.plants.len();
        Search {
            p,
            order: (0..count).filter(|k| k % per < SEARCH_SAMPLES).collect(),
        }
    }

    /// The search samples: the first ones by index, then the additions.
    pub(super) fn order_by_index(&self) -> Vec<usize> {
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
    pub(super) fn reorder(&mut self, radii: &[f64]) {
        let mut v: Vec<(f64, usize)> = radii.iter().copied().zip(self.order.clone()).collect();
        v.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        self.order = v.into_iter().map(|(_, s)| s).collect();
    }

    /// A candidate at `x` (rho infinite when not computable).
    pub(super) fn start(&mut self, x: &[f64]) -> Candidate {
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
    pub(super) fn screen(&mut self, x: &[f64], cut: f64) -> Option<f64> {
        let r = self.p.eval(x, &self.order, cut)?;
        self.reorder(&r);
        Some(max(&r))
    }

    /// The candidate re-evaluated on the current sample set.
    pub(super) fn rescore(&mut self, c: &Candidate) -> Candidate {
        self.start(&c.x)
    }

    /// Moves `c` to `y` if `y` is feasible and its rho stays below `bound`.
    pub(super) fn try_move(&mut self, c: &mut Candidate, y: Vec<f64>, bound: f64) -> bool {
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
    pub(super) fn descend(&mut self, mut c: Candidate, steps: &[f64], sweeps: usize) -> Candidate {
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
    pub(super) fn faster(&mut self, mut c: Candidate, cap: f64) -> Candidate {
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
    pub(super) fn full(&self, x: &[f64]) -> (f64, Vec<f64>) {
        let all: Vec<usize> = (0..self.p.plants.plants.len()).collect();
        match self.p.eval(x, &all, f64::INFINITY) {
            Some(r) => (max(&r), r),
            None => (f64::INFINITY, vec![f64::INFINITY; all.len()]),
        }
    }

    /// Adds the samples outside the set whose rho exceeds `f` (at most
    /// [`ADD_PER_ROUND`], the worst, placed first); whether any was added.
    pub(super) fn extend(&mut self, radii: &[f64], f: f64) -> bool {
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
