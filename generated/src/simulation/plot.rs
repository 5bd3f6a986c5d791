//! SVG plots of a [`Report`] with traces: per joint, r and q of every
//! controller (left) and the tracking error r - q (right, mrad or mm).
//! plotters' SVG backend only: text is written as SVG `<text>` and laid out
//! with plotters' built-in size estimate, so no font files are read.

use std::format;
use std::path::Path;
use std::string::ToString;
use std::vec::Vec;

use plotters::prelude::*;

use super::{ControllerKind, Report, SimError};

/// Width of the SVG (px).
const WIDTH: u32 = 1100;
/// Height per joint row (px).
const ROW: u32 = 230;
/// At most this many points per curve (traces are decimated evenly).
const POINTS: usize = 1000;

fn width(kind: ControllerKind) -> u32 {
    if kind == ControllerKind::ReverseLinearization {
        4
    } else {
        1
    }
}

fn color(kind: ControllerKind) -> RGBColor {
    match kind {
        ControllerKind::ExactLinearization => RGBColor(31, 119, 180),
        ControllerKind::Independent => RGBColor(214, 39, 40),
        ControllerKind::ReverseLinearization => RGBColor(150, 210, 150),
        ControllerKind::IndependentFeedforward => RGBColor(148, 103, 189),
    }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9 + 1e-6 * hi.abs().max(lo.abs()));
    (lo - pad, hi + pad)
}

fn plot_err<E: std::fmt::Debug>(e: E) -> SimError {
    SimError::Plot(format!("{e:?}"))
}

/// Write the SVG of `report` (which must carry traces) to `path`.
pub fn write_svg(report: &Report, path: &Path) -> Result<(), SimError> {
    // reverse linearization first and wider: it is the same feedback law as
    // (56) (identical curves to rounding), which is drawn over it
    let mut runs: Vec<_> = report
        .runs
        .iter()
        .filter_map(|r| r.trace.as_ref().map(|t| (r.kind, &r.metrics, t)))
        .collect();
    runs.sort_by_key(|(k, _, _)| *k != ControllerKind::ReverseLinearization);
    // r from the longest trace (a diverged run stops early)
    let Some(&(_, _, first)) = runs.iter().max_by_key(|(_, _, t)| t.t.len()) else {
        return Err(SimError::Plot("the report has no traces".to_string()));
    };
    let n = report.joints.len();
    let t_end = first.t.last().copied().unwrap_or(1.0).max(1e-9);
    let every = |len: usize| len.div_ceil(POINTS).max(1);

    let root = SVGBackend::new(path, (WIDTH, 40 + ROW * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_err)?;
    let title = format!(
        "{}: scenario `{}` (Ts = {} ms, RK4 step {:.1} µs)",
        report.robot,
        report.scenario,
        report.integration.sample_time * 1e3,
        report.integration.step * 1e6
    );
    let root = root.titled(&title, ("sans-serif", 20)).map_err(plot_err)?;
    let cells = root.split_evenly((n, 2));
    for (j, joint) in report.joints.iter().enumerate() {
        let prismatic = report.prismatic.get(j).copied().unwrap_or(false);
        let (unit, small, scale) = if prismatic {
            ("m", "mm", 1e3)
        } else {
            ("rad", "mrad", 1e3)
        };
        // left: r and q
        let (lo, hi) = range(runs.iter().flat_map(|(_, _, t)| {
            t.q.iter()
                .chain(&t.r)
                .filter_map(move |v| v.get(j).copied())
        }));
        let mut chart = ChartBuilder::on(&cells[2 * j])
            .caption(format!("{joint}: r and q ({unit})"), ("sans-serif", 14))
            .margin(6)
            .x_label_area_size(34)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .max_light_lines(0)
            .draw()
            .map_err(plot_err)?;
        let step = every(first.t.len());
        chart
            .draw_series(LineSeries::new(
                first
                    .t
                    .iter()
                    .zip(&first.r)
                    .step_by(step)
                    .filter_map(|(&t, r)| r.get(j).map(|&v| (t, v))),
                BLACK.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label("r")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], BLACK.stroke_width(2)));
        for (kind, _, trace) in &runs {
            let c = color(*kind);
            let step = every(trace.t.len());
            chart
                .draw_series(LineSeries::new(
                    trace
                        .t
                        .iter()
                        .zip(&trace.q)
                        .step_by(step)
                        .filter_map(|(&t, q)| q.get(j).map(|&v| (t, v))),
                    c.stroke_width(width(*kind)),
                ))
                .map_err(plot_err)?
                .label(format!("q, {}", kind.label()))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(plot_err)?;

        // right: the error
        let err = |t: &super::Trace| -> Vec<(f64, f64)> {
            let step = every(t.t.len());
            t.t.iter()
                .zip(t.r.iter().zip(&t.q))
                .step_by(step)
                .filter_map(|(&time, (r, q))| Some((time, (r.get(j)? - q.get(j)?) * scale)))
                .collect()
        };
        let curves: Vec<(ControllerKind, Vec<(f64, f64)>)> =
            runs.iter().map(|(k, _, t)| (*k, err(t))).collect();
        let (lo, hi) = range(curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.1)));
        let mut chart = ChartBuilder::on(&cells[2 * j + 1])
            .caption(
                format!("{joint}: error r - q ({small})"),
                ("sans-serif", 14),
            )
            .margin(6)
            .x_label_area_size(34)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .max_light_lines(0)
            .draw()
            .map_err(plot_err)?;
        for ((kind, curve), (_, m, _)) in curves.into_iter().zip(&runs) {
            let c = color(kind);
            let label = format!(
                "{}: max {:.3} {small}{}",
                kind.label(),
                m.max_error_per_joint.get(j).copied().unwrap_or(f64::NAN) * scale,
                if m.diverged { " (diverged)" } else { "" }
            );
            chart
                .draw_series(LineSeries::new(curve, c.stroke_width(width(kind))))
                .map_err(plot_err)?
                .label(label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(plot_err)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}
