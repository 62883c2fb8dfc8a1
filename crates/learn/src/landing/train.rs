//! The landing model's two-stage training: cross-entropy on the raw landings.

use rand::seq::SliceRandom;

use super::data::LandingExample;
use super::model::LandingModel;
use crate::error::{LearnError, Result};
use crate::mlp::{Adam, Predictor};
use crate::spec::{Example, LinearFamily, TrainConfig};
use crate::train::{EpochLog, Trained};
use dol_submod::Maximizer;

/// A predictor with a landing model's place network as its parameters, trained by that
/// network's cross-entropy ([`train_landing_model`]).
pub trait PlaceModel: Predictor {
    /// The place network.
    fn place(&self) -> &LandingModel;
}

impl PlaceModel for LandingModel {
    fn place(&self) -> &LandingModel {
        self
    }
}

/// Trains `init`'s place network ([`PlaceModel`]: a landing model, or one
/// deciding through a timed family) by cross-entropy on the training contexts' raw landings (Adam, batches of
/// `config.batch` contexts, gradients summed in context order, in an order shuffled by the
/// stream of `seed`), keeping the epoch whose
/// validation decisions (`maximizer` on `family` with the predicted weights, choosing `k`) recharge
/// most on average — the rule every method shares ([`EarlyStopping`](crate::EarlyStopping)). `observe` sees each
/// epoch's log; its regret and MSE columns are those of the decisions and weights, as for the
/// other trainers.
///
/// # Errors
/// Invalid options, empty data, malformed landings, or a diverging network.
pub fn train_landing_model<F: LinearFamily, M: PlaceModel>(
    (family, k, maximizer): (&F, usize, Maximizer),
    init: M,
    train: &[LandingExample<'_>],
    val: &[Example<'_>],
    (config, seed): (&TrainConfig, u64),
    observe: &mut dyn FnMut(&EpochLog),
) -> Result<Trained<M>> {
    config.validate()?;
    if train.is_empty() || val.is_empty() {
        return Err(LearnError::Data(
            "training and validation sets must be nonempty".into(),
        ));
    }
    let train_ex: Vec<&Example<'_>> = train.iter().map(|t| &t.example).collect();
    let val_ex: Vec<&Example<'_>> = val.iter().collect();
    let lr = config.landing_lr;
    let mut adam = Adam::new(init.params().len(), lr);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut shuffle_rng = dol_streams::Purpose::Shuffle.rng(seed, 0);
    let n_params = init.params().len();
    let mut gradient = crate::train::BatchGradient::new(n_params, config.batch.min(order.len()));
    crate::train::fit_epochs(
        (family, k, maximizer),
        init,
        (&train_ex, &val_ex),
        config,
        observe,
        &mut |model: &mut M, epoch| {
            order.shuffle(&mut shuffle_rng);
            for (b, batch) in order.chunks(config.batch).enumerate() {
                let scale = 1.0 / batch.len() as f64;
                let current = &*model;
                let total = gradient.sum(batch, |i, grad| {
                    current.place().cross_entropy(
                        &train[i].example.z,
                        &train[i].landings,
                        scale,
                        Some(grad),
                    )?;
                    Ok(())
                })?;
                adam.step(model.params_mut(), total);
                if model.params().iter().any(|p| !p.is_finite()) {
                    return Err(LearnError::Diverged {
                        field: "landing_lr",
                        epoch,
                        batch: b,
                        lr,
                    });
                }
            }
            Ok(())
        },
    )
}
