//! Maximisers: greedy, lazy greedy, swap local search, stochastic greedy, exhaustive search and
//! smoothed greedy.

mod exhaustive;
mod greedy;
mod local_search;
mod smoothed;
mod stochastic;

pub use exhaustive::{EXHAUSTIVE_LIMIT, branch_and_bound, exhaustive};
pub use greedy::{greedy, lazy_greedy};
pub use local_search::{LOCAL_SEARCH_MAX_SWAPS, Maximizer, binomial, local_search, maximize};
pub use smoothed::exact::{DISTRIBUTION_LIMIT, Expectation, Outcome};
pub use smoothed::{GradSample, Regularizer, Sample, Scratch, SmoothedGreedy};
pub use stochastic::stochastic_greedy;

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
