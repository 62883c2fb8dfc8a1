//! `dol bench fit`: the weight fit of one context, against the `nnls` crate.

use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use dol_submod::{DecayFamily, LinearObjective as _};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::smoothed::GAMMAS;
use crate::args::{check_product, check_work, count, median};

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
pub fn run(args: &FitArgs) -> Result<()> {
    check(args)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let rows = fit_rows(args, &mut rng)?;
    let (m, d) = (rows.len(), rows.first().map_or(0, Vec::len));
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
    let mut t = Timings::default();
    for _ in 0..args.reps {
        time_one(args, &rows, reference, &mut rng, &mut t)?;
    }
    let n = median(&mut t.ours) * 1e3;
    let o = reference.then(|| median(&mut t.reference) * 1e3);
    let report = FitReport {
        bench: "fit",
        rows: m,
        params: d,
        method,
        fit_ms: n,
        nnls_crate_ms: o,
        speedup: o.map(|o| o / n),
        max_relative_objective_gap: reference.then_some(t.gap),
        max_relative_kkt_residual: t.kkt,
    };
    if args.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        let against = match o {
            Some(o) => format!(
                "nnls crate {o:.2} ms: {:.1}× faster; largest relative objective gap {:.1e}",
                o / n,
                t.gap
            ),
            None => "nnls crate not run (above 2000 weights: a 560 × 7200 fit of it was still running after 10 minutes)".into(),
        };
        outln!(
            "fit of {m} rows × {d} params (median of {}): {method} {n:.2} ms, {against}; largest relative KKT residual {:.1e}",
            args.reps,
            t.kkt
        );
    }
    Ok(())
}

/// The arguments' ranges, and the memory and work they imply.
fn check(args: &FitArgs) -> Result<()> {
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
    )
}

/// The fit's rows: the decay family's features of every single tour and of `--selections`
/// random `k`-subsets, over random counts (a tour touches a part with probability `--density`,
/// with 1 to `--max-count` vertices in it).
fn fit_rows(args: &FitArgs, rng: &mut ChaCha8Rng) -> Result<Vec<Vec<f64>>> {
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
        selections.push(rand::seq::index::sample(rng, args.items, args.k).into_vec());
    }
    Ok(selections
        .iter()
        .map(|s| phi.features(s))
        .collect::<Result<_, _>>()?)
}

/// What the repetitions measured: each fit's seconds, ours and the reference's, the largest
/// relative objective gap between them, and the largest relative KKT residual of ours.
#[derive(Default)]
struct Timings {
    ours: Vec<f64>,
    reference: Vec<f64>,
    gap: f64,
    kkt: f64,
}

/// One context: random true weights and noisy values, fitted by `--method` and (with
/// `reference`) by the `nnls` crate on the augmented system.
fn time_one(
    args: &FitArgs,
    rows: &[Vec<f64>],
    reference: bool,
    rng: &mut ChaCha8Rng,
    t: &mut Timings,
) -> Result<()> {
    let d = rows.first().map_or(0, Vec::len);
    let w_true: Vec<f64> = (0..d).map(|_| rng.random_range(0.0..0.2)).collect();
    let values: Vec<f64> = rows
        .iter()
        .map(|r| {
            r.iter().zip(&w_true).map(|(a, b)| a * b).sum::<f64>() + rng.random_range(-0.3..0.3)
        })
        .collect();
    let start = Instant::now();
    let a = match args.method {
        FitMethod::Auto => dol_learn::fit_weights(rows, &values, 0.01)?,
        FitMethod::Normal => dol_learn::fit_weights_normal(rows, &values, 0.01)?,
        FitMethod::Dual => dol_learn::fit_weights_dual(rows, &values, 0.01)?,
    };
    t.ours.push(start.elapsed().as_secs_f64());
    t.kkt = t.kkt.max(kkt_residual(rows, &values, 0.01, &a.w));
    if !reference {
        return Ok(());
    }
    let start = Instant::now();
    let b = dol_learn::fit_weights_augmented(rows, &values, 0.01)?;
    t.reference.push(start.elapsed().as_secs_f64());
    let objective = |w: &[f64]| {
        rows.iter()
            .zip(&values)
            .map(|(r, f)| (r.iter().zip(w).map(|(x, y)| x * y).sum::<f64>() - f).powi(2))
            .sum::<f64>()
            + 0.01 * w.iter().map(|x| x * x).sum::<f64>()
    };
    let (oa, ob) = (objective(&a.w), objective(&b.w));
    t.gap = t.gap.max((oa - ob).abs() / ob.max(1.0));
    Ok(())
}
