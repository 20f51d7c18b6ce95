//! Tables already read in this process. A calibration reads its trials, then runs every trial
//! again; each trial reads the same MVC files: parsed once, each file is copied thereafter.
//! An entry is keyed by the file's canonical path, length and modification time and the read
//! options, so a file changed on disk since is read again; errors are not kept.

use crate::{Result, Table};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::SystemTime;

/// Keep at most this many numbers (8 bytes each, ~512 MB) in all.
const BUDGET_VALUES: usize = 64 << 20;

#[derive(Hash, PartialEq, Eq)]
struct Key {
    path: PathBuf,
    length: u64,
    modified: Option<SystemTime>,
    time_column: Option<String>,
    allow_gaps: bool,
}

#[derive(Default)]
struct Kept {
    tables: HashMap<Key, Table>,
    values: usize,
}

fn kept() -> &'static Mutex<Kept> {
    static KEPT: OnceLock<Mutex<Kept>> = OnceLock::new();
    KEPT.get_or_init(Mutex::default)
}

fn key(path: &Path, options: &crate::ReadOptions) -> Option<Key> {
    let metadata = std::fs::metadata(path).ok()?;
    Some(Key {
        path: std::fs::canonicalize(path).ok()?,
        length: metadata.len(),
        modified: metadata.modified().ok(),
        time_column: options.time_column.clone(),
        allow_gaps: options.allow_gaps,
    })
}

/// `read(path)`, or a copy of its table read before with the same options from the same file.
pub(crate) fn read_kept(
    path: &Path,
    options: &crate::ReadOptions,
    read: impl FnOnce() -> Result<Table>,
) -> Result<Table> {
    let Some(key) = key(path, options) else {
        return read();
    };
    if let Some(table) = kept().lock().expect("not poisoned").tables.get(&key) {
        return Ok(table.clone());
    }
    let table = read()?;
    let values = table.time().len() * (table.labels().len() + 1);
    let mut kept = kept().lock().expect("not poisoned");
    if kept.values + values <= BUDGET_VALUES {
        kept.values += values;
        kept.tables.insert(key, table.clone());
    }
    Ok(table)
}
