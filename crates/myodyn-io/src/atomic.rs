//! Outputs are written whole or not at all: into a temporary file in the target folder, then
//! renamed over the target, so a crash never leaves a half-written file over a good one.

use crate::error::{Error, Result};
use std::fs;
use std::io::Write;
use std::path::Path;

/// Write `contents` to `path` atomically (temporary file in the same folder + rename).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    write_atomic_with(path, |file| {
        file.write_all(contents).map_err(|e| Error::io(path, &e))
    })
}

/// Write to `path` atomically what `fill` writes into the temporary file, piece by piece (a
/// large table need not be held as text in memory); an error from `fill` leaves the target
/// as it was and removes the temporary file.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<fs::File>) -> Result<()>,
) -> Result<()> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    fs::create_dir_all(&folder).map_err(|e| Error::io(&folder, &e))?;
    let file_name = path
        .file_name()
        .ok_or_else(|| Error::in_file(path, "output path has no file name"))?;
    let temporary = folder.join(format!(
        ".{}.tmp-{}",
        file_name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let io = |e: std::io::Error| Error::io(path, &e);
        let mut file =
            std::io::BufWriter::with_capacity(1 << 20, fs::File::create(&temporary).map_err(io)?);
        fill(&mut file)?;
        let file = file.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        fs::rename(&temporary, path).map_err(io)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&temporary);
    }
    result
}
