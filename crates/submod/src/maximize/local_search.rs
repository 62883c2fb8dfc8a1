//! Swap local search from the greedy selection, and the choice of maximiser.

use super::exhaustive::branch_and_bound;
use super::greedy::lazy_greedy;
use super::selection::{Selection, check_sizes};
use crate::constraint::Constraint;
use crate::error::Result;
use crate::objective::Objective;

/// Passes over the selection [`local_search`] makes at most (each pass applies one best swap).
pub const LOCAL_SEARCH_MAX_SWAPS: usize = 1000;

/// Greedy ([`lazy_greedy`]), then best-improvement swap local search: while some swap of a
/// selected item for an unselected one keeps the selection feasible and raises `f` by more than
/// `1e-12 · max(1, |f|)`, apply the best such swap (ties to the lowest indices), at most
/// [`LOCAL_SEARCH_MAX_SWAPS`] times. Never ends below its greedy start; for a monotone submodular
/// `f` under a matroid a swap-optimal selection is within a factor 1/2 of the optimum (Fisher,
/// Nemhauser & Wolsey 1978), and for a modular `f` under a cardinality bound it is optimal.
///
/// Returned items: the greedy order with swapped-in items in place of those they replaced.
///
/// Complexity: one greedy run, then per pass `|S| · (n − |S|)` feasibility checks and as many
/// gain evaluations, and `|S|(|S| + 1)/2` inserts (the states of `S − i` grown from the prefixes
/// of `S`), or, for an objective with [`removals`](Objective::removals) (the weighted
/// coverages), one call of it in place of the inserts. With removals each pass starts from
/// `f(S)` as they give it, so the returned value is `f` of the returned items as the objective
/// sums it, not the sum of the swaps' differences.
///
/// # Errors
/// The errors of [`greedy`](crate::greedy).
pub fn local_search<O, C>(objective: &O, constraint: &C) -> Result<Selection>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
{
    let n = check_sizes(objective, constraint)?;
    let start = lazy_greedy(objective, constraint)?;
    let mut items = start.items;
    let mut value = start.value;
    let mut evaluations = start.gain_evaluations;
    let mut selected = vec![false; n];
    for &i in &items {
        selected[i] = true;
    }
    for _ in 0..LOCAL_SEARCH_MAX_SWAPS {
        let removals = objective.removals(&items);
        if let Some(r) = &removals {
            value = r.value;
        }
        let tolerance = 1e-12 * value.abs().max(1.0);
        let mut best: Option<(usize, usize, f64)> = None;
        // The states of the selection's prefixes, grown one item per position: the selection
        // without its `pos`-th item is the prefix before `pos` with the items after it inserted
        // (the same inserts in the same order as from the empty state, half as many). The
        // objective's states are grown only where it gives no removals.
        let mut prefix = objective.empty_state();
        let mut cprefix = constraint.empty_state();
        let mut prefix_value = 0.0;
        for pos in 0..items.len() {
            // The selection without its `pos`-th item: objective and constraint states.
            let mut cstate = cprefix.clone();
            for &i in &items[pos + 1..] {
                constraint.insert(&mut cstate, i);
            }
            let mut state = None;
            let rest = match &removals {
                Some(r) => r.rest[pos],
                None => {
                    let mut s = prefix.clone();
                    let mut rest = prefix_value;
                    for &i in &items[pos + 1..] {
                        rest += objective.gain(&s, i);
                        objective.insert(&mut s, i);
                        evaluations += 1;
                    }
                    state = Some(s);
                    rest
                }
            };
            for j in (0..n).filter(|&j| !selected[j]) {
                if !constraint.can_insert(&cstate, j) {
                    continue;
                }
                let gain = match (&removals, &state) {
                    (Some(r), _) => r.gains[pos * n + j],
                    (None, Some(s)) => objective.gain(s, j),
                    (None, None) => unreachable!("a state without removals"),
                };
                let candidate = rest + gain;
                evaluations += 1;
                if candidate > value + tolerance && best.is_none_or(|(_, _, v)| candidate > v) {
                    best = Some((pos, j, candidate));
                }
            }
            let i = items[pos];
            if removals.is_none() {
                prefix_value += objective.gain(&prefix, i);
                objective.insert(&mut prefix, i);
                evaluations += 1;
            }
            constraint.insert(&mut cprefix, i);
        }
        let Some((pos, j, v)) = best else { break };
        selected[items[pos]] = false;
        selected[j] = true;
        items[pos] = j;
        value = v;
    }
    Ok(Selection {
        items,
        value,
        gain_evaluations: evaluations,
    })
}

/// How a decision is made from an objective: the paper's greedy, greedy followed by swap local
/// search, or the exact optimum by enumeration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Maximizer {
    /// [`lazy_greedy`] (the same selection as [`greedy`](crate::greedy)).
    Greedy,
    /// [`local_search`] from the greedy selection.
    LocalSearch,
    /// The exact optimum: [`branch_and_bound`], which returns [`exhaustive`](crate::exhaustive)'s
    /// selection (for a monotone submodular objective) while skipping the sets that cannot win.
    Exact,
}

impl Maximizer {
    /// How tables and reports say it in prose (`local search`, where its [`name`](Self::name)
    /// is `local-search`).
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Greedy => "greedy",
            Self::LocalSearch => "local search",
            Self::Exact => "exact",
        }
    }
}

/// Maximises `objective` under `constraint` as `maximizer` says.
///
/// # Errors
/// As [`lazy_greedy`], [`local_search`] or [`branch_and_bound`] ([`crate::Error::TooLarge`] for an
/// enumeration beyond its limit).
pub fn maximize<O, C>(objective: &O, constraint: &C, maximizer: Maximizer) -> Result<Selection>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
{
    match maximizer {
        Maximizer::Greedy => lazy_greedy(objective, constraint),
        Maximizer::LocalSearch => local_search(objective, constraint),
        Maximizer::Exact => branch_and_bound(objective, constraint),
    }
}

/// `C(n, k)`, saturating at `u128::MAX`: the number of selections of `k` of `n` items, to decide
/// whether exact enumeration is affordable.
#[must_use]
pub fn binomial(n: usize, k: usize) -> u128 {
    if k > n {
        return 0;
    }
    let k = k.min(n - k);
    let mut c: u128 = 1;
    for i in 0..k {
        c = match c.checked_mul((n - i) as u128) {
            Some(v) => v / (i as u128 + 1),
            None => return u128::MAX,
        };
    }
    c
}
