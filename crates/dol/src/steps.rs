//! The experiment step by step, with files between the steps that Python reads (`.npy`, CSV, JSON):
//! `dol generate` → `dol fit` → `dol train --method …` → `dol evaluate`. Each step is the
//! [`pipeline`](crate::pipeline) step of the same name with its inputs read from and its outputs
//! written to a data folder, so a run of the steps gives the numbers of a `dol reproduce` cell with
//! the same config and seed.
//!
//! A data folder holds, per split (`train`, `val`, `test`): `{split}_z.npy` (contexts × dim z),
//! `{split}_selections.npy` (contexts × F × n_g, item indices, −1 padding for single tours),
//! `{split}_values.npy` (contexts × F, the simulator's expected recharges),
//! `{split}_landing_vertex.npy` (contexts × rollouts × UAVs, −1 if stranded) and
//! `{split}_landing_time_s.npy`; for `test` also `test_eval_landing_*` from fresh rollouts;
//! `counts.npy` (tours × parts); after `fit`, `{split}_w.npy` and `{split}_r2.npy`; after `train`,
//! `model_{method}.json` and `log_{method}.csv`; after `evaluate`, `evaluation.{md,csv,json}`.
//! `config.toml` records the config that made the folder, and `manifest.json` the SHA-256 of every
//! file and the step that wrote it: each step checks every file against it before reading any
//! ([`DataFolder`]), and `generate` refuses a folder of another config unless `--overwrite`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use clap::{Args, ValueEnum};
use dol_learn::Method;
use dol_sim::{Fate, Landing, RechargeTable, Rollouts, World};
use ndarray::{Array1, Array2, Array3};
use ndarray_npy::write_npy;
use serde::{Deserialize, Serialize};

use crate::config::{self, ReproConfig, Setting};
use crate::folder::DataFolder;
use crate::output::{render_atomic, write_atomic, write_csv, write_json, write_toml};
use crate::pipeline::{
    self, Evaluated, Model, Prepared, RawContext, Row, Split, family_of, fit_all,
};
use crate::runtime::stage;
use crate::stats::mean_sd;

/// What a data folder was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DataConfig {
    n_a: usize,
    n_g: usize,
    seed: u64,
    config: ReproConfig,
}

impl DataConfig {
    fn setting(&self) -> Setting {
        Setting {
            n_a: self.n_a,
            n_g: self.n_g,
        }
    }
}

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
    road: crate::simulate::RoadArgs,
}

/// Arguments of `dol fit`.
#[derive(Debug, Args)]
pub struct DataArgs {
    /// Data folder (from `dol generate`).
    #[arg(long, default_value = "out/data")]
    data: PathBuf,
}

/// Arguments of `dol evaluate`.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Data folder (from `dol generate`, `dol fit` and `dol train`).
    #[arg(long, default_value = "out/data")]
    data: PathBuf,
    /// Any predictor's weights: a `.npy` of shape (test contexts × params), part-major as
    /// `layout.json` describes; scored as an extra row (greedy on each row's weights, then the
    /// same fresh rollouts as every other row).
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Any decisions: a `.npy` of shape (test contexts × n_g) of tour indices; scored as an
    /// extra row through the same fresh rollouts.
    #[arg(long)]
    selections: Option<PathBuf>,
    /// Print the rows as JSON on stdout instead of Markdown.
    #[arg(long)]
    json: bool,
}

/// The trainers, for the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// Decision-oriented learning (the paper).
    Dol,
    /// DOL with the simulator's value as Q.
    ModelFree,
    /// MSE on the weights.
    TwoStage,
    /// The perturbed Fenchel–Young loss.
    Pfyl,
    /// The SPO+ loss.
    SpoPlus,
    /// The landing model: per-UAV cross-entropy on the raw landings (a structured row).
    Landing,
    /// DOL on the landing family, started from the landing model (run `--method landing`
    /// first).
    LandingDol,
}

impl MethodArg {
    /// The trainer, and whether it trains a structured row (the landing model).
    fn method(self) -> (Method, bool) {
        match self {
            Self::Dol => (Method::Dol, false),
            Self::ModelFree => (Method::ModelFree, false),
            Self::TwoStage => (Method::TwoStage, false),
            Self::Pfyl => (Method::Pfyl, false),
            Self::SpoPlus => (Method::SpoPlus, false),
            Self::Landing => (Method::TwoStage, true),
            Self::LandingDol => (Method::Dol, true),
        }
    }
}

/// The file-name key of a structured row's model (`model_landing.json`,
/// `model_landing-dol.json`).
fn landing_key(method: Method) -> &'static str {
    if method == Method::Dol {
        "landing-dol"
    } else {
        "landing"
    }
}

/// Arguments of `dol train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Data folder (from `dol generate` and `dol fit`).
    #[arg(long, default_value = "out/data")]
    data: PathBuf,
    /// Trainer.
    #[arg(long, value_enum)]
    method: MethodArg,
}

/// Reads the folder's `config.toml`, rebuilds its world, and checks the world against the
/// folder's `counts.npy` (a config edited with its hash, or another version's tours, would
/// otherwise score one world's data on another).
fn read_data_config(data: &Path) -> Result<(DataConfig, World)> {
    let path = data.join("config.toml");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "reading {} (run `dol generate --data {}` first)",
            path.display(),
            data.display()
        )
    })?;
    let cfg: DataConfig =
        toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    cfg.config.validate()?;
    cfg.config
        .check_setting(cfg.setting())
        .with_context(|| format!("{}", path.display()))?;
    let world = cfg.setting().world(&cfg.config)?;
    let counts: Array2<i64> = npy(data, "counts.npy")?;
    let expected = world.count_vectors();
    let same = counts.nrows() == expected.len()
        && counts.outer_iter().zip(&expected).all(|(row, e)| {
            row.len() == e.len() && row.iter().zip(e).all(|(&a, &b)| a == i64::from(b))
        });
    if !same {
        bail!(
            "{} (shape {:?}) is not the tours × parts counts of the world that {} builds ({} × {}): the folder's data were simulated on another world; rerun `dol generate --data {} --overwrite`",
            data.join("counts.npy").display(),
            counts.dim(),
            path.display(),
            expected.len(),
            expected.first().map_or(0, Vec::len),
            data.display()
        );
    }
    Shapes::of(&cfg, &world).check_folder(data, family_of(&world)?.n_params())?;
    Ok((cfg, world))
}

/// The shapes that a data folder's config implies for its arrays.
struct Shapes {
    n_a: usize,
    n_g: usize,
    n_tours: usize,
    candidates: usize,
    fit_rollouts: usize,
    eval_rollouts: usize,
    contexts: [usize; 3],
}

impl Shapes {
    fn of(cfg: &DataConfig, world: &World) -> Self {
        let e = &cfg.config.experiment;
        Self {
            n_a: cfg.n_a,
            n_g: cfg.n_g,
            n_tours: world.tours().len(),
            candidates: world.tours().len() + e.fit_selections,
            fit_rollouts: e.fit_rollouts,
            eval_rollouts: e.eval_rollouts,
            contexts: [e.train_contexts, e.val_contexts, e.test_contexts],
        }
    }

    /// Checks the header of every array in the folder against the shapes the config implies
    /// (`n_params`: the family's parameters, for the fitted weights), before a step reads any.
    fn check_folder(&self, data: &Path, n_params: usize) -> Result<()> {
        let mut expected: Vec<(String, Vec<usize>)> = Vec::new();
        for split in Split::ALL {
            let (name, n) = (split.name(), self.contexts(split));
            let (f, r, u) = (self.candidates, self.fit_rollouts, self.n_a);
            expected.extend([
                (format!("{name}_z.npy"), vec![n, self.dz()]),
                (format!("{name}_selections.npy"), vec![n, f, self.n_g]),
                (format!("{name}_values.npy"), vec![n, f]),
                (format!("{name}_landing_vertex.npy"), vec![n, r, u]),
                (format!("{name}_landing_time_s.npy"), vec![n, r, u]),
                (format!("{name}_w.npy"), vec![n, n_params]),
                (format!("{name}_r2.npy"), vec![n]),
            ]);
        }
        let test = [self.contexts(Split::Test), self.eval_rollouts, self.n_a];
        expected.push(("test_eval_landing_vertex.npy".into(), test.to_vec()));
        expected.push(("test_eval_landing_time_s.npy".into(), test.to_vec()));
        for (name, shape) in expected {
            let path = data.join(&name);
            if path.exists() {
                let what = path.display().to_string();
                let found = crate::npy::shape_of(&path, &what)?;
                let want: Vec<Option<usize>> = shape.into_iter().map(Some).collect();
                crate::npy::expect_dims(&found, &want, &what, FROM_CONFIG)?;
            }
        }
        Ok(())
    }

    fn contexts(&self, split: Split) -> usize {
        match split {
            Split::Train => self.contexts[0],
            Split::Val => self.contexts[1],
            Split::Test => self.contexts[2],
        }
    }

    /// The length of `z`: a circle (x, y, r) per UAV and the wind's three numbers.
    fn dz(&self) -> usize {
        3 * self.n_a + 3
    }
}

/// Why a shape is expected, for messages.
const FROM_CONFIG: &str = "the folder's config.toml";

/// Reads `name` from the data folder, its header checked against its size before reading
/// ([`crate::npy::read`]). The error names the file.
fn npy<T: ndarray_npy::ReadNpyExt>(data: &Path, name: &str) -> Result<T> {
    let path = data.join(name);
    if !path.exists() {
        bail!("{} does not exist", path.display());
    }
    crate::npy::read(&path, &path.display().to_string())
}

/// Reads `name` from the data folder and checks its shape against `expected`.
fn npy_shaped<A, D>(
    data: &Path,
    name: &str,
    expected: &[Option<usize>],
) -> Result<ndarray::Array<A, D>>
where
    ndarray::Array<A, D>: ndarray_npy::ReadNpyExt,
    D: ndarray::Dimension,
{
    let a: ndarray::Array<A, D> = npy(data, name)?;
    crate::npy::expect_shape(
        &a,
        expected,
        &data.join(name).display().to_string(),
        FROM_CONFIG,
    )?;
    Ok(a)
}

/// Writes `name` into the folder and notes it for the manifest.
fn save<T: ndarray_npy::WriteNpyExt>(
    data: &Path,
    name: &str,
    array: &T,
    written: &mut Vec<String>,
) -> Result<()> {
    render_atomic(&data.join(name), |tmp| {
        write_npy(tmp, array).with_context(|| format!("writing {}", tmp.display()))
    })?;
    written.push(name.into());
    Ok(())
}

/// Rebuilds a context's rollouts from the saved landing vertices and times (all a recharge table
/// reads).
fn rollouts_of(
    vertex: &Array3<i64>,
    time: &Array3<f64>,
    c: usize,
    n_vertices: usize,
) -> Result<Rollouts> {
    let (_, r, u) = vertex.dim();
    let mut landings = Vec::with_capacity(r * u);
    for i in 0..r {
        for k in 0..u {
            let v = vertex[[c, i, k]];
            if v >= n_vertices as i64 || v < -1 {
                bail!("landing vertex {v} is not a vertex of the world (context {c})");
            }
            landings.push(Landing {
                fate: if v >= 0 { Fate::Landed } else { Fate::Stranded },
                time_s: time[[c, i, k]],
                trigger_m: [0.0, 0.0],
                vertex: (v >= 0).then_some(v as usize),
                soc: 0.0,
                energy_used_j: 0.0,
                legs: 0,
            });
        }
    }
    Ok(Rollouts {
        n_rollouts: r,
        n_uavs: u,
        landings,
    })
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
pub fn generate(args: &GenerateArgs) -> Result<()> {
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
    let inputs: Vec<PathBuf> = [
        &dc.config.world.road.nodes_csv,
        &dc.config.world.road.edges_csv,
    ]
    .into_iter()
    .flatten()
    .cloned()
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
    report_dropped(&args.data, &folder.finish(&written)?);
    let e = &dc.config.experiment;
    println!(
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

/// A split's evaluated selections and values, read back: every row is distinct tour indices
/// followed by `-1` padding, and every value finite.
fn read_evaluated(data: &Path, split: Split, shapes: &Shapes) -> Result<Vec<Evaluated>> {
    let name = split.name();
    let (n, f) = (shapes.contexts(split), shapes.candidates);
    let sel_file = format!("{name}_selections.npy");
    let sel: Array3<i64> = npy_shaped(data, &sel_file, &[Some(n), Some(f), Some(shapes.n_g)])?;
    let val_file = format!("{name}_values.npy");
    let vals: Array2<f64> = npy_shaped(data, &val_file, &[Some(n), Some(f)])?;
    finite(data, &val_file, &vals)?;
    (0..n)
        .map(|i| {
            let selections = (0..f)
                .map(|k| {
                    let row: Vec<i64> = (0..shapes.n_g).map(|j| sel[[i, k, j]]).collect();
                    selection_of(&row, shapes.n_tours).map_err(|why| {
                        anyhow::anyhow!(
                            "{}: selection [{i}, {k}] = {row:?} {why}",
                            data.join(&sel_file).display()
                        )
                    })
                })
                .collect::<Result<_>>()?;
            Ok(Evaluated {
                selections,
                values: vals.row(i).to_vec(),
            })
        })
        .collect()
}

/// The tours of one saved selection: distinct indices in `0..n_tours`, at least one, followed
/// only by `-1` padding.
fn selection_of(row: &[i64], n_tours: usize) -> Result<Vec<usize>, String> {
    let used = row.iter().take_while(|&&x| x != -1).count();
    if used == 0 {
        return Err("holds no tour".into());
    }
    if row[used..].iter().any(|&x| x != -1) {
        return Err("has a tour after its -1 padding".into());
    }
    let mut out = Vec::with_capacity(used);
    for &x in &row[..used] {
        if x < 0 || x as u64 >= n_tours as u64 {
            return Err(format!(
                "holds {x}, which is neither a tour index in 0..{n_tours} nor the padding -1"
            ));
        }
        if out.contains(&(x as usize)) {
            return Err(format!("holds tour {x} twice"));
        }
        out.push(x as usize);
    }
    Ok(out)
}

/// Tells the user which files of later steps a step dropped as stale.
fn report_dropped(data: &Path, dropped: &[String]) {
    if !dropped.is_empty() {
        stage(format!(
            "  {}: removed {} made from the old data ({})",
            data.display(),
            if dropped.len() == 1 {
                "one file"
            } else {
                "the files"
            },
            dropped.join(", ")
        ));
    }
}

/// Runs `dol fit`: [`fit_all`] on every split's saved selections and values.
pub fn fit(args: &DataArgs) -> Result<()> {
    let folder = DataFolder::open(&args.data, "fit")?;
    let (cfg, world) = read_data_config(&args.data)?;
    let shapes = Shapes::of(&cfg, &world);
    let mut written = Vec::new();
    let family = family_of(&world)?;
    let mut summary = String::new();
    for split in Split::ALL {
        let name = split.name();
        let evaluated = read_evaluated(&args.data, split, &shapes)?;
        stage(format!("fit {name}: {} contexts", evaluated.len()));
        let fits = fit_all(
            &family,
            &evaluated.iter().collect::<Vec<_>>(),
            cfg.config.experiment.ridge,
        )?;
        let (n, d) = (fits.len(), family.n_params());
        let w = Array2::from_shape_fn((n, d), |(i, j)| fits[i].w[j]);
        let r2 = Array1::from_iter(fits.iter().map(|x| x.r2));
        save(folder.out(), &format!("{name}_w.npy"), &w, &mut written)?;
        save(folder.out(), &format!("{name}_r2.npy"), &r2, &mut written)?;
        let (m, sd) = mean_sd(&r2.to_vec());
        let _ = writeln!(summary, "{name}: {n} fits, R² {m:.3} ± {sd:.3}");
    }
    report_dropped(&args.data, &folder.finish(&written)?);
    print!("{summary}");
    Ok(())
}

/// The recharge tables of the saved landings `{prefix}_landing_{vertex,time_s}.npy`, of shape
/// `shape` (contexts × rollouts × UAVs).
fn tables(
    data: &Path,
    world: &World,
    prefix: &str,
    shape: [usize; 3],
) -> Result<Vec<RechargeTable>> {
    let expected = shape.map(Some);
    let v: Array3<i64> = npy_shaped(data, &format!("{prefix}_landing_vertex.npy"), &expected)?;
    let time_file = format!("{prefix}_landing_time_s.npy");
    let t: Array3<f64> = npy_shaped(data, &time_file, &expected)?;
    if let Some(((c, r, u), x)) = t.indexed_iter().find(|(_, x)| !x.is_finite() || **x < 0.0) {
        bail!(
            "{}: entry [{c}, {r}, {u}] = {num} is not a landing time (finite, non-negative seconds)",
            data.join(&time_file).display(),
            num = crate::npy::number(*x),
        );
    }
    let (mode, wait) = (
        world.config().recharge.mode,
        world.config().recharge.max_wait_s,
    );
    (0..v.dim().0)
        .map(|c| {
            let rollouts = rollouts_of(&v, &t, c, world.road().n_vertices())
                .with_context(|| format!("{prefix}_landing_vertex.npy"))?;
            Ok(RechargeTable::new(world, &rollouts, mode, wait))
        })
        .collect()
}

/// Refuses a NaN or infinite entry of `name`, naming the file, the row and the column.
fn finite(data: &Path, name: &str, a: &Array2<f64>) -> Result<()> {
    if let Some(((i, j), v)) = a.indexed_iter().find(|(_, v)| !v.is_finite()) {
        bail!(
            "{}: entry [{i}, {j}] = {num} is not a finite number",
            data.join(name).display(),
            num = crate::npy::number(*v),
        );
    }
    Ok(())
}

fn rows(a: &Array2<f64>) -> Vec<Vec<f64>> {
    a.outer_iter().map(|r| r.to_vec()).collect()
}

/// A split's prepared contexts, read back: `z`, the fitted `w` and R², the fit rollouts' tables
/// and, for the test split, the evaluation rollouts' tables.
fn read_prepared(
    data: &Path,
    world: &World,
    shapes: &Shapes,
    split: Split,
) -> Result<Vec<Prepared>> {
    let name = split.name();
    let n = shapes.contexts(split);
    let z_file = format!("{name}_z.npy");
    let z_arr: Array2<f64> = npy_shaped(data, &z_file, &[Some(n), Some(shapes.dz())])?;
    finite(data, &z_file, &z_arr)?;
    let w_file = format!("{name}_w.npy");
    if !data.join(&w_file).exists() {
        bail!(
            "{} does not exist: run `dol fit` first",
            data.join(&w_file).display()
        );
    }
    let params = family_of(world)?.n_params();
    let w_arr: Array2<f64> = npy_shaped(data, &w_file, &[Some(n), Some(params)])?;
    finite(data, &w_file, &w_arr)?;
    if let Some(((i, j), x)) = w_arr.indexed_iter().find(|(_, x)| **x < 0.0) {
        bail!(
            "{}: entry [{i}, {j}] = {num} is negative (fitted weights are non-negative)",
            data.join(&w_file).display(),
            num = crate::npy::number(*x),
        );
    }
    let (z, w) = (rows(&z_arr), rows(&w_arr));
    let r2: Array1<f64> = npy_shaped(data, &format!("{name}_r2.npy"), &[Some(n)])?;
    let fit_tables = tables(data, world, name, [n, shapes.fit_rollouts, shapes.n_a])?;
    let eval_tables: Vec<Option<RechargeTable>> = if split == Split::Test {
        tables(
            data,
            world,
            "test_eval",
            [n, shapes.eval_rollouts, shapes.n_a],
        )?
        .into_iter()
        .map(Some)
        .collect()
    } else {
        vec![None; z.len()]
    };
    let vertex: Array3<i64> = npy(data, &format!("{name}_landing_vertex.npy"))?;
    let landings = (0..n).map(|c| {
        vertex
            .index_axis(ndarray::Axis(0), c)
            .iter()
            .map(|&v| usize::try_from(v).ok())
            .collect::<Vec<_>>()
    });
    Ok(z.into_iter()
        .zip(w)
        .zip(r2)
        .zip(fit_tables.into_iter().zip(eval_tables))
        .zip(landings)
        .map(
            |((((z, w_true), r2), (fit_table, eval_table)), landings)| Prepared {
                z,
                w_true,
                r2,
                fit_table,
                eval_table,
                landings,
            },
        )
        .collect())
}

/// Runs `dol train`: [`pipeline::train_model`] on the saved training and validation contexts.
pub fn train_cmd(args: &TrainArgs) -> Result<()> {
    let folder = DataFolder::open(&args.data, "train")?;
    let (cfg, world) = read_data_config(&args.data)?;
    let family = family_of(&world)?;
    let shapes = Shapes::of(&cfg, &world);
    let train = read_prepared(&args.data, &world, &shapes, Split::Train)?;
    let val = read_prepared(&args.data, &world, &shapes, Split::Val)?;
    let (method, landing) = args.method.method();
    if landing {
        return train_landing_cmd(args, folder, &cfg, &world, &train, &val, method);
    }
    let warm = if cfg.config.train.warm_start && method.is_decision_focused() {
        let model = read_model(&args.data, Method::TwoStage, &shapes, family.n_params()).context(
            "`train.warm_start` starts from two-stage's network: run `dol train --method two-stage` first",
        )?;
        Some(model)
    } else {
        None
    };
    let data = pipeline::Splits {
        train: &train,
        val: &val,
    };
    let epochs = cfg.config.train.epochs;
    stage(format!(
        "train {}: {} training and {} validation contexts, up to {epochs} epochs",
        method.key(),
        train.len(),
        val.len()
    ));
    let (model, log) = pipeline::train_model_observed(
        &family,
        cfg.n_g,
        method,
        data,
        &cfg.config,
        cfg.seed,
        warm.as_ref(),
        &mut |l| {
            stage(format!(
                "  epoch {}/{epochs}: train regret {:.4}, validation regret {:.4}, validation value {:.3} ({:.1} s)",
                l.epoch, l.train_regret, l.val_regret, l.val_value, l.seconds
            ));
        },
    )?;
    let name = method.key();
    write_atomic(
        &folder.out().join(format!("model_{name}.json")),
        serde_json::to_string(&model)?.as_bytes(),
    )?;
    write_csv(&folder.out().join(format!("log_{name}.csv")), &log)?;
    report_dropped(
        &args.data,
        &folder.finish(&[format!("model_{name}.json"), format!("log_{name}.csv")])?,
    );
    println!(
        "trained {name}: {} epochs, kept epoch {}",
        log.len(),
        model.best_epoch
    );
    Ok(())
}

/// `dol train --method landing | landing-dol`: a structured row on the saved contexts.
fn train_landing_cmd(
    args: &TrainArgs,
    folder: DataFolder,
    cfg: &DataConfig,
    world: &World,
    train: &[Prepared],
    val: &[Prepared],
    method: Method,
) -> Result<()> {
    let cover = pipeline::landing_family(world)?;
    let how = cfg
        .config
        .experiment
        .decide
        .maximizer(world.tours().len(), cfg.n_g)?;
    let setup = pipeline::StructuredSetup {
        world,
        family: &cover,
        n_g: cfg.n_g,
        config: &cfg.config,
        seed: cfg.seed,
        how,
    };
    let data = pipeline::Splits { train, val };
    let epochs = cfg.config.train.epochs;
    let key = landing_key(method);
    stage(format!(
        "train {key}: {} training and {} validation contexts, up to {epochs} epochs, validation decisions by {}",
        train.len(),
        val.len(),
        how.name()
    ));
    let mut observe = |l: &dol_learn::EpochLog| {
        stage(format!(
            "  epoch {}/{epochs}: train regret {:.4}, validation regret {:.4}, validation value {:.3} ({:.1} s)",
            l.epoch, l.train_regret, l.val_regret, l.val_value, l.seconds
        ));
    };
    let (model, record) = if method == Method::Dol {
        let start = read_landing(&args.data, Method::TwoStage, cover.n_elements()).context(
            "`--method landing-dol` starts from the landing model: run `dol train --method landing` first",
        )?;
        pipeline::train_landing_dol(&setup, data, &start, &mut observe)?
    } else {
        pipeline::train_landing(&setup, data, &mut observe)?
    };
    write_atomic(
        &folder.out().join(format!("model_{key}.json")),
        serde_json::to_string(&model)?.as_bytes(),
    )?;
    write_csv(&folder.out().join(format!("log_{key}.csv")), &record.log)?;
    report_dropped(
        &args.data,
        &folder.finish(&[format!("model_{key}.json"), format!("log_{key}.csv")])?,
    );
    println!(
        "trained {key}: {} epochs, kept epoch {}",
        record.log.len(),
        model.best_epoch
    );
    Ok(())
}

/// Reads `model_landing.json` or `model_landing-dol.json` and checks it: its parameters, its
/// standardiser, and that it predicts over the world's `n_vertices`.
fn read_landing(
    data: &Path,
    method: Method,
    n_vertices: usize,
) -> Result<pipeline::LandingTrained> {
    let path = data.join(format!("model_{}.json", landing_key(method)));
    let model: pipeline::LandingTrained = serde_json::from_slice(
        &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("parsing {}", path.display()))?;
    if model.method != method {
        bail!("{} holds a {} model", path.display(), model.method.label());
    }
    model
        .model
        .check()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    if model.model.n_vertices() != n_vertices {
        bail!(
            "{} predicts over {} vertices, but the world of this folder has {n_vertices}; retrain it",
            path.display(),
            model.model.n_vertices()
        );
    }
    Ok(model)
}

/// The structured models present in `data`, in table order.
fn read_landings(data: &Path, n_vertices: usize) -> Result<Vec<pipeline::LandingTrained>> {
    let mut out = Vec::new();
    for method in [Method::TwoStage, Method::Dol] {
        if data
            .join(format!("model_{}.json", landing_key(method)))
            .exists()
        {
            out.push(read_landing(data, method, n_vertices)?);
        }
    }
    Ok(out)
}

/// One row of `evaluation.{md,csv,json}`.
#[derive(Serialize)]
struct EvalRow {
    row: String,
    mean: f64,
    sd: f64,
}

/// Reads `model_{method}.json` and checks it against the folder: its inputs are the contexts'
/// `z`, its outputs the family's parameters, its standardiser one finite mean and one positive
/// standard deviation per input.
fn read_model(data: &Path, method: Method, shapes: &Shapes, n_params: usize) -> Result<Model> {
    let path = data.join(format!("model_{}.json", method.key()));
    let model: Model = serde_json::from_slice(
        &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
    )
    .with_context(|| format!("parsing {}", path.display()))?;
    if model.method != method {
        bail!("{} holds a {} model", path.display(), model.method.label());
    }
    let dz = shapes.dz();
    let retrain = || format!("retrain it (`dol train --method {}`)", method.key());
    model
        .network
        .check()
        .map_err(|e| anyhow::anyhow!("{}: {e}; {}", path.display(), retrain()))?;
    if model.network.inputs().is_some_and(|i| i != dz) || model.network.outputs() != n_params {
        bail!(
            "{} maps {} inputs to {} outputs, but the contexts of this folder have {dz} numbers and its family {n_params} parameters; {}",
            path.display(),
            model
                .network
                .inputs()
                .map_or_else(|| "any".to_string(), |i| i.to_string()),
            model.network.outputs(),
            retrain()
        );
    }
    let st = &model.standardizer;
    if st.mean.len() != dz || st.sd.len() != dz {
        bail!(
            "{}: the standardizer has {} means and {} standard deviations for {dz} inputs; {}",
            path.display(),
            st.mean.len(),
            st.sd.len(),
            retrain()
        );
    }
    if let Some((j, v)) = st.mean.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        bail!(
            "{}: standardizer.mean[{j}] = {num} is not finite; {}",
            path.display(),
            retrain(),
            num = crate::npy::number(*v),
        );
    }
    if let Some((j, v)) = st
        .sd
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 1e-12))
    {
        bail!(
            "{}: standardizer.sd[{j}] = {num} is not a standard deviation dol writes (finite, at least 1e-12); {}",
            path.display(),
            retrain(),
            num = crate::npy::number(*v),
        );
    }
    Ok(model)
}

/// Reads the trained models present in `data`, in table order.
fn read_models(data: &Path, shapes: &Shapes, n_params: usize) -> Result<Vec<Model>> {
    let mut models = Vec::new();
    for method in Method::ALL {
        if data.join(format!("model_{}.json", method.key())).exists() {
            models.push(read_model(data, method, shapes, n_params)?);
        }
    }
    Ok(models)
}

/// The values, on each test context's fresh rollouts, of a user's weights (greedy on each row)
/// or a user's selections.
fn user_row(
    path: &Path,
    family: &dol_submod::DecayFamily,
    n_g: usize,
    test: &[Prepared],
    weights: bool,
) -> Result<Vec<f64>> {
    let what = if weights { "weights" } else { "selections" };
    let a: Array2<f64> = if weights {
        crate::npy::read(path, &format!("--weights {}", path.display()))?
    } else {
        let raw: Array2<i64> = crate::npy::read(
            path,
            &format!("--selections {} (int64 expected)", path.display()),
        )?;
        raw.mapv(|v| v as f64)
    };
    let cols = if weights { family.n_params() } else { n_g };
    if a.dim() != (test.len(), cols) {
        bail!(
            "--{what} {} has shape {:?}; expected ({} test contexts, {cols})",
            path.display(),
            a.dim(),
            test.len()
        );
    }
    if let Some(((i, j), v)) = a
        .indexed_iter()
        .find(|(_, v)| !v.is_finite() || (weights && **v < 0.0))
    {
        bail!(
            "--{what} {}: entry [{i}, {j}] = {num} is not a finite{} number",
            path.display(),
            if weights { " non-negative" } else { "" },
            num = crate::npy::number(*v),
        );
    }
    // Sums of weights near f64's largest overflow to infinity and tie every tour; decisions
    // do not depend on the weights' scale, so a larger one is refused rather than misread.
    if let Some(((i, j), v)) = a.indexed_iter().find(|(_, v)| weights && **v > 1e100) {
        bail!(
            "--weights {}: entry [{i}, {j}] = {} exceeds 1e100, where sums of weights overflow; divide the weights by a common factor (the decisions do not change)",
            path.display(),
            crate::npy::number(*v)
        );
    }
    test.iter()
        .enumerate()
        .map(|(i, c)| {
            let table = c.eval_table.as_ref().context("a test context has no evaluation rollouts")?;
            let row = a.row(i).to_vec();
            let selection = if weights {
                dol_learn::decide(family, n_g, &row)?
            } else {
                let mut s = Vec::with_capacity(n_g);
                for &v in &row {
                    if v < 0.0 || v.fract() != 0.0 || v >= family.n_items() as f64 || s.contains(&(v as usize)) {
                        bail!("--selections {}: row {i} holds {v}, not a distinct tour index in 0..{}", path.display(), family.n_items());
                    }
                    s.push(v as usize);
                }
                s
            };
            Ok(table.expected(&selection))
        })
        .collect()
}

/// Runs `dol evaluate`: [`pipeline::evaluate`] on the saved test contexts and trained models.
pub fn evaluate(args: &EvaluateArgs) -> Result<()> {
    let folder = DataFolder::open(&args.data, "evaluate")?;
    let (cfg, world) = read_data_config(&args.data)?;
    let family = family_of(&world)?;
    stage(format!("evaluate: reading {}", args.data.display()));
    let shapes = Shapes::of(&cfg, &world);
    let test = read_prepared(&args.data, &world, &shapes, Split::Test)?;
    let train_tables = tables(
        &args.data,
        &world,
        Split::Train.name(),
        [
            shapes.contexts(Split::Train),
            shapes.fit_rollouts,
            shapes.n_a,
        ],
    )?;
    let models = read_models(&args.data, &shapes, family.n_params())?;
    if models.is_empty()
        && !args.data.join("model_landing.json").exists()
        && args.weights.is_none()
        && args.selections.is_none()
    {
        bail!(
            "no model_*.json in {}: run `dol train --method …` first, or score your own with --weights or --selections",
            args.data.display()
        );
    }
    let dz = test.first().map_or(0, |p| p.z.len());
    for m in &models {
        if m.network.inputs().is_some_and(|i| i != dz) {
            bail!(
                "{} takes {} inputs, but the contexts of {} have {dz}; retrain it (`dol train --method {}`)",
                args.data
                    .join(format!("model_{}.json", m.method.key()))
                    .display(),
                m.network.inputs().unwrap_or(dz),
                args.data.join("test_z.npy").display(),
                m.method.key()
            );
        }
    }
    let how = cfg
        .config
        .experiment
        .decide
        .maximizer(world.tours().len(), cfg.n_g)?;
    let full =
        (how != dol_submod::Maximizer::Greedy || cfg.config.experiment.structured).then_some(how);
    let cover = pipeline::landing_family(&world)?;
    let landing = read_landings(&args.data, cover.n_elements())?;
    let evaluation = pipeline::evaluate(
        &pipeline::EvalSetup {
            family: &family,
            n_g: cfg.n_g,
            test: &test,
            train_tables: &train_tables.iter().collect::<Vec<_>>(),
            random_selections: cfg.config.experiment.random_selections,
            seed: cfg.seed,
            full,
            landing: Some(&cover),
        },
        &models,
        &landing,
    )?;
    let mut out_rows: Vec<EvalRow> = evaluation
        .rows()
        .map(|row: Row| {
            let (mean, sd) = mean_sd(evaluation.values(row));
            EvalRow {
                row: row.label().into(),
                mean,
                sd,
            }
        })
        .collect();
    for (path, weights) in [(&args.weights, true), (&args.selections, false)] {
        if let Some(p) = path {
            let values = user_row(p, &family, cfg.n_g, &test, weights)?;
            let (mean, sd) = mean_sd(&values);
            out_rows.push(EvalRow {
                row: format!(
                    "{}: {}",
                    if weights {
                        "your weights"
                    } else {
                        "your selections"
                    },
                    p.file_name()
                        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
                ),
                mean,
                sd,
            });
        }
    }
    let mut md = format!(
        "Expected UAVs recharged on {} test contexts (fresh rollouts), {}, seed {}.\n\n| method | recharged |\n|---|---|\n",
        test.len(),
        cfg.setting(),
        cfg.seed
    );
    for r in &out_rows {
        let _ = writeln!(md, "| {} | {:.3} ± {:.3} |", r.row, r.mean, r.sd);
    }
    write_atomic(&folder.out().join("evaluation.md"), md.as_bytes())?;
    write_csv(&folder.out().join("evaluation.csv"), &out_rows)?;
    write_json(&folder.out().join("evaluation.json"), &out_rows)?;
    report_dropped(
        &args.data,
        &folder.finish(&[
            "evaluation.md".into(),
            "evaluation.csv".into(),
            "evaluation.json".into(),
        ])?,
    );
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out_rows)?);
    } else {
        print!("{md}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! Fuzzing the `.npy` reader with damaged files: headers, shapes, dtypes and truncations.
    #![expect(
        clippy::unwrap_used,
        reason = "a test fails loudly on an unexpected error"
    )]

    use proptest::prelude::*;

    use super::*;

    /// A valid 2-D `f64` file, and a valid 3-D `i64` one, as bytes.
    fn valid() -> (Vec<u8>, Vec<u8>) {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.npy"), dir.path().join("b.npy"));
        write_npy(
            &a,
            &Array2::from_shape_fn((4, 3), |(i, j)| (i * 3 + j) as f64),
        )
        .unwrap();
        write_npy(
            &b,
            &Array3::from_shape_fn((2, 3, 2), |(i, j, k)| (i + j + k) as i64),
        )
        .unwrap();
        (std::fs::read(a).unwrap(), std::fs::read(b).unwrap())
    }

    /// A damaged copy of `bytes`: bytes overwritten, the file cut, or a header field replaced.
    fn damage() -> impl Strategy<Value = (usize, Vec<(usize, u8)>, Option<usize>, usize)> {
        (
            0usize..2,
            proptest::collection::vec((0usize..160, any::<u8>()), 0..6),
            proptest::option::of(0usize..160),
            0usize..HEADER_EDITS.len(),
        )
    }

    /// Header edits: huge or negative shapes, other dtypes, Fortran order, junk.
    const HEADER_EDITS: [(&str, &str); 8] = [
        ("", ""),
        ("(4, 3)", "(4000000000000, 3000000000000)"),
        ("(4, 3)", "(18446744073709551615, 2)"),
        ("(4, 3)", "(-4, 3)"),
        ("<f8", "<f4"),
        ("<f8", "|O"),
        ("False", "True"),
        ("'shape'", "'shap'"),
    ];

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(
            std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(300)
        ))]

        #[test]
        fn damaged_npy_files_are_errors_naming_the_file((which, edits, cut, header) in damage()) {
            let (f2, i3) = valid();
            let mut bytes = if which == 0 { f2 } else { i3 };
            let (from, to) = HEADER_EDITS[header];
            if !from.is_empty() {
                let text = String::from_utf8_lossy(&bytes).into_owned();
                if let Some(pos) = text.find(from) {
                    let mut b = bytes[..pos].to_vec();
                    b.extend_from_slice(to.as_bytes());
                    b.extend_from_slice(&bytes[pos + from.len()..]);
                    bytes = b;
                }
            }
            for (i, v) in edits {
                if i < bytes.len() {
                    bytes[i] = v;
                }
            }
            if let Some(n) = cut {
                bytes.truncate(n);
            }
            let dir = tempfile::tempdir().unwrap();
            std::fs::write(dir.path().join("under_test.npy"), &bytes).unwrap();
            let a: Result<Array2<f64>> = npy(dir.path(), "under_test.npy");
            let b: Result<Array3<i64>> = npy(dir.path(), "under_test.npy");
            for e in [a.err(), b.err()].into_iter().flatten() {
                prop_assert!(format!("{e:#}").contains("under_test.npy"), "{e:#}");
            }
        }
    }
}
