//! The landing model: one small network shared by every UAV maps that UAV's circle and the wind
//! to a distribution over where it lands (each road vertex, or stranded); a context's predicted
//! weight of a vertex is the sum over its UAVs of their probabilities of landing there.
//!
//! The prediction is a set function of the UAVs (the same whatever their order, for any number
//! of them), and it is exactly the weight vector of a [`CoverageFamily`] over the road vertices:
//! `f(S, ŵ)` is then the predicted expected number of UAVs whose landing vertex a selected tour
//! visits. Trained two ways: by cross-entropy on the raw landings ([`train_landing_model`], the
//! two-stage way) and, as any [`Predictor`](crate::Predictor), on a decision loss through the smoothed greedy
//! ([`crate::Trainer`]).
//!
//! [`CoverageFamily`]: dol_submod::CoverageFamily

mod data;
mod model;
mod output;
mod rows;
mod train;

pub use data::{LandingExample, Landings};
pub use model::LandingModel;
pub use rows::{UAV_FEATURES, network_input, uav_rows};
pub(crate) use rows::{all_uav_rows, check_context_input, check_uav_standardizer};
pub use train::{PlaceModel, train_landing_model};
