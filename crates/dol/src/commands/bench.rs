//! `dol bench …`: timings of the kernels behind the performance targets.
//!
//! Each bench builds its random instance from a fixed seed outside the timed region, repeats the
//! timed work, and reports the median. Results do not depend on the thread count (each instance has
//! its own random stream), and a checksum of the outputs is printed so two runs can be compared.

use std::sync::{Mutex, PoisonError};
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::{Args, Subcommand};
use dol_sim::{Context, World, WorldConfig, simulate};
use dol_streams::Purpose;
use dol_submod::{
    Baseline, Cardinality, Concave, DecayFamily, FeatureBased, GradSample, Layout,
    LinearObjective as _, Regularizer, Scratch, SmoothedGreedy, greedy, lazy_greedy,
    score_function, stochastic_greedy,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::args::{ModelArg, Repetitions, check_product, check_work, count, median};

/// The benches.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// One DOL training step: for each of B instances, S smoothed-greedy samples with ∇_w ln p,
    /// Q = f(S, w_true) and the leave-one-out score-function gradient.
    SmoothedGreedy(SmoothedArgs),
    /// Greedy maximisation of Σ_d √(Σ_{i∈S} x_id) over integer features 0..=5.
    Greedy(GreedyArgs),
    /// Monte Carlo rollouts of one scenario: rollouts per second.
    Simulate(BenchSimArgs),
    /// The weight fit of one context on the decay family's rows (single tours and random
    /// `k`-subsets): the fit `dol` uses (the normal-equations active set, or the dual Newton
    /// method for more weights than rows) against the `nnls` crate on the augmented system, in the
    /// same command, with the optimality (KKT) residual of the answer.
    Fit(FitArgs),
    /// The landing family's smoothed-greedy step and local search: the family's objective
    /// (every item's gain kept in its state) against a weighted coverage of the same covers
    /// and weights (gains summed afresh), in the same command.
    Coverage(super::bench_coverage::CoverageArgs),
}

/// Arguments of `dol bench fit` (defaults: the large world's contexts).
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Candidate tours.
    #[arg(long, default_value_t = 500, value_parser = count(1, 100_000))]
    items: usize,
    /// Parts (3 parameters each).
    #[arg(long, default_value_t = 100, value_parser = count(1, 100_000))]
    parts: usize,
    /// Random selections besides the single tours.
    #[arg(long, default_value_t = 60, value_parser = count(0, 100_000))]
    selections: usize,
    /// Tours per selection.
    #[arg(long, default_value_t = 10, value_parser = count(1, 10_000))]
    k: usize,
    /// Probability that a tour touches a part.
    #[arg(long, default_value_t = 0.2)]
    density: f64,
    /// Largest count of a touched part (1: a per-vertex family, one part per vertex).
    #[arg(long, default_value_t = 6)]
    max_count: u32,
    /// The method timed: the one `dol` picks (auto), or one forced.
    #[arg(long, value_enum, default_value_t = FitMethod::Auto)]
    method: FitMethod,
    /// Contexts (other values each).
    #[arg(long, default_value_t = 5, value_parser = count(1, 100_000))]
    reps: usize,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct FitReport {
    bench: &'static str,
    rows: usize,
    params: usize,
    method: &'static str,
    fit_ms: f64,
    /// `None` above 2000 weights, where the `nnls` crate is too slow to run (a 560 × 7200 fit was
    /// still running after 10 minutes).
    nnls_crate_ms: Option<f64>,
    speedup: Option<f64>,
    max_relative_objective_gap: Option<f64>,
    /// The largest violation of the optimality conditions, relative to `‖Φᵀf‖∞`.
    max_relative_kkt_residual: f64,
}

/// The largest violation of `g_j ≥ 0` and `g_j w_j = 0` for `g = Φᵀ(Φw − f) + ξ w` (half the
/// gradient of the fit's objective), relative to `‖Φᵀ f‖∞`.
fn kkt_residual(rows: &[Vec<f64>], values: &[f64], xi: f64, w: &[f64]) -> f64 {
    let d = w.len();
    let mut g: Vec<f64> = w.iter().map(|x| xi * x).collect();
    let mut scale = vec![0.0; d];
    for (r, &f) in rows.iter().zip(values) {
        let res = r.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() - f;
        for ((gj, sj), &a) in g.iter_mut().zip(scale.iter_mut()).zip(r) {
            *gj += a * res;
            *sj += a * f;
        }
    }
    let norm = scale
        .iter()
        .map(|x: &f64| x.abs())
        .fold(f64::MIN_POSITIVE, f64::max);
    g.iter()
        .zip(w)
        .map(|(&gj, &wj)| if wj > 0.0 { gj.abs() } else { (-gj).max(0.0) })
        .fold(0.0, f64::max)
        / norm
}

/// The fits of `dol bench fit --method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FitMethod {
    /// What `dol` uses at this size.
    Auto,
    /// The active set on the normal equations.
    Normal,
    /// Semismooth Newton on the dual.
    Dual,
}

/// `dol bench fit`.
fn fit_bench(args: &FitArgs) -> Result<()> {
    if args.items == 0 || args.parts == 0 || args.k == 0 || args.k > args.items || args.reps == 0 {
        bail!("--items, --parts, --k (at most --items) and --reps must be at least 1");
    }
    if !(args.density > 0.0 && args.density <= 1.0) || args.max_count == 0 {
        bail!("--density must lie in (0, 1] and --max-count be at least 1");
    }
    check_product(
        "dol bench fit",
        &[
            ("(--items + --selections)", args.items + args.selections),
            ("3 × --parts", 3 * args.parts),
        ],
        50_000_000,
    )?;
    if args.items.saturating_mul(args.parts) > 50_000_000 {
        bail!("--items × --parts above 5·10⁷: the bench's dense rows would not fit in memory");
    }
    // The fit's normal equations: rows × parameters² per context, twice (dol's and nnls').
    check_work(
        "dol bench fit",
        &[
            ("2 × --reps", 2 * args.reps),
            ("(--items + --selections)", args.items + args.selections),
            ("3 × --parts", 3 * args.parts),
            ("3 × --parts", 3 * args.parts),
        ],
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // A tour touches a few parts (one in five by default), with 1–6 vertices in each.
    let counts: Vec<Vec<u32>> = (0..args.items)
        .map(|_| {
            (0..args.parts)
                .map(|_| {
                    if rng.random_range(0.0..1.0) < args.density {
                        rng.random_range(1..=args.max_count)
                    } else {
                        0
                    }
                })
                .collect()
        })
        .collect();
    let family = DecayFamily::new(&counts, &GAMMAS)?;
    let ones = vec![1.0; family.n_params()];
    let phi = family.with_weights(&ones)?;
    let mut selections: Vec<Vec<usize>> = (0..args.items).map(|u| vec![u]).collect();
    for _ in 0..args.selections {
        selections.push(rand::seq::index::sample(&mut rng, args.items, args.k).into_vec());
    }
    let rows: Vec<Vec<f64>> = selections
        .iter()
        .map(|s| phi.features(s))
        .collect::<Result<_, _>>()?;
    let (m, d) = (rows.len(), family.n_params());
    // Lawson–Hanson takes one least-squares solve per weight that enters: at thousands of weights
    // it does not finish in a bench's time.
    let reference = d <= 2000;
    let method = match args.method {
        FitMethod::Normal => "normal equations",
        FitMethod::Dual => "dual Newton",
        FitMethod::Auto if d < dol_learn::NORMAL_EQUATIONS_FROM => "nnls crate",
        FitMethod::Auto if d > m => "dual Newton",
        FitMethod::Auto => "normal equations",
    };
    let (mut new_t, mut old_t, mut gap, mut kkt) = (Vec::new(), Vec::new(), 0.0f64, 0.0f64);
    for _ in 0..args.reps {
        let w_true: Vec<f64> = (0..family.n_params())
            .map(|_| rng.random_range(0.0..0.2))
            .collect();
        let values: Vec<f64> = rows
            .iter()
            .map(|r| {
                r.iter().zip(&w_true).map(|(a, b)| a * b).sum::<f64>() + rng.random_range(-0.3..0.3)
            })
            .collect();
        let t = Instant::now();
        let a = match args.method {
            FitMethod::Auto => dol_learn::fit_weights(&rows, &values, 0.01)?,
            FitMethod::Normal => dol_learn::fit_weights_normal(&rows, &values, 0.01)?,
            FitMethod::Dual => dol_learn::fit_weights_dual(&rows, &values, 0.01)?,
        };
        new_t.push(t.elapsed().as_secs_f64());
        kkt = kkt.max(kkt_residual(&rows, &values, 0.01, &a.w));
        if !reference {
            continue;
        }
        let t = Instant::now();
        let b = dol_learn::fit_weights_augmented(&rows, &values, 0.01)?;
        old_t.push(t.elapsed().as_secs_f64());
        let objective = |w: &[f64]| {
            rows.iter()
                .zip(&values)
                .map(|(r, f)| (r.iter().zip(w).map(|(x, y)| x * y).sum::<f64>() - f).powi(2))
                .sum::<f64>()
                + 0.01 * w.iter().map(|x| x * x).sum::<f64>()
        };
        let (oa, ob) = (objective(&a.w), objective(&b.w));
        gap = gap.max((oa - ob).abs() / ob.max(1.0));
    }
    let n = median(&mut new_t) * 1e3;
    let o = reference.then(|| median(&mut old_t) * 1e3);
    let report = FitReport {
        bench: "fit",
        rows: m,
        params: d,
        method,
        fit_ms: n,
        nnls_crate_ms: o,
        speedup: o.map(|o| o / n),
        max_relative_objective_gap: reference.then_some(gap),
        max_relative_kkt_residual: kkt,
    };
    if args.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        let against = match o {
            Some(o) => format!(
                "nnls crate {o:.2} ms: {:.1}× faster; largest relative objective gap {gap:.1e}",
                o / n
            ),
            None => "nnls crate not run (above 2000 weights: a 560 × 7200 fit of it was still running after 10 minutes)".into(),
        };
        outln!(
            "fit of {m} rows × {d} params (median of {}): {method} {n:.2} ms, {against}; largest relative KKT residual {kkt:.1e}",
            args.reps
        );
    }
    Ok(())
}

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
    #[arg(long, value_enum, default_value_t = Reg::Entropy)]
    regularizer: Reg,
    /// Gain layout of the objective family (auto picks by an operation-count model).
    #[arg(long, value_enum, default_value_t = LayoutArg::Auto)]
    layout: LayoutArg,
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

/// The regularisers, for the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Reg {
    /// Entropy: softmax.
    Entropy,
    /// Quadratic: sparsemax.
    Quadratic,
}

/// The gain layouts of `DecayFamily`, for the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LayoutArg {
    /// Chosen by the operation-count model.
    Auto,
    /// Sparse counts.
    Sparse,
    /// Dense basis table.
    Dense,
    /// Per-part tables indexed by count.
    Lookup,
}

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
    #[arg(long, value_enum, default_value_t = Algo::Lazy)]
    algorithm: Algo,
    /// Seed of the features.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    out: Repetitions,
}

/// The greedy maximisers, for the command line.
#[derive(Debug, Clone, Copy, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// Lazy greedy (Minoux).
    Lazy,
    /// Plain greedy.
    Greedy,
    /// Stochastic greedy (Mirzasoleiman et al.).
    Stochastic,
}

/// Runs one bench.
pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::SmoothedGreedy(args) => smoothed(&args),
        BenchCommand::Greedy(args) => greedy_bench(&args),
        BenchCommand::Simulate(args) => run_bench_simulate(&args),
        BenchCommand::Fit(args) => fit_bench(&args),
        BenchCommand::Coverage(args) => super::bench_coverage::run(&args),
    }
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
    regularizer: Reg,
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
        check_product(
            "dol bench smoothed-greedy",
            &[
                ("--batch", args.batch),
                ("--items", args.items),
                ("--parts", args.parts),
            ],
            200_000_000,
        )?;
        let layout = match args.layout {
            LayoutArg::Auto => Layout::Auto,
            LayoutArg::Sparse => Layout::Sparse,
            LayoutArg::Dense => Layout::Dense,
            LayoutArg::Lookup => Layout::Lookup,
        };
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
        let regularizer = match args.regularizer {
            Reg::Entropy => Regularizer::Entropy,
            Reg::Quadratic => Regularizer::Quadratic,
        };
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
const GAMMAS: [f64; 3] = dol_experiment::pipeline::GAMMAS;

fn smoothed(args: &SmoothedArgs) -> Result<()> {
    check_product(
        "dol bench smoothed-greedy",
        &[
            ("--batch", args.batch),
            ("--items", args.items),
            ("--parts", args.parts),
        ],
        200_000_000,
    )?;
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
        regularizer: args.regularizer,
        layout: match bench.instances[0].family.layout() {
            Layout::Sparse => "sparse",
            Layout::Dense => "dense",
            Layout::Lookup => "lookup",
            Layout::Auto => "auto",
        },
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
        "smoothed greedy, N={} P={} |Γ|={} K={} B={} S={} ε={} {:?}, {} layout, {} thread(s), {} reps",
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

#[derive(Serialize)]
struct GreedyReport {
    bench: &'static str,
    algorithm: Algo,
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

fn greedy_bench(args: &GreedyArgs) -> Result<()> {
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
            Algo::Lazy => lazy_greedy(&f, &card)?,
            Algo::Greedy => greedy(&f, &card)?,
            Algo::Stochastic => {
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

/// Arguments of `dol bench simulate`.
#[derive(Debug, Args)]
pub struct BenchSimArgs {
    /// UAVs per rollout.
    #[arg(long, default_value_t = 10, value_parser = crate::args::count(1, 10_000))]
    uavs: usize,
    /// Rollouts per repetition.
    #[arg(long, default_value_t = 2000, value_parser = crate::args::count(1, 100_000))]
    rollouts: usize,
    /// Energy model.
    #[arg(long, value_enum, default_value_t = ModelArg::Sorbelli)]
    model: ModelArg,
    /// Worker threads.
    #[arg(long, default_value_t = 1, value_parser = crate::args::count(1, crate::runtime::MAX_THREADS as u64))]
    threads: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    out: crate::args::Repetitions,
}

#[derive(Serialize)]
struct BenchSimReport {
    bench: &'static str,
    uavs: usize,
    rollouts: usize,
    model: ModelArg,
    threads: usize,
    reps: usize,
    seconds: f64,
    rollouts_per_s: f64,
    legs_per_rollout: f64,
}

/// Runs `dol bench simulate`.
pub fn run_bench_simulate(args: &BenchSimArgs) -> Result<()> {
    if args.uavs == 0 || args.rollouts == 0 || args.out.reps == 0 || args.threads == 0 {
        bail!("--uavs, --rollouts, --reps and --threads must be at least 1");
    }
    let landings = args.uavs as u128 * args.rollouts as u128;
    if landings > dol_sim::config::limits::LANDINGS {
        bail!(
            "--uavs {} × --rollouts {} are {} landings, more than the {} one simulation may hold (about {:.1} GB)",
            args.uavs,
            args.rollouts,
            landings,
            dol_sim::config::limits::LANDINGS,
            dol_sim::config::limits::LANDINGS as f64 * 64e-9
        );
    }
    // About 60 legs a UAV, each a few steps of the energy model.
    check_work(
        "dol bench simulate",
        &[
            ("--reps", args.out.reps),
            ("--uavs", args.uavs),
            ("--rollouts", args.rollouts),
            ("60 legs", 60),
        ],
    )?;
    let mut cfg = WorldConfig::default();
    cfg.uav.n_uavs = args.uavs;
    cfg.energy.model = match args.model {
        ModelArg::Sorbelli => dol_sim::EnergyModelKind::Sorbelli,
        ModelArg::Polynomial => dol_sim::EnergyModelKind::Polynomial,
    };
    let world = World::new(&cfg)?;
    let context = Context::sample(&world, &mut ChaCha8Rng::seed_from_u64(args.seed));
    let (pool, _) = crate::runtime::thread_pool(Some(args.threads))?;
    let mut times = Vec::with_capacity(args.out.reps);
    let mut legs = 0.0;
    pool.install(|| -> Result<()> {
        for rep in 0..args.out.reps {
            let start = Instant::now();
            let r = simulate(&world, &context, args.rollouts, args.seed, rep as u64)?;
            times.push(start.elapsed().as_secs_f64());
            legs = r.landings.iter().map(|l| l.legs as f64).sum::<f64>() / args.rollouts as f64;
        }
        Ok(())
    })?;
    times.sort_by(f64::total_cmp);
    let seconds = times[times.len() / 2];
    let report = BenchSimReport {
        bench: "simulate",
        uavs: args.uavs,
        rollouts: args.rollouts,
        model: args.model,
        threads: args.threads,
        reps: args.out.reps,
        seconds,
        rollouts_per_s: args.rollouts as f64 / seconds,
        legs_per_rollout: legs,
    };
    if args.out.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        outln!(
            "simulate: {} UAVs, {} rollouts, {:?} model, {} thread(s): {:.1} ms → {:.0} rollouts/s ({:.0} legs per rollout)",
            args.uavs,
            args.rollouts,
            args.model,
            args.threads,
            seconds * 1e3,
            report.rollouts_per_s,
            legs
        );
    }
    Ok(())
}
