//! Weighted coverage functions.

use std::sync::OnceLock;

use super::traits::{LinearFamily, LinearObjective, Objective, Removals};
use crate::error::{Error, Result, check_nonnegative, check_selection};

/// `f(S) = Σ_{e ∈ ∪_{u∈S} C_u} w_e`: each item `u` covers a set `C_u` of elements, and the value of a
/// selection is the total weight of the elements it covers (each counted once).
///
/// Linear in the element weights, with features `φ_e(S) = 1[e covered by S]`. A gain costs
/// `O(|C_u|)`. Its family's objectives ([`LinearFamily::with_weights`], [`CoverageObjective`])
/// keep every item's gain in their state instead.
///
/// # Example
/// ```
/// use dol_submod::{Objective, WeightedCoverage};
///
/// let f = WeightedCoverage::new(vec![vec![0, 1], vec![1, 2]], vec![1.0, 2.0, 4.0])?;
/// assert_eq!(f.value(&[0, 1])?, 7.0); // element 1 counted once
/// # Ok::<(), dol_submod::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct WeightedCoverage {
    covers: Vec<Vec<u32>>,
    index: Incidence,
    weights: Vec<f64>,
}

/// Incremental state of a [`WeightedCoverage`]: which elements are covered, as flags and as
/// `1`/`0` factors (so that a gain is a sum of products without a branch per element). It does
/// not depend on the weights: one state serves any weight vector over the same covers. A gain is
/// summed afresh over the item's cover, so items covering equally many elements of equal weight
/// have exactly equal gains, and ties go to the lowest index, whatever was inserted before.
#[derive(Debug)]
pub struct CoverageState {
    /// `covered[e]` for each element.
    pub covered: Vec<bool>,
    /// `1` for an uncovered element, `0` for a covered one.
    open: Vec<f64>,
}

impl Clone for CoverageState {
    fn clone(&self) -> Self {
        Self {
            covered: self.covered.clone(),
            open: self.open.clone(),
        }
    }

    fn clone_from(&mut self, source: &Self) {
        self.covered.clone_from(&source.covered);
        self.open.clone_from(&source.open);
    }
}

/// Incremental state of a [`CoverageObjective`]: which elements are covered and, for each item,
/// its current gain and how many of its elements are still uncovered. Inserting an item updates the
/// gains of the items that share its newly covered elements (through the covers transposed), so a
/// gain is read in `O(1)` and an insert costs the number of (item, element) pairs it closes.
///
/// The gains are those of one weight vector: a state belongs to the objective that made it. They
/// carry the rounding of their subtractions (relative `10⁻¹⁵`), so exact ties between items are
/// not kept: what a family's predicted, continuous weights need, where [`CoverageState`]'s fresh
/// sums serve a coverage with repeated weights (the simulator's landings).
#[derive(Debug)]
pub struct CoverageGains {
    /// `covered[e]` for each element.
    pub covered: Vec<bool>,
    /// Each item's gain `Σ_{e ∈ C_u, e uncovered} w_e` (kept at `+0` once it covers nothing new).
    gains: Vec<f64>,
    /// Each item's number of uncovered elements.
    open: Vec<u32>,
    /// `Σ` over uncovered elements of the number of items covering them: the cost of summing
    /// gain features element by element.
    open_pairs: usize,
}

impl Clone for CoverageGains {
    fn clone(&self) -> Self {
        Self {
            covered: self.covered.clone(),
            gains: self.gains.clone(),
            open: self.open.clone(),
            open_pairs: self.open_pairs,
        }
    }

    fn clone_from(&mut self, source: &Self) {
        self.covered.clone_from(&source.covered);
        self.gains.clone_from(&source.gains);
        self.open.clone_from(&source.open);
        self.open_pairs = source.open_pairs;
    }
}

/// The covers transposed: for each element, the items covering it (compressed rows).
#[derive(Debug, Clone)]
struct Incidence {
    start: Vec<usize>,
    items: Vec<u32>,
}

impl Incidence {
    fn new(covers: &[Vec<u32>], n_elements: usize) -> Self {
        let mut start = vec![0usize; n_elements + 1];
        for cover in covers {
            for &e in cover {
                start[e as usize + 1] += 1;
            }
        }
        for e in 0..n_elements {
            start[e + 1] += start[e];
        }
        let mut next = start.clone();
        let mut items = vec![0u32; start[n_elements]];
        for (u, cover) in covers.iter().enumerate() {
            for &e in cover {
                let slot = &mut next[e as usize];
                items[*slot] = u as u32;
                *slot += 1;
            }
        }
        Self { start, items }
    }

    /// The items covering element `e`, increasing.
    fn of(&self, e: usize) -> &[u32] {
        &self.items[self.start[e]..self.start[e + 1]]
    }

    /// The number of (item, element) pairs.
    fn pairs(&self) -> usize {
        self.items.len()
    }
}

impl WeightedCoverage {
    /// Builds the function from each item's covered elements (indices below `weights.len()`, no
    /// repeats) and the element weights (finite, `≥ 0`).
    ///
    /// # Errors
    /// [`Error::Empty`] for no items, [`Error::Element`] for an element out of range or listed twice
    /// by one item, [`Error::NotFinite`]/[`Error::Negative`] naming `weights`.
    pub fn new(covers: Vec<Vec<u32>>, weights: Vec<f64>) -> Result<Self> {
        if covers.is_empty() {
            return Err(Error::Empty { what: "items" });
        }
        check_nonnegative("weights", &weights)?;
        check_covers(&covers, weights.len())?;
        let index = Incidence::new(&covers, weights.len());
        Ok(Self {
            covers,
            index,
            weights,
        })
    }

    /// Number of elements.
    #[must_use]
    pub fn n_elements(&self) -> usize {
        self.weights.len()
    }

    /// The elements item `item` covers.
    ///
    /// # Panics
    /// If `item` is out of range.
    #[must_use]
    pub fn cover(&self, item: usize) -> &[u32] {
        &self.covers[item]
    }
}

/// Checks that every cover lists elements below `n_elements`, each once.
fn check_covers(covers: &[Vec<u32>], n_elements: usize) -> Result<()> {
    if covers.is_empty() {
        return Err(Error::Empty { what: "items" });
    }
    let mut seen = vec![usize::MAX; n_elements];
    for (item, cover) in covers.iter().enumerate() {
        for &e in cover {
            let element = e as usize;
            if element >= n_elements {
                return Err(Error::Element {
                    item,
                    element,
                    reason: "out of range of the element weights",
                });
            }
            if std::mem::replace(&mut seen[element], item) == item {
                return Err(Error::Element {
                    item,
                    element,
                    reason: "listed twice",
                });
            }
        }
    }
    Ok(())
}

/// `Σ_{e ∈ C_u} w_e` for every item `u`, each summed in cover order from `+0`.
fn singles(covers: &[Vec<u32>], weights: &[f64]) -> Vec<f64> {
    covers
        .iter()
        .map(|c| c.iter().fold(0.0, |acc, &e| acc + weights[e as usize]))
        .collect()
}

/// The incremental evaluation every weighted coverage shares, over borrowed covers and weights.
#[derive(Clone, Copy)]
struct Cover<'a> {
    covers: &'a [Vec<u32>],
    index: &'a Incidence,
    weights: &'a [f64],
}

impl Cover<'_> {
    fn fresh_state(self) -> CoverageState {
        CoverageState {
            covered: vec![false; self.weights.len()],
            open: vec![1.0; self.weights.len()],
        }
    }

    /// `Σ_{e ∈ C_u, e uncovered} w_e`, summed over every element of the cover with the covered
    /// ones contributing `w_e · 0 = +0` (the same sum, without an unpredictable branch per
    /// element).
    fn fresh_gain(self, state: &CoverageState, item: usize) -> f64 {
        let (open, w) = (state.open.as_slice(), self.weights);
        // From +0 (not `sum`'s −0), so that every zero gain is the same +0, whether its elements
        // are covered or it has none: the maximisers order gains totally, −0 below +0.
        self.covers[item]
            .iter()
            .fold(0.0, |acc, &e| acc + w[e as usize] * open[e as usize])
    }

    fn fresh_insert(self, state: &mut CoverageState, item: usize) {
        for &e in &self.covers[item] {
            let e = e as usize;
            state.covered[e] = true;
            state.open[e] = 0.0;
        }
    }

    fn fresh_add_gain_features(
        self,
        state: &CoverageState,
        item: usize,
        scale: f64,
        out: &mut [f64],
    ) {
        let open = state.open.as_slice();
        for &e in &self.covers[item] {
            out[e as usize] += scale * open[e as usize];
        }
    }

    /// The state of the empty selection, given each item's gain there.
    fn empty_state(self, singles: &[f64]) -> CoverageGains {
        CoverageGains {
            covered: vec![false; self.weights.len()],
            gains: singles.to_vec(),
            open: self.covers.iter().map(|c| c.len() as u32).collect(),
            open_pairs: self.index.pairs(),
        }
    }

    fn gain(state: &CoverageGains, item: usize) -> f64 {
        state.gains[item]
    }

    /// Covers `item`'s elements; each newly covered element's weight leaves the gain of every item
    /// covering it. A gain whose item has no uncovered element left is set to exactly `+0` (not the
    /// rounding residue of the subtractions), and one rounding below zero is clamped to `+0`.
    fn insert(self, state: &mut CoverageGains, item: usize) {
        for &e in &self.covers[item] {
            let e = e as usize;
            if state.covered[e] {
                continue;
            }
            state.covered[e] = true;
            let w = self.weights[e];
            let sharing = self.index.of(e);
            state.open_pairs -= sharing.len();
            for &j in sharing {
                let j = j as usize;
                state.open[j] -= 1;
                let g = state.gains[j] - w;
                state.gains[j] = if state.open[j] > 0 && g > 0.0 { g } else { 0.0 };
            }
        }
    }

    fn add_gain_features(self, state: &CoverageGains, item: usize, scale: f64, out: &mut [f64]) {
        for &e in &self.covers[item] {
            let e = e as usize;
            out[e] += if state.covered[e] { 0.0 } else { scale };
        }
    }

    /// `Σ_t scales[t] Δ(items[t] | S)`, item by item over the covers, or element by element over
    /// the uncovered elements and the items covering them, whichever visits fewer pairs.
    fn add_gain_features_sum(
        self,
        state: &CoverageGains,
        items: &[usize],
        scales: &[f64],
        out: &mut [f64],
    ) {
        let by_item: usize = items.iter().map(|&u| self.covers[u].len()).sum();
        if by_item <= state.open_pairs + self.weights.len() {
            for (&item, &scale) in items.iter().zip(scales) {
                if scale != 0.0 {
                    self.add_gain_features(state, item, scale, out);
                }
            }
            return;
        }
        let mut dense = vec![0.0; self.covers.len()];
        for (&item, &scale) in items.iter().zip(scales) {
            dense[item] += scale;
        }
        for (e, o) in out.iter_mut().enumerate() {
            if !state.covered[e] {
                *o += self
                    .index
                    .of(e)
                    .iter()
                    .fold(0.0, |acc, &j| acc + dense[j as usize]);
            }
        }
    }

    /// [`Objective::removals`] by cover counts: an element covered once in `S` is lost with the
    /// item covering it and regained by every item covering it. Each gain against `S` is summed
    /// afresh over the item's cover (as [`fresh_gain`](Self::fresh_gain) sums it), the weights
    /// of the lost elements added in cover order; `f(S)` is summed over the covered elements in
    /// element order.
    fn removals(self, items: &[usize]) -> Removals {
        let (n, w) = (self.covers.len(), self.weights);
        let mut count = vec![0u32; w.len()];
        for &i in items {
            for &e in &self.covers[i] {
                count[e as usize] += 1;
            }
        }
        let open: Vec<f64> = count
            .iter()
            .map(|&c| if c == 0 { 1.0 } else { 0.0 })
            .collect();
        let against_s: Vec<f64> = self
            .covers
            .iter()
            .map(|c| {
                c.iter()
                    .fold(0.0, |acc, &e| acc + w[e as usize] * open[e as usize])
            })
            .collect();
        let value = count
            .iter()
            .zip(w)
            .filter(|&(&c, _)| c > 0)
            .fold(0.0, |acc, (_, &w)| acc + w);
        let mut rest = Vec::with_capacity(items.len());
        let mut gains = Vec::with_capacity(items.len() * n);
        for &i in items {
            let at = gains.len();
            gains.extend_from_slice(&against_s);
            let g = &mut gains[at..];
            let mut lost = 0.0;
            for &e in &self.covers[i] {
                if count[e as usize] == 1 {
                    let we = w[e as usize];
                    lost += we;
                    for &j in self.index.of(e as usize) {
                        g[j as usize] += we;
                    }
                }
            }
            rest.push(value - lost);
        }
        Removals { value, rest, gains }
    }

    /// The elements `selection` covers, marked (after checking the selection).
    fn covered_by(self, selection: &[usize]) -> Result<Vec<bool>> {
        check_selection(selection, self.covers.len())?;
        let mut covered = vec![false; self.weights.len()];
        for &item in selection {
            for &e in &self.covers[item] {
                covered[e as usize] = true;
            }
        }
        Ok(covered)
    }

    /// `f(selection)`: the items' gains in order, each summed over its newly covered elements in
    /// cover order (what inserting them one by one gives, without a state's gains).
    fn value(self, selection: &[usize]) -> Result<f64> {
        check_selection(selection, self.covers.len())?;
        let mut covered = vec![false; self.weights.len()];
        let mut total = 0.0;
        for &item in selection {
            let mut gain = 0.0;
            for &e in &self.covers[item] {
                let e = e as usize;
                if !covered[e] {
                    covered[e] = true;
                    gain += self.weights[e];
                }
            }
            total += gain;
        }
        Ok(total)
    }

    /// `φ(selection)`: 1 for each covered element.
    fn features(self, selection: &[usize]) -> Result<Vec<f64>> {
        Ok(self
            .covered_by(selection)?
            .into_iter()
            .map(|c| if c { 1.0 } else { 0.0 })
            .collect())
    }
}

impl WeightedCoverage {
    fn shared(&self) -> Cover<'_> {
        Cover {
            covers: &self.covers,
            index: &self.index,
            weights: &self.weights,
        }
    }
}

impl Objective for WeightedCoverage {
    type State = CoverageState;

    fn n_items(&self) -> usize {
        self.covers.len()
    }

    fn empty_state(&self) -> CoverageState {
        self.shared().fresh_state()
    }

    fn gain(&self, state: &CoverageState, item: usize) -> f64 {
        self.shared().fresh_gain(state, item)
    }

    fn insert(&self, state: &mut CoverageState, item: usize) {
        self.shared().fresh_insert(state, item);
    }

    fn value(&self, selection: &[usize]) -> Result<f64> {
        self.shared().value(selection)
    }

    fn removals(&self, items: &[usize]) -> Option<Removals> {
        Some(self.shared().removals(items))
    }
}

impl LinearObjective for WeightedCoverage {
    fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn add_gain_features(&self, state: &CoverageState, item: usize, scale: f64, out: &mut [f64]) {
        self.shared()
            .fresh_add_gain_features(state, item, scale, out);
    }

    fn features(&self, selection: &[usize]) -> Result<Vec<f64>> {
        self.shared().features(selection)
    }
}

/// The weighted coverages over fixed covers, one per weight vector: `f(S, w) = w · φ(S)` with
/// `φ_e(S) = 1[e covered by S]`. Built once (the covers are checked and transposed once), it
/// lends each weight vector an objective ([`CoverageFamily::with_weights`]) without copying the
/// covers: what a predictor of element weights needs, one objective per context.
///
/// In `dol` the elements are road vertices, the items tours (each covering the vertices it
/// visits) and the weights a context's expected landings per vertex: `f(S, w)` is then the
/// expected number of UAVs whose landing vertex a selected tour visits.
#[derive(Debug, Clone)]
pub struct CoverageFamily {
    covers: Vec<Vec<u32>>,
    index: Incidence,
    n_elements: usize,
}

impl CoverageFamily {
    /// The family over `n_elements` elements in which item `u` covers `covers[u]`.
    ///
    /// # Errors
    /// As [`WeightedCoverage::new`]: no items, an element out of range or listed twice.
    pub fn new(covers: Vec<Vec<u32>>, n_elements: usize) -> Result<Self> {
        check_covers(&covers, n_elements)?;
        let index = Incidence::new(&covers, n_elements);
        Ok(Self {
            covers,
            index,
            n_elements,
        })
    }

    /// Number of items.
    #[must_use]
    pub fn n_items(&self) -> usize {
        self.covers.len()
    }

    /// Number of elements: the length of a weight vector.
    #[must_use]
    pub fn n_elements(&self) -> usize {
        self.n_elements
    }

    /// The elements item `item` covers.
    ///
    /// # Panics
    /// If `item` is out of range.
    #[must_use]
    pub fn cover(&self, item: usize) -> &[u32] {
        &self.covers[item]
    }

    /// The objective with element weights `weights`.
    ///
    /// # Errors
    /// [`Error::Length`] for a weight vector of another length, [`Error::NotFinite`] or
    /// [`Error::Negative`] naming `weights`.
    pub fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<CoverageObjective<'a>> {
        covering(&self.covers, &self.index, self.n_elements, weights)
    }
}

/// The coverage objective of `covers` (over `n_elements` elements, transposed in `index`) with
/// element weights `weights`.
fn covering<'a>(
    covers: &'a [Vec<u32>],
    index: &'a Incidence,
    n_elements: usize,
    weights: &'a [f64],
) -> Result<CoverageObjective<'a>> {
    if weights.len() != n_elements {
        return Err(Error::Length {
            what: "weights",
            expected: n_elements,
            got: weights.len(),
        });
    }
    check_nonnegative("weights", weights)?;
    Ok(CoverageObjective {
        cover: Cover {
            covers,
            index,
            weights,
        },
        singles: OnceLock::new(),
    })
}

impl LinearFamily for CoverageFamily {
    type Objective<'a> = CoverageObjective<'a>;

    fn n_items(&self) -> usize {
        self.covers.len()
    }

    fn n_params(&self) -> usize {
        self.n_elements
    }

    fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<CoverageObjective<'a>> {
        CoverageFamily::with_weights(self, weights)
    }
}

/// The family of coverages over the same covers: this coverage with its element weights replaced.
impl LinearFamily for WeightedCoverage {
    type Objective<'a> = CoverageObjective<'a>;

    fn n_items(&self) -> usize {
        self.covers.len()
    }

    fn n_params(&self) -> usize {
        self.weights.len()
    }

    fn with_weights<'a>(&'a self, weights: &'a [f64]) -> Result<CoverageObjective<'a>> {
        covering(&self.covers, &self.index, self.weights.len(), weights)
    }
}

/// One objective of a [`CoverageFamily`]: its covers and a borrowed weight vector. Each item's
/// gain at the empty selection is summed when a maximiser first asks for the empty state, and
/// kept.
#[derive(Clone)]
pub struct CoverageObjective<'a> {
    cover: Cover<'a>,
    singles: OnceLock<Vec<f64>>,
}

impl CoverageObjective<'_> {
    fn singles(&self) -> &[f64] {
        self.singles
            .get_or_init(|| singles(self.cover.covers, self.cover.weights))
    }
}

impl std::fmt::Debug for CoverageObjective<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoverageObjective")
            .field("items", &self.cover.covers.len())
            .field("elements", &self.cover.weights.len())
            .finish()
    }
}

impl Objective for CoverageObjective<'_> {
    type State = CoverageGains;

    fn n_items(&self) -> usize {
        self.cover.covers.len()
    }

    fn empty_state(&self) -> CoverageGains {
        self.cover.empty_state(self.singles())
    }

    fn gain(&self, state: &CoverageGains, item: usize) -> f64 {
        Cover::gain(state, item)
    }

    fn insert(&self, state: &mut CoverageGains, item: usize) {
        self.cover.insert(state, item);
    }

    fn value(&self, selection: &[usize]) -> Result<f64> {
        self.cover.value(selection)
    }

    fn removals(&self, items: &[usize]) -> Option<Removals> {
        Some(self.cover.removals(items))
    }
}

impl LinearObjective for CoverageObjective<'_> {
    fn weights(&self) -> &[f64] {
        self.cover.weights
    }

    fn add_gain_features(&self, state: &CoverageGains, item: usize, scale: f64, out: &mut [f64]) {
        self.cover.add_gain_features(state, item, scale, out);
    }

    fn add_gain_features_sum(
        &self,
        state: &CoverageGains,
        items: &[usize],
        scales: &[f64],
        out: &mut [f64],
    ) {
        self.cover.add_gain_features_sum(state, items, scales, out);
    }

    fn features(&self, selection: &[usize]) -> Result<Vec<f64>> {
        self.cover.features(selection)
    }
}
