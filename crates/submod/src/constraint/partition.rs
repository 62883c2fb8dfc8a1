//! Partition matroids: at most `c_b` items from each block `b`.

use super::traits::Constraint;
use crate::error::{Error, Result};

/// At most `capacities[b]` items from block `b`, where the blocks partition the ground set
/// (the paper's illustrative example: `|S ∩ {s1}| ≤ 1`, `|S ∩ {s2, s3}| ≤ 1`). Feasibility is `O(1)`.
///
/// # Example
/// ```
/// use dol_submod::{Constraint, PartitionMatroid};
///
/// let m = PartitionMatroid::new(&[vec![0], vec![1, 2]], &[1, 1])?;
/// let mut state = m.empty_state();
/// m.insert(&mut state, 1);
/// assert!(m.can_insert(&state, 0));
/// assert!(!m.can_insert(&state, 2));
/// assert_eq!(m.max_size(), 2);
/// # Ok::<(), dol_submod::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PartitionMatroid {
    block_of: Vec<u32>,
    capacities: Vec<u32>,
    rank: usize,
}

impl PartitionMatroid {
    /// Builds the matroid from its blocks (lists of items; together they must hold every item of
    /// `0..n` exactly once, where `n` is the number of items listed) and one capacity per block.
    ///
    /// # Errors
    /// [`Error::Empty`] for no blocks or no items; [`Error::Length`] if `capacities` and `blocks`
    /// differ in length; [`Error::Blocks`] for an item in two blocks or an item of `0..n` in none;
    /// [`Error::Constraint`] if no nonempty selection is feasible.
    pub fn new(blocks: &[Vec<usize>], capacities: &[usize]) -> Result<Self> {
        if blocks.is_empty() {
            return Err(Error::Empty { what: "blocks" });
        }
        crate::error::check_len("capacities", capacities.len(), blocks.len())?;
        let n_items: usize = blocks.iter().map(Vec::len).sum();
        if n_items == 0 {
            return Err(Error::Empty { what: "items" });
        }
        let mut block_of = vec![u32::MAX; n_items];
        for (b, block) in blocks.iter().enumerate() {
            for &item in block {
                if item >= n_items {
                    return Err(Error::Blocks {
                        item,
                        reason: "item index is at least the number of items listed, so some item \
                                 of the ground set is in no block",
                    });
                }
                if block_of[item] != u32::MAX {
                    return Err(Error::Blocks {
                        item,
                        reason: "item is in more than one block (or twice in one)",
                    });
                }
                block_of[item] = b as u32;
            }
        }
        let rank = blocks
            .iter()
            .zip(capacities)
            .map(|(block, &c)| block.len().min(c))
            .sum();
        if rank == 0 {
            return Err(Error::Constraint {
                reason: "every block has capacity 0, so only the empty set is feasible",
            });
        }
        let capacities = capacities
            .iter()
            .map(|&c| u32::try_from(c).unwrap_or(u32::MAX))
            .collect();
        Ok(Self {
            block_of,
            capacities,
            rank,
        })
    }

    /// The block holding `item`.
    ///
    /// # Panics
    /// If `item` is out of range.
    #[must_use]
    pub fn block_of(&self, item: usize) -> usize {
        self.block_of[item] as usize
    }
}

impl Constraint for PartitionMatroid {
    type State = Vec<u32>;

    fn n_items(&self) -> usize {
        self.block_of.len()
    }

    fn max_size(&self) -> usize {
        self.rank
    }

    fn empty_state(&self) -> Vec<u32> {
        vec![0; self.capacities.len()]
    }

    #[inline]
    fn can_insert(&self, used: &Vec<u32>, item: usize) -> bool {
        let b = self.block_of[item] as usize;
        used[b] < self.capacities[b]
    }

    #[inline]
    fn insert(&self, used: &mut Vec<u32>, item: usize) {
        used[self.block_of[item] as usize] += 1;
    }
}
