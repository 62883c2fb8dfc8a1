//! From an extract's drivable ways to a [`RoadNetwork`]: the segments between consecutive nodes
//! (inside the crop), the largest connected component, the chains of degree-2 nodes merged into
//! single edges with their summed great-circle lengths and their shapes, and a projection to
//! metres around the component's centre.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::read::{self, Extract, WayTags};
use crate::error::{Result, SimError, config_err};
use crate::road::RoadNetwork;

/// The `highway` classes kept by default: those of osmnx's `drive` network (the public roads a
/// car may use) with a standard tag. osmnx keeps every `highway` value but a list of excluded
/// ones, so it also keeps rare values such as `road`, `busway` or `trail`; name them in
/// `road.osm_highways` to keep them too. `service` roads (car parks, driveways, alleys) are
/// out, as in osmnx's `drive`; add `"service"` to keep them (their `service=parking_aisle`,
/// `driveway`, `alley`, `emergency_access`, `private` and `parking` stay out, as osmnx's
/// `drive_service` leaves them).
pub const DEFAULT_HIGHWAYS: [&str; 15] = [
    "motorway",
    "motorway_link",
    "trunk",
    "trunk_link",
    "primary",
    "primary_link",
    "secondary",
    "secondary_link",
    "tertiary",
    "tertiary_link",
    "unclassified",
    "residential",
    "living_street",
    "road",
    "busway",
];

/// Mean Earth radius (m), IUGG: the sphere of the great-circle lengths and of the projection.
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

/// How an extract becomes a road network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OsmOptions {
    /// The `highway` classes a UGV may drive ([`DEFAULT_HIGHWAYS`] by default).
    pub highways: Vec<String>,
    /// A crop `[lon_min, lat_min, lon_max, lat_max]` (degrees): only nodes inside it, and the
    /// segments between two of them, are kept.
    pub bbox: Option<[f64; 4]>,
}

impl Default for OsmOptions {
    fn default() -> Self {
        Self {
            highways: DEFAULT_HIGHWAYS.iter().map(|s| (*s).to_string()).collect(),
            bbox: None,
        }
    }
}

impl OsmOptions {
    /// Checks the options: at least one highway class; a crop with `lon` in `[-180, 180]`,
    /// `lat` in `[-90, 90]` and each minimum below its maximum.
    ///
    /// # Errors
    /// [`SimError::Config`] naming `road.osm_highways` or `road.osm_bbox`.
    pub fn validate(&self) -> Result<()> {
        if self.highways.is_empty() || self.highways.iter().any(|h| h.trim().is_empty()) {
            return Err(config_err(
                "road.osm_highways",
                "names no highway class, or an empty one: name at least one (or leave it out for the default)",
            ));
        }
        if let Some(b) = self.bbox {
            let lon = |v: f64| (-180.0..=180.0).contains(&v);
            let lat = |v: f64| (-90.0..=90.0).contains(&v);
            if !(lon(b[0]) && lon(b[2]) && lat(b[1]) && lat(b[3]) && b[0] < b[2] && b[1] < b[3]) {
                return Err(config_err(
                    "road.osm_bbox",
                    format!(
                        "[{}, {}, {}, {}] is not [lon_min, lat_min, lon_max, lat_max] with lon in [-180, 180], lat in [-90, 90] and each min below its max",
                        b[0], b[1], b[2], b[3]
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Whether a UGV may drive a way with `tags` under `highways`: a `highway` class listed, not an
/// area, not closed to motor vehicles or cars, not private, and not a service road of a kind
/// that is not a through road (osmnx's `drive` rules).
#[must_use]
pub fn drivable(tags: &WayTags, highways: &[String]) -> bool {
    let is =
        |v: &Option<String>, values: &[&str]| v.as_deref().is_some_and(|v| values.contains(&v));
    tags.highway
        .as_deref()
        .is_some_and(|h| highways.iter().any(|k| k == h))
        && !is(&tags.area, &["yes"])
        && !is(&tags.motor_vehicle, &["no"])
        && !is(&tags.motorcar, &["no"])
        && !is(&tags.access, &["private"])
        && !is(
            &tags.service,
            &[
                "alley",
                "driveway",
                "emergency_access",
                "parking",
                "parking_aisle",
                "private",
            ],
        )
}

/// What an import kept and dropped, and how good its projection is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OsmReport {
    /// `PBF` or `XML`.
    pub format: String,
    /// Nodes and ways in the file.
    pub nodes_read: u64,
    /// Ways in the file.
    pub ways_read: u64,
    /// Ways with a `highway` tag.
    pub highway_ways: u64,
    /// Ways kept as drivable.
    pub drivable_ways: usize,
    /// Of those, one-way streets (driven both ways here: see [`RoadNetwork::from_osm`]).
    pub oneway_ways: usize,
    /// Node references of drivable ways to nodes the file does not have (ways cut at the
    /// extract's edge), or outside the crop.
    pub missing_nodes: usize,
    /// Nodes on drivable ways, and the segments between them, before anything is dropped.
    pub raw_nodes: usize,
    /// Segments (pairs of consecutive nodes of a way) before anything is dropped.
    pub raw_segments: usize,
    /// Connected components of that graph.
    pub components: usize,
    /// Nodes in the components other than the largest, dropped.
    pub dropped_nodes: usize,
    /// Vertices of the network (intersections and ends of the largest component).
    pub vertices: usize,
    /// Its edges (merged chains).
    pub edges: usize,
    /// `[lon, lat]` of the projection's centre (the middle of the component's bounding box).
    pub centre_lon_lat: [f64; 2],
    /// `[x_min, y_min, x_max, y_max]` of the vertices (m).
    pub extent_m: [f64; 4],
    /// The largest difference between a vertex's projected distance from the centre and its
    /// great-circle distance (m), and that distance (m).
    pub max_projection_error_m: [f64; 2],
    /// The largest relative difference between a segment's projected length and its
    /// great-circle length.
    pub max_segment_error: f64,
    /// The vertex nearest the centre (its OSM id): a natural depot.
    pub centre_vertex: i64,
}

/// Great-circle distance (m) between two `(lon, lat)` points in degrees (haversine).
#[must_use]
pub fn great_circle_m(a: (f64, f64), b: (f64, f64)) -> f64 {
    let (la, lb) = (a.1.to_radians(), b.1.to_radians());
    let (dlat, dlon) = (lb - la, (b.0 - a.0).to_radians());
    let h = (dlat / 2.0).sin().powi(2) + la.cos() * lb.cos() * (dlon / 2.0).sin().powi(2);
    2.0 * EARTH_RADIUS_M * h.sqrt().min(1.0).asin()
}

/// The local tangent plane at `centre` (equirectangular: `x = R cos φ₀ Δλ`, `y = R Δφ`), in
/// metres.
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    centre: (f64, f64),
    cos_lat: f64,
}

impl Projection {
    /// The projection around `centre` = `(lon, lat)` in degrees.
    #[must_use]
    pub fn around(centre: (f64, f64)) -> Self {
        Self {
            centre,
            cos_lat: centre.1.to_radians().cos(),
        }
    }

    /// `(lon, lat)` in degrees to `[x, y]` in metres.
    #[must_use]
    pub fn xy(&self, p: (f64, f64)) -> [f64; 2] {
        [
            EARTH_RADIUS_M * self.cos_lat * (p.0 - self.centre.0).to_radians(),
            EARTH_RADIUS_M * (p.1 - self.centre.1).to_radians(),
        ]
    }
}

/// A merged edge before it becomes one: its ends and interior nodes (raw indices, in order)
/// and the great-circle length of each segment.
#[derive(Debug, Clone)]
struct Chain {
    nodes: Vec<usize>,
    lengths: Vec<f64>,
}

impl Chain {
    fn ends(&self) -> (usize, usize) {
        (self.nodes[0], self.nodes[self.nodes.len() - 1])
    }

    fn length(&self) -> f64 {
        self.lengths.iter().sum()
    }

    /// The chain cut at its interior positions `at` (sorted, each in `1..len-1`).
    fn split(&self, at: &[usize]) -> Vec<Self> {
        let mut out = Vec::new();
        let mut from = 0;
        for &k in at.iter().chain(std::iter::once(&(self.nodes.len() - 1))) {
            out.push(Self {
                nodes: self.nodes[from..=k].to_vec(),
                lengths: self.lengths[from..k].to_vec(),
            });
            from = k;
        }
        out
    }
}

fn osm_err(path: &Path, reason: impl Into<String>) -> SimError {
    SimError::Osm {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

impl RoadNetwork {
    /// The road network of an OpenStreetMap extract (`.osm.pbf` or `.osm` XML, told apart by
    /// their contents) and a report of the import:
    ///
    /// 1. the ways a UGV may drive ([`drivable`] under `options.highways`), and of their
    ///    nodes those inside `options.bbox`;
    /// 2. every pair of consecutive nodes of such a way is an undirected segment: one-way
    ///    streets are driven both ways, as the network is undirected (a UGV's tour is a
    ///    closed loop over shortest paths, and a slow service robot may use a street against
    ///    its one-way rule; the report counts them);
    /// 3. the largest connected component is kept (the others are counted as dropped);
    /// 4. its vertices are the nodes where the graph branches or ends (degree other than 2),
    ///    and each chain of degree-2 nodes between two of them becomes one edge whose length
    ///    is the sum of its segments' great-circle lengths and whose shape is the chain's
    ///    nodes; where two chains join the same two vertices, or one joins a vertex to itself,
    ///    one of its interior nodes becomes a vertex (two for a loop), so that the network has
    ///    no parallel edges or self-loops and every shortest path keeps its length;
    /// 5. coordinates are projected to metres on the local tangent plane around the middle of
    ///    the component's bounding box ([`Projection`]); the report gives the largest error
    ///    against great-circle distances.
    ///
    /// Vertex ids are the OSM node ids; the depot is the vertex `depot_id`, or for `None` the
    /// vertex nearest the centre ([`OsmReport::centre_vertex`]).
    ///
    /// # Errors
    /// [`SimError::Osm`] naming the file for a file that is not OpenStreetMap data or cannot be
    /// decoded (truncated, corrupt), one with no drivable way (inside the crop), or a depot
    /// that is not a vertex of the network (naming the vertex nearest the centre); the
    /// network's own errors (too many vertices).
    pub fn from_osm(
        path: &Path,
        options: &OsmOptions,
        depot_id: Option<i64>,
    ) -> Result<(Self, OsmReport)> {
        options.validate()?;
        let keep = |tags: &WayTags| drivable(tags, &options.highways);
        let extract = read::read(path, &keep)?;
        let Extract {
            format,
            nodes_read,
            ways_read,
            highway_ways,
            ways,
            coords,
        } = extract;
        if ways.is_empty() {
            return Err(osm_err(
                path,
                format!(
                    "no drivable way: none of its {ways_read} ways ({highway_ways} with a `highway` tag) has a class of road.osm_highways ({}) open to cars",
                    options.highways.join(", ")
                ),
            ));
        }
        let inside = |c: (f64, f64)| {
            options
                .bbox
                .is_none_or(|b| c.0 >= b[0] && c.0 <= b[2] && c.1 >= b[1] && c.1 <= b[3])
        };
        let raw = RawGraph::of(&ways, &coords, &inside);
        if raw.segments == 0 {
            return Err(osm_err(path, no_segment_why(options, &coords)));
        }
        let raw_nodes = raw.ids.len();
        let (component, sizes) = components(&raw.neighbours);
        // The largest connected component (the first found among equals).
        let (largest, &largest_size) = sizes
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(&a.0)))
            .ok_or_else(|| osm_err(path, "no segment"))?;
        let kept: Vec<bool> = component.iter().map(|&c| c == largest).collect();
        let centre = {
            let e = extent_of((0..raw_nodes).filter(|&v| kept[v]).map(|v| raw.lonlat[v]))
                .ok_or_else(|| osm_err(path, "no segment"))?;
            ((e[0] + e[2]) / 2.0, (e[1] + e[3]) / 2.0)
        };
        let projection = Projection::around(centre);
        let (is_vertex, chains) = merged_chains(&raw, &kept);
        // Vertices in OSM-id order; edges in the order of their ends.
        let mut vertices: Vec<usize> = (0..raw_nodes).filter(|&v| is_vertex[v]).collect();
        vertices.sort_by_key(|&v| raw.ids[v]);
        let xy: Vec<[f64; 2]> = vertices
            .iter()
            .map(|&v| projection.xy(raw.lonlat[v]))
            .collect();
        let (list, shapes) = edges_of(&chains, &vertices, &|v| projection.xy(raw.lonlat[v]));
        let (max_error, max_segment_error) =
            projection_errors(&projection, centre, &raw, &kept, &vertices);
        let vertex_ids: Vec<i64> = vertices.iter().map(|&v| raw.ids[v]).collect();
        let (depot, centre_vertex) = depot_of(path, &vertex_ids, &xy, depot_id)?;
        let report = OsmReport {
            format: format.name().into(),
            nodes_read,
            ways_read,
            highway_ways,
            drivable_ways: ways.len(),
            oneway_ways: raw.oneway_ways,
            missing_nodes: raw.missing,
            raw_nodes,
            raw_segments: raw.segments,
            components: sizes.len(),
            dropped_nodes: raw_nodes - largest_size,
            vertices: xy.len(),
            edges: list.len(),
            centre_lon_lat: [centre.0, centre.1],
            extent_m: [0.0; 4],
            max_projection_error_m: max_error,
            max_segment_error,
            centre_vertex,
        };
        let network = Self::new_with_shapes(vertex_ids, xy, list, shapes, depot)
            .map_err(|e| osm_err(path, format!("its road network: {e}")))?;
        let report = OsmReport {
            extent_m: network.bounds(),
            ..report
        };
        Ok((network, report))
    }
}

/// Why an extract has no segment: the crop holds none (and where the file's roads are), or its
/// drivable ways have no two consecutive nodes in it.
fn no_segment_why(options: &OsmOptions, coords: &HashMap<i64, (f64, f64)>) -> String {
    match options.bbox {
        Some(b) => format!(
            "no drivable road inside road.osm_bbox = [{}, {}, {}, {}]{}",
            b[0],
            b[1],
            b[2],
            b[3],
            extent_of(coords.values().copied())
                .map(|e| format!(
                    " (the drivable nodes of the file span lon {:.5}–{:.5}, lat {:.5}–{:.5})",
                    e[0], e[2], e[1], e[3]
                ))
                .unwrap_or_default()
        ),
        None => "its drivable ways have no two consecutive nodes in the file".into(),
    }
}

/// The depot's vertex index (`depot_id`, or by default the vertex nearest the centre) and the
/// OSM id of the vertex nearest the centre.
fn depot_of(
    path: &Path,
    vertex_ids: &[i64],
    xy: &[[f64; 2]],
    depot_id: Option<i64>,
) -> Result<(usize, i64)> {
    let centre_vertex = (0..xy.len())
        .min_by(|&i, &j| {
            let n = |k: usize| xy[k][0].hypot(xy[k][1]);
            n(i).total_cmp(&n(j))
        })
        .map_or(0, |i| vertex_ids[i]);
    let wanted = depot_id.unwrap_or(centre_vertex);
    let depot = vertex_ids.iter().position(|&v| v == wanted).ok_or_else(|| {
        osm_err(
            path,
            format!(
                "road.depot_id = {wanted} is not a vertex of its road network ({} vertices: the ends and intersections of its largest drivable component); the vertex nearest the centre is {centre_vertex} (`dol import-osm` writes them all)",
                vertex_ids.len()
            ),
        )
    })?;
    Ok((depot, centre_vertex))
}

/// The graph of the kept ways' nodes (inside the crop) and the deduplicated segments between
/// consecutive ones, before any merging.
struct RawGraph {
    /// OSM ids, by first appearance in the ways (files list ways in id order, so this is
    /// deterministic).
    ids: Vec<i64>,
    /// `(lon, lat)` of each node.
    lonlat: Vec<(f64, f64)>,
    /// Each node's neighbours, in the order their segments were read.
    neighbours: Vec<Vec<usize>>,
    /// Node references of the kept ways that the file lacks or the crop leaves out.
    missing: usize,
    /// Kept ways tagged one-way (driven both ways, as the UGVs' tours are).
    oneway_ways: usize,
    /// Distinct segments.
    segments: usize,
}

impl RawGraph {
    fn of(
        ways: &[read::RawWay],
        coords: &HashMap<i64, (f64, f64)>,
        inside: &dyn Fn((f64, f64)) -> bool,
    ) -> Self {
        let mut index: HashMap<i64, usize> = HashMap::new();
        let mut g = Self {
            ids: Vec::new(),
            lonlat: Vec::new(),
            neighbours: Vec::new(),
            missing: 0,
            oneway_ways: 0,
            segments: 0,
        };
        for way in ways {
            g.oneway_ways += usize::from(way.oneway);
            let mut previous: Option<usize> = None;
            for &r in &way.refs {
                let here = match coords.get(&r) {
                    Some(&c) if inside(c) => Some(*index.entry(r).or_insert_with(|| {
                        g.ids.push(r);
                        g.lonlat.push(c);
                        g.neighbours.push(Vec::new());
                        g.ids.len() - 1
                    })),
                    _ => {
                        g.missing += 1;
                        None
                    }
                };
                if let (Some(a), Some(b)) = (previous, here)
                    && a != b
                    && !g.neighbours[a].contains(&b)
                {
                    g.neighbours[a].push(b);
                    g.neighbours[b].push(a);
                    g.segments += 1;
                }
                previous = here;
            }
        }
        g
    }
}

/// Each node's connected component (`usize::MAX` for a node without segments) and each
/// component's size, components numbered in the order their first node appears.
fn components(neighbours: &[Vec<usize>]) -> (Vec<usize>, Vec<usize>) {
    let mut component = vec![usize::MAX; neighbours.len()];
    let mut sizes = Vec::new();
    for start in 0..neighbours.len() {
        if component[start] != usize::MAX || neighbours[start].is_empty() {
            continue;
        }
        let c = sizes.len();
        let mut stack = vec![start];
        component[start] = c;
        let mut size = 0;
        while let Some(v) = stack.pop() {
            size += 1;
            for &w in &neighbours[v] {
                if component[w] == usize::MAX {
                    component[w] = c;
                    stack.push(w);
                }
            }
        }
        sizes.push(size);
    }
    (component, sizes)
}

/// The vertices of the `kept` nodes (where the graph branches or ends; a component that is one
/// loop gets its first node) and the chains of degree-2 nodes between them, with loops and
/// parallel chains cut at interior nodes made vertices, so that no two edges join the same
/// pair of vertices and none joins a vertex to itself.
fn merged_chains(raw: &RawGraph, kept: &[bool]) -> (Vec<bool>, Vec<Chain>) {
    let n = raw.ids.len();
    let mut is_vertex: Vec<bool> = (0..n)
        .map(|v| kept[v] && raw.neighbours[v].len() != 2)
        .collect();
    if !is_vertex.iter().any(|&b| b)
        && let Some(first) = (0..n).find(|&v| kept[v])
    {
        is_vertex[first] = true;
    }
    let length = |a: usize, b: usize| great_circle_m(raw.lonlat[a], raw.lonlat[b]).max(1e-3);
    let chains = walk_chains(&raw.neighbours, &is_vertex, &length);
    let cut = cuts_of(&chains);
    if cut.is_empty() {
        return (is_vertex, chains);
    }
    let mut next = Vec::with_capacity(chains.len() + cut.len());
    for (i, c) in chains.into_iter().enumerate() {
        match cut.get(&i) {
            Some(at) => {
                for &k in at {
                    is_vertex[c.nodes[k]] = true;
                }
                next.extend(c.split(at));
            }
            None => next.push(c),
        }
    }
    (is_vertex, next)
}

/// Where to cut the chains that would make a loop or a parallel edge: a loop at a third and two
/// thirds of its interior nodes, each parallel chain at its middle (the direct segment, else the
/// shortest chain, stays whole).
fn cuts_of(chains: &[Chain]) -> BTreeMap<usize, Vec<usize>> {
    let mut by_ends: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (i, c) in chains.iter().enumerate() {
        let (a, b) = c.ends();
        by_ends.entry((a.min(b), a.max(b))).or_default().push(i);
    }
    let mut cut: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for ((a, b), list) in &by_ends {
        if a == b {
            for &i in list {
                let k = chains[i].nodes.len() - 2;
                cut.insert(i, vec![1 + k / 3, 1 + (2 * k) / 3]);
            }
            continue;
        }
        let stays = list
            .iter()
            .copied()
            .min_by(|&i, &j| {
                let key = |i: usize| (chains[i].nodes.len() > 2, chains[i].length());
                key(i)
                    .partial_cmp(&key(j))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .unwrap_or(list[0]);
        for &i in list {
            if i != stays {
                cut.insert(i, vec![(chains[i].nodes.len() - 1) / 2]);
            }
        }
    }
    cut
}

/// An edge `(a, b, length in metres)`.
type Edge = (usize, usize, f64);

/// An edge's interior points (metres), from its first end to its second.
type Shape = Vec<[f64; 2]>;

/// The edges `(a, b, length)` with `a < b` indices into `vertices`, sorted by their ends, and
/// each edge's shape (its interior nodes projected by `xy`, from `a` to `b`).
fn edges_of(
    chains: &[Chain],
    vertices: &[usize],
    xy: &dyn Fn(usize) -> [f64; 2],
) -> (Vec<Edge>, Vec<Shape>) {
    let position: HashMap<usize, usize> =
        vertices.iter().enumerate().map(|(i, &v)| (v, i)).collect();
    let mut edges: Vec<(usize, usize, f64, Shape)> = chains
        .iter()
        .map(|c| {
            let (a, b) = c.ends();
            let (pa, pb) = (position[&a], position[&b]);
            let mut shape: Vec<[f64; 2]> = c.nodes[1..c.nodes.len() - 1]
                .iter()
                .map(|&v| xy(v))
                .collect();
            if pa > pb {
                shape.reverse();
            }
            (pa.min(pb), pa.max(pb), c.length(), shape)
        })
        .collect();
    edges.sort_by_key(|e| (e.0, e.1));
    let list = edges.iter().map(|e| (e.0, e.1, e.2)).collect();
    let shapes = edges.into_iter().map(|e| e.3).collect();
    (list, shapes)
}

/// How far the plane is from the sphere over the extract: the largest error of a vertex's
/// distance from the centre (metres, with that distance), and the largest relative error of a
/// kept segment's length (segments over 1 m).
fn projection_errors(
    projection: &Projection,
    centre: (f64, f64),
    raw: &RawGraph,
    kept: &[bool],
    vertices: &[usize],
) -> ([f64; 2], f64) {
    let mut max_error = [0.0f64, 0.0];
    for &v in vertices {
        let p = projection.xy(raw.lonlat[v]);
        let d = great_circle_m(centre, raw.lonlat[v]);
        let e = (p[0].hypot(p[1]) - d).abs();
        if e > max_error[0] {
            max_error = [e, d];
        }
    }
    let mut max_segment_error = 0.0f64;
    for v in (0..raw.ids.len()).filter(|&v| kept[v]) {
        for &w in raw.neighbours[v].iter().filter(|&&w| w > v) {
            let d = great_circle_m(raw.lonlat[v], raw.lonlat[w]);
            if d > 1.0 {
                let (p, q) = (projection.xy(raw.lonlat[v]), projection.xy(raw.lonlat[w]));
                let e = ((p[0] - q[0]).hypot(p[1] - q[1]) - d).abs() / d;
                max_segment_error = max_segment_error.max(e);
            }
        }
    }
    (max_error, max_segment_error)
}

/// `[lon_min, lat_min, lon_max, lat_max]` of some points, if any.
fn extent_of(points: impl Iterator<Item = (f64, f64)>) -> Option<[f64; 4]> {
    points.fold(None, |e, p| {
        let e = e.unwrap_or([p.0, p.1, p.0, p.1]);
        Some([e[0].min(p.0), e[1].min(p.1), e[2].max(p.0), e[3].max(p.1)])
    })
}

/// Every chain of the graph between two vertices: from each vertex (in index order) along each
/// of its segments (in the order they were read) until the next vertex, each segment walked
/// once.
fn walk_chains(
    neighbours: &[Vec<usize>],
    is_vertex: &[bool],
    length: &dyn Fn(usize, usize) -> f64,
) -> Vec<Chain> {
    let mut walked: std::collections::HashSet<(usize, usize)> = std::collections::HashSet::new();
    let mut chains = Vec::new();
    for start in (0..neighbours.len()).filter(|&v| is_vertex[v]) {
        for &first in &neighbours[start] {
            if walked.contains(&(start.min(first), start.max(first))) {
                continue;
            }
            let mut nodes = vec![start];
            let mut lengths = Vec::new();
            let (mut prev, mut here) = (start, first);
            loop {
                walked.insert((prev.min(here), prev.max(here)));
                nodes.push(here);
                lengths.push(length(prev, here));
                if is_vertex[here] {
                    break;
                }
                // A degree-2 node: go on to its other neighbour.
                let next = if neighbours[here][0] == prev {
                    neighbours[here][1]
                } else {
                    neighbours[here][0]
                };
                (prev, here) = (here, next);
            }
            chains.push(Chain { nodes, lengths });
        }
    }
    chains
}
