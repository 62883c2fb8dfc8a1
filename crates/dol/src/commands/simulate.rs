//! `dol simulate`: one scenario simulated, with a map (SVG, PNG) and a summary of landings and
//! recharges.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use dol_sim::{Context, Fate, RechargeTable, Rollouts, World, simulate};
use dol_streams::Purpose;
use dol_submod::{Cardinality, Objective, lazy_greedy};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::args::{RoadArgs, load_config};
use crate::plot::{MapData, save_figure};
use crate::runtime::report_swap;
use dol_experiment::store::folder::Staged;
use dol_experiment::store::output::{write_atomic, write_json};

/// Arguments of `dol simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// World config (TOML; `dol config` prints the defaults). Without it: the defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    road: RoadArgs,
    /// Seed of the scenario (context and rollouts).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rollouts (default: the config's `recharge.n_rollouts`).
    #[arg(long)]
    rollouts: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    out: PathBuf,
    /// Print the summary as JSON on stdout (as `summary.json`) instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Summary {
    seed: u64,
    road: RoadSummary,
    tours: TourSummary,
    context: Context,
    context_vector: Vec<f64>,
    landings: LandingSummary,
    recharged: RechargeSummary,
}

#[derive(Serialize)]
struct RoadSummary {
    vertices: usize,
    edges: usize,
    partition_sizes: Vec<usize>,
    partition_edge_cut: usize,
    partition_imbalance: f64,
    partition_contiguous: bool,
}

#[derive(Serialize)]
struct TourSummary {
    candidates: usize,
    length_km_min: f64,
    length_km_mean: f64,
    length_km_max: f64,
    count_vectors: Vec<Vec<u32>>,
}

#[derive(Serialize)]
struct LandingSummary {
    rollouts: usize,
    uavs: usize,
    landed_fraction: f64,
    stranded_fraction: f64,
    never_triggered_fraction: f64,
    mean_landing_time_s: f64,
    mean_soc_at_landing: f64,
}

#[derive(Serialize)]
struct RechargeSummary {
    mode: dol_sim::RechargeMode,
    n_ugvs: usize,
    greedy_selection: Vec<usize>,
    greedy_expected: f64,
    random_expected_mean: f64,
    random_expected_sd: f64,
    random_selections: usize,
    best_single_tour: usize,
    best_single_tour_expected: f64,
}

/// Road, partition and tour statistics of a world.
fn world_summaries(world: &World) -> (RoadSummary, TourSummary) {
    let lengths: Vec<f64> = world.tours().iter().map(|t| t.length_m / 1000.0).collect();
    let p = world.partition();
    (
        RoadSummary {
            vertices: world.road().n_vertices(),
            edges: world.road().edges().len(),
            partition_sizes: p.sizes.clone(),
            partition_edge_cut: p.edge_cut,
            partition_imbalance: p.imbalance,
            partition_contiguous: p.contiguous,
        },
        TourSummary {
            candidates: lengths.len(),
            length_km_min: lengths.iter().copied().fold(f64::INFINITY, f64::min),
            length_km_mean: lengths.iter().sum::<f64>() / lengths.len() as f64,
            length_km_max: lengths.iter().copied().fold(0.0, f64::max),
            count_vectors: world.count_vectors(),
        },
    )
}

/// Fates, landing times and states of charge of the rollouts.
fn landing_summary(rollouts: &Rollouts) -> LandingSummary {
    let (landed, stranded, never) = rollouts.fate_fractions();
    let landed_socs: Vec<f64> = rollouts
        .landings
        .iter()
        .filter(|l| l.fate == Fate::Landed)
        .map(|l| l.soc)
        .collect();
    LandingSummary {
        rollouts: rollouts.n_rollouts,
        uavs: rollouts.n_uavs,
        landed_fraction: landed,
        stranded_fraction: stranded,
        never_triggered_fraction: never,
        mean_landing_time_s: rollouts.mean_landing_time_s(),
        mean_soc_at_landing: landed_socs.iter().sum::<f64>() / landed_socs.len().max(1) as f64,
    }
}

/// Greedy on the simulator's own expected value (a weighted coverage of the landings), 1000
/// random selections and the best single tour, scored on `table`.
fn recharge_summary(
    table: &RechargeTable,
    mode: dol_sim::RechargeMode,
    k: usize,
    seed: u64,
) -> Result<RechargeSummary> {
    let n_tours = table.n_tours();
    let objective = dol_experiment::pipeline::coverage_of(&[table])?;
    let greedy = lazy_greedy(&objective, &Cardinality::new(n_tours, k)?)?;
    let greedy_expected = table.expected(&greedy.items);
    debug_assert!((objective.value(&greedy.items)? - greedy_expected).abs() < 1e-9);
    let mut rng = Purpose::SimulateRandom.rng(seed, 0);
    let draws = 1000;
    let random: Vec<f64> = (0..draws)
        .map(|_| table.expected(&sample(&mut rng, n_tours, k).into_vec()))
        .collect();
    let (mean, sd) = dol_experiment::stats::mean_sd(&random);
    let (best_single, best_single_value) = (0..n_tours)
        .map(|t| (t, table.expected(&[t])))
        .fold((0, f64::NEG_INFINITY), |b, x| if x.1 > b.1 { x } else { b });
    Ok(RechargeSummary {
        mode,
        n_ugvs: k,
        greedy_selection: greedy.items,
        greedy_expected,
        random_expected_mean: mean,
        random_expected_sd: sd,
        random_selections: draws,
        best_single_tour: best_single,
        best_single_tour_expected: best_single_value,
    })
}

/// Runs `dol simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let mut cfg = load_config(args.config.as_ref(), &args.road)?;
    if let Some(r) = args.rollouts {
        let (lo, hi) = dol_sim::config::limits::ROLLOUTS;
        if !(lo..=hi).contains(&r) {
            bail!("--rollouts = {r} must be a whole number in [{lo}, {hi}]");
        }
        cfg.recharge.n_rollouts = r;
    }
    let n_rollouts = cfg.recharge.n_rollouts;
    let config_text = toml::to_string_pretty(&cfg)?;
    let staged = Staged::begin(
        &args.out,
        "simulate",
        &format!("seed = {}\n{config_text}", args.seed),
        false,
    )?;
    crate::runtime::stage(format!("simulate: building the world (seed {})", args.seed));
    let world = World::new(&cfg)?;
    crate::runtime::stage(format!(
        "simulate: {} vertices, {} tours; {} rollouts of {} UAVs",
        world.road().n_vertices(),
        world.tours().len(),
        n_rollouts,
        cfg.uav.n_uavs
    ));
    let context = Context::sample(&world, &mut ChaCha8Rng::seed_from_u64(args.seed));
    let rollouts = simulate(&world, &context, n_rollouts, args.seed, 0)?;
    let (mode, wait) = (cfg.recharge.mode, cfg.recharge.max_wait_s);
    let table = RechargeTable::new(&world, &rollouts, mode, wait);
    let (road, tours) = world_summaries(&world);
    let summary = Summary {
        seed: args.seed,
        road,
        tours,
        context_vector: context.features(),
        context: context.clone(),
        landings: landing_summary(&rollouts),
        recharged: recharge_summary(&table, mode, cfg.recharge.n_ugvs, args.seed)?,
    };
    let r = &summary.recharged;
    let title = format!(
        "scenario {}: {} UAVs, {} rollouts; greedy {:?} recharges {:.2} (random {:.2})",
        args.seed,
        rollouts.n_uavs,
        n_rollouts,
        r.greedy_selection,
        r.greedy_expected,
        r.random_expected_mean
    );
    let data = MapData {
        world: &world,
        context: &context,
        rollouts: &rollouts,
        chosen: &r.greedy_selection,
        title,
    };
    save_figure(staged.dir(), "map", &data)?;
    write_json(&staged.dir().join("summary.json"), &summary)?;
    write_atomic(&staged.dir().join("config.toml"), config_text.as_bytes())?;
    report_swap(&args.out, &staged.commit()?);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(());
    }
    let (p, l) = (world.partition(), &summary.landings);
    outln!(
        "{} vertices, {} parts (sizes {:?}, cut {}), {} tours; {} UAVs × {} rollouts: {:.0} % landed, {:.0} % stranded",
        world.road().n_vertices(),
        p.n_parts,
        p.sizes,
        p.edge_cut,
        world.tours().len(),
        rollouts.n_uavs,
        n_rollouts,
        100.0 * l.landed_fraction,
        100.0 * l.stranded_fraction
    );
    outln!(
        "expected recharged: greedy {:?} → {:.3}; random {:.3} ± {:.3}; best single tour {} → {:.3}",
        r.greedy_selection,
        r.greedy_expected,
        r.random_expected_mean,
        r.random_expected_sd,
        r.best_single_tour,
        r.best_single_tour_expected
    );
    outln!(
        "wrote {}/{{map.svg, map.png, summary.json, config.toml}}",
        args.out.display()
    );
    Ok(())
}
