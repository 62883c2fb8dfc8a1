//! The misalignment example's figure (the paper's Fig. 3, `dol example misalignment`): the
//! training data β(z), each fit's two weight lines ŵ₁(z), ŵ₂(z) and decision boundary, and the
//! optimal boundary.

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::frame::{Figure, Geometry, PALETTE, Rect, Ticks, frame, real_label};
use super::legend::{Legend, Swatch, draw_legend};

/// The weight axis.
const Y_RANGE: std::ops::Range<f64> = -0.2..1.2;

/// One fit of the two weight lines.
pub struct Fit {
    /// Its name in the legend (`MSE`, `DOL`).
    pub name: &'static str,
    /// `ŵ₁(z) = a z + b`, as (a, b).
    pub w1: (f64, f64),
    /// `ŵ₂(z) = a z + b`, as (a, b).
    pub w2: (f64, f64),
    /// Where its decision changes (NaN when it never does).
    pub boundary_z: f64,
}

/// The figure's data.
pub struct Misalignment<'a> {
    /// The training contexts.
    pub zs: &'a [f64],
    /// Their true weights β(z).
    pub betas: &'a [f64],
    /// The fits, in legend order; the first is drawn in red, the others in blue.
    pub fits: &'a [Fit],
    /// The threshold β* above which the other basis is optimal.
    pub beta_star: f64,
    /// The optimal decision boundary, where β(z) = β*.
    pub z_star: f64,
    /// The right end of the context axis.
    pub z_max: f64,
}

impl Figure for Misalignment<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Geometry>
    where
        DB::ErrorType: 'static,
    {
        misalignment_on(root, self)
    }
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The axes, then the data and β*, each fit, and the optimal boundary, each with its legend entry.
fn misalignment_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Misalignment<'_>,
) -> Result<Geometry>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e}");
    let (mut geometry, area, panel) = frame(
        root,
        "misalignment: an MSE fit and a decision-oriented fit of the weights ŵ₁(z), ŵ₂(z)",
        300,
    )?;
    let (x_ticks, y_ticks) = (Ticks::new(), Ticks::new());
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..fig.z_max, Y_RANGE)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("context z")
        .y_desc("weight")
        .label_style(("sans-serif", 14))
        .x_label_formatter(&|v| x_ticks.note(real_label(*v, 0.1)))
        .y_label_formatter(&|v| y_ticks.note(real_label(*v, 0.1)))
        .draw()
        .map_err(err)?;
    let mut legend = Legend::default();
    chart
        .draw_series(
            fig.zs
                .iter()
                .zip(fig.betas)
                .map(|(&z, &b)| Circle::new((z, b), 3, BLACK.filled())),
        )
        .map_err(err)?;
    legend.add_series(
        &mut geometry,
        "training data β(z) (the weight of f1)".to_string(),
        Swatch::Dot(BLACK.to_rgba(), 3),
    );
    chart
        .draw_series(LineSeries::new(
            [(0.0, fig.beta_star), (fig.z_max, fig.beta_star)],
            BLACK.mix(0.4),
        ))
        .map_err(err)?;
    legend.add_series(
        &mut geometry,
        format!("β* = {}", fig.beta_star),
        Swatch::Line(BLACK.mix(0.4), 1),
    );
    for (k, fit) in fig.fits.iter().enumerate() {
        let colour = PALETTE[if k == 0 { 3 } else { 0 }];
        draw_fit(
            &mut chart,
            fit,
            colour,
            fig.z_max,
            &mut legend,
            &mut geometry,
        )
        .map_err(err)?;
    }
    draw_boundary(&mut chart, fig.z_star, (3, 3), BLACK.stroke_width(1)).map_err(err)?;
    legend.add_series(
        &mut geometry,
        format!("optimal boundary z* = {}", fig.z_star),
        Swatch::Dashed(BLACK.to_rgba(), 1),
    );
    geometry.add_plot(Rect::of(chart.plotting_area()), &x_ticks, &y_ticks);
    draw_legend(&panel, &legend, &mut geometry)?;
    Ok(geometry)
}

/// One fit: ŵ₁ in `colour`, ŵ₂ in its lighter shade, and its boundary dashed, if it has one.
fn draw_fit<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    fit: &Fit,
    colour: RGBColor,
    z_max: f64,
    legend: &mut Legend,
    geometry: &mut Geometry,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let weights = [
        (fit.w1, colour.to_rgba(), "ŵ₁(z) (rising)"),
        (fit.w2, colour.mix(0.5), "ŵ₂(z) (falling)"),
    ];
    for ((a, b), shade, what) in weights {
        chart.draw_series(LineSeries::new(
            [(0.0, b), (z_max, a * z_max + b)],
            shade.stroke_width(2),
        ))?;
        legend.add_series(
            geometry,
            format!("{}: {what}", fit.name),
            Swatch::Line(shade, 2),
        );
    }
    if fit.boundary_z.is_finite() {
        draw_boundary(chart, fit.boundary_z, (6, 4), colour.stroke_width(2))?;
        legend.add_series(
            geometry,
            format!("{}: decision boundary z = {:.3}", fit.name, fit.boundary_z),
            Swatch::Dashed(colour.to_rgba(), 2),
        );
    }
    Ok(())
}

/// A dashed vertical line at `z`, of (dash, gap) pixels.
fn draw_boundary<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    z: f64,
    (dash, gap): (u32, u32),
    style: ShapeStyle,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart.draw_series(DashedLineSeries::new(
        [(z, Y_RANGE.start), (z, Y_RANGE.end)],
        dash,
        gap,
        style,
    ))?;
    Ok(())
}
