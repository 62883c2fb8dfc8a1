//! Trainers: decision-oriented (DOL), model-free DOL and two-stage, with identical data, network,
//! optimiser, epochs and early-stopping rule.

use std::time::Instant;

use dol_submod::{
    Baseline, Cardinality, DecayFamily, GradSample, LinearObjective, Objective, Regularizer,
    Scratch, SmoothedGreedy, lazy_greedy, score_function,
};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::mlp::{Adam, Predictor};

/// A family of objectives linear in their weights, over a fixed ground set (the trainers are
/// generic over it; the paper's [`DecayFamily`] is one).
pub trait LinearFamily: Sync {
    /// The objective for one weight vector.
    type Objective<'a>: LinearObjective
    where
        Self: 'a;
    /// Items of the ground set.
    fn n_items(&self) -> usize;
    /// Length of the weight vector.
    fn n_params(&self) -> usize;
    /// The objective with weights `w`.
    ///
    /// # Errors
    /// If `w` is invalid for the family.
    fn objective<'a>(&'a self, w: &'a [f64]) -> Result<Self::Objective<'a>>;
}

impl LinearFamily for DecayFamily {
    type Objective<'a> = dol_submod::DecayObjective<'a>;
    fn n_items(&self) -> usize {
        DecayFamily::n_items(self)
    }
    fn n_params(&self) -> usize {
        DecayFamily::n_params(self)
    }
    fn objective<'a>(&'a self, w: &'a [f64]) -> Result<Self::Objective<'a>> {
        Ok(self.with_weights(w)?)
    }
}

/// The value we ultimately care about for a selection (the simulator's expected number of UAVs
/// recharged, for us).
pub trait SelectionValue: Sync {
    /// The value of `selection`.
    fn value(&self, selection: &[usize]) -> f64;
}

impl<F: Fn(&[usize]) -> f64 + Sync> SelectionValue for F {
    fn value(&self, selection: &[usize]) -> f64 {
        self(selection)
    }
}

/// One training or validation context.
pub struct Example<'a> {
    /// The (standardised) context vector.
    pub z: Vec<f64>,
    /// The fitted true weights.
    pub w_true: Vec<f64>,
    /// The simulator's value of a selection in this context (training rollouts).
    pub oracle: &'a dyn SelectionValue,
}

/// How the network is trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Decision loss through the smoothed greedy, `Q(S) = f(S, w_true)` (the paper).
    Dol,
    /// Decision loss through the smoothed greedy, `Q(S)` = the simulator's expected value.
    ModelFree,
    /// Mean squared error between `ŵ` and `w_true`.
    TwoStage,
}

/// Training options, shared by all methods.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Passes over the training contexts.
    pub epochs: usize,
    /// Contexts per gradient step (the paper: 40).
    pub batch: usize,
    /// Adam step size.
    pub lr: f64,
    /// Smoothed-greedy samples per context per step (DOL, model-free).
    pub samples: usize,
    /// Smoothing strength ε of the entropy regulariser (DOL, model-free).
    pub epsilon: f64,
    /// Stop after this many epochs without a better validation value.
    pub patience: usize,
    /// Hidden units.
    pub hidden: usize,
    /// Seed of the initialisation, the shuffles and the sampler.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            epochs: 60,
            batch: 40,
            lr: 1e-3,
            samples: 10,
            epsilon: 0.2,
            patience: 15,
            hidden: 64,
            seed: 0,
        }
    }
}

impl TrainConfig {
    /// Checks every option.
    ///
    /// # Errors
    /// [`LearnError::Option`] naming it.
    pub fn validate(&self) -> Result<()> {
        let bad = |field, reason: &str| {
            Err(LearnError::Option {
                field,
                reason: reason.into(),
            })
        };
        if self.epochs == 0 {
            return bad("epochs", "must be at least 1");
        }
        if self.batch == 0 {
            return bad("batch", "must be at least 1");
        }
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return bad("lr", "must be finite and > 0");
        }
        if self.samples < 2 {
            return bad("samples", "must be at least 2 (leave-one-out baseline)");
        }
        if !(self.epsilon > 0.0 && self.epsilon.is_finite()) {
            return bad("epsilon", "must be finite and > 0");
        }
        if self.hidden == 0 {
            return bad("hidden", "must be at least 1");
        }
        Ok(())
    }
}

/// Metrics of one epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    /// Epoch (1-based).
    pub epoch: usize,
    /// Mean regret `f(S*(w), w) − f(greedy(ŵ), w)` over training contexts.
    pub train_regret: f64,
    /// The same over validation contexts.
    pub val_regret: f64,
    /// Mean squared error of `ŵ` against `w_true`, training contexts.
    pub train_mse: f64,
    /// The same, validation contexts.
    pub val_mse: f64,
    /// Mean simulator value of greedy(ŵ) over validation contexts (the early-stopping criterion).
    pub val_value: f64,
    /// Wall time of the epoch's training steps (s).
    pub seconds: f64,
}

/// A trained predictor and its history.
#[derive(Debug, Clone)]
pub struct Trained<P> {
    /// The parameters of the best epoch by validation value.
    pub model: P,
    /// One entry per epoch run.
    pub log: Vec<EpochLog>,
    /// The epoch whose parameters were kept (0: the initialisation).
    pub best_epoch: usize,
}

/// The greedy decision under weights `w`.
///
/// # Errors
/// If `w` is invalid for the family.
pub fn decide<F: LinearFamily>(family: &F, k: usize, w: &[f64]) -> Result<Vec<usize>> {
    let obj = family.objective(w)?;
    Ok(lazy_greedy(&obj, &Cardinality::new(family.n_items(), k)?)?.items)
}

struct Metrics {
    regret: f64,
    mse: f64,
    value: f64,
}

fn evaluate<F: LinearFamily, P: Predictor>(
    family: &F,
    k: usize,
    model: &P,
    examples: &[Example<'_>],
    optimum: &[f64],
) -> Result<Metrics> {
    let per: Vec<(f64, f64, f64)> = examples
        .par_iter()
        .zip(optimum)
        .map(|(ex, &opt)| {
            let w_hat = model.predict(&ex.z);
            let sel = decide(family, k, &w_hat)?;
            let truth = family.objective(&ex.w_true)?;
            let regret = opt - truth.value(&sel)?;
            let mse = w_hat
                .iter()
                .zip(&ex.w_true)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                / w_hat.len() as f64;
            Ok((regret, mse, ex.oracle.value(&sel)))
        })
        .collect::<Result<_>>()?;
    let n = per.len().max(1) as f64;
    Ok(Metrics {
        regret: per.iter().map(|p| p.0).sum::<f64>() / n,
        mse: per.iter().map(|p| p.1).sum::<f64>() / n,
        value: per.iter().map(|p| p.2).sum::<f64>() / n,
    })
}

/// Trains `init` by `method` on `train`, keeping the parameters of the epoch with the best mean
/// simulator value of its decisions on `val` (the same rule for every method), and stopping after
/// `patience` epochs without improvement.
///
/// Per step, for each context of the batch: DOL and model-free draw `samples` smoothed-greedy
/// selections under `ŵ = g_θ(z)`, form the score-function gradient of `E[Q(S)]` with the
/// leave-one-out baseline, and back-propagate `−∇_ŵ E[Q]` through the network; two-stage
/// back-propagates `∇_ŵ ‖ŵ − w‖² / d`. Gradients are averaged over the batch (summed in context
/// order, so results do not depend on the thread count).
///
/// # Errors
/// Invalid options, empty data, or weights the family rejects.
#[allow(clippy::too_many_arguments)]
pub fn train<F: LinearFamily, P: Predictor>(
    family: &F,
    k: usize,
    method: Method,
    init: P,
    train: &[Example<'_>],
    val: &[Example<'_>],
    config: &TrainConfig,
) -> Result<Trained<P>> {
    config.validate()?;
    if train.is_empty() || val.is_empty() {
        return Err(LearnError::Data(
            "training and validation sets must be nonempty".into(),
        ));
    }
    let optimum = |examples: &[Example<'_>]| -> Result<Vec<f64>> {
        examples
            .par_iter()
            .map(|ex| {
                let truth = family.objective(&ex.w_true)?;
                let sel = decide(family, k, &ex.w_true)?;
                Ok(truth.value(&sel)?)
            })
            .collect()
    };
    let (opt_train, opt_val) = (optimum(train)?, optimum(val)?);
    let sg = SmoothedGreedy::new(Regularizer::Entropy, config.epsilon)?;
    let card = Cardinality::new(family.n_items(), k)?;
    let n_params = init.params().len();
    let mut model = init;
    let mut adam = Adam::new(n_params, config.lr);
    let mut best = (
        evaluate(family, k, &model, val, &opt_val)?.value,
        0,
        model.clone(),
    );
    let mut log = Vec::with_capacity(config.epochs);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut shuffle_rng = ChaCha8Rng::seed_from_u64(config.seed);
    for epoch in 1..=config.epochs {
        let start = Instant::now();
        order.shuffle(&mut shuffle_rng);
        for (b, batch) in order.chunks(config.batch).enumerate() {
            let scale = 1.0 / batch.len() as f64;
            // At most four pieces per thread (as `dol bench smoothed-greedy` measured, finer
            // splits of a few-µs items cost more in stealing than they gain).
            let grads: Vec<Vec<f64>> = batch
                .par_iter()
                .with_min_len(batch.len().div_ceil(4 * rayon::current_num_threads()))
                .map(|&i| {
                    let ex = &train[i];
                    let w_hat = model.predict(&ex.z);
                    let upstream: Vec<f64> = match method {
                        Method::TwoStage => {
                            let d = w_hat.len() as f64;
                            w_hat
                                .iter()
                                .zip(&ex.w_true)
                                .map(|(a, b)| 2.0 * (a - b) / d * scale)
                                .collect()
                        }
                        Method::Dol | Method::ModelFree => {
                            let obj = family.objective(&w_hat)?;
                            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
                            rng.set_stream(((epoch as u64) << 40) | ((b as u64) << 20) | i as u64);
                            let mut samples = vec![GradSample::default(); config.samples];
                            sg.sample_many_with_gradient(
                                &obj,
                                &card,
                                &mut rng,
                                &mut Scratch::new(),
                                &mut samples,
                            )?;
                            let q: Vec<f64> = samples
                                .iter()
                                .map(|s| match method {
                                    Method::ModelFree => ex.oracle.value(&s.items),
                                    _ => {
                                        s.features.iter().zip(&ex.w_true).map(|(p, w)| p * w).sum()
                                    }
                                })
                                .collect();
                            let scores: Vec<&[f64]> =
                                samples.iter().map(|s| s.grad_ln_prob.as_slice()).collect();
                            let mut g = vec![0.0; w_hat.len()];
                            score_function(&q, &scores, Baseline::LeaveOneOut, &mut g)?;
                            g.iter().map(|v| -v * scale).collect()
                        }
                    };
                    let mut grad = vec![0.0; n_params];
                    model.accumulate_gradient(&ex.z, &upstream, &mut grad);
                    Ok(grad)
                })
                .collect::<Result<_>>()?;
            let mut total = vec![0.0; n_params];
            for g in &grads {
                for (t, v) in total.iter_mut().zip(g) {
                    *t += v;
                }
            }
            adam.step(model.params_mut(), &total);
        }
        let seconds = start.elapsed().as_secs_f64();
        let (tr, va) = (
            evaluate(family, k, &model, train, &opt_train)?,
            evaluate(family, k, &model, val, &opt_val)?,
        );
        log.push(EpochLog {
            epoch,
            train_regret: tr.regret,
            val_regret: va.regret,
            train_mse: tr.mse,
            val_mse: va.mse,
            val_value: va.value,
            seconds,
        });
        if va.value > best.0 {
            best = (va.value, epoch, model.clone());
        } else if epoch - best.1 >= config.patience {
            break;
        }
    }
    Ok(Trained {
        model: best.2,
        log,
        best_epoch: best.1,
    })
}
