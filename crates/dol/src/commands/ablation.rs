//! `dol ablation`: each lever of the decision-focused trainers on and off, on the same data, with
//! validation and test values side by side. Choices of default are made on the validation column;
//! the test column is reported, never chosen on.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use dol_experiment::config::{self, ReproConfig, Scenario};
use dol_experiment::pipeline::{PreparedCell, evaluate_model, train_model};
use dol_experiment::stats::{Interval, mean_sd};
use dol_learn::{GradientKind, Method, TrainConfig};
use dol_submod::{Cardinality, Regularizer, SmoothedGreedy};
use serde::Serialize;

use crate::runtime::{progress, report_swap, thread_pool};
use dol_experiment::store::folder::Staged;
use dol_experiment::store::output::{write_atomic, write_csv, write_json};

/// Arguments of `dol ablation`.
#[derive(Debug, Args)]
pub struct AblationArgs {
    /// A bundled scenario.
    #[arg(long, value_enum, default_value_t = Scenario::Paper, conflicts_with = "config")]
    scenario: Scenario,
    /// An experiment config instead of a bundled scenario.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Seeds per setting.
    #[arg(long, default_value_t = 3)]
    seeds: usize,
    /// A small version for CI.
    #[arg(long)]
    quick: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "out/ablation")]
    out: PathBuf,
}

/// What a variant sets in the training options.
#[derive(Debug, Clone, Copy)]
struct Lever {
    warm_start: bool,
    mse_weight: f64,
    samples: Option<usize>,
    epsilon_final: Option<f64>,
    exact: bool,
    epochs_factor: usize,
}

impl Lever {
    fn apply(&self, t: &mut TrainConfig) {
        t.warm_start = self.warm_start;
        t.mse_weight = self.mse_weight;
        if let Some(n) = self.samples {
            t.samples = n;
        }
        if self.epsilon_final.is_some() {
            t.epsilon_final = self.epsilon_final;
        }
        if self.exact {
            t.gradient = GradientKind::Exact;
            t.exact_max_outcomes = 4096;
        }
        t.epochs *= self.epochs_factor;
    }
}

/// Cold start and nothing else: the paper's DOL.
const COLD: Lever = Lever {
    warm_start: false,
    mse_weight: 0.0,
    samples: None,
    epsilon_final: None,
    exact: false,
    epochs_factor: 1,
};

/// The warm start alone.
const WARM: Lever = Lever {
    warm_start: true,
    ..COLD
};

/// One variant of the training options and the methods it is tried on.
struct Variant {
    name: &'static str,
    lever: Lever,
    methods: &'static [Method],
}

const DFL: &[Method] = &[
    Method::Dol,
    Method::ModelFree,
    Method::Pfyl,
    Method::SpoPlus,
];
const DOLS: &[Method] = &[Method::Dol, Method::ModelFree];

/// Every lever, on top of the config's other training options (in the bundled configs: score
/// function, 10 samples, ε = 0.2), and a control: two-stage with the epochs of its own run and a
/// warm-started method's run together.
fn variants() -> Vec<Variant> {
    let v = |name, lever, methods| Variant {
        name,
        lever,
        methods,
    };
    vec![
        v(
            "twice the epochs (a warm start's whole budget)",
            Lever {
                epochs_factor: 2,
                ..COLD
            },
            &[Method::TwoStage],
        ),
        v("cold start, no MSE term", COLD, DFL),
        v("warm start from two-stage", WARM, DFL),
        v(
            "cold start + λ = 1 MSE term",
            Lever {
                mse_weight: 1.0,
                ..COLD
            },
            DOLS,
        ),
        v(
            "warm start + λ = 1 MSE term",
            Lever {
                mse_weight: 1.0,
                ..WARM
            },
            DOLS,
        ),
        v(
            "warm start + 40 samples",
            Lever {
                samples: Some(40),
                ..WARM
            },
            DOLS,
        ),
        v(
            "warm start + ε 0.2 → 0.05 over the epochs",
            Lever {
                epsilon_final: Some(0.05),
                ..WARM
            },
            DOLS,
        ),
        v(
            "warm start + exact gradient where the support ≤ 4096",
            Lever {
                exact: true,
                ..WARM
            },
            &[Method::Dol],
        ),
    ]
}

/// One (variant, method) result over seeds.
#[derive(Debug, Clone, Serialize)]
struct AblationRow {
    n_a: usize,
    n_g: usize,
    variant: &'static str,
    method: &'static str,
    validation: f64,
    validation_ci95: f64,
    test: f64,
    test_ci95: f64,
    test_minus_two_stage: f64,
    test_minus_two_stage_ci95: f64,
}

/// The per-seed results of one (variant, method).
#[derive(Default, Clone)]
struct Seeds {
    validation: Vec<f64>,
    test: Vec<f64>,
}

fn load(args: &AblationArgs) -> Result<(String, ReproConfig)> {
    let (name, mut config) = config::named(args.config.as_deref(), args.scenario, args.quick)?;
    config.experiment.seeds = if args.quick { 1 } else { args.seeds };
    config.validate()?;
    Ok((name, config))
}

/// How often the smoothed greedy's support at the fitted weights is small enough for the exact
/// gradient: the share of a cell's validation contexts with at most 4096 outcomes, per ε.
fn support_shares(cell: &PreparedCell, n_g: usize) -> Result<Vec<(f64, f64)>> {
    let card = Cardinality::new(cell.family.n_items(), n_g)?;
    [0.2, 0.05, 0.02]
        .into_iter()
        .map(|eps| {
            let sg = SmoothedGreedy::new(Regularizer::Entropy, eps)?;
            let mut small = 0;
            for c in &cell.val {
                let f = cell.family.with_weights(&c.w_true)?;
                small += usize::from(sg.exact_expectation(&f, &card, |_, _| 0.0, 4096)?.is_some());
            }
            Ok((eps, small as f64 / cell.val.len().max(1) as f64))
        })
        .collect()
}

/// Runs `dol ablation`.
pub fn run(args: &AblationArgs) -> Result<()> {
    let (name, config) = load(args)?;
    let (pool, _) = thread_pool(args.threads)?;
    let config_text = toml::to_string_pretty(&config)?;
    let staged = Staged::begin(&args.out, "ablation", &config_text, false)?;
    let variants = variants();
    let e = &config.experiment;
    let bar = progress((e.settings.len() * e.seeds) as u64, "cells");
    let mut rows = Vec::new();
    let mut support_lines = Vec::new();
    pool.install(|| -> Result<()> {
        for setting in config.settings() {
            let world = setting.world(&config)?;
            let mut two_stage = Seeds::default();
            let mut results: Vec<Vec<Seeds>> = variants
                .iter()
                .map(|v| vec![Seeds::default(); v.methods.len()])
                .collect();
            for k in 0..e.seeds {
                let seed = e.first_seed + k as u64;
                bar.set_message(format!("{name}: {setting}, seed {seed}"));
                let cell = PreparedCell::new(&config, &world, setting, seed)?;
                if k == 0 {
                    support_lines.push((setting, support_shares(&cell, setting.n_g)?));
                }
                let family = &cell.family;
                let (ts, _) = train_model(
                    family,
                    setting.n_g,
                    Method::TwoStage,
                    cell.splits(),
                    &config,
                    seed,
                    None,
                )?;
                two_stage.validation.push(ts.val_value);
                two_stage
                    .test
                    .push(mean_sd(&evaluate_model(family, setting.n_g, &cell.test, &ts)?).0);
                for (v, out) in variants.iter().zip(&mut results) {
                    let mut c = config.clone();
                    v.lever.apply(&mut c.train);
                    for (&m, o) in v.methods.iter().zip(out.iter_mut()) {
                        let warm = c.train.warm_start.then_some(&ts);
                        let (model, _) =
                            train_model(family, setting.n_g, m, cell.splits(), &c, seed, warm)?;
                        o.validation.push(model.val_value);
                        let test = evaluate_model(family, setting.n_g, &cell.test, &model)?;
                        o.test.push(mean_sd(&test).0);
                    }
                }
                bar.inc(1);
            }
            rows.push(row(
                setting,
                "reference",
                Method::TwoStage,
                &two_stage,
                &two_stage,
            ));
            for (v, out) in variants.iter().zip(&results) {
                for (&m, o) in v.methods.iter().zip(out) {
                    rows.push(row(setting, v.name, m, o, &two_stage));
                }
            }
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let md = markdown(&name, &config, &rows, &support_lines, args.quick);
    let out = staged.dir();
    write_atomic(&out.join("ablation.md"), md.as_bytes())?;
    write_csv(&out.join("ablation.csv"), &rows)?;
    write_json(&out.join("ablation.json"), &rows)?;
    write_atomic(&out.join("config.toml"), config_text.as_bytes())?;
    report_swap(&args.out, &staged.commit()?);
    out!("{md}");
    Ok(())
}

fn row(
    setting: dol_experiment::config::Setting,
    variant: &'static str,
    method: Method,
    seeds: &Seeds,
    two_stage: &Seeds,
) -> AblationRow {
    let (v, t) = (Interval::of(&seeds.validation), Interval::of(&seeds.test));
    let d: Vec<f64> = seeds
        .test
        .iter()
        .zip(&two_stage.test)
        .map(|(a, b)| a - b)
        .collect();
    let d = Interval::of(&d);
    AblationRow {
        n_a: setting.n_a,
        n_g: setting.n_g,
        variant,
        method: method.label(),
        validation: v.mean,
        validation_ci95: v.ci95,
        test: t.mean,
        test_ci95: t.ci95,
        test_minus_two_stage: d.mean,
        test_minus_two_stage_ci95: d.ci95,
    }
}

fn markdown(
    name: &str,
    config: &ReproConfig,
    rows: &[AblationRow],
    support: &[(dol_experiment::config::Setting, Vec<(f64, f64)>)],
    quick: bool,
) -> String {
    let pm = |m: f64, h: f64| {
        if h.is_finite() {
            format!("{m:.3} [± {h:.3}]")
        } else {
            format!("{m:.3}")
        }
    };
    let mut md = format!(
        "## Ablation, scenario `{name}`{} ({} seeds, {} training contexts)\n\nMean over seeds [95 % CI] of the kept network's validation value (what choices are made on) and of the test value (fresh rollouts; reported, never chosen on); the paired test difference against two-stage. Every variant starts from the config's training options and changes only what its name says.\n\n| setting | variant | method | validation | test | test − two-stage |\n|---|---|---|---|---|---|\n",
        if quick {
            " — QUICK MODE: a smoke test"
        } else {
            ""
        },
        config.experiment.seeds,
        config.experiment.train_contexts
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| ({}, {}) | {} | {} | {} | {} | {} |",
            r.n_a,
            r.n_g,
            r.variant,
            r.method,
            pm(r.validation, r.validation_ci95),
            pm(r.test, r.test_ci95),
            if r.variant == "reference" {
                "—".into()
            } else {
                pm(r.test_minus_two_stage, r.test_minus_two_stage_ci95)
            }
        );
    }
    md.push_str("\nShare of the first seed's validation contexts whose smoothed-greedy support at the fitted weights has at most 4096 sequences (where `gradient = \"exact\"` enumerates instead of sampling):\n\n");
    for (s, shares) in support {
        let parts: Vec<String> = shares
            .iter()
            .map(|(eps, share)| format!("ε = {eps}: {:.0} %", 100.0 * share))
            .collect();
        let _ = writeln!(md, "- ({}, {}): {}", s.n_a, s.n_g, parts.join(", "));
    }
    md
}
