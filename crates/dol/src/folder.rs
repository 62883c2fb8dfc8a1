//! Output folders that survive careless and unlucky use:
//!
//! - a **manifest** (`manifest.json`) in every folder: the command, its arguments, the version, a
//!   hash of the config, and the SHA-256 of every file written, so that a later step can tell a
//!   file it made from one that was edited, replaced or left over from another run;
//! - a **lock** (`.dol.lock`, an advisory `flock`): two runs cannot write one folder at once;
//!   shards of one experiment share it, everything else holds it alone;
//! - **staging**: a results folder ([`Staged`]) is written beside its destination and swapped into
//!   place whole at the end (`renameat2(RENAME_EXCHANGE)` on Linux), so the folder is always either
//!   the old one or the complete new one, whatever kills the run;
//! - **data folders** ([`DataFolder`]) of `dol generate/fit/train/evaluate`, which grow step by
//!   step: every step checks every file against the manifest before reading any.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, anyhow, bail};
use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use crate::output::write_json;

/// The manifest's file name.
pub const MANIFEST: &str = "manifest.json";
/// The lock file's name.
pub const LOCK: &str = ".dol.lock";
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
    /// Every file, by its path relative to the folder.
    pub files: BTreeMap<String, FileEntry>,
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

/// SHA-256 of `bytes`, in hex.
#[must_use]
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 and size of a file, read in pieces.
fn sha256_file(path: &Path) -> Result<(String, u64)> {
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
        }
    }

    /// The manifest of `dir`, if it has one.
    ///
    /// # Errors
    /// An unreadable or malformed manifest (naming it).
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(MANIFEST);
        match std::fs::read(&path) {
            Ok(bytes) => serde_json::from_slice(&bytes).map(Some).with_context(|| {
                format!("parsing {} (remove the folder and rerun)", path.display())
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(anyhow!(e).context(format!("reading {}", path.display()))),
        }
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

    /// Checks that every listed file is in `dir` with its recorded hash.
    ///
    /// # Errors
    /// The first file missing or changed, naming it, the step that wrote it and `fix` (how to
    /// regenerate).
    pub fn verify(&self, dir: &Path, fix: &str) -> Result<()> {
        for (rel, entry) in &self.files {
            let path = dir.join(rel);
            if !path.is_file() {
                bail!(
                    "{} is missing: `dol {}` wrote it and {} lists it; {fix}",
                    path.display(),
                    entry.step,
                    dir.join(MANIFEST).display()
                );
            }
            let (sha256, bytes) = sha256_file(&path)?;
            if sha256 != entry.sha256 {
                bail!(
                    "{} was changed after `dol {}` wrote it ({bytes} bytes with SHA-256 {}…, {} lists {} bytes with {}…); {fix}",
                    path.display(),
                    entry.step,
                    &sha256[..12],
                    dir.join(MANIFEST).display(),
                    entry.bytes,
                    &entry.sha256[..12.min(entry.sha256.len())]
                );
            }
        }
        Ok(())
    }
}

/// A held lock on a folder; released when dropped (or when the process dies). A folder the lock
/// created is removed again on drop unless [`FolderLock::keep`] was called, so that a run that
/// fails leaves no empty folder behind.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    dir: PathBuf,
    created: bool,
}

impl FolderLock {
    /// Keeps the folder (the run succeeded).
    pub fn keep(&mut self) {
        self.created = false;
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        if self.created {
            // Only empty folders go: a failed run's finished cells stay for the next run.
            let _ = std::fs::remove_file(self.dir.join(LOCK));
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

/// Creates `dir` if needed and locks it: shared (the shards of one experiment) or exclusive.
///
/// # Errors
/// `dir` is a file or cannot be created or written, or another `dol` process holds the lock.
pub fn lock(dir: &Path, shared: bool) -> Result<FolderLock> {
    if dir.exists() && !dir.is_dir() {
        bail!("--out {} is a file, not a folder", dir.display());
    }
    let created = !dir.exists();
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output folder {}", dir.display()))?;
    let path = dir.join(LOCK);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| {
            format!(
                "{} is not writable (creating {})",
                dir.display(),
                path.display()
            )
        })?;
    let got = if shared {
        file.try_lock_shared()
    } else {
        file.try_lock()
    };
    match got {
        Ok(()) => Ok(FolderLock {
            _file: file,
            dir: dir.to_path_buf(),
            created,
        }),
        Err(std::fs::TryLockError::WouldBlock) => bail!(
            "another dol process is writing {} (it holds {}); wait for it to finish or choose another --out{}",
            dir.display(),
            path.display(),
            if shared {
                ""
            } else {
                " (only the shards of one experiment, `--shard I/N`, may share a folder)"
            }
        ),
        Err(std::fs::TryLockError::Error(e)) => {
            Err(anyhow!(e).context(format!("locking {}", path.display())))
        }
    }
}

/// Whether `dir` may receive the results of `command` with config hash `config_sha256`.
///
/// A folder qualifies if it is empty, holds only an interrupted run's lock and cells, or holds a
/// manifest of the same command (and, if `same_config`, the same config).
///
/// # Errors
/// A folder of another command, of another config, or not written by `dol` at all.
pub fn check_destination(
    dir: &Path,
    command: &str,
    config_sha256: &str,
    same_config: bool,
) -> Result<()> {
    match Manifest::read(dir)? {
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
            &m.config_sha256[..12.min(m.config_sha256.len())],
            &config_sha256[..12]
        ),
        Some(_) => Ok(()),
        None => {
            let foreign: Vec<String> = entries(dir)?
                .into_iter()
                .filter(|n| n != LOCK && n != CELLS)
                .collect();
            if foreign.is_empty() {
                Ok(())
            } else {
                bail!(
                    "{} is not empty and has no {MANIFEST}, so dol did not write it (it holds {}); choose another --out or remove it",
                    dir.display(),
                    foreign.join(", ")
                )
            }
        }
    }
}

/// The names in `dir` (none if it does not exist).
fn entries(dir: &Path) -> Result<Vec<String>> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
        names.push(e?.file_name().to_string_lossy().into_owned());
    }
    names.sort();
    Ok(names)
}

/// Every file under `dir`, relative, in sorted order (the manifest and the lock left out).
fn files_under(dir: &Path) -> Result<Vec<String>> {
    fn walk(root: &Path, rel: &Path, out: &mut Vec<String>) -> Result<()> {
        let here = root.join(rel);
        for e in std::fs::read_dir(&here).with_context(|| format!("listing {}", here.display()))? {
            let e = e?;
            let r = rel.join(e.file_name());
            if e.file_type()?.is_dir() {
                walk(root, &r, out)?;
            } else {
                out.push(r.to_string_lossy().into_owned());
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, Path::new(""), &mut out)?;
    out.retain(|r| r != MANIFEST && r != LOCK);
    out.sort();
    Ok(out)
}

/// A results folder written whole: its files go to a staging folder beside `out`, and
/// [`Staged::commit`] swaps the staging folder into place. Finished cells go straight to
/// `out/cells/` so that a rerun after a kill finds them; the commit carries them over.
#[derive(Debug)]
pub struct Staged {
    out: PathBuf,
    staging: tempfile::TempDir,
    command: String,
    config_sha256: String,
    lock: FolderLock,
}

impl Staged {
    /// Checks and locks `out` before any computation (see [`check_destination`]), removes the
    /// staging folders of killed runs, and makes a fresh one.
    ///
    /// # Errors
    /// As [`lock`] and [`check_destination`]; a parent folder that is not writable.
    pub fn begin(out: &Path, command: &str, config_text: &str, same_config: bool) -> Result<Self> {
        let config_sha256 = sha256_hex(config_text.as_bytes());
        let lock = lock(out, false)?;
        check_destination(out, command, &config_sha256, same_config)?;
        let (parent, name) = parent_and_name(out)?;
        let prefix = format!(".{name}.staging-");
        for stale in entries(&parent)?
            .into_iter()
            .filter(|n| n.starts_with(&prefix))
        {
            // Only a killed run of this folder leaves these, and we hold its lock.
            let _ = std::fs::remove_dir_all(parent.join(stale));
        }
        let staging = tempfile::Builder::new()
            .prefix(&prefix)
            .tempdir_in(&parent)
            .with_context(|| {
                format!(
                    "{} is not writable (staging {})",
                    parent.display(),
                    out.display()
                )
            })?;
        Ok(Self {
            out: out.to_path_buf(),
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
            for rel in files_under(&cells)? {
                let (from, to) = (cells.join(&rel), self.dir().join(CELLS).join(&rel));
                if let Some(p) = to.parent() {
                    std::fs::create_dir_all(p)?;
                }
                if std::fs::hard_link(&from, &to).is_err() {
                    std::fs::copy(&from, &to)
                        .with_context(|| format!("copying {}", from.display()))?;
                }
            }
        }
        let mut manifest = Manifest::new(&self.command, self.config_sha256.clone());
        for rel in files_under(self.dir())? {
            manifest.record(self.dir(), &rel, &self.command)?;
        }
        manifest.write(self.dir())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(self.dir(), std::fs::Permissions::from_mode(0o755))?;
        }
        exchange(self.dir(), &self.out)
            .with_context(|| format!("moving the results into {}", self.out.display()))?;
        self.lock.keep();
        // `staging` now names the old folder; dropping it removes it.
        Ok(())
    }
}

/// The parent folder and the name of `path`.
fn parent_and_name(path: &Path) -> Result<(PathBuf, String)> {
    let abs = std::path::absolute(path).with_context(|| format!("resolving {}", path.display()))?;
    let name = abs
        .file_name()
        .ok_or_else(|| anyhow!("--out {} names no folder", path.display()))?
        .to_string_lossy()
        .into_owned();
    let parent = abs
        .parent()
        .ok_or_else(|| anyhow!("--out {} has no parent folder", path.display()))?
        .to_path_buf();
    Ok((parent, name))
}

/// Swaps two folders: atomically on Linux, by two renames elsewhere.
fn exchange(a: &Path, b: &Path) -> Result<()> {
    #[cfg(target_os = "linux")]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(()),
            // A file system without RENAME_EXCHANGE: fall back to two renames.
            Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {}
            Err(e) => return Err(std::io::Error::from(e).into()),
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

/// A data folder of `dol generate/fit/train/evaluate`, locked for one step.
#[derive(Debug)]
pub struct DataFolder {
    dir: PathBuf,
    manifest: Manifest,
    step: &'static str,
    lock: FolderLock,
}

impl DataFolder {
    /// Opens `dir` for `step` (after `generate`): locks it and checks every file against its
    /// manifest.
    ///
    /// # Errors
    /// No manifest (not a data folder, or one that predates manifests), another command's
    /// folder, or a file missing or changed.
    pub fn open(dir: &Path, step: &'static str) -> Result<Self> {
        if !dir.is_dir() {
            bail!(
                "data folder {} does not exist: run `dol generate --data {}` first",
                dir.display(),
                dir.display()
            );
        }
        let lock = lock(dir, false)?;
        let Some(manifest) = Manifest::read(dir)? else {
            bail!(
                "{} has no {MANIFEST}: run `dol generate --data {}` first",
                dir.display(),
                dir.display()
            );
        };
        if manifest.command != "generate" {
            bail!(
                "{} holds the results of `dol {}`, not a data folder of `dol generate`",
                dir.display(),
                manifest.command
            );
        }
        manifest.verify(
            dir,
            &format!(
                "rerun `dol generate --data {} --overwrite` (and the steps after it)",
                dir.display()
            ),
        )?;
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            step,
            lock,
        })
    }

    /// Creates or resets `dir` for `dol generate` with the config `config_text`. A folder of
    /// another config is refused unless `overwrite`; then every file its manifest lists is
    /// removed, so nothing stale (fitted weights, models, evaluations) survives.
    ///
    /// # Errors
    /// As [`lock`]; another command's folder; another config's without `overwrite`; a non-empty
    /// folder without a manifest.
    pub fn create(dir: &Path, config_text: &str, overwrite: bool) -> Result<Self> {
        let config_sha256 = sha256_hex(config_text.as_bytes());
        let lock = lock(dir, false)?;
        match Manifest::read(dir)? {
            Some(m) if m.command != "generate" => bail!(
                "{} holds the results of `dol {}`, not a data folder; choose another --data",
                dir.display(),
                m.command
            ),
            Some(m) => {
                if m.config_sha256 != config_sha256 && !overwrite {
                    bail!(
                        "{} holds data of another config or setting (see its config.toml); pass --overwrite to replace it (its fitted weights, models and evaluations go too) or choose another --data",
                        dir.display()
                    );
                }
                for rel in m.files.keys() {
                    let path = dir.join(rel);
                    if path.exists() {
                        std::fs::remove_file(&path)
                            .with_context(|| format!("removing stale {}", path.display()))?;
                    }
                }
                std::fs::remove_file(dir.join(MANIFEST))
                    .with_context(|| format!("removing {}", dir.join(MANIFEST).display()))?;
            }
            None => check_destination(dir, "generate", &config_sha256, false)?,
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest: Manifest::new("generate", config_sha256),
            step: "generate",
            lock,
        })
    }

    /// Removes the files of the steps after this one (now stale) and records `names`, written
    /// by this step, then saves the manifest. Files go first and the manifest last: a step
    /// killed half-way leaves files the manifest does not vouch for, which the next step refuses.
    ///
    /// # Errors
    /// An I/O error.
    pub fn finish(mut self, names: &[String]) -> Result<()> {
        let rank = |s: &str| STEPS.iter().position(|x| *x == s).unwrap_or(STEPS.len());
        let me = rank(self.step);
        let stale: Vec<String> = self
            .manifest
            .files
            .iter()
            .filter(|(_, e)| rank(&e.step) > me)
            .map(|(k, _)| k.clone())
            .collect();
        for rel in stale {
            let path = self.dir.join(&rel);
            if path.exists() {
                std::fs::remove_file(&path)
                    .with_context(|| format!("removing stale {}", path.display()))?;
            }
            self.manifest.files.remove(&rel);
        }
        for name in names {
            self.manifest.record(&self.dir, name, self.step)?;
        }
        self.manifest.argv = std::env::args().collect();
        self.manifest.write(&self.dir)?;
        self.lock.keep();
        Ok(())
    }
}
