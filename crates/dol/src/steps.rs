//! The experiment step by step, with files between the steps that Python reads (`.npy`, CSV, JSON):
//! `dol generate` → `dol fit` → `dol train --method …` → `dol evaluate`.
//!
//! A data folder holds, per split (`train`, `val`, `test`): `{split}_z.npy` (contexts × dim z),
//! `{split}_selections.npy` (contexts × F × n_g, item indices, −1 padding for single tours),
//! `{split}_values.npy` (contexts × F, the simulator's expected recharges),
//! `{split}_landing_vertex.npy` (contexts × rollouts × UAVs, −1 if stranded) and
//! `{split}_landing_time_s.npy`; for `test` also `test_eval_landing_*` from fresh rollouts;
//! `counts.npy` (tours × parts); after `fit`, `{split}_w.npy` and `{split}_r2.npy`; after `train`,
//! `model_{method}.json` and `log_{method}.csv`; after `evaluate`, `evaluation.{md,csv,json}`.
//! `config.toml` records the config that made the folder; every step checks it is there.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use clap::{Args, ValueEnum};
use dol_learn::{
    Example, Method, Mlp, Predictor, SelectionValue, Standardizer, decide, fit_weights, train,
};
use dol_sim::{Context, Fate, Landing, RechargeTable, Rollouts, World, simulate};
use dol_submod::LinearObjective;
use ndarray::{Array1, Array2, Array3};
use ndarray_npy::{read_npy, write_npy};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::experiment::{ReproConfig, family_of, mean_sd, simulator_greedy, world_for};
use crate::output::{ensure_dir, render_atomic, write_atomic};

const SPLITS: [&str; 3] = ["train", "val", "test"];

/// What a data folder was made from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DataConfig {
    n_a: usize,
    n_g: usize,
    seed: u64,
    config: ReproConfig,
}

/// Arguments of `dol generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Experiment config (TOML); default: the bundled one.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The setting `n_a,n_g`.
    #[arg(long, value_delimiter = ',', default_value = "10,3")]
    setting: Vec<usize>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Data folder.
    #[arg(long, default_value = "out/data")]
    data: PathBuf,
}

/// Arguments of `dol fit` and `dol evaluate`.
#[derive(Debug, Args)]
pub struct DataArgs {
    /// Data folder (from `dol generate`).
    #[arg(long, default_value = "out/data")]
    data: PathBuf,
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
}

impl MethodArg {
    fn method(self) -> Method {
        match self {
            Self::Dol => Method::Dol,
            Self::ModelFree => Method::ModelFree,
            Self::TwoStage => Method::TwoStage,
        }
    }
    fn name(self) -> &'static str {
        match self {
            Self::Dol => "dol",
            Self::ModelFree => "model-free",
            Self::TwoStage => "two-stage",
        }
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

/// A saved predictor.
#[derive(Debug, Serialize, Deserialize)]
struct SavedModel {
    method: String,
    standardizer: Standardizer,
    mlp: Mlp,
    best_epoch: usize,
}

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
    let world = world_for(&cfg.config, cfg.n_a, cfg.n_g)?;
    Ok((cfg, world))
}

fn npy<T: ndarray_npy::ReadNpyExt>(data: &Path, name: &str) -> Result<T> {
    let path = data.join(name);
    read_npy(&path).with_context(|| format!("reading {}", path.display()))
}

fn save<T: ndarray_npy::WriteNpyExt>(data: &Path, name: &str, array: &T) -> Result<()> {
    render_atomic(&data.join(name), |tmp| {
        write_npy(tmp, array).with_context(|| format!("writing {}", tmp.display()))
    })
}

/// Rebuilds a context's rollouts from the saved landing vertices and times.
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

fn landing_arrays(rollouts: &[Rollouts]) -> (Array3<i64>, Array3<f64>) {
    let (n, r, u) = (rollouts.len(), rollouts[0].n_rollouts, rollouts[0].n_uavs);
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

/// One context's generated data: fit rollouts, evaluation rollouts (test), the evaluated
/// selections and their simulated values.
type Generated = (Rollouts, Option<Rollouts>, Vec<Vec<usize>>, Vec<f64>);

/// Runs `dol generate`.
pub fn generate(args: &GenerateArgs) -> Result<()> {
    let config = match &args.config {
        Some(p) => toml::from_str::<ReproConfig>(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("config {}", p.display()))?,
        None => ReproConfig::default(),
    };
    config.validate()?;
    let [n_a, n_g] = match args.setting.as_slice() {
        [a, g] if *a > 0 && *g > 0 => [*a, *g],
        _ => bail!("--setting must be two positive numbers n_a,n_g"),
    };
    let world = world_for(&config, n_a, n_g)?;
    let e = &config.experiment;
    let n_tours = world.tours.len();
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    rng.set_stream(n_a as u64);
    let sizes = [e.train_contexts, e.val_contexts, e.test_contexts];
    let contexts: Vec<Vec<Context>> = sizes
        .iter()
        .map(|&n| (0..n).map(|_| Context::sample(&world, &mut rng)).collect())
        .collect();
    let mode = world.config.recharge.mode;
    let wait = world.config.recharge.max_wait_s;
    let mut outputs = Vec::new();
    for (s, ctxs) in contexts.iter().enumerate() {
        let base = (s as u64) << 20;
        let per: Vec<Generated> = ctxs
            .par_iter()
            .enumerate()
            .map(|(i, ctx)| {
                let index = base + i as u64;
                let ro = simulate(&world, ctx, e.fit_rollouts, args.seed, 2 * index)?;
                let table = RechargeTable::new(&world, &ro, mode, wait);
                let mut srng = ChaCha8Rng::seed_from_u64(args.seed ^ 0xF17);
                srng.set_stream(index);
                let mut sels: Vec<Vec<usize>> = (0..n_tours).map(|t| vec![t]).collect();
                sels.extend(
                    (0..e.fit_selections).map(|_| sample(&mut srng, n_tours, n_g).into_vec()),
                );
                let values = sels.iter().map(|x| table.expected(x)).collect();
                let eval = if s == 2 {
                    Some(simulate(
                        &world,
                        ctx,
                        e.eval_rollouts,
                        args.seed,
                        2 * index + 1,
                    )?)
                } else {
                    None
                };
                Ok((ro, eval, sels, values))
            })
            .collect::<Result<_>>()?;
        outputs.push(per);
    }
    ensure_dir(&args.data)?;
    let counts = world.count_vectors();
    let parts = counts[0].len();
    let counts_arr = Array2::from_shape_fn((n_tours, parts), |(t, p)| i64::from(counts[t][p]));
    save(&args.data, "counts.npy", &counts_arr)?;
    for (s, (ctxs, per)) in contexts.iter().zip(&outputs).enumerate() {
        let split = SPLITS[s];
        let dz = ctxs[0].features().len();
        let z = Array2::from_shape_fn((ctxs.len(), dz), |(i, j)| ctxs[i].features()[j]);
        save(&args.data, &format!("{split}_z.npy"), &z)?;
        let f = per[0].2.len();
        let sel = Array3::from_shape_fn((ctxs.len(), f, n_g), |(i, k, j)| {
            per[i].2[k].get(j).map_or(-1, |&x| x as i64)
        });
        save(&args.data, &format!("{split}_selections.npy"), &sel)?;
        let vals = Array2::from_shape_fn((ctxs.len(), f), |(i, k)| per[i].3[k]);
        save(&args.data, &format!("{split}_values.npy"), &vals)?;
        let fit_ro: Vec<Rollouts> = per.iter().map(|p| p.0.clone()).collect();
        let (v, t) = landing_arrays(&fit_ro);
        save(&args.data, &format!("{split}_landing_vertex.npy"), &v)?;
        save(&args.data, &format!("{split}_landing_time_s.npy"), &t)?;
        if s == 2 {
            let eval_ro: Vec<Rollouts> = per.iter().filter_map(|p| p.1.clone()).collect();
            let (v, t) = landing_arrays(&eval_ro);
            save(&args.data, "test_eval_landing_vertex.npy", &v)?;
            save(&args.data, "test_eval_landing_time_s.npy", &t)?;
        }
    }
    let dc = DataConfig {
        n_a,
        n_g,
        seed: args.seed,
        config,
    };
    write_atomic(
        &args.data.join("config.toml"),
        toml::to_string_pretty(&dc)?.as_bytes(),
    )?;
    println!(
        "generated {} / {} / {} contexts for n_a = {n_a}, n_g = {n_g}, seed {} in {}",
        sizes[0],
        sizes[1],
        sizes[2],
        args.seed,
        args.data.display()
    );
    Ok(())
}

/// Runs `dol fit`.
pub fn fit(args: &DataArgs) -> Result<()> {
    let (cfg, world) = read_data_config(&args.data)?;
    let family = family_of(&world)?;
    let ones = vec![1.0; family.n_params()];
    let phi = family.with_weights(&ones)?;
    let n_tours = world.tours.len() as i64;
    let mut summary = String::new();
    for split in SPLITS {
        let sel: Array3<i64> = npy(&args.data, &format!("{split}_selections.npy"))?;
        let vals: Array2<f64> = npy(&args.data, &format!("{split}_values.npy"))?;
        let (n, f, _) = sel.dim();
        if vals.dim() != (n, f) {
            bail!(
                "{split}_values.npy has shape {:?}, expected ({n}, {f})",
                vals.dim()
            );
        }
        let fits: Vec<dol_learn::Fit> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut rows = Vec::with_capacity(f);
                for k in 0..f {
                    let items: Vec<usize> = (0..sel.dim().2)
                        .map(|j| sel[[i, k, j]])
                        .filter(|&x| x >= 0)
                        .map(|x| {
                            if x >= n_tours {
                                bail!(
                                    "{split}_selections.npy: tour {x} out of range (context {i})"
                                );
                            }
                            Ok(x as usize)
                        })
                        .collect::<Result<_>>()?;
                    rows.push(phi.features(&items)?);
                }
                let values: Vec<f64> = (0..f).map(|k| vals[[i, k]]).collect();
                Ok(fit_weights(&rows, &values, cfg.config.experiment.ridge)?)
            })
            .collect::<Result<_>>()?;
        let d = family.n_params();
        let w = Array2::from_shape_fn((n, d), |(i, j)| fits[i].w[j]);
        let r2 = Array1::from_iter(fits.iter().map(|x| x.r2));
        save(&args.data, &format!("{split}_w.npy"), &w)?;
        save(&args.data, &format!("{split}_r2.npy"), &r2)?;
        let (m, sd) = mean_sd(r2.as_slice().unwrap_or(&[]));
        let _ = writeln!(summary, "{split}: {n} fits, R² {m:.3} ± {sd:.3}");
    }
    print!("{summary}");
    Ok(())
}

struct TableValue(RechargeTable);
impl SelectionValue for TableValue {
    fn value(&self, selection: &[usize]) -> f64 {
        self.0.expected(selection)
    }
}

fn tables(data: &Path, world: &World, prefix: &str) -> Result<Vec<TableValue>> {
    let v: Array3<i64> = npy(data, &format!("{prefix}_landing_vertex.npy"))?;
    let t: Array3<f64> = npy(data, &format!("{prefix}_landing_time_s.npy"))?;
    if v.dim() != t.dim() {
        bail!("{prefix}_landing_vertex.npy and {prefix}_landing_time_s.npy differ in shape");
    }
    let (mode, wait) = (world.config.recharge.mode, world.config.recharge.max_wait_s);
    (0..v.dim().0)
        .map(|c| {
            Ok(TableValue(RechargeTable::new(
                world,
                &rollouts_of(&v, &t, c, world.road.n_vertices())?,
                mode,
                wait,
            )))
        })
        .collect()
}

fn rows(a: &Array2<f64>) -> Vec<Vec<f64>> {
    a.outer_iter().map(|r| r.to_vec()).collect()
}

/// Runs `dol train`.
pub fn train_cmd(args: &TrainArgs) -> Result<()> {
    let (cfg, world) = read_data_config(&args.data)?;
    let family = family_of(&world)?;
    let z_train = rows(&npy(&args.data, "train_z.npy")?);
    let z_val = rows(&npy(&args.data, "val_z.npy")?);
    let w_train =
        rows(&npy::<Array2<f64>>(&args.data, "train_w.npy").context("run `dol fit` first")?);
    let w_val = rows(&npy(&args.data, "val_w.npy")?);
    if z_train.len() != w_train.len() || z_val.len() != w_val.len() {
        bail!("contexts and fitted weights disagree in number; rerun `dol fit`");
    }
    let (t_train, t_val) = (
        tables(&args.data, &world, "train")?,
        tables(&args.data, &world, "val")?,
    );
    let st = Standardizer::fit(&z_train);
    let ex =
        |z: &[Vec<f64>], w: &[Vec<f64>], t: &'_ [TableValue]| -> Vec<(Vec<f64>, Vec<f64>, usize)> {
            z.iter()
                .zip(w)
                .enumerate()
                .map(|(i, (z, w))| (st.apply(z), w.clone(), i.min(t.len() - 1)))
                .collect()
        };
    let (a, b) = (ex(&z_train, &w_train, &t_train), ex(&z_val, &w_val, &t_val));
    let train_ex: Vec<Example<'_>> = a
        .iter()
        .map(|(z, w, i)| Example {
            z: z.clone(),
            w_true: w.clone(),
            oracle: &t_train[*i],
        })
        .collect();
    let val_ex: Vec<Example<'_>> = b
        .iter()
        .map(|(z, w, i)| Example {
            z: z.clone(),
            w_true: w.clone(),
            oracle: &t_val[*i],
        })
        .collect();
    let mut tc = cfg.config.train.clone();
    tc.seed = cfg.seed;
    let init = Mlp::new(
        train_ex[0].z.len(),
        tc.hidden,
        family.n_params(),
        cfg.seed ^ 0x1217,
    );
    let trained = train(
        &family,
        cfg.n_g,
        args.method.method(),
        init,
        &train_ex,
        &val_ex,
        &tc,
    )?;
    let name = args.method.name();
    let saved = SavedModel {
        method: name.into(),
        standardizer: st,
        mlp: trained.model.clone(),
        best_epoch: trained.best_epoch,
    };
    write_atomic(
        &args.data.join(format!("model_{name}.json")),
        serde_json::to_string(&saved)?.as_bytes(),
    )?;
    let mut csv =
        String::from("epoch,train_regret,val_regret,train_mse,val_mse,val_value,seconds\n");
    for l in &trained.log {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            l.epoch, l.train_regret, l.val_regret, l.train_mse, l.val_mse, l.val_value, l.seconds
        );
    }
    write_atomic(&args.data.join(format!("log_{name}.csv")), csv.as_bytes())?;
    println!(
        "trained {name}: {} epochs, kept epoch {}",
        trained.log.len(),
        trained.best_epoch
    );
    Ok(())
}

#[derive(Serialize)]
struct EvalRow {
    row: String,
    mean: f64,
    sd: f64,
}

/// Runs `dol evaluate`.
pub fn evaluate(args: &DataArgs) -> Result<()> {
    let (cfg, world) = read_data_config(&args.data)?;
    let family = family_of(&world)?;
    let n_g = cfg.n_g;
    let z_test = rows(&npy(&args.data, "test_z.npy")?);
    let w_test =
        rows(&npy::<Array2<f64>>(&args.data, "test_w.npy").context("run `dol fit` first")?);
    let eval = tables(&args.data, &world, "test_eval")?;
    let fit_tables = tables(&args.data, &world, "test")?;
    if eval.len() != z_test.len() || w_test.len() != z_test.len() {
        bail!("test arrays disagree in number of contexts");
    }
    let n_tours = world.tours.len();
    let mut out_rows = Vec::new();
    for name in ["dol", "model-free", "two-stage"] {
        let path = args.data.join(format!("model_{name}.json"));
        if !path.exists() {
            continue;
        }
        let saved: SavedModel = serde_json::from_slice(
            &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
        )
        .with_context(|| format!("parsing {}", path.display()))?;
        let vals: Vec<f64> = z_test
            .iter()
            .zip(&eval)
            .map(|(z, t)| {
                Ok(t.0.expected(&decide(
                    &family,
                    n_g,
                    &saved.mlp.predict(&saved.standardizer.apply(z)),
                )?))
            })
            .collect::<Result<_>>()?;
        let (mean, sd) = mean_sd(&vals);
        out_rows.push(EvalRow {
            row: name.into(),
            mean,
            sd,
        });
    }
    if out_rows.is_empty() {
        bail!(
            "no model_*.json in {}: run `dol train --method …` first",
            args.data.display()
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xAB);
    let random: Vec<f64> = eval
        .iter()
        .map(|t| {
            (0..100)
                .map(|_| t.0.expected(&sample(&mut rng, n_tours, n_g).into_vec()))
                .sum::<f64>()
                / 100.0
        })
        .collect();
    let oracle_w: Vec<f64> = w_test
        .iter()
        .zip(&eval)
        .map(|(w, t)| Ok(t.0.expected(&decide(&family, n_g, w)?)))
        .collect::<Result<_>>()?;
    let oracle_sim: Vec<f64> = fit_tables
        .iter()
        .zip(&eval)
        .map(|(f, t)| Ok(t.0.expected(&simulator_greedy(&[&f.0], n_g)?)))
        .collect::<Result<_>>()?;
    // Context-free: the one selection best on average over the training contexts.
    let train_tables = tables(&args.data, &world, "train")?;
    let fixed = simulator_greedy(&train_tables.iter().map(|t| &t.0).collect::<Vec<_>>(), n_g)?;
    let context_free: Vec<f64> = eval.iter().map(|t| t.0.expected(&fixed)).collect();
    for (name, v) in [
        ("random", &random),
        ("context-free", &context_free),
        ("oracle: greedy on fitted w", &oracle_w),
        ("oracle: greedy on simulator", &oracle_sim),
    ] {
        let (mean, sd) = mean_sd(v);
        out_rows.push(EvalRow {
            row: name.into(),
            mean,
            sd,
        });
    }
    let mut md = format!(
        "Expected UAVs recharged on {} test contexts (fresh rollouts), n_a = {}, n_g = {n_g}, seed {}.\n\n| method | recharged |\n|---|---|\n",
        z_test.len(),
        cfg.n_a,
        cfg.seed
    );
    let mut csv = String::from("method,mean,sd\n");
    for r in &out_rows {
        let _ = writeln!(md, "| {} | {:.3} ± {:.3} |", r.row, r.mean, r.sd);
        let _ = writeln!(csv, "{},{},{}", r.row, r.mean, r.sd);
    }
    write_atomic(&args.data.join("evaluation.md"), md.as_bytes())?;
    write_atomic(&args.data.join("evaluation.csv"), csv.as_bytes())?;
    write_atomic(
        &args.data.join("evaluation.json"),
        serde_json::to_string_pretty(&out_rows)?.as_bytes(),
    )?;
    print!("{md}");
    Ok(())
}
