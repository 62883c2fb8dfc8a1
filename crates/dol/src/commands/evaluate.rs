//! `dol evaluate`, step 4: the trained predictors and the baselines on a data folder's test
//! contexts, or a user's own weights or selections.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use clap::Args;
use dol_experiment::pipeline::{self, Model, Prepared, Row, Split, family_of};
use dol_experiment::stats::mean_sd;
use dol_submod::DecayFamily;
use ndarray::Array2;
use serde::Serialize;

use crate::runtime::{report_swap, stage};
use dol_experiment::store::data::{
    DataConfig, Shapes, read_data_config, read_landings, read_models, read_prepared, tables,
};
use dol_experiment::store::folder::DataFolder;
use dol_experiment::store::output::{write_atomic, write_csv, write_json};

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

/// One row of `evaluation.{md,csv,json}`.
#[derive(Serialize)]
struct EvalRow {
    row: String,
    mean: f64,
    sd: f64,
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
        dol_experiment::store::npy::read(path, &format!("--weights {}", path.display()))?
    } else {
        let raw: Array2<i64> = dol_experiment::store::npy::read(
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
            num = dol_experiment::store::npy::number(*v),
        );
    }
    // Sums of weights near f64's largest overflow to infinity and tie every tour; decisions
    // do not depend on the weights' scale, so a larger one is refused rather than misread.
    if let Some(((i, j), v)) = a.indexed_iter().find(|(_, v)| weights && **v > 1e100) {
        bail!(
            "--weights {}: entry [{i}, {j}] = {} exceeds 1e100, where sums of weights overflow; divide the weights by a common factor (the decisions do not change)",
            path.display(),
            dol_experiment::store::npy::number(*v)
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
pub fn run(args: &EvaluateArgs) -> Result<()> {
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
    check_inputs(&args.data, &models, test.first().map_or(0, |p| p.z.len()))?;
    let train = read_prepared(&args.data, &world, &shapes, Split::Train)?;
    let plan = pipeline::CellPlan::new(&cfg.config, &world, cfg.n_g, &train)?;
    let landing = read_landings(&args.data, world.road().n_vertices(), plan.events())?;
    let train_tables: Vec<_> = train_tables.iter().collect();
    let evaluation = pipeline::evaluate(
        &plan.evaluation(&family, &test, &train_tables, &cfg.config, cfg.seed),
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
    out_rows.extend(user_rows(args, &family, cfg.n_g, &test)?);
    let md = markdown(&out_rows, test.len(), &cfg);
    write_atomic(&folder.out().join("evaluation.md"), md.as_bytes())?;
    write_csv(&folder.out().join("evaluation.csv"), &out_rows)?;
    write_json(&folder.out().join("evaluation.json"), &out_rows)?;
    report_swap(
        &args.data,
        &folder.finish(&[
            "evaluation.md".into(),
            "evaluation.csv".into(),
            "evaluation.json".into(),
        ])?,
    );
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&out_rows)?);
    } else {
        out!("{md}");
    }
    Ok(())
}

/// Refuses a saved network whose inputs are not the test contexts' `dz` numbers.
fn check_inputs(data: &Path, models: &[Model], dz: usize) -> Result<()> {
    for m in models {
        if m.network.inputs().is_some_and(|i| i != dz) {
            bail!(
                "{} takes {} inputs, but the contexts of {} have {dz}; retrain it (`dol train --method {}`)",
                data.join(format!("model_{}.json", m.method.key()))
                    .display(),
                m.network.inputs().unwrap_or(dz),
                data.join("test_z.npy").display(),
                m.method.key()
            );
        }
    }
    Ok(())
}

/// The rows of `--weights` and `--selections`, if given.
fn user_rows(
    args: &EvaluateArgs,
    family: &DecayFamily,
    n_g: usize,
    test: &[Prepared],
) -> Result<Vec<EvalRow>> {
    let mut rows = Vec::new();
    for (path, weights) in [(&args.weights, true), (&args.selections, false)] {
        if let Some(p) = path {
            let values = user_row(p, family, n_g, test, weights)?;
            let (mean, sd) = mean_sd(&values);
            let what = if weights {
                "your weights"
            } else {
                "your selections"
            };
            let name = p
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            rows.push(EvalRow {
                row: format!("{what}: {name}"),
                mean,
                sd,
            });
        }
    }
    Ok(rows)
}

/// `evaluation.md`: the rows' means and standard deviations over the test contexts.
fn markdown(rows: &[EvalRow], n_test: usize, cfg: &DataConfig) -> String {
    let mut md = format!(
        "Expected UAVs recharged on {} test contexts (fresh rollouts), {}, seed {}: mean ± standard deviation over the test contexts.\n\n| method | recharged (mean ± sd) |\n|---|---|\n",
        n_test,
        cfg.setting(),
        cfg.seed
    );
    for r in rows {
        let _ = writeln!(md, "| {} | {:.3} ± {:.3} |", r.row, r.mean, r.sd);
    }
    md
}
