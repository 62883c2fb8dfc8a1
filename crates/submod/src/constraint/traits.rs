//! The [`Constraint`] trait: a down-closed family of feasible selections, answered through an
//! incremental state.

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
