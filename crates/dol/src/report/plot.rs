//! Plots. Every figure is laid out the same way: a title fitted to the canvas (wrapped, then
//! shrunk), the data on the left, and the legend in a panel of its own on the right, so a legend
//! never covers data; count axes get integer ticks; ranges are fitted to the data. Each figure
//! reports where it put things ([`Geometry`]), which the tests check. Fonts are embedded (DejaVu
//! Sans), so plots render on a machine with no fonts installed.

use std::cell::RefCell;
use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use dol_sim::{Context, Fate, Rollouts, World};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use serde::Serialize;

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

/// Colours for series (and, muted, for partitions).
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

/// Dark, saturated colours for the chosen tours, drawn over the muted partition colours.
const CHOSEN: [RGBColor; 10] = [
    RGBColor(0, 0, 0),
    RGBColor(200, 0, 0),
    RGBColor(0, 60, 200),
    RGBColor(0, 140, 0),
    RGBColor(140, 0, 160),
    RGBColor(230, 110, 0),
    RGBColor(0, 140, 150),
    RGBColor(120, 70, 20),
    RGBColor(220, 0, 140),
    RGBColor(90, 90, 0),
];

/// A pixel rectangle `[x0, y0, x1, y1)` on the canvas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Rect {
    /// Left.
    pub x0: i32,
    /// Top.
    pub y0: i32,
    /// Right.
    pub x1: i32,
    /// Bottom.
    pub y1: i32,
}

impl Rect {
    /// The pixels an area (of any coordinate system) covers on the canvas.
    pub fn of<DB: DrawingBackend, CT: CoordTranslate>(area: &DrawingArea<DB, CT>) -> Self {
        let (x, y) = area.get_pixel_range();
        Self {
            x0: x.start,
            y0: y.start,
            x1: x.end,
            y1: y.end,
        }
    }
}

/// Where a figure put things: the canvas, the title's box, the plotting areas (the data live
/// inside them), the legend panel, the tick labels drawn and the legend's entries.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Geometry {
    /// The whole canvas.
    pub canvas: Rect,
    /// The title's text box (every line).
    pub title: Rect,
    /// The plotting areas.
    pub plots: Vec<Rect>,
    /// The legend panel.
    pub legend: Rect,
    /// The legend's entries, in order.
    pub legend_entries: Vec<String>,
    /// Every x tick label drawn, per plot.
    pub x_ticks: Vec<Vec<String>>,
    /// Every y tick label drawn, per plot.
    pub y_ticks: Vec<Vec<String>>,
    /// The names of the series drawn (each has a legend entry).
    pub series: Vec<String>,
    /// Whether the x axis counts (integer ticks required).
    pub x_counts: bool,
}

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Pixel size of the figure.
    const SIZE: (u32, u32) = (1000, 600);
    /// Draws the figure on `root` and reports where things went.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Geometry>
    where
        DB::ErrorType: 'static;
}

/// Renders `figure` to `path` as PNG (by extension) or SVG, with the embedded font.
pub fn render<F: Figure>(path: &Path, figure: &F) -> Result<Geometry> {
    register_fonts();
    let geometry = if path.extension().is_some_and(|e| e == "png") {
        let root = BitMapBackend::new(path, F::SIZE).into_drawing_area();
        let g = figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
        g
    } else {
        let root = SVGBackend::new(path, F::SIZE).into_drawing_area();
        let g = figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
        g
    };
    Ok(geometry)
}

/// Writes `figure` as `dir/stem.svg` and `dir/stem.png`, each through a temporary file.
pub fn save_figure<F: Figure>(dir: &Path, stem: &str, figure: &F) -> Result<Geometry> {
    let mut geometry = Geometry::default();
    for ext in ["svg", "png"] {
        crate::store::output::render_atomic(&dir.join(format!("{stem}.{ext}")), |tmp| {
            geometry = render(tmp, figure)?;
            Ok(())
        })?;
    }
    Ok(geometry)
}

/// A legend entry's sample.
#[derive(Clone, Copy)]
pub enum Swatch {
    /// A line of a colour and width.
    Line(RGBAColor, u32),
    /// A dashed line.
    Dashed(RGBAColor, u32),
    /// A filled circle of a radius.
    Dot(RGBAColor, i32),
    /// A filled triangle.
    Triangle(RGBAColor, i32),
    /// A cross.
    Cross(RGBAColor, i32),
    /// A ring.
    Ring(RGBAColor, i32),
    /// A dot with a horizontal whisker.
    Whisker(RGBAColor),
    /// A triangle with a thin whisker (the paper's numbers).
    Paper(RGBAColor),
}

/// The legend: entries drawn in the right-hand panel.
#[derive(Default)]
pub struct Legend {
    entries: Vec<(String, Swatch)>,
}

impl Legend {
    /// Adds an entry.
    pub fn add(&mut self, label: impl Into<String>, swatch: Swatch) {
        self.entries.push((label.into(), swatch));
    }
}

/// The title font size that fits, and the title's lines: one line, or two split at the space
/// nearest the middle, at 22 pt down to 12 pt.
fn fit_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    width: u32,
) -> (u32, Vec<String>) {
    let fits = |size: u32, lines: &[String]| {
        lines.iter().all(|l| {
            root.estimate_text_size(l, &("sans-serif", size).into_text_style(root))
                .is_ok_and(|(w, _)| w + 24 <= width)
        })
    };
    let one = vec![title.to_string()];
    let two = {
        let mid = title.len() / 2;
        let split = title
            .char_indices()
            .filter(|(_, c)| *c == ' ')
            .map(|(i, _)| i)
            .min_by_key(|i| i.abs_diff(mid));
        match split {
            Some(i) => vec![title[..i].to_string(), title[i + 1..].to_string()],
            None => one.clone(),
        }
    };
    for size in (12..=22).rev().step_by(2) {
        if fits(size, &one) {
            return (size, one);
        }
        if fits(size, &two) {
            return (size, two);
        }
    }
    (12, two)
}

/// What [`frame`] returns: the geometry begun, the data area and the legend panel.
pub type Framed<DB> = (Geometry, DrawingArea<DB, Shift>, DrawingArea<DB, Shift>);

/// Fills the canvas, draws the fitted title, and splits the rest into the data area (left) and
/// the legend panel (right, `legend_width` pixels). Returns the geometry begun and both areas.
pub fn frame<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    legend_width: u32,
) -> Result<Framed<DB>>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e}");
    root.fill(&WHITE).map_err(err)?;
    let canvas = Rect::of(root);
    let (w, _) = root.dim_in_pixel();
    let (size, lines) = fit_title(root, title, w);
    let line_h = (size as f64 * 1.3) as i32;
    let mut title_box = Rect {
        x0: i32::MAX,
        y0: 8,
        x1: 0,
        y1: 8 + line_h * lines.len() as i32,
    };
    for (k, line) in lines.iter().enumerate() {
        let font = ("sans-serif", size).into_font();
        let (tw, _) = root
            .estimate_text_size(line, &("sans-serif", size).into_text_style(root))
            .map_err(err)?;
        let x = (w as i32 - tw as i32) / 2;
        title_box.x0 = title_box.x0.min(x);
        title_box.x1 = title_box.x1.max(x + tw as i32);
        root.draw(&Text::new(
            line.clone(),
            (x, 8 + line_h * k as i32),
            font.color(&BLACK),
        ))
        .map_err(err)?;
    }
    let body = root.margin(title_box.y1 as u32 + 6, 0, 0, 0);
    let (data, legend) = body.split_horizontally(w.saturating_sub(legend_width));
    let geometry = Geometry {
        canvas,
        title: title_box,
        legend: Rect::of(&legend),
        ..Geometry::default()
    };
    Ok((geometry, data, legend))
}

/// Draws `legend` in its panel, wrapping long labels, and records its entries.
pub fn draw_legend<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    legend: &Legend,
    geometry: &mut Geometry,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the legend: {e}");
    let font = ("sans-serif", 13).into_font();
    let (pw, _) = panel.dim_in_pixel();
    let max_chars = ((pw as usize).saturating_sub(40) / 7).max(10);
    let mut y = 24;
    for (label, swatch) in &legend.entries {
        let (x, cy) = (8, y + 7);
        match *swatch {
            Swatch::Line(c, w) => panel
                .draw(&PathElement::new(
                    vec![(x, cy), (x + 22, cy)],
                    c.stroke_width(w),
                ))
                .map_err(err)?,
            Swatch::Dashed(c, w) => {
                for k in 0..3 {
                    panel
                        .draw(&PathElement::new(
                            vec![(x + 8 * k, cy), (x + 8 * k + 5, cy)],
                            c.stroke_width(w),
                        ))
                        .map_err(err)?;
                }
            }
            Swatch::Dot(c, r) => panel
                .draw(&Circle::new((x + 11, cy), r, c.filled()))
                .map_err(err)?,
            Swatch::Triangle(c, r) => panel
                .draw(&TriangleMarker::new((x + 11, cy), r, c.filled()))
                .map_err(err)?,
            Swatch::Cross(c, r) => panel
                .draw(&Cross::new((x + 11, cy), r, c.stroke_width(2)))
                .map_err(err)?,
            Swatch::Ring(c, r) => panel
                .draw(&Circle::new((x + 11, cy), r, c.stroke_width(2)))
                .map_err(err)?,
            Swatch::Whisker(c) => {
                panel
                    .draw(&PathElement::new(
                        vec![(x, cy), (x + 22, cy)],
                        c.stroke_width(2),
                    ))
                    .map_err(err)?;
                panel
                    .draw(&Circle::new((x + 11, cy), 4, c.filled()))
                    .map_err(err)?;
            }
            Swatch::Paper(c) => {
                panel
                    .draw(&PathElement::new(
                        vec![(x, cy), (x + 22, cy)],
                        c.stroke_width(1),
                    ))
                    .map_err(err)?;
                panel
                    .draw(&TriangleMarker::new((x + 11, cy), 6, c.stroke_width(2)))
                    .map_err(err)?;
            }
        }
        for line in wrap(label, max_chars) {
            panel
                .draw(&Text::new(line, (x + 30, y), font.clone().color(&BLACK)))
                .map_err(err)?;
            y += 17;
        }
        y += 5;
        geometry.legend_entries.push(label.clone());
    }
    Ok(())
}

/// Splits `text` into lines of at most `width` characters at spaces.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for word in text.split(' ') {
        let last = lines.last_mut().map_or(0, |l| l.chars().count());
        if last > 0 && last + 1 + word.chars().count() > width {
            lines.push(String::new());
        }
        if let Some(l) = lines.last_mut() {
            if !l.is_empty() {
                l.push(' ');
            }
            l.push_str(word);
        }
    }
    lines
}

/// A tick-label formatter that also records what it printed.
pub struct Ticks(RefCell<Vec<String>>);

impl Ticks {
    /// No labels yet.
    #[must_use]
    pub fn new() -> Self {
        Self(RefCell::new(Vec::new()))
    }

    /// Records and returns `label`.
    pub fn note(&self, label: String) -> String {
        self.0.borrow_mut().push(label.clone());
        label
    }

    /// The labels printed.
    #[must_use]
    pub fn take(&self) -> Vec<String> {
        std::mem::take(&mut *self.0.borrow_mut())
    }
}

/// A tick label of a real axis: as few decimals as the step needs, trailing zeros dropped
/// (`7`, `7.5`, `0.25`).
#[must_use]
pub fn real_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize + 1
    };
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".into() } else { s }
}

/// A tick label of a counting axis drawn on reals: the whole number at whole positions, nothing
/// between them.
#[must_use]
pub fn count_label(v: f64) -> String {
    let i = v.round();
    if (v - i).abs() < 1e-6 {
        format!("{i:.0}")
    } else {
        String::new()
    }
}

/// `lo..hi` widened by 5 % of its span (or by `min_span / 2` if the data are flat).
#[must_use]
pub fn padded(lo: f64, hi: f64, min_span: f64) -> std::ops::Range<f64> {
    let span = (hi - lo).max(min_span);
    let mid = (lo + hi) / 2.0;
    let half = span / 2.0 * 1.1;
    (mid - half)..(mid + half)
}

/// What the map shows.
pub struct MapData<'a> {
    /// The world.
    pub world: &'a World,
    /// The scenario's context.
    pub context: &'a Context,
    /// Its rollouts (landing points are drawn).
    pub rollouts: &'a Rollouts,
    /// The tours chosen, drawn thick, on top.
    pub chosen: &'a [usize],
    /// Title.
    pub title: String,
}

impl Figure for MapData<'_> {
    const SIZE: (u32, u32) = (1200, 900);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Geometry>
    where
        DB::ErrorType: 'static,
    {
        map_on(root, self)
    }
}

/// The map's chart: x and y in km.
type MapChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The extent of the map (km): the road network and the UAV circles, square, with a margin.
fn map_extent(data: &MapData<'_>) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let mut b = data.world.road().bounds();
    for c in &data.context.circles {
        b[0] = b[0].min(c.centre_m[0] - c.radius_m);
        b[1] = b[1].min(c.centre_m[1] - c.radius_m);
        b[2] = b[2].max(c.centre_m[0] + c.radius_m);
        b[3] = b[3].max(c.centre_m[1] + c.radius_m);
    }
    let side = (b[2] - b[0]).max(b[3] - b[1]).max(1.0) * 1.06;
    let (cx, cy) = ((b[0] + b[2]) / 2.0, (b[1] + b[3]) / 2.0);
    (
        (cx - side / 2.0) / 1e3..(cx + side / 2.0) / 1e3,
        (cy - side / 2.0) / 1e3..(cy + side / 2.0) / 1e3,
    )
}

fn km(p: [f64; 2]) -> (f64, f64) {
    (p[0] / 1000.0, p[1] / 1000.0)
}

/// What the map's layers share: the sizes, the legend and the geometry they add to.
struct Layers {
    scale: Scale,
    legend: Legend,
    geometry: Geometry,
}

impl Layers {
    /// A drawn series and its legend entry.
    fn add(&mut self, label: String, swatch: Swatch) {
        self.legend.add(&label, swatch);
        self.geometry.series.push(label);
    }
}

/// Marker and line sizes for a network of `n` vertices and `tours` candidates: the paper's 51
/// vertices get 5-pixel vertices; 2400 get 1-pixel ones.
struct Scale {
    vertex: i32,
    candidate: u32,
    candidate_alpha: f64,
    chosen: u32,
    point: i32,
}

impl Scale {
    fn of(n: usize, tours: usize) -> Self {
        let f = (51.0 / n.max(1) as f64).sqrt().min(1.0);
        Self {
            vertex: (5.0 * f).round().clamp(1.0, 5.0) as i32,
            candidate: if tours > 60 { 1 } else { 3 },
            candidate_alpha: (6.0 / tours.max(1) as f64).clamp(0.04, 0.35),
            chosen: if n > 500 { 3 } else { 4 },
            point: if n > 500 { 1 } else { 2 },
        }
    }
}

fn map_on<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, data: &MapData<'_>) -> Result<Geometry>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    let (mut geometry, area, panel) = frame(root, &data.title, 290)?;
    let (xs, ys) = map_extent(data);
    let (x_ticks, y_ticks) = (Ticks::new(), Ticks::new());
    let step = (xs.end - xs.start) / 8.0;
    let mut chart = ChartBuilder::on(&area)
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
        .x_label_formatter(&|v| x_ticks.note(real_label(*v, step)))
        .y_label_formatter(&|v| y_ticks.note(real_label(*v, step)))
        .draw()
        .map_err(err)?;
    geometry.plots.push(Rect::of(chart.plotting_area()));
    geometry.x_ticks.push(x_ticks.take());
    geometry.y_ticks.push(y_ticks.take());
    let mut layers = Layers {
        scale: Scale::of(data.world.road().n_vertices(), data.world.tours().len()),
        legend: Legend::default(),
        geometry,
    };
    draw_roads(&mut chart, data, &mut layers)?;
    draw_uavs(&mut chart, data, &mut layers)?;
    draw_chosen(&mut chart, data, &mut layers)?;
    let depot = data.world.road().xy()[data.world.road().depot()];
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            km(depot),
            11,
            BLACK.filled(),
        )))
        .map_err(err)?;
    layers.add("depot".into(), Swatch::Triangle(BLACK.to_rgba(), 7));
    let Layers {
        legend,
        mut geometry,
        ..
    } = layers;
    draw_legend(&panel, &legend, &mut geometry)?;
    Ok(geometry)
}

/// Candidate tours (faint), road edges and vertices (muted partition colours).
fn draw_roads<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    data: &MapData<'_>,
    layers: &mut Layers,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    let (world, xy) = (data.world, data.world.road().xy());
    let faint = RGBColor(150, 150, 150).mix(layers.scale.candidate_alpha);
    for tour in world.tours() {
        chart
            .draw_series(LineSeries::new(
                tour.path.iter().map(|&v| km(xy[v])),
                faint.stroke_width(layers.scale.candidate),
            ))
            .map_err(err)?;
    }
    let label = format!("candidate tours ({})", world.tours().len());
    layers.add(label, Swatch::Line(RGBColor(150, 150, 150).mix(0.5), 3));
    chart
        .draw_series(world.road().edges().iter().map(|&(a, b, _)| {
            PathElement::new(vec![km(xy[a]), km(xy[b])], BLACK.mix(0.3).stroke_width(1))
        }))
        .map_err(err)?;
    layers.add("road".into(), Swatch::Line(BLACK.mix(0.3), 1));
    chart
        .draw_series(xy.iter().enumerate().map(|(v, &p)| {
            let colour = PALETTE[world.partition().part[v] % PALETTE.len()].mix(0.35);
            Circle::new(km(p), layers.scale.vertex, colour.filled())
        }))
        .map_err(err)?;
    let label = format!(
        "road vertex ({}; muted colour: its part of {})",
        world.road().n_vertices(),
        world.partition().n_parts
    );
    layers.add(label, Swatch::Dot(PALETTE[0].mix(0.35), 5));
    Ok(())
}

/// The chosen tours, on top, in dark colours distinct from the partitions'.
fn draw_chosen<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    data: &MapData<'_>,
    layers: &mut Layers,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    let xy = data.world.road().xy();
    for (k, &t) in data.chosen.iter().enumerate() {
        let colour = CHOSEN[k % CHOSEN.len()];
        // Shared roads: each later tour a little narrower, so the earlier ones show at its edges.
        let width = (layers.scale.chosen + 2).saturating_sub((k as u32).min(3));
        chart
            .draw_series(LineSeries::new(
                data.world.tours()[t].path.iter().map(|&v| km(xy[v])),
                colour.stroke_width(width.max(1)),
            ))
            .map_err(err)?;
        let label = format!("chosen tour {t}");
        layers.add(label, Swatch::Line(colour.to_rgba(), 3));
    }
    Ok(())
}

/// The UAVs' task circles and every rollout's 30 % SoC point of the UAVs that landed.
fn draw_uavs<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    data: &MapData<'_>,
    layers: &mut Layers,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    let purple = RGBColor(90, 60, 160);
    for c in &data.context.circles {
        let ring: Vec<(f64, f64)> = (0..=96)
            .map(|k| {
                let a = std::f64::consts::TAU * f64::from(k) / 96.0;
                km([
                    c.centre_m[0] + c.radius_m * a.cos(),
                    c.centre_m[1] + c.radius_m * a.sin(),
                ])
            })
            .collect();
        chart
            .draw_series(LineSeries::new(
                ring,
                purple.mix(0.8).stroke_width(layers.scale.point as u32),
            ))
            .map_err(err)?;
    }
    let label = format!("UAV task circle ({})", data.context.circles.len());
    layers.add(label, Swatch::Line(purple.to_rgba(), 2));
    chart
        .draw_series(
            data.rollouts
                .landings
                .iter()
                .filter(|l| l.fate == Fate::Landed)
                .map(|l| {
                    Circle::new(
                        km(l.trigger_m),
                        layers.scale.point,
                        RGBColor(220, 20, 60).mix(0.45).filled(),
                    )
                }),
        )
        .map_err(err)?;
    layers.add(
        "30 % SoC points (all rollouts)".into(),
        Swatch::Dot(RGBColor(220, 20, 60).to_rgba(), 3),
    );
    Ok(())
}

/// The loss curves of one run (the paper's Fig. 4): validation and training regret per epoch of
/// each trainer.
pub struct Curves<'a>(pub &'a crate::pipeline::CellResult);

impl Figure for Curves<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<Geometry>
    where
        DB::ErrorType: 'static,
    {
        curves_on(root, self.0)
    }
}

fn curves_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    run: &crate::pipeline::CellResult,
) -> Result<Geometry>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the curves: {e}");
    let title = format!(
        "decision loss per epoch ({}, seed {})",
        run.setting, run.seed
    );
    let (mut geometry, area, panel) = frame(root, &title, 270)?;
    // The paper's Fig. 4: the networks of its set-up (the structured rows' regret is of another
    // family, on another scale; their logs are in curves.csv).
    let training: Vec<&crate::pipeline::TrainingRecord> =
        run.training.iter().filter(|t| !t.landing).collect();
    let epochs = training
        .iter()
        .map(|t| t.log.len())
        .max()
        .unwrap_or(1)
        .max(2) as i32;
    let values: Vec<f64> = training
        .iter()
        .flat_map(|t| &t.log)
        .flat_map(|l| [l.train_regret, l.val_regret])
        .filter(|v| v.is_finite())
        .collect();
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ys = if lo.is_finite() {
        padded(lo, hi, 1e-3)
    } else {
        0.0..1.0
    };
    let y_step = (ys.end - ys.start) / 8.0;
    let (x_ticks, y_ticks) = (Ticks::new(), Ticks::new());
    let mut chart = ChartBuilder::on(&area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..f64::from(epochs) + 0.5, ys)
        .map_err(err)?;
    // Whole epochs only: about ten labels, at a whole step.
    let every = (epochs as usize).div_ceil(10).max(1);
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("regret f(S*(w), w) − f(Ŝ, w)")
        .label_style(("sans-serif", 14))
        .x_labels(4 * epochs as usize + 1)
        .x_label_formatter(&|v| {
            let l = count_label(*v);
            let keep = l
                .parse::<usize>()
                .is_ok_and(|e| e >= 1 && (e - 1) % every == 0);
            x_ticks.note(if keep { l } else { String::new() })
        })
        .y_label_formatter(&|v| y_ticks.note(real_label(*v, y_step)))
        .draw()
        .map_err(err)?;
    let mut legend = Legend::default();
    let m = training.len() as f64;
    for (k, t) in training.iter().enumerate() {
        let (colour, log, name) = (PALETTE[k % PALETTE.len()], &t.log, t.method.label());
        // Methods that coincide (a warm start begins where two-stage is) stay apart: each is
        // offset a little along the epoch axis and has its own marker.
        let dx = (k as f64 - (m - 1.0) / 2.0) * 0.06;
        let val: Vec<(f64, f64)> = log
            .iter()
            .map(|l| (l.epoch as f64 + dx, l.val_regret))
            .collect();
        chart
            .draw_series(LineSeries::new(val.iter().copied(), colour.stroke_width(2)))
            .map_err(err)?;
        chart
            .draw_series(val.iter().map(|&p| marker_of::<DB>(k, p, colour)))
            .map_err(err)?;
        chart
            .draw_series(DashedLineSeries::new(
                log.iter().map(|l| (l.epoch as f64 + dx, l.train_regret)),
                5,
                4,
                colour.mix(0.6).stroke_width(1),
            ))
            .map_err(err)?;
        for (label, swatch) in [
            (format!("{name} (validation)"), swatch_of(k, colour)),
            (
                format!("{name} (training)"),
                Swatch::Dashed(colour.mix(0.6), 1),
            ),
        ] {
            legend.add(&label, swatch);
            geometry.series.push(label);
        }
    }
    geometry.plots.push(Rect::of(chart.plotting_area()));
    geometry.x_ticks.push(x_ticks.take());
    geometry.y_ticks.push(y_ticks.take());
    geometry.x_counts = true;
    draw_legend(&panel, &legend, &mut geometry)?;
    Ok(geometry)
}

/// The `k`-th series' marker: circle, triangle, cross, ring.
pub fn marker_of<DB: DrawingBackend>(
    k: usize,
    at: (f64, f64),
    colour: RGBColor,
) -> DynElement<'static, DB, (f64, f64)> {
    match k % 4 {
        0 => Circle::new(at, 5, colour.filled()).into_dyn(),
        1 => TriangleMarker::new(at, 6, colour.filled()).into_dyn(),
        2 => Cross::new(at, 5, colour.stroke_width(2)).into_dyn(),
        _ => Circle::new(at, 5, colour.stroke_width(2)).into_dyn(),
    }
}

/// The legend swatch of [`marker_of`]'s `k`-th marker.
#[must_use]
pub fn swatch_of(k: usize, colour: RGBColor) -> Swatch {
    match k % 4 {
        0 => Swatch::Dot(colour.to_rgba(), 5),
        1 => Swatch::Triangle(colour.to_rgba(), 6),
        2 => Swatch::Cross(colour.to_rgba(), 5),
        _ => Swatch::Ring(colour.to_rgba(), 5),
    }
}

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
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the results: {e}");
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
        let rows = result.rows.len().max(1);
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
        let xs = if lo.is_finite() {
            padded(lo, hi, 0.5)
        } else {
            0.0..1.0
        };
        let x_step = (xs.end - xs.start) / 6.0;
        let (x_ticks, y_ticks) = (Ticks::new(), Ticks::new());
        let labels: Vec<String> = result.rows.iter().map(|r| r.label.clone()).collect();
        let mut chart = ChartBuilder::on(&this)
            .caption(&result.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(if p == 0 { names } else { 0 })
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
                if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() && p == 0 {
                    y_ticks.note(labels[rows - 1 - i as usize].clone())
                } else {
                    String::new()
                }
            })
            .draw()
            .map_err(err)?;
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
        geometry.plots.push(Rect::of(chart.plotting_area()));
        geometry.x_ticks.push(x_ticks.take());
        geometry.y_ticks.push(y_ticks.take());
    }
    let mut legend = Legend::default();
    legend.add(
        "learned row: mean over seeds, 95 % CI",
        Swatch::Whisker(PALETTE[0].to_rgba()),
    );
    legend.add(
        "baseline or oracle: the same",
        Swatch::Whisker(RGBColor(90, 90, 90).to_rgba()),
    );
    geometry
        .series
        .push("learned row: mean over seeds, 95 % CI".into());
    geometry.series.push("baseline or oracle: the same".into());
    if any_paper {
        let label = "the paper's Table I: mean ± sd (its simulator)";
        legend.add(label, Swatch::Paper(PALETTE[3].to_rgba()));
        geometry.series.push(label.into());
    }
    draw_legend(&panel, &legend, &mut geometry)?;
    Ok(geometry)
}

#[cfg(test)]
pub(crate) mod tests {
    //! Every figure rendered on the paper's scenario and on a large one (2400 vertices, 500 tours,
    //! 100 UAVs): the legend never overlaps the data, the title fits the canvas, the tick labels
    //! are there and integer where the axis counts, every series has a legend entry.
    #![expect(
        clippy::unwrap_used,
        reason = "a test fails loudly on an unexpected error"
    )]

    use super::*;

    /// Whether the two rectangles share any pixel.
    fn overlaps(a: &Rect, b: &Rect) -> bool {
        a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1
    }

    /// Whether `a` lies inside `b`.
    fn within(a: &Rect, b: &Rect) -> bool {
        a.x0 >= b.x0 && a.y0 >= b.y0 && a.x1 <= b.x1 && a.y1 <= b.y1
    }

    pub(crate) fn check(name: &str, g: &Geometry) {
        assert!(
            within(&g.title, &g.canvas),
            "{name}: title {:?} outside {:?}",
            g.title,
            g.canvas
        );
        assert!(!g.plots.is_empty(), "{name}: no plot");
        for p in &g.plots {
            assert!(
                !overlaps(&g.legend, p),
                "{name}: legend {:?} over the data {p:?}",
                g.legend
            );
            assert!(!overlaps(&g.title, p), "{name}: title over the data");
            assert!(within(p, &g.canvas), "{name}: plot outside the canvas");
        }
        for (k, ticks) in g.x_ticks.iter().enumerate() {
            assert!(
                ticks.iter().filter(|t| !t.is_empty()).count() >= 2,
                "{name}: x ticks {ticks:?} of plot {k}"
            );
            if g.x_counts {
                for t in ticks.iter().filter(|t| !t.is_empty()) {
                    assert!(
                        t.parse::<i64>().is_ok(),
                        "{name}: x tick `{t}` is not a whole number"
                    );
                }
            }
        }
        assert!(
            g.y_ticks
                .iter()
                .any(|t| t.iter().filter(|t| !t.is_empty()).count() >= 2),
            "{name}: y ticks"
        );
        for s in &g.series {
            assert!(
                g.legend_entries.contains(s),
                "{name}: series `{s}` missing from the legend"
            );
        }
    }

    pub(crate) fn render_png<F: Figure>(figure: &F) -> Geometry {
        let dir = tempfile::tempdir().unwrap();
        render(&dir.path().join("f.png"), figure).unwrap()
    }

    fn large_world() -> World {
        let mut c = dol_sim::WorldConfig::default();
        c.road.grid_size = 60;
        c.road.spacing_m = 500.0;
        c.road.removed_nodes = 1200;
        c.tours.n_candidates = 500;
        c.tours.min_stops = 3;
        c.tours.max_stops = 12;
        c.partition.n_parts = 100;
        c.uav.n_uavs = 100;
        c.recharge.n_ugvs = 10;
        World::new(&c).unwrap()
    }

    #[test]
    fn maps_are_legible_at_the_papers_scale_and_at_2400_vertices() {
        for (name, world) in [
            (
                "paper",
                World::new(&dol_sim::WorldConfig::default()).unwrap(),
            ),
            ("large", large_world()),
        ] {
            let ctx = dol_sim::Context::sample(
                &world,
                &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0),
            );
            let rollouts = dol_sim::simulate(&world, &ctx, 10, 0, 0).unwrap();
            let chosen: Vec<usize> = (0..world.config().recharge.n_ugvs).collect();
            let g = render_png(&MapData {
                world: &world,
                context: &ctx,
                rollouts: &rollouts,
                chosen: &chosen,
                title: format!(
                    "scenario 0 of a world of {} vertices and {} candidate tours: the chosen tours, the UAVs' circles and where they landed",
                    world.road().n_vertices(),
                    world.tours().len()
                ),
            });
            check(name, &g);
            assert_eq!(
                g.legend_entries
                    .iter()
                    .filter(|e| e.starts_with("chosen tour"))
                    .count(),
                chosen.len()
            );
        }
    }

    #[test]
    fn the_result_chart_marks_the_papers_numbers_beside_ours() {
        let panels = (0..3)
            .map(|s| ResultPanel {
                title: format!("setting {s}"),
                rows: (0..9)
                    .map(|i| ResultRow {
                        label: format!("row {i}"),
                        mean: 5.0 + i as f64 * 0.3 + s as f64,
                        ci95: if i == 4 { f64::NAN } else { 0.1 },
                        paper: (i < 2).then_some((5.5 + s as f64, 0.5)),
                        learned: i < 5,
                    })
                    .collect(),
            })
            .collect();
        let g = render_png(&Results {
            title: "the main result".into(),
            panels,
        });
        check("results", &g);
        assert_eq!(g.plots.len(), 3);
        assert_eq!(
            g.y_ticks[0].iter().filter(|t| !t.is_empty()).count(),
            9,
            "{:?}",
            g.y_ticks[0]
        );
        assert!(g.legend_entries.iter().any(|e| e.contains("paper")));
    }

    #[test]
    fn the_curves_have_whole_epochs_a_fitted_range_and_every_method() {
        use crate::pipeline::{CellResult, Evaluation, TrainingRecord};
        for epochs in [1usize, 5, 60] {
            let training = dol_learn::Method::ALL
                .iter()
                .map(|&method| TrainingRecord {
                    method,
                    log: (1..=epochs)
                        .map(|e| dol_learn::EpochLog {
                            epoch: e,
                            train_regret: 0.6 + 0.001 * e as f64,
                            val_regret: 0.9 - 0.002 * e as f64,
                            train_mse: 0.1,
                            val_mse: 0.1,
                            val_value: 8.0,
                            seconds: 0.1,
                        })
                        .collect(),
                    best_epoch: 1,
                    landing: false,
                    val_value_full: None,
                    val_value: 8.0,
                })
                .collect();
            let cell = CellResult {
                setting: crate::config::Setting { n_a: 10, n_g: 3 },
                seed: 0,
                evaluation: Evaluation::default(),
                r2: Vec::new(),
                training,
                first_test_decision: Vec::new(),
            };
            let g = render_png(&Curves(&cell));
            check(&format!("curves, {epochs} epochs"), &g);
            assert_eq!(g.legend_entries.len(), 2 * dol_learn::Method::ALL.len());
            // The y range is the data's, not from 0: no label below 0.5.
            assert!(
                g.y_ticks[0]
                    .iter()
                    .filter_map(|t| t.parse::<f64>().ok())
                    .all(|v| v > 0.5)
            );
        }
    }

    #[test]
    fn titles_too_long_for_one_line_are_wrapped_or_shrunk_to_fit() {
        let long = "a title far too long for any canvas because it goes on and on about the scenario, the seed, the setting and the method, and then once more about the scenario, the seed, the setting and the method".to_string();
        let world = World::new(&dol_sim::WorldConfig::default()).unwrap();
        let ctx = dol_sim::Context::sample(
            &world,
            &mut <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1),
        );
        let rollouts = dol_sim::simulate(&world, &ctx, 5, 0, 0).unwrap();
        let g = render_png(&MapData {
            world: &world,
            context: &ctx,
            rollouts: &rollouts,
            chosen: &[0],
            title: long,
        });
        check("long title", &g);
        assert!(
            g.title.y1 - g.title.y0 > 30,
            "two lines expected: {:?}",
            g.title
        );
    }
}
