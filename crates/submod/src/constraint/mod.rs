//! Constraints on selections: cardinality, partition matroids and general matroids.
//!
//! A [`Constraint`] says, through an incremental state, whether an item may be added to the current
//! selection. The maximisers keep track of which items are already selected, so a constraint only
//! answers for items not yet in the selection.

mod cardinality;
mod oracle;
mod partition;
mod traits;

pub use cardinality::Cardinality;
pub use oracle::{IndependenceOracle, OracleMatroid};
pub use partition::PartitionMatroid;
pub use traits::Constraint;
