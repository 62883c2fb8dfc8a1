//! The [`Objective`] trait (a set function evaluated through an incremental state),
//! [`LinearObjective`] (linear in a weight vector, with its gain features and softmax step) and
//! [`LinearFamily`] (one linear objective per weight vector).

use crate::error::{Result, check_selection};

/// A normalised (`f(∅) = 0`) set function over the items `0..n_items()`, evaluated incrementally.
///
/// For the approximation guarantees of the maximisers to hold, `f` must be monotone
/// (`gain ≥ 0`) and submodular (gains do not increase as the selection grows); the crate's tests check
/// both for every implementation here.
///
/// Contract: `gain` and `insert` are called only with `item < n_items()` and an item not yet in the
/// state's selection; the maximisers of this crate guarantee it.
///
/// # Example: a user's own objective
/// ```
/// use dol_submod::{Objective, Cardinality, greedy};
///
/// /// Number of distinct colours among the selected items.
/// struct Colours(Vec<usize>);
///
/// impl Objective for Colours {
///     type State = Vec<bool>;
///     fn n_items(&self) -> usize { self.0.len() }
///     fn empty_state(&self) -> Vec<bool> { vec![false; 8] }
///     fn gain(&self, seen: &Vec<bool>, item: usize) -> f64 {
///         if seen[self.0[item]] { 0.0 } else { 1.0 }
///     }
///     fn insert(&self, seen: &mut Vec<bool>, item: usize) { seen[self.0[item]] = true; }
/// }
///
/// let f = Colours(vec![0, 0, 1, 1, 2]);
/// let pick = greedy(&f, &Cardinality::new(5, 3)?)?;
/// assert_eq!(pick.items, vec![0, 2, 4]);
/// assert_eq!(pick.value, 3.0);
/// # Ok::<(), dol_submod::Error>(())
/// ```
pub trait Objective {
    /// The incremental state standing for a selection.
    type State: Clone;

    /// Size of the ground set.
    fn n_items(&self) -> usize;

    /// The state of the empty selection.
    fn empty_state(&self) -> Self::State;

    /// Marginal gain `f(S ∪ {item}) − f(S)` where `S` is the state's selection.
    fn gain(&self, state: &Self::State, item: usize) -> f64;

    /// Moves the state from `S` to `S ∪ {item}`.
    fn insert(&self, state: &mut Self::State, item: usize);

    /// The gains of many items at one state: `out[t] = gain(state, items[t])` up to rounding
    /// (`out.len() == items.len()`). The maximisers call this once per step (lazy greedy once per
    /// bucket of bounds); the default loops over [`gain`](Objective::gain), and objectives
    /// override it where a batch can share work (the decay family builds larger tables once per
    /// batch).
    ///
    /// Contract: `out[t]` depends only on the state and `items[t]`, not on the rest of the batch,
    /// so that greedy and lazy greedy, which batch differently, compare the same numbers.
    fn gains(&self, state: &Self::State, items: &[usize], out: &mut [f64]) {
        for (o, &item) in out.iter_mut().zip(items) {
            *o = self.gain(state, item);
        }
    }

    /// `f(selection)`, by inserting the items one by one and summing their gains.
    ///
    /// # Errors
    /// [`Error::Item`](crate::Error::Item) if an item is out of range or repeated.
    fn value(&self, selection: &[usize]) -> Result<f64> {
        check_selection(selection, self.n_items())?;
        let mut state = self.empty_state();
        let mut total = 0.0;
        for &item in selection {
            total += self.gain(&state, item);
            self.insert(&mut state, item);
        }
        Ok(total)
    }

    /// The selection `items` (distinct, in range) without each of its items in turn, for the
    /// swap search of [`local_search`](crate::local_search): `Some` where the objective forms
    /// them faster than by growing each `S − i` from the empty state. The default, `None`, makes
    /// the search grow them.
    fn removals(&self, items: &[usize]) -> Option<Removals> {
        let _ = items;
        None
    }
}

/// A selection `S = items` without each of its items in turn ([`Objective::removals`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Removals {
    /// `f(S)`.
    pub value: f64,
    /// `rest[pos] = f(S − items[pos])`.
    pub rest: Vec<f64>,
    /// `gains[pos · n + j] = Δ(j | S − items[pos])` for every unselected item `j` (`n` items;
    /// the entries of selected items are unspecified).
    pub gains: Vec<f64>,
}

/// An objective that is linear in a nonnegative weight vector: `f(S, w) = w · φ(S)`.
///
/// Contract: `gain(state, u) == weights() · Δ(u | S)` up to rounding, where `Δ` is what
/// [`add_gain_features`](LinearObjective::add_gain_features) adds.
pub trait LinearObjective: Objective {
    /// The weight vector `w` (length `n_params`).
    fn weights(&self) -> &[f64];

    /// Adds `scale · Δ(item | S)` to `out` (length `weights().len()`), where
    /// `Δ(u | S) = φ(S ∪ {u}) − φ(S)` are the gain features.
    fn add_gain_features(&self, state: &Self::State, item: usize, scale: f64, out: &mut [f64]);

    /// Adds `Σ_t scales[t] · Δ(items[t] | S)` to `out`, skipping zero scales. The smoothed greedy
    /// calls this once per step for the expectation `Σ_u p(u) Δ(u)`; the default loops over
    /// [`add_gain_features`](LinearObjective::add_gain_features), and objectives override it where
    /// the sum can be formed faster.
    fn add_gain_features_sum(
        &self,
        state: &Self::State,
        items: &[usize],
        scales: &[f64],
        out: &mut [f64],
    ) {
        for (&item, &scale) in items.iter().zip(scales) {
            if scale != 0.0 {
                self.add_gain_features(state, item, scale, out);
            }
        }
    }

    /// One entropy step of the smoothed greedy at this state, for the candidates `items`: fills
    /// the weights, their running sums and the expectation; see [`SoftmaxStep`]. Returns the sum
    /// of the weights (the last running sum).
    ///
    /// The default computes the gains ([`gains`](Objective::gains)), one `exp` per kept item
    /// and [`add_gain_features_sum`](LinearObjective::add_gain_features_sum), pass by pass. An
    /// objective overrides it where the passes fuse or the exponentials factor (the decay family
    /// does both); its weights must stay within about `10⁻¹²` (relative) of the default's.
    fn softmax_step(&self, state: &Self::State, items: &[usize], step: SoftmaxStep<'_>) -> f64 {
        plain_softmax_step(self, state, items, step)
    }

    /// The feature vector `φ(selection)`, so that `f(selection, w) = w · φ(selection)`.
    ///
    /// # Errors
    /// [`Error::Item`](crate::Error::Item) if an item is out of range or repeated.
    fn features(&self, selection: &[usize]) -> Result<Vec<f64>> {
        check_selection(selection, self.n_items())?;
        let mut phi = vec![0.0; self.weights().len()];
        let mut state = self.empty_state();
        for &item in selection {
            self.add_gain_features(&state, item, 1.0, &mut phi);
            self.insert(&mut state, item);
        }
        Ok(phi)
    }
}

/// A family of objectives over the same items, linear in a nonnegative weight vector:
/// `f(S, w) = w · φ(S)`, one [`LinearObjective`] per `w`. What a decision-focused loss needs of a
/// problem: a predictor outputs `ŵ`, the maximiser decides on `f(·, ŵ)`, and the loss compares
/// that decision under the true `w`. The decay family ([`DecayFamily`](crate::DecayFamily)), a
/// coverage family ([`CoverageFamily`](crate::CoverageFamily), the landing family), a
/// [`FeatureBased`](crate::FeatureBased) function and a
/// [`WeightedCoverage`](crate::WeightedCoverage) (each with its weights replaced) are families.
///
/// # Example
/// ```
/// use dol_submod::{Cardinality, LinearFamily, Objective, WeightedCoverage, greedy};
///
/// let f = WeightedCoverage::new(vec![vec![0, 1], vec![1, 2]], vec![1.0, 1.0, 1.0])?;
/// // Another weight vector over the same covers.
/// let g = f.with_weights(&[0.0, 0.0, 5.0])?;
/// assert_eq!(greedy(&g, &Cardinality::new(2, 1)?)?.items, vec![1]);
/// # Ok::<(), dol_submod::Error>(())
/// ```
pub trait LinearFamily: Sync {
    /// The objective of one weight vector.
    type Objective<'a>: LinearObjective
    where
        Self: 'a;

    /// Number of items.
    fn n_items(&self) -> usize;

    /// The length of a weight vector.
    fn n_params(&self) -> usize;

    /// The objective `f(·, weights)`.
    ///
    /// # Errors
    /// [`Error::Length`](crate::Error::Length) for a vector of another length,
    /// [`Error::NotFinite`](crate::Error::NotFinite) or [`Error::Negative`](crate::Error::Negative)
    /// naming `weights`.
    fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<Self::Objective<'a>>;
}

/// Softmax weights below `e^FLUSH_LOG` (≈ 2·10⁻²²) of the largest are flushed to zero without
/// calling `exp` (the smoothed greedy's [`SoftmaxStep::flush_log`]). Their sum over any ground
/// set below 10⁵ items is under half an ulp of the normaliser (≥ 1), so the probabilities of the
/// other items are unchanged to the last bit or one; a flushed item is never drawn (its true
/// probability is below 2·10⁻²²), though its `ln p` is still exact.
pub const FLUSH_LOG: f64 = -50.0;

/// The parameters and outputs of [`LinearObjective::softmax_step`] for `n` candidates `u` with
/// gains `m_u` (the largest `m`).
#[derive(Debug)]
pub struct SoftmaxStep<'a> {
    /// `1/ε`.
    pub inv_eps: f64,
    /// A weight whose exponent `(m_u − m)/ε` is below this is flushed to 0. Objectives may
    /// take their fast path only for `flush_log ≥` [`FLUSH_LOG`] (the sampler's value).
    pub flush_log: f64,
    /// Out (length `n`): `c · e^{(m_u − m)/ε}`, or 0 if flushed, for a scale `c > 0` common to
    /// the step (1 in the default; the sampler uses only ratios of weights).
    pub weights: &'a mut [f64],
    /// Out (length `n`): the running sums of the weights, added in order, so that the step can
    /// be sampled by bisection. They may also hold flushed weights (each below `e^{flush_log}`
    /// of the largest, so below an ulp of the sums they reach); the sampler then takes the next
    /// positive weight.
    pub cumulative: &'a mut [f64],
    /// In-out (length `weights().len()`): `Σ_u weights[u] Δ(items[u] | S)` is added to it.
    pub expected: &'a mut [f64],
    /// Working space the objective may resize and use freely.
    pub work: &'a mut Vec<f64>,
    /// Working space for positions or items, likewise.
    pub work_items: &'a mut Vec<usize>,
}

/// The default [`LinearObjective::softmax_step`]: the gains and the largest; the positions that
/// pass the flush test, gathered without branches (which pass is unpredictable); `exp` over them
/// alone; the running sums; and the weighted gain features of the kept items.
pub(crate) fn plain_softmax_step<O: LinearObjective + ?Sized>(
    obj: &O,
    state: &O::State,
    items: &[usize],
    step: SoftmaxStep<'_>,
) -> f64 {
    let n = items.len();
    let work = step.work;
    work.clear();
    work.resize(2 * n, 0.0);
    let (gains, kept_weights) = work.split_at_mut(n);
    obj.gains(state, items, gains);
    let max_gain = max_of(gains);
    let kept = step.work_items;
    flush_support(gains, max_gain, step.inv_eps, step.flush_log, kept);
    let len = kept.len();
    // The weights and running sums, the flushed stretches between kept positions filled at once.
    step.weights.fill(0.0);
    let (weights, cumulative) = (step.weights, step.cumulative);
    let mut next = 0;
    let total = kept_exponentials(
        gains,
        max_gain,
        step.inv_eps,
        kept,
        |k, i, e, before, after| {
            weights[i] = e;
            kept_weights[k] = e;
            cumulative[next..i].fill(before);
            cumulative[i] = after;
            next = i + 1;
        },
    );
    cumulative[next..].fill(total);
    // The kept positions become the kept items.
    for i in kept.iter_mut() {
        *i = items[*i];
    }
    obj.add_gain_features_sum(state, kept, &kept_weights[..len], step.expected);
    total
}

/// The positions `i` whose weight passes the flush test, `(gains[i] − max)·inv_eps ≥ flush_log`,
/// into `support` in order: gathered without branches (which position passes is unpredictable),
/// by writing every position and advancing only past those that pass.
pub(crate) fn flush_support(
    gains: &[f64],
    max: f64,
    inv_eps: f64,
    flush_log: f64,
    support: &mut Vec<usize>,
) {
    support.clear();
    support.resize(gains.len(), 0);
    let slots = support.as_mut_slice();
    let mut len = 0;
    for (i, &m) in gains.iter().enumerate() {
        slots[len] = i;
        len += usize::from((m - max) * inv_eps >= flush_log);
    }
    support.truncate(len);
}

/// The weights `e^{(gains[i] − max)·inv_eps}` of the positions in `support`, in order, each
/// given to `each(k, i, e, before, after)` (its rank in `support`, its position, its weight, and
/// the running sum before and after adding it); returns the sum. `exp` runs over the support
/// alone. The one loop of the softmax step: the smoothed greedy's distribution and
/// [`LinearObjective::softmax_step`]'s default both go through it, so their weights agree to the
/// bit.
pub(crate) fn kept_exponentials(
    gains: &[f64],
    max: f64,
    inv_eps: f64,
    support: &[usize],
    mut each: impl FnMut(usize, usize, f64, f64, f64),
) -> f64 {
    let mut total = 0.0;
    for (k, &i) in support.iter().enumerate() {
        let e = ((gains[i] - max) * inv_eps).exp();
        let before = total;
        total += e;
        each(k, i, e, before, total);
    }
    total
}

/// The largest entry (NaNs ignored, like `f64::max`), with four independent running maxima so that
/// the reduction is not one long dependency chain.
pub(crate) fn max_of(values: &[f64]) -> f64 {
    let mut m = [f64::NEG_INFINITY; 4];
    let mut chunks = values.chunks_exact(4);
    for c in &mut chunks {
        for l in 0..4 {
            m[l] = m[l].max(c[l]);
        }
    }
    let tail = chunks
        .remainder()
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    m[0].max(m[1]).max(m[2].max(m[3])).max(tail)
}
