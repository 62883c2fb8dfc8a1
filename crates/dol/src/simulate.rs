//! `dol simulate`, `dol energy` and `dol bench simulate`: the simulator from the command line.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use dol_sim::{
    Context, EnergyModel, Fate, Polynomial, RechargeTable, Rollouts, Sorbelli, World, WorldConfig,
    simulate,
};
use dol_submod::{Cardinality, Objective, lazy_greedy};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::folder::Staged;
use crate::output::{write_atomic, write_json};
use crate::plot::{MapData, save_figure};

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

/// A user's road network on the command line (`simulate`, `generate`), overriding the config.
#[derive(Debug, Args)]
pub struct RoadArgs {
    /// A road network's nodes CSV (`id,x_m,y_m`), overriding the config.
    #[arg(long, requires = "edges")]
    nodes: Option<PathBuf>,
    /// A road network's edges CSV (`from,to[,length_m]`), overriding the config.
    #[arg(long, requires = "nodes")]
    edges: Option<PathBuf>,
    /// Depot node id of the network (`--nodes`, or the config's `road.nodes_csv`); ids may be
    /// negative (`--depot -5`).
    #[arg(long, allow_negative_numbers = true)]
    depot: Option<i64>,
}

impl RoadArgs {
    /// Puts the files (as absolute paths, so a saved config works from any folder) and the
    /// depot into `road`.
    ///
    /// # Errors
    /// `--depot` without a user's network (it would have no effect).
    pub fn apply(&self, road: &mut dol_sim::config::RoadConfig) -> Result<()> {
        if let (Some(n), Some(e)) = (&self.nodes, &self.edges) {
            road.nodes_csv = Some(std::path::absolute(n)?);
            road.edges_csv = Some(std::path::absolute(e)?);
        }
        if let Some(d) = self.depot {
            if road.nodes_csv.is_none() {
                bail!(
                    "--depot applies to a user's network (--nodes and --edges, or road.nodes_csv in the config); the synthetic grid's depot is fixed"
                );
            }
            road.depot_id = d;
        }
        Ok(())
    }
}

/// Loads a world config from `--config` (or the defaults) and applies road-file overrides.
pub fn load_config(config: Option<&PathBuf>, road: &RoadArgs) -> Result<WorldConfig> {
    let mut cfg = match config {
        Some(path) => WorldConfig::from_file(path)?,
        None => WorldConfig::default(),
    };
    road.apply(&mut cfg.road)?;
    cfg.validate()?;
    Ok(cfg)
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
    let objective = crate::pipeline::coverage_of(&[table])?;
    let greedy = lazy_greedy(&objective, &Cardinality::new(n_tours, k)?)?;
    let greedy_expected = table.expected(&greedy.items);
    debug_assert!((objective.value(&greedy.items)? - greedy_expected).abs() < 1e-9);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    let draws = 1000;
    let random: Vec<f64> = (0..draws)
        .map(|_| table.expected(&sample(&mut rng, n_tours, k).into_vec()))
        .collect();
    let (mean, sd) = crate::stats::mean_sd(&random);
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
pub fn run_simulate(args: &SimulateArgs) -> Result<()> {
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
    staged.commit()?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
        return Ok(());
    }
    let (p, l) = (world.partition(), &summary.landings);
    println!(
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
    println!(
        "expected recharged: greedy {:?} → {:.3}; random {:.3} ± {:.3}; best single tour {} → {:.3}",
        r.greedy_selection,
        r.greedy_expected,
        r.random_expected_mean,
        r.random_expected_sd,
        r.best_single_tour,
        r.best_single_tour_expected
    );
    println!(
        "wrote {}/{{map.svg, map.png, summary.json, config.toml}}",
        args.out.display()
    );
    Ok(())
}

/// The energy models, for the command line.
#[derive(Debug, Clone, Copy, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelArg {
    /// Sorbelli et al. 2020.
    Sorbelli,
    /// The authors' polynomial model.
    Polynomial,
}

/// Arguments of `dol energy`.
#[derive(Debug, Args)]
pub struct EnergyArgs {
    /// Energy model.
    #[arg(long, value_enum, default_value_t = ModelArg::Sorbelli)]
    model: ModelArg,
    /// Ground speed (m/s).
    #[arg(long, default_value_t = 10.0)]
    speed_mps: f64,
    /// Wind speed (m/s).
    #[arg(long, default_value_t = 0.0)]
    wind_mps: f64,
    /// Angle between heading and the direction the wind blows toward (degrees; 0 = tailwind).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    relative_wind_deg: f64,
    /// Payload (kg; Sorbelli model only; default 0).
    #[arg(long)]
    payload_kg: Option<f64>,
    /// UAV mass (kg; polynomial model only; default 2.3).
    #[arg(long)]
    mass_kg: Option<f64>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct EnergyReport {
    model: ModelArg,
    speed_mps: f64,
    wind_mps: f64,
    relative_wind_deg: f64,
    power_w: f64,
    energy_per_m_j: f64,
    battery_j: f64,
    range_m: f64,
    hover_power_w: Option<f64>,
}

/// Runs `dol energy`.
pub fn run_energy(args: &EnergyArgs) -> Result<()> {
    use dol_sim::config::limits::{PAYLOAD_KG, SPEED_MPS};
    let check = |name: &str, v: f64, (lo, hi): (f64, f64)| {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            bail!("--{name} = {v} must lie in [{lo}, {hi}]");
        }
        Ok(())
    };
    check("speed-mps", args.speed_mps, SPEED_MPS)?;
    check("wind-mps", args.wind_mps, (0.0, 100.0))?;
    match (args.model, args.payload_kg, args.mass_kg) {
        (ModelArg::Sorbelli, _, Some(_)) => {
            bail!(
                "--mass-kg applies to the polynomial model (--model polynomial); the Sorbelli model takes --payload-kg"
            )
        }
        (ModelArg::Polynomial, Some(_), _) => {
            bail!(
                "--payload-kg applies to the Sorbelli model; the polynomial model takes --mass-kg"
            )
        }
        _ => {}
    }
    let payload_kg = args.payload_kg.unwrap_or(0.0);
    let mass_kg = args.mass_kg.unwrap_or(Polynomial::MASS_MEAN_KG);
    check("payload-kg", payload_kg, PAYLOAD_KG)?;
    check("mass-kg", mass_kg, (0.1, 100.0))?;
    if !args.relative_wind_deg.is_finite() {
        bail!("--relative-wind-deg must be finite");
    }
    let theta = args.relative_wind_deg.to_radians();
    let (model, hover): (Box<dyn EnergyModel>, Option<f64>) = match args.model {
        ModelArg::Sorbelli => {
            let m = Sorbelli {
                payload_kg,
                ..Sorbelli::default()
            };
            let hover = m.hover_power_w();
            (Box::new(m), Some(hover))
        }
        ModelArg::Polynomial => (Box::new(Polynomial::default().with_mass(mass_kg)), None),
    };
    let power_w = model.power_w(args.speed_mps, args.wind_mps, theta);
    let per_m = model.energy_per_m_j(args.speed_mps, args.wind_mps, theta);
    if !(power_w.is_finite() && per_m.is_finite() && per_m > 0.0) {
        bail!(
            "the {:?} model gives no finite positive power at this operating point ({power_w} W): the rotors cannot hold it in the air",
            args.model
        );
    }
    let report = EnergyReport {
        model: args.model,
        speed_mps: args.speed_mps,
        wind_mps: args.wind_mps,
        relative_wind_deg: args.relative_wind_deg,
        power_w,
        energy_per_m_j: per_m,
        battery_j: model.battery_j(),
        range_m: model.battery_j() / per_m,
        hover_power_w: hover,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{:?} model, {} m/s with {} m/s wind at {}° (0 = tailwind)",
            args.model, args.speed_mps, args.wind_mps, args.relative_wind_deg
        );
        println!("  power          {power_w:10.1} W");
        println!("  energy/metre   {per_m:10.2} J/m");
        println!(
            "  battery        {:10.0} J (range {:.2} km at this point)",
            report.battery_j,
            report.range_m / 1000.0
        );
        if let Some(h) = hover {
            println!("  hover power    {h:10.1} W");
        }
    }
    Ok(())
}

/// Arguments of `dol bench simulate`.
#[derive(Debug, Args)]
pub struct BenchSimArgs {
    /// UAVs per rollout.
    #[arg(long, default_value_t = 10, value_parser = crate::bench::count(1, 10_000))]
    uavs: usize,
    /// Rollouts per repetition.
    #[arg(long, default_value_t = 2000, value_parser = crate::bench::count(1, 100_000))]
    rollouts: usize,
    /// Energy model.
    #[arg(long, value_enum, default_value_t = ModelArg::Sorbelli)]
    model: ModelArg,
    /// Worker threads.
    #[arg(long, default_value_t = 1, value_parser = crate::bench::count(1, 1024))]
    threads: usize,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    out: crate::bench::Repetitions,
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
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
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
