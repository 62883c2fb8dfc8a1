//! The static world: road network, partition and candidate UGV tours, built once from a config.

use std::f64::consts::TAU;

use rand::seq::index::sample;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::config::WorldConfig;
use crate::energy::Model;
use crate::error::{Result, config_err};
use crate::partition::{Partition, partition};
use crate::road::{RoadNetwork, ShortestPaths, distance};
use crate::tsp;
use crate::uav::{Circle, Context, Wind};
use dol_context::{ContextVector, Entry};

/// Networks up to this size get all-pairs shortest paths (`V²` distances); larger ones get
/// shortest-path trees from the tour stops only.
pub const ALL_PAIRS_MAX_VERTICES: usize = 2000;

/// A candidate UGV tour: a closed walk on the road network from the depot.
#[derive(Debug, Clone, PartialEq)]
pub struct Tour {
    /// The stops in visiting order, starting with the depot.
    pub stops: Vec<usize>,
    /// Every vertex passed, in order, from the depot back to the depot (first = last = depot).
    pub path: Vec<usize>,
    /// The distinct vertices of `path`, sorted.
    pub vertices: Vec<usize>,
    /// Per part, how many of `vertices` lie in it: the count vector for `dol-submod`.
    pub counts: Vec<u32>,
    /// Length of the closed walk (m).
    pub length_m: f64,
    /// Time for one loop at the UGV speed (s).
    pub duration_s: f64,
    /// For each entry of `path` but the last, the time (s) at which a UGV that leaves the depot at
    /// t = 0 first reaches it.
    pub times_s: Vec<f64>,
}

/// The road network, its partition, shortest paths and the candidate tours.
///
/// Built only by [`World::new`] / [`World::with_road`], which check the config against the
/// network; the fields are private so that the tours' count vectors and paths cannot drift from
/// the network and partition they were computed on.
#[derive(Debug, Clone)]
pub struct World {
    config: WorldConfig,
    road: RoadNetwork,
    paths: ShortestPaths,
    partition: Partition,
    tours: Vec<Tour>,
    area_m: [f64; 4],
    /// The UAVs' energy model, built once (its table) for every rollout.
    model: Model,
}

impl World {
    /// Builds the world of `config`: the road network (grid or files), METIS partition, candidate
    /// tours (depot + `k ∈ min..=max` random distinct stops, ordered by an exact TSP up to 12 stops,
    /// 2-opt + Or-opt beyond, expanded to road paths).
    ///
    /// # Errors
    /// Any road-network error, and [`SimError::Config`](crate::SimError::Config) for fields that
    /// do not fit the network: more parts than vertices, more stops than non-depot vertices, an
    /// area that excludes the depot.
    pub fn new(config: &WorldConfig) -> Result<Self> {
        config.validate()?;
        let road = match (
            &config.road.osm,
            &config.road.nodes_csv,
            &config.road.edges_csv,
        ) {
            (Some(osm), _, _) => {
                let options = config.road.osm_options();
                // OSM ids are never 0: the default depot id means the vertex nearest the centre.
                let depot = (config.road.depot_id != 0).then_some(config.road.depot_id);
                RoadNetwork::from_osm(osm, &options, depot)?.0
            }
            (None, Some(nodes), Some(edges)) => {
                RoadNetwork::from_csv(nodes, edges, config.road.depot_id)?
            }
            _ => {
                let mut rng = ChaCha8Rng::seed_from_u64(config.road.seed);
                RoadNetwork::grid(
                    config.road.grid_size,
                    config.road.spacing_m,
                    config.road.removed_nodes,
                    &mut rng,
                )?
            }
        };
        Self::with_road(config, road)
    }

    /// As [`World::new`] with a road network already built.
    ///
    /// # Errors
    /// As [`World::new`].
    pub fn with_road(config: &WorldConfig, road: RoadNetwork) -> Result<Self> {
        config.validate()?;
        let n = road.n_vertices();
        let partition = partition(&road, config.partition.n_parts, config.partition.seed)?;
        let t = &config.tours;
        if t.max_stops > n - 1 {
            return Err(config_err(
                "tours.max_stops",
                format!(
                    "{} stops but the network has only {} vertices besides the depot",
                    t.max_stops,
                    n - 1
                ),
            ));
        }
        let area_m = match config.uav.area_m {
            Some(a) => a,
            None => road.bounds(),
        };
        let depot = road.xy()[road.depot()];
        if depot[0] < area_m[0]
            || depot[0] > area_m[2]
            || depot[1] < area_m[1]
            || depot[1] > area_m[3]
        {
            return Err(config_err(
                "uav.area_m",
                format!(
                    "the area {area_m:?} excludes the depot at ({}, {})",
                    depot[0], depot[1]
                ),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(t.seed);
        let others: Vec<usize> = (0..n).filter(|&v| v != road.depot()).collect();
        let stop_sets: Vec<Vec<usize>> = (0..t.n_candidates)
            .map(|_| {
                let k = rng.random_range(t.min_stops..=t.max_stops);
                let mut stops = vec![road.depot()];
                stops.extend(sample(&mut rng, others.len(), k).iter().map(|i| others[i]));
                stops
            })
            .collect();
        // All pairs on networks of our size; beyond, shortest-path trees from the stops only.
        let paths = if n <= ALL_PAIRS_MAX_VERTICES {
            road.all_pairs()
        } else {
            let sources: Vec<usize> = stop_sets.iter().flatten().copied().collect();
            ShortestPaths::from_sources(&road, &sources)
        };
        let tours = stop_sets
            .iter()
            .map(|stops| build_tour(&paths, &partition, stops, t.ugv_speed_mps))
            .collect();
        Ok(Self {
            config: config.clone(),
            road,
            paths,
            partition,
            tours,
            area_m,
            model: Model::new(
                config.energy.model,
                config.energy.payload_kg,
                config.uav.speed_mps,
            ),
        })
    }

    /// The UAVs' energy model.
    pub(crate) fn model(&self) -> &Model {
        &self.model
    }

    /// The configuration it was built from.
    #[must_use]
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// The road network.
    #[must_use]
    pub fn road(&self) -> &RoadNetwork {
        &self.road
    }

    /// Shortest paths on it (all pairs up to [`ALL_PAIRS_MAX_VERTICES`], from the tour stops
    /// beyond).
    #[must_use]
    pub fn paths(&self) -> &ShortestPaths {
        &self.paths
    }

    /// The partition of its vertices.
    #[must_use]
    pub fn partition(&self) -> &Partition {
        &self.partition
    }

    /// The candidate tours.
    #[must_use]
    pub fn tours(&self) -> &[Tour] {
        &self.tours
    }

    /// The area of UAV circle centres `[x_min, y_min, x_max, y_max]` (m).
    #[must_use]
    pub fn area_m(&self) -> [f64; 4] {
        self.area_m
    }

    /// The count vectors of the tours (one per tour, `n_parts` entries each).
    #[must_use]
    pub fn count_vectors(&self) -> Vec<Vec<u32>> {
        self.tours.iter().map(|t| t.counts.clone()).collect()
    }
}

/// Orders `stops` (the depot first) by TSP on shortest-path distances and expands the tour to road
/// paths.
#[must_use]
pub fn build_tour(
    paths: &ShortestPaths,
    partition: &Partition,
    stops: &[usize],
    speed_mps: f64,
) -> Tour {
    let m = stops.len();
    let mut dist = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            dist[i * m + j] = paths.dist(stops[i], stops[j]);
        }
    }
    let order = tsp::solve(&dist, m);
    let ordered: Vec<usize> = order.order.iter().map(|&i| stops[i]).collect();
    let mut path = vec![ordered[0]];
    for i in 0..m {
        let (a, b) = (ordered[i], ordered[(i + 1) % m]);
        path.extend_from_slice(&paths.path(a, b)[1..]);
    }
    let mut times_s = Vec::with_capacity(path.len());
    let mut t = 0.0;
    for w in path.windows(2) {
        times_s.push(t);
        t += paths.step(w[0], w[1]) / speed_mps;
    }
    let mut vertices = path.clone();
    vertices.sort_unstable();
    vertices.dedup();
    let mut counts = vec![0u32; partition.n_parts];
    for &v in &vertices {
        counts[partition.part[v]] += 1;
    }
    let length_m = path.windows(2).map(|w| paths.step(w[0], w[1])).sum();
    Tour {
        stops: ordered,
        path,
        vertices,
        counts,
        length_m,
        duration_s: length_m / speed_mps,
        times_s,
    }
}

/// Contexts are drawn in a world (its UAV and wind ranges and its area); the rest of
/// [`Context`] is in `uav.rs`.
impl Context {
    /// Draws a context: centres uniform in the world's area (or, with `uav.mission_radius_m`,
    /// uniform in the disc of that radius around a mission centre drawn uniformly in the area,
    /// clipped to the area), radii uniform in the configured range, wind shape and scale uniform in
    /// their ranges, direction uniform on [0, 2π).
    pub fn sample<R: Rng + ?Sized>(world: &World, rng: &mut R) -> Self {
        let (u, w) = (&world.config().uav, &world.config().wind);
        let a = world.area_m();
        let mission = u
            .mission_radius_m
            .map(|r| ([uniform(rng, a[0], a[2]), uniform(rng, a[1], a[3])], r));
        let circles = (0..u.n_uavs)
            .map(|_| Circle {
                centre_m: match mission {
                    None => [uniform(rng, a[0], a[2]), uniform(rng, a[1], a[3])],
                    Some((centre, r)) => uniform_in_disc_and_box(rng, centre, r, a),
                },
                radius_m: uniform(rng, u.radius_min_m, u.radius_max_m),
            })
            .collect();
        let wind = Wind {
            shape: uniform(rng, w.shape_min, w.shape_max),
            scale_mps: uniform(rng, w.scale_min_mps, w.scale_max_mps),
            direction_rad: rng.random_range(0.0..TAU),
        };
        Self {
            circles,
            wind,
            mission_centre_m: mission.map(|m| m.0),
        }
    }
}

impl World {
    /// Whether `z` is a context vector this world can draw ([`Context::sample`]): `n_uavs`
    /// circles with centres in the area and radii in `uav.radius_*_m`, then the wind's shape
    /// and scale in their ranges and its direction in `[0, 2π)`. A context of another world
    /// (another number of UAVs, another area) or a vector edited by hand is refused naming the
    /// entry, its value and the range.
    ///
    /// # Errors
    /// The first entry out of its range, as `(entry index, message)`.
    pub fn check_features(
        &self,
        z: &[f64],
        n_uavs: usize,
    ) -> std::result::Result<(), (usize, String)> {
        let (u, w) = (&self.config.uav, &self.config.wind);
        let v = ContextVector::with_uavs(z, n_uavs).map_err(|e| (0, e.to_string()))?;
        let a = self.area_m;
        let n = dol_text::number;
        // A little slack for the last bit of a value that went through a file.
        let slack = |x: f64| 1e-9 * x.abs().max(1.0);
        let range = |entry: Entry, what: &str, (lo, hi): (f64, f64), open_hi: bool| {
            // Every entry named below exists (`v` has `n_uavs` UAVs); a missing one is refused.
            let (i, x) = (
                v.index(entry).unwrap_or(0),
                v.get(entry).unwrap_or(f64::NAN),
            );
            let inside = x.is_finite()
                && x >= lo - slack(lo)
                && if open_hi { x < hi } else { x <= hi + slack(hi) };
            if inside {
                Ok(())
            } else {
                Err((
                    i,
                    format!(
                        "{what} = {} is out of range [{}, {}{} (what this world draws)",
                        n(x),
                        n(lo),
                        n(hi),
                        if open_hi { ")" } else { "]" }
                    ),
                ))
            }
        };
        for k in 0..n_uavs {
            range(
                Entry::CentreX(k),
                &format!("UAV {k}'s centre x_m"),
                (a[0], a[2]),
                false,
            )?;
            range(
                Entry::CentreY(k),
                &format!("UAV {k}'s centre y_m"),
                (a[1], a[3]),
                false,
            )?;
            let radius = (u.radius_min_m, u.radius_max_m);
            range(
                Entry::Radius(k),
                &format!("UAV {k}'s radius_m"),
                radius,
                false,
            )?;
        }
        let shape = (w.shape_min, w.shape_max);
        range(Entry::WindShape, "the wind's shape", shape, false)?;
        let scale = (w.scale_min_mps, w.scale_max_mps);
        range(Entry::WindScale, "the wind's scale_mps", scale, false)?;
        range(
            Entry::WindDirection,
            "the wind's direction_rad",
            (0.0, TAU),
            true,
        )
    }
}

/// A point uniform in the intersection of the disc (`centre`, `r`) and the box `a` (which holds
/// `centre`), by rejection from the box's part of the disc's bounding square: each quadrant of
/// that part lies at least π/4 inside the disc, so a draw is accepted with probability ≥ π/4.
/// After 256 rejections (probability below 10⁻¹⁷⁰) the centre itself is returned.
fn uniform_in_disc_and_box<R: Rng + ?Sized>(
    rng: &mut R,
    centre: [f64; 2],
    r: f64,
    a: [f64; 4],
) -> [f64; 2] {
    let (x0, x1) = ((centre[0] - r).max(a[0]), (centre[0] + r).min(a[2]));
    let (y0, y1) = ((centre[1] - r).max(a[1]), (centre[1] + r).min(a[3]));
    for _ in 0..256 {
        let p = [uniform(rng, x0, x1), uniform(rng, y0, y1)];
        if distance(p, centre) <= r {
            return p;
        }
    }
    centre
}

/// `U[lo, hi)`, or `lo` for an empty range.
fn uniform<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}
