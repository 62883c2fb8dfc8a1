//! Writing results: atomically (a uniquely named temporary file in the same folder, then a
//! rename), so nothing is ever half-written and two runs never share a temporary file.

use std::path::Path;

use crate::store::ErrorContext as _;
use crate::{ExperimentError, Result};
use serde::Serialize;

/// Creates `dir` (and parents) if needed.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output folder {}", dir.display()))
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    render_atomic(path, |tmp| {
        std::fs::write(tmp, bytes).with_context(|| format!("writing {}", tmp.display()))
    })
}

/// Renders into a fresh temporary file beside `path` with `render(tmp_path)` and renames it into
/// place. The temporary file keeps `path`'s extension (image encoders choose the format by it) and
/// is removed if `render` fails.
///
/// # Errors
/// The folder's or the rename's, and `render`'s own.
pub fn render_atomic<E: From<ExperimentError>>(
    path: &Path,
    render: impl FnOnce(&Path) -> Result<(), E>,
) -> Result<(), E> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let suffix = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}.tmp"))
        .suffix(&suffix)
        .tempfile_in(dir)
        .with_context(|| format!("creating a temporary file in {}", dir.display()))?;
    render(tmp.path())?;
    // tempfile creates its files readable by their owner only; results are for everyone to read.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644))
            .with_context(|| format!("setting the permissions of {}", tmp.path().display()))?;
    }
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Writes `records` as CSV (a header from the record's field names) to `path`, atomically.
pub fn write_csv<T: Serialize>(path: &Path, records: impl IntoIterator<Item = T>) -> Result<()> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    for r in records {
        writer
            .serialize(r)
            .with_context(|| format!("formatting {}", path.display()))?;
    }
    let bytes = writer
        .into_inner()
        .map_err(|e| e.into_error())
        .with_context(|| format!("formatting {}", path.display()))?;
    write_atomic(path, &bytes)
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    write_atomic(
        path,
        serde_json::to_string_pretty(value)
            .with_context(|| format!("formatting {}", path.display()))?
            .as_bytes(),
    )
}

/// Writes `value` as TOML to `path`, atomically.
pub fn write_toml<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    write_atomic(
        path,
        toml::to_string_pretty(value)
            .with_context(|| format!("formatting {}", path.display()))?
            .as_bytes(),
    )
}
