//! `dol bench coverage`: the landing family's kernels (one smoothed-greedy training step of
//! samples with gradients, and one local-search decision) on the family's objective, whose
//! state keeps every item's gain, against a `WeightedCoverage` of the same covers and weights,
//! whose gains are summed afresh: the baseline, in the same command, repetitions alternated.

use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use dol_streams::Purpose;
use dol_submod::{
    Cardinality, CoverageFamily, GradSample, LinearObjective, Maximizer, Regularizer, Scratch,
    SmoothedGreedy, WeightedCoverage, maximize,
};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::args::{Repetitions, count, median};

/// Arguments of `dol bench coverage` (defaults: the large world's landing family).
#[derive(Debug, Args)]
pub struct CoverageArgs {
    /// Items (candidate tours).
    #[arg(long, default_value_t = 500, value_parser = count(1, 100_000))]
    items: usize,
    /// Elements (road vertices).
    #[arg(long, default_value_t = 2400, value_parser = count(1, 1_000_000))]
    elements: usize,
    /// Elements per cover (the vertices a tour visits).
    #[arg(long, default_value_t = 200, value_parser = count(1, 1_000_000))]
    cover: usize,
    /// Elements every cover holds (the vertices around the depot, on every tour).
    #[arg(long, default_value_t = 20, value_parser = count(0, 1_000_000))]
    hub: usize,
    /// Cardinality bound (UGVs).
    #[arg(long, default_value_t = 10, value_parser = count(1, 10_000))]
    k: usize,
    /// Instances (contexts) per training step, each with its own weights.
    #[arg(long, default_value_t = 40, value_parser = count(1, 10_000))]
    batch: usize,
    /// Smoothed-greedy samples per instance.
    #[arg(long, default_value_t = 10, value_parser = count(1, 10_000))]
    samples: usize,
    /// Smoothing strength ε.
    #[arg(long, default_value_t = 0.2)]
    epsilon: f64,
    /// Seed of the instances and of the sampler streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    out: Repetitions,
}

/// The figures of one state kind.
#[derive(Serialize)]
struct Timing {
    /// One training step over the batch (ms, median and minimum).
    step_ms: f64,
    min_step_ms: f64,
    /// One local-search decision per instance over the batch (ms, median).
    local_search_ms: f64,
    /// Σ over the batch of the samples' `ln p` and gradients, and of the decisions' values.
    checksum: f64,
}

#[derive(Serialize)]
struct CoverageReport {
    bench: &'static str,
    items: usize,
    elements: usize,
    cover: usize,
    hub: usize,
    k: usize,
    batch: usize,
    samples: usize,
    epsilon: f64,
    reps: usize,
    kept_gains: Timing,
    fresh_sums: Timing,
    step_ratio: f64,
    local_search_ratio: f64,
}

/// The bench's instances: one set of covers, one weight vector per instance.
struct Instances {
    covers: Vec<Vec<u32>>,
    weights: Vec<Vec<f64>>,
}

/// Covers of `hub` shared elements and `cover − hub` random others each, and per instance
/// weights shaped like a softmax's sums: `u⁴` for uniform `u`, scaled to 60 in all.
fn instances(args: &CoverageArgs) -> Result<Instances> {
    if args.hub > args.cover || args.cover > args.elements {
        bail!(
            "--hub ({}) ≤ --cover ({}) ≤ --elements ({}) is required",
            args.hub,
            args.cover,
            args.elements
        );
    }
    if args.k > args.items {
        bail!("--k ({}) exceeds --items ({})", args.k, args.items);
    }
    let (lo, hi) = dol_submod::EPSILON;
    if !(args.epsilon.is_finite() && (lo..=hi).contains(&args.epsilon)) {
        bail!(
            "--epsilon {} is out of range [1e-6, 1e6] (the smoothed greedy's)",
            dol_text::number(args.epsilon)
        );
    }
    crate::args::check_product(
        "dol bench coverage",
        &[("--items", args.items), ("--cover", args.cover)],
        50_000_000,
    )?;
    // Each sample's k steps update the gains of the items sharing each newly covered element;
    // the local search and the fresh-sum objective cost about as much again.
    crate::args::check_work(
        "dol bench coverage",
        &[
            ("--reps", args.out.reps),
            ("--batch", args.batch),
            ("--samples", args.samples),
            ("--k", args.k),
            ("--items", args.items),
            ("--cover", args.cover),
        ],
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let others: Vec<u32> = (args.hub as u32..args.elements as u32).collect();
    let covers = (0..args.items)
        .map(|_| {
            let mut rest = others.clone();
            rest.shuffle(&mut rng);
            let mut c: Vec<u32> = (0..args.hub as u32).collect();
            c.extend_from_slice(&rest[..args.cover - args.hub]);
            c
        })
        .collect();
    let weights = (0..args.batch)
        .map(|_| {
            let raw: Vec<f64> = (0..args.elements)
                .map(|_| rng.random::<f64>().powi(4))
                .collect();
            let scale = 60.0 / raw.iter().sum::<f64>().max(f64::MIN_POSITIVE);
            raw.into_iter().map(|v| v * scale).collect()
        })
        .collect();
    Ok(Instances { covers, weights })
}

/// One training step (the samples with gradients of every instance) and one local-search
/// decision per instance, on the objectives `objs`; returns (step s, local search s, checksum).
fn run_once<O: LinearObjective>(
    objs: &[O],
    args: &CoverageArgs,
    sampler: &SmoothedGreedy,
    rep: u64,
) -> Result<(f64, f64, f64)> {
    let card = Cardinality::new(args.items, args.k)?;
    let mut scratch = Scratch::new();
    let mut out = vec![GradSample::default(); args.samples];
    let mut checksum = 0.0;
    let start = Instant::now();
    for (b, obj) in objs.iter().enumerate() {
        let stream = dol_streams::pack(&[("repetition", rep, 32), ("instance", b as u64, 32)])?;
        let mut rng = Purpose::Caller.rng(args.seed, stream);
        sampler.sample_many_with_gradient(obj, &card, &mut rng, &mut scratch, &mut out)?;
        for s in &out {
            checksum += s.ln_prob + s.grad_ln_prob.iter().sum::<f64>();
        }
    }
    let step = start.elapsed().as_secs_f64();
    let start = Instant::now();
    for obj in objs {
        checksum += maximize(obj, &card, Maximizer::LocalSearch)?.value;
    }
    Ok((step, start.elapsed().as_secs_f64(), checksum))
}

/// Runs `dol bench coverage`.
///
/// # Errors
/// Sizes out of range.
pub fn run(args: &CoverageArgs) -> Result<()> {
    let Instances { covers, weights } = instances(args)?;
    let family = CoverageFamily::new(covers.clone(), args.elements)?;
    let fresh: Vec<WeightedCoverage> = weights
        .iter()
        .map(|w| WeightedCoverage::new(covers.clone(), w.clone()))
        .collect::<std::result::Result<_, _>>()?;
    let sampler = SmoothedGreedy::new(Regularizer::Entropy, args.epsilon)?;
    let mut kept_t = (Vec::new(), Vec::new(), 0.0);
    let mut fresh_t = (Vec::new(), Vec::new(), 0.0);
    for rep in 0..args.out.reps as u64 {
        // The family's objectives are made inside the step, as a trainer makes them.
        let kept: Vec<_> = weights
            .iter()
            .map(|w| family.with_weights(w))
            .collect::<std::result::Result<_, _>>()?;
        let (s, l, c) = run_once(&kept, args, &sampler, rep)?;
        kept_t.0.push(s);
        kept_t.1.push(l);
        kept_t.2 = c;
        let (s, l, c) = run_once(&fresh, args, &sampler, rep)?;
        fresh_t.0.push(s);
        fresh_t.1.push(l);
        fresh_t.2 = c;
    }
    let timing = |t: &mut (Vec<f64>, Vec<f64>, f64)| Timing {
        min_step_ms: t.0.iter().copied().fold(f64::INFINITY, f64::min) * 1e3,
        step_ms: median(&mut t.0) * 1e3,
        local_search_ms: median(&mut t.1) * 1e3,
        checksum: t.2,
    };
    let (kept_gains, fresh_sums) = (timing(&mut kept_t), timing(&mut fresh_t));
    let report = CoverageReport {
        bench: "coverage",
        items: args.items,
        elements: args.elements,
        cover: args.cover,
        hub: args.hub,
        k: args.k,
        batch: args.batch,
        samples: args.samples,
        epsilon: args.epsilon,
        reps: args.out.reps,
        step_ratio: kept_gains.step_ms / fresh_sums.step_ms,
        local_search_ratio: kept_gains.local_search_ms / fresh_sums.local_search_ms,
        kept_gains,
        fresh_sums,
    };
    if args.out.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        outln!(
            "coverage: N={} items over {} elements, covers of {} ({} shared), K={}, {} instances × {} samples, ε={}, {} reps alternated",
            args.items,
            args.elements,
            args.cover,
            args.hub,
            args.k,
            args.batch,
            args.samples,
            args.epsilon,
            args.out.reps
        );
        for (name, t) in [
            ("kept gains (the family)", &report.kept_gains),
            ("fresh sums (baseline)", &report.fresh_sums),
        ] {
            outln!(
                "  {name:<24} step {:>9.2} ms (min {:.2})   local search {:>9.2} ms   checksum {:.6}",
                t.step_ms,
                t.min_step_ms,
                t.local_search_ms,
                t.checksum
            );
        }
        outln!(
            "  kept / fresh: step {:.2}×, local search {:.2}×",
            report.step_ratio,
            report.local_search_ratio
        );
    }
    Ok(())
}
