//! `dol reproduce`: the paper's Table I in two scenarios — the paper's (UAV circles anywhere in the
//! area) and a clustered one (circles around a mission centre, where the context matters) — with
//! confidence intervals over seeds, loss curves, a map, and a summary with the targets.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use dol_experiment::config::{self, ReproConfig};
use dol_experiment::pipeline::{self, CellResult};
use dol_experiment::report::{self, ScenarioKind, ScenarioTables, SettingTable};
use dol_learn::Method;
use dol_sim::{World, simulate};
use serde::Serialize;

use crate::plot::{Curves, MapData, ResultPanel, ResultRow, Results, save_figure};
use crate::runtime::{progress, report_swap, thread_pool};
use dol_experiment::store::cells::{CellLog, CellRunner, CellStore, Shard};
use dol_experiment::store::folder::{self, Staged};
use dol_experiment::store::output::{ensure_dir, write_atomic, write_csv, write_json};

/// Arguments of `dol reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Experiment config (TOML; `dol config --experiment` prints the defaults). Without it, both
    /// bundled scenarios run, each into its own sub-folder.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Only this bundled scenario (into its sub-folder), instead of both.
    #[arg(long, value_enum, conflicts_with = "config")]
    scenario: Option<config::Scenario>,
    /// A small version that finishes in seconds (for CI).
    #[arg(long)]
    quick: bool,
    /// Seeds per setting (overrides the config).
    #[arg(long)]
    seeds: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder. Finished cells are kept in its `cells/`: a rerun with the same config
    /// (after a kill, or after the shards) reuses them.
    #[arg(long, default_value = "out/reproduce")]
    out: PathBuf,
    /// Compute only the I-th of every N cells into `OUT/cells` and write no tables (N processes
    /// or machines share one experiment; a run without `--shard` then assembles the tables).
    #[arg(long)]
    shard: Option<Shard>,
    /// Print the results as one JSON object on stdout (the tables and the targets) instead of
    /// Markdown, so a script can read them.
    #[arg(long)]
    json: bool,
}

/// The whole default run should take at most this long on 2 cores.
const BUDGET_S: f64 = 300.0;

/// The large world's ten seeds (`--config configs/large.toml`) should take at most this long.
const LARGE_BUDGET_S: f64 = 600.0;

/// One scenario to run: its name, its config and its sub-folder of the output folder (empty for
/// a single `--config` run).
struct Scenario {
    name: String,
    kind: ScenarioKind,
    config: ReproConfig,
    sub: PathBuf,
}

/// `table.json`: results only, so the same seed gives the same file whatever the thread count
/// (wall time and threads go to `run.json`).
#[derive(Serialize)]
struct Report<'a> {
    scenario: &'a str,
    quick: bool,
    tables: &'a [SettingTable],
}

#[derive(Serialize)]
struct RunInfo<'a> {
    command: String,
    seconds: f64,
    threads: usize,
    cells: &'a CellLog,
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
    validation: Option<f64>,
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

/// The scenarios of this run: the bundled two (or the one of `--scenario`), or the one of
/// `--config`.
fn scenarios(args: &ReproduceArgs) -> Result<Vec<Scenario>> {
    let finish = |mut config: ReproConfig| -> Result<ReproConfig> {
        if args.quick {
            config = config.quick();
        }
        if let Some(s) = args.seeds {
            config.experiment.seeds = s;
        }
        config.validate()?;
        Ok(config)
    };
    if let Some(path) = &args.config {
        let name = path
            .file_stem()
            .map_or_else(|| "custom".into(), |s| s.to_string_lossy().into_owned());
        return Ok(vec![Scenario {
            kind: ScenarioKind::of_config_named(&name),
            name,
            config: finish(config::load(Some(path), false)?)?,
            sub: PathBuf::new(),
        }]);
    }
    let bundled = match args.scenario {
        Some(s) => vec![s],
        None => config::Scenario::ALL.to_vec(),
    };
    bundled
        .into_iter()
        .map(|s| {
            Ok(Scenario {
                name: s.name().into(),
                kind: ScenarioKind::Bundled(s),
                config: finish(s.config()?)?,
                sub: PathBuf::from(s.name()),
            })
        })
        .collect()
}

/// The finished cells of a scenario: `OUT/cells/{scenario}/`.
fn store(out: &Path, scenario: &Scenario, resolved: &str) -> Result<CellStore> {
    let store = CellStore::new(
        out.join(folder::CELLS).join(&scenario.name),
        &scenario.name,
        resolved,
    )
    .verified_by(out)?;
    store.check_all()?;
    Ok(store)
}

/// Every (setting, seed) cell of a scenario: read back if finished, computed if this run's, a
/// setting's seeds concurrently (each parallel inside too, on the same pool). Returns the
/// settings whose cells are all present.
fn run_cells(
    scenario: &Scenario,
    store: &CellStore,
    runner: &mut CellRunner,
    bar: &mut crate::runtime::Progress,
) -> Result<Vec<SettingRuns>> {
    let config = &scenario.config;
    let e = &config.experiment;
    let mut runs = Vec::new();
    for setting in config.settings() {
        let world = setting.world(config)?;
        let seeds: Vec<u64> = (0..e.seeds).map(|k| e.first_seed + k as u64).collect();
        let keys: Vec<String> = seeds
            .iter()
            .map(|seed| format!("{}x{}/seed-{seed}", setting.n_a, setting.n_g))
            .collect();
        let progress = &*bar;
        let found = runner.batch(
            store,
            &keys,
            |i| {
                progress.set_message(format!("{}: {setting}, seed {}", scenario.name, seeds[i]));
                pipeline::run_cell(config, &world, setting, seeds[i], &Method::ALL)
            },
            |cell: &CellResult| {
                crate::runtime::detail(cell_line(&scenario.name, cell));
                progress.inc(1);
            },
        )?;
        // Another shard's cells are not done here, but they are passed.
        bar.inc(found.iter().filter(|c| c.is_none()).count() as u64);
        let cells = found.into_iter().flatten().collect();
        runs.push(SettingRuns { world, cells });
    }
    Ok(runs)
}

/// One line about a finished cell (`--verbose`): each row's mean over its test contexts.
fn cell_line(scenario: &str, cell: &CellResult) -> String {
    let rows: Vec<String> = cell
        .evaluation
        .rows()
        .map(|r| {
            format!(
                "{} {:.2}",
                r.label(),
                dol_experiment::stats::mean_sd(cell.evaluation.values(r)).0
            )
        })
        .collect();
    format!(
        "{scenario} {}, seed {}: {}",
        cell.setting,
        cell.seed,
        rows.join(", ")
    )
}

/// Refuses a cells folder holding the cells of a scenario this run does not have: the shards of
/// another experiment (another `--config`) sent into the same `--out`.
fn check_scenarios(cells: &Path, scenarios: &[Scenario]) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(cells) else {
        return Ok(());
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        if !scenarios.iter().any(|s| s.name == name) {
            anyhow::bail!(
                "{} holds the cells of scenario `{name}` of another config (this run's scenarios: {}); shards of one experiment must share its config: choose another --out",
                cells.display(),
                scenarios
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    Ok(())
}

/// The text the folder's config hash is taken over: every scenario's resolved config.
fn folder_config(scenarios: &[Scenario], resolved: &[String]) -> String {
    scenarios
        .iter()
        .zip(resolved)
        .map(|(s, r)| format!("# scenario {}\n{r}\n", s.name))
        .collect()
}

/// Runs `dol reproduce`.
pub fn run(args: &ReproduceArgs) -> Result<()> {
    let plan = Plan::of(args)?;
    let (pool, threads) = thread_pool(args.threads)?;
    match args.shard {
        Some(shard) => run_shard(args, &plan, shard, &pool),
        None => run_all(args, &plan, &pool, threads),
    }
}

/// What a run computes: its scenarios, each one's resolved config (with the road CSVs' hashes),
/// the folder's config text and the number of cells.
struct Plan {
    scenarios: Vec<Scenario>,
    resolved: Vec<String>,
    text: String,
    total: usize,
}

impl Plan {
    fn of(args: &ReproduceArgs) -> Result<Self> {
        let scenarios = scenarios(args)?;
        let resolved: Vec<String> = scenarios
            .iter()
            .map(|s| {
                let text = toml::to_string_pretty(&s.config)?;
                Ok(folder::with_road_hashes(text, &s.config.world.road)?)
            })
            .collect::<Result<_>>()?;
        let text = folder_config(&scenarios, &resolved);
        let total = scenarios
            .iter()
            .map(|s| s.config.experiment.settings.len() * s.config.experiment.seeds)
            .sum();
        Ok(Self {
            scenarios,
            resolved,
            text,
            total,
        })
    }

    /// Every scenario's cells, computed or read back, with the seconds each scenario took.
    fn cells(
        &self,
        out: &Path,
        runner: &mut CellRunner,
        pool: &rayon::ThreadPool,
    ) -> Result<Vec<(Vec<SettingRuns>, f64)>> {
        let mut bar = progress(self.total as u64, "cells");
        let mut all = Vec::new();
        for (scenario, r) in self.scenarios.iter().zip(&self.resolved) {
            let began = Instant::now();
            let runs =
                pool.install(|| run_cells(scenario, &store(out, scenario, r)?, runner, &mut bar))?;
            all.push((runs, began.elapsed().as_secs_f64()));
        }
        bar.finish_and_clear();
        Ok(all)
    }
}

/// `--shard I/N`: this shard's cells only, no tables.
fn run_shard(
    args: &ReproduceArgs,
    plan: &Plan,
    shard: Shard,
    pool: &rayon::ThreadPool,
) -> Result<()> {
    let cells = args.out.join(folder::CELLS);
    let _lock = folder::lock_shard(&args.out, "reproduce", &plan.text)?;
    check_scenarios(&cells, &plan.scenarios)?;
    let mut runner = CellRunner::new(Some(shard));
    plan.cells(&args.out, &mut runner, pool)?;
    outln!("{}", runner.summary(&cells));
    outln!(
        "run `dol reproduce` with the same options and no --shard to assemble the tables once every shard has finished"
    );
    Ok(())
}

/// The whole run: every cell, each scenario's tables and figures, the summary and its targets,
/// written into a staging folder and swapped in.
fn run_all(
    args: &ReproduceArgs,
    plan: &Plan,
    pool: &rayon::ThreadPool,
    threads: usize,
) -> Result<()> {
    let cells = args.out.join(folder::CELLS);
    let staged = Staged::begin(&args.out, "reproduce", &plan.text, true)?;
    check_scenarios(&cells, &plan.scenarios)?;
    let start = Instant::now();
    let mut runner = CellRunner::new(None);
    let all_runs = plan.cells(&args.out, &mut runner, pool)?;
    crate::runtime::stage(runner.summary(&cells));
    let mut all_tables = Vec::new();
    for ((scenario, resolved), (runs, seconds)) in
        plan.scenarios.iter().zip(&plan.resolved).zip(&all_runs)
    {
        let tables = tables_of(scenario, runs);
        let info = RunInfo {
            command: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join(" "),
            seconds: *seconds,
            threads,
            cells: &runner.log,
        };
        let out = staged.dir().join(&scenario.sub);
        pool.install(|| {
            write_scenario(scenario, &out, runs, &tables, &info, resolved, args.quick)
        })?;
        all_tables.push(tables);
    }
    let seconds = start.elapsed().as_secs_f64();
    let named: Vec<ScenarioTables<'_>> = plan
        .scenarios
        .iter()
        .zip(&all_tables)
        .map(|(s, t)| ScenarioTables {
            name: &s.name,
            kind: s.kind,
            tables: t,
        })
        .collect();
    let large = named.iter().any(|s| s.kind == report::ScenarioKind::Large);
    let budget = if large { LARGE_BUDGET_S } else { BUDGET_S };
    let targets = report::targets(&named, seconds, budget);
    let summary = report::summary_markdown(&named, &targets, args.quick);
    if args.config.is_none() {
        write_atomic(&staged.dir().join("summary.md"), summary.as_bytes())?;
        write_json(&staged.dir().join("summary.json"), &targets)?;
    }
    report_swap(&args.out, &staged.commit()?);
    if args.json {
        let scenarios: Vec<serde_json::Value> = named
            .iter()
            .map(|s| serde_json::json!({ "scenario": s.name, "tables": s.tables }))
            .collect();
        outln!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "out": args.out,
                "quick": args.quick,
                "seconds": seconds,
                "threads": threads,
                "scenarios": scenarios,
                "targets": targets,
            }))?
        );
    } else {
        out!("{summary}");
        outln!(
            "wrote {} in {seconds:.1} s on {threads} thread(s)",
            args.out.display()
        );
    }
    Ok(())
}

/// One scenario's tables, a setting each, with how its full-strength rows decide.
fn tables_of(scenario: &Scenario, runs: &[SettingRuns]) -> Vec<SettingTable> {
    let c = &scenario.config;
    runs.iter()
        .map(|r| {
            let maximizer = c
                .experiment
                .decide
                .maximizer(r.world.tours().len(), r.world.config().recharge.n_ugvs)
                .ok()
                .map(dol_submod::Maximizer::label);
            report::summarise(
                &r.cells,
                c.experiment.test_contexts,
                scenario.kind != ScenarioKind::Bundled(config::Scenario::Clustered),
                maximizer,
            )
        })
        .collect()
}

/// A scenario's files: tables (Markdown, CSV, JSON), the run's info, the per-epoch curves, the
/// figures, and the resolved config last.
fn write_scenario(
    scenario: &Scenario,
    out: &Path,
    runs: &[SettingRuns],
    tables: &[SettingTable],
    info: &RunInfo<'_>,
    resolved: &str,
    quick: bool,
) -> Result<()> {
    let report = Report {
        scenario: &scenario.name,
        quick,
        tables,
    };
    let mut md = report::markdown(&scenario.name, tables, quick);
    md.push_str(&format!(
        "`{}` — {:.1} s on {} thread(s).\n",
        info.command, info.seconds, info.threads
    ));
    ensure_dir(out)?;
    write_atomic(&out.join("table.md"), md.as_bytes())?;
    write_json(&out.join("run.json"), info)?;
    write_csv(&out.join("table.csv"), csv_rows(tables))?;
    write_json(&out.join("table.json"), &report)?;
    write_csv(&out.join("curves.csv"), curve_rows(runs))?;
    write_figures(out, &scenario.config, runs)?;
    write_results_chart(out, &scenario.name, tables, quick)?;
    write_atomic(&out.join("config.toml"), resolved.as_bytes())?;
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
    save_figure(out, "map", &data)?;
    Ok(())
}

/// The main result as a dot-and-whisker chart: per setting, every row's mean over seeds with its
/// 95 % interval, and the paper's numbers beside ours where it reports the row (paper scenario).
fn write_results_chart(out: &Path, name: &str, tables: &[SettingTable], quick: bool) -> Result<()> {
    let panels = tables
        .iter()
        .map(|t| ResultPanel {
            title: format!("n_a = {}, n_g = {} ({} seeds)", t.n_a, t.n_g, t.seeds),
            rows: t
                .cells
                .iter()
                .map(|c| ResultRow {
                    label: c.row.into(),
                    mean: c.mean,
                    ci95: c.ci95_over_seeds,
                    paper: t.paper.as_ref().and_then(|p| p.of_row(c.kind)),
                    learned: c.kind.is_learned(),
                    full_strength: c.kind.is_full_strength(),
                })
                .collect(),
        })
        .collect();
    let title = format!(
        "{}scenario {name}: UAVs recharged on held-out contexts, every method, per setting",
        if quick {
            "SMOKE TEST (--quick), not results — "
        } else {
            ""
        }
    );
    save_figure(out, "results", &Results { title, panels })?;
    Ok(())
}

fn csv_rows(tables: &[SettingTable]) -> Vec<CsvRow> {
    tables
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
                validation: c.validation,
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
                method: t.label(),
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
