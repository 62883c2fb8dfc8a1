//! Output folders that survive careless, unlucky and hostile use:
//!
//! - a **manifest** (`manifest.json`) in every folder: the command, its arguments, the version, a
//!   hash of the config, the SHA-256 of every file written and of the external files the results
//!   depend on (a user's road network), so that a later step can tell a file it made from one
//!   that was edited, replaced or left over from another run. Its entries must be plain names
//!   inside the folder: a manifest cannot point `dol` at any other file;
//! - a **lock** (`.dol.lock`, an advisory `flock`): two runs cannot write one folder at once;
//!   shards of one experiment share it, everything else holds it alone. A folder that is refused
//!   is refused before the lock is taken, so it is left as it was;
//! - **staging**: a results folder ([`Staged`]) and every step of a data folder ([`DataFolder`])
//!   is written into a staging folder beside its destination and swapped into place whole at the
//!   end (`renameat2(RENAME_EXCHANGE)` on Linux), so the folder is always either the old one or the
//!   complete new one, whatever kills the run. A staging folder holds a marker file
//!   ([`MARKER`]); only folders with that marker are ever removed as stale, and a destination is
//!   replaced only when everything in it is listed in its manifest (`dol` deletes only what it
//!   can show it wrote).

mod data_folder;
mod lock;
mod manifest;
mod names;
mod staging;
mod tree;

pub use data_folder::{DataFolder, STEPS, verify_data_folder};
pub use lock::{FolderLock, lock};
pub use manifest::{
    Check, FileEntry, InputEntry, Manifest, open_regular, sha256_file, sha256_file_within,
    sha256_hex, with_road_hashes,
};
pub use names::{CELLS, LOCK, MANIFEST, MARKER};
pub use staging::{Staged, Swapped, check_destination, listed_cells, lock_shard};
pub use tree::resolve;
