//! `dol sweep`: DOL against two-stage as the number of training contexts grows, for one setting.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context as _, Result, anyhow, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;

use crate::experiment::{ROWS, ReproConfig, ci95, mean_sd, run_one, world_for};
use crate::output::{ensure_dir, write_atomic};
use crate::plot::{Figure, PALETTE, draw_legend, save_figure};

/// Arguments of `dol sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Experiment config (TOML; `dol config --experiment` prints the defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Training-set sizes.
    #[arg(long, value_delimiter = ',', default_value = "50,100,200,500,1000")]
    sizes: Vec<usize>,
    /// The setting `n_a,n_g`.
    #[arg(long, value_delimiter = ',', default_value = "10,3")]
    setting: Vec<usize>,
    /// Seeds per size.
    #[arg(long, default_value_t = 5)]
    seeds: usize,
    /// A small version for CI (sizes 20 and 40, 2 seeds, few epochs and rollouts).
    #[arg(long)]
    quick: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
}

#[derive(Serialize)]
struct Point {
    train_contexts: usize,
    row: String,
    mean: f64,
    ci95_over_seeds: f64,
}

#[derive(Serialize)]
struct SweepReport {
    n_a: usize,
    n_g: usize,
    seeds: usize,
    points: Vec<Point>,
    dol_minus_two_stage: Vec<(usize, f64, f64)>,
}

const SHOWN: [usize; 4] = [0, 1, 2, 4];

/// Runs `dol sweep`.
pub fn run(args: &SweepArgs) -> Result<()> {
    let mut config = match &args.config {
        Some(p) => toml::from_str::<ReproConfig>(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("config {}", p.display()))?,
        None => ReproConfig::default(),
    };
    let mut sizes = args.sizes.clone();
    let mut seeds = args.seeds;
    if args.quick {
        config = config.quick();
        sizes = vec![20, 40];
        seeds = 2;
    }
    if sizes.is_empty() || sizes.contains(&0) {
        bail!("--sizes must list positive training-set sizes");
    }
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let [n_a, n_g] = match args.setting.as_slice() {
        [a, g] if *a > 0 && *g > 0 => [*a, *g],
        _ => bail!("--setting must be two positive numbers n_a,n_g"),
    };
    config.validate()?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .context("thread pool")?;
    let world = world_for(&config, n_a, n_g)?;
    let bar = ProgressBar::new((sizes.len() * seeds) as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut points = Vec::new();
    let mut diffs = Vec::new();
    pool.install(|| -> Result<()> {
        for &size in &sizes {
            let mut c = config.clone();
            c.experiment.train_contexts = size;
            let mut per_row: Vec<Vec<f64>> = vec![Vec::new(); ROWS.len()];
            for k in 0..seeds {
                bar.set_message(format!("{size} training contexts, seed {k}"));
                let r = run_one(&c, &world, n_g, c.experiment.first_seed + k as u64)?;
                for (row, v) in r.values.iter().enumerate() {
                    per_row[row].push(mean_sd(v).0);
                }
                bar.inc(1);
            }
            for (row, means) in per_row.iter().enumerate() {
                let (m, sd) = mean_sd(means);
                points.push(Point {
                    train_contexts: size,
                    row: ROWS[row].into(),
                    mean: m,
                    ci95_over_seeds: ci95(sd, seeds),
                });
            }
            let d: Vec<f64> = per_row[0]
                .iter()
                .zip(&per_row[2])
                .map(|(a, b)| a - b)
                .collect();
            let (m, sd) = mean_sd(&d);
            diffs.push((size, m, ci95(sd, seeds)));
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let report = SweepReport {
        n_a,
        n_g,
        seeds,
        points,
        dol_minus_two_stage: diffs,
    };
    let mut md = format!(
        "Average number of UAVs recharged on held-out contexts vs training-set size (n_a = {n_a}, n_g = {n_g}; mean over {seeds} seeds [95 % CI]).\n\n| training contexts |"
    );
    for &r in &SHOWN {
        let _ = write!(md, " {} |", ROWS[r]);
    }
    md.push_str(" DOL − two-stage |\n|---|");
    for _ in SHOWN {
        md.push_str("---|");
    }
    md.push_str("---|\n");
    let mut csv = String::from("train_contexts,method,mean,ci95_over_seeds\n");
    for (i, &size) in sizes.iter().enumerate() {
        let _ = write!(md, "| {size} |");
        for &r in &SHOWN {
            let p = &report.points[i * ROWS.len() + r];
            let _ = write!(md, " {:.2} [± {:.2}] |", p.mean, p.ci95_over_seeds);
        }
        let d = report.dol_minus_two_stage[i];
        let _ = writeln!(md, " {:+.3} [± {:.3}] |", d.1, d.2);
    }
    for p in &report.points {
        let _ = writeln!(
            csv,
            "{},{},{},{}",
            p.train_contexts, p.row, p.mean, p.ci95_over_seeds
        );
    }
    ensure_dir(&args.out)?;
    write_atomic(&args.out.join("sweep.md"), md.as_bytes())?;
    write_atomic(&args.out.join("sweep.csv"), csv.as_bytes())?;
    write_atomic(
        &args.out.join("sweep.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    save_figure(
        &args.out,
        "sweep",
        &Plot {
            report: &report,
            sizes: &sizes,
        },
    )?;
    write_atomic(
        &args.out.join("config.toml"),
        toml::to_string_pretty(&config)?.as_bytes(),
    )?;
    print!("{md}");
    println!(
        "wrote {}/{{sweep.md, sweep.csv, sweep.json, sweep.svg, sweep.png, config.toml}}",
        args.out.display()
    );
    Ok(())
}

struct Plot<'a> {
    report: &'a SweepReport,
    sizes: &'a [usize],
}

impl Figure for Plot<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        draw_on(root, self.report, self.sizes)
    }
}

fn draw_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    report: &SweepReport,
    sizes: &[usize],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e}");
    root.fill(&WHITE).map_err(err)?;
    let (lo, hi) = report
        .points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (
                l.min(p.mean - p.ci95_over_seeds),
                h.max(p.mean + p.ci95_over_seeds),
            )
        });
    let pad = 0.05 * (hi - lo).max(0.1);
    let x_hi = sizes.iter().copied().max().unwrap_or(1) as f64;
    let x_lo = sizes.iter().copied().min().unwrap_or(1) as f64;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "training-set size (n_a = {}, n_g = {})",
                report.n_a, report.n_g
            ),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(
            (x_lo * 0.8..x_hi * 1.25).log_scale(),
            (lo - pad)..(hi + pad),
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("training contexts")
        .y_desc("avg # UAVs recharged")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (k, &row) in SHOWN.iter().enumerate() {
        let colour = PALETTE[k];
        let pts: Vec<(f64, f64, f64)> = report
            .points
            .iter()
            .filter(|p| p.row == ROWS[row])
            .map(|p| (p.train_contexts as f64, p.mean, p.ci95_over_seeds.max(0.0)))
            .collect();
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))
            .map_err(err)?
            .label(ROWS[row])
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(pts.iter().filter(|p| p.2.is_finite()).map(|p| {
                PathElement::new(
                    vec![(p.0, p.1 - p.2), (p.0, p.1 + p.2)],
                    colour.stroke_width(1),
                )
            }))
            .map_err(err)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    Ok(())
}
