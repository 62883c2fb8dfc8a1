//! Road networks: the validated network type and its queries (this file), the default grid
//! ([`grid`](RoadNetwork::grid), `grid.rs`), a user's network from CSV files
//! ([`from_csv`](RoadNetwork::from_csv), `load.rs`), shortest paths (`paths.rs`) and the spatial
//! index behind nearest-vertex queries (`index.rs`).

mod grid;
mod index;
mod load;
pub mod osm;
mod paths;

use std::collections::VecDeque;

pub use paths::ShortestPaths;

use crate::error::{Result, SimError};
use index::GridIndex;

/// An undirected road network with Euclidean coordinates (metres) and edge lengths (metres).
///
/// Vertices are `0..n` internally; `ids` keeps the user's node ids for reports. Built only through
/// validated constructors: connected, the depot present, finite coordinates, positive lengths, no
/// self-loops or duplicate edges.
///
/// The fields are private so that the adjacency and the spatial index, derived at construction,
/// cannot go stale: read them through [`ids`](Self::ids), [`xy`](Self::xy),
/// [`edges`](Self::edges) and [`depot`](Self::depot).
#[derive(Debug, Clone)]
pub struct RoadNetwork {
    ids: Vec<i64>,
    xy: Vec<[f64; 2]>,
    edges: Vec<(usize, usize, f64)>,
    depot: usize,
    adjacency: Vec<Vec<(usize, f64)>>,
    index: Option<GridIndex>,
    /// Per edge, the points of its street between its ends, from `a` to `b` (empty: straight);
    /// no entry at all for a network without shapes.
    shapes: Vec<Vec<[f64; 2]>>,
    /// The edge index of each `(a, b)`, `a < b`, for a network with shapes.
    edge_of: std::collections::HashMap<(usize, usize), usize>,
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
        Self::new_with_shapes(ids, xy, edges, Vec::new(), depot)
    }

    /// As [`RoadNetwork::new`], with each edge's shape: the points of its street between its
    /// ends, in the direction the edge is given (empty for a straight edge), or no shapes at
    /// all (`shapes` empty). Shapes are for drawing; lengths are the edges' own.
    ///
    /// # Errors
    /// As [`RoadNetwork::new`]; shapes that are neither empty nor one per edge, or hold a
    /// non-finite point.
    pub fn new_with_shapes(
        ids: Vec<i64>,
        xy: Vec<[f64; 2]>,
        edges: Vec<(usize, usize, f64)>,
        shapes: Vec<Vec<[f64; 2]>>,
        depot: usize,
    ) -> Result<Self> {
        if !shapes.is_empty() && shapes.len() != edges.len() {
            return Err(SimError::TooSmall {
                reason: format!("{} edge shapes for {} edges", shapes.len(), edges.len()),
            });
        }
        if shapes.iter().flatten().flatten().any(|c| !c.is_finite()) {
            return Err(SimError::TooSmall {
                reason: "an edge shape holds a non-finite point".into(),
            });
        }
        let mut shapes = shapes;
        let n = xy.len();
        if depot >= n {
            return Err(SimError::TooSmall {
                reason: format!("the depot index {depot} is not one of the {n} vertices"),
            });
        }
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
        let mut edge_of = std::collections::HashMap::new();
        for (i, &(a, b, len)) in edges.iter().enumerate() {
            if a >= n || b >= n {
                return Err(SimError::TooSmall {
                    reason: format!("edge ({a}, {b}) names a vertex beyond the {n} given"),
                });
            }
            if a > b
                && let Some(shape) = shapes.get_mut(i)
            {
                shape.reverse();
            }
            let (a, b) = (a.min(b), a.max(b));
            adjacency[a].push((b, len));
            adjacency[b].push((a, len));
            normalised.push((a, b, len));
            if !shapes.is_empty() {
                edge_of.insert((a, b), i);
            }
        }
        let index = (n >= INDEX_MIN_VERTICES).then(|| GridIndex::new(&xy));
        let network = Self {
            ids,
            xy,
            edges: normalised,
            depot,
            adjacency,
            index,
            shapes,
            edge_of,
        };
        network.check_connected()?;
        Ok(network)
    }

    /// The user's id of each vertex.
    #[must_use]
    pub fn ids(&self) -> &[i64] {
        &self.ids
    }

    /// `[x_m, y_m]` of each vertex.
    #[must_use]
    pub fn xy(&self) -> &[[f64; 2]] {
        &self.xy
    }

    /// Edges `(a, b, length_m)` with `a < b`.
    #[must_use]
    pub fn edges(&self) -> &[(usize, usize, f64)] {
        &self.edges
    }

    /// Whether the edges carry the shapes of their streets (an OpenStreetMap network).
    #[must_use]
    pub fn has_shapes(&self) -> bool {
        !self.shapes.is_empty()
    }

    /// The points of edge `i`'s street between its ends, from its lower vertex to its higher
    /// (empty for a straight edge, or a network without shapes).
    #[must_use]
    pub fn shape(&self, i: usize) -> &[[f64; 2]] {
        self.shapes.get(i).map_or(&[], Vec::as_slice)
    }

    /// The polyline of the street from vertex `a` to its neighbour `b`: `a`, the edge's shape
    /// (in that direction), `b`. Straight for a network without shapes or vertices that are
    /// not neighbours.
    #[must_use]
    pub fn street(&self, a: usize, b: usize) -> Vec<[f64; 2]> {
        let mut line = vec![self.xy[a]];
        if let Some(&i) = self.edge_of.get(&(a.min(b), a.max(b))) {
            if a < b {
                line.extend_from_slice(&self.shapes[i]);
            } else {
                line.extend(self.shapes[i].iter().rev());
            }
        }
        line.push(self.xy[b]);
        line
    }

    /// The depot vertex.
    #[must_use]
    pub fn depot(&self) -> usize {
        self.depot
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
        paths::dijkstra_on(&self.adjacency, source)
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

/// Euclidean distance.
#[must_use]
pub fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl ShortestPaths {
    /// One Dijkstra per source of `road`, in parallel: `O(|sources| (E + V) log V)` time,
    /// `O(|sources| · V)` memory.
    #[must_use]
    pub fn from_sources(road: &RoadNetwork, sources: &[usize]) -> Self {
        Self::from_adjacency(&road.adjacency, sources)
    }
}
