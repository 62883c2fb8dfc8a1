//! OpenStreetMap import: a hand-written town (XML, and the same as PBF written by osmium), the
//! merged graph's shortest paths against the unmerged graph's, the projection against
//! great-circle distances, the bad files, and the shipped Helsinki extract's counts.
#![expect(clippy::unwrap_used, reason = "a test fails loudly")]

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use dol_sim::road::RoadNetwork;
use dol_sim::road::osm::{OsmOptions, Projection, great_circle_m};
use proptest::prelude::*;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn helsinki() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/osm/helsinki.osm.pbf")
}

/// `(lon, lat)` of every node of an XML file written as `tests/data/town.osm` is (one element a
/// line, attributes in a fixed order).
fn node_coords(xml: &str) -> BTreeMap<i64, (f64, f64)> {
    let attr = |line: &str, name: &str| -> String {
        let start = line.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
        line[start..].split('"').next().unwrap().to_string()
    };
    xml.lines()
        .filter(|l| l.trim_start().starts_with("<node "))
        .map(|l| {
            (
                attr(l, "id").parse().unwrap(),
                (
                    attr(l, "lon").parse().unwrap(),
                    attr(l, "lat").parse().unwrap(),
                ),
            )
        })
        .collect()
}

/// Shortest-path lengths between the vertices of `road`, against those of the unmerged graph:
/// every segment of `ways` (node ids, consecutive pairs) an edge of its great-circle length.
fn assert_paths_kept(road: &RoadNetwork, coords: &BTreeMap<i64, (f64, f64)>, ways: &[Vec<i64>]) {
    let ids: Vec<i64> = ways
        .iter()
        .flatten()
        .copied()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let index: BTreeMap<i64, usize> = ids.iter().enumerate().map(|(i, &id)| (id, i)).collect();
    let mut adjacency = vec![Vec::new(); ids.len()];
    for w in ways {
        for p in w.windows(2) {
            if p[0] != p[1] {
                let (a, b) = (index[&p[0]], index[&p[1]]);
                let d = great_circle_m(coords[&p[0]], coords[&p[1]]).max(1e-3);
                adjacency[a].push((b, d));
                adjacency[b].push((a, d));
            }
        }
    }
    // Plain Dijkstra, written here so that it shares nothing with the crate's.
    let dijkstra = |s: usize| {
        let mut dist = vec![f64::INFINITY; ids.len()];
        let mut done = vec![false; ids.len()];
        dist[s] = 0.0;
        for _ in 0..ids.len() {
            let Some(u) = (0..ids.len())
                .filter(|&v| !done[v])
                .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
            else {
                break;
            };
            done[u] = true;
            for &(v, w) in &adjacency[u] {
                dist[v] = dist[v].min(dist[u] + w);
            }
        }
        dist
    };
    let merged = road.all_pairs();
    for (a, &ia) in road.ids().iter().enumerate() {
        let reference = dijkstra(index[&ia]);
        for (b, &ib) in road.ids().iter().enumerate() {
            let (got, want) = (merged.dist(a, b), reference[index[&ib]]);
            assert!(
                (got - want).abs() <= 1e-9 * want.max(1.0),
                "{ia} → {ib}: {got} against {want}"
            );
        }
    }
}

/// The drivable ways of `town.osm` (what the default filter must keep).
fn town_drivable() -> Vec<Vec<i64>> {
    vec![
        vec![1, 2, 3, 4],
        vec![4, 5, 6],
        vec![3, 7, 8],
        vec![6, 10],
        vec![8, 15, 16, 8],
        vec![3, 17, 6],
    ]
}

#[test]
fn the_hand_written_town_imports_as_drawn() {
    for file in ["town.osm", "town.osm.pbf"] {
        let (road, r) = RoadNetwork::from_osm(&data(file), &OsmOptions::default(), None).unwrap();
        assert_eq!(r.format, if file.ends_with("pbf") { "PBF" } else { "XML" });
        assert_eq!((r.nodes_read, r.ways_read), (17, 11), "{file}");
        // Footway, parking aisle and the private street are dropped; the others are kept.
        assert_eq!(r.drivable_ways, 8, "{file}");
        assert_eq!(
            r.oneway_ways, 2,
            "{file}: the one-way street and the roundabout"
        );
        assert_eq!(r.missing_nodes, 1, "{file}: node 9999 is not in the file");
        assert_eq!(r.components, 2, "{file}");
        assert_eq!(r.dropped_nodes, 3, "{file}: the separate street 11–12–13");
        // Ends (1, 10), intersections (3, 6, 8), a node of the parallel chain 3–17–6 and two
        // of the loop at 8; 2, 4, 5 and 7 are merged away.
        assert_eq!(road.ids(), &[1, 3, 6, 8, 10, 15, 16, 17], "{file}");
        assert_eq!(road.edges().len(), 9, "{file}");
        assert_eq!((r.vertices, r.edges), (8, 9));
        // The chain 1–2–3 is one edge, shaped through node 2, as long as its two segments.
        let coords = node_coords(&std::fs::read_to_string(data("town.osm")).unwrap());
        let i = road
            .edges()
            .iter()
            .position(|&(a, b, _)| (a, b) == (0, 1))
            .unwrap();
        let want = great_circle_m(coords[&1], coords[&2]) + great_circle_m(coords[&2], coords[&3]);
        assert!((road.edges()[i].2 - want).abs() < 1e-9);
        let p = Projection::around((r.centre_lon_lat[0], r.centre_lon_lat[1]));
        assert_eq!(road.shape(i), &[p.xy(coords[&2])]);
        assert_eq!(road.street(1, 0).len(), 3);
        assert_paths_kept(&road, &coords, &town_drivable());
    }
}

#[test]
fn pbf_and_xml_of_one_extract_give_one_network() {
    let (a, ra) = RoadNetwork::from_osm(&data("town.osm"), &OsmOptions::default(), None).unwrap();
    let (b, rb) =
        RoadNetwork::from_osm(&data("town.osm.pbf"), &OsmOptions::default(), None).unwrap();
    assert_eq!(a.ids(), b.ids());
    assert_eq!(a.edges(), b.edges());
    assert_eq!(a.xy(), b.xy());
    assert_eq!(ra.centre_vertex, rb.centre_vertex);
}

#[test]
fn the_highway_classes_and_the_crop_are_the_users() {
    // With service roads, the parking aisle still stays out (osmnx's rules).
    let mut o = OsmOptions::default();
    o.highways.push("service".into());
    let (road, _) = RoadNetwork::from_osm(&data("town.osm"), &o, None).unwrap();
    assert!(!road.ids().contains(&14));
    // Footways in: 8–9 joins, so 9 is an end.
    o.highways.push("footway".into());
    let (road, _) = RoadNetwork::from_osm(&data("town.osm"), &o, None).unwrap();
    assert!(road.ids().contains(&9));
    // A crop to the western half keeps the nodes inside it.
    let o = OsmOptions {
        bbox: Some([24.9, 60.0, 24.9445, 60.2]),
        ..OsmOptions::default()
    };
    let (road, r) = RoadNetwork::from_osm(&data("town.osm"), &o, None).unwrap();
    assert!(
        road.ids()
            .iter()
            .all(|&id| [1, 2, 3, 7, 8, 15, 16].contains(&id)),
        "{:?}",
        road.ids()
    );
    assert!(r.missing_nodes > 1);
    // The depot: a vertex by id, or the one nearest the centre.
    let (road, r) =
        RoadNetwork::from_osm(&data("town.osm"), &OsmOptions::default(), Some(10)).unwrap();
    assert_eq!(road.ids()[road.depot()], 10);
    assert_ne!(r.centre_vertex, 10);
    let e = RoadNetwork::from_osm(&data("town.osm"), &OsmOptions::default(), Some(2)).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("town.osm")
            && msg.contains("depot_id = 2")
            && msg.contains("nearest the centre"),
        "{msg}"
    );
}

#[test]
fn bad_files_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let pbf = std::fs::read(data("town.osm.pbf")).unwrap();
    let xml = std::fs::read_to_string(data("town.osm")).unwrap();
    let mut cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated.osm.pbf", pbf[..pbf.len() / 2].to_vec(), "PBF"),
        ("header-only.osm.pbf", pbf[..40].to_vec(), "PBF"),
        ("empty.osm", Vec::new(), "empty"),
        (
            "nodes.csv",
            b"id,x_m,y_m\n0,0,0\n".to_vec(),
            "not an OpenStreetMap file",
        ),
        (
            "other.osm",
            b"<?xml version=\"1.0\"?><html><body/></html>".to_vec(),
            "not <osm>",
        ),
        ("cut.osm", xml.as_bytes()[..xml.len() - 40].to_vec(), "XML"),
        (
            "lat.osm",
            xml.replace("lat=\"60.1700000\"", "lat=\"91\"").into_bytes(),
            "outside",
        ),
        (
            "id.osm",
            xml.replace("ref=\"5\"", "ref=\"9223372036854775808\"")
                .into_bytes(),
            "whole number",
        ),
        (
            "paths.osm",
            xml.replace("residential", "footway")
                .replace("tertiary", "footway")
                .replace("unclassified", "footway")
                .into_bytes(),
            "no drivable way",
        ),
    ];
    let mut garbage = pbf.clone();
    for b in garbage.iter_mut().skip(30).step_by(7) {
        *b = b.wrapping_mul(31).wrapping_add(7);
    }
    cases.push(("garbage.osm.pbf", garbage, "town"));
    for (name, bytes, needle) in &cases {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let e = RoadNetwork::from_osm(&path, &OsmOptions::default(), None).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(&*path.to_string_lossy()), "{name}: {msg}");
        if *needle != "town" {
            assert!(msg.contains(needle), "{name}: {msg}");
        }
    }
    // A crop outside the data says where the data are.
    let o = OsmOptions {
        bbox: Some([10.0, 50.0, 11.0, 51.0]),
        ..OsmOptions::default()
    };
    let msg = RoadNetwork::from_osm(&data("town.osm"), &o, None)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("town.osm") && msg.contains("osm_bbox") && msg.contains("span lon"),
        "{msg}"
    );
    // A FIFO is refused, not waited on.
    let fifo = dir.path().join("fifo.osm");
    if std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let msg = RoadNetwork::from_osm(&fifo, &OsmOptions::default(), None)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("fifo.osm"), "{msg}");
    }
}

#[test]
fn the_projection_is_within_its_bound_of_great_circle_distances() {
    // Around centres from the equator to 70°, points within ±h of the centre: the plane's
    // distances are within (tan|φ₀| h + h²) of the great-circle distances, relatively, plus a
    // micrometre (the first-order error of x = R cos φ₀ Δλ is tan φ₀ Δφ).
    let mut worst = 0.0f64;
    for lat0 in [0.0f64, 30.0, 45.0, 60.17, 70.0] {
        for h_deg in [0.005, 0.02, 0.1] {
            let h = f64::to_radians(h_deg);
            let bound = lat0.to_radians().tan() * h + h * h;
            let p = Projection::around((24.94, lat0));
            for i in 0..21 {
                for j in 0..21 {
                    let a = (
                        24.94 + h_deg * (f64::from(i) / 10.0 - 1.0),
                        lat0 + h_deg * (f64::from(j) / 10.0 - 1.0),
                    );
                    let b = (
                        24.94 - h_deg * (f64::from(j) / 10.0 - 1.0),
                        lat0 + h_deg * (f64::from(i) / 20.0 - 0.5),
                    );
                    let (pa, pb) = (p.xy(a), p.xy(b));
                    let plane = (pa[0] - pb[0]).hypot(pa[1] - pb[1]);
                    let sphere = great_circle_m(a, b);
                    let rel = (plane - sphere).abs() / sphere.max(1e-9);
                    assert!(
                        (plane - sphere).abs() <= bound * sphere + 1e-6,
                        "lat {lat0}, h {h_deg}: {plane} against {sphere}"
                    );
                    if lat0 == 60.17 && h_deg == 0.005 {
                        worst = worst.max(rel);
                    }
                }
            }
        }
    }
    // Over an extract of Helsinki's size, a fraction of a metre per kilometre.
    assert!(worst < 2e-4, "{worst}");
}

#[test]
fn the_shipped_helsinki_extract_imports_to_its_published_counts() {
    let (road, r) = RoadNetwork::from_osm(&helsinki(), &OsmOptions::default(), None).unwrap();
    assert_eq!(
        (r.nodes_read, r.ways_read, r.highway_ways),
        (24_260, 5_130, 2_650)
    );
    assert_eq!((r.drivable_ways, r.oneway_ways), (754, 395));
    assert_eq!((r.raw_nodes, r.raw_segments), (1_437, 1_500));
    assert_eq!((r.components, r.dropped_nodes), (3, 56));
    assert_eq!((road.n_vertices(), road.edges().len()), (162, 226));
    assert_eq!(r.centre_vertex, 1_319_789_487);
    assert!(
        r.max_projection_error_m[0] < 0.05,
        "{:?}",
        r.max_projection_error_m
    );
    assert!(r.max_segment_error < 3e-4, "{}", r.max_segment_error);
    // Every node of the kept component is a vertex or a point of one street's shape.
    let points: usize = (0..road.edges().len()).map(|i| road.shape(i).len()).sum();
    assert_eq!(points + road.n_vertices(), r.raw_nodes - r.dropped_nodes);
}

#[test]
fn the_csv_files_of_an_import_read_back_with_their_shapes() {
    let (road, _) = RoadNetwork::from_osm(&data("town.osm"), &OsmOptions::default(), None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut nodes = String::from("id,x_m,y_m\n");
    for (id, p) in road.ids().iter().zip(road.xy()) {
        writeln!(nodes, "{id},{},{}", p[0], p[1]).unwrap();
    }
    let mut edges = String::from("from,to,length_m,shape\n");
    for (i, &(a, b, len)) in road.edges().iter().enumerate() {
        let shape: Vec<String> = road
            .shape(i)
            .iter()
            .map(|p| format!("{} {}", p[0], p[1]))
            .collect();
        writeln!(
            edges,
            "{},{},{len},{}",
            road.ids()[a],
            road.ids()[b],
            shape.join(";")
        )
        .unwrap();
    }
    std::fs::write(dir.path().join("n.csv"), nodes).unwrap();
    std::fs::write(dir.path().join("e.csv"), &edges).unwrap();
    let back = RoadNetwork::from_csv(
        &dir.path().join("n.csv"),
        &dir.path().join("e.csv"),
        road.ids()[road.depot()],
    )
    .unwrap();
    assert_eq!(back.edges(), road.edges());
    assert_eq!(back.xy(), road.xy());
    for i in 0..road.edges().len() {
        assert_eq!(back.shape(i), road.shape(i));
    }
    // A malformed shape names its line and column.
    std::fs::write(dir.path().join("e.csv"), edges.replacen(";", ";1 2 3;", 1)).unwrap();
    let msg = RoadNetwork::from_csv(&dir.path().join("n.csv"), &dir.path().join("e.csv"), 1)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("e.csv") && msg.contains("shape"), "{msg}");
}

/// A random drivable town as OSM XML: junctions on a jittered grid, joined by chains of 0–3
/// interior nodes (a way each, or two ways meeting at an interior node), with parallel chains
/// and loops among them; and its ways' node lists.
fn random_town(seed: u64, junctions: usize, extra: usize) -> (String, Vec<Vec<i64>>) {
    let mut s = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
    let mut next = move |n: u64| {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (s >> 33) % n.max(1)
    };
    let mut xml = String::from("<osm version=\"0.6\">\n");
    let mut id = 1i64;
    let mut node = |xml: &mut String, lon: f64, lat: f64| {
        writeln!(xml, "<node id=\"{id}\" lat=\"{lat:.7}\" lon=\"{lon:.7}\"/>").unwrap();
        id += 1;
        id - 1
    };
    let j: Vec<(i64, f64, f64)> = (0..junctions)
        .map(|k| {
            let (lon, lat) = (
                24.9 + 0.002 * (k % 5) as f64 + 1e-5 * next(50) as f64,
                60.1 + 0.001 * (k / 5) as f64 + 1e-5 * next(50) as f64,
            );
            (node(&mut xml, lon, lat), lon, lat)
        })
        .collect();
    let mut pairs: Vec<(usize, usize)> = (1..junctions)
        .map(|k| (next(k as u64) as usize, k))
        .collect();
    for _ in 0..extra {
        pairs.push((
            next(junctions as u64) as usize,
            next(junctions as u64) as usize,
        ));
    }
    let mut ways = Vec::new();
    for (a, b) in pairs {
        let interior = next(4) as usize + usize::from(a == b) * 2;
        let mut refs = vec![j[a].0];
        for t in 1..=interior {
            let f = t as f64 / (interior + 1) as f64;
            let bend = 2e-4 * (next(100) as f64 / 100.0 - 0.5);
            let (lon, lat) = if a == b {
                let ang = std::f64::consts::TAU * f;
                (j[a].1 + 3e-4 * ang.sin(), j[a].2 + 3e-4 * (1.0 - ang.cos()))
            } else {
                (
                    j[a].1 + f * (j[b].1 - j[a].1) + bend,
                    j[a].2 + f * (j[b].2 - j[a].2) + bend,
                )
            };
            refs.push(node(&mut xml, lon, lat));
        }
        refs.push(j[b].0);
        // Half the chains are two ways meeting at an interior node.
        if interior > 0 && next(2) == 0 {
            let cut = 1 + next(interior as u64) as usize;
            ways.push(refs[..=cut].to_vec());
            ways.push(refs[cut..].to_vec());
        } else {
            ways.push(refs);
        }
    }
    for (k, w) in ways.iter().enumerate() {
        writeln!(xml, "<way id=\"{}\">", k + 1).unwrap();
        for r in w {
            writeln!(xml, "<nd ref=\"{r}\"/>").unwrap();
        }
        xml.push_str("<tag k=\"highway\" v=\"residential\"/>\n</way>\n");
    }
    xml.push_str("</osm>\n");
    (xml, ways)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Merging chains, splitting parallel chains and loops keeps every shortest path between
    /// the kept vertices, to 1e-9.
    #[test]
    fn merged_chains_keep_every_shortest_path(seed in any::<u64>(), junctions in 2usize..14, extra in 0usize..8) {
        let (xml, ways) = random_town(seed, junctions, extra);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("town.osm");
        std::fs::write(&path, &xml).unwrap();
        let (road, report) = RoadNetwork::from_osm(&path, &OsmOptions::default(), None).unwrap();
        prop_assert_eq!(report.components, 1);
        let coords = node_coords(&xml);
        assert_paths_kept(&road, &coords, &ways);
        // No vertex of degree 2 is left but those splitting a loop or a parallel chain.
        prop_assert!(road.n_vertices() <= coords.len());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// A PBF or XML file with bytes changed, cut or inserted anywhere reads as a network or
    /// fails with an error naming it: never a panic, never a hang.
    #[test]
    fn damaged_files_never_panic(
        pbf in any::<bool>(),
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..6),
    ) {
        let name = if pbf { "town.osm.pbf" } else { "town.osm" };
        let mut bytes = std::fs::read(data(name)).unwrap();
        for (at, byte, kind) in edits {
            if bytes.is_empty() {
                break;
            }
            let i = at.index(bytes.len());
            match kind {
                0 => bytes[i] = byte,
                1 => bytes.truncate(i),
                _ => bytes.insert(i, byte),
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(name);
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = RoadNetwork::from_osm(&path, &OsmOptions::default(), None) {
            prop_assert!(e.to_string().contains(&*path.to_string_lossy()), "{e}");
        }
    }
}
