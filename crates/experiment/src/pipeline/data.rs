//! Steps 1 and 2: contexts and their simulated values, then the fitted true weights.

use crate::error::{ExperimentError, Result};
use dol_learn::{Fit, fit_weights};
use dol_sim::{Context, RechargeTable, Rollouts, World, simulate};
use dol_streams::Purpose;
use dol_submod::{DecayFamily, LinearObjective};
use rand::seq::index::sample;
use rayon::prelude::*;

use crate::config::ExperimentConfig;

/// The three splits of a cell's contexts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Training contexts.
    Train,
    /// Validation contexts (early stopping, and every choice of option).
    Val,
    /// Test contexts (the table; never used for a choice).
    Test,
}

impl Split {
    /// The three, in the order their contexts are drawn.
    pub const ALL: [Self; 3] = [Self::Train, Self::Val, Self::Test];

    /// The file-name prefix (`train_z.npy`, …).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Val => "val",
            Self::Test => "test",
        }
    }

    /// The number of context `i` of the split in the rollout and selection streams
    /// ([`dol_streams::context`]): splits are 2²⁰ contexts apart, so no two contexts of a cell
    /// share a stream (context number `n` uses [`dol_streams::rollout_context`]`(n, false)` =
    /// `2 n` for its fit rollouts and `2 n + 1` for its evaluation).
    ///
    /// # Errors
    /// [`dol_streams::StreamError`] for `i` past 2²⁰ (the config's limit on contexts is lower).
    pub fn context_number(self, i: usize) -> Result<u64, dol_streams::StreamError> {
        dol_streams::context(self as u64, i as u64)
    }

    fn size(self, e: &ExperimentConfig) -> usize {
        match self {
            Self::Train => e.train_contexts,
            Self::Val => e.val_contexts,
            Self::Test => e.test_contexts,
        }
    }
}

/// The selections evaluated in one context and their simulated values: what the fit is made from.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluated {
    /// Every single tour, then `fit_selections` random feasible selections.
    pub selections: Vec<Vec<usize>>,
    /// The simulator's expected number recharged of each (fit rollouts).
    pub values: Vec<f64>,
}

/// One context's raw data: what `dol generate` writes.
#[derive(Debug, Clone)]
pub struct RawContext {
    /// The context vector `z` (unstandardised).
    pub z: Vec<f64>,
    /// Rollouts for the fit and the training values.
    pub fit_rollouts: Rollouts,
    /// Their recharge table.
    pub fit_table: RechargeTable,
    /// Fresh rollouts for the evaluation, and their table (test contexts only).
    pub eval: Option<(Rollouts, RechargeTable)>,
    /// The evaluated selections.
    pub evaluated: Evaluated,
}

/// A cell's raw data, per split.
#[derive(Debug, Clone)]
pub struct RawData {
    splits: [Vec<RawContext>; 3],
}

impl RawData {
    /// The contexts of `split`.
    #[must_use]
    pub fn split(&self, split: Split) -> &[RawContext] {
        &self.splits[split as usize]
    }

    /// The contexts of every split, by value.
    #[must_use]
    pub fn into_splits(self) -> [Vec<RawContext>; 3] {
        self.splits
    }
}

/// The contexts of a cell: drawn in order (training, validation, test) from the ChaCha8 stream
/// `n_a` of `seed` ([`Purpose::Contexts`]).
#[must_use]
pub fn contexts(world: &World, e: &ExperimentConfig, seed: u64) -> [Vec<Context>; 3] {
    let mut rng = Purpose::Contexts.rng(seed, world.config().uav.n_uavs as u64);
    Split::ALL.map(|s| {
        (0..s.size(e))
            .map(|_| Context::sample(world, &mut rng))
            .collect()
    })
}

/// Step 1: a cell's contexts and, per context (in parallel, one stream each, so the thread count
/// changes nothing): `fit_rollouts` rollouts (context index `2i`), the values of every single tour
/// and of `fit_selections` random selections of `n_g` tours, and for test contexts
/// `eval_rollouts` fresh rollouts (index `2i + 1`).
///
/// # Errors
/// An invalid context (cannot happen for sampled ones).
pub fn generate(world: &World, e: &ExperimentConfig, n_g: usize, seed: u64) -> Result<RawData> {
    let (mode, wait) = (
        world.config().recharge.mode,
        world.config().recharge.max_wait_s,
    );
    let n_tours = world.tours().len();
    let per_split = |split: Split, ctxs: &[Context]| -> Result<Vec<RawContext>> {
        ctxs.par_iter()
            .enumerate()
            .map(|(i, ctx)| {
                let number = split.context_number(i)?;
                let fit_index = dol_streams::rollout_context(number, false)?;
                let fit_rollouts = simulate(world, ctx, e.fit_rollouts, seed, fit_index)?;
                let fit_table = RechargeTable::new(world, &fit_rollouts, mode, wait);
                let mut rng = Purpose::FitSelections.rng(seed, number);
                let mut selections: Vec<Vec<usize>> = (0..n_tours).map(|t| vec![t]).collect();
                selections.extend(
                    (0..e.fit_selections).map(|_| sample(&mut rng, n_tours, n_g).into_vec()),
                );
                let values = selections.iter().map(|s| fit_table.expected(s)).collect();
                let eval = if split == Split::Test {
                    let eval_index = dol_streams::rollout_context(number, true)?;
                    let fresh = simulate(world, ctx, e.eval_rollouts, seed, eval_index)?;
                    let table = RechargeTable::new(world, &fresh, mode, wait);
                    Some((fresh, table))
                } else {
                    None
                };
                Ok(RawContext {
                    z: ctx.features(),
                    fit_rollouts,
                    fit_table,
                    eval,
                    evaluated: Evaluated { selections, values },
                })
            })
            .collect()
    };
    let [train, val, test] = contexts(world, e, seed);
    Ok(RawData {
        splits: [
            per_split(Split::Train, &train)?,
            per_split(Split::Val, &val)?,
            per_split(Split::Test, &test)?,
        ],
    })
}

/// Step 2: the fitted true weights of each context, `argmin_{w ≥ 0} ‖Φw − f‖² + ξ‖w‖²` over its
/// evaluated selections (in parallel).
///
/// # Errors
/// A selection with an item outside the family, or data the fit rejects.
pub fn fit_all(family: &DecayFamily, contexts: &[&Evaluated], ridge: f64) -> Result<Vec<Fit>> {
    let ones = vec![1.0; family.n_params()];
    let phi = family.with_weights(&ones)?;
    contexts
        .par_iter()
        .map(|c| {
            let features: Vec<Vec<f64>> = c
                .selections
                .iter()
                .map(|s| phi.features(s))
                .collect::<Result<_, _>>()?;
            Ok(fit_weights(&features, &c.values, ridge)?)
        })
        .collect()
}

/// One context ready for training and evaluation.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The context vector (unstandardised).
    pub z: Vec<f64>,
    /// The fitted true weights.
    pub w_true: Vec<f64>,
    /// The fit's R².
    pub r2: f64,
    /// The fit rollouts' table (the training oracle; the simulator oracle's input).
    pub fit_table: RechargeTable,
    /// The fresh rollouts' table (test contexts).
    pub eval_table: Option<RechargeTable>,
    /// The fit rollouts' landing vertices, rollout-major (`None`: stranded): the landing
    /// model's training data.
    pub landings: Vec<Option<usize>>,
    /// The fit rollouts' landing times (s), rollout-major as `landings` (for a stranded UAV, the
    /// time it reached the trigger): the landing-time model's data.
    pub landing_times: Vec<f64>,
}

/// Fits every context of `raw` ([`fit_all`]) and keeps what training and evaluation need.
///
/// # Errors
/// As [`fit_all`].
pub fn prepare(family: &DecayFamily, raw: Vec<RawContext>, ridge: f64) -> Result<Vec<Prepared>> {
    let fits = fit_all(
        family,
        &raw.iter().map(|c| &c.evaluated).collect::<Vec<_>>(),
        ridge,
    )?;
    if fits.len() != raw.len() {
        return Err(ExperimentError::Data(format!(
            "{} fits for {} contexts",
            fits.len(),
            raw.len()
        )));
    }
    Ok(raw
        .into_iter()
        .zip(fits)
        .map(|(c, fit)| Prepared {
            landings: c.fit_rollouts.landings.iter().map(|l| l.vertex).collect(),
            landing_times: c.fit_rollouts.landings.iter().map(|l| l.time_s).collect(),
            z: c.z,
            w_true: fit.w,
            r2: fit.r2,
            fit_table: c.fit_table,
            eval_table: c.eval.map(|e| e.1),
        })
        .collect())
}
