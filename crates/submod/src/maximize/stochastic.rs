//! Stochastic greedy for large ground sets.

use rand::{Rng, RngExt};

use super::selection::{Selection, check_sizes};
use crate::constraint::Constraint;
use crate::error::{Error, Result};
use crate::objective::Objective;

/// Stochastic greedy ("lazier than lazy greedy"): at each of the `k = max_size()` steps, evaluate
/// only a uniform random sample of `s = ⌈(n / k) ln(1/δ)⌉` of the feasible unselected items and add
/// the best of them (ties → lowest index).
///
/// Under a cardinality constraint the expected value is at least `(1 − 1/e − δ) f(OPT)` with
/// `O(n ln(1/δ))` gain evaluations in total, independent of `k`. Under other constraints the same
/// sampling is applied to the feasible items (no guarantee is claimed there).
///
/// # Errors
/// [`Error::Parameter`] unless `0 < delta < 1`; the errors of [`greedy`](crate::greedy).
///
/// ## References
/// Mirzasoleiman, Badanidiyuru, Karbasi, Vondrák & Krause (2015), "Lazier than lazy greedy", AAAI.
pub fn stochastic_greedy<O, C, R>(
    objective: &O,
    constraint: &C,
    delta: f64,
    rng: &mut R,
) -> Result<Selection>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
    R: Rng + ?Sized,
{
    if !(delta > 0.0 && delta < 1.0) {
        return Err(Error::Parameter {
            what: "delta",
            value: delta,
            reason: "must lie in (0, 1)",
        });
    }
    let n = check_sizes(objective, constraint)?;
    let k = constraint.max_size().max(1);
    let sample_size = ((n as f64 / k as f64) * (1.0 / delta).ln()).ceil().max(1.0) as usize;
    let mut state = objective.empty_state();
    let mut cstate = constraint.empty_state();
    let mut remaining: Vec<usize> = (0..n).collect();
    let mut selection = Selection {
        items: Vec::with_capacity(k),
        value: 0.0,
        gain_evaluations: 0,
    };
    let mut candidates = Vec::with_capacity(n);
    loop {
        candidates.clear();
        candidates.extend(
            remaining
                .iter()
                .copied()
                .filter(|&item| constraint.can_insert(&cstate, item)),
        );
        if candidates.is_empty() {
            break;
        }
        let s = sample_size.min(candidates.len());
        // Partial Fisher–Yates: the first `s` entries become a uniform sample without replacement.
        for i in 0..s {
            let j = rng.random_range(i..candidates.len());
            candidates.swap(i, j);
        }
        let mut best: Option<(usize, f64)> = None;
        for &item in &candidates[..s] {
            let g = objective.gain(&state, item);
            selection.gain_evaluations += 1;
            if best.is_none_or(|(b_item, b)| g > b || (g == b && item < b_item)) {
                best = Some((item, g));
            }
        }
        let Some((item, g)) = best else { break };
        objective.insert(&mut state, item);
        constraint.insert(&mut cstate, item);
        selection.items.push(item);
        selection.value += g;
        remaining.retain(|&r| r != item);
    }
    Ok(selection)
}
