//! `dol generate`, step 1 of the experiment step by step: contexts, their fit rollouts and
//! evaluated selections, and the test contexts' fresh rollouts, as `.npy` files in a data folder
//! (the layout is in [`dol_experiment::store::data`]). Each step is the [`dol_experiment::pipeline`] step
//! of the same name with its inputs read from and its outputs written to the folder, so a run of
//! the steps gives the numbers of a `dol reproduce` cell with the same config and seed.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use dol_experiment::config::{self, Setting};
use dol_experiment::pipeline::{self, RawContext, Split, family_of};
use dol_sim::{Rollouts, World};
use ndarray::{Array2, Array3};
use serde::Serialize;

use crate::runtime::{report_swap, stage};
use dol_experiment::store::data::{DataConfig, save};
use dol_experiment::store::folder::DataFolder;
use dol_experiment::store::output::{write_csv, write_json, write_toml};

/// Arguments of `dol generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Experiment config (TOML); default: the bundled one.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The setting `n_a,n_g`.
    #[arg(long, default_value = "10,3")]
    setting: Setting,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Data folder.
    #[arg(long, default_value = "out/data")]
    data: PathBuf,
    /// Replace a data folder of another config or setting (its fitted weights, models and
    /// evaluations are removed with it).
    #[arg(long)]
    overwrite: bool,
    #[command(flatten)]
    road: crate::args::RoadArgs,
}

fn landing_arrays(rollouts: &[&Rollouts]) -> (Array3<i64>, Array3<f64>) {
    let (n, r, u) = (
        rollouts.len(),
        rollouts.first().map_or(0, |x| x.n_rollouts),
        rollouts.first().map_or(0, |x| x.n_uavs),
    );
    let mut v = Array3::<i64>::zeros((n, r, u));
    let mut t = Array3::<f64>::zeros((n, r, u));
    for (c, ro) in rollouts.iter().enumerate() {
        for (l, landing) in ro.landings.iter().enumerate() {
            v[[c, l / u, l % u]] = landing.vertex.map_or(-1, |x| x as i64);
            t[[c, l / u, l % u]] = landing.time_s;
        }
    }
    (v, t)
}

/// Writes one split's raw arrays.
fn save_split(
    data: &Path,
    split: Split,
    contexts: &[RawContext],
    n_g: usize,
    written: &mut Vec<String>,
) -> Result<()> {
    let name = split.name();
    let dz = contexts.first().map_or(0, |c| c.z.len());
    let z = Array2::from_shape_fn((contexts.len(), dz), |(i, j)| contexts[i].z[j]);
    save(data, &format!("{name}_z.npy"), &z, written)?;
    let f = contexts.first().map_or(0, |c| c.evaluated.selections.len());
    let sel = Array3::from_shape_fn((contexts.len(), f, n_g), |(i, k, j)| {
        contexts[i].evaluated.selections[k]
            .get(j)
            .map_or(-1, |&x| x as i64)
    });
    save(data, &format!("{name}_selections.npy"), &sel, written)?;
    let vals = Array2::from_shape_fn((contexts.len(), f), |(i, k)| {
        contexts[i].evaluated.values[k]
    });
    save(data, &format!("{name}_values.npy"), &vals, written)?;
    let fit: Vec<&Rollouts> = contexts.iter().map(|c| &c.fit_rollouts).collect();
    let (v, t) = landing_arrays(&fit);
    save(data, &format!("{name}_landing_vertex.npy"), &v, written)?;
    save(data, &format!("{name}_landing_time_s.npy"), &t, written)?;
    if split == Split::Test {
        let eval: Vec<&Rollouts> = contexts
            .iter()
            .filter_map(|c| c.eval.as_ref().map(|e| &e.0))
            .collect();
        let (v, t) = landing_arrays(&eval);
        save(data, "test_eval_landing_vertex.npy", &v, written)?;
        save(data, "test_eval_landing_time_s.npy", &t, written)?;
    }
    Ok(())
}

/// Runs `dol generate`: [`pipeline::generate`], then its arrays.
pub fn run(args: &GenerateArgs) -> Result<()> {
    let mut config = config::load(args.config.as_deref(), false)?;
    args.road.apply(&mut config.world.road)?;
    config.validate()?;
    let setting = args.setting;
    config.check_setting(setting)?;
    let world = setting.world(&config)?;
    let dc = DataConfig {
        n_a: setting.n_a,
        n_g: setting.n_g,
        seed: args.seed,
        config,
    };
    let inputs: Vec<PathBuf> = dc
        .config
        .world
        .road
        .files()
        .into_iter()
        .map(|(_, p)| p.to_path_buf())
        .collect();
    let folder = DataFolder::create(
        &args.data,
        &toml::to_string_pretty(&dc)?,
        args.overwrite,
        &inputs,
    )?;
    let out = folder.out().to_path_buf();
    let e = &dc.config.experiment;
    stage(format!(
        "generate {setting}, seed {}: {} contexts × ({} fit rollouts, {} selections), {} test contexts × {} fresh rollouts",
        args.seed,
        e.train_contexts + e.val_contexts + e.test_contexts,
        e.fit_rollouts,
        world.tours().len() + e.fit_selections,
        e.test_contexts,
        e.eval_rollouts
    ));
    let started = std::time::Instant::now();
    let raw = pipeline::generate(&world, &dc.config.experiment, setting.n_g, args.seed)?;
    stage(format!(
        "  simulated in {:.1} s; writing {}",
        started.elapsed().as_secs_f64(),
        args.data.display()
    ));
    let data = out.as_path();
    let mut written = Vec::new();
    let counts = world.count_vectors();
    let parts = counts.first().map_or(0, Vec::len);
    let counts_arr = Array2::from_shape_fn((counts.len(), parts), |(t, p)| i64::from(counts[t][p]));
    save(data, "counts.npy", &counts_arr, &mut written)?;
    for split in Split::ALL {
        save_split(data, split, raw.split(split), setting.n_g, &mut written)?;
    }
    write_toml(&data.join("config.toml"), &dc)?;
    written.push("config.toml".into());
    written.extend(export_world(data, &world, &dc)?);
    report_swap(&args.data, &folder.finish(&written)?);
    let e = &dc.config.experiment;
    outln!(
        "generated {} / {} / {} contexts for {setting}, seed {} in {}",
        e.train_contexts,
        e.val_contexts,
        e.test_contexts,
        args.seed,
        args.data.display()
    );
    Ok(())
}

/// One tour of `tours.json`.
#[derive(Serialize)]
struct TourRecord<'a> {
    /// Road vertex indices (rows of `vertices.csv`) visited, sorted and distinct.
    vertices: &'a [usize],
    /// The stops, depot first, in tour order.
    stops: &'a [usize],
    /// The closed path along road edges, vertex by vertex.
    path: &'a [usize],
    length_m: f64,
    counts: &'a [u32],
}

/// One row of `vertices.csv`.
#[derive(Serialize)]
struct VertexRecord {
    index: usize,
    id: i64,
    x_m: f64,
    y_m: f64,
    part: usize,
}

/// Writes what a Python user needs to score decisions without `dol`: the tours' vertex lists
/// (`tours.json`), the vertices with coordinates and parts (`vertices.csv`), and the layouts of
/// `z`, `w`, the selections and the model file (`layout.json`).
fn export_world(data: &Path, world: &World, dc: &DataConfig) -> Result<Vec<String>> {
    let tours: Vec<TourRecord<'_>> = world
        .tours()
        .iter()
        .map(|t| TourRecord {
            vertices: &t.vertices,
            stops: &t.stops,
            path: &t.path,
            length_m: t.length_m,
            counts: &t.counts,
        })
        .collect();
    write_json(&data.join("tours.json"), &tours)?;
    let road = world.road();
    let part = &world.partition().part;
    write_csv(
        &data.join("vertices.csv"),
        (0..road.n_vertices()).map(|v| VertexRecord {
            index: v,
            id: road.ids()[v],
            x_m: road.xy()[v][0],
            y_m: road.xy()[v][1],
            part: part[v],
        }),
    )?;
    let mut z: Vec<String> = (0..dc.n_a)
        .flat_map(|u| {
            [
                format!("uav{u}.centre_x_m"),
                format!("uav{u}.centre_y_m"),
                format!("uav{u}.radius_m"),
            ]
        })
        .collect();
    z.extend([
        "wind.shape".into(),
        "wind.scale_mps".into(),
        "wind.direction_rad".into(),
    ]);
    let family = family_of(world)?;
    let layout = serde_json::json!({
        "z": {
            "columns": z,
            "about": "{split}_z.npy: one row per context, these columns (raw, not standardised)",
        },
        "w": {
            "n_parts": family.n_parts(),
            "gammas": family.gammas(),
            "n_params": family.n_params(),
            "order": "part-major: column part * len(gammas) + j weighs gamma_j ** (vertices of the part covered)",
            "objective": "f(S, w) = sum_i sum_j w[i * len(gammas) + j] * (1 - gamma_j ** psi_i(S)) / (1 - gamma_j) (psi_i(S) for gamma_j = 1), psi_i(S) = the sum over the tours of S of their counts[i] (tours.json)",
        },
        "selections": {
            "about": "{split}_selections.npy: contexts x F x n_g tour indices (rows of tours.json), -1 padding for single tours; {split}_values.npy: their expected number recharged",
            "n_g": dc.n_g,
        },
        "landings": {
            "about": "{split}_landing_vertex.npy: contexts x rollouts x UAVs, the landing vertex (row of vertices.csv) or -1 if stranded; a tour recharges a UAV when its vertex list holds the landing vertex (recharge mode coverage)",
            "recharge_mode": world.config().recharge.mode,
        },
        "model": {
            "about": "model_{method}.json: standardizer (mean, sd over z's columns), network: {\"mlp\": one hidden ReLU layer, w_hat = softplus(W2 relu(W1 z_std + b1) + b2)} or {\"set\": the set encoder, w_hat = softplus(W2 mean_uavs relu(W1 x_std + b1) + b2) over each UAV's row x = (centre x, centre y, radius, wind shape, scale, cos, sin of direction), standardised by its own standardizer}, best_epoch, val_value; model_landing{,-dol}.json: the landing model (per UAV a softmax over the vertices and stranded; w_hat_v = the sum over UAVs of their probabilities of landing at v)",
        },
    });
    write_json(&data.join("layout.json"), &layout)?;
    Ok(vec![
        "tours.json".into(),
        "vertices.csv".into(),
        "layout.json".into(),
    ])
}
