//! Paths and listings of a folder's files, and what they were when a run took the folder over.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use super::names::{LOCK, MANIFEST, MARKER};
use crate::store::{ErrorContext as _, bail};
use crate::{ExperimentError, Result};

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

/// Up to four names, then how many more.
pub(super) fn listing(names: &[String]) -> String {
    let mut s = names.iter().take(4).cloned().collect::<Vec<_>>().join(", ");
    if names.len() > 4 {
        s.push_str(&format!(" and {} more", names.len() - 4));
    }
    s
}

/// The names in `dir` (none if it does not exist).
pub(super) fn entries(dir: &Path) -> Result<Vec<String>> {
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
pub(super) fn files_under(dir: &Path, flag: &str) -> Result<Vec<String>> {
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
pub(super) fn is_leftover_temporary(rel: &str) -> bool {
    rel.rsplit('/')
        .next()
        .is_some_and(|n| n.starts_with('.') && n.contains(".tmp"))
}

/// The parent folder and the name of a resolved `path`.
pub(super) fn parent_and_name(path: &Path, flag: &str) -> Result<(PathBuf, String)> {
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

/// What a file is on disk: its size, its modification time and (on Unix) its inode. A file
/// rewritten, edited or replaced by another has another stamp; one renamed or hard-linked
/// elsewhere keeps its own.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Stamp {
    len: u64,
    modified: Option<SystemTime>,
    inode: (u64, u64),
}

impl Stamp {
    /// The stamp of `path` (not following a symbolic link), if it can be read.
    pub(super) fn of(path: &Path) -> Option<Self> {
        let meta = std::fs::symlink_metadata(path).ok()?;
        #[cfg(unix)]
        let inode = {
            use std::os::unix::fs::MetadataExt as _;
            (meta.dev(), meta.ino())
        };
        #[cfg(not(unix))]
        let inode = (0, 0);
        Some(Self {
            len: meta.len(),
            modified: meta.modified().ok(),
            inode,
        })
    }

    /// Whether `b` holds what `a` holds: one file (the same inode, as a hard link carried
    /// over is), or two regular files of the same bytes (a copy, where a hard link failed).
    pub(super) fn same_file(a: &Path, b: &Path) -> bool {
        match (Self::of(a), Self::of(b)) {
            (Some(x), Some(y)) if cfg!(unix) && x.inode == y.inode => true,
            (Some(x), Some(y)) if x.len == y.len => {
                let regular = |p: &Path| std::fs::symlink_metadata(p).is_ok_and(|m| m.is_file());
                regular(a)
                    && regular(b)
                    && matches!((std::fs::read(a), std::fs::read(b)), (Ok(p), Ok(q)) if p == q)
            }
            _ => false,
        }
    }
}

/// Every file of a folder and its [`Stamp`], taken under the folder's lock once the folder has
/// been checked: after the swap, the old folder's files are deleted only where they are still
/// what was checked, so a file written or edited during the run survives it.
#[derive(Debug, Clone, Default)]
pub(super) struct Snapshot(BTreeMap<String, Stamp>);

impl Snapshot {
    /// The files under `dir` (none if it does not exist).
    ///
    /// # Errors
    /// As [`files_under`].
    pub(super) fn take(dir: &Path, flag: &str) -> Result<Self> {
        if !dir.is_dir() {
            return Ok(Self::default());
        }
        let mut files = BTreeMap::new();
        for rel in files_under(dir, flag)? {
            if let Some(stamp) = Stamp::of(&dir.join(&rel)) {
                files.insert(rel, stamp);
            }
        }
        Ok(Self(files))
    }

    /// Whether `dir/rel` is the file this snapshot saw there.
    pub(super) fn unchanged(&self, dir: &Path, rel: &str) -> bool {
        self.0
            .get(rel)
            .is_some_and(|s| Stamp::of(&dir.join(rel)).as_ref() == Some(s))
    }
}

/// Every entry under `dir` that is not a folder (files, symbolic links, FIFOs…), relative and
/// `/`-separated, but the folder's own manifest, lock and marker; and whether the whole folder
/// could be listed. Unlike [`files_under`] it refuses nothing: it lists what a removal would
/// delete.
pub(super) fn leaves(dir: &Path) -> (Vec<String>, bool) {
    fn walk(root: &Path, rel: &str, out: &mut Vec<String>) -> bool {
        let Ok(read) = std::fs::read_dir(root.join(rel)) else {
            return false;
        };
        let mut complete = true;
        for e in read {
            let Ok(e) = e else {
                complete = false;
                continue;
            };
            let name = e.file_name().to_string_lossy().into_owned();
            let r = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            match e.file_type() {
                Ok(t) if t.is_dir() => complete &= walk(root, &r, out),
                Ok(_) => out.push(r),
                Err(_) => complete = false,
            }
        }
        complete
    }
    let mut out = Vec::new();
    let complete = walk(dir, "", &mut out);
    out.retain(|r| r != MANIFEST && r != LOCK && r != MARKER);
    out.sort();
    (out, complete)
}
