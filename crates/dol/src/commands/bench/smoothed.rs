//! `dol bench smoothed-greedy`: one DOL training step, its samples and their gradients.

use std::sync::{Mutex, PoisonError};
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use dol_streams::Purpose;
use dol_submod::{
    Baseline, Cardinality, DecayFamily, GradSample, Layout, Regularizer, Scratch, SmoothedGreedy,
    score_function,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::args::{check_product, check_work, count, median};

/// Arguments of `dol bench smoothed-greedy`.
#[derive(Debug, Args)]
pub struct SmoothedArgs {
    /// Items (candidate tours) per instance.
    #[arg(long, default_value_t = 30, value_parser = count(1, 100_000))]
    items: usize,
    /// Parts (partitions) of the count vectors.
    #[arg(long, default_value_t = 9, value_parser = count(1, 100_000))]
    parts: usize,
    /// Cardinality bound (UGVs).
    #[arg(long, default_value_t = 3, value_parser = count(1, 10_000))]
    k: usize,
    /// Instances (contexts) per training step.
    #[arg(long, default_value_t = 40, value_parser = count(1, 10_000))]
    batch: usize,
    /// Probability that an item touches a part, its count then drawn from `1..=max-count` (the
    /// large world's tours touch 41 % of its 100 parts, with counts up to 21). Without it, every
    /// count is drawn from `0..=5`.
    #[arg(long)]
    density: Option<f64>,
    /// Largest count of a touched part, with `--density`.
    #[arg(long, default_value_t = 10, requires = "density")]
    max_count: u32,
    /// Smoothed-greedy samples per instance.
    #[arg(long, default_value_t = 10, value_parser = count(1, 10_000))]
    samples: usize,
    /// Smoothing strength ε.
    #[arg(long, default_value_t = 0.1)]
    epsilon: f64,
    /// Regulariser: entropy (softmax) or quadratic (sparsemax).
    #[arg(long, value_enum, default_value_t = Regularizer::Entropy)]
    regularizer: Regularizer,
    /// Gain layout of the objective family (auto picks by an operation-count model).
    #[arg(long, value_enum, default_value_t = Layout::Auto)]
    layout: Layout,
    /// Worker threads.
    #[arg(long, default_value_t = 1, value_parser = count(1, crate::runtime::MAX_THREADS as u64))]
    threads: usize,
    /// Timed repetitions of the step (the median is reported).
    #[arg(long, default_value_t = 200, value_parser = count(1, 100_000))]
    reps: usize,
    /// Seed of the instances and of the sampler streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// A worker thread's buffers.
struct Workspace {
    scratch: Scratch,
    samples: Vec<GradSample>,
    q: Vec<f64>,
}

/// One instance of the smoothed-greedy bench.
struct Instance {
    family: DecayFamily,
    w_hat: Vec<f64>,
    w_true: Vec<f64>,
}

#[derive(Serialize)]
struct SmoothedReport<'a> {
    bench: &'static str,
    items: usize,
    parts: usize,
    gammas: &'a [f64],
    k: usize,
    batch: usize,
    samples: usize,
    epsilon: f64,
    regularizer: &'static str,
    layout: &'static str,
    threads: usize,
    reps: usize,
    per_step_ms: f64,
    per_sample_us: f64,
    min_step_ms: f64,
    checksum: f64,
}

/// The smoothed-greedy bench's instances, sampler and per-thread buffers.
struct SmoothedBench<'a> {
    args: &'a SmoothedArgs,
    instances: Vec<Instance>,
    sampler: SmoothedGreedy,
    constraint: Cardinality,
    /// One workspace per worker thread, kept across steps, so the sampler's buffers are allocated
    /// once (rayon's `map_init` would make new ones for every split of the work).
    workspaces: Vec<Mutex<Workspace>>,
}

impl<'a> SmoothedBench<'a> {
    /// Checks the arguments and draws the instances from the seed (outside the timed region).
    fn new(args: &'a SmoothedArgs) -> Result<Self> {
        if args.items == 0 || args.parts == 0 || args.batch == 0 || args.reps == 0 {
            bail!("--items, --parts, --batch and --reps must be at least 1");
        }
        if args.samples < 2 {
            bail!("--samples must be at least 2 for the leave-one-out baseline");
        }
        if args.threads == 0 {
            bail!("--threads must be at least 1");
        }
        if args.density.is_some_and(|d| !(d > 0.0 && d <= 1.0)) || args.max_count == 0 {
            bail!("--density must lie in (0, 1] and --max-count be at least 1");
        }
        if args.k > args.items {
            bail!(
                "--k {} exceeds --items {}: a selection of {} distinct items does not exist",
                args.k,
                args.items,
                args.k
            );
        }
        // The instances' counts in memory first, then the work.
        check_product(
            "dol bench smoothed-greedy",
            &[
                ("--batch", args.batch),
                ("--items", args.items),
                ("--parts", args.parts),
            ],
            200_000_000,
        )?;
        // Each sample takes k steps over the items, a gain costing about a part each.
        check_work(
            "dol bench smoothed-greedy",
            &[
                ("--reps", args.reps),
                ("--batch", args.batch),
                ("--samples", args.samples),
                ("--k", args.k),
                ("--items", args.items),
                ("--parts", args.parts),
            ],
        )?;
        let layout = args.layout;
        let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
        let instances = (0..args.batch)
            .map(|_| {
                let counts: Vec<Vec<u32>> = (0..args.items)
                    .map(|_| {
                        (0..args.parts)
                            .map(|_| match args.density {
                                None => rng.random_range(0..=5),
                                Some(density) if rng.random_range(0.0..1.0) < density => {
                                    rng.random_range(1..=args.max_count)
                                }
                                Some(_) => 0,
                            })
                            .collect()
                    })
                    .collect();
                let family = DecayFamily::with_layout(&counts, &GAMMAS, layout)?;
                let n_params = family.n_params();
                let w_hat = (0..n_params).map(|_| rng.random_range(0.0..1.0)).collect();
                let w_true = (0..n_params).map(|_| rng.random_range(0.0..1.0)).collect();
                Ok(Instance {
                    family,
                    w_hat,
                    w_true,
                })
            })
            .collect::<Result<Vec<_>, dol_submod::Error>>()?;
        let regularizer = args.regularizer;
        let workspaces = (0..args.threads)
            .map(|_| {
                Mutex::new(Workspace {
                    scratch: Scratch::new(),
                    samples: vec![GradSample::default(); args.samples],
                    q: Vec::new(),
                })
            })
            .collect();
        Ok(Self {
            args,
            instances,
            sampler: SmoothedGreedy::new(regularizer, args.epsilon)?,
            constraint: Cardinality::new(args.items, args.k)?,
            workspaces,
        })
    }

    /// One training step: the per-instance gradients `∇_ŵ E[f(S, w_true)]`.
    fn step(&self, step_index: u64) -> Result<Vec<Vec<f64>>> {
        self.instances
            .par_iter()
            // At most four pieces per thread: an instance takes a few µs, and finer splits
            // cost more in stealing than they gain in balance (measured: 2-thread speed-up
            // 1.76-1.94× by median step, against 1.57-1.90× with rayon's default splitting).
            .with_min_len(self.args.batch.div_ceil(4 * self.args.threads))
            .enumerate()
            .map(|(b, inst)| self.gradient(step_index, b, inst))
            .collect()
    }

    /// One instance's score-function gradient, in the calling thread's workspace.
    fn gradient(&self, step_index: u64, b: usize, inst: &Instance) -> Result<Vec<f64>> {
        let slot = rayon::current_thread_index().unwrap_or(0) % self.workspaces.len();
        let mut guard = self.workspaces[slot]
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let ws = &mut *guard;
        let stream = dol_streams::pack(&[("step", step_index, 32), ("instance", b as u64, 32)])?;
        let mut rng = Purpose::Caller.rng(self.args.seed, stream);
        let f = inst.family.with_weights(&inst.w_hat)?;
        self.sampler.sample_many_with_gradient(
            &f,
            &self.constraint,
            &mut rng,
            &mut ws.scratch,
            &mut ws.samples,
        )?;
        ws.q.clear();
        ws.q.extend(ws.samples.iter().map(|s| dot(&s.features, &inst.w_true)));
        let mut grad = vec![0.0; inst.w_hat.len()];
        let scores: Vec<&[f64]> = ws
            .samples
            .iter()
            .map(|s| s.grad_ln_prob.as_slice())
            .collect();
        score_function(&ws.q, &scores, Baseline::LeaveOneOut, &mut grad)?;
        Ok(grad)
    }
}

/// The decays of the paper's family, as the trainer uses them.
pub(super) const GAMMAS: [f64; 3] = dol_experiment::pipeline::GAMMAS;

pub fn run(args: &SmoothedArgs) -> Result<()> {
    // The instances' size is checked in `SmoothedBench::new`; here the samples' gradients.
    check_product(
        "dol bench smoothed-greedy",
        &[
            ("--batch", args.batch),
            ("--samples", args.samples),
            ("3 × --parts", 3 * args.parts),
        ],
        200_000_000,
    )?;
    let bench = SmoothedBench::new(args)?;
    let (pool, _) = crate::runtime::thread_pool(Some(args.threads))?;
    let mut times = Vec::with_capacity(args.reps);
    let mut checksum = 0.0;
    pool.install(|| -> Result<()> {
        bench.step(u64::from(u32::MAX))?; // warm-up
        for rep in 0..args.reps {
            let start = Instant::now();
            let grads = bench.step(rep as u64)?;
            times.push(start.elapsed().as_secs_f64());
            checksum += grads.iter().flatten().sum::<f64>();
        }
        Ok(())
    })?;
    let min_step = times.iter().copied().fold(f64::INFINITY, f64::min);
    let per_step = median(&mut times);
    let report = SmoothedReport {
        bench: "smoothed-greedy",
        items: args.items,
        parts: args.parts,
        gammas: &GAMMAS,
        k: args.k,
        batch: args.batch,
        samples: args.samples,
        epsilon: args.epsilon,
        regularizer: args.regularizer.name(),
        layout: bench.instances[0].family.layout().name(),
        threads: args.threads,
        reps: args.reps,
        per_step_ms: per_step * 1e3,
        per_sample_us: per_step * 1e6 / (args.batch * args.samples) as f64,
        min_step_ms: min_step * 1e3,
        checksum,
    };
    if args.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        print_smoothed(&report)?;
    }
    Ok(())
}

fn print_smoothed(r: &SmoothedReport<'_>) -> Result<()> {
    outln!(
        "smoothed greedy, N={} P={} |Γ|={} K={} B={} S={} ε={} {}, {} layout, {} thread(s), {} reps",
        r.items,
        r.parts,
        r.gammas.len(),
        r.k,
        r.batch,
        r.samples,
        r.epsilon,
        r.regularizer,
        r.layout,
        r.threads,
        r.reps
    );
    outln!(
        "  per step   {:>10.3} ms (median; min {:.3} ms)",
        r.per_step_ms,
        r.min_step_ms
    );
    outln!("  per sample {:>10.3} µs", r.per_sample_us);
    outln!("  checksum   {:.12e}", r.checksum);
    Ok(())
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
