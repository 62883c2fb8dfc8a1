//! The legend panel: one entry per drawn series, with its swatch (line, marker or area).

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::frame::{Geometry, wrap};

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
    /// A hollow diamond on a thin whisker (the paper's numbers).
    Paper(RGBAColor),
    /// A filled box (a shaded band).
    Area(RGBAColor),
}

/// The paper's mark, a hollow diamond: its outline in pixels around the point.
pub const DIAMOND: [(i32, i32); 5] = [(0, -6), (6, 0), (0, 6), (-6, 0), (0, -6)];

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

    /// [`add`](Self::add), noting the series in `geometry` too (the tests check that every drawn
    /// series has its entry).
    pub fn add_series(
        &mut self,
        geometry: &mut Geometry,
        label: impl Into<String>,
        swatch: Swatch,
    ) {
        let label = label.into();
        geometry.series.push(label.clone());
        self.add(label, swatch);
    }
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
                let diamond = DIAMOND.map(|(dx, dy)| (x + 11 + dx, cy + dy));
                panel
                    .draw(&PathElement::new(diamond.to_vec(), c.stroke_width(2)))
                    .map_err(err)?;
            }
            Swatch::Area(c) => panel
                .draw(&Rectangle::new([(x, cy - 7), (x + 22, cy + 7)], c.filled()))
                .map_err(err)?,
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
