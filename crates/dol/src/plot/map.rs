//! The map of a world: roads, the chosen tours on top, the UAVs' circles and landings.

use anyhow::{Result, anyhow};
use dol_sim::{Context, Fate, Rollouts, World};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::frame::{CHOSEN, Figure, Geometry, PALETTE, Rect, Ticks, frame, real_label};
use super::legend::{Legend, Swatch, draw_legend};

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
        self.legend.add_series(&mut self.geometry, label, swatch);
    }
}

/// The most 30 % SoC points a map draws: more would hide the roads under one red area.
const MAX_POINTS: usize = 5_000;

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
    geometry.add_plot(Rect::of(chart.plotting_area()), &x_ticks, &y_ticks);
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

/// A path of road vertices as the points of its streets (km): each step along its edge's
/// shape where the network has one (an OpenStreetMap network), straight otherwise.
fn along_streets(road: &dol_sim::road::RoadNetwork, path: &[usize]) -> Vec<(f64, f64)> {
    let mut points = Vec::with_capacity(path.len());
    if let Some(&first) = path.first() {
        points.push(km(road.xy()[first]));
    }
    for w in path.windows(2) {
        points.extend(road.street(w[0], w[1]).into_iter().skip(1).map(km));
    }
    points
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
                along_streets(world.road(), &tour.path),
                faint.stroke_width(layers.scale.candidate),
            ))
            .map_err(err)?;
    }
    let label = format!("candidate tours ({})", world.tours().len());
    layers.add(label, Swatch::Line(RGBColor(150, 150, 150).mix(0.5), 3));
    chart
        .draw_series(world.road().edges().iter().map(|&(a, b, _)| {
            PathElement::new(
                along_streets(world.road(), &[a, b]),
                BLACK.mix(0.3).stroke_width(1),
            )
        }))
        .map_err(err)?;
    layers.add("road".into(), Swatch::Line(BLACK.mix(0.3), 1));
    // The vertices in their part's colour; one colour where every vertex is its own part.
    let (n, parts) = (world.road().n_vertices(), world.partition().n_parts);
    let own = parts == n;
    chart
        .draw_series(xy.iter().enumerate().map(|(v, &p)| {
            let part = if own { 0 } else { world.partition().part[v] };
            let colour = PALETTE[part % PALETTE.len()].mix(0.7);
            Circle::new(km(p), layers.scale.vertex, colour.filled())
        }))
        .map_err(err)?;
    let label = if own {
        format!("road vertex ({n}; each its own part)")
    } else {
        format!("road vertex ({n}; its colour: its part, of {parts})")
    };
    layers.add(label, Swatch::Dot(PALETTE[0].mix(0.7), 5));
    Ok(())
}

/// The chosen tours, on top, in dark colours distinct from the partitions', all of one width.
/// A road several of them drive is drawn in alternating dashes of their colours, so that each
/// shows along its whole length (lines side by side would hide one another).
fn draw_chosen<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    data: &MapData<'_>,
    layers: &mut Layers,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the map: {e}");
    let road = data.world.road();
    // Each road edge the chosen tours drive, with the tours (their order in `chosen`) on it.
    let mut drivers: std::collections::BTreeMap<(usize, usize), Vec<usize>> =
        std::collections::BTreeMap::new();
    for (k, &t) in data.chosen.iter().enumerate() {
        for w in data.world.tours()[t].path.windows(2) {
            let on = drivers.entry((w[0].min(w[1]), w[0].max(w[1]))).or_default();
            if !on.contains(&k) {
                on.push(k);
            }
        }
    }
    let (xs, _) = map_extent(data);
    let dash = (xs.end - xs.start) / 70.0;
    let width = layers.scale.chosen;
    let mut shared = false;
    for (&(a, b), on) in &drivers {
        let street = along_streets(road, &[a, b]);
        if let [k] = on.as_slice() {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    street,
                    CHOSEN[k % CHOSEN.len()].stroke_width(width),
                )))
                .map_err(err)?;
            continue;
        }
        shared = true;
        chart
            .draw_series(
                dashes(&street, dash)
                    .into_iter()
                    .enumerate()
                    .map(|(i, piece)| {
                        let k = on[i % on.len()];
                        PathElement::new(piece, CHOSEN[k % CHOSEN.len()].stroke_width(width))
                    }),
            )
            .map_err(err)?;
    }
    for (k, &t) in data.chosen.iter().enumerate() {
        let colour = CHOSEN[k % CHOSEN.len()];
        layers.add(
            format!("chosen tour {t}"),
            Swatch::Line(colour.to_rgba(), 3),
        );
    }
    if shared {
        let label = "alternating dashes: a road several chosen tours drive";
        layers
            .legend
            .add(label, Swatch::Dashed(CHOSEN[1].to_rgba(), 3));
    }
    Ok(())
}

/// `line` cut into pieces of length `piece` (the last one shorter), in order.
fn dashes(line: &[(f64, f64)], piece: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let Some(&first) = line.first() else {
        return out;
    };
    let mut current = vec![first];
    let mut left = piece;
    for w in line.windows(2) {
        let (mut from, to) = (w[0], w[1]);
        let mut length = (to.0 - from.0).hypot(to.1 - from.1);
        while length > left && piece > 0.0 {
            let f = left / length;
            let cut = (from.0 + f * (to.0 - from.0), from.1 + f * (to.1 - from.1));
            current.push(cut);
            out.push(std::mem::replace(&mut current, vec![cut]));
            from = cut;
            length -= left;
            left = piece;
        }
        current.push(to);
        left -= length;
    }
    if current.len() > 1 {
        out.push(current);
    }
    out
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
    // At most MAX_POINTS of them, every k-th in rollout order: past that the dots are one
    // red area over the roads, and an SVG of millions of circles takes minutes to write and open.
    let landed = data
        .rollouts
        .landings
        .iter()
        .filter(|l| l.fate == Fate::Landed)
        .count();
    let every = landed.div_ceil(MAX_POINTS).max(1);
    chart
        .draw_series(
            data.rollouts
                .landings
                .iter()
                .filter(|l| l.fate == Fate::Landed)
                .step_by(every)
                .map(|l| {
                    Circle::new(
                        km(l.trigger_m),
                        layers.scale.point,
                        RGBColor(220, 20, 60).mix(0.22).filled(),
                    )
                }),
        )
        .map_err(err)?;
    let label = if every == 1 {
        "30 % SoC points (all rollouts)".to_string()
    } else {
        format!("30 % SoC points (every {every}th of {landed})")
    };
    layers.add(label, Swatch::Dot(RGBColor(220, 20, 60).mix(0.5), 3));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::dashes;

    fn length(line: &[(f64, f64)]) -> f64 {
        line.windows(2)
            .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
            .sum()
    }

    #[test]
    fn dashes_cut_a_street_into_joined_pieces_of_the_length_asked() {
        // An L-shaped street of length 3 + 4.5 = 7.5, in pieces of 1: eight of them.
        let street = [(0.0, 0.0), (3.0, 0.0), (3.0, 4.5)];
        let pieces = dashes(&street, 1.0);
        assert_eq!(pieces.len(), 8);
        for p in &pieces[..7] {
            assert!((length(p) - 1.0).abs() < 1e-12, "{p:?}");
        }
        assert!((length(&pieces[7]) - 0.5).abs() < 1e-12);
        for w in pieces.windows(2) {
            assert_eq!(w[0].last(), w[1].first(), "pieces join");
        }
        assert_eq!(pieces[0].first(), Some(&(0.0, 0.0)));
        assert_eq!(pieces[7].last(), Some(&(3.0, 4.5)));
        // The corner is inside the fourth piece, kept as a point of it.
        assert!(pieces[3].contains(&(3.0, 0.0)));
        assert!(dashes(&[], 1.0).is_empty());
    }
}
