//! The paper's experiment: contexts, simulated values, fitted weights, trained predictors, and the
//! evaluation of every method on held-out contexts through fresh rollouts.

use anyhow::{Context as _, Result, bail};
use dol_learn::{
    Example, Method, Mlp, Predictor, SelectionValue, Standardizer, TrainConfig, Trained, decide,
    fit_weights, train,
};
use dol_sim::{Context, RechargeTable, World, WorldConfig, simulate};
use dol_submod::{Cardinality, DecayFamily, LinearObjective, WeightedCoverage, lazy_greedy};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The experiment's own options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExperimentConfig {
    /// `(n_a, n_g)` settings: UAVs and UGVs.
    pub settings: Vec<[usize; 2]>,
    /// Independent seeds per setting (contexts, rollouts, initialisation).
    pub seeds: usize,
    /// First seed.
    pub first_seed: u64,
    /// Training contexts per seed.
    pub train_contexts: usize,
    /// Validation contexts per seed (early stopping).
    pub val_contexts: usize,
    /// Test contexts per seed.
    pub test_contexts: usize,
    /// Rollouts per context for the fit and the training values.
    pub fit_rollouts: usize,
    /// Fresh rollouts per test context for evaluation (never used in fitting or training).
    pub eval_rollouts: usize,
    /// Random feasible selections evaluated per context for the fit (plus every single tour).
    pub fit_selections: usize,
    /// Ridge ξ of the fit.
    pub ridge: f64,
    /// Random selections averaged for the random baseline, per test context.
    pub random_selections: usize,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        Self {
            settings: vec![[6, 3], [10, 3], [15, 4]],
            seeds: 10,
            first_seed: 0,
            train_contexts: 200,
            val_contexts: 50,
            test_contexts: 100,
            fit_rollouts: 100,
            eval_rollouts: 200,
            fit_selections: 60,
            ridge: 0.01,
            random_selections: 100,
        }
    }
}

impl ExperimentConfig {
    /// Checks the options.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("experiment.seeds", self.seeds),
            ("experiment.train_contexts", self.train_contexts),
            ("experiment.val_contexts", self.val_contexts),
            ("experiment.test_contexts", self.test_contexts),
            ("experiment.fit_rollouts", self.fit_rollouts),
            ("experiment.eval_rollouts", self.eval_rollouts),
            ("experiment.random_selections", self.random_selections),
        ];
        for (field, v) in positive {
            if v == 0 {
                bail!("config field `{field}`: must be at least 1");
            }
        }
        if self.settings.is_empty() {
            bail!("config field `experiment.settings`: needs at least one [n_a, n_g] pair");
        }
        for (i, s) in self.settings.iter().enumerate() {
            if s[0] == 0 || s[1] == 0 {
                bail!("config field `experiment.settings[{i}]`: n_a and n_g must be at least 1");
            }
        }
        if !(self.ridge >= 0.0 && self.ridge.is_finite()) {
            bail!("config field `experiment.ridge`: must be finite and ≥ 0");
        }
        Ok(())
    }
}

/// Everything `dol reproduce` runs from: the world, the experiment and the training options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ReproConfig {
    /// The world (`n_uavs` and `n_ugvs` are set per setting).
    pub world: WorldConfig,
    /// The experiment.
    pub experiment: ExperimentConfig,
    /// Training, identical for every method.
    pub train: TrainConfig,
}

impl ReproConfig {
    /// The `--quick` variant: small enough for CI.
    #[must_use]
    pub fn quick(mut self) -> Self {
        let e = &mut self.experiment;
        e.seeds = e.seeds.min(2);
        e.train_contexts = 40;
        e.val_contexts = 10;
        e.test_contexts = 10;
        e.fit_rollouts = 20;
        e.eval_rollouts = 30;
        e.fit_selections = 30;
        e.random_selections = 20;
        self.train.epochs = self.train.epochs.min(5);
        self
    }

    /// Validates every part.
    pub fn validate(&self) -> Result<()> {
        self.world.validate()?;
        self.experiment.validate()?;
        self.train.validate()?;
        for s in &self.experiment.settings {
            if s[1] > self.world.tours.n_candidates {
                bail!(
                    "config field `experiment.settings`: n_g = {} exceeds world.tours.n_candidates = {}",
                    s[1],
                    self.world.tours.n_candidates
                );
            }
        }
        Ok(())
    }
}

/// The rows of the table.
pub const ROWS: [&str; 7] = [
    "DOL",
    "model-free DOL",
    "two-stage",
    "random",
    "context-free",
    "oracle: greedy on fitted w",
    "oracle: greedy on simulator",
];

/// One context's data.
struct ContextData {
    z: Vec<f64>,
    w_true: Vec<f64>,
    r2: f64,
    fit_table: RechargeTable,
    eval_table: Option<RechargeTable>,
}

struct TableValue<'a>(&'a RechargeTable);

impl SelectionValue for TableValue<'_> {
    fn value(&self, selection: &[usize]) -> f64 {
        self.0.expected(selection)
    }
}

/// The result of one (setting, seed) run.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    /// UAVs.
    pub n_a: usize,
    /// UGVs.
    pub n_g: usize,
    /// Seed.
    pub seed: u64,
    /// Per row (in [`ROWS`] order): the expected number recharged on each test context.
    pub values: Vec<Vec<f64>>,
    /// Mean R² of the fits over all contexts.
    pub mean_fit_r2: f64,
    /// Training logs of DOL, model-free DOL and two-stage.
    pub logs: Vec<Vec<dol_learn::EpochLog>>,
    /// Best epochs of the three trainers.
    pub best_epochs: Vec<usize>,
    /// The DOL decision on the first test context (for the map).
    pub first_test_decision: Vec<usize>,
}

/// Builds the world of a setting.
pub fn world_for(config: &ReproConfig, n_a: usize, n_g: usize) -> Result<World> {
    let mut w = config.world.clone();
    w.uav.n_uavs = n_a;
    w.recharge.n_ugvs = n_g;
    Ok(World::new(&w)?)
}

/// The count-vector family of a world (the paper's Γ = {0.001, 0.5, 1}).
pub fn family_of(world: &World) -> Result<DecayFamily> {
    Ok(DecayFamily::new(
        &world.count_vectors(),
        &[0.001, 0.5, 1.0],
    )?)
}

/// Contexts of one split, their rollouts, tables and fitted weights.
#[allow(clippy::too_many_arguments)]
fn prepare(
    world: &World,
    family: &DecayFamily,
    contexts: &[Context],
    first_index: u64,
    seed: u64,
    config: &ExperimentConfig,
    n_g: usize,
    evaluate: bool,
) -> Result<Vec<ContextData>> {
    let mode = world.config.recharge.mode;
    let wait = world.config.recharge.max_wait_s;
    let ones = vec![1.0; family.n_params()];
    let phi_of = family.with_weights(&ones)?;
    let n_tours = world.tours.len();
    contexts
        .par_iter()
        .enumerate()
        .map(|(i, ctx)| {
            let index = first_index + i as u64;
            let rollouts = simulate(world, ctx, config.fit_rollouts, seed, 2 * index)?;
            let fit_table = RechargeTable::new(world, &rollouts, mode, wait);
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xF17);
            rng.set_stream(index);
            let mut selections: Vec<Vec<usize>> = (0..n_tours).map(|t| vec![t]).collect();
            selections.extend(
                (0..config.fit_selections).map(|_| sample(&mut rng, n_tours, n_g).into_vec()),
            );
            let features: Vec<Vec<f64>> = selections
                .iter()
                .map(|s| phi_of.features(s))
                .collect::<Result<_, _>>()?;
            let values: Vec<f64> = selections.iter().map(|s| fit_table.expected(s)).collect();
            let fit = fit_weights(&features, &values, config.ridge)?;
            let eval_table = if evaluate {
                let fresh = simulate(world, ctx, config.eval_rollouts, seed, 2 * index + 1)?;
                Some(RechargeTable::new(world, &fresh, mode, wait))
            } else {
                None
            };
            Ok(ContextData {
                z: ctx.features(),
                w_true: fit.w,
                r2: fit.r2,
                fit_table,
                eval_table,
            })
        })
        .collect()
}

fn to_examples<'a>(xy: &[(Vec<f64>, Vec<f64>)], oracles: &'a [TableValue<'a>]) -> Vec<Example<'a>> {
    xy.iter()
        .zip(oracles)
        .map(|((z, w), o)| Example {
            z: z.clone(),
            w_true: w.clone(),
            oracle: o as &dyn SelectionValue,
        })
        .collect()
}

/// Runs one (setting, seed): data, fits, the three trainers, and the evaluation of every row.
pub fn run_one(config: &ReproConfig, world: &World, n_g: usize, seed: u64) -> Result<RunResult> {
    let e = &config.experiment;
    let family = family_of(world)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(world.config.uav.n_uavs as u64);
    let mut draw =
        |n: usize| -> Vec<Context> { (0..n).map(|_| Context::sample(world, &mut rng)).collect() };
    let (train_ctx, val_ctx, test_ctx) = (
        draw(e.train_contexts),
        draw(e.val_contexts),
        draw(e.test_contexts),
    );
    let train_data = prepare(world, &family, &train_ctx, 0, seed, e, n_g, false)?;
    let val_data = prepare(world, &family, &val_ctx, 1 << 20, seed, e, n_g, false)?;
    let test_data = prepare(world, &family, &test_ctx, 2 << 20, seed, e, n_g, true)?;

    let standardizer =
        Standardizer::fit(&train_data.iter().map(|c| c.z.clone()).collect::<Vec<_>>());
    let examples = |data: &'_ [ContextData]| -> Vec<(Vec<f64>, Vec<f64>)> {
        data.iter()
            .map(|c| (standardizer.apply(&c.z), c.w_true.clone()))
            .collect()
    };
    let (train_xy, val_xy) = (examples(&train_data), examples(&val_data));
    let oracles_train: Vec<TableValue<'_>> = train_data
        .iter()
        .map(|c| TableValue(&c.fit_table))
        .collect();
    let oracles_val: Vec<TableValue<'_>> =
        val_data.iter().map(|c| TableValue(&c.fit_table)).collect();
    let train_ex = to_examples(&train_xy, &oracles_train);
    let val_ex = to_examples(&val_xy, &oracles_val);

    let init = Mlp::new(
        train_xy[0].0.len(),
        config.train.hidden,
        family.n_params(),
        seed ^ 0x1217,
    );
    let mut tc = config.train.clone();
    tc.seed = seed;
    let methods = [Method::Dol, Method::ModelFree, Method::TwoStage];
    let trained: Vec<Trained<Mlp>> = methods
        .iter()
        .map(|&m| train(&family, n_g, m, init.clone(), &train_ex, &val_ex, &tc))
        .collect::<Result<_, _>>()?;

    // Context-free: the one selection best on average over the training contexts.
    let n_tours = world.tours.len();
    let train_tables: Vec<&RechargeTable> = train_data.iter().map(|c| &c.fit_table).collect();
    let context_free = simulator_greedy(&train_tables, n_g)?;

    let mut values = vec![Vec::with_capacity(test_data.len()); ROWS.len()];
    let mut first_test_decision = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xAB);
    for (i, c) in test_data.iter().enumerate() {
        let eval = c
            .eval_table
            .as_ref()
            .context("test context without evaluation rollouts")?;
        let z = standardizer.apply(&c.z);
        for (row, t) in trained.iter().enumerate() {
            let sel = decide(&family, n_g, &t.model.predict(&z))?;
            if row == 0 && i == 0 {
                first_test_decision.clone_from(&sel);
            }
            values[row].push(eval.expected(&sel));
        }
        let random = (0..e.random_selections)
            .map(|_| eval.expected(&sample(&mut rng, n_tours, n_g).into_vec()))
            .sum::<f64>()
            / e.random_selections as f64;
        values[3].push(random);
        values[4].push(eval.expected(&context_free));
        values[5].push(eval.expected(&decide(&family, n_g, &c.w_true)?));
        let sim_greedy = simulator_greedy(&[&c.fit_table], n_g)?;
        values[6].push(eval.expected(&sim_greedy));
    }
    let all: Vec<&ContextData> = train_data
        .iter()
        .chain(&val_data)
        .chain(&test_data)
        .collect();
    let mean_fit_r2 = all.iter().map(|c| c.r2).sum::<f64>() / all.len() as f64;
    Ok(RunResult {
        n_a: world.config.uav.n_uavs,
        n_g,
        seed,
        values,
        mean_fit_r2,
        logs: trained.iter().map(|t| t.log.clone()).collect(),
        best_epochs: trained.iter().map(|t| t.best_epoch).collect(),
        first_test_decision,
    })
}

/// The simulator's expected value averaged over contexts as a weighted coverage of their landings
/// (each landing weighs 1 / (rollouts · contexts)): with one table, that context's expected number
/// recharged; with the training tables, the average over the training contexts.
pub fn coverage_of(tables: &[&RechargeTable]) -> Result<WeightedCoverage> {
    let n_tours = tables.first().map_or(0, |t| t.n_tours());
    let mut covers: Vec<Vec<u32>> = vec![Vec::new(); n_tours];
    let mut weights = Vec::new();
    for t in tables {
        let offset = weights.len() as u32;
        for (k, cover) in covers.iter_mut().enumerate() {
            cover.extend(t.landings_of(k).into_iter().map(|l| l + offset));
        }
        let w = 1.0 / (t.n_rollouts() as f64 * tables.len() as f64);
        weights.extend(std::iter::repeat_n(w, t.n_landings()));
    }
    Ok(WeightedCoverage::new(covers, weights)?)
}

/// Lazy greedy on [`coverage_of`]: the simulator oracle's selection (one table) or the
/// context-free selection (the training tables).
pub fn simulator_greedy(tables: &[&RechargeTable], n_g: usize) -> Result<Vec<usize>> {
    let objective = coverage_of(tables)?;
    let n_tours = tables.first().map_or(0, |t| t.n_tours());
    Ok(lazy_greedy(&objective, &Cardinality::new(n_tours, n_g)?)?.items)
}

/// A test-context context for the map (first test context of a run).
pub fn first_test_context(config: &ReproConfig, world: &World, seed: u64) -> Context {
    let e = &config.experiment;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(world.config.uav.n_uavs as u64);
    for _ in 0..e.train_contexts + e.val_contexts {
        let _ = Context::sample(world, &mut rng);
    }
    Context::sample(world, &mut rng)
}

/// Mean and sample standard deviation.
#[must_use]
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n.max(1.0);
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, var.sqrt())
}

/// Half-width of the 95 % confidence interval of a mean of `n` values with standard deviation
/// `sd` (Student's t).
#[must_use]
pub fn ci95(sd: f64, n: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if n < 2 {
        return f64::NAN;
    }
    let t = T.get(n - 2).copied().unwrap_or(1.96);
    t * sd / (n as f64).sqrt()
}
