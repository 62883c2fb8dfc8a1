//! The smoothed greedy's output distribution and its expectation, exactly: by enumerating every
//! sequence of positive probability ([`SmoothedGreedy::distribution`]), or by one walk over the
//! support's prefix tree that carries `∇_w ln p` and `φ` to the leaves
//! ([`SmoothedGreedy::exact_expectation`]). The tests check the sampler and the score-function
//! estimator against them.

use super::{Scratch, SmoothedGreedy};
use crate::constraint::Constraint;
use crate::error::{Error, Result};
use crate::maximize::selection::check_sizes;
use crate::objective::{LinearObjective, Objective};

/// The largest number of sequences [`SmoothedGreedy::distribution`] will enumerate:
/// `n (n − 1) ⋯ (n − r + 1)` must not exceed it.
pub const DISTRIBUTION_LIMIT: u128 = 2_000_000;

/// `E[Q(S)]` and `∇_w E[Q(S)]` from [`SmoothedGreedy::exact_expectation`].
#[derive(Debug, Clone, PartialEq)]
pub struct Expectation {
    /// `E[Q(S)]`.
    pub value: f64,
    /// `∇_w E[Q(S)]`.
    pub gradient: Vec<f64>,
    /// The number of sequences of positive probability walked.
    pub outcomes: usize,
}

/// The state of [`SmoothedGreedy::exact_expectation`]'s walk that every node shares.
/// A prefix of [`SmoothedGreedy::exact_expectation`]'s walk: the objective's and the
/// constraint's states after it, its probability, its `∇_w ln p` and its features `φ`.
struct WalkNode<'a, S, T> {
    state: &'a S,
    cstate: &'a T,
    prob: f64,
    score: &'a [f64],
    phi: &'a [f64],
}

struct Walk<'a, Q> {
    q: &'a mut Q,
    max_outcomes: usize,
    out: Expectation,
    prefix: Vec<usize>,
    chosen: Vec<bool>,
}

/// What [`SmoothedGreedy::distribution`]'s enumeration carries: the items chosen so far (as
/// flags and in order) and the outcomes found.
struct Enumeration {
    chosen: Vec<bool>,
    prefix: Vec<usize>,
    outcomes: Vec<Outcome>,
}

/// One possible output of the smoothed greedy and its probability.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The sequence of items.
    pub items: Vec<usize>,
    /// Its probability.
    pub prob: f64,
}

impl SmoothedGreedy {
    /// `E[Q(S)]` and its exact gradient `∇_w E[Q(S)] = Σ_S p(S; w) Q(S) ∇_w ln p(S; w)` over the
    /// sequences of positive probability, by one depth-first walk that computes each prefix's step
    /// (candidates, distribution, expectation `Σ_u c_u Δ(u)`) once and carries `∇_w ln p` and
    /// `φ` of the prefix down to the leaves, where `q(items, φ(items))` is called. Flushed softmax
    /// weights (below `e⁻⁵⁰` of the largest) and sparsemax zeros are not walked, so the cost
    /// follows the support rather than `n (n−1) ⋯`.
    ///
    /// Returns `None` as soon as more than `max_outcomes` sequences have been reached (the support
    /// is too large to enumerate; use the score-function estimator instead).
    ///
    /// Complexity: `O(prefixes · n · |w|)` for the steps plus `O(outcomes · |w|)` at the leaves.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] if the objective and the constraint have different ground sets.
    pub fn exact_expectation<O, C>(
        &self,
        obj: &O,
        cons: &C,
        mut q: impl FnMut(&[usize], &[f64]) -> f64,
        max_outcomes: usize,
    ) -> Result<Option<Expectation>>
    where
        O: LinearObjective + ?Sized,
        C: Constraint + ?Sized,
    {
        let n = check_sizes(obj, cons)?;
        let dim = obj.weights().len();
        let mut walk = Walk {
            q: &mut q,
            max_outcomes,
            out: Expectation {
                value: 0.0,
                gradient: vec![0.0; dim],
                outcomes: 0,
            },
            prefix: Vec::with_capacity(cons.max_size().min(n)),
            chosen: vec![false; n],
        };
        let score = vec![0.0; dim];
        let phi = vec![0.0; dim];
        let root = WalkNode {
            state: &obj.empty_state(),
            cstate: &cons.empty_state(),
            prob: 1.0,
            score: &score,
            phi: &phi,
        };
        let complete = self.walk(obj, cons, &root, &mut walk);
        Ok(complete.then_some(walk.out))
    }

    /// One node of [`exact_expectation`](Self::exact_expectation)'s walk; false once the outcome
    /// budget is exceeded.
    fn walk<O, C, Q>(
        &self,
        obj: &O,
        cons: &C,
        node: &WalkNode<'_, O::State, C::State>,
        walk: &mut Walk<'_, Q>,
    ) -> bool
    where
        O: LinearObjective + ?Sized,
        C: Constraint + ?Sized,
        Q: FnMut(&[usize], &[f64]) -> f64,
    {
        let &WalkNode {
            state,
            cstate,
            prob,
            score,
            phi,
        } = node;
        let mut scratch = Scratch::new();
        std::mem::swap(&mut scratch.chosen, &mut walk.chosen);
        let any = Self::candidates(cons, cstate, &mut scratch);
        std::mem::swap(&mut scratch.chosen, &mut walk.chosen);
        if !any {
            walk.out.outcomes += 1;
            if walk.out.outcomes > walk.max_outcomes {
                return false;
            }
            let value = (walk.q)(&walk.prefix, phi);
            walk.out.value += prob * value;
            for (g, s) in walk.out.gradient.iter_mut().zip(score) {
                *g += prob * value * s;
            }
            return true;
        }
        let dim = score.len();
        let mut expected = vec![0.0; dim];
        let dist = self.gradient_step(obj, state, &mut scratch, &mut expected);
        let (mut child_score, mut child_phi, mut delta) =
            (vec![0.0; dim], vec![0.0; dim], vec![0.0; dim]);
        for pos in 0..scratch.candidates.len() {
            let p_s = scratch.probs[pos] / dist.total;
            let child_prob = prob * p_s;
            if child_prob <= 0.0 {
                continue;
            }
            let item = scratch.candidates[pos];
            delta.iter_mut().for_each(|d| *d = 0.0);
            obj.add_gain_features(state, item, 1.0, &mut delta);
            let coef = self.step_coefficient(p_s);
            for k in 0..dim {
                child_score[k] = score[k] + coef * (delta[k] - expected[k]);
                child_phi[k] = phi[k] + delta[k];
            }
            let mut next = state.clone();
            obj.insert(&mut next, item);
            let mut cnext = cstate.clone();
            cons.insert(&mut cnext, item);
            walk.chosen[item] = true;
            walk.prefix.push(item);
            let child = WalkNode {
                state: &next,
                cstate: &cnext,
                prob: child_prob,
                score: &child_score,
                phi: &child_phi,
            };
            let go_on = self.walk(obj, cons, &child, walk);
            walk.prefix.pop();
            walk.chosen[item] = false;
            if !go_on {
                return false;
            }
        }
        true
    }

    /// The exact output distribution, by enumerating every sequence of positive probability
    /// (depth-first, candidates in increasing index order). Probabilities sum to 1.
    ///
    /// # Errors
    /// [`Error::TooLarge`] if `n (n−1) ⋯ (n−r+1) >` [`DISTRIBUTION_LIMIT`] (`r` = `max_size`);
    /// [`Error::SizeMismatch`].
    pub fn distribution<O, C>(&self, obj: &O, cons: &C) -> Result<Vec<Outcome>>
    where
        O: Objective + ?Sized,
        C: Constraint + ?Sized,
    {
        let n = check_sizes(obj, cons)?;
        let r = cons.max_size().min(n);
        let mut count: u128 = 1;
        for i in 0..r {
            count = count.saturating_mul((n - i) as u128);
            if count > DISTRIBUTION_LIMIT {
                return Err(Error::TooLarge {
                    what: "smoothed-greedy distribution",
                    count,
                    limit: DISTRIBUTION_LIMIT,
                });
            }
        }
        let mut e = Enumeration {
            chosen: vec![false; n],
            prefix: Vec::with_capacity(r),
            outcomes: Vec::new(),
        };
        self.enumerate(
            obj,
            cons,
            (&obj.empty_state(), &cons.empty_state()),
            0.0,
            &mut e,
        );
        Ok(e.outcomes)
    }

    /// One prefix of [`distribution`](Self::distribution)'s enumeration, of log-probability
    /// `ln_prob`, with the objective's and the constraint's states after it.
    fn enumerate<O, C>(
        &self,
        obj: &O,
        cons: &C,
        (state, cstate): (&O::State, &C::State),
        ln_prob: f64,
        e: &mut Enumeration,
    ) where
        O: Objective + ?Sized,
        C: Constraint + ?Sized,
    {
        let mut scratch = Scratch::new();
        std::mem::swap(&mut scratch.chosen, &mut e.chosen);
        let any = Self::candidates(cons, cstate, &mut scratch);
        std::mem::swap(&mut scratch.chosen, &mut e.chosen);
        if !any {
            e.outcomes.push(Outcome {
                items: e.prefix.clone(),
                prob: ln_prob.exp(),
            });
            return;
        }
        let dist = self.probabilities(obj, state, &mut scratch);
        for pos in 0..scratch.candidates.len() {
            let p = scratch.probs[pos];
            if p <= 0.0 {
                continue;
            }
            let item = scratch.candidates[pos];
            let mut next = state.clone();
            obj.insert(&mut next, item);
            let mut cnext = cstate.clone();
            cons.insert(&mut cnext, item);
            e.chosen[item] = true;
            e.prefix.push(item);
            let ln_p = self.ln_p(&dist, scratch.gains[pos], p);
            self.enumerate(obj, cons, (&next, &cnext), ln_prob + ln_p, e);
            e.prefix.pop();
            e.chosen[item] = false;
        }
    }
}
