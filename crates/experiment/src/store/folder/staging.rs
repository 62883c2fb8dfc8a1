//! Results folders written into a staging folder and swapped into place whole, and the old
//! folder retired after the swap without losing what appeared in it during the run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::lock::{FolderLock, lock};
use super::manifest::{Manifest, sha256_hex, short};
use super::names::{CELLS, MANIFEST, MARKER};
use super::tree::{
    Snapshot, Stamp, entries, files_under, is_leftover_temporary, leaves, listing, parent_and_name,
    resolve,
};
use crate::Result;
use crate::store::{ErrorContext as _, bail};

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

/// A staging folder of this run, removed when dropped: its contents first and its marker last,
/// so that a kill during the removal leaves a folder the next run still recognises as dol's.
/// After a swap it names the old folder, which [`retire`] may keep instead.
#[derive(Debug)]
pub(super) struct StagingDir {
    path: PathBuf,
    remove: bool,
}

impl StagingDir {
    pub(super) fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for StagingDir {
    fn drop(&mut self) {
        if self.remove {
            remove_marked(&self.path);
        }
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
pub(super) fn staging_beside(out: &Path, flag: &str) -> Result<StagingDir> {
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
    let staging = StagingDir {
        path: staging.keep(),
        remove: true,
    };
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

/// What a swap did besides putting the new folder in place.
#[derive(Debug, Default)]
pub struct Swapped {
    /// The old folder's files left out of the new one (a data folder's files made stale by an
    /// earlier step's rerun), by their names in the folder.
    pub dropped: Vec<String>,
    /// Files of the old folder that the run cannot show it checked and took over unchanged (a
    /// file written into the folder, or one edited, while the run was working), where they are
    /// now: back in the folder under their own name where it was free, else in a folder
    /// `NAME.kept-*` beside it. None is deleted; none is listed in the new manifest.
    pub kept: Vec<PathBuf>,
}

/// Swaps the finished `staging` folder into place at `out`; `staging` then names the old
/// folder, and what in it is not what `before` saw (nor the file the new folder took over by a
/// hard link) is moved out of it before it is removed (see [`Swapped::kept`]). The old folder
/// is marked before the swap, so that wherever a kill falls, what is left beside `out` is
/// marked and the next run may remove it; the marker the new folder brings along is removed
/// after (a stray one is harmless: listings and manifests leave it out).
pub(super) fn swap_in(
    staging: &mut StagingDir,
    out: &Path,
    before: &Snapshot,
) -> Result<Vec<PathBuf>> {
    let path = staging.path().to_path_buf();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("setting the permissions of {}", path.display()))?;
    }
    mark(out)?;
    exchange(&path, out).with_context(|| format!("moving the results into {}", out.display()))?;
    let _ = std::fs::remove_file(out.join(MARKER));
    Ok(retire(staging, out, before))
}

/// Moves out of the swapped-out folder `old` every file that `before` did not see as it is now
/// and that the new folder `out` does not hold as the same file: to `out` under its own name
/// where that is free, else to a fresh `NAME.kept-*` folder beside `out`. If a file cannot be
/// moved, or `old` cannot be listed whole, `old` is kept as it is (renamed to `NAME.kept-*`
/// where it can be, unmarked), and not removed. Returns where the moved files (or the kept
/// folder) are.
fn retire(staging: &mut StagingDir, out: &Path, before: &Snapshot) -> Vec<PathBuf> {
    let old = staging.path().to_path_buf();
    let old = old.as_path();
    let (files, complete) = leaves(old);
    let foreign: Vec<String> = files
        .into_iter()
        .filter(|rel| {
            !before.unchanged(old, rel) && !Stamp::same_file(&old.join(rel), &out.join(rel))
        })
        .collect();
    if foreign.is_empty() && complete {
        return Vec::new();
    }
    let Ok((parent, name)) = parent_and_name(out, "--out") else {
        staging.remove = false;
        return vec![old.to_path_buf()];
    };
    let aside = || {
        tempfile::Builder::new()
            .prefix(&format!("{name}.kept-"))
            .tempdir_in(&parent)
            .map(tempfile::TempDir::keep)
    };
    let mut kept = Vec::new();
    let mut kept_dir: Option<PathBuf> = None;
    let mut moved_all = complete;
    for rel in &foreign {
        let from = old.join(rel);
        let home = out.join(rel);
        let to = if std::fs::symlink_metadata(&home).is_err() {
            home
        } else {
            match kept_dir.clone().map_or_else(aside, Ok) {
                Ok(d) => {
                    kept_dir = Some(d.clone());
                    d.join(rel)
                }
                Err(_) => {
                    moved_all = false;
                    break;
                }
            }
        };
        let moved = to
            .parent()
            .is_none_or(|p| std::fs::create_dir_all(p).is_ok())
            && std::fs::rename(&from, &to).is_ok();
        if !moved {
            moved_all = false;
            break;
        }
        kept.push(to);
    }
    if !moved_all {
        // Keep what is left of the old folder whole, unmarked, beside `out`.
        staging.remove = false;
        let whole = aside().map(|d| d.join(&name));
        let at = match whole {
            Ok(w) if std::fs::rename(old, &w).is_ok() => w,
            _ => old.to_path_buf(),
        };
        let _ = std::fs::remove_file(at.join(MARKER));
        kept.push(at);
    }
    kept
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
    before: Snapshot,
}

impl Staged {
    /// Checks and locks `out` before any computation (see [`check_destination`]; a refused
    /// folder is not touched), removes the staging folders of killed runs, and makes a fresh
    /// one. An `out` that is a symbolic link stands for the folder it points to.
    ///
    /// What the folder holds once locked is snapshotted: the commit deletes of the old folder
    /// only what is still as it was then (the command's own earlier results, which it
    /// replaces as asked), and keeps what appeared or changed during the run.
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
        let before = Snapshot::take(&out, "--out")?;
        lock.accept();
        let staging = staging_beside(&out, "--out")?;
        Ok(Self {
            out,
            staging,
            command: command.into(),
            config_sha256,
            lock,
            before,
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
    /// place; the old folder is removed, but for what appeared or changed in it during the run
    /// ([`Swapped::kept`]).
    ///
    /// # Errors
    /// An I/O error; `out` is then the old folder, untouched.
    pub fn commit(mut self) -> Result<Swapped> {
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
        let kept = swap_in(&mut self.staging, &self.out, &self.before)?;
        self.lock.keep();
        // `staging` now names the old folder; dropping it removes what `swap_in` left in it.
        Ok(Swapped {
            dropped: Vec::new(),
            kept,
        })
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

#[cfg(test)]
mod tests {
    #![expect(clippy::unwrap_used, reason = "a test fails loudly")]
    use super::*;

    /// A results folder of `reproduce` holding `table.md` and a finished cell.
    fn committed(root: &Path) -> PathBuf {
        let out = root.join("r");
        let staged = Staged::begin(&out, "reproduce", "cfg", true).unwrap();
        std::fs::write(staged.dir().join("table.md"), "old table").unwrap();
        std::fs::create_dir_all(staged.cells()).unwrap();
        std::fs::write(staged.cells().join("seed-0.json"), "{}").unwrap();
        assert!(staged.commit().unwrap().kept.is_empty());
        out
    }

    #[test]
    fn a_file_written_into_the_folder_during_a_run_survives_the_swap() {
        let root = tempfile::tempdir().unwrap();
        let out = committed(root.path());
        let staged = Staged::begin(&out, "reproduce", "cfg", true).unwrap();
        std::fs::write(staged.dir().join("table.md"), "new table").unwrap();
        // The user writes into the folder while the run works, and one of them under a name
        // the run also writes.
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        std::fs::create_dir_all(out.join("sub")).unwrap();
        std::fs::write(out.join("sub/deep.txt"), "mine too").unwrap();
        let swapped = staged.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(out.join("notes.txt")).unwrap(),
            "mine"
        );
        assert_eq!(
            std::fs::read_to_string(out.join("sub/deep.txt")).unwrap(),
            "mine too"
        );
        assert_eq!(
            std::fs::read_to_string(out.join("table.md")).unwrap(),
            "new table"
        );
        assert_eq!(
            std::fs::read_to_string(out.join("cells/seed-0.json")).unwrap(),
            "{}"
        );
        assert_eq!(swapped.kept.len(), 2, "{:?}", swapped.kept);
        // Nothing else is left beside the folder.
        let beside: Vec<String> = entries(root.path()).unwrap();
        assert_eq!(beside, ["r"]);
    }

    #[test]
    fn a_file_edited_during_a_run_is_kept_beside_the_new_one() {
        let root = tempfile::tempdir().unwrap();
        let out = committed(root.path());
        let staged = Staged::begin(&out, "reproduce", "cfg", true).unwrap();
        std::fs::write(staged.dir().join("table.md"), "new table").unwrap();
        std::fs::write(out.join("table.md"), "the user's edit").unwrap();
        let swapped = staged.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(out.join("table.md")).unwrap(),
            "new table"
        );
        assert_eq!(swapped.kept.len(), 1);
        let kept = &swapped.kept[0];
        assert!(
            kept.starts_with(root.path()) && !kept.starts_with(&out),
            "{kept:?}"
        );
        assert_eq!(std::fs::read_to_string(kept).unwrap(), "the user's edit");
    }
}
