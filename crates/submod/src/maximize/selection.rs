//! What every maximiser returns ([`Selection`]), and the check every one starts with.

use crate::constraint::Constraint;
use crate::error::{Error, Result};
use crate::objective::Objective;

/// A selection returned by a maximiser.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The selected items, in the order they were chosen.
    pub items: Vec<usize>,
    /// `f(items)`, the sum of the marginal gains at the time each item was chosen.
    pub value: f64,
    /// Number of marginal-gain evaluations spent.
    pub gain_evaluations: u64,
}

/// Checks that the objective and the constraint share one ground set.
pub(crate) fn check_sizes<O: Objective + ?Sized, C: Constraint + ?Sized>(
    objective: &O,
    constraint: &C,
) -> Result<usize> {
    let (n, m) = (objective.n_items(), constraint.n_items());
    if n != m {
        return Err(Error::SizeMismatch {
            objective: n,
            constraint: m,
        });
    }
    if n == 0 {
        return Err(Error::Empty { what: "items" });
    }
    Ok(n)
}
