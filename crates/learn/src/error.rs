//! The crate's one error type.

use thiserror::Error;

/// What can go wrong fitting or training.
#[derive(Debug, Error)]
pub enum LearnError {
    /// Bad input data (shapes, non-finite values).
    #[error("invalid data: {0}")]
    Data(String),
    /// A saved model or structure whose contents are not what this crate writes (the message
    /// says which part and why).
    #[error("{0}")]
    Invalid(String),
    /// A training option out of range.
    #[error("config field `train.{field}`: {reason}")]
    Option {
        /// The option.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The network's parameters became NaN or infinite.
    #[error(
        "training diverged at epoch {epoch}, batch {batch}: the network's parameters are no longer finite; lower `train.{field}` (now {lr}), or check the inputs (every context value finite and of moderate size)"
    )]
    Diverged {
        /// The step-size option (`lr`, or `landing_lr` for the landing model).
        field: &'static str,
        /// Epoch (1-based).
        epoch: usize,
        /// Batch within the epoch (0-based).
        batch: usize,
        /// The learning rate.
        lr: f64,
    },
    /// A unit of work numbered past its random stream's field.
    #[error(transparent)]
    Stream(#[from] dol_streams::StreamError),
    /// An error of the decision layer.
    #[error(transparent)]
    Submod(#[from] dol_submod::Error),
}

/// `Result` with this crate's [`LearnError`].
pub type Result<T, E = LearnError> = std::result::Result<T, E>;
