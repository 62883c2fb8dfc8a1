//! The greedy algorithm and its lazy (accelerated) form.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::{Selection, check_sizes};
use crate::constraint::Constraint;
use crate::error::Result;
use crate::objective::Objective;

/// The greedy algorithm: repeatedly add the feasible item of largest marginal gain, until no item
/// can be added.
///
/// Ties are broken by the lowest item index, so the output is deterministic. Items of zero gain are
/// still added while the constraint allows (a monotone objective never loses by it).
///
/// Guarantees for monotone submodular `f`: `f(S) ≥ (1 − 1/e) f(OPT)` under a cardinality constraint
/// and `f(S) ≥ ½ f(OPT)` under a matroid.
///
/// Complexity: `O(n · r)` gain evaluations and feasibility checks, `r` = the constraint's rank.
///
/// # Errors
/// [`Error::SizeMismatch`](crate::Error::SizeMismatch) if the objective and the constraint have
/// different ground sets.
///
/// ## References
/// Nemhauser, Wolsey & Fisher (1978), "An analysis of approximations for maximizing submodular set
/// functions"; Fisher, Nemhauser & Wolsey (1978) for matroids.
pub fn greedy<O, C>(objective: &O, constraint: &C) -> Result<Selection>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
{
    let n = check_sizes(objective, constraint)?;
    let mut state = objective.empty_state();
    let mut cstate = constraint.empty_state();
    let mut chosen = vec![false; n];
    let mut selection = Selection {
        items: Vec::with_capacity(constraint.max_size()),
        value: 0.0,
        gain_evaluations: 0,
    };
    loop {
        let mut best: Option<(usize, f64)> = None;
        for (item, &taken) in chosen.iter().enumerate() {
            if taken || !constraint.can_insert(&cstate, item) {
                continue;
            }
            let g = objective.gain(&state, item);
            selection.gain_evaluations += 1;
            if best.is_none_or(|(_, b)| g > b) {
                best = Some((item, g));
            }
        }
        let Some((item, g)) = best else { break };
        chosen[item] = true;
        objective.insert(&mut state, item);
        constraint.insert(&mut cstate, item);
        selection.items.push(item);
        selection.value += g;
    }
    Ok(selection)
}

/// A heap entry: an upper bound on an item's current gain.
#[derive(Debug, Clone, Copy)]
struct Bound {
    gain: f64,
    item: usize,
}

impl Bound {
    /// Lexicographic order on `(gain, −item)`: a larger gain first, then a lower index.
    fn key_cmp(&self, other: &Self) -> Ordering {
        self.gain
            .total_cmp(&other.gain)
            .then_with(|| other.item.cmp(&self.item))
    }
}

impl PartialEq for Bound {
    fn eq(&self, other: &Self) -> bool {
        self.key_cmp(other) == Ordering::Equal
    }
}
impl Eq for Bound {}
impl PartialOrd for Bound {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Bound {
    fn cmp(&self, other: &Self) -> Ordering {
        self.key_cmp(other)
    }
}

/// Lazy greedy (Minoux's accelerated greedy): the same selection as [`greedy`], with far fewer gain
/// evaluations.
///
/// By submodularity an item's gain can only fall as the selection grows, so a gain computed earlier
/// is an upper bound. Items wait in a max-heap keyed by `(bound, −index)`; the top item's gain is
/// recomputed, and it is chosen when its fresh key still beats the next bound. Because keys compare
/// the index as well, the chosen item is exactly the greedy's (largest gain, lowest index among
/// ties). Items that become infeasible are dropped (for a matroid they never become feasible again).
///
/// Complexity: `n` gain evaluations to fill the heap, then typically a few per step; `O(n log n)`
/// heap work in the worst case per step.
///
/// Exactness needs gains that never increase in floating point as well; for the objectives of this
/// crate a gain is computed from the same state the greedy would use, so the two agree whenever the
/// true gains are submodular (the tests check this on random instances).
///
/// # Errors
/// As [`greedy`].
///
/// ## References
/// Minoux (1978), "Accelerated greedy algorithms for maximizing submodular set functions".
pub fn lazy_greedy<O, C>(objective: &O, constraint: &C) -> Result<Selection>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
{
    let n = check_sizes(objective, constraint)?;
    let mut state = objective.empty_state();
    let mut cstate = constraint.empty_state();
    let mut selection = Selection {
        items: Vec::with_capacity(constraint.max_size()),
        value: 0.0,
        gain_evaluations: 0,
    };
    let mut heap: BinaryHeap<Bound> = (0..n)
        .filter(|&item| constraint.can_insert(&cstate, item))
        .map(|item| Bound {
            gain: objective.gain(&state, item),
            item,
        })
        .collect();
    selection.gain_evaluations = heap.len() as u64;
    // `fresh[item]` is the step at which the item's bound was last computed.
    let mut fresh = vec![0usize; n];
    let mut step = 0usize;
    while let Some(top) = heap.pop() {
        if !constraint.can_insert(&cstate, top.item) {
            continue;
        }
        let current = if fresh[top.item] == step {
            top
        } else {
            selection.gain_evaluations += 1;
            fresh[top.item] = step;
            Bound {
                gain: objective.gain(&state, top.item),
                item: top.item,
            }
        };
        if heap.peek().is_none_or(|next| current >= *next) {
            objective.insert(&mut state, current.item);
            constraint.insert(&mut cstate, current.item);
            selection.items.push(current.item);
            selection.value += current.gain;
            step += 1;
        } else {
            heap.push(current);
        }
    }
    Ok(selection)
}
