//! A general matroid given by an independence oracle.

use super::traits::Constraint;
use crate::error::{Error, Result};

/// Answers whether a set of items is independent. Any `Fn(&[usize]) -> bool` is one.
pub trait IndependenceOracle {
    /// Whether `set` (distinct items, in no particular order) is independent.
    fn is_independent(&self, set: &[usize]) -> bool;
}

impl<F: Fn(&[usize]) -> bool> IndependenceOracle for F {
    fn is_independent(&self, set: &[usize]) -> bool {
        self(set)
    }
}

/// A matroid over `0..n` known only through an [`IndependenceOracle`].
///
/// The oracle must describe a matroid (down-closed, with the exchange property) for the greedy's
/// ½-guarantee; this is the caller's responsibility and is not checked beyond `∅` being independent.
/// Each feasibility check is one oracle call on `S ∪ {u}`.
///
/// # Example
/// ```
/// use dol_submod::{Constraint, OracleMatroid};
///
/// // A graphic matroid on a triangle: any two of its three edges form a forest, all three do not.
/// let m = OracleMatroid::new(3, |s: &[usize]| s.len() <= 2)?;
/// assert_eq!(m.max_size(), 2);
/// # Ok::<(), dol_submod::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct OracleMatroid<O> {
    n_items: usize,
    oracle: O,
    rank: usize,
}

impl<O: IndependenceOracle> OracleMatroid<O> {
    /// Wraps `oracle` over `n_items` items; the rank is found by one greedy pass (`n` oracle calls).
    ///
    /// # Errors
    /// [`Error::Empty`] for `n_items == 0`; [`Error::Constraint`] if the oracle rejects the empty set
    /// or every singleton.
    pub fn new(n_items: usize, oracle: O) -> Result<Self> {
        if n_items == 0 {
            return Err(Error::Empty { what: "items" });
        }
        if !oracle.is_independent(&[]) {
            return Err(Error::Constraint {
                reason: "the independence oracle rejects the empty set",
            });
        }
        let mut basis = Vec::new();
        for item in 0..n_items {
            basis.push(item);
            if !oracle.is_independent(&basis) {
                basis.pop();
            }
        }
        if basis.is_empty() {
            return Err(Error::Constraint {
                reason: "the independence oracle rejects every single item",
            });
        }
        Ok(Self {
            n_items,
            oracle,
            rank: basis.len(),
        })
    }
}

impl<O: IndependenceOracle> Constraint for OracleMatroid<O> {
    type State = Vec<usize>;

    fn n_items(&self) -> usize {
        self.n_items
    }

    fn max_size(&self) -> usize {
        self.rank
    }

    fn empty_state(&self) -> Vec<usize> {
        Vec::with_capacity(self.rank + 1)
    }

    fn can_insert(&self, set: &Vec<usize>, item: usize) -> bool {
        if set.len() >= self.rank {
            return false;
        }
        let mut extended = set.clone();
        extended.push(item);
        self.oracle.is_independent(&extended)
    }

    fn insert(&self, set: &mut Vec<usize>, item: usize) {
        set.push(item);
    }
}
