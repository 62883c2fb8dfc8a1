//! The main result: every row's mean and interval per setting, with the paper's numbers beside.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::frame::{Figure, Geometry, PALETTE, Rect, Ticks, frame, padded, real_label};
use super::legend::{DIAMOND, Legend, Swatch, draw_legend};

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
    /// Whether it decides at full strength (drawn on a shaded band below the paper's set-up).
    pub full_strength: bool,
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
    let any_full = r
        .panels
        .iter()
        .any(|p| p.rows.iter().any(|row| row.full_strength));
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
        &results_legend(any_paper, any_full, &mut geometry),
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
    let (xs_start, xs_end) = (xs.start, xs.end);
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
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.15))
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
    // The rows at full strength sit on a shaded band, below a rule that parts them from the
    // paper's set-up.
    if let Some(first) = result.rows.iter().position(|r| r.full_strength) {
        let top = (rows - first) as f64 - 0.5;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(xs_start, -0.5), (xs_end, top)],
                BAND.filled(),
            )))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(xs_start, top), (xs_end, top)],
                BLACK.mix(0.5).stroke_width(1),
            )))
            .map_err(err)?;
    }
    let mut any_paper = false;
    for (i, row) in result.rows.iter().enumerate() {
        let y = (rows - 1 - i) as f64;
        let colour = if row.learned { OURS } else { BASELINE };
        if row.ci95.is_finite() {
            whisker(
                &mut chart,
                row.mean,
                row.ci95,
                y + 0.12,
                colour.stroke_width(2),
            )
            .map_err(err)?;
        }
        chart
            .draw_series(std::iter::once(Circle::new(
                (row.mean, y + 0.12),
                5,
                colour.filled(),
            )))
            .map_err(err)?;
        if let Some((m, sd)) = row.paper {
            // The paper's mean ± sd of its own simulator: a hollow diamond on a thin line, below
            // ours, in another colour (it is not an interval of the mean).
            any_paper = true;
            whisker(&mut chart, m, sd, y - 0.22, PAPER.stroke_width(1)).map_err(err)?;
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((m, y - 0.22))
                        + PathElement::new(DIAMOND.to_vec(), PAPER.stroke_width(2)),
                ))
                .map_err(err)?;
        }
    }
    geometry.add_plot(Rect::of(chart.plotting_area()), &x_ticks, &y_ticks);
    Ok(any_paper)
}

/// Our rows: learned, and baselines or oracles.
const OURS: RGBColor = PALETTE[0];
const BASELINE: RGBColor = RGBColor(90, 90, 90);
/// The paper's numbers.
const PAPER: RGBColor = RGBColor(200, 30, 30);
/// The full-strength rows' band (translucent: the grid shows through).
const BAND: RGBAColor = RGBAColor(40, 90, 170, 0.09);

/// A horizontal whisker `mean ± half` at `y`, with end caps a tenth of a row high.
fn whisker<DB: DrawingBackend, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    mean: f64,
    half: f64,
    y: f64,
    style: ShapeStyle,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let (lo, hi) = (mean - half, mean + half);
    chart.draw_series(
        [
            vec![(lo, y), (hi, y)],
            vec![(lo, y - 0.08), (lo, y + 0.08)],
            vec![(hi, y - 0.08), (hi, y + 0.08)],
        ]
        .into_iter()
        .map(|points| PathElement::new(points, style)),
    )?;
    Ok(())
}

/// The legend of the results figure (the paper's entry where a panel drew its numbers), its
/// series noted in `geometry`.
fn results_legend(any_paper: bool, any_full: bool, geometry: &mut Geometry) -> Legend {
    let mut legend = Legend::default();
    for (label, colour) in [
        ("learned row: mean over seeds, 95 % CI", OURS),
        ("baseline or oracle: the same", BASELINE),
    ] {
        legend.add_series(geometry, label, Swatch::Whisker(colour.to_rgba()));
    }
    if any_paper {
        let label = "the paper's Table I: mean ± sd over its test contexts (its own simulator; not an interval of the mean)";
        legend.add_series(geometry, label, Swatch::Paper(PAPER.to_rgba()));
    }
    if any_full {
        let label = "shaded: rows at full strength (exact or local-search decisions)";
        legend.add(label, Swatch::Area(BAND));
    }
    legend
}
