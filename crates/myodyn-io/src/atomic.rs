//! Outputs are written whole or not at all: into a temporary file in the target folder, then
//! renamed over the target, so a crash never leaves a half-written file over a good one.

use crate::error::{Error, Result};
use std::fs;
use std::io::Write;
use std::path::Path;

/// Write `contents` to `path` atomically (temporary file in the same folder + rename).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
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
    let result = (|| -> std::io::Result<()> {
        let mut file = fs::File::create(&temporary)?;
        file.write_all(contents)?;
        file.sync_all()?;
        fs::rename(&temporary, path)
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&temporary);
        return Err(Error::io(path, &e));
    }
    Ok(())
}
