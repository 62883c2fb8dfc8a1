//! Score-function (REINFORCE) gradient estimators and the exact gradient by enumeration.

use crate::constraint::Constraint;
use crate::error::{Error, Result};
use crate::maximize::SmoothedGreedy;
use crate::objective::LinearObjective;

/// The control variate subtracted from `Q(S_j)` in the score-function estimator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Baseline {
    /// `b_j = 0`: the paper's Eq. 9 as written.
    None,
    /// `b_j = (Σ_{i≠j} Q(S_i)) / (N − 1)`, the mean of the other samples' values. Independent of
    /// `S_j`, so the estimator stays unbiased; usually far lower variance.
    #[default]
    LeaveOneOut,
}

/// The score-function estimate `(1/N) Σ_j (Q(S_j) − b_j) ∇_w ln p(S_j)` of `∇_w E[Q(S)]`
/// (the paper's Eq. 9; Sakaue 2021, Proposition 1), added into `out`.
///
/// `q[j]` is `Q(S_j)` and `scores[j]` is `∇_w ln p(S_j)` (each of length `out.len()`).
///
/// # Errors
/// [`Error::Empty`] for no samples; [`Error::TooFewSamples`] for [`Baseline::LeaveOneOut`] with one
/// sample; [`Error::Length`] if the lengths disagree.
pub fn score_function<G: AsRef<[f64]>>(
    q: &[f64],
    scores: &[G],
    baseline: Baseline,
    out: &mut [f64],
) -> Result<()> {
    let n = q.len();
    if n == 0 {
        return Err(Error::Empty { what: "samples" });
    }
    crate::error::check_len("scores", scores.len(), n)?;
    if baseline == Baseline::LeaveOneOut && n < 2 {
        return Err(Error::TooFewSamples {
            what: "the leave-one-out baseline",
            needed: 2,
            got: n,
        });
    }
    let total: f64 = q.iter().sum();
    let inv_n = 1.0 / n as f64;
    for (j, score) in scores.iter().enumerate() {
        let score = score.as_ref();
        crate::error::check_len("score", score.len(), out.len())?;
        let b = match baseline {
            Baseline::None => 0.0,
            Baseline::LeaveOneOut => (total - q[j]) / (n - 1) as f64,
        };
        let c = (q[j] - b) * inv_n;
        for (o, s) in out.iter_mut().zip(score) {
            *o += c * s;
        }
    }
    Ok(())
}

/// `E[Q(S)]` and its exact gradient `∇_w E[Q(S)] = Σ_S p(S; w) Q(S) ∇_w ln p(S; w)`, by enumerating
/// the smoothed greedy's whole output distribution (small instances only).
///
/// # Errors
/// The errors of [`SmoothedGreedy::distribution`].
pub fn exact_gradient<O, C>(
    sg: &SmoothedGreedy,
    obj: &O,
    cons: &C,
    mut q: impl FnMut(&[usize]) -> f64,
) -> Result<(f64, Vec<f64>)>
where
    O: LinearObjective + ?Sized,
    C: Constraint + ?Sized,
{
    let mut grad = vec![0.0; obj.weights().len()];
    let mut mean = 0.0;
    for outcome in sg.distribution(obj, cons)? {
        let value = q(&outcome.items);
        mean += outcome.prob * value;
        let score = sg.grad_ln_prob(obj, cons, &outcome.items)?;
        for (g, s) in grad.iter_mut().zip(&score) {
            *g += outcome.prob * value * s;
        }
    }
    Ok((mean, grad))
}
