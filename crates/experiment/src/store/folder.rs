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

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use crate::store::{Context as _, bail};
use crate::{ExperimentError, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use crate::store::output::write_json;

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The lock file's name.
pub const LOCK: &str = ".dol.lock";
/// The marker file of a staging folder: a folder named `.NAME.staging-*` is removed as a killed
/// run's leftover only if it holds this file.
pub const MARKER: &str = ".dol.staging";
/// The sub-folder of finished cells that a rerun or another shard reuses.
pub const CELLS: &str = "cells";

/// What wrote a folder, and every file it wrote.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The `dol` version.
    pub dol_version: String,
    /// The command (`reproduce`, `sweep`, `simulate`, …; `generate` for a data folder).
    pub command: String,
    /// The last command line that wrote to the folder.
    pub argv: Vec<String>,
    /// SHA-256 of the resolved config the results come from.
    pub config_sha256: String,
    /// Every file, by its path relative to the folder (`/`-separated plain names).
    pub files: BTreeMap<String, FileEntry>,
    /// Files outside the folder that the results depend on (a user's road network), by absolute
    /// path: a step refuses to run once one of them has changed.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub inputs: BTreeMap<String, InputEntry>,
}

/// One file of a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// SHA-256 of its bytes (hex).
    pub sha256: String,
    /// Its size.
    pub bytes: u64,
    /// The step that wrote it (data folders; the command otherwise).
    pub step: String,
}

/// One external input of a [`Manifest`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputEntry {
    /// SHA-256 of its bytes (hex).
    pub sha256: String,
    /// Its size.
    pub bytes: u64,
}

/// SHA-256 of `bytes`, in hex.
#[must_use]
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 and size of a regular file, read in pieces.
///
/// # Errors
/// A file that cannot be read, or that is not a regular file (a FIFO would block, a device
/// would never end).
pub fn sha256_file(path: &Path) -> Result<(String, u64)> {
    let meta = std::fs::metadata(path).with_context(|| format!("reading {}", path.display()))?;
    if !meta.is_file() {
        bail!("{} is not a regular file", path.display());
    }
    let mut file = File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut total = 0u64;
    loop {
        let n = file
            .read(&mut buf)
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        total += n as u64;
    }
    Ok((hex(&hasher.finalize()), total))
}

/// The config text of an experiment whose world reads the road files `road` (a user's
/// network): `text` followed by a comment with each file's SHA-256, so that the config hash of
/// the results, and of every finished cell, changes when a road file does. Without road files,
/// `text` unchanged.
///
/// # Errors
/// A road file that cannot be read.
pub fn with_road_hashes(text: String, road: &dol_sim::config::RoadConfig) -> Result<String> {
    let mut text = text;
    for (field, path) in [
        ("nodes_csv", &road.nodes_csv),
        ("edges_csv", &road.edges_csv),
    ] {
        if let Some(p) = path {
            let (sha, bytes) = sha256_file(p).with_context(|| format!("road.{field}"))?;
            text.push_str(&format!(
                "# road.{field}: {bytes} bytes with SHA-256 {sha}\n"
            ));
        }
    }
    Ok(text)
}

/// Whether `rel` is a path a manifest may list: `/`-separated plain names, none of them empty,
/// `.` or `..`, and not one of the folder's own bookkeeping files.
fn plain_relative(rel: &str) -> bool {
    !rel.is_empty()
        && !rel.contains('\0')
        && !rel.contains('\\')
        && rel
            .split('/')
            .all(|c| !c.is_empty() && c != "." && c != "..")
        && ![MANIFEST, LOCK, MARKER].contains(&rel)
}

fn is_sha256_hex(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| b.is_ascii_hexdigit())
}

/// The first 12 characters of a hash checked by [`is_sha256_hex`] (ASCII, so slicing is safe).
fn short(sha256: &str) -> &str {
    &sha256[..12.min(sha256.len())]
}

impl Manifest {
    /// A manifest with no files yet.
    #[must_use]
    pub fn new(command: &str, config_sha256: String) -> Self {
        Self {
            dol_version: env!("CARGO_PKG_VERSION").into(),
            command: command.into(),
            argv: std::env::args().collect(),
            config_sha256,
            files: BTreeMap::new(),
            inputs: BTreeMap::new(),
        }
    }

    /// The manifest of `dir`, if it has one, with every entry checked: files are plain names
    /// inside the folder, inputs absolute paths, hashes 64 hex digits.
    ///
    /// # Errors
    /// An unreadable or malformed manifest, or one with an entry that leaves the folder (naming
    /// the manifest and the entry).
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(MANIFEST);
        match std::fs::symlink_metadata(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).context(format!("reading {}", path.display())),
            Ok(m) if !m.is_file() => bail!(
                "{} is not a regular file (a symbolic link?); dol writes its manifests as plain files",
                path.display()
            ),
            Ok(_) => {}
        }
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let manifest: Self = serde_json::from_slice(&bytes)
            .with_context(|| format!("parsing {} (remove the folder and rerun)", path.display()))?;
        for (rel, entry) in &manifest.files {
            if !plain_relative(rel) {
                bail!(
                    "{} lists `{rel}`, which is not a plain file name inside the folder (absolute paths, `.`, `..` and the folder's own {MANIFEST}/{LOCK} are refused): dol did not write this manifest; remove the folder",
                    path.display()
                );
            }
            if !is_sha256_hex(&entry.sha256) {
                bail!(
                    "{} lists `{rel}` with SHA-256 `{}`, which is not 64 hex digits; remove the folder",
                    path.display(),
                    entry.sha256.escape_debug()
                );
            }
        }
        for (input, entry) in &manifest.inputs {
            if !Path::new(input).is_absolute() || !is_sha256_hex(&entry.sha256) {
                bail!(
                    "{} lists the input `{input}`, which is not an absolute path with a SHA-256 of 64 hex digits; remove the folder",
                    path.display()
                );
            }
        }
        if !is_sha256_hex(&manifest.config_sha256) {
            bail!(
                "{}: config_sha256 is not 64 hex digits; remove the folder",
                path.display()
            );
        }
        Ok(Some(manifest))
    }

    /// Writes the manifest into `dir` (atomically).
    ///
    /// # Errors
    /// An I/O error.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_json(&dir.join(MANIFEST), self)
    }

    /// Hashes `dir/rel` and records it as written by `step`.
    ///
    /// # Errors
    /// An unreadable file.
    pub fn record(&mut self, dir: &Path, rel: &str, step: &str) -> Result<()> {
        let (sha256, bytes) = sha256_file(&dir.join(rel))?;
        self.files.insert(
            rel.into(),
            FileEntry {
                sha256,
                bytes,
                step: step.into(),
            },
        );
        Ok(())
    }

    /// Hashes the external file `path` (made absolute) and records it as an input.
    ///
    /// # Errors
    /// An unreadable file.
    pub fn record_input(&mut self, path: &Path) -> Result<()> {
        let abs =
            std::path::absolute(path).with_context(|| format!("resolving {}", path.display()))?;
        let (sha256, bytes) = sha256_file(&abs)?;
        self.inputs.insert(
            abs.to_string_lossy().into_owned(),
            InputEntry { sha256, bytes },
        );
        Ok(())
    }

    /// Checks that every listed file is in `dir`, a regular file with its recorded size and
    /// hash, and that every external input is unchanged.
    ///
    /// # Errors
    /// The first file missing, changed or not a regular file, naming it, the step that wrote it
    /// and `fix` (how to regenerate).
    pub fn verify(&self, dir: &Path, fix: &str) -> Result<()> {
        self.verify_with(dir, &|_| true, &|_| fix.to_string())
    }

    /// [`Manifest::verify`] of the files `keep` selects (by their entry), with the advice
    /// `fix_for(step)` for a file written by `step` (for the inputs: `fix_for("generate")`).
    ///
    /// # Errors
    /// As [`Manifest::verify`].
    pub fn verify_with(
        &self,
        dir: &Path,
        keep: &dyn Fn(&FileEntry) -> bool,
        fix_for: &dyn Fn(&str) -> String,
    ) -> Result<()> {
        for (rel, entry) in self.files.iter().filter(|(_, e)| keep(e)) {
            let fix = fix_for(&entry.step);
            let path = dir.join(rel);
            let meta = match std::fs::symlink_metadata(&path) {
                Ok(m) => m,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => bail!(
                    "{} is missing: `dol {}` wrote it and {} lists it; {fix}",
                    path.display(),
                    entry.step,
                    dir.join(MANIFEST).display()
                ),
                Err(e) => return Err(e).context(format!("reading {}", path.display())),
            };
            if !meta.is_file() {
                bail!(
                    "{} is not a regular file (a symbolic link, a folder or a device), but `dol {}` wrote a file there; {fix}",
                    path.display(),
                    entry.step
                );
            }
            let (sha256, bytes) = sha256_file(&path)?;
            if sha256 != entry.sha256 || bytes != entry.bytes {
                bail!(
                    "{} was changed after `dol {}` wrote it ({bytes} bytes with SHA-256 {}…, {} lists {} bytes with {}…); {fix}",
                    path.display(),
                    entry.step,
                    short(&sha256),
                    dir.join(MANIFEST).display(),
                    entry.bytes,
                    short(&entry.sha256)
                );
            }
        }
        let fix = fix_for("generate");
        for (input, entry) in &self.inputs {
            let path = Path::new(input);
            let now = sha256_file(path).with_context(|| {
                format!(
                    "{} depends on {input}, which can no longer be read; {fix}",
                    dir.display()
                )
            })?;
            if now.0 != entry.sha256 {
                bail!(
                    "{input} changed after {} was made from it ({} bytes with SHA-256 {}…, {} recorded {} bytes with {}…); {fix}",
                    dir.display(),
                    now.1,
                    short(&now.0),
                    dir.join(MANIFEST).display(),
                    entry.bytes,
                    short(&entry.sha256)
                );
            }
        }
        Ok(())
    }
}

/// A held lock on a folder; released when dropped (or when the process dies). A folder the lock
/// created is removed again on drop unless [`FolderLock::keep`] was called, so that a run that
/// fails leaves no empty folder behind; a lock file it created in a folder that was then
/// refused is removed too.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    dir: PathBuf,
    created_dir: bool,
    created_file: bool,
    accepted: bool,
}

impl FolderLock {
    /// Keeps the folder (the run succeeded).
    pub fn keep(&mut self) {
        self.created_dir = false;
        self.accepted = true;
    }

    /// The folder was checked and accepted: the lock file may stay in it.
    pub fn accept(&mut self) {
        self.accepted = true;
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        if self.created_dir {
            // Only empty folders go: a failed run's finished cells stay for the next run.
            let _ = std::fs::remove_file(self.dir.join(LOCK));
            let _ = std::fs::remove_dir(&self.dir);
        } else if self.created_file && !self.accepted {
            let _ = std::fs::remove_file(self.dir.join(LOCK));
        }
    }
}

/// Creates `dir` if needed and locks it: shared (the shards of one experiment) or exclusive.
/// `flag` names the option that gave `dir` (`--out`, `--data`) in messages.
///
/// # Errors
/// `dir` is a file or cannot be created or written, or another `dol` process holds the lock.
pub fn lock(dir: &Path, shared: bool, flag: &str) -> Result<FolderLock> {
    if dir.exists() && !dir.is_dir() {
        bail!("{flag} {} is a file, not a folder", dir.display());
    }
    let created_dir = !dir.exists();
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating the folder {flag} {}", dir.display()))?;
    let path = dir.join(LOCK);
    // A run that swaps a folder into place leaves its lock file in the old folder: after taking
    // the lock, check that the path still names the file locked, else take the new one.
    for _ in 0..8 {
        let not_writable = || {
            format!(
                "{flag} {} is not writable (creating {})",
                dir.display(),
                path.display()
            )
        };
        let (file, created_file) = match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(f) => (f, true),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                if !std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_file()) {
                    bail!(
                        "{} is not a regular file; dol keeps its lock there: remove it",
                        path.display()
                    );
                }
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(&path)
                    .with_context(not_writable)?;
                (f, false)
            }
            Err(e) => return Err(e).context(not_writable()),
        };
        let got = if shared {
            file.try_lock_shared()
        } else {
            file.try_lock()
        };
        match got {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => bail!(
                "another dol process is writing {} (it holds {}); wait for it to finish or choose another {flag}{}",
                dir.display(),
                path.display(),
                if shared || flag != "--out" {
                    ""
                } else {
                    " (only the shards of one experiment, `--shard I/N`, may share a folder)"
                }
            ),
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).context(format!("locking {}", path.display()));
            }
        }
        if same_file(&file, &path) {
            return Ok(FolderLock {
                _file: file,
                dir: dir.to_path_buf(),
                created_dir,
                created_file,
                accepted: false,
            });
        }
    }
    bail!(
        "{} keeps being replaced while dol tries to lock it; is another dol process swapping {} into place?",
        path.display(),
        dir.display()
    )
}

/// Whether the open `file` is the one `path` names now.
fn same_file(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

/// `path` made absolute with `.`, `..` and symbolic links resolved, so that an `--out` that is a
/// symbolic link means the folder it points to, and `--out .` the current folder by name.
///
/// # Errors
/// A dangling symbolic link, or a path that cannot be resolved.
pub fn resolve(path: &Path, flag: &str) -> Result<PathBuf> {
    match std::fs::canonicalize(path) {
        Ok(p) => Ok(p),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if std::fs::symlink_metadata(path).is_ok() {
                bail!(
                    "{flag} {} is a symbolic link to nothing; point it at a folder or remove it",
                    path.display()
                );
            }
            let abs = std::path::absolute(path)
                .with_context(|| format!("resolving {flag} {}", path.display()))?;
            let (Some(parent), Some(name)) = (abs.parent(), abs.file_name()) else {
                bail!("{flag} {} names no folder", path.display());
            };
            Ok(match std::fs::canonicalize(parent) {
                Ok(p) => p.join(name),
                Err(_) => abs.clone(),
            })
        }
        Err(e) => Err(e).context(format!("resolving {flag} {}", path.display())),
    }
}

/// Whether `dir` may receive the results of `command` with config hash `config_sha256`. Reads
/// only: a refused folder is left as it was.
///
/// A folder qualifies if it is empty, holds only an interrupted run's lock and cells, or holds a
/// manifest of the same command (and, if `same_config`, the same config) that lists everything
/// in it but the lock and unfinished cells. Nothing in it may be a symbolic link.
///
/// # Errors
/// A folder of another command, of another config, not written by `dol`, or holding files its
/// manifest does not list.
pub fn check_destination(
    dir: &Path,
    command: &str,
    config_sha256: &str,
    same_config: bool,
) -> Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    if !dir.is_dir() {
        bail!("--out {} is a file, not a folder", dir.display());
    }
    let manifest = Manifest::read(dir)?;
    let unlisted: Vec<String> = files_under(dir, "--out")?
        .into_iter()
        .filter(|r| {
            !r.starts_with("cells/") && !manifest.as_ref().is_some_and(|m| m.files.contains_key(r))
        })
        .collect();
    match manifest {
        Some(m) if m.command != command => bail!(
            "{} holds the results of `dol {}` ({}); `dol {command}` will not replace them: choose another --out",
            dir.display(),
            m.command,
            dir.join(MANIFEST).display()
        ),
        Some(m) if same_config && m.config_sha256 != config_sha256 => bail!(
            "{} holds results of another config ({} records config SHA-256 {}…, this run's is {}…); choose another --out or remove it",
            dir.display(),
            dir.join(MANIFEST).display(),
            short(&m.config_sha256),
            short(config_sha256)
        ),
        Some(_) if !unlisted.is_empty() => bail!(
            "{} holds {}, which its {MANIFEST} does not list: dol replaces the folder whole and would delete what it did not write; move them out or choose another --out",
            dir.display(),
            listing(&unlisted)
        ),
        Some(_) => Ok(()),
        None if unlisted.is_empty() => Ok(()),
        None => bail!(
            "{} is not empty and has no {MANIFEST}, so it is not a folder of dol's results (it holds {}); choose another --out or remove it",
            dir.display(),
            listing(&unlisted)
        ),
    }
}

/// Up to four names, then how many more.
fn listing(names: &[String]) -> String {
    let mut s = names.iter().take(4).cloned().collect::<Vec<_>>().join(", ");
    if names.len() > 4 {
        s.push_str(&format!(" and {} more", names.len() - 4));
    }
    s
}

/// The names in `dir` (none if it does not exist).
fn entries(dir: &Path) -> Result<Vec<String>> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        let e = e.with_context(|| format!("listing {}", dir.display()))?;
        names.push(e.file_name().to_string_lossy().into_owned());
    }
    names.sort();
    Ok(names)
}

/// Every file under `dir`, relative and `/`-separated, in sorted order (the manifest, the lock
/// and the staging marker left out). Symbolic links are not followed but refused: dol replaces
/// its folders whole and would silently drop the link.
fn files_under(dir: &Path, flag: &str) -> Result<Vec<String>> {
    fn walk(root: &Path, rel: &str, flag: &str, out: &mut Vec<String>) -> Result<()> {
        let here = if rel.is_empty() {
            root.to_path_buf()
        } else {
            root.join(rel)
        };
        for e in std::fs::read_dir(&here).with_context(|| format!("listing {}", here.display()))? {
            let e = e.with_context(|| format!("listing {}", here.display()))?;
            let name = e.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            let kind = e
                .file_type()
                .with_context(|| format!("reading {}", here.join(e.file_name()).display()))?;
            if kind.is_symlink() {
                bail!(
                    "{} is a symbolic link inside {flag} {}: dol reads and writes only plain files and folders there, and replaces the folder whole; put what the link points to in its place",
                    root.join(&r).display(),
                    root.display()
                );
            } else if kind.is_dir() {
                walk(root, &r, flag, out)?;
            } else {
                out.push(r);
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, "", flag, &mut out)?;
    out.retain(|r| r != MANIFEST && r != LOCK && r != MARKER);
    out.sort();
    Ok(out)
}

/// A temporary file of [`crate::store::output::render_atomic`] that a killed run left (`.NAME.tmpXXXX…`).
fn is_leftover_temporary(rel: &str) -> bool {
    rel.rsplit('/')
        .next()
        .is_some_and(|n| n.starts_with('.') && n.contains(".tmp"))
}

/// The parent folder and the name of a resolved `path`.
fn parent_and_name(path: &Path, flag: &str) -> Result<(PathBuf, String)> {
    let name = path
        .file_name()
        .ok_or_else(|| {
            ExperimentError::Store(format!("{flag} {} names no folder", path.display()))
        })?
        .to_string_lossy()
        .into_owned();
    let parent = path
        .parent()
        .ok_or_else(|| {
            ExperimentError::Store(format!("{flag} {} has no parent folder", path.display()))
        })?
        .to_path_buf();
    Ok((parent, name))
}

/// A staging folder of this run, removed when dropped: its contents first and its marker last,
/// so that a kill during the removal leaves a folder the next run still recognises as dol's.
#[derive(Debug)]
struct StagingDir(PathBuf);

impl StagingDir {
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for StagingDir {
    fn drop(&mut self) {
        remove_marked(&self.0);
    }
}

/// Removes a marked folder of dol's: everything but the marker, then the marker, then the folder.
fn remove_marked(dir: &Path) {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name() == MARKER {
                continue;
            }
            let p = e.path();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                let _ = std::fs::remove_dir_all(&p);
            } else {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
    let _ = std::fs::remove_file(dir.join(MARKER));
    let _ = std::fs::remove_dir(dir);
}

/// A fresh staging folder beside `out` (`.NAME.staging-XXXX`, with the [`MARKER`]), after
/// removing the staging folders of killed runs of the same destination (only those with the
/// marker). The caller holds `out`'s lock.
fn staging_beside(out: &Path, flag: &str) -> Result<StagingDir> {
    let (parent, name) = parent_and_name(out, flag)?;
    let prefix = format!(".{name}.staging-");
    for stale in entries(&parent)?
        .into_iter()
        .filter(|n| n.starts_with(&prefix))
    {
        let path = parent.join(&stale);
        if !std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir()) {
            continue;
        }
        if std::fs::symlink_metadata(path.join(MARKER)).is_ok_and(|m| m.is_file()) {
            // Only a killed run of this folder leaves these, and we hold its lock.
            remove_marked(&path);
        } else {
            // A run killed before it marked its staging folder left it empty; anything else
            // is not ours (removing an empty folder loses nothing).
            let _ = std::fs::remove_dir(path);
        }
    }
    let staging = tempfile::Builder::new()
        .prefix(&prefix)
        .tempdir_in(&parent)
        .with_context(|| {
            format!(
                "{} is not writable (staging {flag} {})",
                parent.display(),
                out.display()
            )
        })?;
    let staging = StagingDir(staging.keep());
    mark(staging.path())?;
    Ok(staging)
}

/// Writes the staging marker into `dir`.
fn mark(dir: &Path) -> Result<()> {
    std::fs::write(
        dir.join(MARKER),
        "a staging folder of dol: the next dol run into the folder beside it removes it\n",
    )
    .with_context(|| format!("writing {}", dir.join(MARKER).display()))
}

/// Swaps the finished `staging` folder into place at `out`; `staging` then names the old folder.
/// The old folder is marked before the swap, so that wherever a kill falls, what is left beside
/// `out` is marked and the next run may remove it; the marker the new folder brings along is
/// removed after (a stray one is harmless: listings and manifests leave it out).
fn swap_in(staging: &Path, out: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(staging, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("setting the permissions of {}", staging.display()))?;
    }
    mark(out)?;
    exchange(staging, out).with_context(|| format!("moving the results into {}", out.display()))?;
    let _ = std::fs::remove_file(out.join(MARKER));
    Ok(())
}

/// A results folder written whole: its files go to a staging folder beside `out`, and
/// [`Staged::commit`] swaps the staging folder into place. Finished cells go straight to
/// `out/cells/` so that a rerun after a kill finds them; the commit carries them over.
#[derive(Debug)]
pub struct Staged {
    out: PathBuf,
    staging: StagingDir,
    command: String,
    config_sha256: String,
    lock: FolderLock,
}

impl Staged {
    /// Checks and locks `out` before any computation (see [`check_destination`]; a refused
    /// folder is not touched), removes the staging folders of killed runs, and makes a fresh
    /// one. An `out` that is a symbolic link stands for the folder it points to.
    ///
    /// # Errors
    /// As [`lock`] and [`check_destination`]; a parent folder that is not writable.
    pub fn begin(out: &Path, command: &str, config_text: &str, same_config: bool) -> Result<Self> {
        let config_sha256 = sha256_hex(config_text.as_bytes());
        let out = resolve(out, "--out")?;
        parent_and_name(&out, "--out")?;
        check_destination(&out, command, &config_sha256, same_config)?;
        let mut lock = lock(&out, false, "--out")?;
        check_destination(&out, command, &config_sha256, same_config)?;
        lock.accept();
        let staging = staging_beside(&out, "--out")?;
        Ok(Self {
            out,
            staging,
            command: command.into(),
            config_sha256,
            lock,
        })
    }

    /// Where this run writes its results.
    #[must_use]
    pub fn dir(&self) -> &Path {
        self.staging.path()
    }

    /// Where finished cells are kept across runs and shards (`out/cells`).
    #[must_use]
    pub fn cells(&self) -> PathBuf {
        self.out.join(CELLS)
    }

    /// Carries the finished cells over, writes the manifest, and swaps the staging folder into
    /// place; the old folder is removed.
    ///
    /// # Errors
    /// An I/O error; `out` is then the old folder, untouched.
    pub fn commit(mut self) -> Result<()> {
        let cells = self.cells();
        if cells.is_dir() {
            for rel in files_under(&cells, "--out")? {
                if is_leftover_temporary(&rel) {
                    continue;
                }
                let (from, to) = (cells.join(&rel), self.dir().join(CELLS).join(&rel));
                if let Some(p) = to.parent() {
                    std::fs::create_dir_all(p)
                        .with_context(|| format!("creating {}", p.display()))?;
                }
                if std::fs::hard_link(&from, &to).is_err() {
                    std::fs::copy(&from, &to)
                        .with_context(|| format!("copying {}", from.display()))?;
                }
            }
        }
        let mut manifest = Manifest::new(&self.command, self.config_sha256.clone());
        for rel in files_under(self.dir(), "--out")? {
            manifest.record(self.dir(), &rel, &self.command)?;
        }
        manifest.write(self.dir())?;
        swap_in(self.dir(), &self.out)?;
        self.lock.keep();
        // `staging` now names the old folder; dropping it removes it.
        Ok(())
    }
}

/// The SHA-256 its manifest lists for each finished cell under `out/cells` (by absolute path),
/// so that a cell edited after the run that wrote it is refused rather than reused.
///
/// # Errors
/// A malformed manifest.
pub fn listed_cells(out: &Path) -> Result<BTreeMap<PathBuf, String>> {
    let out = resolve(out, "--out")?;
    Ok(Manifest::read(&out)?
        .map(|m| {
            m.files
                .into_iter()
                .filter(|(rel, _)| rel.starts_with("cells/"))
                .map(|(rel, e)| (out.join(rel), e.sha256))
                .collect()
        })
        .unwrap_or_default())
}

/// Locks `out` for one shard of an experiment (shared with the other shards) after checking it
/// as [`check_destination`] does; a refused folder is not touched.
///
/// # Errors
/// As [`lock`] and [`check_destination`].
pub fn lock_shard(out: &Path, command: &str, config_text: &str) -> Result<FolderLock> {
    let sha = sha256_hex(config_text.as_bytes());
    let out = resolve(out, "--out")?;
    parent_and_name(&out, "--out")?;
    check_destination(&out, command, &sha, true)?;
    let mut lock = lock(&out, true, "--out")?;
    check_destination(&out, command, &sha, true)?;
    lock.accept();
    Ok(lock)
}

/// Swaps two folders: atomically on Linux, by two renames elsewhere.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(()),
            // A file system without RENAME_EXCHANGE: fall back to two renames.
            Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {}
            Err(e) => return Err(std::io::Error::from(e)),
        }
    }
    let aside = a.with_extension("old");
    std::fs::rename(b, &aside)?;
    std::fs::rename(a, b)?;
    std::fs::rename(&aside, a)?;
    Ok(())
}

/// The steps of a data folder, in order: a step's files are stale once an earlier step reruns.
pub const STEPS: [&str; 4] = ["generate", "fit", "train", "evaluate"];

fn rank(step: &str) -> usize {
    STEPS.iter().position(|x| *x == step).unwrap_or(STEPS.len())
}

/// Whether `name` is one of the files `dol` writes into a data folder (or a temporary file of
/// one): a folder holding only such files and no manifest is an interrupted older `generate`.
fn is_data_file_name(name: &str) -> bool {
    if name.contains('/') {
        return false;
    }
    let name = name
        .strip_prefix('.')
        .and_then(|n| n.split_once(".tmp").map(|(n, _)| n))
        .unwrap_or(name);
    let fixed = [
        "counts.npy",
        "config.toml",
        "tours.json",
        "vertices.csv",
        "layout.json",
        "evaluation.md",
        "evaluation.csv",
        "evaluation.json",
    ];
    let split_file = ["train_", "val_", "test_"].iter().any(|s| {
        name.strip_prefix(s)
            .is_some_and(|rest| rest.ends_with(".npy") && !rest.contains('/'))
    });
    let model = (name.starts_with("model_") && name.ends_with(".json"))
        || (name.starts_with("log_") && name.ends_with(".csv"));
    fixed.contains(&name) || split_file || model
}

/// A data folder of `dol generate/fit/train/evaluate`, locked for one step. The step reads the
/// verified folder ([`DataFolder::dir`]) and writes its files into a staging folder
/// ([`DataFolder::out`]); [`DataFolder::finish`] carries the files that stay valid over and
/// swaps the staging folder into place, so a killed step leaves the folder as it was.
#[derive(Debug)]
pub struct DataFolder {
    dir: PathBuf,
    staging: StagingDir,
    /// The folder's verified manifest (`None` for a fresh folder, or one being replaced whole).
    old: Option<Manifest>,
    manifest: Manifest,
    step: &'static str,
    lock: FolderLock,
}

impl DataFolder {
    /// Opens `dir` for `step` (after `generate`): locks it, checks every file against its
    /// manifest (and the external inputs it records), and refuses files it does not list.
    ///
    /// # Errors
    /// No manifest (not a data folder, or one that predates manifests), another command's
    /// folder, a file missing, changed or unlisted, or an input changed.
    pub fn open(dir: &Path, step: &'static str) -> Result<Self> {
        if !dir.is_dir() {
            bail!(
                "data folder {} does not exist{}: run `dol generate --data {}` first",
                dir.display(),
                if dir.exists() { " (it is a file)" } else { "" },
                dir.display()
            );
        }
        let shown = dir.to_path_buf();
        let dir = resolve(dir, "--data")?;
        // The files this step reads or keeps: those of earlier steps, and for `train` the other
        // methods' models. A later step's files are dropped and this step's rewritten, so a
        // missing or damaged one of those does not stand in the way.
        let me = rank(step);
        let keep = |e: &FileEntry| rank(&e.step) < me || (rank(&e.step) == me && step == "train");
        let fix_for = |writer: &str| {
            if writer == "generate" {
                format!(
                    "rerun `dol generate --data {} --overwrite` (and the steps after it)",
                    shown.display()
                )
            } else {
                format!(
                    "rerun `dol {writer} --data {}` (and the steps after it)",
                    shown.display()
                )
            }
        };
        let check = |full: bool| -> Result<Manifest> {
            let Some(manifest) = Manifest::read(&dir)? else {
                bail!(
                    "{} has no {MANIFEST}: run `dol generate --data {}` first",
                    shown.display(),
                    shown.display()
                );
            };
            if manifest.command != "generate" {
                bail!(
                    "{} holds the results of `dol {}`, not a data folder of `dol generate`",
                    shown.display(),
                    manifest.command
                );
            }
            let unlisted: Vec<String> = files_under(&dir, "--data")?
                .into_iter()
                .filter(|r| !manifest.files.contains_key(r))
                .collect();
            if !unlisted.is_empty() {
                bail!(
                    "{} holds {}, which its {MANIFEST} does not list (a file copied in, or left by a step that did not finish): dol reads only what it can verify; move them out of the folder",
                    shown.display(),
                    listing(&unlisted)
                );
            }
            if full {
                manifest.verify_with(&dir, &keep, &fix_for)?;
            }
            Ok(manifest)
        };
        check(false)?;
        let mut lock = lock(&dir, false, "--data")?;
        let manifest = check(true)?;
        lock.accept();
        let staging = staging_beside(&dir, "--data")?;
        let mut new = manifest.clone();
        new.files.clear();
        Ok(Self {
            dir,
            staging,
            old: Some(manifest),
            manifest: new,
            step,
            lock,
        })
    }

    /// Creates or replaces `dir` for `dol generate` with the config `config_text`; `inputs` are
    /// the external files the data depend on (a user's road network), whose hashes go into the
    /// manifest. A folder of another config is refused unless `overwrite`. The fitted weights,
    /// models and evaluations of the old folder are kept only if the new data are byte for byte
    /// the old ones (see [`DataFolder::finish`]).
    ///
    /// # Errors
    /// As [`lock`]; another command's folder; another config's without `overwrite`; a folder
    /// holding files dol did not write.
    pub fn create(
        dir: &Path,
        config_text: &str,
        overwrite: bool,
        inputs: &[PathBuf],
    ) -> Result<Self> {
        let config_sha256 = sha256_hex(config_text.as_bytes());
        let shown = dir.to_path_buf();
        let dir = resolve(dir, "--data")?;
        parent_and_name(&dir, "--data")?;
        let check = |full: bool| -> Result<Option<Manifest>> {
            if !dir.exists() {
                return Ok(None);
            }
            if !dir.is_dir() {
                bail!("--data {} is a file, not a folder", shown.display());
            }
            let files = files_under(&dir, "--data")?;
            let Some(m) = Manifest::read(&dir)? else {
                if files.is_empty() {
                    return Ok(None);
                }
                if !files.iter().all(|f| is_data_file_name(f)) {
                    let foreign: Vec<String> = files
                        .into_iter()
                        .filter(|f| !is_data_file_name(f))
                        .collect();
                    bail!(
                        "{} is not empty and has no {MANIFEST}, and it holds files dol does not write into a data folder ({}); choose another --data or remove it",
                        shown.display(),
                        listing(&foreign)
                    );
                }
                if !overwrite {
                    bail!(
                        "{} holds the files of a data folder ({}) but no {MANIFEST} (an interrupted `dol generate` of an older version?); pass --overwrite to replace them",
                        shown.display(),
                        listing(&files)
                    );
                }
                return Ok(None);
            };
            if m.command != "generate" {
                bail!(
                    "{} holds the results of `dol {}`, not a data folder; choose another --data",
                    shown.display(),
                    m.command
                );
            }
            let unlisted: Vec<String> = files
                .into_iter()
                .filter(|r| !m.files.contains_key(r))
                .collect();
            if !unlisted.is_empty() {
                bail!(
                    "{} holds {}, which its {MANIFEST} does not list: dol replaces the folder whole and would delete what it did not write; move them out or choose another --data",
                    shown.display(),
                    listing(&unlisted)
                );
            }
            if m.config_sha256 != config_sha256 && !overwrite {
                bail!(
                    "{} holds data of another config or setting (see its config.toml); pass --overwrite to replace it (its fitted weights, models and evaluations go too) or choose another --data",
                    shown.display()
                );
            }
            // Only a folder whose files are all intact can lend its later steps' files.
            Ok((full && m.verify(&dir, "").is_ok()).then_some(m))
        };
        check(false)?;
        let mut lock = lock(&dir, false, "--data")?;
        let old = check(true)?;
        lock.accept();
        let staging = staging_beside(&dir, "--data")?;
        let mut manifest = Manifest::new("generate", config_sha256);
        for input in inputs {
            manifest.record_input(input)?;
        }
        Ok(Self {
            dir,
            staging,
            old,
            manifest,
            step: "generate",
            lock,
        })
    }

    /// The staging folder: where the step writes.
    #[must_use]
    pub fn out(&self) -> &Path {
        self.staging.path()
    }

    /// Records `names`, written by this step into [`DataFolder::out`], carries over the old
    /// folder's files that stay valid (those of earlier steps, and this step's other files, e.g.
    /// the other methods' models), drops those of later steps (now stale; after `generate` they
    /// stay when the new data are byte for byte the old), writes the manifest and swaps the
    /// staging folder into place. Returns the names of the old files dropped.
    ///
    /// # Errors
    /// An I/O error; the folder is then as it was.
    pub fn finish(mut self, names: &[String]) -> Result<Vec<String>> {
        let me = rank(self.step);
        for name in names {
            self.manifest.record(self.staging.path(), name, self.step)?;
        }
        let mut dropped = Vec::new();
        if let Some(old) = self.old.take() {
            let of_step = |m: &Manifest, step: &str| -> BTreeMap<String, String> {
                m.files
                    .iter()
                    .filter(|(_, e)| e.step == step)
                    .map(|(k, e)| (k.clone(), e.sha256.clone()))
                    .collect()
            };
            let same_data = self.step == "generate"
                && of_step(&old, "generate") == of_step(&self.manifest, "generate")
                && old.inputs == self.manifest.inputs;
            for (rel, entry) in &old.files {
                if names.contains(rel) {
                    continue;
                }
                let r = rank(&entry.step);
                let keep = r < me || (r == me && me > 0) || (r > me && same_data);
                if !keep {
                    dropped.push(rel.clone());
                    continue;
                }
                let (from, to) = (self.dir.join(rel), self.staging.path().join(rel));
                if std::fs::hard_link(&from, &to).is_err() {
                    std::fs::copy(&from, &to)
                        .with_context(|| format!("copying {}", from.display()))?;
                }
                self.manifest.files.insert(rel.clone(), entry.clone());
            }
        }
        self.manifest.argv = std::env::args().collect();
        self.manifest.write(self.staging.path())?;
        swap_in(self.staging.path(), &self.dir)?;
        self.lock.keep();
        Ok(dropped)
    }
}

#[cfg(test)]
mod tests {
    #![expect(clippy::unwrap_used, reason = "a test fails loudly")]
    use super::*;

    #[test]
    fn manifest_entries_must_be_plain_names_inside_the_folder() {
        for ok in ["a.npy", "cells/paper/10x3/seed-0.json", ".hidden"] {
            assert!(plain_relative(ok), "{ok}");
        }
        for bad in [
            "",
            "/etc/hostname",
            "../victim.txt",
            "a/../../b",
            "./a",
            "a//b",
            "a/",
            "manifest.json",
            ".dol.lock",
            ".dol.staging",
            "a\\..\\b",
            "a\0b",
        ] {
            assert!(!plain_relative(bad), "{bad:?}");
        }
    }

    #[test]
    fn the_names_of_a_data_folder_are_recognised() {
        for ok in [
            "counts.npy",
            "train_z.npy",
            "test_eval_landing_vertex.npy",
            "model_dol.json",
            "log_spo-plus.csv",
            ".train_landing_time_s.npy.tmp9Qy8B4.npy",
        ] {
            assert!(is_data_file_name(ok), "{ok}");
        }
        for bad in [
            "notes.txt",
            "thesis.tex",
            "train_z.txt",
            "cells/x.json",
            ".secret",
        ] {
            assert!(!is_data_file_name(bad), "{bad}");
        }
    }

    use proptest::prelude::*;

    fn segment() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("a".to_string()),
            Just("..".to_string()),
            Just(".".to_string()),
            Just(String::new()),
            Just("/".to_string()),
            Just("\\".to_string()),
            Just("\0".to_string()),
            Just("manifest.json".to_string()),
            Just(".dol.lock".to_string()),
            Just("cells".to_string()),
            "[a-z.]{1,4}",
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// A manifest entry is accepted exactly when it stays inside the folder: every
        /// component of the accepted path is a plain name, and reading a manifest with any
        /// other entry is an error naming it.
        #[test]
        fn only_entries_inside_the_folder_are_read(parts in proptest::collection::vec(segment(), 1..5), sep in any::<bool>()) {
            let rel = parts.join(if sep { "/" } else { "" });
            let plain = plain_relative(&rel);
            if plain {
                prop_assert!(Path::new(&rel)
                    .components()
                    .all(|c| matches!(c, std::path::Component::Normal(_))));
            }
            let dir = tempfile::tempdir().unwrap();
            let mut m = Manifest::new("generate", "0".repeat(64));
            m.files.insert(rel.clone(), FileEntry { sha256: "0".repeat(64), bytes: 0, step: "generate".into() });
            std::fs::write(dir.path().join(MANIFEST), serde_json::to_vec(&m).unwrap()).unwrap();
            let read = Manifest::read(dir.path());
            prop_assert_eq!(read.is_ok(), plain, "{:?}", rel);
        }
    }
}
