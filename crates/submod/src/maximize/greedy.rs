//! The greedy algorithm and its lazy (accelerated) form.

use super::selection::{Selection, check_sizes};
use crate::constraint::Constraint;
use crate::error::Result;
use crate::objective::Objective;

/// The greedy algorithm: repeatedly add the feasible item of largest marginal gain, until no item
/// can be added.
///
/// Ties are broken by the lowest item index, so the output is deterministic. Items of zero gain are
/// still added while the constraint allows (a monotone objective never loses by it). Each step's
/// gains are computed as one batch ([`Objective::gains`]).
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
    let (mut candidates, mut gains) = (Vec::with_capacity(n), Vec::with_capacity(n));
    loop {
        candidates.clear();
        candidates
            .extend((0..n).filter(|&item| !chosen[item] && constraint.can_insert(&cstate, item)));
        gains.clear();
        gains.resize(candidates.len(), 0.0);
        objective.gains(&state, &candidates, &mut gains);
        selection.gain_evaluations += candidates.len() as u64;
        let mut best: Option<(usize, f64)> = None;
        for (&item, &g) in candidates.iter().zip(&gains) {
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

/// The gain's bits mapped to an unsigned integer in `f64::total_cmp` order.
#[inline]
fn ordered(gain: f64) -> u64 {
    let bits = gain.to_bits();
    if bits >> 63 == 1 {
        !bits
    } else {
        bits | (1 << 63)
    }
}

/// A key ordering `(gain, −item)` lexicographically as one integer.
#[inline]
fn key(gain: f64, item: usize) -> u128 {
    (u128::from(ordered(gain)) << 64) | u128::from(!(item as u64))
}

/// Mantissa bits that index a bucket of [`Buckets`] within one octave: buckets are `2^-6` wide,
/// relative. Finer buckets recompute fewer needless bounds but scatter the pushes over more
/// buckets: on the `dol bench greedy` instance 2⁶ per octave cost 1.2 % more evaluations than 2¹⁰
/// and ran faster (11.6 against 14.5 ms, fastest of 21).
const MANTISSA_BITS: u32 = 6;
/// Octaves of gain below the largest initial gain that get buckets of their own; smaller bounds
/// share the lowest bucket.
const OCTAVES: usize = 32;
/// Number of buckets.
const N_BUCKETS: usize = (OCTAVES << MANTISSA_BITS) + 1;
/// Low bits of [`ordered`] dropped by the bucket index.
const SHIFT: u32 = 52 - MANTISSA_BITS;

/// The inverse of [`ordered`].
#[inline]
fn unordered(bits: u64) -> f64 {
    f64::from_bits(if bits >> 63 == 1 {
        bits & !(1 << 63)
    } else {
        !bits
    })
}

/// An item waiting in a bucket and the step at which its bound was computed. The bound itself is
/// not kept: the bucket places it closely enough, and a fresh bound has already been compared
/// with the step's best when it was computed. Eight bytes, so a visit touches no per-item array
/// and streams half the memory a stored bound would.
#[derive(Clone, Copy)]
struct Entry {
    item: u32,
    step: u32,
}

/// Items by the bucket of their stale bound: bucket `b` holds the bounds whose [`ordered`] bits
/// have their high bits (`ordered >> SHIFT`) equal to `base + b`; everything at or below `base`
/// shares bucket 0. Bounds only fall, so the highest non-empty bucket only moves down.
struct Buckets {
    lists: Vec<Vec<Entry>>,
    base: u64,
}
impl Buckets {
    /// The buckets of the initial bounds (their edges from the largest), and the best
    /// `(key, bucket)` among them: step 0's, whose bounds are all fresh.
    fn fill(initial: Vec<(u32, f64)>) -> (Self, Option<(u128, usize)>) {
        let largest = initial
            .iter()
            .map(|&(_, b)| b)
            .fold(f64::NEG_INFINITY, |m, b| {
                if b.total_cmp(&m).is_gt() { b } else { m }
            });
        let mut buckets = Self::new(largest);
        let mut first_best: Option<(u128, usize)> = None;
        for (item, bound) in initial {
            let b = buckets.of(bound);
            let k = key(bound, item as usize);
            if first_best.is_none_or(|(bk, _)| k > bk) {
                first_best = Some((k, b));
            }
            buckets.lists[b].push(Entry { item, step: 0 });
        }
        (buckets, first_best)
    }

    fn new(largest: f64) -> Self {
        Self {
            lists: vec![Vec::new(); N_BUCKETS],
            base: (ordered(largest) >> SHIFT).saturating_sub(N_BUCKETS as u64 - 1),
        }
    }

    /// The bucket of a bound.
    #[inline]
    fn of(&self, bound: f64) -> usize {
        let high = (ordered(bound) >> SHIFT).saturating_sub(self.base);
        high.min(N_BUCKETS as u64 - 1) as usize
    }

    /// Every bound in bucket `b` has `ordered(bound) < edge(b)`.
    #[inline]
    fn edge(&self, b: usize) -> u128 {
        u128::from(self.base + b as u64 + 1) << SHIFT
    }
}

/// Lazy greedy (Minoux's accelerated greedy): the same selection as [`greedy`], with far fewer gain
/// evaluations.
///
/// By submodularity an item's gain can only fall as the selection grows, so a gain computed earlier
/// is an upper bound. Items wait in buckets by the high bits of their bound (2⁶ buckets per octave,
/// so one bucket spans a relative width of about 1.6 %). A step walks the buckets from the top and
/// recomputes every stale bound in each (as one batch, [`Objective::gains`]), until the best fresh gain is at least the upper edge of the
/// next bucket: then no stale bound can reach it, and the best fresh item (largest gain, lowest
/// index among ties, compared as one packed integer) is exactly the greedy's choice. Compared with
/// a heap, a recomputed item costs one push onto its new bucket instead of a sift through
/// `log n` levels, at the price of recomputing the rest of the last bucket visited. Items that
/// become infeasible are dropped (for a matroid they never become feasible again).
///
/// Complexity: `n` gain evaluations to fill the buckets, then those of the items whose bound lies
/// within one bucket of the chosen gain or above, per step; `n` per step in the worst case.
///
/// Exactness needs gains that never increase in floating point as well; both this and [`greedy`]
/// compute gains through [`Objective::gains`] from the same states, so the two agree whenever the
/// computed gains are submodular (the tests check this on random instances).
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
    if u32::try_from(n).is_err() {
        // Bucket entries are 32-bit; a ground set this large is beyond any memory anyway.
        return greedy(objective, constraint);
    }
    let mut state = objective.empty_state();
    let mut cstate = constraint.empty_state();
    let mut selection = Selection {
        items: Vec::with_capacity(constraint.max_size()),
        value: 0.0,
        gain_evaluations: 0,
    };
    let initial = initial_bounds(objective, constraint, &state, &cstate, &mut selection);
    let (mut buckets, first_best) = Buckets::fill(initial);
    let mut top = N_BUCKETS - 1;
    let mut scratch = Refresh::default();
    for step in 0u32.. {
        if selection.items.len() >= constraint.max_size() {
            break;
        }
        // The best fresh (key, bucket) so far in this step.
        let mut best = if step == 0 { first_best } else { None };
        while top > 0 && buckets.lists[top].is_empty() {
            top -= 1;
        }
        let mut b = top;
        loop {
            while b > 0 && buckets.lists[b].is_empty() {
                b -= 1;
            }
            if buckets.lists[b].is_empty() || best.is_some_and(|(k, _)| k >> 64 >= buckets.edge(b))
            {
                break;
            }
            selection.gain_evaluations += scratch.bucket(
                &mut buckets,
                b,
                step,
                (objective, &state),
                (constraint, &cstate),
                &mut best,
            );
            if b == 0 {
                break;
            }
            b -= 1;
        }
        let Some((k, bucket)) = best else { break };
        let item = !(k as u64) as usize;
        let list = &mut buckets.lists[bucket];
        let Some(at) = list.iter().position(|e| e.item as usize == item) else {
            break;
        };
        list.swap_remove(at);
        objective.insert(&mut state, item);
        constraint.insert(&mut cstate, item);
        selection.items.push(item);
        selection.value += unordered((k >> 64) as u64);
    }
    Ok(selection)
}

/// Every feasible item's gain on the empty selection, in batches of a few thousand items, as
/// `(item, bound)`; the evaluations are counted in `selection`.
fn initial_bounds<O, C>(
    objective: &O,
    constraint: &C,
    state: &O::State,
    cstate: &C::State,
    selection: &mut Selection,
) -> Vec<(u32, f64)>
where
    O: Objective + ?Sized,
    C: Constraint + ?Sized,
{
    const BATCH: usize = 4096;
    let n = objective.n_items();
    let mut initial: Vec<(u32, f64)> = Vec::with_capacity(n);
    let (mut batch, mut bounds) = (Vec::with_capacity(BATCH), vec![0.0; BATCH]);
    for start in (0..n).step_by(BATCH) {
        batch.clear();
        batch.extend(
            (start..(start + BATCH).min(n)).filter(|&item| constraint.can_insert(cstate, item)),
        );
        let bounds = &mut bounds[..batch.len()];
        objective.gains(state, &batch, bounds);
        selection.gain_evaluations += batch.len() as u64;
        // `n < 2³²` was checked by the caller.
        initial.extend(
            batch
                .iter()
                .zip(bounds.iter())
                .map(|(&i, &b)| (i as u32, b)),
        );
    }
    initial
}

/// The buffers of one bucket's refresh, kept across steps.
#[derive(Default)]
struct Refresh {
    spare: Vec<Entry>,
    stale: Vec<usize>,
    fresh_gains: Vec<f64>,
}

impl Refresh {
    /// Visits bucket `b` at `step`: drops the items that can no longer be inserted, keeps the
    /// fresh entries (they met `best` when computed), recomputes the stale ones in one batch and
    /// moves each to the bucket of its new bound (never above `b`), updating `best`. Returns the
    /// gain evaluations.
    #[inline(always)]
    fn bucket<O, C>(
        &mut self,
        buckets: &mut Buckets,
        b: usize,
        step: u32,
        (objective, state): (&O, &O::State),
        (constraint, cstate): (&C, &C::State),
        best: &mut Option<(u128, usize)>,
    ) -> u64
    where
        O: Objective + ?Sized,
        C: Constraint + ?Sized,
    {
        let visiting = std::mem::take(&mut buckets.lists[b]);
        let mut keep = std::mem::take(&mut self.spare);
        self.stale.clear();
        for &entry in &visiting {
            let item = entry.item as usize;
            if !constraint.can_insert(cstate, item) {
                continue;
            }
            if entry.step == step {
                keep.push(entry);
            } else {
                self.stale.push(item);
            }
        }
        self.fresh_gains.clear();
        self.fresh_gains.resize(self.stale.len(), 0.0);
        objective.gains(state, &self.stale, &mut self.fresh_gains);
        for (&item, &bound) in self.stale.iter().zip(&self.fresh_gains) {
            let bucket = buckets.of(bound).min(b);
            let k = key(bound, item);
            if best.is_none_or(|(bk, _)| k > bk) {
                *best = Some((k, bucket));
            }
            // `n < 2³²` was checked by the caller.
            let entry = Entry {
                item: item as u32,
                step,
            };
            if bucket == b {
                keep.push(entry);
            } else {
                buckets.lists[bucket].push(entry);
            }
        }
        buckets.lists[b] = keep;
        self.spare = visiting;
        self.spare.clear();
        self.stale.len() as u64
    }
}
