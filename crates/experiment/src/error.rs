//! The crate's one error type.

use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong configuring or running a cell. Every message names the config
/// field, the setting or the file, and the reason.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// A config field is out of its range, or does not fit another field.
    #[error("config field `{field}`: {reason}")]
    Config {
        /// The field, with its table (`experiment.seeds`).
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// A setting the world cannot run.
    #[error("setting n_a = {n_a}, n_g = {n_g}: {reason}")]
    Setting {
        /// Its UAVs.
        n_a: usize,
        /// Its UGVs.
        n_g: usize,
        /// What is wrong.
        reason: String,
    },
    /// An error of a value that a config field holds (a setting of `experiment.settings`).
    #[error("config field `{field}`: {inner}")]
    InField {
        /// The field.
        field: String,
        /// The value's error.
        inner: Box<ExperimentError>,
    },
    /// A config file could not be read.
    #[error("reading {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A config that is not valid TOML of the experiment's tables.
    #[error("{name}: {reason}")]
    Parse {
        /// The config (`config configs/x.toml`).
        name: String,
        /// toml's message, with the line and the field.
        reason: String,
    },
    /// The world could not be built, or a user's file read.
    #[error(transparent)]
    Sim(#[from] dol_sim::SimError),
    /// A unit of work numbered past its random stream's field.
    #[error(transparent)]
    Stream(#[from] dol_streams::StreamError),
    /// An objective or a maximiser refused its input.
    #[error(transparent)]
    Submod(#[from] dol_submod::Error),
    /// A fit or a trainer failed (a divergence, a bad training option).
    #[error(transparent)]
    Learn(#[from] dol_learn::LearnError),
    /// A vector that is not a context vector (its length).
    #[error(transparent)]
    Layout(#[from] dol_context::LayoutError),
    /// Inputs of one cell that do not belong together: a warm start trained on other contexts,
    /// more fits than contexts, a test context without rollouts.
    #[error("{0}")]
    Data(String),
    /// A file or folder that could not be read, written, listed or moved.
    #[error("{what}")]
    File {
        /// What was being done, with the path (`reading data/counts.npy`).
        what: String,
        /// The system's error.
        source: std::io::Error,
    },
    /// A stored file whose contents do not decode (JSON, TOML, CSV, `.npy`).
    #[error("{what}")]
    Decode {
        /// What was being done, with the path (`parsing data/manifest.json`).
        what: String,
        /// The decoder's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A folder or stored file that is not what its manifest, its layout or the command needs:
    /// the message names it and says what to do.
    #[error("{0}")]
    Store(String),
    /// An error met inside a file or a step, with what names it (the file's path).
    #[error("{context}")]
    Within {
        /// The file or step.
        context: String,
        /// The error.
        source: Box<ExperimentError>,
    },
}

/// The crate's result.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;

impl ExperimentError {
    /// A [`ExperimentError::Config`] error.
    pub(crate) fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }
}
