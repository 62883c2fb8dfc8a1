//! The advisory lock on a folder (`.dol.lock`).

use std::fs::File;
use std::path::{Path, PathBuf};

use super::names::LOCK;
use crate::Result;
use crate::store::{ErrorContext as _, bail};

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
