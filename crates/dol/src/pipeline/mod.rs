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

pub use data::{Evaluated, Prepared, RawContext, Split, contexts, fit_all, generate, prepare};
pub use evaluate::{Evaluation, Row, coverage_of, evaluate};

use anyhow::Result;
use dol_learn::{EpochLog, Example, Method, Mlp, Predictor, SelectionValue, Standardizer};
use dol_sim::{RechargeTable, World};
use dol_submod::DecayFamily;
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

/// A trained predictor with the input standardisation it was trained with.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Model {
    /// The method that trained it.
    pub method: Method,
    /// Standardisation of the raw context vector, fitted on the training contexts.
    pub standardizer: Standardizer,
    /// The network.
    pub mlp: Mlp,
    /// The epoch whose parameters were kept (0: the initialisation).
    pub best_epoch: usize,
}

impl Model {
    /// `ŵ` for a raw (unstandardised) context vector.
    #[must_use]
    pub fn predict(&self, z: &[f64]) -> Vec<f64> {
        self.mlp.predict(&self.standardizer.apply(z))
    }
}

/// The simulator's value of a selection from a recharge table (the training oracle).
struct TableValue<'a>(&'a RechargeTable);

impl SelectionValue for TableValue<'_> {
    fn value(&self, selection: &[usize]) -> f64 {
        self.0.expected(selection)
    }
}

/// The trainer's examples: standardised `z`, fitted `w`, the fit rollouts as the oracle.
fn examples<'a>(
    standardizer: &Standardizer,
    data: &[Prepared],
    oracles: &'a [TableValue<'a>],
) -> Vec<Example<'a>> {
    data.iter()
        .zip(oracles)
        .map(|(c, o)| Example {
            z: standardizer.apply(&c.z),
            w_true: c.w_true.clone(),
            oracle: o as &dyn SelectionValue,
        })
        .collect()
}

/// Trains one predictor by `method` on the prepared training and validation contexts: inputs
/// standardised on the training contexts, the network initialised from `seed`, every random draw
/// of the trainer from `seed` too. Returns the model and its per-epoch log.
///
/// # Errors
/// Invalid training options or empty splits.
pub fn train_model(
    family: &DecayFamily,
    n_g: usize,
    method: Method,
    train: &[Prepared],
    val: &[Prepared],
    config: &ReproConfig,
    seed: u64,
) -> Result<(Model, Vec<EpochLog>)> {
    let standardizer = Standardizer::fit(&train.iter().map(|c| c.z.clone()).collect::<Vec<_>>());
    let oracles_train: Vec<TableValue<'_>> =
        train.iter().map(|c| TableValue(&c.fit_table)).collect();
    let oracles_val: Vec<TableValue<'_>> = val.iter().map(|c| TableValue(&c.fit_table)).collect();
    let (train_ex, val_ex) = (
        examples(&standardizer, train, &oracles_train),
        examples(&standardizer, val, &oracles_val),
    );
    let inputs = train_ex.first().map_or(0, |e| e.z.len());
    let init = Mlp::new(
        inputs,
        config.train.hidden,
        family.n_params(),
        seed ^ 0x1217,
    );
    let mut tc = config.train.clone();
    tc.seed = seed;
    let trained = dol_learn::train(family, n_g, method, init, &train_ex, &val_ex, &tc)?;
    Ok((
        Model {
            method,
            standardizer,
            mlp: trained.model,
            best_epoch: trained.best_epoch,
        },
        trained.log,
    ))
}

/// The result of one (setting, seed) cell.
#[derive(Debug, Clone)]
pub struct CellResult {
    /// The setting.
    pub setting: Setting,
    /// The seed.
    pub seed: u64,
    /// Every row's expected number recharged on each test context.
    pub evaluation: Evaluation,
    /// Mean R² of the fits over all contexts.
    pub mean_fit_r2: f64,
    /// Each trained method's per-epoch log and kept epoch.
    pub training: Vec<TrainingRecord>,
    /// The DOL decision on the first test context (for the map).
    pub first_test_decision: Vec<usize>,
}

/// One trainer's history in a cell.
#[derive(Debug, Clone)]
pub struct TrainingRecord {
    /// The method.
    pub method: Method,
    /// One entry per epoch run.
    pub log: Vec<EpochLog>,
    /// The epoch kept.
    pub best_epoch: usize,
}

/// Runs one (setting, seed) cell in memory: [`generate`], [`prepare`] (with [`fit_all`]), every
/// method's [`train_model`], and [`evaluate`].
///
/// # Errors
/// Any step's error.
pub fn run_cell(
    config: &ReproConfig,
    world: &World,
    setting: Setting,
    seed: u64,
) -> Result<CellResult> {
    let e = &config.experiment;
    let family = family_of(world)?;
    let raw = generate(world, e, setting.n_g, seed)?;
    let [train, val, test] = raw.into_splits().map(|s| prepare(&family, s, e.ridge));
    let (train, val, test) = (train?, val?, test?);
    let mut models = Vec::new();
    let mut training = Vec::new();
    for method in Method::ALL {
        let (model, log) = train_model(&family, setting.n_g, method, &train, &val, config, seed)?;
        training.push(TrainingRecord {
            method,
            log,
            best_epoch: model.best_epoch,
        });
        models.push(model);
    }
    let train_tables: Vec<&RechargeTable> = train.iter().map(|c| &c.fit_table).collect();
    let evaluation = evaluate(
        &family,
        setting.n_g,
        &test,
        &train_tables,
        &models,
        e.random_selections,
        seed,
    )?;
    let first_test_decision = match (models.first(), test.first()) {
        (Some(m), Some(c)) => dol_learn::decide(&family, setting.n_g, &m.predict(&c.z))?,
        _ => Vec::new(),
    };
    let all: Vec<&Prepared> = train.iter().chain(&val).chain(&test).collect();
    let mean_fit_r2 = all.iter().map(|c| c.r2).sum::<f64>() / all.len() as f64;
    Ok(CellResult {
        setting,
        seed,
        evaluation,
        mean_fit_r2,
        training,
        first_test_decision,
    })
}
