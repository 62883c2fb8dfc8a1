//! The experiment of `dol` as a library: the configuration ([`config`]) and the pipeline of one
//! (setting, seed) cell ([`pipeline`]: generate, fit, train, evaluate). The `dol` binary runs them
//! from the command line; the Python package (`crates/py`) calls them so that Python and the
//! command line draw the same contexts and give the same numbers from the same seed.

pub mod config;
pub mod pipeline;
