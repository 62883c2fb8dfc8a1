//! The cardinality constraint `|S| ≤ k`.

use super::traits::Constraint;
use crate::error::{Error, Result};

/// `|S| ≤ k` over `n` items (the paper's Eq. 5 with `k = n_g`): a uniform matroid.
/// Feasibility is `O(1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cardinality {
    n_items: usize,
    k: usize,
}

impl Cardinality {
    /// `|S| ≤ k` over `n_items` items; `k > n_items` is allowed and behaves as `k = n_items`.
    ///
    /// # Errors
    /// [`Error::Empty`] if `n_items == 0`; [`Error::Parameter`] if `k == 0`.
    pub fn new(n_items: usize, k: usize) -> Result<Self> {
        if n_items == 0 {
            return Err(Error::Empty { what: "items" });
        }
        if k == 0 {
            return Err(Error::Parameter {
                what: "k",
                value: 0.0,
                reason: "the cardinality bound must be at least 1",
            });
        }
        Ok(Self { n_items, k })
    }

    /// The bound `k`.
    #[must_use]
    pub fn k(&self) -> usize {
        self.k
    }
}

impl Constraint for Cardinality {
    type State = usize;

    fn n_items(&self) -> usize {
        self.n_items
    }

    fn max_size(&self) -> usize {
        self.k.min(self.n_items)
    }

    fn empty_state(&self) -> usize {
        0
    }

    #[inline]
    fn can_insert(&self, size: &usize, _item: usize) -> bool {
        *size < self.k
    }

    #[inline]
    fn insert(&self, size: &mut usize, _item: usize) {
        *size += 1;
    }

    #[inline]
    fn uniform_insert(&self, size: &usize) -> Option<bool> {
        Some(*size < self.k)
    }
}
