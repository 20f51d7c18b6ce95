//! # myodyn-io — tables in, tables out
//!
//! Stage of the myodyn flow that owns files: reading and writing tables (CSV, OpenSim
//! `.sto`/`.mot`, C3D analog channels) and parsing the run configuration. Every other stage
//! works on the [`Table`] this crate produces and never touches a file itself.
//!
//! The format follows the file's extension: `.csv`, `.sto`, `.mot`, `.c3d`.
//!
//! ```
//! use myodyn_io::{read_table, write_table, ReadOptions, Table};
//! let table = Table::new(
//!     vec![0.0, 0.01, 0.02],
//!     vec!["soleus_r".into()],
//!     vec![vec![0.31, 0.32, 0.33]],
//! )?;
//! let path = std::env::temp_dir().join("myodyn_io_doc_example.sto");
//! write_table(&path, &table)?; // OpenSim storage, by the extension; written whole or not at all
//! let again = read_table(&path, &ReadOptions::default())?;
//! assert_eq!(again.column("soleus_r")?, &[0.31, 0.32, 0.33]);
//! # Ok::<(), myodyn_io::Error>(())
//! ```

#![warn(missing_docs)]
mod atomic;
mod blocks;
mod c3d;
mod cells;
pub mod config;
mod delimited;
mod discover;
mod emgworks;
mod error;
mod memo;
mod nexus;
mod powers_of_five;
pub use memo::{notes_of, read_scope, ReadScope};
mod sto;
mod table;
mod text;

pub use atomic::{write_atomic, DeferredSync};
pub use c3d::{parse_c3d_analogs, read_c3d_analogs};
pub use delimited::{format_csv, read_csv, write_csv};
pub use error::{Error, Result};
pub use sto::{format_sto, parse_sto, read_sto, write_sto};
pub use table::{coordinate_of_path, Table};
pub use text::ReadOptions;

use std::path::Path;

/// The file formats myodyn reads and writes, chosen by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// CSV with a header row whose first column is `time`.
    Csv,
    /// OpenSim storage (.sto) or motion (.mot).
    Storage,
    /// C3D (analog channels).
    C3d,
}

impl Format {
    /// The format of a file, by its extension.
    pub fn of(path: &Path) -> Result<Format> {
        let extension = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match extension.as_str() {
            "csv" => Ok(Format::Csv),
            "sto" | "mot" => Ok(Format::Storage),
            "c3d" => Ok(Format::C3d),
            "" => Err(Error::in_file(
                path,
                "the file name has no extension: expected .csv, .sto, .mot or .c3d (the reader \
                 is chosen by it)",
            )),
            _ => Err(Error::in_file(
                path,
                format!("unknown file type '.{extension}': expected .csv, .sto, .mot or .c3d"),
            )),
        }
    }
}

/// Read a table, choosing the reader by the file's extension.
/// Inside a [`ReadScope`] a file read before, unchanged since, is not parsed again (its table
/// is copied).
pub fn read_table(path: &Path, options: &ReadOptions) -> Result<Table> {
    let format = Format::of(path).map_err(|unknown| {
        // A path that names no file at all is most likely mistyped: say so first.
        match std::fs::metadata(path) {
            Err(e) => Error::io(path, &e),
            Ok(_) => unknown,
        }
    })?;
    memo::read_kept(path, options, || match format {
        Format::Csv => read_csv(path, options),
        Format::Storage => read_sto(path, options),
        Format::C3d => read_c3d_analogs(path),
    })
}

/// Write a table as CSV or OpenSim storage, by the file's extension (atomically).
pub fn write_table(path: &Path, table: &Table) -> Result<()> {
    match Format::of(path)? {
        Format::Csv => write_csv(path, table),
        Format::Storage => write_sto(path, table),
        Format::C3d => Err(Error::in_file(
            path,
            "writing C3D is not supported: write .sto or .csv",
        )),
    }
}
