//! Road networks: the default grid, a user's network from CSV files, shortest paths, nearest
//! vertices.

use std::cmp::Ordering;
use std::collections::{BTreeMap, BTreeSet, BinaryHeap, VecDeque};
use std::path::Path;

use rand::Rng;
use rand::seq::SliceRandom;

use crate::error::{Result, SimError};

/// An undirected road network with Euclidean coordinates (metres) and edge lengths (metres).
///
/// Vertices are `0..n` internally; `ids` keeps the user's node ids for reports. Built only through
/// validated constructors: connected, the depot present, finite coordinates, positive lengths, no
/// self-loops or duplicate edges.
#[derive(Debug, Clone)]
pub struct RoadNetwork {
    /// The user's id of each vertex.
    pub ids: Vec<i64>,
    /// `[x_m, y_m]` of each vertex.
    pub xy: Vec<[f64; 2]>,
    /// Edges `(a, b, length_m)` with `a < b`.
    pub edges: Vec<(usize, usize, f64)>,
    /// The depot vertex.
    pub depot: usize,
    adjacency: Vec<Vec<(usize, f64)>>,
    index: Option<GridIndex>,
}

/// Networks above this many vertices get a spatial index for nearest-vertex queries.
const INDEX_MIN_VERTICES: usize = 128;

impl RoadNetwork {
    /// Builds and validates a network from vertices and edges (indices into `xy`).
    ///
    /// # Errors
    /// [`SimError::TooSmall`], [`SimError::Disconnected`], and the record errors with `path`
    /// `"<memory>"` for a self-loop, duplicate edge, non-finite coordinate or non-positive length.
    pub fn new(
        ids: Vec<i64>,
        xy: Vec<[f64; 2]>,
        edges: Vec<(usize, usize, f64)>,
        depot: usize,
    ) -> Result<Self> {
        let n = xy.len();
        if n < 2 {
            return Err(SimError::TooSmall {
                reason: format!("{n} node(s); at least 2 are needed"),
            });
        }
        if edges.is_empty() {
            return Err(SimError::TooSmall {
                reason: "no edges".into(),
            });
        }
        let mut adjacency = vec![Vec::new(); n];
        let mut normalised = Vec::with_capacity(edges.len());
        for &(a, b, len) in &edges {
            let (a, b) = (a.min(b), a.max(b));
            adjacency[a].push((b, len));
            adjacency[b].push((a, len));
            normalised.push((a, b, len));
        }
        let index = (n >= INDEX_MIN_VERTICES).then(|| GridIndex::new(&xy));
        let network = Self {
            ids,
            xy,
            edges: normalised,
            depot,
            adjacency,
            index,
        };
        network.check_connected()?;
        Ok(network)
    }

    /// The default synthetic network (from the authors' related code): a `size × size` grid with
    /// `spacing_m` between neighbours, with `removed` random non-depot nodes deleted one at a time
    /// as long as the rest stays connected. The depot is the node at (0, 0). Node ids are
    /// `row * size + column` of the full grid.
    ///
    /// # Errors
    /// [`SimError::Config`] if `size < 2`, `spacing_m` is not positive, or `removed` nodes cannot
    /// be removed while keeping the grid connected.
    pub fn grid<R: Rng + ?Sized>(
        size: usize,
        spacing_m: f64,
        removed: usize,
        rng: &mut R,
    ) -> Result<Self> {
        if size < 2 {
            return Err(crate::error::config_err(
                "road.grid_size",
                "must be at least 2",
            ));
        }
        if !(spacing_m > 0.0 && spacing_m.is_finite()) {
            return Err(crate::error::config_err(
                "road.spacing_m",
                "must be finite and > 0",
            ));
        }
        let total = size * size;
        if removed + 2 > total {
            return Err(crate::error::config_err(
                "road.removed_nodes",
                format!("{removed} of {total} grid nodes leaves fewer than 2"),
            ));
        }
        let mut alive = vec![true; total];
        let neighbours = |v: usize| {
            let (r, c) = (v / size, v % size);
            let mut out = Vec::with_capacity(4);
            if r > 0 {
                out.push(v - size);
            }
            if r + 1 < size {
                out.push(v + size);
            }
            if c > 0 {
                out.push(v - 1);
            }
            if c + 1 < size {
                out.push(v + 1);
            }
            out
        };
        let connected = |alive: &[bool]| {
            let start = 0;
            let mut seen = vec![false; total];
            let mut queue = VecDeque::from([start]);
            seen[start] = true;
            let mut count = 1;
            while let Some(v) = queue.pop_front() {
                for w in neighbours(v) {
                    if alive[w] && !seen[w] {
                        seen[w] = true;
                        count += 1;
                        queue.push_back(w);
                    }
                }
            }
            count == alive.iter().filter(|&&a| a).count()
        };
        let mut order: Vec<usize> = (1..total).collect();
        order.shuffle(rng);
        let mut done = 0;
        // A node whose removal would disconnect the grid now may become removable once the part it
        // holds on to is gone, so sweep the order again while progress is made.
        let mut progress = true;
        while done < removed && progress {
            progress = false;
            for &v in &order {
                if done == removed {
                    break;
                }
                if !alive[v] {
                    continue;
                }
                alive[v] = false;
                if connected(&alive) {
                    done += 1;
                    progress = true;
                } else {
                    alive[v] = true;
                }
            }
        }
        if done < removed {
            return Err(crate::error::config_err(
                "road.removed_nodes",
                format!("only {done} nodes could be removed while keeping the grid connected"),
            ));
        }
        let index: BTreeMap<usize, usize> = (0..total)
            .filter(|&v| alive[v])
            .enumerate()
            .map(|(i, v)| (v, i))
            .collect();
        let ids = index.keys().map(|&v| v as i64).collect();
        let xy = index
            .keys()
            .map(|&v| [(v % size) as f64 * spacing_m, (v / size) as f64 * spacing_m])
            .collect();
        let mut edges = Vec::new();
        for (&v, &i) in &index {
            for w in neighbours(v) {
                if w > v
                    && let Some(&j) = index.get(&w)
                {
                    edges.push((i, j, spacing_m));
                }
            }
        }
        Self::new(ids, xy, edges, 0)
    }

    /// Loads a network from a nodes CSV (`id,x_m,y_m`) and an edges CSV (`from,to[,length_m]`;
    /// the length defaults to the Euclidean distance). Columns are found by header name, in any
    /// order; extra columns are ignored.
    ///
    /// # Errors
    /// A distinct [`SimError`] for each fault, naming the file and line: missing column,
    /// unparsable or non-finite value, duplicate node, unknown node in an edge, self-loop,
    /// duplicate edge, non-positive length, missing depot, disconnected network.
    pub fn from_csv(nodes: &Path, edges: &Path, depot_id: i64) -> Result<Self> {
        let mut reader = open_csv(nodes)?;
        let header = headers(&mut reader, nodes)?;
        let col = |name: &'static str| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or(SimError::MissingColumn {
                    path: nodes.to_path_buf(),
                    column: name,
                    expected: "id, x_m, y_m",
                })
        };
        let (c_id, c_x, c_y) = (col("id")?, col("x_m")?, col("y_m")?);
        let mut ids = Vec::new();
        let mut xy = Vec::new();
        let mut index: BTreeMap<i64, usize> = BTreeMap::new();
        for (k, record) in reader.records().enumerate() {
            let line = k as u64 + 2;
            let record = record.map_err(|e| record_err(nodes, line, e.to_string()))?;
            let id: i64 = parse(&record, c_id, nodes, line, "id")?;
            let x: f64 = parse(&record, c_x, nodes, line, "x_m")?;
            let y: f64 = parse(&record, c_y, nodes, line, "y_m")?;
            for (v, field) in [(x, "x_m"), (y, "y_m")] {
                if !v.is_finite() {
                    return Err(SimError::NotFinite {
                        path: nodes.to_path_buf(),
                        line,
                        field,
                    });
                }
            }
            if index.insert(id, ids.len()).is_some() {
                return Err(SimError::DuplicateNode {
                    path: nodes.to_path_buf(),
                    line,
                    node: id,
                });
            }
            ids.push(id);
            xy.push([x, y]);
        }
        let mut reader = open_csv(edges)?;
        let header = headers(&mut reader, edges)?;
        let col = |name: &'static str| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or(SimError::MissingColumn {
                    path: edges.to_path_buf(),
                    column: name,
                    expected: "from, to and optionally length_m",
                })
        };
        let (c_from, c_to) = (col("from")?, col("to")?);
        let c_len = header.iter().position(|h| h == "length_m");
        let mut seen = BTreeSet::new();
        let mut list = Vec::new();
        for (k, record) in reader.records().enumerate() {
            let line = k as u64 + 2;
            let record = record.map_err(|e| record_err(edges, line, e.to_string()))?;
            let from: i64 = parse(&record, c_from, edges, line, "from")?;
            let to: i64 = parse(&record, c_to, edges, line, "to")?;
            let lookup = |node: i64| {
                index.get(&node).copied().ok_or(SimError::UnknownNode {
                    path: edges.to_path_buf(),
                    line,
                    node,
                })
            };
            let (a, b) = (lookup(from)?, lookup(to)?);
            if a == b {
                return Err(SimError::SelfLoop {
                    path: edges.to_path_buf(),
                    line,
                    node: from,
                });
            }
            if !seen.insert((a.min(b), a.max(b))) {
                return Err(SimError::DuplicateEdge {
                    path: edges.to_path_buf(),
                    line,
                    from,
                    to,
                });
            }
            let euclid = distance(xy[a], xy[b]);
            let length_m = match c_len.map(|c| record.get(c).unwrap_or("").trim()) {
                None | Some("") => euclid,
                Some(_) => parse(&record, c_len.unwrap_or(0), edges, line, "length_m")?,
            };
            if !length_m.is_finite() {
                return Err(SimError::NotFinite {
                    path: edges.to_path_buf(),
                    line,
                    field: "length_m",
                });
            }
            if length_m <= 0.0 {
                return Err(SimError::BadLength {
                    path: edges.to_path_buf(),
                    line,
                    length_m,
                });
            }
            list.push((a, b, length_m));
        }
        let depot = *index
            .get(&depot_id)
            .ok_or(SimError::MissingDepot { depot: depot_id })?;
        Self::new(ids, xy, list, depot)
    }

    /// Number of vertices.
    #[must_use]
    pub fn n_vertices(&self) -> usize {
        self.xy.len()
    }

    /// Neighbours of `v` with edge lengths.
    #[must_use]
    pub fn neighbours(&self, v: usize) -> &[(usize, f64)] {
        &self.adjacency[v]
    }

    /// `(min_x, min_y, max_x, max_y)` of the vertices.
    #[must_use]
    pub fn bounds(&self) -> [f64; 4] {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &self.xy {
            b[0] = b[0].min(p[0]);
            b[1] = b[1].min(p[1]);
            b[2] = b[2].max(p[0]);
            b[3] = b[3].max(p[1]);
        }
        b
    }

    /// The vertex nearest to `p` (lowest index among ties) and its distance: through a uniform
    /// grid index (about one vertex per cell, searched ring by ring) on networks of 128 vertices
    /// or more, by a linear scan below that or for points outside the network's bounding box.
    #[must_use]
    pub fn nearest(&self, p: [f64; 2]) -> (usize, f64) {
        if let Some(index) = &self.index
            && let Some(found) = index.nearest(&self.xy, p)
        {
            return found;
        }
        self.nearest_linear(p)
    }

    /// [`nearest`](Self::nearest) by a scan of every vertex, `O(V)`.
    #[must_use]
    pub fn nearest_linear(&self, p: [f64; 2]) -> (usize, f64) {
        let mut best = (0, f64::INFINITY);
        for (v, &q) in self.xy.iter().enumerate() {
            let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
            if d < best.1 {
                best = (v, d);
            }
        }
        (best.0, best.1.sqrt())
    }

    /// Shortest paths from every vertex (one Dijkstra per source): `O(V (E + V) log V)` time and
    /// `O(V²)` memory — for networks up to a few thousand vertices.
    #[must_use]
    pub fn all_pairs(&self) -> ShortestPaths {
        let all: Vec<usize> = (0..self.n_vertices()).collect();
        ShortestPaths::from_sources(self, &all)
    }

    /// Dijkstra from `source`: distances and predecessors (`usize::MAX` for the source and for
    /// unreachable vertices). Ties are broken towards lower vertex indices.
    #[must_use]
    pub fn dijkstra(&self, source: usize) -> (Vec<f64>, Vec<usize>) {
        dijkstra_on(&self.adjacency, source)
    }

    fn check_connected(&self) -> Result<()> {
        let n = self.n_vertices();
        let mut component = vec![usize::MAX; n];
        let mut components = 0;
        for start in std::iter::once(self.depot).chain(0..n) {
            if component[start] != usize::MAX {
                continue;
            }
            let mut queue = VecDeque::from([start]);
            component[start] = components;
            while let Some(v) = queue.pop_front() {
                for &(w, _) in &self.adjacency[v] {
                    if component[w] == usize::MAX {
                        component[w] = components;
                        queue.push_back(w);
                    }
                }
            }
            components += 1;
        }
        if components > 1 {
            let example = (0..n).find(|&v| component[v] != 0).unwrap_or(0);
            return Err(SimError::Disconnected {
                components,
                example: self.ids[example],
            });
        }
        Ok(())
    }
}

/// Shortest-path trees from a set of source vertices (all vertices for [`RoadNetwork::all_pairs`]).
/// Queries between two non-sources run a Dijkstra on the spot.
#[derive(Debug, Clone)]
pub struct ShortestPaths {
    n: usize,
    /// Row of each vertex among the sources, `u32::MAX` if it is not one.
    row_of: Vec<u32>,
    dist: Vec<f64>,
    pred: Vec<u32>,
    adjacency: Vec<Vec<(usize, f64)>>,
}

impl ShortestPaths {
    /// One Dijkstra per source, in parallel: `O(|sources| (E + V) log V)` time,
    /// `O(|sources| · V)` memory.
    #[must_use]
    pub fn from_sources(road: &RoadNetwork, sources: &[usize]) -> Self {
        use rayon::prelude::*;
        let n = road.n_vertices();
        let mut unique: Vec<usize> = sources.to_vec();
        unique.sort_unstable();
        unique.dedup();
        let mut row_of = vec![u32::MAX; n];
        for (row, &s) in unique.iter().enumerate() {
            row_of[s] = row as u32;
        }
        let rows: Vec<(Vec<f64>, Vec<usize>)> =
            unique.par_iter().map(|&s| road.dijkstra(s)).collect();
        let mut dist = Vec::with_capacity(unique.len() * n);
        let mut pred = Vec::with_capacity(unique.len() * n);
        for (d, p) in rows {
            dist.extend(d);
            pred.extend(p.into_iter().map(|v| u32::try_from(v).unwrap_or(u32::MAX)));
        }
        Self {
            n,
            row_of,
            dist,
            pred,
            adjacency: road.adjacency.clone(),
        }
    }

    fn row(&self, v: usize) -> Option<usize> {
        let r = self.row_of[v];
        (r != u32::MAX).then_some(r as usize)
    }

    /// Shortest-path distance (metres).
    #[must_use]
    pub fn dist(&self, a: usize, b: usize) -> f64 {
        match (self.row(a), self.row(b)) {
            (Some(r), _) => self.dist[r * self.n + b],
            (None, Some(r)) => self.dist[r * self.n + a],
            (None, None) => dijkstra_on(&self.adjacency, a).0[b],
        }
    }

    /// The vertices of a shortest path from `a` to `b`, both included.
    #[must_use]
    pub fn path(&self, a: usize, b: usize) -> Vec<usize> {
        // Walk a predecessor tree from the far end back to its root.
        let walk = |pred: &dyn Fn(usize) -> usize, root: usize, from: usize| {
            let mut out = vec![from];
            let mut v = from;
            while v != root {
                v = pred(v);
                if v == usize::MAX {
                    break;
                }
                out.push(v);
            }
            out
        };
        match (self.row(a), self.row(b)) {
            (Some(r), _) => {
                let base = r * self.n;
                let mut p = walk(&|v| self.pred_at(base + v), a, b);
                p.reverse();
                p
            }
            (None, Some(r)) => {
                let base = r * self.n;
                walk(&|v| self.pred_at(base + v), b, a)
            }
            (None, None) => {
                let (_, pred) = dijkstra_on(&self.adjacency, a);
                let mut p = walk(&|v| pred[v], a, b);
                p.reverse();
                p
            }
        }
    }

    fn pred_at(&self, k: usize) -> usize {
        let p = self.pred[k];
        if p == u32::MAX {
            usize::MAX
        } else {
            p as usize
        }
    }
}

/// Euclidean distance.
#[must_use]
pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn dijkstra_on(adjacency: &[Vec<(usize, f64)>], source: usize) -> (Vec<f64>, Vec<usize>) {
    let n = adjacency.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut pred = vec![usize::MAX; n];
    let mut heap = BinaryHeap::new();
    dist[source] = 0.0;
    heap.push(Entry(0.0, source));
    while let Some(Entry(d, v)) = heap.pop() {
        if d > dist[v] {
            continue;
        }
        for &(w, len) in &adjacency[v] {
            let nd = d + len;
            if nd < dist[w] || (nd == dist[w] && v < pred[w]) {
                if nd < dist[w] {
                    heap.push(Entry(nd, w));
                }
                dist[w] = nd;
                pred[w] = v;
            }
        }
    }
    (dist, pred)
}

/// A uniform grid over the vertices' bounding box, about one vertex per cell.
#[derive(Debug, Clone)]
struct GridIndex {
    origin: [f64; 2],
    cell_m: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl GridIndex {
    fn new(xy: &[[f64; 2]]) -> Self {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in xy {
            b = [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ];
        }
        let (w, h) = ((b[2] - b[0]).max(1e-9), (b[3] - b[1]).max(1e-9));
        let cell_m = (w * h / xy.len() as f64).sqrt().max(w.max(h) / 4096.0);
        let nx = ((w / cell_m).floor() as usize + 1).max(1);
        let ny = ((h / cell_m).floor() as usize + 1).max(1);
        let mut cells = vec![Vec::new(); nx * ny];
        for (v, p) in xy.iter().enumerate() {
            let cx = (((p[0] - b[0]) / cell_m) as usize).min(nx - 1);
            let cy = (((p[1] - b[1]) / cell_m) as usize).min(ny - 1);
            cells[cy * nx + cx].push(v as u32);
        }
        Self {
            origin: [b[0], b[1]],
            cell_m,
            nx,
            ny,
            cells,
        }
    }

    /// Nearest vertex to a point inside the grid (`None` outside it), lowest index among ties.
    fn nearest(&self, xy: &[[f64; 2]], p: [f64; 2]) -> Option<(usize, f64)> {
        let fx = (p[0] - self.origin[0]) / self.cell_m;
        let fy = (p[1] - self.origin[1]) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.nx as f64 && fy < self.ny as f64) {
            return None;
        }
        let (cx, cy) = (fx as usize, fy as usize);
        let mut best: Option<(f64, usize)> = None;
        for r in 0..self.nx.max(self.ny) {
            // Every vertex in ring r or beyond is at least r − 1 whole cells away from p.
            if let Some((d2, _)) = best
                && d2.sqrt() < (r as f64 - 1.0) * self.cell_m
            {
                break;
            }
            let (x_lo, x_hi) = (cx.saturating_sub(r), (cx + r).min(self.nx - 1));
            let (y_lo, y_hi) = (cy.saturating_sub(r), (cy + r).min(self.ny - 1));
            for y in y_lo..=y_hi {
                for x in x_lo..=x_hi {
                    let on_ring = x.abs_diff(cx) == r || y.abs_diff(cy) == r;
                    if !on_ring {
                        continue;
                    }
                    for &v in &self.cells[y * self.nx + x] {
                        let q = xy[v as usize];
                        let d2 = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                        let v = v as usize;
                        if best.is_none_or(|(bd, bv)| d2 < bd || (d2 == bd && v < bv)) {
                            best = Some((d2, v));
                        }
                    }
                }
            }
        }
        best.map(|(d2, v)| (v, d2.sqrt()))
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry(f64, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on distance, then on vertex.
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}

fn open_csv(path: &Path) -> Result<csv::Reader<std::fs::File>> {
    let file = std::fs::File::open(path).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file))
}

fn headers(reader: &mut csv::Reader<std::fs::File>, path: &Path) -> Result<Vec<String>> {
    Ok(reader
        .headers()
        .map_err(|e| record_err(path, 1, e.to_string()))?
        .iter()
        .map(|h| h.trim().to_string())
        .collect())
}

fn record_err(path: &Path, line: u64, reason: String) -> SimError {
    SimError::Record {
        path: path.to_path_buf(),
        line,
        reason,
    }
}

fn parse<T: std::str::FromStr>(
    record: &csv::StringRecord,
    column: usize,
    path: &Path,
    line: u64,
    field: &'static str,
) -> Result<T> {
    let raw = record.get(column).unwrap_or("");
    raw.parse().map_err(|_| {
        record_err(
            path,
            line,
            format!("`{field}` = {raw:?} is not a valid number"),
        )
    })
}
