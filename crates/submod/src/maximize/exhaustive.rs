//! Exhaustive search for the optimum of small instances.

use super::{Selection, check_sizes};
use crate::constraint::Constraint;
use crate::error::{Error, Result};
use crate::objective::Objective;

/// The largest number of feasible-set candidates [`exhaustive`] will visit: `Σ_{i ≤ r} C(n, i)`,
/// with `r` the constraint's `max_size`, must not exceed this.
pub const EXHAUSTIVE_LIMIT: u128 = 20_000_000;

/// The exact maximiser of `f` over all feasible selections, by depth-first enumeration of the sets
/// (in increasing item order, so each set is visited once) with incremental evaluation.
///
/// Ties are broken towards the set visited first: the lexicographically smallest among the best.
/// Returned items are in increasing order.
///
/// Complexity: `O(Σ_{i≤r} C(n, i))` gain evaluations.
///
/// # Errors
/// [`Error::TooLarge`] if `Σ_{i ≤ r} C(n, i) >` [`EXHAUSTIVE_LIMIT`]; the errors of
/// [`greedy`](crate::greedy).
pub fn exhaustive<O, C>(objective: &O, constraint: &C) -> Result<Selection>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
{
    let n = check_sizes(objective, constraint)?;
    let r = constraint.max_size().min(n);
    let count = subsets_up_to(n, r, EXHAUSTIVE_LIMIT + 1);
    if count > EXHAUSTIVE_LIMIT {
        return Err(Error::TooLarge {
            what: "exhaustive search",
            count,
            limit: EXHAUSTIVE_LIMIT,
        });
    }
    let mut search = Search {
        objective,
        constraint,
        n,
        current: Vec::with_capacity(r),
        best: Selection {
            items: Vec::new(),
            value: 0.0,
            gain_evaluations: 0,
        },
        evaluations: 0,
    };
    search.visit(0, &objective.empty_state(), &constraint.empty_state(), 0.0);
    search.best.gain_evaluations = search.evaluations;
    Ok(search.best)
}

struct Search<'a, O: ?Sized, C: ?Sized> {
    objective: &'a O,
    constraint: &'a C,
    n: usize,
    current: Vec<usize>,
    best: Selection,
    evaluations: u64,
}

impl<O: Objective + ?Sized, C: Constraint + ?Sized> Search<'_, O, C> {
    fn visit(&mut self, start: usize, state: &O::State, cstate: &C::State, value: f64) {
        if value > self.best.value {
            self.best.value = value;
            self.best.items.clone_from(&self.current);
        }
        for item in start..self.n {
            if !self.constraint.can_insert(cstate, item) {
                continue;
            }
            let g = self.objective.gain(state, item);
            self.evaluations += 1;
            let mut next = state.clone();
            self.objective.insert(&mut next, item);
            let mut cnext = cstate.clone();
            self.constraint.insert(&mut cnext, item);
            self.current.push(item);
            self.visit(item + 1, &next, &cnext, value + g);
            self.current.pop();
        }
    }
}

/// `Σ_{i ≤ r} C(n, i)`, saturating at `cap`.
fn subsets_up_to(n: usize, r: usize, cap: u128) -> u128 {
    let mut total: u128 = 1;
    let mut binom: u128 = 1;
    for i in 1..=r {
        binom = binom * (n + 1 - i) as u128 / i as u128;
        total = total.saturating_add(binom);
        if total >= cap {
            return cap;
        }
    }
    total
}
