//! Wall-clock time per pipeline phase, for `check --timings` and
//! `generate --timings` (docs/scale.md).
//!
//! The stages mark their phases with [`span`]; a front-end that wants the
//! figures runs its work inside [`record`] and gets one [`Timings`] back.
//! Outside `record` a span costs one thread-local lookup and records
//! nothing, so the pure core keeps its signatures and stays free of IO: the
//! recorder is the one piece of thread-local state in the generator, an
//! instrument, never an input (no result depends on it).
//!
//! Phases nest (the coupled check runs inside the per-axis design, the
//! formatting inside the emission): each phase is charged its *own* time,
//! its nested phases' time excluded, so the phases add up to at most the
//! total and `other` is what no phase covers (reports, output, IO).
//! Work a phase hands to other threads (the coupled check's samples) is
//! charged as the wall clock of the thread that waits for it.

use std::cell::RefCell;
use std::time::{Duration, Instant};

/// A phase of the pipeline, in data-flow order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    /// Reading, parsing and validating the description (and its URDF),
    /// merging fixed joints.
    Import,
    /// The expression graph of the rigid-body dynamics: constants of the
    /// tree, joint trigonometry, M(q) by CRBA and its LDL^T.
    Graph,
    /// The time derivatives of exact linearization (the jets of h, a4, a5,
    /// a6, B_d and control (6)).
    Jets,
    /// M(q), dh/dq and dh/dq' at the workspace samples (its own graph and
    /// tape included).
    WorkspaceFacts,
    /// The per-axis designs, their checks and the estimator.
    AxisDesign,
    /// The coupled check of every controller variant.
    CoupledCheck,
    /// Laying out and writing the module's code (and the f32 fitness
    /// measurement of an f32 module).
    Emission,
    /// Parsing the emitted Rust with syn and printing it with prettyplease.
    Formatting,
}

impl Phase {
    /// Every phase, in the order the table prints them.
    pub const ALL: [Phase; 8] = [
        Phase::Import,
        Phase::Graph,
        Phase::Jets,
        Phase::WorkspaceFacts,
        Phase::AxisDesign,
        Phase::CoupledCheck,
        Phase::Emission,
        Phase::Formatting,
    ];

    /// The name the table prints.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Import => "import",
            Phase::Graph => "graph construction",
            Phase::Jets => "jets",
            Phase::WorkspaceFacts => "workspace facts",
            Phase::AxisDesign => "per-axis design",
            Phase::CoupledCheck => "coupled check",
            Phase::Emission => "emission",
            Phase::Formatting => "formatting",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// The own time of every phase and the total of one recorded run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timings {
    own: [Duration; Phase::ALL.len()],
    /// Wall clock of the whole recorded run.
    pub total: Duration,
}

impl Timings {
    /// The own time of `phase` (nested phases excluded).
    pub fn phase(&self, phase: Phase) -> Duration {
        self.own[phase.index()]
    }

    /// The part of the total that no phase covers.
    pub fn other(&self) -> Duration {
        self.total
            .saturating_sub(self.own.iter().copied().sum::<Duration>())
    }

    /// The table `--timings` prints (on stderr): one row per phase, its
    /// seconds and its share of the total.
    pub fn table(&self) -> String {
        let total = self.total.as_secs_f64();
        let share = |d: Duration| {
            if total > 0.0 {
                100.0 * d.as_secs_f64() / total
            } else {
                0.0
            }
        };
        let mut s = String::from(
            "timings (wall clock; each phase without the phases nested in it)\n\
             phase                 seconds    share\n",
        );
        let rows = Phase::ALL
            .iter()
            .map(|p| (p.name(), self.phase(*p)))
            .chain([("other", self.other())]);
        for (name, d) in rows {
            s.push_str(&format!(
                "{name:<20} {:>9.4} {:>7.1} %\n",
                d.as_secs_f64(),
                share(d)
            ));
        }
        s.push_str(&format!("{:<20} {total:>9.4}\n", "total"));
        s
    }
}

/// An open phase: where it started and how much of it nested phases took.
struct Open {
    phase: Phase,
    start: Instant,
    nested: Duration,
}

#[derive(Default)]
struct Recorder {
    own: [Duration; Phase::ALL.len()],
    open: Vec<Open>,
}

thread_local! {
    static RECORDER: RefCell<Option<Recorder>> = const { RefCell::new(None) };
}

/// Run `work` with the phases recorded; returns its result and the figures.
/// Recordings do not nest: an inner `record` records nothing for the outer
/// one (its phases go to the inner figures).
pub fn record<R>(work: impl FnOnce() -> R) -> (R, Timings) {
    let outer = RECORDER.with(|r| r.replace(Some(Recorder::default())));
    let start = Instant::now();
    let result = work();
    let total = start.elapsed();
    let rec = RECORDER.with(|r| r.replace(outer)).unwrap_or_default();
    (
        result,
        Timings {
            own: rec.own,
            total,
        },
    )
}

/// A phase that lasts until the returned guard is dropped; records only
/// inside [`record`] on this thread.
#[must_use = "the phase ends when the span is dropped"]
pub fn span(phase: Phase) -> Span {
    let active = RECORDER.with(|r| {
        r.borrow_mut().as_mut().is_some_and(|rec| {
            rec.open.push(Open {
                phase,
                start: Instant::now(),
                nested: Duration::ZERO,
            });
            true
        })
    });
    Span { active }
}

/// Guard of an open phase ([`span`]).
pub struct Span {
    active: bool,
}

impl Drop for Span {
    fn drop(&mut self) {
        if !self.active {
            return;
        }
        RECORDER.with(|r| {
            if let Some(rec) = r.borrow_mut().as_mut()
                && let Some(open) = rec.open.pop()
            {
                let elapsed = open.start.elapsed();
                rec.own[open.phase.index()] += elapsed.saturating_sub(open.nested);
                if let Some(parent) = rec.open.last_mut() {
                    parent.nested += elapsed;
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn busy(d: Duration) {
        let t = Instant::now();
        while t.elapsed() < d {
            std::hint::spin_loop();
        }
    }

    #[test]
    fn nested_phases_are_charged_their_own_time() {
        let ((), t) = record(|| {
            let _design = span(Phase::AxisDesign);
            busy(Duration::from_millis(20));
            {
                let _coupled = span(Phase::CoupledCheck);
                busy(Duration::from_millis(30));
            }
        });
        let design = t.phase(Phase::AxisDesign).as_secs_f64();
        let coupled = t.phase(Phase::CoupledCheck).as_secs_f64();
        // at least what was spun; the upper bounds leave room for a loaded
        // machine (a preempted thread keeps its wall clock)
        assert!((0.020..0.5).contains(&design), "design {design}");
        assert!((0.030..0.5).contains(&coupled), "coupled {coupled}");
        assert!(t.total >= t.phase(Phase::AxisDesign) + t.phase(Phase::CoupledCheck));
        assert_eq!(t.phase(Phase::Emission), Duration::ZERO);
        assert!(t.table().contains("coupled check"));
    }

    #[test]
    fn spans_outside_a_recording_record_nothing() {
        {
            let _s = span(Phase::Graph);
        }
        let ((), t) = record(|| ());
        assert_eq!(t.phase(Phase::Graph), Duration::ZERO);
    }
}
