//! Helpers shared by the command-line tests.
#![allow(dead_code, reason = "each test file uses its own subset")]
#![expect(
    clippy::unwrap_used,
    reason = "a test fails loudly on an unexpected error"
)]

use std::process::Command;

pub fn dol(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dol"))
        .args(args)
        .output()
        .unwrap()
}

/// Asserts that `name` is byte-identical in the folders `a` and `b`.
pub fn assert_same_file(a: &std::path::Path, b: &std::path::Path, name: &str, why: &str) {
    let (x, y) = (
        std::fs::read(a.join(name)).unwrap(),
        std::fs::read(b.join(name)).unwrap(),
    );
    assert!(
        x == y,
        "{name}: {why} ({} and {} differ)",
        a.join(name).display(),
        b.join(name).display()
    );
}

/// Every row of the results tables, in order: the paper's set-up (greedy), then the
/// full-strength rows (its networks, the structured rows, context-free and both oracles).
pub const ALL_ROWS: [&str; 19] = [
    "DOL",
    "model-free DOL",
    "two-stage",
    "PFYL",
    "SPO+",
    "random",
    "context-free",
    "oracle: greedy on fitted w",
    "oracle: greedy on simulator",
    "DOL, full strength",
    "model-free DOL, full strength",
    "two-stage, full strength",
    "PFYL, full strength",
    "SPO+, full strength",
    "landing model",
    "landing model + DOL",
    "context-free, full strength",
    "oracle: fitted w, full strength",
    "oracle: simulator, full strength",
];

/// Reads a JSON file.
pub fn read_json(path: impl AsRef<std::path::Path>) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Asserts that every file of `names` is in `dir`.
pub fn assert_files(dir: &std::path::Path, names: &[&str]) {
    for name in names {
        assert!(
            dir.join(name).is_file(),
            "{} missing",
            dir.join(name).display()
        );
    }
}

/// Runs `dol` and asserts that it succeeded, showing its stderr otherwise.
pub fn dol_ok(args: &[&str]) -> std::process::Output {
    let out = dol(args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

pub fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&dol_ok(args).stdout).unwrap()
}

/// A fresh folder for one test, removed when the test ends, passing or failing (on drop, which
/// also runs while a failed assertion unwinds), so that `cargo test` leaves nothing behind.
pub struct TempDir(std::path::PathBuf);

impl std::ops::Deref for TempDir {
    type Target = std::path::PathBuf;
    fn deref(&self) -> &std::path::PathBuf {
        &self.0
    }
}

impl AsRef<std::path::Path> for TempDir {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn temp_dir(name: &str) -> TempDir {
    let dir = std::env::temp_dir().join(format!("dol-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    TempDir(dir)
}

pub fn fixture(name: &str) -> String {
    format!(
        "{}/../sim/tests/fixtures/{name}",
        env!("CARGO_MANIFEST_DIR")
    )
}
