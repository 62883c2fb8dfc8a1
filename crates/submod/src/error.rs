//! The crate's one error type.

use thiserror::Error;

/// Everything that can go wrong when building or using an objective, a constraint or a maximiser.
///
/// Every message names the argument (or the item, block, …) at fault and the reason. After a value
/// has been constructed successfully, the algorithms working on it do not fail except for the size
/// checks listed here.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A collection that must hold at least one element is empty.
    #[error("{what} must not be empty")]
    Empty {
        /// The argument, e.g. `"items"` or `"gammas"`.
        what: &'static str,
    },
    /// A slice has the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    Length {
        /// The argument, e.g. `"weights"`.
        what: &'static str,
        /// The length that was given.
        got: usize,
        /// The length that is required.
        expected: usize,
    },
    /// A number is NaN or infinite.
    #[error("{what}[{index}] = {value} is not finite")]
    NotFinite {
        /// The argument.
        what: &'static str,
        /// Position of the offending entry.
        index: usize,
        /// The entry.
        value: f64,
    },
    /// A number that must be nonnegative is negative.
    #[error("{what}[{index}] = {value} is negative (must be >= 0)")]
    Negative {
        /// The argument.
        what: &'static str,
        /// Position of the offending entry.
        index: usize,
        /// The entry.
        value: f64,
    },
    /// A decay parameter outside `(0, 1]`.
    #[error("gammas[{index}] = {value} is outside (0, 1]")]
    Gamma {
        /// Position of the offending entry.
        index: usize,
        /// The entry.
        value: f64,
    },
    /// A scalar parameter outside its allowed range.
    #[error("{what} = {value} is invalid: {reason}")]
    Parameter {
        /// The parameter, e.g. `"epsilon"`.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What is required of it.
        reason: &'static str,
    },
    /// An item index out of range, or listed twice in a selection.
    #[error("item {item} is invalid: {reason} (ground set has {n_items} items)")]
    Item {
        /// The item.
        item: usize,
        /// Size of the ground set.
        n_items: usize,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// An element index (of a coverage function) out of range or repeated.
    #[error("item {item} lists element {element}: {reason}")]
    Element {
        /// The item whose list is at fault.
        item: usize,
        /// The element.
        element: usize,
        /// Why it is invalid.
        reason: &'static str,
    },
    /// The blocks of a partition matroid do not partition the ground set.
    #[error("partition blocks are invalid: {reason} (item {item})")]
    Blocks {
        /// The first item found at fault.
        item: usize,
        /// Why the blocks are invalid.
        reason: &'static str,
    },
    /// A constraint that admits no nonempty set, or an oracle that rejects the empty set.
    #[error("constraint is degenerate: {reason}")]
    Constraint {
        /// What is wrong.
        reason: &'static str,
    },
    /// The objective and the constraint disagree on the size of the ground set.
    #[error("objective has {objective} items but constraint has {constraint}")]
    SizeMismatch {
        /// Items of the objective.
        objective: usize,
        /// Items of the constraint.
        constraint: usize,
    },
    /// An exact enumeration that would exceed its documented limit.
    #[error("{what}: {count} outcomes exceed the limit of {limit}")]
    TooLarge {
        /// Which enumeration.
        what: &'static str,
        /// Number of outcomes it would visit (a lower bound if saturated).
        count: u128,
        /// The limit.
        limit: u128,
    },
    /// An estimator was given too few samples.
    #[error("{what} needs at least {needed} samples, got {got}")]
    TooFewSamples {
        /// The estimator.
        what: &'static str,
        /// Required number.
        needed: usize,
        /// Given number.
        got: usize,
    },
}

/// `Result` with this crate's [`enum@Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that every entry of `values` is finite and nonnegative.
pub(crate) fn check_nonnegative(what: &'static str, values: &[f64]) -> Result<()> {
    for (index, &value) in values.iter().enumerate() {
        if !value.is_finite() {
            return Err(Error::NotFinite { what, index, value });
        }
        if value < 0.0 {
            return Err(Error::Negative { what, index, value });
        }
    }
    Ok(())
}

/// Checks that `got == expected`.
pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<()> {
    if got == expected {
        Ok(())
    } else {
        Err(Error::Length {
            what,
            got,
            expected,
        })
    }
}

/// Checks that `selection` holds distinct items below `n_items`.
pub(crate) fn check_selection(selection: &[usize], n_items: usize) -> Result<()> {
    let mut seen = vec![false; n_items];
    for &item in selection {
        if item >= n_items {
            return Err(Error::Item {
                item,
                n_items,
                reason: "out of range",
            });
        }
        if std::mem::replace(&mut seen[item], true) {
            return Err(Error::Item {
                item,
                n_items,
                reason: "selected twice",
            });
        }
    }
    Ok(())
}
