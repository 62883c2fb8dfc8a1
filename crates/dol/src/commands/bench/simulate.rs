//! `dol bench simulate`: Monte Carlo rollouts per second.

use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use dol_sim::{Context, World, WorldConfig, simulate};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::args::{ModelArg, check_work};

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
pub fn run(args: &BenchSimArgs) -> Result<()> {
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
