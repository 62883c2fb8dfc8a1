//! `dol import-osm`: an OpenStreetMap extract as a road network, written as the nodes and edges
//! CSV files every command reads, with a report of what was kept and dropped.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use dol_sim::road::RoadNetwork;
use dol_sim::road::osm::{OsmOptions, OsmReport};
use serde::Serialize;

use crate::runtime::{report_swap, stage};
use dol_experiment::store::folder::Staged;
use dol_experiment::store::output::{write_atomic, write_csv, write_json};

/// Arguments of `dol import-osm`.
#[derive(Debug, Args)]
pub struct ImportOsmArgs {
    /// The OpenStreetMap extract: `.osm.pbf` or `.osm` XML (told apart by their contents).
    file: PathBuf,
    /// Output folder: `nodes.csv`, `edges.csv` (with each edge's street shape), `report.json`
    /// and `road.toml` (the `[road]` table that reads the extract).
    #[arg(long, default_value = "out/osm")]
    out: PathBuf,
    /// Crop to `LON_MIN,LAT_MIN,LON_MAX,LAT_MAX` (degrees).
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 1,
        allow_negative_numbers = true
    )]
    bbox: Option<Vec<f64>>,
    /// The `highway` classes a UGV may drive, comma-separated (default: osmnx's `drive`
    /// classes: motorway, trunk, primary, secondary, tertiary and their links, unclassified,
    /// residential, living_street, road, busway).
    #[arg(long, value_delimiter = ',')]
    highways: Option<Vec<String>>,
    /// The depot: the OSM node id of a vertex (default: the vertex nearest the centre).
    #[arg(long, allow_negative_numbers = true)]
    depot: Option<i64>,
    /// Print the report as JSON on stdout (as `report.json`) instead of text.
    #[arg(long)]
    json: bool,
}

/// A row of `nodes.csv`.
#[derive(Serialize)]
struct NodeRow {
    id: i64,
    x_m: f64,
    y_m: f64,
}

/// A row of `edges.csv`.
#[derive(Serialize)]
struct EdgeRow {
    from: i64,
    to: i64,
    length_m: f64,
    shape: String,
}

/// `report.json`: the import's report, the depot and the command that reads the files back.
#[derive(Serialize)]
struct Report<'a> {
    file: String,
    #[serde(flatten)]
    report: &'a OsmReport,
    depot: i64,
    highways: &'a [String],
    bbox: Option<[f64; 4]>,
}

/// The import as a person reads it.
fn text(file: &str, r: &OsmReport, depot: i64, options: &OsmOptions) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{file} ({}): {} nodes, {} ways ({} with a highway tag)",
        r.format, r.nodes_read, r.ways_read, r.highway_ways
    );
    let _ = writeln!(
        s,
        "drivable ({}): {} ways ({} one-way, driven both ways), {} nodes, {} segments{}",
        options.highways.join(", "),
        r.drivable_ways,
        r.oneway_ways,
        r.raw_nodes,
        r.raw_segments,
        if r.missing_nodes > 0 {
            format!(
                "; {} references to nodes outside the file{}",
                r.missing_nodes,
                if options.bbox.is_some() {
                    " or the crop"
                } else {
                    ""
                }
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        s,
        "components: {}; kept the largest, dropped {} with {} nodes",
        r.components,
        r.components - 1,
        r.dropped_nodes
    );
    let e = r.extent_m;
    let _ = writeln!(
        s,
        "network: {} vertices, {} edges (chains of degree-2 nodes merged, their shapes kept), {:.2} × {:.2} km",
        r.vertices,
        r.edges,
        (e[2] - e[0]) / 1000.0,
        (e[3] - e[1]) / 1000.0
    );
    let _ = writeln!(
        s,
        "projection: the tangent plane at ({:.5} E, {:.5} N), x = R cos(lat0) dlon, y = R dlat, R = 6371.0088 km; largest error against great-circle distance {:.3} m, at {:.0} m from the centre; segment lengths within {:.1e} of great-circle (edge lengths are great-circle)",
        r.centre_lon_lat[0],
        r.centre_lon_lat[1],
        r.max_projection_error_m[0],
        r.max_projection_error_m[1],
        r.max_segment_error
    );
    let _ = writeln!(
        s,
        "depot: vertex {depot}{}",
        if depot == r.centre_vertex {
            " (the vertex nearest the centre)"
        } else {
            ""
        }
    );
    s
}

/// Runs `dol import-osm`.
pub fn run(args: &ImportOsmArgs) -> Result<()> {
    let mut options = OsmOptions::default();
    if let Some(h) = &args.highways {
        options.highways = h.iter().map(|s| s.trim().to_string()).collect();
    }
    if let Some(b) = &args.bbox {
        let Ok(b) = <[f64; 4]>::try_from(b.as_slice()) else {
            bail!(
                "--bbox takes four numbers LON_MIN,LAT_MIN,LON_MAX,LAT_MAX, not {}",
                b.len()
            );
        };
        options.bbox = Some(b);
    }
    options.validate()?;
    let file = std::path::absolute(&args.file)?;
    let shown = args.file.display().to_string();
    // A missing or foreign file is refused before the output folder is touched.
    dol_sim::road::osm::sniff(&file)?;
    let staged = Staged::begin(
        &args.out,
        "import-osm",
        &format!(
            "{}\n{:?}\n{:?}\n{:?}",
            file.display(),
            options,
            args.depot,
            args.json
        ),
        false,
    )?;
    stage(format!("import-osm: reading {shown}"));
    let (road, report) = RoadNetwork::from_osm(&file, &options, args.depot)?;
    let depot = road.ids()[road.depot()];
    let ids = road.ids();
    let nodes: Vec<NodeRow> = road
        .xy()
        .iter()
        .zip(ids)
        .map(|(p, &id)| NodeRow {
            id,
            x_m: p[0],
            y_m: p[1],
        })
        .collect();
    let edges: Vec<EdgeRow> = road
        .edges()
        .iter()
        .enumerate()
        .map(|(i, &(a, b, length_m))| EdgeRow {
            from: ids[a],
            to: ids[b],
            length_m,
            shape: road
                .shape(i)
                .iter()
                .map(|p| format!("{:.3} {:.3}", p[0], p[1]))
                .collect::<Vec<_>>()
                .join(";"),
        })
        .collect();
    write_csv(&staged.dir().join("nodes.csv"), &nodes)?;
    write_csv(&staged.dir().join("edges.csv"), &edges)?;
    let json = Report {
        file: file.display().to_string(),
        report: &report,
        depot,
        highways: &options.highways,
        bbox: options.bbox,
    };
    write_json(&staged.dir().join("report.json"), &json)?;
    let mut road_toml = format!(
        "# The road network of {shown}, as `dol import-osm` read it. Put this table in a world\n# config (or under [world] in an experiment config) to use the extract itself, or use\n# nodes.csv and edges.csv beside it: road.nodes_csv = \"nodes.csv\", road.edges_csv = \"edges.csv\".\n[road]\nosm = {:?}\ndepot_id = {depot}\n",
        file.display().to_string()
    );
    if args.highways.is_some() {
        let _ = writeln!(road_toml, "osm_highways = {:?}", options.highways);
    }
    if let Some(b) = options.bbox {
        let _ = writeln!(
            road_toml,
            "osm_bbox = [{}, {}, {}, {}]",
            b[0], b[1], b[2], b[3]
        );
    }
    write_atomic(&staged.dir().join("road.toml"), road_toml.as_bytes())?;
    report_swap(&args.out, &staged.commit()?);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        out!("{}", text(&shown, &report, depot, &options));
        outln!(
            "wrote {}/nodes.csv, edges.csv, report.json and road.toml",
            args.out.display()
        );
    }
    Ok(())
}
