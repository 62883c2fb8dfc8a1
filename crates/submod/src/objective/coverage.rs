//! Weighted coverage functions.

use super::traits::{LinearFamily, LinearObjective, Objective};
use crate::error::{Error, Result, check_nonnegative};

/// `f(S) = Σ_{e ∈ ∪_{u∈S} C_u} w_e`: each item `u` covers a set `C_u` of elements, and the value of a
/// selection is the total weight of the elements it covers (each counted once).
///
/// Linear in the element weights, with features `φ_e(S) = 1[e covered by S]`. A gain costs
/// `O(|C_u|)`.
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
    weights: Vec<f64>,
}

/// Incremental state of a [`WeightedCoverage`]: which elements are covered, as flags and as
/// `1`/`0` factors (so that a gain is a sum of products without a branch per element). It does
/// not depend on the weights: one state serves any weight vector over the same covers.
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
        Ok(Self { covers, weights })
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

/// The incremental evaluation every weighted coverage shares, over borrowed covers and weights.
#[derive(Clone, Copy)]
struct Cover<'a> {
    covers: &'a [Vec<u32>],
    weights: &'a [f64],
}

impl Cover<'_> {
    fn empty_state(self) -> CoverageState {
        CoverageState {
            covered: vec![false; self.weights.len()],
            open: vec![1.0; self.weights.len()],
        }
    }

    /// `Σ_{e ∈ C_u, e uncovered} w_e`, summed over every element of the cover with the covered
    /// ones contributing `w_e · 0 = +0` (the same sum, without an unpredictable branch per
    /// element).
    fn gain(self, state: &CoverageState, item: usize) -> f64 {
        let (open, w) = (state.open.as_slice(), self.weights);
        // From +0 (not `sum`'s −0), so that every zero gain is the same +0, whether its elements
        // are covered or it has none: the maximisers order gains totally, −0 below +0.
        self.covers[item]
            .iter()
            .fold(0.0, |acc, &e| acc + w[e as usize] * open[e as usize])
    }

    fn insert(self, state: &mut CoverageState, item: usize) {
        for &e in &self.covers[item] {
            let e = e as usize;
            state.covered[e] = true;
            state.open[e] = 0.0;
        }
    }

    fn add_gain_features(self, state: &CoverageState, item: usize, scale: f64, out: &mut [f64]) {
        let open = state.open.as_slice();
        for &e in &self.covers[item] {
            out[e as usize] += scale * open[e as usize];
        }
    }
}

impl WeightedCoverage {
    fn shared(&self) -> Cover<'_> {
        Cover {
            covers: &self.covers,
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
        self.shared().empty_state()
    }

    fn gain(&self, state: &CoverageState, item: usize) -> f64 {
        self.shared().gain(state, item)
    }

    fn insert(&self, state: &mut CoverageState, item: usize) {
        self.shared().insert(state, item);
    }
}

impl LinearObjective for WeightedCoverage {
    fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn add_gain_features(&self, state: &CoverageState, item: usize, scale: f64, out: &mut [f64]) {
        self.shared().add_gain_features(state, item, scale, out);
    }
}

/// The weighted coverages over fixed covers, one per weight vector: `f(S, w) = w · φ(S)` with
/// `φ_e(S) = 1[e covered by S]`. Built once (the covers are checked once), it lends each weight
/// vector an objective ([`CoverageFamily::with_weights`]) without copying the covers: what a
/// predictor of element weights needs, one objective per context.
///
/// In `dol` the elements are road vertices, the items tours (each covering the vertices it
/// visits) and the weights a context's expected landings per vertex: `f(S, w)` is then the
/// expected number of UAVs whose landing vertex a selected tour visits.
#[derive(Debug, Clone)]
pub struct CoverageFamily {
    covers: Vec<Vec<u32>>,
    n_elements: usize,
}

impl CoverageFamily {
    /// The family over `n_elements` elements in which item `u` covers `covers[u]`.
    ///
    /// # Errors
    /// As [`WeightedCoverage::new`]: no items, an element out of range or listed twice.
    pub fn new(covers: Vec<Vec<u32>>, n_elements: usize) -> Result<Self> {
        check_covers(&covers, n_elements)?;
        Ok(Self { covers, n_elements })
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
        covering(&self.covers, self.n_elements, weights)
    }
}

/// The coverage objective of `covers` (over `n_elements` elements) with element weights `weights`.
fn covering<'a>(
    covers: &'a [Vec<u32>],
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
    Ok(CoverageObjective(Cover { covers, weights }))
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
        covering(&self.covers, self.weights.len(), weights)
    }
}

/// One objective of a [`CoverageFamily`]: its covers and a borrowed weight vector.
#[derive(Clone, Copy)]
pub struct CoverageObjective<'a>(Cover<'a>);

impl std::fmt::Debug for CoverageObjective<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoverageObjective")
            .field("items", &self.0.covers.len())
            .field("elements", &self.0.weights.len())
            .finish()
    }
}

impl Objective for CoverageObjective<'_> {
    type State = CoverageState;

    fn n_items(&self) -> usize {
        self.0.covers.len()
    }

    fn empty_state(&self) -> CoverageState {
        self.0.empty_state()
    }

    fn gain(&self, state: &CoverageState, item: usize) -> f64 {
        self.0.gain(state, item)
    }

    fn insert(&self, state: &mut CoverageState, item: usize) {
        self.0.insert(state, item);
    }
}

impl LinearObjective for CoverageObjective<'_> {
    fn weights(&self) -> &[f64] {
        self.0.weights
    }

    fn add_gain_features(&self, state: &CoverageState, item: usize, scale: f64, out: &mut [f64]) {
        self.0.add_gain_features(state, item, scale, out);
    }
}
