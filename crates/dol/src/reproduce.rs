//! `dol reproduce`: the paper's Table I, with confidence intervals over seeds, loss curves and a
//! scenario map.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::Args;
use dol_learn::Method;
use dol_sim::{World, simulate};
use serde::Serialize;

use crate::config::{self, ReproConfig, Setting};
use crate::output::{ensure_dir, write_atomic, write_csv};
use crate::pipeline::{self, CellResult, Row};
use crate::plot::{Curves, MapData, save_figure};
use crate::runtime::{progress, thread_pool};
use crate::stats::{ci95, mean_sd};

/// Arguments of `dol reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Experiment config (TOML; `dol config --experiment` prints the defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// A small version that finishes in seconds (for CI).
    #[arg(long)]
    quick: bool,
    /// Seeds per setting (overrides the config).
    #[arg(long)]
    seeds: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "out/reproduce")]
    out: PathBuf,
}

/// A mean ± standard deviation as the paper prints it (serialised as `[mean, sd]`).
#[derive(Debug, Clone, Copy, Serialize)]
struct MeanSd(f64, f64);

/// The paper's Table I (avg # UAVs recharged), for comparison only.
#[derive(Debug, Clone, Copy, Serialize)]
struct PaperRow {
    dol: MeanSd,
    two_stage: MeanSd,
    random: MeanSd,
}

impl PaperRow {
    /// The paper's numbers for `setting`, if it reports it.
    fn of(setting: Setting) -> Option<Self> {
        let row = |d: (f64, f64), t: (f64, f64), r: (f64, f64)| PaperRow {
            dol: MeanSd(d.0, d.1),
            two_stage: MeanSd(t.0, t.1),
            random: MeanSd(r.0, r.1),
        };
        match (setting.n_a, setting.n_g) {
            (6, 3) => Some(row((5.3, 0.5), (4.6, 0.4), (2.1, 1.4))),
            (10, 3) => Some(row((9.2, 0.7), (8.5, 0.6), (4.5, 1.3))),
            (15, 4) => Some(row((14.1, 0.8), (13.2, 0.7), (7.5, 1.6))),
            _ => None,
        }
    }

    /// The paper's figure for `row`, where it has one.
    fn cell(&self, row: Row) -> Option<MeanSd> {
        match row {
            Row::Trained(Method::Dol) => Some(self.dol),
            Row::Trained(Method::TwoStage) => Some(self.two_stage),
            Row::Random => Some(self.random),
            _ => None,
        }
    }
}

#[derive(Serialize)]
struct Cell {
    row: &'static str,
    /// Mean over seeds of the per-seed mean over test contexts.
    mean: f64,
    /// Mean over seeds of the per-seed standard deviation over test contexts.
    sd_over_contexts: f64,
    /// 95 % confidence half-width over seeds.
    ci95_over_seeds: f64,
    /// Σ (oracle − row) / Σ oracle against the simulator oracle, mean over seeds.
    normalized_regret: f64,
}

#[derive(Serialize)]
struct SettingTable {
    n_a: usize,
    n_g: usize,
    seeds: usize,
    test_contexts: usize,
    cells: Vec<Cell>,
    dol_minus_two_stage: f64,
    dol_minus_two_stage_ci95: f64,
    model_free_minus_two_stage: f64,
    model_free_minus_two_stage_ci95: f64,
    mean_fit_r2: f64,
    paper: Option<PaperRow>,
}

/// `table.json`: results only, so the same seed gives the same file whatever the thread count
/// (wall time and threads go to `run.json`).
#[derive(Serialize)]
struct Report {
    quick: bool,
    tables: Vec<SettingTable>,
}

#[derive(Serialize)]
struct RunInfo {
    command: String,
    seconds: f64,
    threads: usize,
}

/// One row of `table.csv`.
#[derive(Serialize)]
struct CsvRow {
    n_a: usize,
    n_g: usize,
    method: &'static str,
    mean: f64,
    sd_over_contexts: f64,
    ci95_over_seeds: f64,
    normalized_regret: f64,
    seeds: usize,
    test_contexts: usize,
}

/// One row of `curves.csv`: one epoch of one trainer in one cell.
#[derive(Serialize)]
struct CurveRow {
    n_a: usize,
    n_g: usize,
    seed: u64,
    method: &'static str,
    epoch: usize,
    train_regret: f64,
    val_regret: f64,
    train_mse: f64,
    val_mse: f64,
    val_value: f64,
    seconds: f64,
    kept_epoch: usize,
}

/// One setting's world and its cells (one per seed).
struct SettingRuns {
    world: World,
    cells: Vec<CellResult>,
}

fn load(args: &ReproduceArgs) -> Result<ReproConfig> {
    let mut config = config::load(args.config.as_deref(), args.quick)?;
    if let Some(s) = args.seeds {
        config.experiment.seeds = s;
    }
    config.validate()?;
    Ok(config)
}

/// Refuses an `--out` folder that holds another config's results (they would be mixed).
fn check_out_folder(out: &Path, resolved: &str) -> Result<()> {
    let existing = out.join("config.toml");
    if existing.exists() {
        let previous = std::fs::read_to_string(&existing)
            .with_context(|| format!("reading {}", existing.display()))?;
        if previous != resolved {
            bail!(
                "{} holds results of another config ({}); choose another --out or remove it",
                out.display(),
                existing.display()
            );
        }
    }
    Ok(())
}

/// Every (setting, seed) cell, one after the other, each parallel inside.
fn run_cells(config: &ReproConfig) -> Result<Vec<SettingRuns>> {
    let e = &config.experiment;
    let bar = progress((e.settings.len() * e.seeds) as u64, "runs");
    let mut runs = Vec::new();
    for setting in config.settings() {
        let world = setting.world(config)?;
        let mut cells = Vec::new();
        for k in 0..e.seeds {
            let seed = e.first_seed + k as u64;
            bar.set_message(format!("{setting}, seed {seed}"));
            cells.push(pipeline::run_cell(config, &world, setting, seed)?);
            bar.inc(1);
        }
        runs.push(SettingRuns { world, cells });
    }
    bar.finish_and_clear();
    Ok(runs)
}

/// Runs `dol reproduce`.
pub fn run(args: &ReproduceArgs) -> Result<()> {
    let config = load(args)?;
    let (pool, threads) = thread_pool(args.threads)?;
    let resolved = toml::to_string_pretty(&config)?;
    check_out_folder(&args.out, &resolved)?;
    let start = Instant::now();
    let runs = pool.install(|| run_cells(&config))?;
    let seconds = start.elapsed().as_secs_f64();
    let report = Report {
        quick: args.quick,
        tables: runs
            .iter()
            .map(|r| summarise(&r.cells, config.experiment.test_contexts))
            .collect(),
    };
    let info = RunInfo {
        command: std::env::args().collect::<Vec<_>>().join(" "),
        seconds,
        threads,
    };

    // Everything computed: now write, each file atomically, the config last.
    ensure_dir(&args.out)?;
    write_atomic(
        &args.out.join("table.md"),
        markdown(&report, &info).as_bytes(),
    )?;
    write_atomic(
        &args.out.join("run.json"),
        serde_json::to_string_pretty(&info)?.as_bytes(),
    )?;
    write_csv(&args.out.join("table.csv"), csv_rows(&report))?;
    write_atomic(
        &args.out.join("table.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_csv(&args.out.join("curves.csv"), curve_rows(&runs))?;
    pool.install(|| write_figures(&args.out, &config, &runs))?;
    write_atomic(&args.out.join("config.toml"), resolved.as_bytes())?;
    print!("{}", markdown(&report, &info));
    println!(
        "wrote {}/{{table.md, table.csv, table.json, run.json, curves.csv, curves.svg, curves.png, map.svg, map.png, config.toml}} in {seconds:.1} s",
        args.out.display()
    );
    Ok(())
}

/// The loss curves and the map of the (10, 3) setting's first seed (the paper's Fig. 4 is for
/// n_a = 10, n_g = 3), or of the first setting: the first test context with DOL's decision.
fn write_figures(out: &Path, config: &ReproConfig, runs: &[SettingRuns]) -> Result<()> {
    let Some(pick) = runs
        .iter()
        .find(|r| {
            r.cells
                .first()
                .is_some_and(|c| (c.setting.n_a, c.setting.n_g) == (10, 3))
        })
        .or_else(|| runs.first())
    else {
        return Ok(());
    };
    let Some(cell) = pick.cells.first() else {
        return Ok(());
    };
    save_figure(out, "curves", &Curves(cell))?;
    let e = &config.experiment;
    let [_, _, test] = pipeline::contexts(&pick.world, e, cell.seed);
    let Some(ctx) = test.first() else {
        return Ok(());
    };
    let rollouts = simulate(&pick.world, ctx, e.eval_rollouts, cell.seed, 7)?;
    let data = MapData {
        world: &pick.world,
        context: ctx,
        rollouts: &rollouts,
        chosen: &cell.first_test_decision,
        title: format!(
            "test scenario ({}, seed {}): DOL's tours",
            cell.setting, cell.seed
        ),
    };
    save_figure(out, "map", &data)
}

/// A row's per-seed mean over test contexts.
fn per_seed_means(cells: &[CellResult], row: Row) -> Vec<f64> {
    cells
        .iter()
        .map(|c| mean_sd(c.evaluation.values(row)).0)
        .collect()
}

/// The paired difference `a − b` over seeds, with its 95 % half-width.
fn paired(cells: &[CellResult], a: Row, b: Row) -> (f64, f64) {
    let d: Vec<f64> = per_seed_means(cells, a)
        .iter()
        .zip(per_seed_means(cells, b))
        .map(|(x, y)| x - y)
        .collect();
    let (m, sd) = mean_sd(&d);
    (m, ci95(sd, cells.len()))
}

fn summarise(cells: &[CellResult], test_contexts: usize) -> SettingTable {
    let seeds = cells.len();
    let cell_of = |row: Row| {
        let per_seed: Vec<(f64, f64)> = cells
            .iter()
            .map(|c| mean_sd(c.evaluation.values(row)))
            .collect();
        let means: Vec<f64> = per_seed.iter().map(|p| p.0).collect();
        let (mean, sd_seeds) = mean_sd(&means);
        let nreg: Vec<f64> = cells
            .iter()
            .map(|c| {
                let opt: f64 = c.evaluation.values(Row::OracleSimulator).iter().sum();
                let got: f64 = c.evaluation.values(row).iter().sum();
                if opt > 0.0 { (opt - got) / opt } else { 0.0 }
            })
            .collect();
        Cell {
            row: row.label(),
            mean,
            sd_over_contexts: per_seed.iter().map(|p| p.1).sum::<f64>() / seeds as f64,
            ci95_over_seeds: ci95(sd_seeds, seeds),
            normalized_regret: mean_sd(&nreg).0,
        }
    };
    let two_stage = Row::Trained(Method::TwoStage);
    let (d, dci) = paired(cells, Row::Trained(Method::Dol), two_stage);
    let (mf, mfci) = paired(cells, Row::Trained(Method::ModelFree), two_stage);
    let setting = cells
        .first()
        .map_or(Setting { n_a: 0, n_g: 0 }, |c| c.setting);
    SettingTable {
        n_a: setting.n_a,
        n_g: setting.n_g,
        seeds,
        test_contexts,
        cells: Row::all().into_iter().map(cell_of).collect(),
        dol_minus_two_stage: d,
        dol_minus_two_stage_ci95: dci,
        model_free_minus_two_stage: mf,
        model_free_minus_two_stage_ci95: mfci,
        mean_fit_r2: cells.iter().map(|c| c.mean_fit_r2).sum::<f64>() / seeds as f64,
        paper: PaperRow::of(setting),
    }
}

fn markdown(report: &Report, info: &RunInfo) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Average number of UAVs recharged on held-out contexts (fresh rollouts): mean ± sd over test contexts, [95 % CI of the mean over seeds]; normalised regret against the simulator oracle.\n"
    );
    for t in &report.tables {
        let _ = writeln!(
            out,
            "### n_a = {}, n_g = {} ({} seeds × {} test contexts; mean fit R² {:.3})\n",
            t.n_a, t.n_g, t.seeds, t.test_contexts, t.mean_fit_r2
        );
        let _ = writeln!(
            out,
            "| method | recharged | 95 % CI (seeds) | normalised regret | paper |"
        );
        let _ = writeln!(out, "|---|---|---|---|---|");
        for (row, c) in Row::all().into_iter().zip(&t.cells) {
            let paper = t
                .paper
                .and_then(|p| p.cell(row))
                .map_or_else(|| "—".into(), |p| format!("{:.1} ± {:.1}", p.0, p.1));
            let _ = writeln!(
                out,
                "| {} | {:.2} ± {:.2} | [{:.2}, {:.2}] | {:.3} | {} |",
                c.row,
                c.mean,
                c.sd_over_contexts,
                c.mean - c.ci95_over_seeds,
                c.mean + c.ci95_over_seeds,
                c.normalized_regret,
                paper
            );
        }
        let _ = writeln!(
            out,
            "\nPaired differences over seeds: DOL − two-stage {:+.3} [95 % CI ± {:.3}]; model-free DOL − two-stage {:+.3} [± {:.3}]. The paper's column is the paper's own numbers (their simulator), not ours.\n",
            t.dol_minus_two_stage,
            t.dol_minus_two_stage_ci95,
            t.model_free_minus_two_stage,
            t.model_free_minus_two_stage_ci95
        );
    }
    let _ = writeln!(
        out,
        "`{}` — {:.1} s on {} thread(s){}.",
        info.command,
        info.seconds,
        info.threads,
        if report.quick { ", quick mode" } else { "" }
    );
    out
}

fn csv_rows(report: &Report) -> Vec<CsvRow> {
    report
        .tables
        .iter()
        .flat_map(|t| {
            t.cells.iter().map(|c| CsvRow {
                n_a: t.n_a,
                n_g: t.n_g,
                method: c.row,
                mean: c.mean,
                sd_over_contexts: c.sd_over_contexts,
                ci95_over_seeds: c.ci95_over_seeds,
                normalized_regret: c.normalized_regret,
                seeds: t.seeds,
                test_contexts: t.test_contexts,
            })
        })
        .collect()
}

/// Every run's per-epoch log: decision loss (regret), MSE, validation value, wall time.
fn curve_rows(runs: &[SettingRuns]) -> Vec<CurveRow> {
    let mut rows = Vec::new();
    for cell in runs.iter().flat_map(|r| &r.cells) {
        for t in &cell.training {
            rows.extend(t.log.iter().map(|l| CurveRow {
                n_a: cell.setting.n_a,
                n_g: cell.setting.n_g,
                seed: cell.seed,
                method: t.method.label(),
                epoch: l.epoch,
                train_regret: l.train_regret,
                val_regret: l.val_regret,
                train_mse: l.train_mse,
                val_mse: l.val_mse,
                val_value: l.val_value,
                seconds: l.seconds,
                kept_epoch: t.best_epoch,
            }));
        }
    }
    rows
}
