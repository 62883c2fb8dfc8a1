//! # dol-sim: the mobile-charging world
//!
//! Road networks, partitions, candidate UGV tours, UAV task routes, wind, energy models, landing and
//! the counting of recharged UAVs (SPEC §4). Knows nothing of learning.
//!
//! Not built yet: this crate is a placeholder in the workspace so that the rooms and their
//! boundaries exist from the start (issue 3 builds it).
