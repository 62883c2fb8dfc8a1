//! The training-set sweep: every row's mean and interval against the number of training
//! contexts (`dol sweep`).

use anyhow::{Result, anyhow};
use dol_experiment::pipeline::{Row, serialize_label};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde::Serialize;

use super::frame::{Figure, Geometry, PALETTE, Rect, Ticks, frame, padded, real_label};
use super::legend::{Legend, draw_legend, marker_of, swatch_of};

/// One row's mean at one training-set size.
#[derive(Serialize)]
pub struct Point {
    /// Training contexts.
    pub train_contexts: usize,
    /// The row.
    #[serde(serialize_with = "serialize_label")]
    pub row: Row,
    /// Mean over seeds.
    pub mean: f64,
    /// 95 % half-width over seeds (NaN from one seed).
    pub ci95_over_seeds: f64,
}

/// The sweep's figure: `rows` over `sizes`, from `points`.
pub struct Sweep<'a> {
    /// The figure's title.
    pub title: String,
    /// The training-set sizes, in order (one slot each on the x axis).
    pub sizes: &'a [usize],
    /// The rows shown, in legend order.
    pub rows: &'a [Row],
    /// Every row's mean at every size.
    pub points: &'a [Point],
}

impl Figure for Sweep<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Geometry>
    where
        DB::ErrorType: 'static,
    {
        sweep_on(root, self)
    }
}

/// The sizes on an evenly spaced axis (one slot per size, labelled with the size), each
/// series offset a little within its slot so their intervals do not sit on top of each other.
fn sweep_on<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Sweep<'_>) -> Result<Geometry>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e}");
    let sizes = fig.sizes;
    let (mut geometry, area, panel) = frame(root, &fig.title, 250)?;
    let ys = value_range(fig.points);
    let y_step = (ys.end - ys.start) / 8.0;
    let slots = sizes.len();
    let (x_ticks, y_ticks) = (Ticks::new(), Ticks::new());
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(-0.5..slots as f64 - 0.5, ys)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("training contexts")
        .y_desc("avg # UAVs recharged")
        .label_style(("sans-serif", 14))
        .x_labels(slots.max(2) * 2 + 1)
        .x_label_formatter(&|v| {
            let i = v.round();
            x_ticks.note(
                if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < sizes.len() {
                    sizes[i as usize].to_string()
                } else {
                    String::new()
                },
            )
        })
        .y_label_formatter(&|v| y_ticks.note(real_label(*v, y_step)))
        .draw()
        .map_err(err)?;
    let mut legend = Legend::default();
    let m = fig.rows.len() as f64;
    for (k, &row) in fig.rows.iter().enumerate() {
        let colour = PALETTE[k];
        let offset = (k as f64 - (m - 1.0) / 2.0) * 0.06;
        let pts: Vec<(f64, f64, f64)> = fig
            .points
            .iter()
            .filter(|p| p.row == row)
            .filter_map(|p| {
                let slot = sizes.iter().position(|&s| s == p.train_contexts)?;
                Some((slot as f64 + offset, p.mean, p.ci95_over_seeds))
            })
            .collect();
        let learned = row.is_learned();
        draw_row(&mut chart, k, colour, learned, &pts).map_err(err)?;
        let swatch = swatch_of(k, colour);
        let label = format!("{}{}", row.label(), if learned { "" } else { " (dashed)" });
        legend.add_series(&mut geometry, label, swatch);
    }
    geometry.add_plot(Rect::of(chart.plotting_area()), &x_ticks, &y_ticks);
    geometry.x_counts = true;
    draw_legend(&panel, &legend, &mut geometry)?;
    Ok(geometry)
}

/// The range of the value axis: every mean ± its interval (a mean alone where one seed gives
/// no interval), padded.
fn value_range(points: &[Point]) -> std::ops::Range<f64> {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            let half = if p.ci95_over_seeds.is_finite() {
                p.ci95_over_seeds
            } else {
                0.0
            };
            (l.min(p.mean - half), h.max(p.mean + half))
        });
    if lo.is_finite() {
        padded(lo, hi, 0.2)
    } else {
        0.0..1.0
    }
}

/// One row's points `(x, mean, ci)`: a solid line for a learned row, dashed for a baseline,
/// its intervals as whiskers, and its marker.
fn draw_row<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    k: usize,
    colour: RGBColor,
    learned: bool,
    pts: &[(f64, f64, f64)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let line = pts.iter().map(|p| (p.0, p.1));
    if learned {
        chart.draw_series(LineSeries::new(line, colour.stroke_width(2)))?;
    } else {
        chart.draw_series(DashedLineSeries::new(line, 6, 4, colour.stroke_width(2)))?;
    }
    chart.draw_series(pts.iter().filter(|p| p.2.is_finite()).map(|p| {
        PathElement::new(
            vec![(p.0, p.1 - p.2), (p.0, p.1 + p.2)],
            colour.stroke_width(1),
        )
    }))?;
    chart.draw_series(pts.iter().map(|p| marker_of::<DB>(k, (p.0, p.1), colour)))?;
    Ok(())
}
