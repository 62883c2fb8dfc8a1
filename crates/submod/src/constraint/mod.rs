//! Constraints on selections: cardinality, partition matroids and general matroids.
//!
//! A [`Constraint`] says, through an incremental state, whether an item may be added to the current
//! selection. The maximisers keep track of which items are already selected, so a constraint only
//! answers for items not yet in the selection.

mod cardinality;
mod oracle;
mod partition;

pub use cardinality::Cardinality;
pub use oracle::{IndependenceOracle, OracleMatroid};
pub use partition::PartitionMatroid;

/// A down-closed family of feasible selections over `0..n_items()` (for the guarantees: a matroid).
///
/// Contract: `can_insert`/`insert` are called only with `item < n_items()` not yet in the selection,
/// and `insert` only after `can_insert` returned `true`.
pub trait Constraint {
    /// The incremental state standing for a selection.
    type State: Clone;

    /// Size of the ground set.
    fn n_items(&self) -> usize;

    /// An upper bound on the size of any feasible selection (the rank, for a matroid).
    fn max_size(&self) -> usize;

    /// The state of the empty selection.
    fn empty_state(&self) -> Self::State;

    /// Whether `S ∪ {item}` is feasible.
    fn can_insert(&self, state: &Self::State, item: usize) -> bool;

    /// Moves the state from `S` to `S ∪ {item}`.
    fn insert(&self, state: &mut Self::State, item: usize);

    /// `Some(b)` when [`can_insert`](Self::can_insert) answers `b` for every item (as a
    /// cardinality bound does), so that a step's candidates are every item not yet selected, or
    /// none; `None` (the default) when the answer depends on the item.
    fn uniform_insert(&self, state: &Self::State) -> Option<bool> {
        let _ = state;
        None
    }
}
