//! The greedy algorithm and its lazy (accelerated) form.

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

/// A heap key ordering `(gain, −item)` lexicographically as one integer: the gain's bits mapped to
/// an unsigned integer in `f64::total_cmp` order, then the complement of the index.
#[inline]
fn key(gain: f64, item: usize) -> u128 {
    let bits = gain.to_bits();
    let ordered = if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    };
    (u128::from(ordered) << 64) | u128::from(!(item as u64))
}

/// Inverse of [`key`].
#[inline]
fn unkey(key: u128) -> (f64, usize) {
    let ordered = (key >> 64) as u64;
    let bits = if ordered >> 63 == 1 {
        ordered & !(1 << 63)
    } else {
        !ordered
    };
    (f64::from_bits(bits), !(key as u64) as usize)
}

/// Lazy greedy (Minoux's accelerated greedy): the same selection as [`greedy`], with far fewer gain
/// evaluations.
///
/// By submodularity an item's gain can only fall as the selection grows, so a gain computed earlier
/// is an upper bound. Items wait in a max-heap keyed by `(bound, −index)` (packed into one integer);
/// a stale top is recomputed in place, and a top whose bound is fresh is chosen. Because keys compare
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
    let keys: Vec<u128> = (0..n)
        .filter(|&item| constraint.can_insert(&cstate, item))
        .map(|item| key(objective.gain(&state, item), item))
        .collect();
    selection.gain_evaluations = keys.len() as u64;
    let mut heap = QuadHeap::new(keys);
    // `fresh[item]` is the step at which the item's bound was last computed.
    let mut fresh = vec![0usize; n];
    let mut step = 0usize;
    while let Some(top) = heap.peek() {
        let (bound, item) = unkey(top);
        if !constraint.can_insert(&cstate, item) {
            heap.pop();
        } else if fresh[item] == step {
            // A fresh key at the top beats every other bound: this is the greedy's choice.
            heap.pop();
            objective.insert(&mut state, item);
            constraint.insert(&mut cstate, item);
            selection.items.push(item);
            selection.value += bound;
            step += 1;
        } else {
            selection.gain_evaluations += 1;
            fresh[item] = step;
            // Replacing the top sifts it down once (cheaper than a pop and a push).
            heap.replace_top(key(objective.gain(&state, item), item));
        }
    }
    Ok(selection)
}

/// Children per node of [`QuadHeap`].
const ARITY: usize = 4;

/// A 4-ary max-heap of integer keys. Four children of 16 bytes share one cache line, so a sift-down
/// touches half the levels of a binary heap at about the same cost per level; lazy greedy spends
/// most of its time sifting recomputed bounds down.
struct QuadHeap {
    keys: Vec<u128>,
}

impl QuadHeap {
    fn new(mut keys: Vec<u128>) -> Self {
        for i in (0..keys.len().div_ceil(ARITY)).rev() {
            Self::sift_down(&mut keys, i);
        }
        Self { keys }
    }

    /// The position of the largest of the four children starting at `first`, branch-free (which
    /// child wins is unpredictable, so branches would mispredict half the time).
    #[inline(always)]
    fn best_of_four(keys: &[u128], first: usize) -> usize {
        let c = &keys[first..first + ARITY];
        let (left, m01) = if c[1] > c[0] { (1, c[1]) } else { (0, c[0]) };
        let (right, m23) = if c[3] > c[2] { (3, c[3]) } else { (2, c[2]) };
        first + if m23 > m01 { right } else { left }
    }

    /// The position of the largest child of `i`, if it has children.
    #[inline(always)]
    fn best_child(keys: &[u128], i: usize) -> Option<usize> {
        let first = ARITY * i + 1;
        if first + ARITY <= keys.len() {
            return Some(Self::best_of_four(keys, first));
        }
        (first < keys.len()).then(|| {
            (first + 1..keys.len()).fold(first, |b, c| if keys[c] > keys[b] { c } else { b })
        })
    }

    fn peek(&self) -> Option<u128> {
        self.keys.first().copied()
    }

    fn pop(&mut self) {
        if let Some(last) = self.keys.pop()
            && !self.keys.is_empty()
        {
            self.keys[0] = last;
            Self::sift_down(&mut self.keys, 0);
        }
    }

    /// Replaces the top by `key`, which is at most the old top: Floyd's variant, since a
    /// recomputed bound usually sinks to the bottom (walk the larger children down to a leaf,
    /// then move `key` up from there).
    fn replace_top(&mut self, key: u128) {
        let keys = &mut self.keys;
        let mut i = 0;
        while let Some(best) = Self::best_child(keys, i) {
            keys[i] = keys[best];
            i = best;
        }
        while i > 0 {
            let parent = (i - 1) / ARITY;
            if keys[parent] >= key {
                break;
            }
            keys[i] = keys[parent];
            i = parent;
        }
        keys[i] = key;
    }

    fn sift_down(keys: &mut [u128], mut i: usize) {
        let moving = keys[i];
        while let Some(best) = Self::best_child(keys, i) {
            if keys[best] <= moving {
                break;
            }
            keys[i] = keys[best];
            i = best;
        }
        keys[i] = moving;
    }
}
