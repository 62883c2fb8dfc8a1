//! The frame every figure shares: the title fitted to the canvas, the data area and the legend's
//! panel beside it, the geometry a figure reports, tick labels, the palette and the embedded font.

use std::cell::RefCell;
use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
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
pub(super) const CHOSEN: [RGBColor; 10] = [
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

impl Geometry {
    /// Records one plotting area and the tick labels its axes printed.
    pub fn add_plot(&mut self, area: Rect, x_ticks: &Ticks, y_ticks: &Ticks) {
        self.plots.push(area);
        self.x_ticks.push(x_ticks.take());
        self.y_ticks.push(y_ticks.take());
    }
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
        let root = super::glyphs::Glyphs(BitMapBackend::new(path, F::SIZE)).into_drawing_area();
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
        dol_experiment::store::output::render_atomic(&dir.join(format!("{stem}.{ext}")), |tmp| {
            geometry = render(tmp, figure)?;
            Ok::<(), anyhow::Error>(())
        })?;
    }
    Ok(geometry)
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

/// Splits `text` into lines of at most `width` characters at spaces.
pub(super) fn wrap(text: &str, width: usize) -> Vec<String> {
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
