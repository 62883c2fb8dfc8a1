//! `dol sweep`: DOL against two-stage as the number of training contexts grows, for one setting.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use dol_experiment::config::{self, ReproConfig, Scenario, Setting};
use dol_experiment::pipeline::{Row, run_cell};
use dol_experiment::stats::{Interval, mean_sd};
use dol_learn::Method;
use serde::Serialize;

use crate::plot::save_figure;
use crate::plot::sweep::{Point, Sweep};
use crate::runtime::{progress, report_swap, thread_pool};
use dol_experiment::store::cells::{CellRunner, CellStore, Shard};
use dol_experiment::store::folder::{self, Staged};
use dol_experiment::store::output::{write_atomic, write_csv, write_json};

/// Arguments of `dol sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// A bundled scenario.
    #[arg(long, value_enum, default_value_t = Scenario::Paper, conflicts_with = "config")]
    scenario: Scenario,
    /// An experiment config instead of a bundled scenario.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Training-set sizes (default 50,200,1000,5000; with --quick 20,40).
    #[arg(long, value_delimiter = ',')]
    sizes: Option<Vec<usize>>,
    /// The setting `n_a,n_g`.
    #[arg(long, default_value = "10,3")]
    setting: Setting,
    /// Seeds per size (default 5; with --quick 2).
    #[arg(long)]
    seeds: Option<usize>,
    /// A small version for CI (few contexts, epochs and rollouts; sizes and seeds as above
    /// unless given).
    #[arg(long)]
    quick: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder. Finished cells are kept in its `cells/` for a rerun or the shards.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Compute only the I-th of every N cells and write no tables (see `dol reproduce --shard`).
    #[arg(long)]
    shard: Option<Shard>,
    /// Print the sweep as one JSON object on stdout instead of Markdown.
    #[arg(long)]
    json: bool,
}

/// DOL − two-stage at one training-set size, paired over seeds.
#[derive(Serialize)]
struct Difference {
    train_contexts: usize,
    mean: f64,
    ci95: f64,
}

#[derive(Serialize)]
struct SweepReport {
    scenario: String,
    n_a: usize,
    n_g: usize,
    seeds: usize,
    points: Vec<Point>,
    dol_minus_two_stage: Vec<Difference>,
}

/// The methods the sweep trains.
const METHODS: [Method; 4] = [
    Method::Dol,
    Method::ModelFree,
    Method::TwoStage,
    Method::SpoPlus,
];

/// The rows the sweep shows: the paper's set-up, then the structured rows and the baselines at
/// full strength.
const SHOWN: [Row; 10] = [
    Row::Trained(Method::Dol),
    Row::Trained(Method::ModelFree),
    Row::Trained(Method::TwoStage),
    Row::Trained(Method::SpoPlus),
    Row::ContextFree,
    Row::OracleSimulator,
    Row::Landing(Method::TwoStage),
    Row::Landing(Method::Dol),
    Row::ContextFreeFull,
    Row::OracleSimulatorFull,
];

/// The sweep's config, sizes and seeds: `--quick` shrinks all three.
fn load(args: &SweepArgs) -> Result<(String, ReproConfig, Vec<usize>, usize)> {
    let (name, config) = config::named(args.config.as_deref(), args.scenario, args.quick)?;
    let sizes = args.sizes.clone().unwrap_or_else(|| {
        if args.quick {
            vec![20, 40]
        } else {
            vec![50, 200, 1000, 5000]
        }
    });
    let seeds = args.seeds.unwrap_or(if args.quick { 2 } else { 5 });
    let (lo, hi) = config::limits::CONTEXTS;
    if sizes.is_empty() || sizes.iter().any(|s| !(lo..=hi).contains(s)) {
        bail!("--sizes must list training-set sizes in [{lo}, {hi}]");
    }
    if sizes.len() > 100 {
        bail!("--sizes lists {} sizes, more than 100", sizes.len());
    }
    for (i, s) in sizes.iter().enumerate() {
        if sizes[..i].contains(s) {
            bail!("--sizes lists {s} twice (each size is run once; give it more --seeds instead)");
        }
    }
    let (lo, hi) = config::limits::SEEDS;
    if !(lo..=hi).contains(&seeds) {
        bail!("--seeds = {seeds} must be a whole number in [{lo}, {hi}]");
    }
    let mut config = config;
    config.experiment.seeds = seeds;
    config.validate()?;
    config.check_setting(args.setting)?;
    Ok((name, config, sizes, seeds))
}

/// Runs every (size, seed) cell; per size, every shown row's interval over seeds and the paired
/// DOL − two-stage difference.
fn run_sizes(
    config: &ReproConfig,
    setting: Setting,
    sizes: &[usize],
    store: &CellStore,
    runner: &mut CellRunner,
) -> Result<(Vec<Point>, Vec<Difference>)> {
    let world = setting.world(config)?;
    let seeds = config.experiment.seeds;
    let bar = progress((sizes.len() * seeds) as u64, "cells");
    let mut points = Vec::new();
    let mut diffs = Vec::new();
    for &size in sizes {
        let mut c = config.clone();
        c.experiment.train_contexts = size;
        let mut cells = Vec::new();
        for k in 0..seeds {
            let seed = c.experiment.first_seed + k as u64;
            bar.set_message(format!("{size} training contexts, seed {seed}"));
            let key = format!("{size}/seed-{seed}");
            if let Some(cell) = runner.cell(store, &key, || {
                run_cell(&c, &world, setting, seed, &METHODS)
            })? {
                cells.push(cell);
            }
            bar.inc(1);
        }
        if cells.len() < seeds {
            continue;
        }
        let means = |row: Row| -> Vec<f64> {
            cells
                .iter()
                .map(|cell| mean_sd(cell.evaluation.values(row)).0)
                .collect()
        };
        for row in SHOWN {
            let i = Interval::of(&means(row));
            points.push(Point {
                train_contexts: size,
                row,
                mean: i.mean,
                ci95_over_seeds: i.ci95,
            });
        }
        let d: Vec<f64> = means(Row::Trained(Method::Dol))
            .iter()
            .zip(means(Row::Trained(Method::TwoStage)))
            .map(|(a, b)| a - b)
            .collect();
        let i = Interval::of(&d);
        diffs.push(Difference {
            train_contexts: size,
            mean: i.mean,
            ci95: i.ci95,
        });
    }
    bar.finish_and_clear();
    Ok((points, diffs))
}

fn markdown(report: &SweepReport, sizes: &[usize]) -> String {
    let mut md = format!(
        "Average number of UAVs recharged on held-out contexts vs training-set size (scenario `{}`, n_a = {}, n_g = {}; mean over {} seeds [95 % CI]).\n\n| training contexts |",
        report.scenario, report.n_a, report.n_g, report.seeds
    );
    for r in SHOWN {
        let _ = write!(md, " {} |", r.label());
    }
    md.push_str(" DOL − two-stage |\n|---|");
    for _ in SHOWN {
        md.push_str("---|");
    }
    md.push_str("---|\n");
    for (i, &size) in sizes.iter().enumerate() {
        let _ = write!(md, "| {size} |");
        for p in &report.points[i * SHOWN.len()..(i + 1) * SHOWN.len()] {
            if p.ci95_over_seeds.is_finite() {
                let _ = write!(md, " {:.2} [± {:.2}] |", p.mean, p.ci95_over_seeds);
            } else {
                let _ = write!(md, " {:.2} (one seed) |", p.mean);
            }
        }
        let d = &report.dol_minus_two_stage[i];
        if d.ci95.is_finite() {
            let _ = writeln!(md, " {:+.3} [± {:.3}] |", d.mean, d.ci95);
        } else {
            let _ = writeln!(md, " {:+.3} (one seed) |", d.mean);
        }
    }
    md
}

/// Runs `dol sweep`.
pub fn run(args: &SweepArgs) -> Result<()> {
    let (name, config, sizes, seeds) = load(args)?;
    let (pool, _) = thread_pool(args.threads)?;
    let setting = args.setting;
    let config_text =
        folder::with_road_hashes(toml::to_string_pretty(&config)?, &config.world.road)?;
    // The folder's config: the sizes and the setting as well; a cell's: its own config and setting
    // (the size is in its key), so that adding a size to a sweep reuses the others.
    let folder_text = format!("sizes = {sizes:?}\nsetting = \"{setting}\"\n{config_text}");
    let cell_text = format!("setting = \"{setting}\"\n{config_text}");
    let store =
        CellStore::new(args.out.join(folder::CELLS), "", &cell_text).verified_by(&args.out)?;
    if let Some(shard) = args.shard {
        let _lock = folder::lock_shard(&args.out, "sweep", &folder_text)?;
        store.check_all()?;
        let mut runner = CellRunner::new(Some(shard));
        pool.install(|| run_sizes(&config, setting, &sizes, &store, &mut runner))?;
        outln!("{}", runner.summary(&args.out.join(folder::CELLS)));
        outln!(
            "run `dol sweep` with the same options and no --shard to assemble the table once every shard has finished"
        );
        return Ok(());
    }
    let staged = Staged::begin(&args.out, "sweep", &folder_text, true)?;
    store.check_all()?;
    let mut runner = CellRunner::new(None);
    let (points, diffs) =
        pool.install(|| run_sizes(&config, setting, &sizes, &store, &mut runner))?;
    crate::runtime::stage(runner.summary(&args.out.join(folder::CELLS)));
    let report = SweepReport {
        scenario: name,
        n_a: setting.n_a,
        n_g: setting.n_g,
        seeds,
        points,
        dol_minus_two_stage: diffs,
    };
    let md = markdown(&report, &sizes);
    let out = staged.dir();
    write_atomic(&out.join("sweep.md"), md.as_bytes())?;
    write_csv(&out.join("sweep.csv"), &report.points)?;
    write_json(&out.join("sweep.json"), &report)?;
    save_figure(out, "sweep", &sweep_figure(&report, &sizes))?;
    write_atomic(&out.join("config.toml"), config_text.as_bytes())?;
    report_swap(&args.out, &staged.commit()?);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    out!("{md}");
    outln!(
        "wrote {}/{{sweep.md, sweep.csv, sweep.json, sweep.svg, sweep.png, config.toml}}",
        args.out.display()
    );
    Ok(())
}

/// The figure of a sweep's report.
fn sweep_figure<'a>(report: &'a SweepReport, sizes: &'a [usize]) -> Sweep<'a> {
    Sweep {
        title: format!(
            "scenario {}: the methods against the training-set size (n_a = {}, n_g = {}, {} seed(s))",
            report.scenario, report.n_a, report.n_g, report.seeds
        ),
        sizes,
        rows: &SHOWN,
        points: &report.points,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_plot_has_integer_size_ticks_and_a_legend_clear_of_the_data() {
        for (sizes, seeds) in [
            (vec![20, 40], 2),
            (vec![50, 100, 200], 1),
            (vec![50, 200, 1000, 5000], 5),
        ] {
            let points = sizes
                .iter()
                .flat_map(|&n| {
                    SHOWN.iter().enumerate().map(move |(k, r)| Point {
                        train_contexts: n,
                        row: *r,
                        mean: 8.0 + k as f64 * 0.01,
                        ci95_over_seeds: if seeds > 1 { 0.1 } else { f64::NAN },
                    })
                })
                .collect();
            let report = SweepReport {
                scenario: "paper".into(),
                n_a: 10,
                n_g: 3,
                seeds,
                points,
                dol_minus_two_stage: Vec::new(),
            };
            let g = crate::plot::tests::render_png(&sweep_figure(&report, &sizes));
            crate::plot::tests::check("sweep", &g);
            let shown: Vec<&String> = g.x_ticks[0].iter().filter(|t| !t.is_empty()).collect();
            assert_eq!(shown.len(), sizes.len(), "{shown:?}");
            for (t, n) in shown.iter().zip(&sizes) {
                assert_eq!(**t, n.to_string());
            }
        }
    }
}
