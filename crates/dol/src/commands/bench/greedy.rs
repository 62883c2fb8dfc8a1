//! `dol bench greedy`: lazy, plain and stochastic greedy on a feature-based objective.

use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::Args;
use dol_streams::Purpose;
use dol_submod::{Cardinality, Concave, FeatureBased, greedy, lazy_greedy, stochastic_greedy};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::args::{Repetitions, check_product, check_work, count, median};

/// Arguments of `dol bench greedy`.
#[derive(Debug, Args)]
pub struct GreedyArgs {
    /// Items.
    #[arg(long, default_value_t = 100_000, value_parser = count(1, 10_000_000))]
    items: usize,
    /// Feature dimensions.
    #[arg(long, default_value_t = 27, value_parser = count(1, 10_000))]
    dims: usize,
    /// Cardinality bound.
    #[arg(long, default_value_t = 50, value_parser = count(1, 100_000))]
    k: usize,
    /// Maximiser: lazy (default), plain greedy, or stochastic (δ = 0.01).
    #[arg(long, value_enum, default_value_t = GreedyAlgorithm::Lazy)]
    algorithm: GreedyAlgorithm,
    /// Seed of the features.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    out: Repetitions,
}

/// The greedy maximisers, for the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GreedyAlgorithm {
    /// Lazy greedy (Minoux).
    Lazy,
    /// Plain greedy.
    Greedy,
    /// Stochastic greedy (Mirzasoleiman et al.).
    Stochastic,
}

#[derive(Serialize)]
struct GreedyReport {
    bench: &'static str,
    algorithm: GreedyAlgorithm,
    items: usize,
    dims: usize,
    k: usize,
    reps: usize,
    seconds: f64,
    min_seconds: f64,
    value: f64,
    gain_evaluations: u64,
    selected: Vec<usize>,
}

pub fn run(args: &GreedyArgs) -> Result<()> {
    if args.items == 0 || args.dims == 0 || args.k == 0 || args.out.reps == 0 {
        bail!("--items, --dims, --k and --reps must be at least 1");
    }
    check_product(
        "dol bench greedy",
        &[("--items", args.items), ("--dims", args.dims)],
        200_000_000,
    )?;
    if args.k > args.items {
        bail!("--k {} exceeds --items {}", args.k, args.items);
    }
    // Plain greedy's k rounds over every item, a gain costing a dimension each (lazy greedy
    // does less, but is bounded by the same).
    check_work(
        "dol bench greedy",
        &[
            ("--reps", args.out.reps),
            ("--k", args.k),
            ("--items", args.items),
            ("--dims", args.dims),
        ],
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let x: Vec<f64> = (0..args.items * args.dims)
        .map(|_| f64::from(rng.random_range(0..=5u32)))
        .collect();
    let f = FeatureBased::new(x, args.dims, Concave::Sqrt)?;
    let card = Cardinality::new(args.items, args.k)?;
    let mut times = Vec::with_capacity(args.out.reps);
    let mut last = None;
    for rep in 0..args.out.reps {
        let start = Instant::now();
        let sel = match args.algorithm {
            GreedyAlgorithm::Lazy => lazy_greedy(&f, &card)?,
            GreedyAlgorithm::Greedy => greedy(&f, &card)?,
            GreedyAlgorithm::Stochastic => {
                let mut r = Purpose::Caller.rng(args.seed, rep as u64);
                stochastic_greedy(&f, &card, 0.01, &mut r)?
            }
        };
        times.push(start.elapsed().as_secs_f64());
        last = Some(sel);
    }
    let sel = last.context("no repetition ran")?;
    let min_seconds = times.iter().copied().fold(f64::INFINITY, f64::min);
    let report = GreedyReport {
        bench: "greedy",
        algorithm: args.algorithm,
        items: args.items,
        dims: args.dims,
        k: args.k,
        reps: args.out.reps,
        seconds: median(&mut times),
        min_seconds,
        value: sel.value,
        gain_evaluations: sel.gain_evaluations,
        selected: sel.items,
    };
    if args.out.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        outln!(
            "{:?} greedy on Σ_d √(Σ x_id), N={} D={} K={}, {} reps",
            args.algorithm,
            args.items,
            args.dims,
            args.k,
            args.out.reps
        );
        outln!(
            "  time       {:>10.3} ms (median; min {:.3} ms)",
            report.seconds * 1e3,
            report.min_seconds * 1e3
        );
        outln!("  value      {:.6}", report.value);
        outln!("  gain evals {}", report.gain_evaluations);
        let head: Vec<String> = report
            .selected
            .iter()
            .take(10)
            .map(usize::to_string)
            .collect();
        outln!("  selected   {} …", head.join(", "));
    }
    Ok(())
}
