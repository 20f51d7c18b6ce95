//! Outputs are written whole or not at all: into a temporary file in the target folder, then
//! renamed over the target, so a crash never leaves a half-written file over a good one.

use crate::error::{Error, Result};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Folders whose files are synced to disk together by their writer ([`DeferredSync`]).
static DEFERRED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn sync_deferred(path: &Path) -> bool {
    DEFERRED
        .lock()
        .expect("not poisoned")
        .iter()
        .any(|folder| path.starts_with(folder))
}

/// While a value of this type lives, files written atomically under its folder are not synced
/// to disk one by one; [`DeferredSync::sync`] syncs them all at once — in parallel, which the
/// file system commits together, instead of one journal commit per file. For a folder that is
/// itself made visible in one step (a run's staging folder, renamed when complete).
pub struct DeferredSync(PathBuf);

impl DeferredSync {
    /// Defer the syncing of files written under `folder`.
    pub fn new(folder: &Path) -> DeferredSync {
        DEFERRED
            .lock()
            .expect("not poisoned")
            .push(folder.to_path_buf());
        DeferredSync(folder.to_path_buf())
    }

    /// Sync every file under the folder, and the folders themselves, to disk.
    pub fn sync(self) -> Result<()> {
        use rayon::prelude::*;
        let mut paths = vec![self.0.clone()];
        let mut k = 0;
        while k < paths.len() {
            if paths[k].is_dir() {
                let entries = fs::read_dir(&paths[k]).map_err(|e| Error::io(&paths[k], &e))?;
                for entry in entries {
                    let entry = entry.map_err(|e| Error::io(&paths[k], &e))?;
                    paths.push(entry.path());
                }
            }
            k += 1;
        }
        paths.par_iter().try_for_each(|path| {
            fs::File::open(path)
                .and_then(|f| f.sync_all())
                .map_err(|e| Error::io(path, &e))
        })
    }
}

impl Drop for DeferredSync {
    fn drop(&mut self) {
        let mut folders = DEFERRED.lock().expect("not poisoned");
        if let Some(k) = folders.iter().position(|f| *f == self.0) {
            folders.remove(k);
        }
    }
}

/// Ask the kernel to start writing a deferred file's pages to disk now, without waiting, so
/// that by the folder's [`DeferredSync::sync`] the disk has been busy while the run went on
/// computing. Only a hint: the sync still waits for every page and reports its errors.
fn start_writeback(file: &fs::File) {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        // SAFETY: a valid open descriptor; SYNC_FILE_RANGE_WRITE only queues writeback of the
        // range (0, 0 = the whole file) and returns.
        unsafe {
            libc::sync_file_range(file.as_raw_fd(), 0, 0, libc::SYNC_FILE_RANGE_WRITE);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = file;
}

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
        if sync_deferred(path) {
            start_writeback(&file);
        } else {
            file.sync_all().map_err(io)?;
        }
        fs::rename(&temporary, path).map_err(io)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&temporary);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_deferred_folder_syncs_its_files_together_and_only_while_deferred() {
        let root = std::env::temp_dir().join(format!("myodyn_deferred_{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        let staging = root.join("staging");
        let deferred = DeferredSync::new(&staging);
        assert!(sync_deferred(&staging.join("a/b.sto")));
        assert!(!sync_deferred(&root.join("other.sto")));
        write_atomic(&staging.join("a/b.sto"), b"time\n0\n").unwrap();
        write_atomic(&staging.join("c.json"), b"{}").unwrap();
        deferred.sync().unwrap();
        assert!(!sync_deferred(&staging.join("a/b.sto")));
        assert_eq!(fs::read(staging.join("a/b.sto")).unwrap(), b"time\n0\n");
        assert_eq!(fs::read(staging.join("c.json")).unwrap(), b"{}");
        fs::remove_dir_all(&root).unwrap();
    }
}
