//! What the trainers learn from and what they produce: the contexts of a cell ([`Splits`]), the
//! simulator as the training oracle ([`RolloutValue`]), a trained predictor ([`Model`]) and its
//! history ([`TrainingRecord`]).

use super::data::Prepared;
use super::row::Row;
use dol_learn::{EpochLog, Method, Network, Predictor, SelectionValue, Standardizer};
use dol_sim::RechargeTable;
use serde::{Deserialize, Serialize};

/// A trained predictor with the input standardisation it was trained with.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Model {
    /// The method that trained it.
    pub method: Method,
    /// Standardisation of the raw context vector, fitted on the training contexts (the flat
    /// network's input; the set encoder standardises its UAV rows itself).
    pub standardizer: Standardizer,
    /// The network: the paper's on `z`, or the set encoder (`train.predictor`).
    pub network: Network,
    /// The epoch whose parameters were kept (0: the initialisation).
    pub best_epoch: usize,
    /// The kept network's validation value.
    pub val_value: f64,
}

impl Model {
    /// `ŵ` for a raw (unstandardised) context vector.
    #[must_use]
    pub fn predict(&self, z: &[f64]) -> Vec<f64> {
        if self.network.takes_raw_z() {
            self.network.predict(z)
        } else {
            self.network.predict(&self.standardizer.apply(z))
        }
    }
}

/// The simulator's value of a selection from a recharge table (the training oracle).
pub(crate) struct RolloutValue<'a>(pub(crate) &'a RechargeTable);

impl SelectionValue for RolloutValue<'_> {
    fn value(&self, selection: &[usize]) -> f64 {
        self.0.expected(selection)
    }
}

/// The contexts a trainer learns from.
#[derive(Clone, Copy)]
pub struct Splits<'a> {
    /// Training contexts.
    pub train: &'a [Prepared],
    /// Validation contexts (early stopping).
    pub val: &'a [Prepared],
}

/// One trainer's history in a cell.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingRecord {
    /// The method.
    pub method: Method,
    /// One entry per epoch run.
    pub log: Vec<EpochLog>,
    /// The epoch kept.
    pub best_epoch: usize,
    /// The kept network's validation value (mean simulated value of its validation decisions).
    pub val_value: f64,
    /// Whether this is a structured row's record (the landing model, or DOL on it).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub landing: bool,
    /// The kept network's validation value with its decisions made at full strength (what the
    /// best full-strength row is chosen on).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_value_full: Option<f64>,
    /// Under a warm start, the epoch of two-stage's run whose network this one began from (its
    /// kept epoch): the loss curves draw this run from there. 0 for a run from a fresh network.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub starts_at: usize,
}

/// Whether a count is zero (serde's `skip_serializing_if` passes a reference).
fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl TrainingRecord {
    /// The row this record trained (`DOL`, …, `landing model`, `landing model + DOL`).
    #[must_use]
    pub fn label(&self) -> &'static str {
        if self.landing {
            Row::Landing(self.method).label()
        } else {
            self.method.label()
        }
    }
}
