//! Argument types that several commands share.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use dol_sim::WorldConfig;
use serde::Serialize;

/// Arguments of `dol fit`.
#[derive(Debug, Args)]
pub struct DataArgs {
    /// Data folder (from `dol generate`).
    #[arg(long, default_value = "out/data")]
    pub data: PathBuf,
}

/// A user's road network on the command line (`simulate`, `generate`), overriding the config.
#[derive(Debug, Args)]
pub struct RoadArgs {
    /// A road network's nodes CSV (`id,x_m,y_m`), overriding the config.
    #[arg(long, requires = "edges")]
    nodes: Option<PathBuf>,
    /// A road network's edges CSV (`from,to[,length_m[,shape]]`), overriding the config.
    #[arg(long, requires = "nodes")]
    edges: Option<PathBuf>,
    /// An OpenStreetMap extract (`.osm.pbf` or `.osm`) as the road network, overriding the
    /// config (its drivable ways; see `dol import-osm`).
    #[arg(long, conflicts_with_all = ["nodes", "edges"])]
    osm: Option<PathBuf>,
    /// Depot node id of the network (`--nodes` or `--osm`, or the config's `road.nodes_csv`
    /// or `road.osm`); ids may be negative (`--depot -5`).
    #[arg(long, allow_negative_numbers = true)]
    depot: Option<i64>,
}

impl RoadArgs {
    /// Puts the files (as absolute paths, so a saved config works from any folder) and the
    /// depot into `road`.
    ///
    /// # Errors
    /// `--depot` without a user's network (it would have no effect).
    pub fn apply(&self, road: &mut dol_sim::config::RoadConfig) -> Result<()> {
        if let (Some(n), Some(e)) = (&self.nodes, &self.edges) {
            road.nodes_csv = Some(std::path::absolute(n)?);
            road.edges_csv = Some(std::path::absolute(e)?);
            road.osm = None;
            road.osm_highways = None;
            road.osm_bbox = None;
        }
        if let Some(o) = &self.osm {
            road.osm = Some(std::path::absolute(o)?);
            road.nodes_csv = None;
            road.edges_csv = None;
        }
        if let Some(d) = self.depot {
            if !road.is_users() {
                bail!(
                    "--depot applies to a user's network (--nodes and --edges, --osm, or road.nodes_csv or road.osm in the config); the synthetic grid's depot is fixed"
                );
            }
            road.depot_id = d;
        }
        Ok(())
    }
}

/// Loads a world config from `--config` (or the defaults) and applies road-file overrides.
pub fn load_config(config: Option<&PathBuf>, road: &RoadArgs) -> Result<WorldConfig> {
    let mut cfg = match config {
        Some(path) => WorldConfig::from_file(path)?,
        None => WorldConfig::default(),
    };
    road.apply(&mut cfg.road)?;
    cfg.validate()?;
    Ok(cfg)
}

/// A whole number in `[lo, hi]` for a bench flag: a bench allocates by its sizes, and must not
/// be told to allocate without bound.
pub fn count(lo: u64, hi: u64) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(lo..=hi)
}

/// Timed repetitions and the output format, shared by the benches whose default is five
/// repetitions.
#[derive(Debug, Args)]
pub struct Repetitions {
    /// Timed repetitions (the median is reported).
    #[arg(long, default_value_t = 5, value_parser = count(1, 100_000))]
    pub reps: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The median of a bench's timings (sorted in place; `times` is not empty).
pub fn median(times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// The energy models, for the command line.
#[derive(Debug, Clone, Copy, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelArg {
    /// Sorbelli et al. 2020.
    Sorbelli,
    /// The authors' polynomial model.
    Polynomial,
}

/// The most elementary steps (gain evaluations times their cost, multiply-adds) one bench run
/// may ask for, repetitions included: about a minute at the benches' slowest rate here.
pub const WORK_BUDGET: f64 = 2e10;

/// Refuses a bench whose estimated work, `sizes`' product, exceeds [`WORK_BUDGET`], with the
/// estimate in the message.
pub fn check_work(what: &str, sizes: &[(&str, usize)]) -> Result<()> {
    let work: f64 = sizes.iter().map(|&(_, v)| v as f64).product();
    if work > WORK_BUDGET {
        let names: Vec<String> = sizes.iter().map(|(n, v)| format!("{n} {v}")).collect();
        bail!(
            "{what}: {} is about {work:.1e} steps of work, more than the {WORK_BUDGET:.0e} a bench may take (about a minute here); make them smaller",
            names.join(" × "),
        );
    }
    Ok(())
}

/// Refuses sizes whose product (what a bench holds in memory) exceeds `limit`.
pub fn check_product(what: &str, sizes: &[(&str, usize)], limit: u128) -> Result<()> {
    let product: u128 = sizes.iter().map(|&(_, v)| v as u128).product();
    if product > limit {
        let names: Vec<String> = sizes.iter().map(|(n, v)| format!("{n} {v}")).collect();
        bail!(
            "{what}: {} is {product} entries in memory, more than {limit}; make them smaller",
            names.join(" × ")
        );
    }
    Ok(())
}
