//! Where a UAV can land: the road vertices that can be nearest to a point of its circle's disc.
//!
//! A UAV flies chords between points of its circle, and when its charge reaches the trigger it
//! flies to the road vertex nearest the point where it is, which lies in the closed disc of its
//! circle. If every point of that disc is within `B` of some vertex, the vertex it lands at is
//! within `B` of a point of the disc, so within `r + B` of the centre. [`Reach`] finds such a
//! `B` for each disc from a raster of the road network's empty space, and lists the vertices
//! within `r + B`: a superset of every landing the flight can have, whatever the wind.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use crate::error::{LearnError, Result};
use serde::{Deserialize, Serialize};

/// Raster cells along the longer side of the region [`Reach`] bounds.
const RASTER_CELLS: f64 = 128.0;

/// Discs whose lists [`Reach::vertices_into`] keeps (about 1.7 kB each at the large world's
/// 420 vertices a list): every context of a run, whose lists are the same at every epoch.
const CACHED_LISTS: usize = 1 << 16;

/// Added to every reach radius (m), so that the rounding of a trigger point's position (at the
/// scale of 1e-9 m) never puts a landing outside it.
const SLACK_M: f64 = 1.0;

/// The road vertices each UAV can land at, from the vertices' positions and a rectangle (the
/// road network and every training disc, grown by the largest radius) in which the empty space
/// is rastered. A disc outside the rectangle gets the looser bound `B = r + d(c)` (`d(c)` the
/// distance from its centre to the nearest vertex), which holds everywhere.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reach {
    xy: Vec<[f64; 2]>,
    /// `[x_min, y_min, x_max, y_max]` of the rastered rectangle (m).
    bounds: [f64; 4],
    /// Added to every UAV's reach (m): more vertices than it can land at, each of which the
    /// softmax then learns to leave out.
    #[serde(default)]
    margin_m: f64,
    #[serde(skip)]
    index: OnceLock<Index>,
    #[serde(skip)]
    lists: ListCache,
}

/// The lists of the discs seen so far, by the bits of `(centre, radius)`, shared by the clones of
/// a [`Reach`] (they list the same vertices for the same disc).
#[derive(Clone, Default)]
struct ListCache(Arc<Mutex<Lists>>);

/// A disc's list by the bits of its centre and radius.
type Lists = HashMap<[u64; 3], Arc<[u32]>>;

impl std::fmt::Debug for ListCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let n = self.0.lock().map_or(0, |m| m.len());
        write!(f, "ListCache({n} discs)")
    }
}

impl PartialEq for Reach {
    fn eq(&self, other: &Self) -> bool {
        self.xy == other.xy && self.bounds == other.bounds && self.margin_m == other.margin_m
    }
}

/// The raster: square cells of side `cell` from `origin`, each with an upper bound of the
/// distance from any of its points to the nearest vertex, and the vertices in each cell.
#[derive(Debug, Clone)]
struct Index {
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// Per cell (row-major, `y` outer): `d(centre) + cell / √2 ≥ d(p)` for every `p` in it.
    upper: Vec<f64>,
    /// Per cell, `start[c]..start[c + 1]` indexes `vertices`.
    start: Vec<usize>,
    vertices: Vec<u32>,
}

impl Reach {
    /// The reach of UAVs over vertices at `xy`, rastering the rectangle that holds the vertices
    /// and every disc `(centre, radius)` of `discs`, grown by the largest radius.
    ///
    /// # Errors
    /// A description of the fault: no vertices, a position or a disc that is not finite, a
    /// negative radius, or more than `u32::MAX` vertices.
    pub fn new(
        xy: Vec<[f64; 2]>,
        discs: impl IntoIterator<Item = ([f64; 2], f64)>,
    ) -> Result<Self> {
        if xy.is_empty() || xy.len() > u32::MAX as usize {
            return Err(LearnError::Invalid(format!("{} vertices", xy.len())));
        }
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &xy {
            b = [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ];
        }
        let mut grow: f64 = 0.0;
        for (c, r) in discs {
            if !(c[0].is_finite() && c[1].is_finite() && r.is_finite() && r >= 0.0) {
                return Err(LearnError::Invalid(format!(
                    "a circle at ({}, {}) of radius {r}",
                    c[0], c[1]
                )));
            }
            b = [
                b[0].min(c[0] - r),
                b[1].min(c[1] - r),
                b[2].max(c[0] + r),
                b[3].max(c[1] + r),
            ];
            grow = grow.max(r);
        }
        let reach = Self {
            xy,
            bounds: [b[0] - grow, b[1] - grow, b[2] + grow, b[3] + grow],
            margin_m: 0.0,
            index: OnceLock::new(),
            lists: ListCache::default(),
        };
        reach.check()?;
        Ok(reach)
    }

    /// Checks a reach read from a file: finite positions and an ordered, finite rectangle.
    ///
    /// # Errors
    /// A description of the first fault.
    pub fn check(&self) -> Result<()> {
        if let Some(i) = self
            .xy
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(LearnError::Invalid(format!(
                "vertex {i}'s position is not finite"
            )));
        }
        let [x0, y0, x1, y1] = self.bounds;
        let finite = [x0, y0, x1, y1].iter().all(|v| v.is_finite());
        if !(self.margin_m.is_finite() && self.margin_m >= 0.0) {
            return Err(LearnError::Invalid(format!(
                "the margin {} m is not a finite length",
                self.margin_m
            )));
        }
        if !(finite && x0 <= x1 && y0 <= y1 && (x1 - x0).max(y1 - y0) < 1e12) {
            return Err(LearnError::Invalid(format!(
                "the rastered rectangle [{x0}, {y0}, {x1}, {y1}] is not an ordered, finite one"
            )));
        }
        Ok(())
    }

    /// The same reach with `margin_m` added to every UAV's.
    ///
    /// # Errors
    /// [`LearnError::Data`] for a margin that is not a finite length `≥ 0`.
    pub fn with_margin(mut self, margin_m: f64) -> Result<Self> {
        if !(margin_m.is_finite() && margin_m >= 0.0) {
            return Err(LearnError::Data(format!(
                "a reach margin of {} m: it must be a finite length ≥ 0",
                dol_text::number(margin_m)
            )));
        }
        self.margin_m = margin_m;
        self.lists = ListCache::default();
        Ok(self)
    }

    /// Vertices it lists.
    #[must_use]
    pub fn n_vertices(&self) -> usize {
        self.xy.len()
    }

    fn index(&self) -> &Index {
        self.index.get_or_init(|| Index::new(&self.xy, self.bounds))
    }

    /// `B` for the disc of `centre` and `radius`: every point of the disc is within `B` of a
    /// vertex.
    #[must_use]
    pub fn empty_space(&self, centre: [f64; 2], radius: f64) -> f64 {
        let ix = self.index();
        let cells = |lo: f64, hi: f64, n: usize, o: f64| {
            let a = ((lo - o) / ix.cell).floor();
            let b = ((hi - o) / ix.cell).floor();
            (a >= 0.0 && b < n as f64).then_some((a as usize, b as usize))
        };
        let x = cells(centre[0] - radius, centre[0] + radius, ix.nx, ix.origin[0]);
        let y = cells(centre[1] - radius, centre[1] + radius, ix.ny, ix.origin[1]);
        match (x, y) {
            (Some((x0, x1)), Some((y0, y1))) => {
                let mut b: f64 = 0.0;
                for row in y0..=y1 {
                    for &u in &ix.upper[row * ix.nx + x0..=row * ix.nx + x1] {
                        b = b.max(u);
                    }
                }
                b
            }
            _ => radius + nearest_distance(&self.xy, centre),
        }
    }

    /// The vertices (ascending) a UAV whose circle has `centre` and `radius` can land at,
    /// appended to `out`.
    pub fn vertices_into(&self, centre: [f64; 2], radius: f64, out: &mut Vec<u32>) {
        let key = [centre[0].to_bits(), centre[1].to_bits(), radius.to_bits()];
        let cached = self.lists.0.lock().ok().and_then(|m| m.get(&key).cloned());
        if let Some(list) = cached {
            out.extend_from_slice(&list);
            return;
        }
        let first = out.len();
        self.scan_into(centre, radius, out);
        if let Ok(mut m) = self.lists.0.lock()
            && m.len() < CACHED_LISTS
        {
            m.insert(key, out[first..].into());
        }
    }

    /// [`vertices_into`](Self::vertices_into) without the cache: the raster's cells under the
    /// disc's bounding square, each vertex tested.
    fn scan_into(&self, centre: [f64; 2], radius: f64, out: &mut Vec<u32>) {
        let reach = radius + self.empty_space(centre, radius) + SLACK_M + self.margin_m;
        let ix = self.index();
        let first = out.len();
        let span = |c: f64, o: f64, n: usize| {
            let lo = ((c - reach - o) / ix.cell).floor().max(0.0);
            let hi = ((c + reach - o) / ix.cell).floor().min(n as f64 - 1.0);
            (lo as usize, hi as usize, lo <= hi)
        };
        let (x0, x1, some_x) = span(centre[0], ix.origin[0], ix.nx);
        let (y0, y1, some_y) = span(centre[1], ix.origin[1], ix.ny);
        let r2 = reach * reach;
        let near = |v: u32| {
            let p = self.xy[v as usize];
            (p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2) <= r2
        };
        if some_x && some_y {
            for row in y0..=y1 {
                let cells = row * ix.nx + x0..=row * ix.nx + x1;
                let (a, b) = (ix.start[*cells.start()], ix.start[*cells.end() + 1]);
                out.extend(ix.vertices[a..b].iter().copied().filter(|&v| near(v)));
            }
        }
        // Every vertex is in the raster's rectangle, so the cells found them all.
        out[first..].sort_unstable();
    }
}

/// The distance from `p` to the nearest of `xy` (a scan).
fn nearest_distance(xy: &[[f64; 2]], p: [f64; 2]) -> f64 {
    xy.iter()
        .map(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2))
        .fold(f64::INFINITY, f64::min)
        .sqrt()
}

impl Index {
    fn new(xy: &[[f64; 2]], bounds: [f64; 4]) -> Self {
        let [x0, y0, x1, y1] = bounds;
        let cell = ((x1 - x0).max(y1 - y0) / RASTER_CELLS).max(1e-9);
        let nx = (((x1 - x0) / cell).floor() as usize + 1).max(1);
        let ny = (((y1 - y0) / cell).floor() as usize + 1).max(1);
        let of = |p: [f64; 2]| {
            let cx = (((p[0] - x0) / cell).floor().max(0.0) as usize).min(nx - 1);
            let cy = (((p[1] - y0) / cell).floor().max(0.0) as usize).min(ny - 1);
            cy * nx + cx
        };
        let mut count = vec![0usize; nx * ny + 1];
        for &p in xy {
            count[of(p) + 1] += 1;
        }
        for c in 1..count.len() {
            count[c] += count[c - 1];
        }
        let start = count;
        let mut fill = start.clone();
        let mut vertices = vec![0u32; xy.len()];
        for (v, &p) in xy.iter().enumerate() {
            let c = of(p);
            vertices[fill[c]] = v as u32;
            fill[c] += 1;
        }
        let half_diagonal = cell * std::f64::consts::FRAC_1_SQRT_2;
        let upper = (0..nx * ny)
            .map(|c| {
                let centre = [
                    x0 + ((c % nx) as f64 + 0.5) * cell,
                    y0 + ((c / nx) as f64 + 0.5) * cell,
                ];
                nearest_distance(xy, centre) + half_diagonal
            })
            .collect();
        Self {
            origin: [x0, y0],
            cell,
            nx,
            ny,
            upper,
            start,
            vertices,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The listed vertices are exactly those within `r + B + slack` (a scan), and every point
    /// of the disc is within `B` of a vertex (a fine grid over it).
    #[test]
    fn vertices_are_the_scan_and_bound_holds() {
        let mut xy = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                if (i * 7 + j * 3) % 5 != 0 {
                    xy.push([i as f64 * 100.0, j as f64 * 100.0 + (i % 3) as f64 * 10.0]);
                }
            }
        }
        let reach = Reach::new(xy.clone(), [([900.0, 900.0], 500.0)]).expect("a reach");
        for &(c, r) in &[
            ([900.0, 900.0], 500.0),
            ([0.0, 0.0], 300.0),
            ([1900.0, 100.0], 800.0),
            ([-2500.0, 900.0], 400.0), // outside the raster: the loose bound
        ] {
            let b = reach.empty_space(c, r);
            for a in 0..=40 {
                for s in 0..=10 {
                    let t = a as f64 / 40.0 * std::f64::consts::TAU;
                    let p = [
                        c[0] + r * s as f64 / 10.0 * t.cos(),
                        c[1] + r * s as f64 / 10.0 * t.sin(),
                    ];
                    assert!(nearest_distance(&xy, p) <= b, "{p:?}: bound {b}");
                }
            }
            // The vertices within `lim` of the centre, by a scan.
            let scan = |lim: f64| -> Vec<u32> {
                (0..xy.len() as u32)
                    .filter(|&v| {
                        let p = xy[v as usize];
                        (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) <= lim * lim
                    })
                    .collect()
            };
            let mut got = Vec::new();
            reach.vertices_into(c, r, &mut got);
            assert_eq!(got, scan(r + b + SLACK_M));
            assert!(!got.is_empty() && got.len() < xy.len() || c[0] < 0.0);
            // Again (from the cache, shared by a clone), appended to what the vector holds.
            let mut again = vec![7];
            reach.clone().vertices_into(c, r, &mut again);
            assert_eq!((again[0], &again[1..]), (7, &got[..]));
            // A margin lists every vertex within it too, and keeps the order.
            let mut more = Vec::new();
            reach
                .clone()
                .with_margin(250.0)
                .expect("a finite margin")
                .vertices_into(c, r, &mut more);
            assert_eq!(more, scan(r + b + SLACK_M + 250.0));
            assert!(more.len() > got.len() || got.len() == xy.len());
        }
        for refused in [f64::NAN, f64::INFINITY, -1.0] {
            assert!(reach.clone().with_margin(refused).is_err(), "{refused}");
        }
        let mut bad = reach;
        bad.margin_m = -1.0;
        assert!(
            bad.check()
                .expect_err("refused")
                .to_string()
                .contains("margin")
        );
    }
}
