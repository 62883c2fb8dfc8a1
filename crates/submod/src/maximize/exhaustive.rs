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
        r,
        current: Vec::with_capacity(r),
        states: vec![objective.empty_state(); r + 1],
        cstates: vec![constraint.empty_state(); r + 1],
        best: Selection {
            items: Vec::new(),
            value: 0.0,
            gain_evaluations: 0,
        },
        evaluations: 0,
    };
    search.visit(0, 0, 0.0);
    search.best.gain_evaluations = search.evaluations;
    Ok(search.best)
}

/// The depth-first walk. The states of the current path live in `states[0..=depth]` (one per
/// level, reused with `clone_from`, so the walk allocates nothing once it runs), and a child at
/// the largest size is scored by its gain alone, without a state of its own: such leaves are
/// most of the sets (27 405 of the 31 930 up to 4 of 30 items).
struct Search<'a, O: Objective + ?Sized, C: Constraint + ?Sized> {
    objective: &'a O,
    constraint: &'a C,
    n: usize,
    r: usize,
    current: Vec<usize>,
    states: Vec<O::State>,
    cstates: Vec<C::State>,
    best: Selection,
    evaluations: u64,
}

impl<O: Objective + ?Sized, C: Constraint + ?Sized> Search<'_, O, C> {
    /// Visits the set `current` (of size `depth`, value `value`, states at `depth`) and every
    /// set extending it by items from `start` on.
    fn visit(&mut self, depth: usize, start: usize, value: f64) {
        if value > self.best.value {
            self.best.value = value;
            self.best.items.clone_from(&self.current);
        }
        if depth == self.r {
            return;
        }
        for item in start..self.n {
            if !self.constraint.can_insert(&self.cstates[depth], item) {
                continue;
            }
            let g = self.objective.gain(&self.states[depth], item);
            self.evaluations += 1;
            if depth + 1 == self.r {
                // A leaf: nothing extends it, so its value is all that is needed.
                if value + g > self.best.value {
                    self.best.value = value + g;
                    self.best.items.clone_from(&self.current);
                    self.best.items.push(item);
                }
                continue;
            }
            let (parents, children) = self.states.split_at_mut(depth + 1);
            children[0].clone_from(&parents[depth]);
            self.objective.insert(&mut children[0], item);
            let (parents, children) = self.cstates.split_at_mut(depth + 1);
            children[0].clone_from(&parents[depth]);
            self.constraint.insert(&mut children[0], item);
            self.current.push(item);
            self.visit(depth + 1, item + 1, value + g);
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
