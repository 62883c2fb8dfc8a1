//! `dol reproduce`: the paper's Table I, with confidence intervals over seeds, loss curves and a
//! scenario map.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::Args;
use dol_sim::simulate;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::experiment::{
    ROWS, ReproConfig, RunResult, ci95, first_test_context, mean_sd, run_one, world_for,
};
use crate::output::{ensure_dir, write_atomic};
use crate::plot::{Curves, MapData, save_figure};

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

/// The paper's Table I (avg # UAVs recharged: DOL, two-stage, random), for comparison only.
/// Mean ± sd as the paper prints it.
type PaperCell = (f64, f64);

const PAPER: [([usize; 2], [PaperCell; 3]); 3] = [
    ([6, 3], [(5.3, 0.5), (4.6, 0.4), (2.1, 1.4)]),
    ([10, 3], [(9.2, 0.7), (8.5, 0.6), (4.5, 1.3)]),
    ([15, 4], [(14.1, 0.8), (13.2, 0.7), (7.5, 1.6)]),
];

#[derive(Serialize)]
struct Cell {
    row: String,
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

#[derive(Serialize)]
struct PaperRow {
    dol: (f64, f64),
    two_stage: (f64, f64),
    random: (f64, f64),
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

fn load(args: &ReproduceArgs) -> Result<ReproConfig> {
    let mut config = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            toml::from_str::<ReproConfig>(&text)
                .with_context(|| format!("config {}", path.display()))?
        }
        None => ReproConfig::default(),
    };
    if args.quick {
        config = config.quick();
    }
    if let Some(s) = args.seeds {
        config.experiment.seeds = s;
    }
    config.validate()?;
    Ok(config)
}

/// Runs `dol reproduce`.
pub fn run(args: &ReproduceArgs) -> Result<()> {
    let config = load(args)?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        bail!("--threads must be at least 1");
    }
    // An --out folder holding another config's results is an error, not silently mixed.
    let resolved = toml::to_string_pretty(&config)?;
    let existing = args.out.join("config.toml");
    if existing.exists() {
        let previous = std::fs::read_to_string(&existing)
            .with_context(|| format!("reading {}", existing.display()))?;
        if previous != resolved {
            bail!(
                "{} holds results of another config ({}); choose another --out or remove it",
                args.out.display(),
                existing.display()
            );
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("thread pool")?;
    let start = Instant::now();
    let e = &config.experiment;
    let total = (e.settings.len() * e.seeds) as u64;
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut results: Vec<Vec<RunResult>> = Vec::new();
    let mut worlds = Vec::new();
    pool.install(|| -> Result<()> {
        for s in &e.settings {
            let world = world_for(&config, s[0], s[1])?;
            let mut runs = Vec::new();
            for k in 0..e.seeds {
                let seed = e.first_seed + k as u64;
                bar.set_message(format!("n_a = {}, n_g = {}, seed {seed}", s[0], s[1]));
                runs.push(run_one(&config, &world, s[1], seed)?);
                bar.inc(1);
            }
            results.push(runs);
            worlds.push(world);
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();

    let tables: Vec<SettingTable> = results
        .iter()
        .map(|runs| summarise(runs, e.test_contexts))
        .collect();
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let report = Report {
        quick: args.quick,
        tables,
    };
    let info = RunInfo {
        command,
        seconds,
        threads,
    };

    // Everything computed: now write, each file atomically.
    ensure_dir(&args.out)?;
    write_atomic(
        &args.out.join("table.md"),
        markdown(&report, &info).as_bytes(),
    )?;
    write_atomic(
        &args.out.join("run.json"),
        serde_json::to_string_pretty(&info)?.as_bytes(),
    )?;
    write_atomic(&args.out.join("table.csv"), csv_text(&report).as_bytes())?;
    write_atomic(
        &args.out.join("table.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    // Every run's per-epoch log: decision loss (regret), MSE, validation value, wall time.
    let mut log_csv = String::from(
        "n_a,n_g,seed,method,epoch,train_regret,val_regret,train_mse,val_mse,val_value,seconds,kept_epoch\n",
    );
    for runs in &results {
        for r in runs {
            for (m, log) in r.logs.iter().enumerate() {
                for l in log {
                    let _ = writeln!(
                        log_csv,
                        "{},{},{},{},{},{},{},{},{},{},{},{}",
                        r.n_a,
                        r.n_g,
                        r.seed,
                        ROWS[m],
                        l.epoch,
                        l.train_regret,
                        l.val_regret,
                        l.train_mse,
                        l.val_mse,
                        l.val_value,
                        l.seconds,
                        r.best_epochs[m]
                    );
                }
            }
        }
    }
    write_atomic(&args.out.join("curves.csv"), log_csv.as_bytes())?;
    // Loss curves: the middle setting's first seed (the paper's Fig. 4 is for n_a = 10, n_g = 3).
    let pick = e.settings.iter().position(|s| *s == [10, 3]).unwrap_or(0);
    let run0 = &results[pick][0];
    save_figure(&args.out, "curves", &Curves(run0))?;
    // A scenario map: the first test context of that run, with the DOL decision.
    let world = &worlds[pick];
    let ctx = first_test_context(&config, world, run0.seed);
    let rollouts = pool.install(|| simulate(world, &ctx, e.eval_rollouts, run0.seed, 7))?;
    let data = MapData {
        world,
        context: &ctx,
        rollouts: &rollouts,
        chosen: &run0.first_test_decision,
        title: format!(
            "test scenario (n_a = {}, n_g = {}, seed {}): DOL's tours",
            run0.n_a, run0.n_g, run0.seed
        ),
    };
    save_figure(&args.out, "map", &data)?;
    write_atomic(&existing, resolved.as_bytes())?;
    print!("{}", markdown(&report, &info));
    println!(
        "wrote {}/{{table.md, table.csv, table.json, run.json, curves.csv, curves.svg, curves.png, map.svg, map.png, config.toml}} in {seconds:.1} s",
        args.out.display()
    );
    Ok(())
}

fn summarise(runs: &[RunResult], test_contexts: usize) -> SettingTable {
    let seeds = runs.len();
    let oracle_row = 6;
    let cells = ROWS
        .iter()
        .enumerate()
        .map(|(row, name)| {
            let per_seed: Vec<(f64, f64)> = runs.iter().map(|r| mean_sd(&r.values[row])).collect();
            let means: Vec<f64> = per_seed.iter().map(|p| p.0).collect();
            let (mean, sd_seeds) = mean_sd(&means);
            let nreg: Vec<f64> = runs
                .iter()
                .map(|r| {
                    let opt: f64 = r.values[oracle_row].iter().sum();
                    let got: f64 = r.values[row].iter().sum();
                    if opt > 0.0 { (opt - got) / opt } else { 0.0 }
                })
                .collect();
            Cell {
                row: (*name).to_string(),
                mean,
                sd_over_contexts: per_seed.iter().map(|p| p.1).sum::<f64>() / seeds as f64,
                ci95_over_seeds: ci95(sd_seeds, seeds),
                normalized_regret: mean_sd(&nreg).0,
            }
        })
        .collect();
    let diff = |a: usize, b: usize| {
        let d: Vec<f64> = runs
            .iter()
            .map(|r| mean_sd(&r.values[a]).0 - mean_sd(&r.values[b]).0)
            .collect();
        let (m, sd) = mean_sd(&d);
        (m, ci95(sd, seeds))
    };
    let (d, dci) = diff(0, 2);
    let (mf, mfci) = diff(1, 2);
    let (n_a, n_g) = (runs[0].n_a, runs[0].n_g);
    let paper = PAPER.iter().find(|p| p.0 == [n_a, n_g]).map(|p| PaperRow {
        dol: p.1[0],
        two_stage: p.1[1],
        random: p.1[2],
    });
    SettingTable {
        n_a,
        n_g,
        seeds,
        test_contexts,
        cells,
        dol_minus_two_stage: d,
        dol_minus_two_stage_ci95: dci,
        model_free_minus_two_stage: mf,
        model_free_minus_two_stage_ci95: mfci,
        mean_fit_r2: runs.iter().map(|r| r.mean_fit_r2).sum::<f64>() / seeds as f64,
        paper,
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
        for (i, c) in t.cells.iter().enumerate() {
            let paper = match (&t.paper, i) {
                (Some(p), 0) => format!("{:.1} ± {:.1}", p.dol.0, p.dol.1),
                (Some(p), 2) => format!("{:.1} ± {:.1}", p.two_stage.0, p.two_stage.1),
                (Some(p), 3) => format!("{:.1} ± {:.1}", p.random.0, p.random.1),
                _ => "—".into(),
            };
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

fn csv_text(report: &Report) -> String {
    let mut out = String::from(
        "n_a,n_g,method,mean,sd_over_contexts,ci95_over_seeds,normalized_regret,seeds,test_contexts\n",
    );
    for t in &report.tables {
        for c in &t.cells {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{}",
                t.n_a,
                t.n_g,
                c.row,
                c.mean,
                c.sd_over_contexts,
                c.ci95_over_seeds,
                c.normalized_regret,
                t.seeds,
                t.test_contexts
            );
        }
    }
    out
}
