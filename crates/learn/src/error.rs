//! The crate's one error type.

use thiserror::Error;

/// What can go wrong fitting or training.
#[derive(Debug, Error)]
pub enum LearnError {
    /// Bad input data (shapes, non-finite values).
    #[error("invalid data: {0}")]
    Data(String),
    /// A training option out of range.
    #[error("training option `{field}`: {reason}")]
    Option {
        /// The option.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// An error of the decision layer.
    #[error(transparent)]
    Submod(#[from] dol_submod::Error),
}

/// `Result` with this crate's [`LearnError`].
pub type Result<T, E = LearnError> = std::result::Result<T, E>;
