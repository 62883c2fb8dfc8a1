//! Exhaustive search for the optimum of small instances.

use super::selection::{Selection, check_sizes};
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
    let mut search = Search::new(objective, constraint)?;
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

impl<'a, O: Objective + ?Sized, C: Constraint + ?Sized> Search<'a, O, C> {
    /// A walk over every feasible set of at most the constraint's size.
    ///
    /// # Errors
    /// As [`exhaustive`].
    fn new(objective: &'a O, constraint: &'a C) -> Result<Self> {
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
        Ok(Self {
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
        })
    }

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

/// The exact maximiser of a monotone submodular `f` over all feasible selections, as
/// [`exhaustive`] finds it (the same selection, ties included), with the sets that cannot beat
/// the best found so far left out: at a set `S` with `m` more items to choose, no extension
/// gains more than the sum of the `m` largest marginal gains `Δ(u | S)` of the items after the
/// last one chosen (submodularity), so a subtree whose bound falls short of the best value by more
/// than `1e-12 · |best|` (far beyond the rounding of a few sums) is skipped.
///
/// Complexity: at worst that of [`exhaustive`] plus `O(n · r)` per visited set for the bounds; in
/// practice far fewer sets (on the paper's coverage instances, a few percent of them).
///
/// # Errors
/// As [`exhaustive`].
pub fn branch_and_bound<O, C>(objective: &O, constraint: &C) -> Result<Selection>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
{
    let inner = Search::new(objective, constraint)?;
    let (n, r) = (inner.n, inner.r);
    let mut search = Bounded {
        inner,
        candidates: vec![Vec::with_capacity(n); r + 1],
        suffix: vec![Vec::with_capacity(n + 1); r + 1],
        top: Vec::with_capacity(r),
    };
    search.visit(0, 0, 0.0);
    let mut best = search.inner.best;
    best.gain_evaluations = search.inner.evaluations;
    Ok(best)
}

/// [`Search`] with per-level buffers for the bounds: the feasible candidates and their gains,
/// and the suffix sums of the largest gains.
struct Bounded<'a, O: Objective + ?Sized, C: Constraint + ?Sized> {
    inner: Search<'a, O, C>,
    candidates: Vec<Vec<(usize, f64)>>,
    suffix: Vec<Vec<f64>>,
    top: Vec<f64>,
}

impl<O: Objective + ?Sized, C: Constraint + ?Sized> Bounded<'_, O, C> {
    /// Whether a set whose bound is `bound` may still beat the best.
    fn promising(&self, bound: f64) -> bool {
        let best = self.inner.best.value;
        bound >= best - 1e-12 * best.abs().max(f64::MIN_POSITIVE)
    }

    fn visit(&mut self, depth: usize, start: usize, value: f64) {
        let s = &mut self.inner;
        if value > s.best.value {
            s.best.value = value;
            s.best.items.clone_from(&s.current);
        }
        if depth == s.r {
            return;
        }
        let m = s.r - depth;
        let mut candidates = std::mem::take(&mut self.candidates[depth]);
        candidates.clear();
        for item in start..s.n {
            if s.constraint.can_insert(&s.cstates[depth], item) {
                candidates.push((item, s.objective.gain(&s.states[depth], item)));
                s.evaluations += 1;
            }
        }
        // suffix[k]: the sum of the (m − 1) largest gains among candidates[k..].
        let mut suffix = std::mem::take(&mut self.suffix[depth]);
        suffix.clear();
        suffix.resize(candidates.len() + 1, 0.0);
        self.top.clear();
        for k in (0..candidates.len()).rev() {
            let g = candidates[k].1.max(0.0);
            let at = self.top.partition_point(|&t| t >= g);
            if at < m.saturating_sub(1) {
                self.top.insert(at, g);
                self.top.truncate(m - 1);
            }
            suffix[k] = self.top.iter().sum();
        }
        for (k, &(item, g)) in candidates.iter().enumerate() {
            if !self.promising(value + g + suffix[k + 1]) {
                continue;
            }
            let s = &mut self.inner;
            if depth + 1 == s.r {
                if value + g > s.best.value {
                    s.best.value = value + g;
                    s.best.items.clone_from(&s.current);
                    s.best.items.push(item);
                }
                continue;
            }
            let (parents, children) = s.states.split_at_mut(depth + 1);
            children[0].clone_from(&parents[depth]);
            s.objective.insert(&mut children[0], item);
            let (parents, children) = s.cstates.split_at_mut(depth + 1);
            children[0].clone_from(&parents[depth]);
            s.constraint.insert(&mut children[0], item);
            s.current.push(item);
            self.visit(depth + 1, item + 1, value + g);
            self.inner.current.pop();
        }
        self.candidates[depth] = candidates;
        self.suffix[depth] = suffix;
    }
}

/// `Σ_{i ≤ r} C(n, i)`, saturating at `cap`.
/// The sets of at most `r` of `n` items, `Σ_{j ≤ r} C(n, j)` (saturating at `cap`): what
/// [`exhaustive`] and [`branch_and_bound`] walk, and so what a caller choosing between exact
/// search and a heuristic must count.
#[must_use]
pub fn subsets_up_to(n: usize, r: usize, cap: u128) -> u128 {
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
