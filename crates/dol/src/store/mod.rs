//! What dol writes and reads: result and data folders under a manifest, finished cells, `.npy`
//! arrays checked before allocation, and files written atomically.

pub mod cells;
pub mod data;
pub mod folder;
pub mod npy;
pub mod output;
