//! Tables already read within a [`ReadScope`]: while a run's inputs are read (the plan), a file
//! that several trials share (an MVC trial, the trial file that two windows cut) is parsed once
//! and copied thereafter. Outside a scope every read goes to the disk. An entry is keyed by the
//! file's canonical path, length and modification time and the read options, so a file changed
//! on disk since is read again; errors are not kept. The last scope to end empties the store.
//! What the readers tolerated in a file (its table's notes) is kept too, for [`notes_of`].

use crate::{Result, Table};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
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
    /// The notes of each file read in the scope, by canonical path (kept whatever the budget).
    notes: HashMap<PathBuf, Vec<String>>,
}

fn kept() -> &'static Mutex<Kept> {
    static KEPT: OnceLock<Mutex<Kept>> = OnceLock::new();
    KEPT.get_or_init(Mutex::default)
}

/// Scopes open now.
static SCOPES: AtomicUsize = AtomicUsize::new(0);

/// While a value of this type lives, a file read again with the same options, unchanged since,
/// is copied instead of parsed ([`read_scope`]).
pub struct ReadScope(());

/// Open a read scope: until it is dropped, each file is parsed once.
pub fn read_scope() -> ReadScope {
    SCOPES.fetch_add(1, Ordering::SeqCst);
    ReadScope(())
}

impl Drop for ReadScope {
    fn drop(&mut self) {
        let mut kept = kept().lock().expect("not poisoned");
        if SCOPES.fetch_sub(1, Ordering::SeqCst) == 1 {
            kept.tables.clear();
            kept.values = 0;
            kept.notes.clear();
        }
    }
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
    if SCOPES.load(Ordering::SeqCst) == 0 {
        return read();
    }
    let Some(key) = key(path, options) else {
        return read();
    };
    if let Some(table) = kept().lock().expect("not poisoned").tables.get(&key) {
        return Ok(table.clone());
    }
    let table = read()?;
    let values = table.time().len() * (table.labels().len() + 1);
    let mut kept = kept().lock().expect("not poisoned");
    if !table.notes.is_empty() {
        kept.notes.insert(key.path.clone(), table.notes.clone());
    }
    if kept.values + values <= BUDGET_VALUES {
        kept.values += values;
        kept.tables.insert(key, table.clone());
    }
    Ok(table)
}

/// What the readers tolerated in those of `paths` read in the open scope (a header's wrong
/// nColumns, a C3D's unnamed or repeated channels), one sentence each naming the file.
pub fn notes_of(paths: &[PathBuf]) -> Vec<String> {
    let kept = kept().lock().expect("not poisoned");
    let mut out = Vec::new();
    for path in paths {
        let Ok(canonical) = std::fs::canonicalize(path) else {
            continue;
        };
        for note in kept.notes.get(&canonical).into_iter().flatten() {
            out.push(format!("{}: {note}", path.display()));
        }
    }
    out
}
