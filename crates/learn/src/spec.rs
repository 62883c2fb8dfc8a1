//! What a trainer is given: the family the predicted weights feed ([`LinearFamily`]) and how a
//! decision is made from them ([`decide`]), the examples ([`Example`], with the simulator's value
//! of a selection as [`SelectionValue`]), the methods ([`Method`]) and every option
//! ([`TrainConfig`]). The losses (`loss.rs`) and the loop (`train.rs`) are written against it.

use dol_submod::{Cardinality, Maximizer, maximize};
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// The family the trainers are generic over: dol-submod's (the paper's [`DecayFamily`](dol_submod::DecayFamily), the landing family's
/// [`CoverageFamily`](dol_submod::CoverageFamily), and any other family linear in its weights).
pub use dol_submod::LinearFamily;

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Decision loss through the smoothed greedy, `Q(S) = f(S, w_true)` (the paper).
    Dol,
    /// Decision loss through the smoothed greedy, `Q(S)` = the simulator's expected value.
    ModelFree,
    /// Mean squared error between `ŵ` and `w_true`.
    TwoStage,
    /// The perturbed Fenchel–Young loss (Berthet et al. 2020), greedy as the maximiser.
    Pfyl,
    /// The SPO+ loss (Elmachtoub & Grigas 2022), greedy as the approximate oracle.
    SpoPlus,
}

impl Method {
    /// Every method, in the order tables list them.
    pub const ALL: [Self; 5] = [
        Self::Dol,
        Self::ModelFree,
        Self::TwoStage,
        Self::Pfyl,
        Self::SpoPlus,
    ];

    /// Whether the method learns from decisions (everything but two-stage): these are the methods
    /// `warm_start` starts from two-stage's network.
    #[must_use]
    pub fn is_decision_focused(self) -> bool {
        self != Self::TwoStage
    }

    /// The name tables print.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Dol => "DOL",
            Self::ModelFree => "model-free DOL",
            Self::TwoStage => "two-stage",
            Self::Pfyl => "PFYL",
            Self::SpoPlus => "SPO+",
        }
    }

    /// The name on the command line and in file names (`dol train --method …`, `model_….json`).
    #[must_use]
    pub fn key(self) -> &'static str {
        match self {
            Self::Dol => "dol",
            Self::ModelFree => "model-free",
            Self::TwoStage => "two-stage",
            Self::Pfyl => "pfyl",
            Self::SpoPlus => "spo-plus",
        }
    }
}

/// The network every method of the paper's set-up trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PredictorKind {
    /// The paper's one-hidden-layer network on the standardised `z`.
    #[default]
    Mlp,
    /// The set encoder: one network per UAV (its circle, the wind), mean-pooled.
    Set,
}

/// How DOL and model-free DOL estimate `∇_ŵ E[Q(S)]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GradientKind {
    /// The score-function estimate over `samples` draws, leave-one-out baseline (the paper).
    #[default]
    ScoreFunction,
    /// The exact gradient by enumerating the smoothed greedy's outputs when there are at most
    /// `exact_max_outcomes` of positive probability; the score function otherwise.
    Exact,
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
    /// Start every decision-focused method (DOL, model-free DOL, PFYL, SPO+) from two-stage's
    /// kept network instead of the random initialisation; with the early-stopping rule (epoch 0
    /// is the start), such a method keeps two-stage's network unless an epoch beats it on the
    /// validation contexts.
    pub warm_start: bool,
    /// λ of the combined loss `L + λ ‖ŵ − w‖² / d` of the decision-focused methods (0: none).
    pub mse_weight: f64,
    /// DOL's gradient: `"score-function"` or `"exact"`.
    pub gradient: GradientKind,
    /// The largest support `"exact"` enumerates before falling back to the score function.
    pub exact_max_outcomes: usize,
    /// ε of the last epoch, reached geometrically from `epsilon` (empty: ε constant).
    pub epsilon_final: Option<f64>,
    /// PFYL's perturbation scale σ, relative to the mean fitted weight of the training contexts
    /// (`samples` perturbations per context and step).
    pub pfyl_sigma: f64,
    /// Adam step size of the landing model's cross-entropy training. Its loss is another than
    /// the decision losses, so its step is chosen on its own, on validation contexts (0.03: the
    /// best of 0.001, 0.003, 0.01 and 0.03 in the paper's and the clustered scenario; README).
    pub landing_lr: f64,
    /// The network of the paper's rows: `"mlp"` (the paper's, on the whole `z`) or `"set"` (the
    /// permutation-invariant set encoder over the UAVs, mean-pooled).
    pub predictor: PredictorKind,
    /// Hidden units of the landing model (its output layer has one unit per road vertex, so on
    /// large networks its size sets its cost; chosen on validation contexts).
    pub landing_hidden: usize,
    /// Whether each UAV's softmax in the landing model runs over only the road vertices it can
    /// land at ([`Reach`](crate::Reach): those within its radius plus a bound on the disc's
    /// distance to the nearest vertex), instead of every vertex. No landing of the simulator is
    /// left out; the network's size is the same.
    pub landing_reach: bool,
    /// Added to every UAV's reach under `landing_reach` (m).
    pub landing_reach_margin_m: f64,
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
            warm_start: true,
            mse_weight: 0.0,
            gradient: GradientKind::ScoreFunction,
            exact_max_outcomes: 4096,
            epsilon_final: None,
            pfyl_sigma: 0.5,
            landing_lr: 0.03,
            landing_hidden: 64,
            landing_reach: false,
            landing_reach_margin_m: 0.0,
            predictor: PredictorKind::Mlp,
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
        let count = |field, v: usize, (lo, hi): (usize, usize)| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                bad(
                    field,
                    &format!("{v} must be a whole number in [{lo}, {hi}]"),
                )
            }
        };
        let within = |field, v: f64, (lo, hi): (f64, f64)| {
            if v.is_finite() && v > lo && v <= hi {
                Ok(())
            } else {
                bad(field, &format!("{v:?} must lie in ({lo}, {hi}]"))
            }
        };
        count("epochs", self.epochs, (1, 100_000))?;
        count("batch", self.batch, (1, 100_000))?;
        within("lr", self.lr, (0.0, 10.0))?;
        count("samples", self.samples, (2, 10_000))?;
        // The smoothed greedy's one range (below it the softmax's 1/ε overflows gains of
        // ordinary size), for the first and the last epoch's ε alike.
        let (lo, hi) = dol_submod::EPSILON;
        for (field, e) in [
            ("epsilon", Some(self.epsilon)),
            ("epsilon_final", self.epsilon_final),
        ] {
            if let Some(e) = e
                && !(e.is_finite() && (lo..=hi).contains(&e))
            {
                return bad(
                    field,
                    &format!(
                        "{} is out of range: ε must lie in [1e-6, 1e6] (smaller overflows the smoothed greedy's softmax, larger is uniform)",
                        dol_text::number(e)
                    ),
                );
            }
        }
        // 4096 hidden units on 10⁵ inputs is 3 GB of parameters and Adam moments.
        count("hidden", self.hidden, (1, 4096))?;
        count(
            "exact_max_outcomes",
            self.exact_max_outcomes,
            (1, 10_000_000),
        )?;
        if !(self.mse_weight >= 0.0 && self.mse_weight.is_finite()) {
            return bad("mse_weight", "must be finite and ≥ 0");
        }
        if !(self.pfyl_sigma > 0.0 && self.pfyl_sigma.is_finite()) {
            return bad("pfyl_sigma", "must be finite and > 0");
        }
        within("landing_lr", self.landing_lr, (0.0, 10.0))?;
        count("landing_hidden", self.landing_hidden, (1, 4096))?;
        let margin = self.landing_reach_margin_m;
        if !(margin.is_finite() && (0.0..=1e7).contains(&margin)) {
            return bad(
                "landing_reach_margin_m",
                &format!("{} must lie in [0, 1e7] (m)", dol_text::number(margin)),
            );
        }
        Ok(())
    }
}

impl TrainConfig {
    /// ε of `epoch` (1-based): `epsilon`, or the geometric schedule from `epsilon` at the first
    /// epoch to `epsilon_final` at the last.
    #[must_use]
    pub fn epsilon_at(&self, epoch: usize) -> f64 {
        match self.epsilon_final {
            None => self.epsilon,
            Some(last) if self.epochs > 1 => {
                let t = (epoch.saturating_sub(1)) as f64 / (self.epochs - 1) as f64;
                self.epsilon * (last / self.epsilon).powf(t.min(1.0))
            }
            Some(last) => last,
        }
    }
}

/// The greedy decision under weights `w`.
///
/// # Errors
/// If `w` is invalid for the family.
pub fn decide<F: LinearFamily>(family: &F, k: usize, w: &[f64]) -> Result<Vec<usize>> {
    decide_with(family, k, w, Maximizer::Greedy)
}

/// The decision under weights `w` by `maximizer` (greedy, local search or exact).
///
/// # Errors
/// If `w` is invalid for the family, or an exact enumeration is beyond its limit.
pub fn decide_with<F: LinearFamily>(
    family: &F,
    k: usize,
    w: &[f64],
    maximizer: Maximizer,
) -> Result<Vec<usize>> {
    let obj = family.with_weights(w)?;
    Ok(maximize(&obj, &Cardinality::new(family.n_items(), k)?, maximizer)?.items)
}
