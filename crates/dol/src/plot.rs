//! Plots: the scenario map. Fonts are embedded (DejaVu Sans), so plots render on a machine with no
//! fonts installed.

use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use dol_sim::{Context, Fate, Rollouts, World};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

static FONT: Once = Once::new();

/// Registers the embedded font as plotters' `sans-serif` (once per process).
pub fn register_fonts() {
    FONT.call_once(|| {
        // The bytes are a valid TrueType font shipped by the `dejavu` crate.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Colours for partitions and chosen tours.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Pixel size of the figure.
    const SIZE: (u32, u32) = (900, 600);
    /// Draws the figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Draws a chart's legend in the project's style (white, translucent, thin border) at `position`.
///
/// # Errors
/// If the backend fails to draw.
pub fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| anyhow!("drawing the legend: {e}"))
}

/// Renders `figure` to `path` as PNG (by extension) or SVG, with the embedded font.
pub fn render<F: Figure>(path: &Path, figure: &F) -> Result<()> {
    register_fonts();
    if path.extension().is_some_and(|e| e == "png") {
        let root = BitMapBackend::new(path, F::SIZE).into_drawing_area();
        figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e}", path.display()))
    } else {
        let root = SVGBackend::new(path, F::SIZE).into_drawing_area();
        figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e}", path.display()))
    }
}

/// Writes `figure` as `dir/stem.svg` and `dir/stem.png`, each through a temporary file.
pub fn save_figure<F: Figure>(dir: &Path, stem: &str, figure: &F) -> Result<()> {
    for ext in ["svg", "png"] {
        crate::output::render_atomic(&dir.join(format!("{stem}.{ext}")), |tmp| {
            render(tmp, figure)
        })?;
    }
    Ok(())
}

/// What the map shows.
pub struct MapData<'a> {
    /// The world.
    pub world: &'a World,
    /// The scenario's context.
    pub context: &'a Context,
    /// Its rollouts (landing points are drawn).
    pub rollouts: &'a Rollouts,
    /// The tours chosen, drawn thick.
    pub chosen: &'a [usize],
    /// Title.
    pub title: String,
}

impl Figure for MapData<'_> {
    const SIZE: (u32, u32) = (1000, 900);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        map_on(root, self)
    }
}

/// The map's chart: x and y in km.
type MapChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The extent of the map (km): the road network and the UAV circles, with a 5 % margin.
fn map_extent(data: &MapData<'_>) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let mut b = data.world.road().bounds();
    for c in &data.context.circles {
        b[0] = b[0].min(c.centre_m[0] - c.radius_m);
        b[1] = b[1].min(c.centre_m[1] - c.radius_m);
        b[2] = b[2].max(c.centre_m[0] + c.radius_m);
        b[3] = b[3].max(c.centre_m[1] + c.radius_m);
    }
    let pad = 0.05 * (b[2] - b[0]).max(b[3] - b[1]).max(1.0);
    (
        (b[0] - pad) / 1e3..(b[2] + pad) / 1e3,
        (b[1] - pad) / 1e3..(b[3] + pad) / 1e3,
    )
}

fn km(p: [f64; 2]) -> (f64, f64) {
    (p[0] / 1000.0, p[1] / 1000.0)
}

fn map_on<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &MapData<'_>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    root.fill(&WHITE).map_err(err)?;
    let (xs, ys) = map_extent(data);
    let mut chart = ChartBuilder::on(root)
        .caption(&data.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(xs, ys)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x (km)")
        .y_desc("y (km)")
        .label_style(("sans-serif", 14))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    draw_roads_and_tours(&mut chart, data)?;
    draw_uavs(&mut chart, data)?;
    let depot = data.world.road().xy()[data.world.road().depot()];
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            km(depot),
            11,
            BLACK.filled(),
        )))
        .map_err(err)?
        .label("depot")
        .legend(|(x, y)| TriangleMarker::new((x + 9, y), 7, BLACK.filled()));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    Ok(())
}

/// Candidate tours (faint), road edges, the chosen tours (thick), the vertices coloured by
/// partition.
fn draw_roads_and_tours<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    data: &MapData<'_>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    let (world, xy) = (data.world, data.world.road().xy());
    for (i, tour) in world.tours().iter().enumerate() {
        let series = chart
            .draw_series(LineSeries::new(
                tour.path.iter().map(|&v| km(xy[v])),
                RGBColor(200, 200, 200).stroke_width(4),
            ))
            .map_err(err)?;
        if i == 0 {
            series.label("candidate tours").legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 18, y)],
                    RGBColor(200, 200, 200).stroke_width(4),
                )
            });
        }
    }
    chart
        .draw_series(world.road().edges().iter().map(|&(a, b, _)| {
            PathElement::new(vec![km(xy[a]), km(xy[b])], BLACK.mix(0.35).stroke_width(1))
        }))
        .map_err(err)?
        .label("road")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.35)));
    for (k, &t) in data.chosen.iter().enumerate() {
        let colour = PALETTE[(k + 3) % PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                world.tours()[t].path.iter().map(|&v| km(xy[v])),
                colour.stroke_width(3),
            ))
            .map_err(err)?
            .label(format!("chosen tour {t}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
            });
    }
    chart
        .draw_series(xy.iter().enumerate().map(|(v, &p)| {
            let colour = PALETTE[world.partition().part[v] % PALETTE.len()];
            Circle::new(km(p), 5, colour.filled())
        }))
        .map_err(err)?
        .label(format!(
            "road vertex (colour: partition of {})",
            world.partition().n_parts
        ))
        .legend(|(x, y)| Circle::new((x + 9, y), 5, PALETTE[0].filled()));
    Ok(())
}

/// The UAVs' task circles and every rollout's 30 % SoC point of the UAVs that landed.
fn draw_uavs<DB: DrawingBackend>(chart: &mut MapChart<'_, DB>, data: &MapData<'_>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    for (i, c) in data.context.circles.iter().enumerate() {
        let ring: Vec<(f64, f64)> = (0..=96)
            .map(|k| {
                let a = std::f64::consts::TAU * f64::from(k) / 96.0;
                km([
                    c.centre_m[0] + c.radius_m * a.cos(),
                    c.centre_m[1] + c.radius_m * a.sin(),
                ])
            })
            .collect();
        let s = chart
            .draw_series(LineSeries::new(ring, RGBColor(90, 60, 160).stroke_width(2)))
            .map_err(err)?;
        if i == 0 {
            s.label("UAV task circle").legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 18, y)],
                    RGBColor(90, 60, 160).stroke_width(2),
                )
            });
        }
    }
    chart
        .draw_series(
            data.rollouts
                .landings
                .iter()
                .filter(|l| l.fate == Fate::Landed)
                .map(|l| Circle::new(km(l.trigger_m), 2, RGBColor(220, 20, 60).mix(0.5).filled())),
        )
        .map_err(err)?
        .label("30 % SoC points (all rollouts)")
        .legend(|(x, y)| Circle::new((x + 9, y), 3, RGBColor(220, 20, 60).filled()));
    Ok(())
}

/// The loss curves of one run (the paper's Fig. 4): validation and training regret per epoch of
/// each trainer.
pub struct Curves<'a>(pub &'a crate::pipeline::CellResult);

impl Figure for Curves<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        curves_on(root, self.0)
    }
}

fn curves_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &crate::pipeline::CellResult,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the curves: {e}");
    root.fill(&WHITE).map_err(err)?;
    let epochs = run
        .training
        .iter()
        .map(|t| t.log.len())
        .max()
        .unwrap_or(1)
        .max(1);
    let ymax = run
        .training
        .iter()
        .flat_map(|t| &t.log)
        .flat_map(|l| [l.train_regret, l.val_regret])
        .fold(0.0f64, f64::max)
        .max(1e-6)
        * 1.1;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "decision loss per epoch ({}, seed {})",
                run.setting, run.seed
            ),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(1.0..epochs as f64, 0.0..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("regret f(S*(w), w) − f(Ŝ, w)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (k, t) in run.training.iter().enumerate() {
        let (colour, log, name) = (PALETTE[k % PALETTE.len()], &t.log, t.method.label());
        chart
            .draw_series(LineSeries::new(
                log.iter().map(|l| (l.epoch as f64, l.val_regret)),
                colour.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("{name} (validation)"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(LineSeries::new(
                log.iter().map(|l| (l.epoch as f64, l.train_regret)),
                colour.mix(0.5).stroke_width(1),
            ))
            .map_err(err)?
            .label(format!("{name} (training)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.mix(0.5)));
    }
    draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    Ok(())
}
