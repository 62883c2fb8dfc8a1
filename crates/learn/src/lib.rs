//! # dol-learn: predictors, weight fitting and trainers
//!
//! - [`fit`]: the true weights of a context from simulated values, by nonnegative ridge least
//!   squares (the paper's §Generate Training Data), with R²;
//! - [`mlp`]: the predictor `g_θ(z)` (one hidden layer of 64 ReLU units, softplus output), Adam, input
//!   standardisation;
//! - [`train`]: the DOL, model-free DOL and two-stage trainers (SPEC §5), generic over any
//!   objective family linear in its weights ([`LinearFamily`]).

mod error;
pub mod fit;
pub mod mlp;
pub mod train;

pub use error::{LearnError, Result};
pub use fit::{Fit, fit_weights, fit_weights_projected_gradient};
pub use mlp::{Adam, Mlp, Predictor, Standardizer, softplus};
pub use train::{
    EpochLog, Example, LinearFamily, Method, SelectionValue, TrainConfig, Trained, decide, train,
};
