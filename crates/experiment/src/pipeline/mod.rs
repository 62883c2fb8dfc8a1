//! The experiment, one (setting, seed) cell at a time, as four steps that the step-by-step
//! commands (`dol generate / fit / train / evaluate`) and `dol reproduce` / `dol sweep` share:
//!
//! 1. [`generate`]: contexts, their fit rollouts and evaluated selections, fresh evaluation
//!    rollouts for the test contexts ([`RawData`]);
//! 2. [`fit_all`]: the fitted true weights of every context;
//! 3. [`train_model`]: one predictor per method ([`Model`]);
//! 4. [`evaluate`]: every [`Row`] of the table on the test contexts' fresh rollouts.
//!
//! [`run_cell`] chains them in memory; the steps write their results to files between them and
//! read them back, which changes no number (a test checks the two agree).

mod data;
mod evaluate;
mod model;
mod plan;
mod row;
mod structured;
mod timed;

pub use data::{
    Evaluated, Prepared, RawContext, RawData, Split, contexts, fit_all, generate, prepare,
};
pub use evaluate::{
    EvalSetup, Evaluation, coverage_of, evaluate, evaluate_model, merged_coverage_of,
    simulator_best,
};
use model::RolloutValue;
pub use model::{Model, Splits, TrainingRecord};
pub use plan::CellPlan;
pub use row::{Row, serialize_label};
pub use structured::{
    LandingTrained, StructuredSetup, TimedParts, landing_family, landing_weights,
    structured_events, structured_family, train_landing, train_landing_dol, train_structured,
};
pub use timed::{
    MAX_EVENTS_PER_VERTEX, horizon_of, landing_times_of, timed_events, timed_family,
    timed_landing_weights,
};

use crate::error::{ExperimentError, Result};
use dol_learn::{
    EpochLog, Example, Method, Mlp, Network, PredictorKind, SelectionValue, SetEncoder,
    Standardizer, Trainer,
};
use dol_sim::{RechargeTable, World};
use dol_streams::Purpose;
use dol_submod::{DecayFamily, Maximizer};
use serde::{Deserialize, Serialize};

use crate::config::{ReproConfig, Setting};

/// The paper's decays Γ = {0.001, 0.5, 1} (its Eq. 7).
pub const GAMMAS: [f64; 3] = [0.001, 0.5, 1.0];

/// The count-vector family of a world with the paper's Γ.
///
/// # Errors
/// A world without tours or parts.
pub fn family_of(world: &World) -> Result<DecayFamily> {
    Ok(DecayFamily::new(&world.count_vectors(), &GAMMAS)?)
}

/// The trainer's examples: `z` (standardised for the flat network, raw for the set encoder),
/// fitted `w`, the fit rollouts as the oracle.
fn examples<'a>(
    standardizer: Option<&Standardizer>,
    data: &[Prepared],
    oracles: &'a [RolloutValue<'a>],
) -> Vec<Example<'a>> {
    data.iter()
        .zip(oracles)
        .map(|(c, o)| Example {
            z: standardizer.map_or_else(|| c.z.clone(), |s| s.apply(&c.z)),
            w_true: c.w_true.clone(),
            oracle: o as &dyn SelectionValue,
        })
        .collect()
}

/// Trains one predictor by `method` on the prepared training and validation contexts: inputs
/// standardised on the training contexts, the network initialised from `seed` — or, for a
/// decision-focused method given `warm` (two-stage's model, under `train.warm_start`), from that
/// network — and every random draw of the trainer from `seed` too. Returns the model and its
/// per-epoch log.
///
/// # Errors
/// Invalid training options or empty splits.
pub fn train_model(
    family: &DecayFamily,
    n_g: usize,
    method: Method,
    data: Splits<'_>,
    config: &ReproConfig,
    seed: u64,
    warm: Option<&Model>,
) -> Result<(Model, Vec<EpochLog>)> {
    ModelTrainer {
        family,
        n_g,
        config,
        seed,
        warm,
    }
    .run(method, data, &mut |_| {})
}

/// [`train_model`]'s inputs besides the method and the data, to train with an observer.
pub struct ModelTrainer<'a> {
    /// The paper's family.
    pub family: &'a DecayFamily,
    /// Tours chosen per decision.
    pub n_g: usize,
    /// The options.
    pub config: &'a ReproConfig,
    /// The seed of the network's initialisation and of every draw of the trainer.
    pub seed: u64,
    /// Two-stage's model, to start a decision-focused method from.
    pub warm: Option<&'a Model>,
}

impl ModelTrainer<'_> {
    /// [`train_model`], calling `observe` with each epoch's log as it ends.
    ///
    /// # Errors
    /// As [`train_model`].
    pub fn run(
        &self,
        method: Method,
        data: Splits<'_>,
        observe: &mut dyn FnMut(&EpochLog),
    ) -> Result<(Model, Vec<EpochLog>)> {
        let &Self {
            family,
            n_g,
            config,
            seed,
            warm,
        } = self;
        let Splits { train, val } = data;
        let standardizer =
            Standardizer::fit(&train.iter().map(|c| c.z.clone()).collect::<Vec<_>>());
        let oracles_train: Vec<RolloutValue<'_>> =
            train.iter().map(|c| RolloutValue(&c.fit_table)).collect();
        let oracles_val: Vec<RolloutValue<'_>> =
            val.iter().map(|c| RolloutValue(&c.fit_table)).collect();
        let set = config.train.predictor == PredictorKind::Set;
        let scale = (!set).then_some(&standardizer);
        let (train_ex, val_ex) = (
            examples(scale, train, &oracles_train),
            examples(scale, val, &oracles_val),
        );
        let inputs = train_ex.first().map_or(0, |e| e.z.len());
        let init = match warm {
            Some(m) if method.is_decision_focused() => {
                if m.network.outputs() != family.n_params() {
                    return Err(ExperimentError::Data(format!(
                        "the warm start's two-stage model has {} outputs, but the family has {} parameters; retrain two-stage",
                        m.network.outputs(),
                        family.n_params()
                    )));
                }
                if m.standardizer != standardizer || m.network.takes_raw_z() != set {
                    return Err(ExperimentError::Data("the warm start's two-stage model was trained on other training contexts or with another predictor than these; retrain two-stage".to_string()));
                }
                m.network.clone()
            }
            _ if set => {
                let zs: Vec<&[f64]> = train.iter().map(|c| c.z.as_slice()).collect();
                Network::Set(SetEncoder::new(
                    &zs,
                    config.train.hidden,
                    family.n_params(),
                    Purpose::Network.seed(seed),
                )?)
            }
            _ => Network::Mlp(Mlp::new(
                inputs,
                config.train.hidden,
                family.n_params(),
                Purpose::Network.seed(seed),
            )),
        };
        let trained = Trainer::new(family, n_g, &config.train, seed)
            .observe(observe)
            .run(method, init, &train_ex, &val_ex)?;
        Ok((
            Model {
                method,
                standardizer,
                network: trained.model,
                best_epoch: trained.best_epoch,
                val_value: trained.best_val_value,
            },
            trained.log,
        ))
    }
}

/// The mean simulated value (fit rollouts) of `model`'s decisions by `maximizer` on the validation
/// contexts.
///
/// # Errors
/// Weights the family refuses, or an enumeration too large.
pub fn validation_value(
    family: &DecayFamily,
    n_g: usize,
    val: &[Prepared],
    model: &Model,
    maximizer: Maximizer,
) -> Result<f64> {
    use rayon::prelude::*;
    let values: Vec<f64> = val
        .par_iter()
        .map(|c| {
            let s = dol_learn::decide_with(family, n_g, &model.predict(&c.z), maximizer)?;
            Ok(c.fit_table.expected(&s))
        })
        .collect::<Result<_>>()?;
    Ok(values.iter().sum::<f64>() / values.len().max(1) as f64)
}

/// The result of one (setting, seed) cell. It is stored as JSON by the resumable runs (a NaN R²
/// as `null`) and reads back bit for bit.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellResult {
    /// The setting.
    pub setting: Setting,
    /// The seed.
    pub seed: u64,
    /// Every row's expected number recharged on each test context.
    pub evaluation: Evaluation,
    /// The fits' R² of every context (`NaN` where the values had no variance).
    #[serde(with = "nan_as_null")]
    pub r2: Vec<f64>,
    /// Each trained method's per-epoch log and kept epoch.
    pub training: Vec<TrainingRecord>,
    /// The DOL decision (or the first method's) on the first test context (for the map).
    pub first_test_decision: Vec<usize>,
}

/// Trains `methods` (in table order) on `data`. Two-stage is trained first when warm starts need
/// it (and then kept in the results only if asked for).
///
/// # Errors
/// As [`train_model`].
pub fn train_methods(
    family: &DecayFamily,
    n_g: usize,
    methods: &[Method],
    data: Splits<'_>,
    config: &ReproConfig,
    seed: u64,
) -> Result<(Vec<Model>, Vec<TrainingRecord>)> {
    let needs_warm = config.train.warm_start && methods.iter().any(|m| m.is_decision_focused());
    let two_stage = if needs_warm || methods.contains(&Method::TwoStage) {
        Some(train_model(
            family,
            n_g,
            Method::TwoStage,
            data,
            config,
            seed,
            None,
        )?)
    } else {
        None
    };
    let warm = two_stage.as_ref().filter(|_| needs_warm).map(|t| &t.0);
    let mut models = Vec::new();
    let mut training = Vec::new();
    for &method in methods {
        let (model, log) = match (&two_stage, method) {
            (Some(t), Method::TwoStage) => t.clone(),
            _ => train_model(family, n_g, method, data, config, seed, warm)?,
        };
        let starts_at = match warm {
            Some(w) if method.is_decision_focused() => w.best_epoch,
            _ => 0,
        };
        training.push(TrainingRecord {
            method,
            log,
            best_epoch: model.best_epoch,
            val_value: model.val_value,
            landing: false,
            val_value_full: None,
            starts_at,
        });
        models.push(model);
    }
    Ok((models, training))
}

/// A cell's data after steps 1 and 2: the family and the prepared splits.
pub struct PreparedCell {
    /// The objective family of the world.
    pub family: DecayFamily,
    /// Training contexts.
    pub train: Vec<Prepared>,
    /// Validation contexts.
    pub val: Vec<Prepared>,
    /// Test contexts.
    pub test: Vec<Prepared>,
}

impl PreparedCell {
    /// Steps 1 and 2 of one (setting, seed) cell: [`generate`], then [`prepare`].
    ///
    /// # Errors
    /// Any step's error.
    pub fn new(config: &ReproConfig, world: &World, setting: Setting, seed: u64) -> Result<Self> {
        let e = &config.experiment;
        let family = family_of(world)?;
        let raw = generate(world, e, setting.n_g, seed)?;
        let [train, val, test] = raw.into_splits().map(|s| prepare(&family, s, e.ridge));
        Ok(Self {
            family,
            train: train?,
            val: val?,
            test: test?,
        })
    }

    /// The training and validation splits.
    #[must_use]
    pub fn splits(&self) -> Splits<'_> {
        Splits {
            train: &self.train,
            val: &self.val,
        }
    }

    /// The fits' R² over every context of the cell.
    #[must_use]
    pub fn r2(&self) -> Vec<f64> {
        self.train
            .iter()
            .chain(&self.val)
            .chain(&self.test)
            .map(|c| c.r2)
            .collect()
    }
}

/// Runs one (setting, seed) cell in memory: [`PreparedCell::new`] ([`generate`], [`prepare`]),
/// [`train_methods`] and [`evaluate`].
///
/// # Errors
/// Any step's error.
pub fn run_cell(
    config: &ReproConfig,
    world: &World,
    setting: Setting,
    seed: u64,
    methods: &[Method],
) -> Result<CellResult> {
    let cell = PreparedCell::new(config, world, setting, seed)?;
    let family = &cell.family;
    let (models, mut training) =
        train_methods(family, setting.n_g, methods, cell.splits(), config, seed)?;
    let plan = CellPlan::new(config, world, setting.n_g, &cell.train)?;
    if let Some(maximizer) = plan.full() {
        for (record, model) in training.iter_mut().zip(&models) {
            record.val_value_full = Some(validation_value(
                family,
                setting.n_g,
                &cell.val,
                model,
                maximizer,
            )?);
        }
    }
    let landing = if config.experiment.structured {
        let (models, records) =
            train_structured(&plan.structured(world, config, seed), cell.splits())?;
        training.extend(records);
        models
    } else {
        Vec::new()
    };
    let train_tables: Vec<&RechargeTable> = cell.train.iter().map(|c| &c.fit_table).collect();
    let evaluation = evaluate(
        &plan.evaluation(family, &cell.test, &train_tables, config, seed),
        &models,
        &landing,
    )?;
    let dol = models
        .iter()
        .find(|m| m.method == Method::Dol)
        .or(models.first());
    let first_test_decision = match (dol, cell.test.first()) {
        (Some(m), Some(c)) => dol_learn::decide(family, setting.n_g, &m.predict(&c.z))?,
        _ => Vec::new(),
    };
    Ok(CellResult {
        setting,
        seed,
        evaluation,
        r2: cell.r2(),
        training,
        first_test_decision,
    })
}

#[cfg(test)]
mod tests {
    use dol_learn::Predictor as _;

    use super::*;

    fn small() -> (ReproConfig, World, Setting) {
        let mut config = ReproConfig::default().quick();
        config.experiment.train_contexts = 80;
        config.experiment.val_contexts = 30;
        config.train.epochs = 2;
        config.train.warm_start = true;
        let setting = Setting { n_a: 6, n_g: 2 };
        let world = setting.world(&config).expect("the default world builds");
        (config, world, setting)
    }

    #[test]
    fn a_warm_start_begins_from_two_stages_kept_network_bit_for_bit() {
        let (mut config, world, setting) = small();
        config.train.epochs = 30;
        config.train.lr = 0.01;
        let cell = PreparedCell::new(&config, &world, setting, 4).expect("cell");
        let (ts, _) = train_model(
            &cell.family,
            setting.n_g,
            Method::TwoStage,
            cell.splits(),
            &config,
            4,
            None,
        )
        .expect("two-stage trains");
        assert!(
            ts.best_epoch > 0,
            "two-stage kept its initialisation: the test would be vacuous"
        );
        config.train.epochs = 2;
        // Steps too small to change a decision: no epoch beats the start, so the kept network is
        // the start itself, which must be two-stage's, to the bit.
        config.train.lr = 1e-300;
        for method in [Method::Dol, Method::Pfyl, Method::SpoPlus] {
            let (m, log) = train_model(
                &cell.family,
                setting.n_g,
                method,
                cell.splits(),
                &config,
                4,
                Some(&ts),
            )
            .expect("trains");
            assert!(!log.is_empty(), "{method:?} ran no epoch");
            assert_eq!(m.best_epoch, 0, "{method:?}");
            assert_eq!(m.network.params(), ts.network.params(), "{method:?}");
            assert_eq!(m.val_value, ts.val_value);
        }
        // Cold, the same method starts elsewhere.
        let (cold, _) = train_model(
            &cell.family,
            setting.n_g,
            Method::Dol,
            cell.splits(),
            &config,
            4,
            None,
        )
        .expect("trains");
        assert_ne!(cold.network.params(), ts.network.params());
    }

    #[test]
    fn the_landing_familys_value_is_the_simulators_expected_number_recharged() {
        use dol_submod::Objective as _;
        use rand::SeedableRng as _;
        let (config, world, setting) = small();
        let cell = PreparedCell::new(&config, &world, setting, 2).expect("cell");
        let cover = landing_family(&world).expect("family");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n_tours = world.tours().len();
        let mut checked = 0;
        for c in cell.train.iter().chain(&cell.test).take(20) {
            let w = landing_weights(c, cover.n_elements()).expect("weights");
            let f = cover.with_weights(&w).expect("objective");
            for k in 1..=4 {
                let s = rand::seq::index::sample(&mut rng, n_tours, k).into_vec();
                let (a, b) = (f.value(&s).expect("value"), c.fit_table.expected(&s));
                assert!((a - b).abs() <= 1e-12, "{s:?}: family {a}, simulator {b}");
                checked += usize::from(b > 0.0);
            }
        }
        assert!(
            checked > 10,
            "too few selections recharge anyone: {checked}"
        );
    }

    #[test]
    fn the_structured_dol_begins_from_the_landing_model_bit_for_bit() {
        let (mut config, world, setting) = small();
        config.train.epochs = 2;
        let cell = PreparedCell::new(&config, &world, setting, 5).expect("cell");
        let cover = landing_family(&world).expect("family");
        let maximizer = Maximizer::Exact;
        let setup = StructuredSetup {
            world: &world,
            family: &cover,
            events: None,
            n_g: setting.n_g,
            config: &config,
            seed: 5,
            maximizer,
        };
        let (lm, _) = train_landing(&setup, cell.splits(), &mut |_| {}).expect("trains");
        let mut tiny = config.clone();
        tiny.train.lr = 1e-300;
        let setup = StructuredSetup {
            config: &tiny,
            ..setup
        };
        let (ld, record) =
            train_landing_dol(&setup, cell.splits(), &lm, &mut |_| {}).expect("trains");
        assert!(!record.log.is_empty());
        assert_eq!(ld.best_epoch, 0);
        assert_eq!(
            dol_learn::Predictor::params(&ld.model),
            dol_learn::Predictor::params(&lm.model)
        );
        assert_eq!(ld.val_value, lm.val_value);
    }

    /// Every landing the simulator gives is among the vertices [`dol_learn::Reach`] lists for
    /// its UAV, in the paper's world, in a clustered one with stronger wind, and in the large
    /// world (2400 vertices, holes where nodes were removed), and the lists leave most vertices
    /// out.
    #[test]
    fn every_simulated_landing_is_within_its_uavs_reach() {
        for world_name in ["paper", "clustered", "large"] {
            let (mut config, _, mut setting) = small();
            if world_name == "clustered" {
                config = crate::config::Scenario::Clustered
                    .config()
                    .expect("bundled")
                    .quick();
                config.world.wind.scale_max_mps = 12.0;
            }
            if world_name == "large" {
                config = toml::from_str(include_str!("../../../../configs/large.toml"))
                    .expect("bundled");
                setting = Setting { n_a: 20, n_g: 10 };
            }
            let world = setting.world(&config).expect("the world builds");
            let [train, _, test] = contexts(&world, &config.experiment, 3);
            let discs = train
                .iter()
                .flat_map(|c| c.circles.iter().map(|k| (k.centre_m, k.radius_m)));
            let reach = dol_learn::Reach::new(world.road().xy().to_vec(), discs).expect("reach");
            let (mut landed, mut listed) = (0, 0);
            for (i, ctx) in train.iter().chain(&test).take(60).enumerate() {
                let r = dol_sim::simulate(&world, ctx, 100, 11, i as u64).expect("rollouts");
                let lists: Vec<Vec<u32>> = ctx
                    .circles
                    .iter()
                    .map(|k| {
                        let mut out = Vec::new();
                        reach.vertices_into(k.centre_m, k.radius_m, &mut out);
                        out
                    })
                    .collect();
                listed += lists.iter().map(Vec::len).sum::<usize>();
                for (j, l) in r.landings.iter().enumerate() {
                    if let Some(v) = l.vertex {
                        landed += 1;
                        assert!(
                            lists[j % r.n_uavs].binary_search(&(v as u32)).is_ok(),
                            "context {i}, UAV {}: vertex {v} is not listed",
                            j % r.n_uavs
                        );
                    }
                }
            }
            let per_uav = listed as f64 / (60 * setting.n_a) as f64;
            assert!(landed > 10_000, "{landed} landings");
            assert!(
                per_uav < 0.75 * world.road().n_vertices() as f64,
                "{per_uav} of {} vertices listed per UAV",
                world.road().n_vertices()
            );
            let wide = reach.clone().with_margin(5000.0).expect("a finite margin");
            let mut out = Vec::new();
            for k in train.iter().take(60).flat_map(|c| &c.circles) {
                wide.vertices_into(k.centre_m, k.radius_m, &mut out);
            }
            eprintln!(
                "{world_name}: {per_uav:.1} of {} vertices listed per UAV, {:.1} with 5 km more",
                world.road().n_vertices(),
                out.len() as f64 / (60 * setting.n_a) as f64
            );
        }
    }

    /// The landing model learns where each UAV of a context lands: on held-out contexts its
    /// cross-entropy against their fit rollouts' landings is well below that of the training
    /// contexts' pooled landing frequencies (the best prediction that ignores the context), and
    /// below the untrained network's.
    #[test]
    fn the_landing_model_predicts_held_out_landings_better_than_their_average() {
        let (mut config, world, setting) = small();
        config.train.epochs = 40;
        config.train.patience = 40;
        let cell = PreparedCell::new(&config, &world, setting, 6).expect("cell");
        let cover = landing_family(&world).expect("family");
        let n_vertices = cover.n_elements();
        let setup = StructuredSetup {
            world: &world,
            family: &cover,
            events: None,
            n_g: setting.n_g,
            config: &config,
            seed: 6,
            maximizer: Maximizer::Greedy,
        };
        let (lm, _) = train_landing(&setup, cell.splits(), &mut |_| {}).expect("trains");
        let landings = |c: &Prepared| {
            dol_learn::Landings::from_rollouts(&c.landings, setting.n_a, n_vertices)
                .expect("landings")
        };
        // The pooled frequencies of every outcome over the training contexts' UAVs.
        let mut pooled = vec![1e-9; n_vertices + 1];
        for c in &cell.train {
            for uav in landings(c).per_uav {
                for (o, q) in uav {
                    pooled[o] += q;
                }
            }
        }
        let total: f64 = pooled.iter().sum();
        let held_out: Vec<&Prepared> = cell.val.iter().chain(&cell.test).collect();
        let (mut model_ce, mut pooled_ce) = (0.0, 0.0);
        for c in &held_out {
            let l = landings(c);
            model_ce += lm.model.cross_entropy(&c.z, &l, 1.0, None).expect("ce");
            pooled_ce += l
                .per_uav
                .iter()
                .flat_map(|u| u.iter().map(|&(o, q)| -q * (pooled[o] / total).ln()))
                .sum::<f64>()
                / l.per_uav.len() as f64;
        }
        let zs: Vec<&[f64]> = cell.train.iter().map(|c| c.z.as_slice()).collect();
        let untrained =
            dol_learn::LandingModel::new(&zs, n_vertices, config.train.hidden, 1).expect("model");
        let untrained_ce: f64 = held_out
            .iter()
            .map(|c| {
                untrained
                    .cross_entropy(&c.z, &landings(c), 1.0, None)
                    .expect("ce")
            })
            .sum();
        let n = held_out.len() as f64;
        let (model_ce, pooled_ce, untrained_ce) = (model_ce / n, pooled_ce / n, untrained_ce / n);
        assert!(
            model_ce < 0.8 * pooled_ce && model_ce < untrained_ce,
            "held-out cross-entropy: model {model_ce:.3}, pooled frequencies {pooled_ce:.3}, untrained {untrained_ce:.3}"
        );
    }

    /// The paper's world with timed recharging and a wait shorter than the tours' loops, so
    /// that when a UAV lands matters.
    fn timed() -> (ReproConfig, World, Setting) {
        let (mut config, _, setting) = small();
        config.world.recharge.mode = dol_sim::config::RechargeMode::Timed;
        config.world.recharge.max_wait_s = 1800.0;
        let world = setting.world(&config).expect("the timed world builds");
        (config, world, setting)
    }

    #[test]
    fn the_timed_familys_value_is_the_simulators_expected_number_recharged() {
        use dol_submod::Objective as _;
        use rand::SeedableRng as _;
        let (config, world, setting) = timed();
        let cell = PreparedCell::new(&config, &world, setting, 3).expect("cell");
        let events = timed_events(&world, horizon_of(&cell.train)).expect("events");
        let family = timed_family(&world, &events).expect("family");
        let cover = landing_family(&world).expect("family");
        let n_tours = world.tours().len();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut checked, mut differs_from_coverage) = (0, 0);
        // Every training context's landings fall before the horizon (it is 1.5 × the latest).
        for c in &cell.train {
            let w = timed_landing_weights(c, &events, setting.n_a).expect("weights");
            let f = family.with_weights(&w).expect("objective");
            let w_place = landing_weights(c, world.road().n_vertices()).expect("w");
            let coverage = cover.with_weights(&w_place).expect("objective");
            for k in 1..=3 {
                let s = rand::seq::index::sample(&mut rng, n_tours, k).into_vec();
                let (a, b) = (f.value(&s).expect("value"), c.fit_table.expected(&s));
                assert!((a - b).abs() <= 1e-12, "{s:?}: family {a}, simulator {b}");
                checked += usize::from(b > 0.0);
                differs_from_coverage +=
                    usize::from((coverage.value(&s).expect("v") - b).abs() > 0.1);
            }
        }
        assert!(
            checked > 40,
            "too few selections recharge anyone: {checked}"
        );
        assert!(
            differs_from_coverage > 40,
            "timed recharging barely differs from coverage here ({differs_from_coverage}): the test would be vacuous"
        );
        assert!(events.n_events() > world.road().n_vertices());
    }

    #[test]
    fn the_structured_rows_run_under_timed_recharging() {
        let (mut config, _, _) = timed();
        config
            .validate()
            .expect("timed recharging with the structured rows is valid");
        config.train.epochs = 3;
        let setting = Setting { n_a: 6, n_g: 2 };
        let world = setting.world(&config).expect("world");
        let cell = run_cell(&config, &world, setting, 1, &[Method::TwoStage]).expect("cell runs");
        let rows: Vec<Row> = cell.evaluation.rows().collect();
        for m in [Method::TwoStage, Method::Dol] {
            let values = cell.evaluation.values(Row::Landing(m));
            assert_eq!(values.len(), config.experiment.test_contexts, "{rows:?}");
            assert!(values.iter().all(|v| (0.0..=6.0).contains(v)));
        }
        // The landing model decides at least as well as the random selection on average.
        let mean = |r: Row| {
            let v = cell.evaluation.values(r);
            v.iter().sum::<f64>() / v.len() as f64
        };
        assert!(mean(Row::Landing(Method::TwoStage)) >= mean(Row::Random));
    }
}

/// A list of numbers in JSON, with `NaN` (which JSON lacks) as `null`.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let opt: Vec<Option<f64>> = v.iter().map(|x| (!x.is_nan()).then_some(*x)).collect();
        opt.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let opt = Vec::<Option<f64>>::deserialize(d)?;
        Ok(opt.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }
}
