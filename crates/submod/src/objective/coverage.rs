//! Weighted coverage functions.

use super::{LinearObjective, Objective};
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

/// Incremental state of a [`WeightedCoverage`]: which elements are covered.
#[derive(Debug, Clone)]
pub struct CoverageState {
    /// `covered[e]` for each element.
    pub covered: Vec<bool>,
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
        let mut seen = vec![usize::MAX; weights.len()];
        for (item, cover) in covers.iter().enumerate() {
            for &e in cover {
                let element = e as usize;
                if element >= weights.len() {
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

impl Objective for WeightedCoverage {
    type State = CoverageState;

    fn n_items(&self) -> usize {
        self.covers.len()
    }

    fn empty_state(&self) -> CoverageState {
        CoverageState {
            covered: vec![false; self.weights.len()],
        }
    }

    fn gain(&self, state: &CoverageState, item: usize) -> f64 {
        self.covers[item]
            .iter()
            .filter(|&&e| !state.covered[e as usize])
            .map(|&e| self.weights[e as usize])
            .sum()
    }

    fn insert(&self, state: &mut CoverageState, item: usize) {
        for &e in &self.covers[item] {
            state.covered[e as usize] = true;
        }
    }
}

impl LinearObjective for WeightedCoverage {
    fn weights(&self) -> &[f64] {
        &self.weights
    }

    fn add_gain_features(&self, state: &CoverageState, item: usize, scale: f64, out: &mut [f64]) {
        for &e in &self.covers[item] {
            if !state.covered[e as usize] {
                out[e as usize] += scale;
            }
        }
    }
}
