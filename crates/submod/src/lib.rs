//! # dol-submod: differentiable submodular maximisation
//!
//! Monotone submodular objectives with incremental evaluation, matroid constraints, the greedy
//! family of maximisers, and the *smoothed greedy* of Sakaue (AISTATS 2021) with closed-form
//! score-function gradients: the differentiable decision layer of decision-oriented learning
//! (Shi & Tokekar, "Decision-Oriented Learning with Differentiable Submodular Maximization for
//! Vehicle Routing Problem"). The crate knows nothing of vehicles; it serves sensor placement,
//! recommendation or coverage planning equally.
//!
//! ## The rooms
//! - [`objective`]: the [`Objective`] trait (gains through an incremental state) and
//!   [`LinearObjective`] (`f(S, w) = w · φ(S)`), with the paper's [`DecayFamily`],
//!   [`FeatureBased`] concave-over-modular functions and [`WeightedCoverage`].
//! - [`constraint`]: [`Cardinality`], [`PartitionMatroid`], [`OracleMatroid`].
//! - [`maximize`](mod@maximize): [`greedy`], [`lazy_greedy`], [`stochastic_greedy`], [`exhaustive`] and
//!   [`SmoothedGreedy`].
//! - [`estimator`]: the score-function gradient ([`score_function`]) and the exact gradient by
//!   enumeration ([`exact_gradient`]).
//! - [`metrics`]: regret and normalised regret.
//!
//! ## A complete small use: one decision-oriented gradient step
//! ```
//! use dol_submod::{
//!     Baseline, Cardinality, DecayFamily, LinearObjective, Regularizer, Scratch, SmoothedGreedy,
//!     GradSample, Objective, lazy_greedy, score_function,
//! };
//! use rand::SeedableRng;
//!
//! // Four candidate tours, their road-vertex counts in three partitions, Γ = {0.5, 1}.
//! let counts = vec![vec![3, 0, 1], vec![0, 2, 2], vec![1, 1, 0], vec![0, 0, 4]];
//! let family = DecayFamily::new(&counts, &[0.5, 1.0])?;
//! let w_true = [1.0, 0.0, 0.2, 0.1, 0.0, 0.9];   // the objective that scores decisions
//! let w_hat = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5];    // a predictor's guess
//! let k2 = Cardinality::new(4, 2)?;
//!
//! // The decision the guess leads to, and the best decision greedy finds under the truth.
//! let truth = family.with_weights(&w_true)?;
//! let guess = family.with_weights(&w_hat)?;
//! let best = lazy_greedy(&truth, &k2)?;
//! let chosen = lazy_greedy(&guess, &k2)?;
//! let regret = best.value - truth.value(&chosen.items)?;
//! assert!(regret >= 0.0);
//!
//! // ∇_ŵ E[f(S, w_true)] for S ~ smoothed greedy under ŵ, from 64 samples (leave-one-out baseline).
//! let sg = SmoothedGreedy::new(Regularizer::Entropy, 0.1)?;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let mut samples = vec![GradSample::default(); 64];
//! sg.sample_many_with_gradient(&guess, &k2, &mut rng, &mut Scratch::new(), &mut samples)?;
//! let q: Vec<f64> = samples
//!     .iter()
//!     .map(|s| s.features.iter().zip(&w_true).map(|(p, w)| p * w).sum())
//!     .collect();
//! let scores: Vec<&[f64]> = samples.iter().map(|s| s.grad_ln_prob.as_slice()).collect();
//! let mut grad = vec![0.0; w_hat.len()];
//! score_function(&q, &scores, Baseline::LeaveOneOut, &mut grad)?;
//! // `grad` is the direction in which to move ŵ (e.g. chained through a network by back-propagation).
//! assert!(grad.iter().all(|g| g.is_finite()));
//! # Ok::<(), dol_submod::Error>(())
//! ```
//!
//! ## Conventions
//! - Items are `0..n`; a selection is an ordered list of distinct items.
//! - Objectives are normalised, `f(∅) = 0`; guarantees assume monotone submodular `f`.
//! - Ties in the greedy go to the lowest index; [`lazy_greedy`] returns exactly [`greedy`]'s selection.
//! - Random draws come from a generator passed in by the caller, never a global one.
//! - Constructors validate and return [`Error`]; afterwards the algorithms do not fail except for
//!   documented size limits.

pub mod constraint;
mod error;
pub mod estimator;
pub mod kind;
pub mod maximize;
pub mod metrics;
pub mod objective;

pub use constraint::{
    Cardinality, Constraint, IndependenceOracle, OracleMatroid, PartitionMatroid,
};
pub use error::{Error, Result};
pub use estimator::{Baseline, exact_gradient, score_function};
pub use kind::UnknownKind;
pub use maximize::{
    EPSILON, Expectation, GradSample, Maximizer, Outcome, Regularizer, Sample, Scratch, Selection,
    SmoothedGreedy, binomial, branch_and_bound, exhaustive, greedy, lazy_greedy, local_search,
    maximize, stochastic_greedy, subsets_up_to,
};
pub use metrics::{normalized_regret_mean, normalized_regret_total, regret};
pub use objective::{
    Concave, CoverageFamily, CoverageObjective, DecayFamily, DecayObjective, DecayState, FLUSH_LOG,
    FeatureBased, Layout, LinearFamily, LinearObjective, Objective, Removals, SoftmaxStep,
    WeightedCoverage,
};
