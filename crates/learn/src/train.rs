//! The loop every trainer shares (DOL, model-free DOL, two-stage, PFYL, SPO+ and the landing
//! model): one epoch in batches, the early-stopping rule, and [`Trainer`], which joins them, with
//! identical data, network, optimiser, epochs and stopping rule for every method.

use std::time::Instant;

use dol_streams::Purpose;
use dol_submod::{Maximizer, Objective};
use rand::seq::SliceRandom;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};
use crate::loss::Loss;
use crate::mlp::{Adam, Predictor};
use crate::spec::{Example, LinearFamily, Method, TrainConfig, decide_with};

/// Metrics of one epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    /// Epoch (1-based).
    pub epoch: usize,
    /// Mean regret `f(S*(w), w) − f(greedy(ŵ), w)` over the first
    /// [`TRAIN_DIAGNOSTIC_CONTEXTS`] training contexts (a diagnostic: nothing is chosen by it).
    pub train_regret: f64,
    /// The same over validation contexts, with the trainer's maximiser
    /// ([`Trainer::deciding_by`]) in place of greedy.
    pub val_regret: f64,
    /// Mean squared error of `ŵ` against `w_true`, the same training contexts.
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
    /// The kept parameters' validation value (mean simulated value of their decisions).
    pub best_val_value: f64,
}

pub(crate) struct Metrics {
    pub(crate) regret: f64,
    pub(crate) mse: f64,
    pub(crate) value: f64,
}

/// Mean regret, weight MSE and simulated value of `model`'s decisions (by `maximizer`) on `examples`,
/// against each example's `optimum`.
pub(crate) fn metrics_of<F: LinearFamily, P: Predictor>(
    family: &F,
    k: usize,
    model: &P,
    examples: &[&Example<'_>],
    optimum: &[f64],
    maximizer: Maximizer,
) -> Result<Metrics> {
    let per: Vec<(f64, f64, f64)> = examples
        .par_iter()
        .zip(optimum)
        .map(|(ex, &opt)| {
            let w_hat = model.predict(&ex.z);
            let sel = decide_with(family, k, &w_hat, maximizer)?;
            let truth = family.with_weights(&ex.w_true)?;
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

/// The early-stopping rule (the same for every method): keep the parameters of the epoch with the
/// best validation value, stop after `patience` epochs without a better one.
#[derive(Debug, Clone)]
pub struct EarlyStopping<P> {
    patience: usize,
    best_value: f64,
    best_epoch: usize,
    best: P,
}

impl<P: Clone> EarlyStopping<P> {
    /// Starts from the initial parameters `model` (epoch 0) and their validation value.
    pub fn new(patience: usize, value: f64, model: &P) -> Self {
        Self {
            patience,
            best_value: value,
            best_epoch: 0,
            best: model.clone(),
        }
    }

    /// Records `epoch`'s validation value; keeps `model` if it is strictly better than every
    /// earlier one. Returns whether to stop.
    pub fn observe(&mut self, epoch: usize, value: f64, model: &P) -> bool {
        if value > self.best_value {
            self.best_value = value;
            self.best_epoch = epoch;
            self.best = model.clone();
            false
        } else {
            epoch - self.best_epoch >= self.patience
        }
    }

    /// The kept parameters, their epoch and their validation value.
    pub fn into_best(self) -> (P, usize, f64) {
        (self.best, self.best_epoch, self.best_value)
    }
}

/// The training examples with each one's [`Loss::target`] (computed once, before the first epoch).
#[derive(Clone, Copy)]
pub struct TrainingSet<'a, 'e> {
    /// The examples.
    pub examples: &'a [Example<'e>],
    /// `targets[i]` is `examples[i]`'s target.
    pub targets: &'a [Vec<f64>],
}

/// One pass over the training contexts in `order`, in batches of `config.batch`: per batch, every
/// context's `∂L/∂ŵ` from `loss` (given each example's [`Loss::target`] in `targets`) chained
/// through `model`, averaged over the batch (summed in
/// context order, so the thread count does not change the result), then one Adam step.
///
/// # Errors
/// As [`Loss::gradient`].
pub fn run_epoch<F: LinearFamily, P: Predictor>(
    loss: &Loss<'_, F>,
    model: &mut P,
    adam: &mut Adam,
    data: TrainingSet<'_, '_>,
    order: &[usize],
    epoch: usize,
    config: &TrainConfig,
) -> Result<()> {
    let TrainingSet {
        examples: train,
        targets,
    } = data;
    let n_params = model.params().len();
    let mut gradient = BatchGradient::new(n_params, config.batch.min(order.len()));
    for (b, batch) in order.chunks(config.batch).enumerate() {
        let scale = 1.0 / batch.len() as f64;
        let current = &*model;
        let total = gradient.sum(batch, |i, grad| {
            let ex = &train[i];
            let stream = dol_streams::gradient(epoch as u64, b as u64, i as u64)?;
            current.chain(
                &ex.z,
                |w_hat| -> Result<Vec<f64>> {
                    Ok(loss
                        .gradient_given(w_hat, ex, &targets[i], stream)?
                        .iter()
                        .map(|g| g * scale)
                        .collect())
                },
                grad,
            )
        })?;
        adam.step(model.params_mut(), total);
        if model.params().iter().any(|p| !p.is_finite()) {
            return Err(LearnError::Diverged {
                field: "lr",
                epoch,
                batch: b,
                lr: config.lr,
            });
        }
    }
    Ok(())
}

/// Bytes of per-example gradient buffers [`BatchGradient::sum`] fills before it sums them.
const GRADIENT_BUFFER_BYTES: usize = 8 << 20;

/// Entries of the sum one task of [`BatchGradient::sum`] adds up.
const SUM_BLOCK: usize = 4096;

/// A batch's gradient: the per-example buffers and their sum, reused across batches (at a
/// per-vertex family's 7200 outputs a network has ~470k parameters, and fresh buffers of that
/// size cost page faults at every example).
pub(crate) struct BatchGradient {
    grads: Vec<Vec<f64>>,
    total: Vec<f64>,
}

impl BatchGradient {
    /// Buffers of a model of `n_params` parameters for batches of up to `batch` examples: as
    /// many as fit in [`GRADIENT_BUFFER_BYTES`] (at least one, at most `batch`).
    pub(crate) fn new(n_params: usize, batch: usize) -> Self {
        let fit = GRADIENT_BUFFER_BYTES / (8 * n_params.max(1));
        Self {
            grads: vec![vec![0.0; n_params]; fit.clamp(1, batch.max(1))],
            total: vec![0.0; n_params],
        }
    }

    /// `Σ_{i ∈ batch} ∇_i` in the batch's order, where `grad_of(i, grad)` adds example `i`'s
    /// gradient to a zeroed `grad`. The examples run in parallel, as many at a time as there
    /// are buffers, and each group's buffers are added into the sum (in parallel over blocks of
    /// entries) before the next group starts: each entry is the same sum, `((0 + ∇₁) + ∇₂) + …`,
    /// to the bit, whatever the number of buffers or threads. Buffers of a few megabytes in all
    /// stay in the cache between their filling and their sum; one buffer per example of a batch
    /// of 40 for the large world's landing model (1.2 MB each) would not.
    ///
    /// # Errors
    /// The first error of `grad_of`.
    pub(crate) fn sum(
        &mut self,
        batch: &[usize],
        grad_of: impl Fn(usize, &mut [f64]) -> Result<()> + Sync,
    ) -> Result<&[f64]> {
        let Self { grads, total } = self;
        total.fill(0.0);
        for group in batch.chunks(grads.len().max(1)) {
            let grads = &mut grads[..group.len()];
            // At most four pieces per thread (as `dol bench smoothed-greedy` measured, finer
            // splits of a few-µs items cost more in stealing than they gain).
            grads
                .par_iter_mut()
                .zip(group.par_iter())
                .with_min_len(group.len().div_ceil(4 * rayon::current_num_threads()))
                .try_for_each(|(grad, &i)| {
                    grad.fill(0.0);
                    grad_of(i, grad)
                })?;
            let grads = &*grads;
            total
                .par_chunks_mut(SUM_BLOCK)
                .enumerate()
                .for_each(|(c, t)| {
                    let at = c * SUM_BLOCK;
                    for g in grads {
                        for (t, v) in t.iter_mut().zip(&g[at..]) {
                            *t += v;
                        }
                    }
                });
        }
        Ok(total)
    }
}

/// A training run, built and then run (as argmin's executor is): the family and the number of
/// items a decision chooses, the options, the seed of its random streams, and an optional
/// observer of each epoch's log.
///
/// `Trainer::new(family, k, &config, seed).observe(&mut log_line).run(method, init, &train, &val)`
/// trains `init` by `method` on `train` with [`run_epoch`], keeping the parameters of the epoch
/// with the best mean simulator value of its decisions on `val` and stopping after `patience`
/// epochs without improvement ([`EarlyStopping`], the same rule for every method).
pub struct Trainer<'a, F> {
    family: &'a F,
    k: usize,
    config: &'a TrainConfig,
    seed: u64,
    maximizer: Maximizer,
    observe: Option<&'a mut dyn FnMut(&EpochLog)>,
}

impl<'a, F: LinearFamily> Trainer<'a, F> {
    /// A run over `family`, choosing `k` items, with `config`, drawing its shuffles and its
    /// gradient samples from the streams of `seed` ([`Purpose::Shuffle`],
    /// [`Purpose::Gradient`]); its validation decisions by greedy (the paper's) unless
    /// [`deciding_by`](Self::deciding_by) says otherwise.
    #[must_use]
    pub fn new(family: &'a F, k: usize, config: &'a TrainConfig, seed: u64) -> Self {
        Self {
            family,
            k,
            config,
            seed,
            maximizer: Maximizer::Greedy,
            observe: None,
        }
    }

    /// Makes the validation decisions of early stopping (and the validation regret's
    /// reference) by `maximizer`.
    #[must_use]
    pub fn deciding_by(self, maximizer: Maximizer) -> Self {
        Self { maximizer, ..self }
    }

    /// Calls `observe` with each epoch's log as it ends (for progress lines).
    #[must_use]
    pub fn observe(self, observe: &'a mut dyn FnMut(&EpochLog)) -> Self {
        Self {
            observe: Some(observe),
            ..self
        }
    }

    /// Trains `init` by `method` on `train`, stopping early on `val`.
    ///
    /// # Errors
    /// Invalid options, empty data, or weights the family rejects.
    pub fn run<P: Predictor>(
        self,
        method: Method,
        init: P,
        train: &[Example<'_>],
        val: &[Example<'_>],
    ) -> Result<Trained<P>> {
        let Self {
            family,
            k,
            config,
            seed,
            maximizer,
            observe,
        } = self;
        let mut ignore = |_: &EpochLog| {};
        let observe: &mut dyn FnMut(&EpochLog) = match observe {
            Some(o) => o,
            None => &mut ignore,
        };
        run_training(
            (family, k, maximizer),
            method,
            init,
            (train, val),
            (config, seed),
            observe,
        )
    }
}

/// The body of [`Trainer::run`].
fn run_training<F: LinearFamily, P: Predictor>(
    (family, k, maximizer): (&F, usize, Maximizer),
    method: Method,
    init: P,
    (train, val): (&[Example<'_>], &[Example<'_>]),
    (config, seed): (&TrainConfig, u64),
    observe: &mut dyn FnMut(&EpochLog),
) -> Result<Trained<P>> {
    config.validate()?;
    if train.is_empty() || val.is_empty() {
        return Err(LearnError::Data(
            "training and validation sets must be nonempty".into(),
        ));
    }
    let weights = train.iter().flat_map(|ex| &ex.w_true);
    let mean_weight = weights.clone().sum::<f64>() / weights.count().max(1) as f64;
    let sigma = config.pfyl_sigma * mean_weight.max(f64::MIN_POSITIVE);
    // The decisions PFYL and SPO+ compare against do not change with the epoch: once per example.
    let first = Loss::new(family, k, method, config, seed, config.epsilon_at(1), sigma)?;
    let targets: Vec<Vec<f64>> = train
        .par_iter()
        .map(|ex| first.target(ex))
        .collect::<Result<_>>()?;
    let mut adam = Adam::new(init.params().len(), config.lr);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut shuffle_rng = Purpose::Shuffle.rng(seed, 0);
    let (train_refs, val_refs): (Vec<&Example<'_>>, Vec<&Example<'_>>) =
        (train.iter().collect(), val.iter().collect());
    fit_epochs(
        (family, k, maximizer),
        init,
        (&train_refs, &val_refs),
        config,
        observe,
        &mut |model: &mut P, epoch| {
            order.shuffle(&mut shuffle_rng);
            let loss = Loss::new(
                family,
                k,
                method,
                config,
                seed,
                config.epsilon_at(epoch),
                sigma,
            )?;
            run_epoch(
                &loss,
                model,
                &mut adam,
                TrainingSet {
                    examples: train,
                    targets: &targets,
                },
                &order,
                epoch,
                config,
            )
        },
    )
}

/// The training contexts (the first ones) whose decisions the log's training columns describe.
pub const TRAIN_DIAGNOSTIC_CONTEXTS: usize = 50;

/// The epoch loop every trainer shares: up to `config.epochs` calls of `step` (one epoch's
/// updates of the model, given the epoch's 1-based number), each followed by the metrics of the
/// model's decisions on the first [`TRAIN_DIAGNOSTIC_CONTEXTS`] training contexts (by greedy:
/// a diagnostic of the log) and on the validation ones (by `maximizer`), the log's entry,
/// `observe`, and the early-stopping rule.
///
/// # Errors
/// A context the model cannot read ([`Predictor::check_input`], naming it), as `step`, or
/// weights the family rejects.
pub(crate) fn fit_epochs<F: LinearFamily, P: Predictor>(
    (family, k, maximizer): (&F, usize, Maximizer),
    init: P,
    (train, val): (&[&Example<'_>], &[&Example<'_>]),
    config: &TrainConfig,
    observe: &mut dyn FnMut(&EpochLog),
    step: &mut dyn FnMut(&mut P, usize) -> Result<()>,
) -> Result<Trained<P>> {
    for (split, examples) in [("training", train), ("validation", val)] {
        for (i, ex) in examples.iter().enumerate() {
            init.check_input(&ex.z)
                .map_err(|e| LearnError::Data(format!("{split} context {i}: {e}")))?;
        }
    }
    // The log's training columns are a diagnostic: its first contexts suffice, and every epoch
    // would otherwise predict the whole training set once more than it trains on it.
    let train = &train[..train.len().min(TRAIN_DIAGNOSTIC_CONTEXTS)];
    let (opt_train, opt_val) = (
        optima_of(family, k, train, Maximizer::Greedy)?,
        optima_of(family, k, val, maximizer)?,
    );
    let mut model = init;
    let initial = metrics_of(family, k, &model, val, &opt_val, maximizer)?.value;
    let mut stopping = EarlyStopping::new(config.patience, initial, &model);
    let mut log = Vec::with_capacity(config.epochs);
    for epoch in 1..=config.epochs {
        let start = Instant::now();
        step(&mut model, epoch)?;
        let seconds = start.elapsed().as_secs_f64();
        let (tr, va) = (
            metrics_of(family, k, &model, train, &opt_train, Maximizer::Greedy)?,
            metrics_of(family, k, &model, val, &opt_val, maximizer)?,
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
        if let Some(last) = log.last() {
            observe(last);
        }
        if stopping.observe(epoch, va.value, &model) {
            break;
        }
    }
    let (model, best_epoch, best_val_value) = stopping.into_best();
    Ok(Trained {
        model,
        log,
        best_epoch,
        best_val_value,
    })
}

/// `f(decision(w), w)` for each example's true weights: the reference of the regret.
pub(crate) fn optima_of<F: LinearFamily>(
    family: &F,
    k: usize,
    examples: &[&Example<'_>],
    maximizer: Maximizer,
) -> Result<Vec<f64>> {
    examples
        .par_iter()
        .map(|ex| {
            let truth = family.with_weights(&ex.w_true)?;
            let sel = decide_with(family, k, &ex.w_true, maximizer)?;
            Ok(truth.value(&sel)?)
        })
        .collect()
}
