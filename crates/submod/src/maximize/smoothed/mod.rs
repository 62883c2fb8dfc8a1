//! Smoothed greedy: the differentiable, randomised greedy of Sakaue (2021), the paper's Algorithm 1.

use rand::{Rng, RngExt};

use super::selection::check_sizes;

use crate::constraint::Constraint;
use crate::error::{Error, Result, check_selection};
use crate::objective::{
    FLUSH_LOG, LinearObjective, Objective, SoftmaxStep, flush_support, kept_exponentials, max_of,
};

pub mod exact;

/// The regulariser `Ω` of each step's probability vector `p = argmax_{p∈Δ} ⟨m, p⟩ − Ω(p)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Regularizer {
    /// `Ω(p) = ε Σ p ln p`, giving `p = softmax(m / ε)`; every candidate has positive probability.
    /// The smoothing costs at most `δ = ε ln n` per step (Sakaue's Theorem 1).
    Entropy,
    /// `Ω(p) = (ε/2) ‖p‖²`, giving `p = sparsemax(m / ε)`: candidates far below the best get
    /// probability exactly 0. The smoothing costs at most `δ = ε/2` per step.
    Quadratic,
}

/// The smoothed greedy algorithm (the paper's Algorithm 1).
///
/// At each step `k` it computes the marginal gains `m_k` of the feasible unselected items
/// (`U_k`, in increasing index order), turns them into probabilities
/// `p_k = argmax_{p∈Δ} ⟨m_k, p⟩ − Ω(p)` and samples one item; it stops when no item can be added.
/// The output distribution `p(S; w) = Π_k p_k(s_k)` is differentiable in the objective's weights,
/// and [`sample_with_gradient`](Self::sample_with_gradient) returns `∇_w ln p(S; w)` in closed form:
///
/// - entropy: `∇_w ln p(S) = (1/ε) Σ_k (Δ_k(s_k) − Σ_{u∈U_k} p_k(u) Δ_k(u))`;
/// - quadratic: `∇_w ln p(S) = Σ_k (1/(ε p_k(s_k))) (Δ_k(s_k) − mean_{v∈A_k} Δ_k(v))`, with `A_k` the
///   support of `p_k` (sparsemax's Jacobian);
///
/// where `Δ_k(u)` is the gain-feature vector of `u` at step `k` ([`LinearObjective`]).
///
/// In expectation, `E[f(S)] ≥ (1 − 1/e) f(OPT) − δ k` under a cardinality constraint `k`
/// (`δ = ε ln n` for entropy, `ε/2` for quadratic); as `ε → 0` it becomes the greedy.
///
/// Complexity per sample: `O(r · n)` gain evaluations (and as many gain-feature accumulations with
/// the gradient), `r` = the rank of the constraint.
///
/// # Example
/// ```
/// use dol_submod::{Cardinality, DecayFamily, Regularizer, SmoothedGreedy};
/// use rand::SeedableRng;
///
/// let family = DecayFamily::new(&[vec![3, 0], vec![0, 2], vec![1, 1]], &[0.5, 1.0])?;
/// let w = [1.0, 0.2, 0.8, 0.1];
/// let f = family.with_weights(&w)?;
/// let sg = SmoothedGreedy::new(Regularizer::Entropy, 0.1)?;
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
/// let s = sg.sample_with_gradient(&f, &Cardinality::new(3, 2)?, &mut rng)?;
/// assert_eq!(s.items.len(), 2);
/// assert_eq!(s.grad_ln_prob.len(), 4);
/// assert!(s.ln_prob <= 0.0);
/// # Ok::<(), dol_submod::Error>(())
/// ```
///
/// ## References
/// Sakaue (2021), "Differentiable greedy algorithm for monotone submodular maximization:
/// guarantees, gradient estimators, and applications", AISTATS. Martins & Astudillo (2016),
/// "From softmax to sparsemax".
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmoothedGreedy {
    regularizer: Regularizer,
    epsilon: f64,
}

/// A selection drawn by [`SmoothedGreedy::sample`].
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The selected items, in the order drawn.
    pub items: Vec<usize>,
    /// `ln p(items)` under the smoothed greedy's output distribution.
    pub ln_prob: f64,
}

/// A selection drawn by [`SmoothedGreedy::sample_with_gradient`], with its score and features.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GradSample {
    /// The selected items, in the order drawn.
    pub items: Vec<usize>,
    /// `ln p(items; w)`.
    pub ln_prob: f64,
    /// `∇_w ln p(items; w)`.
    pub grad_ln_prob: Vec<f64>,
    /// `φ(items)`, so that `f(items, w') = w' · φ(items)` for any weights `w'` of the same family.
    pub features: Vec<f64>,
}

/// Reusable buffers for the sampler's hot loop; one per thread.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    candidates: Vec<usize>,
    gains: Vec<f64>,
    probs: Vec<f64>,
    cumulative: Vec<f64>,
    support: Vec<usize>,
    sorted: Vec<f64>,
    work: Vec<f64>,
    work_items: Vec<usize>,
    chosen: Vec<bool>,
    items: Vec<usize>,
    scales: Vec<f64>,
    delta: Vec<f64>,
    nodes: Vec<Node>,
    n_nodes: usize,
}

/// One step of the prefix tree of [`SmoothedGreedy::sample_many_with_gradient`]: the distribution
/// after a given prefix.
#[derive(Debug, Clone, Default)]
struct Node {
    /// Feasible unselected items (empty: the selection is complete).
    candidates: Vec<usize>,
    /// Their unnormalised weights (`p = weight / dist.total`).
    probs: Vec<f64>,
    /// The running sums of the weights, for drawing by bisection.
    cumulative: Vec<f64>,
    /// The positions of positive weight, increasing (quadratic; empty for entropy, whose draws
    /// use the running sums).
    support: Vec<usize>,
    /// Normaliser of the weights (the gradient paths leave the rest of it unset).
    dist: StepDist,
    /// `Σ_u c_u Δ(u)`: `p_u` (entropy) or `1/|A|` on the support (quadratic).
    expected: Vec<f64>,
    /// `(item, node)` for the prefixes extended so far.
    children: Vec<(usize, usize)>,
}

impl Scratch {
    /// Empty buffers; they grow to the instance size on first use.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }
}

/// One step's distribution over its candidates, given by unnormalised weights `v` (kept in
/// `probs`): `p_i = v_i / total`. For the entropy case also the log-normaliser, so that
/// `ln p_i = (m_i − m_max)/ε − log_norm`.
#[derive(Debug, Clone, Copy, Default)]
struct StepDist {
    log_norm: f64,
    m_max: f64,
    total: f64,
}

/// The smoothing strengths ε a smoothed greedy accepts, `[1e-6, 1e6]`: below, `1/ε` times a gain
/// of ordinary size overflows the softmax's exponent range and its gradient (a sampler that is
/// greedy in all but name, with gradients of ±∞); above, the distribution is uniform to the last
/// bit. Every caller (the trainer's `train.epsilon` and `epsilon_final`, the benches, the
/// example, Python) takes this one range.
pub const EPSILON: (f64, f64) = (1e-6, 1e6);

impl SmoothedGreedy {
    /// A smoothed greedy with the given regulariser and smoothing strength `ε` in [`EPSILON`].
    ///
    /// # Errors
    /// [`Error::Parameter`] naming `epsilon` if it is not finite and positive.
    pub fn new(regularizer: Regularizer, epsilon: f64) -> Result<Self> {
        if !(epsilon.is_finite() && (EPSILON.0..=EPSILON.1).contains(&epsilon)) {
            return Err(Error::Parameter {
                what: "epsilon",
                value: epsilon,
                reason: "out of range [1e-6, 1e6] (smaller overflows the softmax and its gradient, larger is uniform)",
            });
        }
        Ok(Self {
            regularizer,
            epsilon,
        })
    }

    /// The regulariser.
    #[must_use]
    pub fn regularizer(&self) -> Regularizer {
        self.regularizer
    }

    /// The smoothing strength `ε`.
    #[must_use]
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// Fills `scratch.gains` with the gains of `scratch.candidates` (at least one) at `state`,
    /// `scratch.probs` with their unnormalised weights and `scratch.support` with the positions
    /// of positive weight, in increasing order.
    fn probabilities<O: Objective + ?Sized>(
        &self,
        obj: &O,
        state: &O::State,
        scratch: &mut Scratch,
    ) -> StepDist {
        let Scratch {
            candidates,
            gains,
            probs,
            support,
            sorted,
            ..
        } = scratch;
        gains.clear();
        gains.resize(candidates.len(), 0.0);
        obj.gains(state, candidates, gains);
        let m_max = max_of(gains);
        let inv_eps = 1.0 / self.epsilon;
        probs.clear();
        match self.regularizer {
            Regularizer::Entropy => {
                // Shift before dividing: (m − m_max)/ε ≤ 0 never overflows. The weights stay
                // unnormalised (the largest is 1); users divide by `total`.
                flush_support(gains, m_max, inv_eps, FLUSH_LOG, support);
                probs.resize(gains.len(), 0.0);
                let total =
                    kept_exponentials(gains, m_max, inv_eps, support, |_, i, e, _, _| probs[i] = e);
                StepDist {
                    log_norm: total.ln(),
                    m_max,
                    total,
                }
            }
            Regularizer::Quadratic => {
                // sparsemax(z) with z = (m − m_max)/ε (shift-invariant): τ from the sorted z.
                sorted.clear();
                sorted.extend(gains.iter().map(|&m| (m - m_max) * inv_eps));
                sorted.sort_unstable_by(|a, b| b.total_cmp(a));
                let (mut cum, mut tau) = (0.0, 0.0);
                for (i, &z) in sorted.iter().enumerate() {
                    let k = (i + 1) as f64;
                    if 1.0 + k * z > cum + z {
                        cum += z;
                        tau = (cum - 1.0) / k;
                    } else {
                        break;
                    }
                }
                probs.extend(
                    gains
                        .iter()
                        .map(|&m| ((m - m_max) * inv_eps - tau).max(0.0)),
                );
                support.clear();
                support.extend((0..probs.len()).filter(|&i| probs[i] > 0.0));
                StepDist {
                    log_norm: f64::NAN,
                    m_max,
                    total: 1.0,
                }
            }
        }
    }

    /// `ln p_i` of a candidate of a step, from its gain and weight.
    fn ln_p(&self, dist: &StepDist, gain: f64, weight: f64) -> f64 {
        match self.regularizer {
            Regularizer::Entropy => (gain - dist.m_max) / self.epsilon - dist.log_norm,
            Regularizer::Quadratic => weight.ln(),
        }
    }

    /// Draws a candidate position from the weights `probs` (summing to `total`, positive at the
    /// positions `support`) with one uniform draw.
    fn draw<R: Rng + ?Sized>(probs: &[f64], support: &[usize], total: f64, rng: &mut R) -> usize {
        let r: f64 = rng.random::<f64>() * total;
        let mut cum = 0.0;
        let mut last_positive = 0;
        for &i in support {
            cum += probs[i];
            last_positive = i;
            if r < cum {
                return i;
            }
        }
        // Rounding left the total just below r: the last candidate with positive probability.
        last_positive
    }

    /// [`draw`](Self::draw) from the weights `probs` and their running sums `cumulative`, by
    /// bisection: the first position whose running sum exceeds the uniform draw is the one the
    /// linear scan stops at, since the sums are the same numbers.
    fn draw_by_bisection<R: Rng + ?Sized>(probs: &[f64], cumulative: &[f64], rng: &mut R) -> usize {
        let total = cumulative.last().copied().unwrap_or(0.0);
        let r: f64 = rng.random::<f64>() * total;
        // The running sums never decrease: a scan for short steps (whose bisection would cost
        // more in mispredicted branches than it saves), a bisection for long ones.
        let pos = if cumulative.len() <= 64 {
            cumulative
                .iter()
                .position(|&c| r < c)
                .unwrap_or(cumulative.len())
        } else {
            cumulative.partition_point(|&c| c <= r)
        };
        // A flushed weight may still be in the running sums (see `SoftmaxStep::cumulative`): the
        // next positive weight is the one its interval belongs to.
        match probs
            .get(pos..)
            .and_then(|rest| rest.iter().position(|&p| p > 0.0))
        {
            Some(ahead) => pos + ahead,
            // Rounding left the total just below r: the last candidate with positive probability.
            None => probs.iter().rposition(|&p| p > 0.0).unwrap_or(0),
        }
    }

    /// Fills `scratch.candidates` for the current step; returns false when no item can be added.
    fn candidates<C: Constraint + ?Sized>(
        cons: &C,
        cstate: &C::State,
        scratch: &mut Scratch,
    ) -> bool {
        let Scratch {
            candidates, chosen, ..
        } = scratch;
        if let Some(insertable) = cons.uniform_insert(cstate) {
            // Every item not chosen (a few), copied range by range.
            candidates.clear();
            if insertable {
                // Blocks without a chosen item (an OR over 64 flags, which vectorises) whole.
                for (block, flags) in chosen.chunks(64).enumerate() {
                    let first = 64 * block;
                    let mut start = first;
                    if flags.iter().fold(false, |any, &c| any | c) {
                        // The ranges between the chosen items of the block.
                        for (k, _) in flags.iter().enumerate().filter(|&(_, &c)| c) {
                            candidates.extend(start..first + k);
                            start = first + k + 1;
                        }
                    }
                    candidates.extend(start..first + flags.len());
                }
            }
            return !candidates.is_empty();
        }
        // Gathered without branches: every item is written, the count advances for candidates.
        candidates.resize(chosen.len(), 0);
        // A slice, not the vector, so that its length stays in a register across the stores.
        let slots = candidates.as_mut_slice();
        let mut len = 0;
        for (item, &chosen) in chosen.iter().enumerate() {
            if let Some(slot) = slots.get_mut(len) {
                *slot = item;
            }
            len += usize::from(!chosen && cons.can_insert(cstate, item));
        }
        candidates.truncate(len);
        !scratch.candidates.is_empty()
    }

    /// Draws one selection and its log-probability.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] if the objective and the constraint have different ground sets.
    pub fn sample<O, C, R>(&self, obj: &O, cons: &C, rng: &mut R) -> Result<Sample>
    where
        O: Objective + ?Sized,
        C: Constraint + ?Sized,
        R: Rng + ?Sized,
    {
        let n = check_sizes(obj, cons)?;
        let mut scratch = Scratch::new();
        scratch.chosen.clear();
        scratch.chosen.resize(n, false);
        let (mut state, mut cstate) = (obj.empty_state(), cons.empty_state());
        let mut out = Sample {
            items: Vec::with_capacity(cons.max_size()),
            ln_prob: 0.0,
        };
        while Self::candidates(cons, &cstate, &mut scratch) {
            let dist = self.probabilities(obj, &state, &mut scratch);
            let pos = Self::draw(&scratch.probs, &scratch.support, dist.total, rng);
            out.ln_prob += self.ln_p(&dist, scratch.gains[pos], scratch.probs[pos]);
            let item = scratch.candidates[pos];
            scratch.chosen[item] = true;
            obj.insert(&mut state, item);
            cons.insert(&mut cstate, item);
            out.items.push(item);
        }
        Ok(out)
    }

    /// Draws one selection with `ln p`, `∇_w ln p` and `φ(S)`.
    ///
    /// # Errors
    /// As [`sample`](Self::sample).
    pub fn sample_with_gradient<O, C, R>(
        &self,
        obj: &O,
        cons: &C,
        rng: &mut R,
    ) -> Result<GradSample>
    where
        O: LinearObjective + ?Sized,
        C: Constraint + ?Sized,
        R: Rng + ?Sized,
    {
        let mut out = vec![GradSample::default()];
        self.sample_many_with_gradient(obj, cons, rng, &mut Scratch::new(), &mut out)?;
        Ok(out.pop().unwrap_or_default())
    }

    /// Draws `out.len()` independent selections, each with `ln p`, `∇_w ln p` and `φ(S)`, reusing the
    /// buffers of `out` and `scratch`.
    ///
    /// A step's distribution depends only on the prefix drawn before it, so the samples of one call
    /// share a prefix tree: each distinct prefix's candidates, probabilities and expectation
    /// `Σ_u c_u Δ(u)` are computed once, when the first sample reaches it. The first step is thus
    /// computed once for all samples, and a concentrated distribution (most samples alike) costs
    /// little more than one sample. Results and the consumption of the random stream (one uniform
    /// draw per step) are exactly those of repeated
    /// [`sample_with_gradient`](Self::sample_with_gradient) calls.
    ///
    /// # Errors
    /// As [`sample`](Self::sample).
    pub fn sample_many_with_gradient<O, C, R>(
        &self,
        obj: &O,
        cons: &C,
        rng: &mut R,
        scratch: &mut Scratch,
        out: &mut [GradSample],
    ) -> Result<()>
    where
        O: LinearObjective + ?Sized,
        C: Constraint + ?Sized,
        R: Rng + ?Sized,
    {
        let n = check_sizes(obj, cons)?;
        let dim = obj.weights().len();
        scratch.chosen.clear();
        scratch.chosen.resize(n, false);
        scratch.n_nodes = 0;
        // Each node's objective and constraint states, by node index: a sample walks the tree
        // reading them, and only a new node's state is made (its parent's plus one insert).
        let mut states = vec![(obj.empty_state(), cons.empty_state())];
        let root = self.expand(obj, cons, &states[0].0, &states[0].1, scratch, dim);

        for s in out.iter_mut() {
            s.items.clear();
            s.ln_prob = 0.0;
            s.grad_ln_prob.clear();
            s.grad_ln_prob.resize(dim, 0.0);
            s.features.clear();
            s.features.resize(dim, 0.0);
            scratch.chosen.iter_mut().for_each(|c| *c = false);
            let mut node = root;
            // `Π p_k`, moved into `ln_prob` before it could underflow: one `ln` per sample.
            let mut prob = 1.0;
            while !scratch.nodes[node].candidates.is_empty() {
                let here = &scratch.nodes[node];
                let pos = if here.cumulative.is_empty() {
                    Self::draw(&here.probs, &here.support, here.dist.total, rng)
                } else {
                    Self::draw_by_bisection(&here.probs, &here.cumulative, rng)
                };
                let item = here.candidates[pos];
                let p_s = here.probs[pos] / here.dist.total;
                prob *= p_s;
                if prob < 1e-200 {
                    s.ln_prob += prob.ln();
                    prob = 1.0;
                }
                let coef = self.step_coefficient(p_s);
                // grad += coef · (Δ(item) − E); features += Δ(item).
                scratch.delta.clear();
                scratch.delta.resize(dim, 0.0);
                obj.add_gain_features(&states[node].0, item, 1.0, &mut scratch.delta);
                for (((g, f), &d), &e) in s
                    .grad_ln_prob
                    .iter_mut()
                    .zip(s.features.iter_mut())
                    .zip(&scratch.delta)
                    .zip(&here.expected)
                {
                    *g += coef * (d - e);
                    *f += d;
                }
                let child = here
                    .children
                    .iter()
                    .find_map(|&(c, idx)| (c == item).then_some(idx));
                scratch.chosen[item] = true;
                s.items.push(item);
                node = match child {
                    Some(idx) => idx,
                    None => {
                        let (mut state, mut cstate) = states[node].clone();
                        obj.insert(&mut state, item);
                        cons.insert(&mut cstate, item);
                        let idx = self.expand(obj, cons, &state, &cstate, scratch, dim);
                        debug_assert_eq!(idx, states.len());
                        states.push((state, cstate));
                        scratch.nodes[node].children.push((item, idx));
                        idx
                    }
                };
            }
            s.ln_prob += prob.ln();
        }
        Ok(())
    }

    /// Computes the step at the given state (candidates from `scratch.chosen`) into a new node of
    /// the prefix tree and returns its index.
    fn expand<O, C>(
        &self,
        obj: &O,
        cons: &C,
        state: &O::State,
        cstate: &C::State,
        scratch: &mut Scratch,
        dim: usize,
    ) -> usize
    where
        O: LinearObjective + ?Sized,
        C: Constraint + ?Sized,
    {
        let idx = scratch.n_nodes;
        scratch.n_nodes += 1;
        if scratch.nodes.len() < scratch.n_nodes {
            scratch.nodes.push(Node::default());
        }
        let mut node = std::mem::take(&mut scratch.nodes[idx]);
        node.children.clear();
        node.expected.clear();
        node.expected.resize(dim, 0.0);
        if Self::candidates(cons, cstate, scratch) {
            node.dist = self.gradient_step(obj, state, scratch, &mut node.expected);
        } else {
            scratch.probs.clear();
            scratch.cumulative.clear();
            scratch.support.clear();
        }
        std::mem::swap(&mut node.candidates, &mut scratch.candidates);
        std::mem::swap(&mut node.probs, &mut scratch.probs);
        std::mem::swap(&mut node.cumulative, &mut scratch.cumulative);
        std::mem::swap(&mut node.support, &mut scratch.support);
        scratch.nodes[idx] = node;
        idx
    }

    /// One step of the gradient paths: the weights as [`probabilities`](Self::probabilities) gives
    /// them (for entropy up to a common scale, with the support left empty and no gains: these
    /// paths read `ln p = ln(weight / total)`), their running sums, and the step's expectation `Σ_u c_u Δ(u)` added to `expected` (zeroed), with
    /// `c_u = p_u` (entropy) or `1/|A|` on the support `A` of `p` (quadratic). The entropy step is
    /// the objective's [`softmax_step`](LinearObjective::softmax_step), fused where the objective
    /// can.
    fn gradient_step<O: LinearObjective + ?Sized>(
        &self,
        obj: &O,
        state: &O::State,
        scratch: &mut Scratch,
        expected: &mut [f64],
    ) -> StepDist {
        if self.regularizer == Regularizer::Quadratic {
            // The sparse support is drawn from by a scan: no running sums.
            let dist = self.probabilities(obj, state, scratch);
            scratch.cumulative.clear();
            scratch.items.clear();
            scratch
                .items
                .extend(scratch.support.iter().map(|&pos| scratch.candidates[pos]));
            scratch.scales.clear();
            scratch
                .scales
                .resize(scratch.items.len(), 1.0 / scratch.support.len() as f64);
            obj.add_gain_features_sum(state, &scratch.items, &scratch.scales, expected);
            return dist;
        }
        let Scratch {
            candidates,
            probs,
            cumulative,
            support,
            work,
            work_items,
            ..
        } = scratch;
        // Every entry is written by the step: only the length matters.
        let n = candidates.len();
        probs.resize(n, 0.0);
        cumulative.resize(n, 0.0);
        let total = obj.softmax_step(
            state,
            candidates,
            SoftmaxStep {
                inv_eps: 1.0 / self.epsilon,
                flush_log: FLUSH_LOG,
                weights: probs,
                cumulative,
                expected,
                work,
                work_items,
            },
        );
        // The gradient paths read the weights, not the support.
        support.clear();
        if total != 1.0 {
            let inv_total = 1.0 / total;
            expected.iter_mut().for_each(|e| *e *= inv_total);
        }
        // The gradient paths take `ln p` from the weights: no log-normaliser or largest gain.
        StepDist {
            log_norm: f64::NAN,
            m_max: f64::NAN,
            total,
        }
    }

    /// `∂ ln p_k(s) / ∂ m` scale: `1/ε` (entropy) or `1/(ε p_s)` (quadratic).
    fn step_coefficient(&self, p_s: f64) -> f64 {
        match self.regularizer {
            Regularizer::Entropy => 1.0 / self.epsilon,
            Regularizer::Quadratic => 1.0 / (self.epsilon * p_s),
        }
    }

    /// Replays `items` through the algorithm and returns their `ln p`: for each step, finds the
    /// position of the chosen item among the candidates (or an error if it was not a candidate)
    /// and has `step` compute the step at that state and return the position's `ln p_k`.
    fn replay<O, C>(
        &self,
        obj: &O,
        cons: &C,
        items: &[usize],
        mut step: impl FnMut(&O::State, &mut Scratch, usize) -> f64,
    ) -> Result<f64>
    where
        O: Objective + ?Sized,
        C: Constraint + ?Sized,
    {
        let n = check_sizes(obj, cons)?;
        check_selection(items, n)?;
        let mut scratch = Scratch::new();
        scratch.chosen.resize(n, false);
        let (mut state, mut cstate) = (obj.empty_state(), cons.empty_state());
        let mut ln_prob = 0.0;
        for &item in items {
            Self::candidates(cons, &cstate, &mut scratch);
            let Some(pos) = scratch.candidates.iter().position(|&c| c == item) else {
                return Err(Error::Item {
                    item,
                    n_items: n,
                    reason: "not feasible at its step of the sequence",
                });
            };
            ln_prob += step(&state, &mut scratch, pos);
            scratch.chosen[item] = true;
            obj.insert(&mut state, item);
            cons.insert(&mut cstate, item);
        }
        Ok(ln_prob)
    }

    /// `ln p(items; w)`: the log-probability that the algorithm's first `items.len()` draws are
    /// `items` (for a complete output, the probability of that output); `−∞` if a draw has
    /// probability 0 (quadratic regulariser).
    ///
    /// # Errors
    /// [`Error::Item`] if an item is out of range, repeated, or infeasible at its step.
    pub fn ln_prob<O, C>(&self, obj: &O, cons: &C, items: &[usize]) -> Result<f64>
    where
        O: Objective + ?Sized,
        C: Constraint + ?Sized,
    {
        self.replay(obj, cons, items, |state, scratch, pos| {
            let dist = self.probabilities(obj, state, scratch);
            self.ln_p(&dist, scratch.gains[pos], scratch.probs[pos])
        })
    }

    /// `∇_w ln p(items; w)` for a given sequence, computed in closed form as in
    /// [`sample_with_gradient`](Self::sample_with_gradient) (zero contribution from a step of
    /// probability 0).
    ///
    /// # Errors
    /// As [`ln_prob`](Self::ln_prob).
    pub fn grad_ln_prob<O, C>(&self, obj: &O, cons: &C, items: &[usize]) -> Result<Vec<f64>>
    where
        O: LinearObjective + ?Sized,
        C: Constraint + ?Sized,
    {
        let mut grad = vec![0.0; obj.weights().len()];
        let mut expected = vec![0.0; grad.len()];
        self.replay(obj, cons, items, |state, scratch, pos| {
            expected.iter_mut().for_each(|e| *e = 0.0);
            let dist = self.gradient_step(obj, state, scratch, &mut expected);
            let p_s = scratch.probs[pos] / dist.total;
            if p_s > 0.0 {
                let coef = self.step_coefficient(p_s);
                for (g, e) in grad.iter_mut().zip(&expected) {
                    *g -= coef * e;
                }
                obj.add_gain_features(state, scratch.candidates[pos], coef, &mut grad);
            }
            p_s.ln()
        })?;
        Ok(grad)
    }
}
