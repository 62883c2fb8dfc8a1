//! The experiment of `dol` as a library: the configuration ([`config`]), the pipeline of one
//! (setting, seed) cell ([`pipeline`]: generate, fit, train, evaluate), the tables over seeds
//! and the targets ([`report`]) with their statistics ([`stats`]), and one typed error
//! ([`ExperimentError`]); with the `store` feature, the folders the command line reads and writes
//! ([`store`]: result and data folders under a manifest, finished cells, checked `.npy` files). The `dol` binary runs them from the command line; the Python package
//! (`crates/py`) calls them, so that Python and the command line draw the same contexts and give
//! the same numbers from the same seed.

pub mod config;
mod error;
pub mod pipeline;
pub mod report;
pub mod stats;
#[cfg(feature = "store")]
pub mod store;

pub use error::{ExperimentError, Result};
