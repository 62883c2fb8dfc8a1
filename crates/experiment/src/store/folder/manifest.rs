//! The manifest (`manifest.json`): what wrote a folder, and the SHA-256 of every file it wrote.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read as _;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use super::names::{LOCK, MANIFEST, MARKER};
use crate::Result;
use crate::store::output::write_json;
use crate::store::{ErrorContext as _, bail};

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
    sha256_file_within(path, u64::MAX)
}

/// [`sha256_file`], reading at most `limit + 1` bytes: a file that turns out longer than
/// `limit` is reported with the length read (`limit + 1`), which no entry of `limit` bytes
/// matches, so that a file that grows without end (`/proc`) cannot hold a check up.
///
/// # Errors
/// As [`sha256_file`].
pub fn sha256_file_within(path: &Path, limit: u64) -> Result<(String, u64)> {
    let mut file = open_regular(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut total = 0u64;
    while total <= limit {
        let want = usize::try_from((limit - total).saturating_add(1))
            .unwrap_or(usize::MAX)
            .min(buf.len());
        let n = file
            .read(&mut buf[..want])
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        total += n as u64;
    }
    Ok((hex(&hasher.finalize()), total))
}

/// Opens `path` for reading if it is a regular file, without blocking on the open: a FIFO, a
/// device or a folder put in a file's place is an error naming it, not a hang. The kind is
/// checked on the opened handle, so a file swapped in after a check cannot slip through.
///
/// # Errors
/// A file that cannot be opened, or that is not a regular file.
pub fn open_regular(path: &Path) -> Result<File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        // Neither waits for a FIFO's writer nor a device; harmless on a regular file.
        options.custom_flags(rustix::fs::OFlags::NONBLOCK.bits().cast_signed());
    }
    let file = options
        .open(path)
        .with_context(|| format!("reading {}", path.display()))?;
    let meta = file
        .metadata()
        .with_context(|| format!("reading {}", path.display()))?;
    if !meta.is_file() {
        bail!(
            "{} is not a regular file (a folder, a FIFO or a device); dol reads only plain files",
            path.display()
        );
    }
    Ok(file)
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
    for (field, p) in road.files() {
        let (sha, bytes) = sha256_file(p).with_context(|| field.to_string())?;
        text.push_str(&format!("# {field}: {bytes} bytes with SHA-256 {sha}\n"));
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
pub(super) fn short(sha256: &str) -> &str {
    &sha256[..12.min(sha256.len())]
}

/// What a run needs of a file its folder's manifest lists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Check {
    /// Present, and what the manifest says (a file the run reads or keeps).
    Intact,
    /// Absent, or what the manifest says (a file the run deletes: one it did not write this
    /// time, so an edit of it is the user's, not dol's to delete).
    IfPresent,
    /// Anything: the run writes this very file anew, as asked.
    Replaced,
}

impl Manifest {
    /// A manifest with no files yet.
    #[must_use]
    pub fn new(command: &str, config_sha256: String) -> Self {
        Self {
            dol_version: env!("CARGO_PKG_VERSION").into(),
            command: command.into(),
            argv: std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect(),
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
        self.verify_with(dir, &|_| Check::Intact, &|_| fix.to_string())
    }

    /// [`Manifest::verify`] with a policy per entry ([`Check`]), and `fix_for(entry)` saying
    /// how to repair the folder when a file is missing or changed (for the inputs: `fix_for`
    /// of an entry of `generate`).
    ///
    /// # Errors
    /// As [`Manifest::verify`].
    pub fn verify_with(
        &self,
        dir: &Path,
        check: &dyn Fn(&FileEntry) -> Check,
        fix_for: &dyn Fn(&FileEntry) -> String,
    ) -> Result<()> {
        for (rel, entry) in &self.files {
            let policy = check(entry);
            if policy == Check::Replaced {
                continue;
            }
            let fix = fix_for(entry);
            let path = dir.join(rel);
            let meta = match std::fs::symlink_metadata(&path) {
                Ok(m) => m,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    if policy == Check::IfPresent {
                        continue;
                    }
                    bail!(
                        "{} is missing: `dol {}` wrote it and {} lists it; {fix}",
                        path.display(),
                        entry.step,
                        dir.join(MANIFEST).display()
                    )
                }
                Err(e) => return Err(e).context(format!("reading {}", path.display())),
            };
            if !meta.is_file() {
                bail!(
                    "{} is not a regular file (a symbolic link, a folder or a device), but `dol {}` wrote a file there; {fix}",
                    path.display(),
                    entry.step
                );
            }
            let (sha256, bytes) = if meta.len() == entry.bytes {
                sha256_file_within(&path, entry.bytes)?
            } else {
                (String::new(), meta.len())
            };
            if sha256 != entry.sha256 || bytes != entry.bytes {
                bail!(
                    "{} was changed after `dol {}` wrote it ({bytes} bytes{}, {} lists {} bytes with SHA-256 {}…); {fix}",
                    path.display(),
                    entry.step,
                    if sha256.is_empty() {
                        String::new()
                    } else {
                        format!(" with SHA-256 {}…", short(&sha256))
                    },
                    dir.join(MANIFEST).display(),
                    entry.bytes,
                    short(&entry.sha256)
                );
            }
        }
        let generate = FileEntry {
            sha256: String::new(),
            bytes: 0,
            step: "generate".into(),
        };
        let fix = fix_for(&generate);
        for (input, entry) in &self.inputs {
            let path = Path::new(input);
            let now = sha256_file_within(path, entry.bytes).with_context(|| {
                format!(
                    "{} depends on {input}, which can no longer be read; {fix}",
                    dir.display()
                )
            })?;
            if now.0 != entry.sha256 || now.1 != entry.bytes {
                bail!(
                    "{input} changed after {} was made from it ({}, {} recorded {} bytes with SHA-256 {}…); {fix}",
                    dir.display(),
                    if now.1 > entry.bytes {
                        format!("more than {} bytes", entry.bytes)
                    } else {
                        format!("{} bytes with SHA-256 {}…", now.1, short(&now.0))
                    },
                    dir.join(MANIFEST).display(),
                    entry.bytes,
                    short(&entry.sha256)
                );
            }
        }
        Ok(())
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
