//! The names of a folder's own files.

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The lock file's name.
pub const LOCK: &str = ".dol.lock";
/// The marker file of a staging folder: a folder named `.NAME.staging-*` is removed as a killed
/// run's leftover only if it holds this file.
pub const MARKER: &str = ".dol.staging";
/// The sub-folder of finished cells that a rerun or another shard reuses.
pub const CELLS: &str = "cells";
