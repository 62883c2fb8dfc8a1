//! The main result: every row's mean and interval per setting, with the paper's numbers beside.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::frame::{Figure, Geometry, PALETTE, Rect, Ticks, frame, padded, real_label};
use super::legend::{Legend, Swatch, draw_legend};

/// One row of the main-result chart: ours (mean, 95 % half-width) and the paper's (mean, sd).
pub struct ResultRow {
    /// The row's name.
    pub label: String,
    /// Our mean over seeds.
    pub mean: f64,
    /// Our 95 % half-width over seeds (NaN from one seed).
    pub ci95: f64,
    /// The paper's mean and standard deviation, where it reports the row.
    pub paper: Option<(f64, f64)>,
    /// Whether it is a trained predictor (else a baseline or an oracle, drawn in grey).
    pub learned: bool,
}

/// One panel (setting) of the main-result chart.
pub struct ResultPanel {
    /// E.g. "n_a = 10, n_g = 3".
    pub title: String,
    /// Its rows, top to bottom.
    pub rows: Vec<ResultRow>,
}

/// The main result: per setting, every row's mean with its interval (a dot-and-whisker chart),
/// the paper's numbers marked beside ours.
pub struct Results {
    /// The title.
    pub title: String,
    /// One panel per setting.
    pub panels: Vec<ResultPanel>,
}

impl Figure for Results {
    const SIZE: (u32, u32) = (1400, 560);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Geometry>
    where
        DB::ErrorType: 'static,
    {
        results_on(root, self)
    }
}

fn results_on<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, r: &Results) -> Result<Geometry>
where
    DB::ErrorType: 'static,
{
    let (mut geometry, area, panel) = frame(root, &r.title, 250)?;
    let n = r.panels.len().max(1);
    let (w, _) = area.dim_in_pixel();
    // The first panel carries the row names.
    let names = 190u32;
    let each = (w.saturating_sub(names)) / n as u32;
    let mut rest = area;
    let mut any_paper = false;
    for (p, result) in r.panels.iter().enumerate() {
        let width = if p == 0 { names + each } else { each };
        let (this, next) = if p + 1 < n {
            rest.split_horizontally(width)
        } else {
            let (a, _) = rest.split_horizontally(width.min(rest.dim_in_pixel().0));
            (a, rest.clone())
        };
        rest = next;
        let row_names = (p == 0).then_some(names);
        any_paper |= draw_panel(&this, result, row_names, &mut geometry)?;
    }
    draw_legend(
        &panel,
        &results_legend(any_paper, &mut geometry),
        &mut geometry,
    )?;
    Ok(geometry)
}

/// The x range of one panel: every row's interval, and the paper's mean ± sd where it has one.
fn value_range(result: &ResultPanel) -> std::ops::Range<f64> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for row in &result.rows {
        let half = if row.ci95.is_finite() { row.ci95 } else { 0.0 };
        lo = lo.min(row.mean - half);
        hi = hi.max(row.mean + half);
        if let Some((m, sd)) = row.paper {
            lo = lo.min(m - sd);
            hi = hi.max(m + sd);
        }
    }
    if lo.is_finite() {
        padded(lo, hi, 0.5)
    } else {
        0.0..1.0
    }
}

/// One setting's panel: per row its mean and interval, and the paper's mean ± sd where it has
/// one; the row names in a margin of `row_names` pixels (the first panel only). Returns whether
/// it drew the paper's numbers.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    result: &ResultPanel,
    row_names: Option<u32>,
    geometry: &mut Geometry,
) -> Result<bool>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the results: {e}");
    let rows = result.rows.len().max(1);
    let xs = value_range(result);
    let x_step = (xs.end - xs.start) / 6.0;
    let (x_ticks, y_ticks) = (Ticks::new(), Ticks::new());
    let labels: Vec<String> = result.rows.iter().map(|r| r.label.clone()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(&result.title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(row_names.unwrap_or(0))
        .build_cartesian_2d(xs, -0.5..rows as f64 - 0.5)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("avg # UAVs recharged")
        .label_style(("sans-serif", 13))
        .y_labels(rows)
        .x_labels(6)
        .x_label_formatter(&|v| x_ticks.note(real_label(*v, x_step)))
        .y_label_formatter(&|v| {
            let i = v.round();
            if (v - i).abs() < 1e-6
                && i >= 0.0
                && (i as usize) < labels.len()
                && row_names.is_some()
            {
                y_ticks.note(labels[rows - 1 - i as usize].clone())
            } else {
                String::new()
            }
        })
        .draw()
        .map_err(err)?;
    let mut any_paper = false;
    for (i, row) in result.rows.iter().enumerate() {
        let y = (rows - 1 - i) as f64;
        let colour = if row.learned {
            PALETTE[0]
        } else {
            RGBColor(90, 90, 90)
        };
        if row.ci95.is_finite() {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![
                        (row.mean - row.ci95, y + 0.1),
                        (row.mean + row.ci95, y + 0.1),
                    ],
                    colour.stroke_width(2),
                )))
                .map_err(err)?;
        }
        chart
            .draw_series(std::iter::once(Circle::new(
                (row.mean, y + 0.1),
                5,
                colour.filled(),
            )))
            .map_err(err)?;
        if let Some((m, sd)) = row.paper {
            any_paper = true;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(m - sd, y - 0.2), (m + sd, y - 0.2)],
                    PALETTE[3].stroke_width(1),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(TriangleMarker::new(
                    (m, y - 0.2),
                    6,
                    PALETTE[3].stroke_width(2),
                )))
                .map_err(err)?;
        }
    }
    geometry.add_plot(Rect::of(chart.plotting_area()), &x_ticks, &y_ticks);
    Ok(any_paper)
}

/// The legend of the results figure (the paper's entry where a panel drew its numbers), its
/// series noted in `geometry`.
fn results_legend(any_paper: bool, geometry: &mut Geometry) -> Legend {
    let mut legend = Legend::default();
    for (label, colour) in [
        ("learned row: mean over seeds, 95 % CI", PALETTE[0]),
        ("baseline or oracle: the same", RGBColor(90, 90, 90)),
    ] {
        legend.add_series(geometry, label, Swatch::Whisker(colour.to_rgba()));
    }
    if any_paper {
        let label = "the paper's Table I: mean ± sd (its simulator)";
        legend.add_series(geometry, label, Swatch::Paper(PALETTE[3].to_rgba()));
    }
    legend
}
