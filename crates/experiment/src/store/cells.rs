//! Resumable, shardable experiments. `dol reproduce` and `dol sweep` are grids of independent
//! cells (scenario × setting × seed, or size × seed): each finished cell is stored as its own JSON
//! file under `OUT/cells/`, with the hash of the config it came from. A rerun after a kill reads
//! the finished cells back instead of computing them again; `--shard I/N` computes only every N-th
//! cell (the I-th of each N), so that N processes or machines share one experiment; a final run
//! without `--shard` finds every cell finished and assembles the tables. A cell depends on nothing
//! but its config and seed, so the tables are the same whichever way the cells were computed.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::store::{ErrorContext as _, bail};
use crate::{ExperimentError, Result};
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::store::folder::{self, sha256_hex};
use crate::store::output::write_json;

/// `--shard I/N`: this process computes the cells whose index `k` (0-based, in the run's order)
/// has `k mod N = I − 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based: 1 ≤ `index` ≤ `count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// Whether cell `k` is this shard's.
    #[must_use]
    pub fn owns(self, k: usize) -> bool {
        k % self.count == self.index - 1
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: expected I/N with 1 ≤ I ≤ N (e.g. 2/8)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A stored cell: the result and what it was computed from.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Stored<T> {
    dol_version: String,
    config_sha256: String,
    key: String,
    cell: T,
}

/// The finished cells of one config, in a folder.
#[derive(Debug, Clone)]
pub struct CellStore {
    dir: PathBuf,
    label: String,
    config_sha256: String,
    /// The SHA-256 the results folder's manifest lists for each finished cell (by resolved
    /// path): a listed cell must still have it.
    listed: Arc<BTreeMap<PathBuf, String>>,
}

impl CellStore {
    /// The cells under `dir` of the config whose text is `config_text`; `label` prefixes their
    /// keys in the [`CellLog`] (a scenario's name, or empty).
    #[must_use]
    pub fn new(dir: PathBuf, label: &str, config_text: &str) -> Self {
        Self {
            dir,
            label: label.into(),
            config_sha256: sha256_hex(config_text.as_bytes()),
            listed: Arc::default(),
        }
    }

    /// The same store, checking each finished cell that the manifest of the results folder
    /// `out` lists against the SHA-256 it lists (a cell edited after the run that wrote it is
    /// an error, not a silent change of the tables).
    ///
    /// # Errors
    /// A malformed manifest.
    pub fn verified_by(mut self, out: &Path) -> Result<Self> {
        self.listed = Arc::new(folder::listed_cells(out)?);
        Ok(self)
    }

    fn logged(&self, key: &str) -> String {
        if self.label.is_empty() {
            key.into()
        } else {
            format!("{}/{key}", self.label)
        }
    }

    fn path(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.json"))
    }

    /// The finished cell `key`, if stored.
    ///
    /// # Errors
    /// A cell file that does not parse, or that another config made (naming the file).
    pub fn load<T: DeserializeOwned>(&self, key: &str) -> Result<Option<T>> {
        let path = self.path(key);
        let bytes = match std::fs::read(&path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
        };
        if !self.listed.is_empty() {
            let resolved = folder::resolve(&path, "--out")?;
            if let Some(sha) = self.listed.get(&resolved) {
                let now = sha256_hex(&bytes);
                if &now != sha {
                    bail!(
                        "the finished cell {} was changed after the run that wrote it (SHA-256 {}…, the folder's {} lists {}…); remove it to compute it again",
                        path.display(),
                        &now[..12],
                        folder::MANIFEST,
                        &sha[..12]
                    );
                }
            }
        }
        let stored: Stored<T> = serde_json::from_slice(&bytes).with_context(|| {
            format!(
                "parsing the finished cell {} (remove it to compute it again)",
                path.display()
            )
        })?;
        if stored.config_sha256 != self.config_sha256 || stored.key != key {
            bail!(
                "the finished cell {} was computed from another config; remove {} or choose another --out",
                path.display(),
                self.dir.display()
            );
        }
        Ok(Some(stored.cell))
    }

    /// Checks every finished cell already in the store's folder before a run adds to it: each
    /// must come from this store's config, so that shards of two configs cannot fill one
    /// folder (a cell of another config would otherwise only be found once a run reads it).
    ///
    /// # Errors
    /// A cell that does not parse or comes from another config, naming it.
    pub fn check_all(&self) -> Result<()> {
        #[derive(Deserialize)]
        struct Head {
            config_sha256: String,
        }
        let mut stack = vec![self.dir.clone()];
        while let Some(dir) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in entries {
                let path = e
                    .with_context(|| format!("listing {}", dir.display()))?
                    .path();
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
                if path.is_dir() {
                    stack.push(path);
                } else if name.is_some_and(|n| n.ends_with(".json") && !n.starts_with('.')) {
                    let bytes = std::fs::read(&path)
                        .with_context(|| format!("reading {}", path.display()))?;
                    let head: Head = serde_json::from_slice(&bytes).with_context(|| {
                        format!(
                            "parsing the finished cell {} (remove it to compute it again)",
                            path.display()
                        )
                    })?;
                    if head.config_sha256 != self.config_sha256 {
                        bail!(
                            "the finished cell {} was computed from another config than this run's; shards of one experiment must share its config: remove {} or choose another --out",
                            path.display(),
                            self.dir.display()
                        );
                    }
                }
            }
        }
        Ok(())
    }

    /// Stores cell `key` (atomically: a killed run leaves the cell whole or absent).
    ///
    /// # Errors
    /// An I/O error.
    pub fn store<T: Serialize>(&self, key: &str, cell: &T) -> Result<()> {
        let path = self.path(key);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        write_json(
            &path,
            &Stored {
                dol_version: env!("CARGO_PKG_VERSION").into(),
                config_sha256: self.config_sha256.clone(),
                key: key.into(),
                cell,
            },
        )
    }
}

/// Which cells a run read back and which it computed (`run.json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct CellLog {
    /// Cells read back from earlier runs or other shards.
    pub reused: Vec<String>,
    /// Cells computed by this run.
    pub computed: Vec<String>,
    /// Cells left to other shards.
    pub skipped: Vec<String>,
}

/// Walks cells in a fixed order, numbering them for the shards.
#[derive(Debug)]
pub struct CellRunner {
    shard: Option<Shard>,
    next: usize,
    /// What happened to each cell.
    pub log: CellLog,
}

impl CellRunner {
    /// A runner for all cells (`None`) or one shard's.
    #[must_use]
    pub fn new(shard: Option<Shard>) -> Self {
        Self {
            shard,
            next: 0,
            log: CellLog::default(),
        }
    }

    /// The next cell, `key` in `store`: read back if finished; else computed by `compute` and
    /// stored if it is this run's; else `None` (another shard's).
    ///
    /// # Errors
    /// As [`CellStore::load`] and [`CellStore::store`], and `compute`'s.
    pub fn cell<T: Serialize + DeserializeOwned, E: From<ExperimentError>>(
        &mut self,
        store: &CellStore,
        key: &str,
        compute: impl FnOnce() -> Result<T, E>,
    ) -> Result<Option<T>, E> {
        let k = self.next;
        self.next += 1;
        if let Some(cell) = store.load(key)? {
            self.log.reused.push(store.logged(key));
            return Ok(Some(cell));
        }
        if self.shard.is_some_and(|s| !s.owns(k)) {
            self.log.skipped.push(store.logged(key));
            return Ok(None);
        }
        let cell = compute()?;
        store.store(key, &cell)?;
        self.log.computed.push(store.logged(key));
        Ok(Some(cell))
    }

    /// The cells `keys` of `store`, in order, as [`cell`](Self::cell) gives them one by one, but
    /// with those to compute run concurrently on the current rayon pool (each stored as it
    /// finishes, and `done` called): a cell's serial stretches then overlap another's work.
    /// The results, the log and the stored files are those of the one-by-one calls.
    ///
    /// # Errors
    /// As [`cell`](Self::cell).
    pub fn batch<T, E, F>(
        &mut self,
        store: &CellStore,
        keys: &[String],
        compute: F,
        done: impl Fn(&T) + Sync,
    ) -> Result<Vec<Option<T>>, E>
    where
        T: Serialize + DeserializeOwned + Send,
        E: From<ExperimentError> + Send,
        F: Fn(usize) -> Result<T, E> + Sync,
    {
        let mut out: Vec<Option<T>> = Vec::with_capacity(keys.len());
        let mut todo = Vec::new();
        for (i, key) in keys.iter().enumerate() {
            let k = self.next;
            self.next += 1;
            if let Some(cell) = store.load(key)? {
                self.log.reused.push(store.logged(key));
                done(&cell);
                out.push(Some(cell));
            } else {
                if self.shard.is_some_and(|s| !s.owns(k)) {
                    self.log.skipped.push(store.logged(key));
                } else {
                    todo.push(i);
                }
                out.push(None);
            }
        }
        let computed: Vec<T> = todo
            .par_iter()
            .map(|&i| {
                let cell = compute(i)?;
                store.store(&keys[i], &cell)?;
                done(&cell);
                Ok(cell)
            })
            .collect::<Result<_, E>>()?;
        for (&i, cell) in todo.iter().zip(computed) {
            self.log.computed.push(store.logged(&keys[i]));
            out[i] = Some(cell);
        }
        Ok(out)
    }

    /// A line for the terminal: how many cells were reused, computed and left to other shards.
    #[must_use]
    pub fn summary(&self, cells: &Path) -> String {
        let l = &self.log;
        let mut s = format!(
            "{} cell(s) computed, {} reused from {}",
            l.computed.len(),
            l.reused.len(),
            cells.display()
        );
        if let Some(shard) = self.shard {
            s.push_str(&format!(
                "; {} left to the other shards (this is shard {shard})",
                l.skipped.len()
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_cells_and_bad_shards_are_refused() {
        let shards: Vec<Shard> = ["1/3", "2/3", "3/3"]
            .iter()
            .map(|s| s.parse().unwrap_or(Shard { index: 1, count: 1 }))
            .collect();
        for k in 0..20 {
            assert_eq!(shards.iter().filter(|s| s.owns(k)).count(), 1, "cell {k}");
        }
        for bad in ["0/3", "4/3", "1/0", "2", "a/b", "1/3/4"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
