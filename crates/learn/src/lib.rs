//! # dol-learn: predictors, weight fitting and trainers
//!
//! - [`fit`]: the true weights of a context from simulated values, by nonnegative ridge least
//!   squares (the paper's §Generate Training Data), with R²;
//! - [`mlp`]: the predictor `g_θ(z)` (one hidden layer of 64 ReLU units, softplus output), Adam, input
//!   standardisation;
//! - [`landing`]: the landing model, one network shared by the UAVs predicting where each lands,
//!   trained by cross-entropy on raw landings or by any decision loss;
//! - [`reach`]: the road vertices a UAV can land at, from its circle and the road's geometry;
//! - [`spec`]: what a trainer is given: any objective family linear in its weights
//!   ([`LinearFamily`]) and its decisions, the examples, the methods and the options;
//! - [`loss`]: each method's per-example gradient `∂L/∂ŵ`;
//! - [`train`](mod@train): the loop every trainer shares (one epoch, the early-stopping rule).

mod error;
pub mod fit;
mod kernels;
pub mod landing;
pub mod loss;
pub mod mlp;
pub mod reach;
pub mod set;
pub mod spec;
pub mod timed;
pub mod train;

pub use error::{LearnError, Result};
pub use fit::{
    Fit, NORMAL_EQUATIONS_FROM, fit_weights, fit_weights_augmented, fit_weights_dual,
    fit_weights_normal, fit_weights_projected_gradient,
};
pub use landing::{
    LandingExample, LandingModel, Landings, PlaceModel, UAV_FEATURES, network_input,
    train_landing_model, uav_rows,
};
pub use loss::Loss;
pub use mlp::{Adam, Mlp, Predictor, Standardizer, softplus};
pub use reach::Reach;
pub use set::{Network, SetEncoder};
pub use spec::{
    Example, GradientKind, LinearFamily, Method, PredictorKind, SelectionValue, TrainConfig,
    decide, decide_with,
};
pub use timed::{LandingTimeModel, LandingTimes, TimeEvents, TimedLanding, timed_weights};
pub use train::{EarlyStopping, EpochLog, Trained, Trainer, TrainingSet, run_epoch};
