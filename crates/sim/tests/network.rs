//! Road networks, their files and partitions.
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use std::path::PathBuf;

use dol_sim::partition::partition;
use dol_sim::{RoadNetwork, SimError, World, WorldConfig};
use rand::SeedableRng;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn load(nodes: &str, edges: &str, depot: i64) -> Result<RoadNetwork, SimError> {
    RoadNetwork::from_csv(&fixture(nodes), &fixture(edges), depot)
}

/// The default world's road: the 11 × 11 grid at 2 km with 70 nodes removed.
fn default_grid(seed: u64) -> RoadNetwork {
    RoadNetwork::grid(
        11,
        2000.0,
        70,
        &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed),
    )
    .unwrap()
}

#[test]
fn a_valid_network_loads_with_default_lengths() {
    let road = load("nodes_ok.csv", "edges_ok.csv", 0).unwrap();
    assert_eq!(road.n_vertices(), 4);
    assert_eq!(road.edges().len(), 4);
    assert!(road.edges().iter().all(|e| (e.2 - 1000.0).abs() < 1e-9));
    let sp = road.all_pairs();
    assert!((sp.dist(0, 2) - 2000.0).abs() < 1e-9);
    assert_eq!(sp.path(0, 2).len(), 3);
}

#[test]
fn each_malformed_file_has_its_own_error() {
    assert!(matches!(
        load("nodes_missing_column.csv", "edges_ok.csv", 0),
        Err(SimError::MissingColumn { column: "y_m", .. })
    ));
    assert!(matches!(
        load("nodes_ok.csv", "edges_unknown_node.csv", 0),
        Err(SimError::UnknownNode {
            node: 7,
            line: 3,
            ..
        })
    ));
    assert!(matches!(
        load("nodes_nan.csv", "edges_ok.csv", 0),
        Err(SimError::NotFinite {
            field: "x_m",
            line: 3,
            ..
        })
    ));
    assert!(matches!(
        load("nodes_ok.csv", "edges_disconnected.csv", 0),
        Err(SimError::Disconnected { components: 2, .. })
    ));
    assert!(matches!(
        load("nodes_ok.csv", "edges_ok.csv", 42),
        Err(SimError::MissingDepot { depot: 42 })
    ));
    assert!(matches!(
        load("nodes_ok.csv", "edges_duplicate.csv", 0),
        Err(SimError::DuplicateEdge { line: 4, .. })
    ));
    assert!(matches!(
        load("nodes_ok.csv", "edges_self_loop.csv", 0),
        Err(SimError::SelfLoop { node: 1, .. })
    ));
    assert!(matches!(
        load("nodes_duplicate.csv", "edges_ok.csv", 0),
        Err(SimError::DuplicateNode { node: 0, .. })
    ));
    assert!(matches!(
        load("nodes_ok.csv", "edges_negative_length.csv", 0),
        Err(SimError::BadLength { .. })
    ));
    assert!(matches!(
        load("no_such_file.csv", "edges_ok.csv", 0),
        Err(SimError::Io { .. })
    ));
    let msg = load("nodes_ok.csv", "edges_unknown_node.csv", 0)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("edges_unknown_node.csv") && msg.contains("line 3") && msg.contains('7'),
        "{msg}"
    );
}

#[test]
fn the_default_grid_has_51_connected_nodes_and_the_depot_at_the_origin() {
    for seed in 0..5 {
        let road = default_grid(seed);
        assert_eq!(road.n_vertices(), 51);
        assert_eq!(road.xy()[road.depot()], [0.0, 0.0]);
        assert!(road.edges().iter().all(|e| (e.2 - 2000.0).abs() < 1e-9));
        // Connected: every vertex reachable from the depot.
        let (d, _) = road.dijkstra(road.depot());
        assert!(d.iter().all(|x| x.is_finite()));
    }
    assert!(RoadNetwork::grid(3, 1.0, 8, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0)).is_err());
}

#[test]
fn partitions_cover_every_vertex_once_and_are_balanced_and_contiguous() {
    for seed in 0..5 {
        let road = default_grid(seed);
        let p = partition(&road, 9, 0).unwrap();
        assert_eq!(p.part.len(), road.n_vertices());
        assert!(p.part.iter().all(|&x| x < 9));
        assert_eq!(p.sizes.iter().sum::<usize>(), road.n_vertices());
        assert!(p.sizes.iter().all(|&s| s > 0), "{:?}", p.sizes);
        // 51 vertices in 9 parts: mean 5.67. With contiguity required, METIS's balance target
        // (3 %) is out of reach on these sparse grids; the best of our 16 seeded runs keeps
        // every part within 1.5 × the mean. (This test once asked for a spread of at most 3,
        // which held only when other tests' METIS calls ran at the same time and disturbed
        // METIS's process-wide random state: alone, seed 0 gives sizes 4 to 8.)
        assert!(p.imbalance <= 1.5, "seed {seed}: imbalance {}", p.imbalance);
        let (lo, hi) = (p.sizes.iter().min().unwrap(), p.sizes.iter().max().unwrap());
        assert!(hi - lo <= 4, "seed {seed}: sizes {:?}", p.sizes);
        assert!(
            p.contiguous,
            "seed {seed}: parts not contiguous: {:?}",
            p.part
        );
    }
    let road = default_grid(0);
    assert!(matches!(
        partition(&road, 52, 0),
        Err(SimError::Config { .. })
    ));
}

/// A fingerprint of a partition: FNV-1a over the part of every vertex.
fn fingerprint(part: &[usize]) -> u64 {
    part.iter().fold(0xcbf2_9ce4_8422_2325, |h, &p| {
        (h ^ p as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

#[test]
fn the_default_worlds_partition_is_pinned_and_the_same_whatever_runs_beside_it() {
    // What the default world's partition is: pinned, so that a change of METIS, of its
    // options or of the road generator shows here, wherever and however the tests run.
    let world = World::new(&WorldConfig::default()).unwrap();
    let p = world.partition();
    assert_eq!(p.sizes, [5, 7, 5, 6, 4, 8, 5, 4, 7]);
    assert_eq!(p.edge_cut, 8);
    let pinned = fingerprint(&p.part);
    assert_eq!(pinned, 0x03ba_522c_3b5c_5cf4, "fingerprint {pinned:#x}");
    // The same from eight threads at once, each partitioning every seed's grid: METIS's random
    // state is process-wide, and concurrent calls once drew from each other's stream.
    let serial: Vec<Vec<usize>> = (0..5)
        .map(|seed| partition(&default_grid(seed), 9, 0).unwrap().part)
        .collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..8)
            .map(|t| {
                scope.spawn(move || {
                    (0..5)
                        .map(|k| {
                            let seed = (k + t) % 5;
                            (
                                seed,
                                partition(&default_grid(seed as u64), 9, 0).unwrap().part,
                            )
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            for (seed, part) in h.join().unwrap() {
                assert_eq!(part, serial[seed], "seed {seed} differs under concurrency");
            }
        }
    });
}

/// Asserts that consecutive vertices of `path` are joined by road edges.
fn assert_follows_roads(world: &World, path: &[usize]) {
    for w in path.windows(2) {
        let road = world.road();
        assert!(
            road.neighbours(w[0]).iter().any(|&(v, _)| v == w[1]),
            "{} – {} is not a road edge",
            w[0],
            w[1]
        );
    }
}

#[test]
fn tours_start_and_end_at_the_depot_and_follow_road_edges() {
    let world = World::new(&WorldConfig::default()).unwrap();
    assert_eq!(world.tours().len(), 30);
    let depot = world.road().depot();
    for tour in world.tours() {
        assert_eq!(tour.path[0], depot);
        assert_eq!(*tour.path.last().unwrap(), depot);
        assert_eq!(tour.stops[0], depot);
        assert!((4..=7).contains(&tour.stops.len()));
        assert_follows_roads(&world, &tour.path);
        for s in &tour.stops {
            assert!(tour.vertices.binary_search(s).is_ok());
        }
        assert_eq!(
            tour.counts.iter().sum::<u32>() as usize,
            tour.vertices.len()
        );
        let len: f64 = tour
            .path
            .windows(2)
            .map(|w| world.paths().dist(w[0], w[1]))
            .sum();
        assert!((len - tour.length_m).abs() < 1e-6);
        assert!((tour.duration_s - tour.length_m / 4.5).abs() < 1e-6);
    }
}

#[test]
fn config_fields_are_validated_with_their_names() {
    type Change = Box<dyn Fn(&mut WorldConfig)>;
    let cases: Vec<(&str, Change)> = vec![
        ("uav.radius_min_m", Box::new(|c| c.uav.radius_min_m = 0.0)),
        ("uav.radius_max_m", Box::new(|c| c.uav.radius_max_m = -5.0)),
        ("wind.shape_min", Box::new(|c| c.wind.shape_min = 0.0)),
        ("recharge.n_ugvs", Box::new(|c| c.recharge.n_ugvs = 31)),
        ("partition.n_parts", Box::new(|c| c.partition.n_parts = 100)),
        (
            "uav.area_m",
            Box::new(|c| c.uav.area_m = Some([1000.0, 1000.0, 5000.0, 5000.0])),
        ),
        ("uav.soc_trigger", Box::new(|c| c.uav.soc_trigger = 1.5)),
        ("tours.min_stops", Box::new(|c| c.tours.min_stops = 9)),
        (
            "tours.max_stops",
            Box::new(|c| {
                c.tours.min_stops = 60;
                c.tours.max_stops = 60
            }),
        ),
    ];
    for (field, change) in cases {
        let mut config = WorldConfig::default();
        change(&mut config);
        match World::new(&config) {
            Err(SimError::Config { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected a config error, got {other:?}"),
        }
    }
    let err =
        WorldConfig::from_toml("[uav]\nn_uav = 3\n", std::path::Path::new("x.toml")).unwrap_err();
    assert!(
        matches!(err, SimError::ConfigParse { .. }),
        "unknown field accepted: {err}"
    );
    let ok = WorldConfig::from_toml("[uav]\nn_uavs = 3\n", std::path::Path::new("x.toml")).unwrap();
    assert_eq!(ok.uav.n_uavs, 3);
}

#[test]
fn the_bundled_default_config_is_the_default() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/default.toml");
    let parsed = WorldConfig::from_file(&path).unwrap();
    assert_eq!(parsed, WorldConfig::default());
}

#[test]
fn large_networks_use_the_spatial_index_and_source_trees_correctly() {
    use rand::RngExt;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    // 60 × 60 grid with jittered coordinates (4 % of the nodes removed).
    let road = RoadNetwork::grid(60, 100.0, 150, &mut rng).unwrap();
    let jittered: Vec<[f64; 2]> = road
        .xy()
        .iter()
        .map(|p| {
            [
                p[0] + rng.random_range(-30.0..30.0),
                p[1] + rng.random_range(-30.0..30.0),
            ]
        })
        .collect();
    let edges = road.edges().to_vec();
    let road = RoadNetwork::new(road.ids().to_vec(), jittered, edges, road.depot()).unwrap();
    for _ in 0..2000 {
        let p = [
            rng.random_range(-500.0..6500.0),
            rng.random_range(-500.0..6500.0),
        ];
        assert_eq!(road.nearest(p), road.nearest_linear(p), "at {p:?}");
    }
    // Exact ties go to the lowest index, as in the scan.
    let q = road.xy()[17];
    assert_eq!(road.nearest(q).0, road.nearest_linear(q).0);

    let mut config = WorldConfig::default();
    config.partition.n_parts = 12;
    let world = World::with_road(&config, road).unwrap();
    assert!(world.road().n_vertices() > dol_sim::world::ALL_PAIRS_MAX_VERTICES);
    for tour in world.tours() {
        assert_follows_roads(&world, &tour.path);
    }
    // Distances and paths between non-sources fall back to a Dijkstra on the spot.
    let (a, b) = (5, 3000);
    let (d, _) = world.road().dijkstra(a);
    assert!((world.paths().dist(a, b) - d[b]).abs() < 1e-9);
    let path = world.paths().path(a, b);
    assert_eq!((path[0], *path.last().unwrap()), (a, b));
    let len: f64 = path
        .windows(2)
        .map(|w| {
            world
                .road()
                .neighbours(w[0])
                .iter()
                .find(|e| e.0 == w[1])
                .unwrap()
                .1
        })
        .sum();
    assert!((len - d[b]).abs() < 1e-6);
}
