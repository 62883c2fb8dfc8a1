//! The data folders of the step commands.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::lock::{FolderLock, lock};
use super::manifest::{Check, FileEntry, Manifest, sha256_hex};
use super::names::MANIFEST;
use super::staging::{StagingDir, Swapped, staging_beside, swap_in};
use super::tree::{Snapshot, files_under, listing, parent_and_name, resolve};
use crate::Result;
use crate::store::{ErrorContext as _, bail};

/// The steps of a data folder, in order: a step's files are stale once an earlier step reruns.
pub const STEPS: [&str; 4] = ["generate", "fit", "train", "evaluate"];

fn rank(step: &str) -> usize {
    STEPS.iter().position(|x| *x == step).unwrap_or(STEPS.len())
}

/// The step that writes the file `name` of a data folder, or `None` for a name no step writes
/// (a temporary file of one counts as the file).
fn writer_of(name: &str) -> Option<&'static str> {
    if name.contains('/') {
        return None;
    }
    let name = name
        .strip_prefix('.')
        .and_then(|n| n.split_once(".tmp").map(|(n, _)| n))
        .unwrap_or(name);
    let generated = [
        "counts.npy",
        "config.toml",
        "tours.json",
        "vertices.csv",
        "layout.json",
    ];
    let split = ["train_", "val_", "test_"]
        .iter()
        .find_map(|s| name.strip_prefix(s))
        .filter(|rest| rest.len() > ".npy".len() && rest.ends_with(".npy"));
    if generated.contains(&name) {
        Some("generate")
    } else if matches!(split, Some("w.npy" | "r2.npy")) {
        Some("fit")
    } else if split.is_some() {
        Some("generate")
    } else if (name.starts_with("model_") && name.ends_with(".json"))
        || (name.starts_with("log_") && name.ends_with(".csv"))
    {
        Some("train")
    } else if ["evaluation.md", "evaluation.csv", "evaluation.json"].contains(&name) {
        Some("evaluate")
    } else {
        None
    }
}

/// Whether `name` is one of the files `dol` writes into a data folder (or a temporary file of
/// one): a folder holding only such files and no manifest is an interrupted older `generate`.
fn is_data_file_name(name: &str) -> bool {
    writer_of(name).is_some()
}

/// Checks that every file `manifest` (of `dir`, shown as `shown`) lists is a name of a data
/// folder labelled with the step that writes that name: the labels decide what a step keeps
/// and what it drops, so one that says otherwise is refused rather than obeyed.
fn check_labels(manifest: &Manifest, dir: &Path, shown: &Path) -> Result<()> {
    for (rel, entry) in &manifest.files {
        match writer_of(rel) {
            Some(w) if w == entry.step => {}
            Some(w) => bail!(
                "{} lists {rel} as written by `dol {}`, but `dol {w}` writes that file: dol did not write this manifest; rerun `dol generate --data {} --overwrite`",
                dir.join(MANIFEST).display(),
                entry.step.escape_debug(),
                shown.display()
            ),
            None => bail!(
                "{} lists {rel}, which no step of dol writes into a data folder: dol did not write this manifest; rerun `dol generate --data {} --overwrite`",
                dir.join(MANIFEST).display(),
                shown.display()
            ),
        }
    }
    Ok(())
}

/// How a check treats each file, and what it advises for one missing or changed.
type Policy<'a> = (
    &'a dyn Fn(&FileEntry) -> Check,
    &'a dyn Fn(&FileEntry) -> String,
);

/// The manifest of the data folder `dir` (shown as `shown`), checked as every step checks it:
/// `generate`'s, listing every file in the folder, each labelled with the step that writes its
/// name; with `verify`, every file and input checked by its policy.
fn checked_manifest(dir: &Path, shown: &Path, verify: Option<Policy<'_>>) -> Result<Manifest> {
    let Some(manifest) = Manifest::read(dir)? else {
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
    let unlisted: Vec<String> = files_under(dir, "--data")?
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
    check_labels(&manifest, dir, shown)?;
    if let Some((check, fix_for)) = verify {
        manifest.verify_with(dir, check, fix_for)?;
    }
    Ok(manifest)
}

/// Checks the data folder `dir` for reading, as the steps check it (every file listed, labelled
/// by its writer, intact, and every input unchanged), without locking or writing anything: what
/// Python's `dol.data.DataFolder` and `dol.World.from_data_folder` read through.
///
/// # Errors
/// As [`DataFolder::open`], for every file.
pub fn verify_data_folder(dir: &Path) -> Result<Manifest> {
    if !dir.is_dir() {
        bail!(
            "data folder {} does not exist{}",
            dir.display(),
            if dir.exists() { " (it is a file)" } else { "" }
        );
    }
    let shown = dir.to_path_buf();
    let resolved = resolve(dir, "--data")?;
    let fix_for = |e: &FileEntry| {
        format!(
            "rerun `dol {}` on {} (and the steps after it)",
            e.step,
            shown.display()
        )
    };
    checked_manifest(&resolved, &shown, Some((&|_| Check::Intact, &fix_for)))
}

/// A data folder of `dol generate/fit/train/evaluate`, locked for one step. The step reads the
/// verified folder (the one given to [`DataFolder::open`]) and writes its files into a staging folder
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
    before: Snapshot,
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
        // methods' models. This step's other files it writes anew, as asked. A later step's
        // files it drops: a missing one does not stand in the way, a changed one does, as the
        // step would delete the user's edit.
        let me = rank(step);
        let keep = |e: &FileEntry| rank(&e.step) < me || (rank(&e.step) == me && step == "train");
        let check = |e: &FileEntry| {
            if keep(e) {
                Check::Intact
            } else if rank(&e.step) == me {
                Check::Replaced
            } else {
                Check::IfPresent
            }
        };
        let fix_for = |e: &FileEntry| {
            let writer = e.step.as_str();
            if !keep(e) {
                format!(
                    "`dol {step}` would delete it: move it out of {} (or restore it) first",
                    shown.display()
                )
            } else if writer == "generate" {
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
            checked_manifest(
                &dir,
                &shown,
                full.then_some((
                    &check as &dyn Fn(&FileEntry) -> Check,
                    &fix_for as &dyn Fn(&FileEntry) -> String,
                )),
            )
        };
        check(false)?;
        let mut lock = lock(&dir, false, "--data")?;
        let manifest = check(true)?;
        let before = Snapshot::take(&dir, "--data")?;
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
            before,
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
        let existing = Existing {
            dir: &dir,
            shown: &shown,
            config_sha256: &config_sha256,
            overwrite,
        };
        let check = |full: bool| existing.check(full);
        check(false)?;
        let mut lock = lock(&dir, false, "--data")?;
        let old = check(true)?;
        let before = Snapshot::take(&dir, "--data")?;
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
            before,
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
    /// staging folder into place. Returns the names of the old files dropped, and where the
    /// files that appeared or changed in the folder during the step are kept.
    ///
    /// # Errors
    /// An I/O error; the folder is then as it was.
    pub fn finish(mut self, names: &[String]) -> Result<Swapped> {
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
        self.manifest.argv = std::env::args_os()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        self.manifest.write(self.staging.path())?;
        let kept = swap_in(&mut self.staging, &self.dir, &self.before)?;
        self.lock.keep();
        Ok(Swapped { dropped, kept })
    }
}

/// What `dol generate` finds where it is to write: a folder it may replace, with the manifest
/// of intact data whose later steps' files it may keep.
struct Existing<'a> {
    dir: &'a Path,
    shown: &'a Path,
    config_sha256: &'a str,
    overwrite: bool,
}

impl Existing<'_> {
    /// `Ok(None)`: nothing there, or a folder the run may replace whole; `Ok(Some(m))` (only
    /// with `full`): an intact data folder of this config, whose later files may be kept.
    ///
    /// # Errors
    /// A file in the folder's place; another command's folder; files dol did not write;
    /// another config's folder without `overwrite`; with `full`, a file edited by hand.
    fn check(&self, full: bool) -> Result<Option<Manifest>> {
        if !self.dir.exists() {
            return Ok(None);
        }
        if !self.dir.is_dir() {
            bail!("--data {} is a file, not a folder", self.shown.display());
        }
        let files = files_under(self.dir, "--data")?;
        let Some(m) = Manifest::read(self.dir)? else {
            return self.without_manifest(files);
        };
        if m.command != "generate" {
            bail!(
                "{} holds the results of `dol {}`, not a data folder; choose another --data",
                self.shown.display(),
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
                self.shown.display(),
                listing(&unlisted)
            );
        }
        if m.config_sha256 != self.config_sha256 && !self.overwrite {
            bail!(
                "{} holds data of another config or setting (see its config.toml); pass --overwrite to replace it (its fitted weights, models and evaluations go too) or choose another --data",
                self.shown.display()
            );
        }
        if !full {
            return Ok(None);
        }
        // Only a folder whose files are all intact can lend its later steps' files. Without
        // --overwrite, a file edited by hand (or a manifest dol did not write) is the
        // user's: refused, not replaced.
        let labelled = check_labels(&m, self.dir, self.shown);
        if labelled.is_ok() && m.verify(self.dir, "").is_ok() {
            return Ok(Some(m));
        }
        if !self.overwrite {
            labelled?;
            m.verify_with(self.dir, &|_| Check::IfPresent, &|_| {
                format!(
                    "`dol generate` would replace it: move it out of {} (or restore it), or pass --overwrite",
                    self.shown.display()
                )
            })?;
        }
        Ok(None)
    }

    /// A folder with files but no manifest: replaced only if every file is one dol writes into
    /// a data folder and `overwrite` is given.
    fn without_manifest(&self, files: Vec<String>) -> Result<Option<Manifest>> {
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
                self.shown.display(),
                listing(&foreign)
            );
        }
        if !self.overwrite {
            bail!(
                "{} holds the files of a data folder ({}) but no {MANIFEST} (an interrupted `dol generate` of an older version?); pass --overwrite to replace them",
                self.shown.display(),
                listing(&files)
            );
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    #![expect(clippy::unwrap_used, reason = "a test fails loudly")]
    use super::*;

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

    #[test]
    fn each_name_has_the_step_that_writes_it() {
        for (name, step) in [
            ("counts.npy", "generate"),
            ("train_z.npy", "generate"),
            ("test_eval_landing_time_s.npy", "generate"),
            ("train_w.npy", "fit"),
            ("val_r2.npy", "fit"),
            ("model_dol.json", "train"),
            ("log_landing.csv", "train"),
            ("evaluation.md", "evaluate"),
        ] {
            assert_eq!(writer_of(name), Some(step), "{name}");
        }
        assert_eq!(writer_of("sub/train_z.npy"), None);
        assert_eq!(writer_of("train_.npy"), None);
    }

    /// A data folder after `generate` (`counts.npy`, `train_z.npy`) and `fit` (`train_w.npy`).
    fn fitted(root: &Path) -> PathBuf {
        let dir = root.join("d");
        let g = DataFolder::create(&dir, "cfg", false, &[]).unwrap();
        for name in ["counts.npy", "train_z.npy"] {
            std::fs::write(g.out().join(name), name).unwrap();
        }
        g.finish(&["counts.npy".into(), "train_z.npy".into()])
            .unwrap();
        let f = DataFolder::open(&dir, "fit").unwrap();
        std::fs::write(f.out().join("train_w.npy"), "w").unwrap();
        f.finish(&["train_w.npy".into()]).unwrap();
        dir
    }

    fn relabel(dir: &Path, name: &str, step: &str) {
        let mut m = Manifest::read(dir).unwrap().unwrap();
        m.files.get_mut(name).unwrap().step = step.into();
        m.write(dir).unwrap();
    }

    #[test]
    fn a_label_that_is_not_the_files_writer_is_refused_and_nothing_is_deleted() {
        let root = tempfile::tempdir().unwrap();
        let dir = fitted(root.path());
        for (name, label) in [
            ("train_z.npy", "bogus"),
            ("train_z.npy", "evaluate"),
            ("counts.npy", "fit"),
            ("train_w.npy", "generate"),
        ] {
            let good = Manifest::read(&dir).unwrap().unwrap();
            relabel(&dir, name, label);
            for step in ["fit", "train", "evaluate"] {
                let e = DataFolder::open(&dir, step).unwrap_err();
                assert!(format!("{e}").contains(name), "{e}");
            }
            let e = DataFolder::create(&dir, "cfg", false, &[]).unwrap_err();
            assert!(format!("{e}").contains(name), "{e}");
            assert!(dir.join(name).exists());
            good.write(&dir).unwrap();
        }
    }

    #[test]
    fn every_file_is_hashed_whatever_step_runs() {
        let root = tempfile::tempdir().unwrap();
        let dir = fitted(root.path());
        // A later step's file edited by hand: `generate` would drop it, so it refuses.
        std::fs::write(dir.join("train_w.npy"), "edited").unwrap();
        let e = DataFolder::open(&dir, "train").unwrap_err();
        assert!(format!("{e}").contains("train_w.npy was changed"), "{e}");
        let e = DataFolder::create(&dir, "cfg", false, &[]).unwrap_err();
        assert!(format!("{e}").contains("train_w.npy was changed"), "{e}");
        assert_eq!(
            std::fs::read_to_string(dir.join("train_w.npy")).unwrap(),
            "edited"
        );
        // `fit` writes it anew, as asked.
        DataFolder::open(&dir, "fit").unwrap();
        // Missing, it stands in nobody's way either.
        std::fs::remove_file(dir.join("train_w.npy")).unwrap();
        let f = DataFolder::open(&dir, "fit").unwrap();
        std::fs::write(f.out().join("train_w.npy"), "w").unwrap();
        f.finish(&["train_w.npy".into()]).unwrap();
        // With --overwrite, `generate` replaces an edited folder, as asked.
        std::fs::write(dir.join("train_w.npy"), "edited").unwrap();
        let g = DataFolder::create(&dir, "cfg", true, &[]).unwrap();
        std::fs::write(g.out().join("counts.npy"), "new").unwrap();
        let swapped = g.finish(&["counts.npy".into()]).unwrap();
        assert!(swapped.kept.is_empty());
        assert!(!dir.join("train_w.npy").exists());
    }

    #[test]
    fn a_file_written_during_a_step_survives_it() {
        let root = tempfile::tempdir().unwrap();
        let dir = fitted(root.path());
        let f = DataFolder::open(&dir, "fit").unwrap();
        std::fs::write(f.out().join("train_w.npy"), "w2").unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        let swapped = f.finish(&["train_w.npy".into()]).unwrap();
        assert_eq!(swapped.kept, [dir.join("notes.txt")]);
        assert_eq!(
            std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
            "mine"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("train_w.npy")).unwrap(),
            "w2"
        );
        // The next step says what to do about it.
        let e = DataFolder::open(&dir, "train").unwrap_err();
        assert!(format!("{e}").contains("notes.txt"), "{e}");
    }
}
