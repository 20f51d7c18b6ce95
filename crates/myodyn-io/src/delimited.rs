//! CSV tables: a header row, then one row per sample. The time column is the first column
//! named `time` (any case) unless the caller names another. Delsys EMGworks exports, which
//! start with `Label:` lines, and Vicon Nexus exports, which start with a section name
//! (`Devices`), go to their own readers (`emgworks.rs`, `nexus.rs`).

use crate::blocks::Blocks;
use crate::error::{Error, Result};
use crate::table::Table;
use crate::text::{
    build_table, table_from_columns, time_index_of, Fields, LineCursor, ReadOptions, Row, RowFormat,
};
use std::path::Path;

/// Read a CSV table. A plain numeric CSV (no quoted cells: what numeric exports are) is read
/// a block at a time, its text never held whole; a file with quoted cells is read whole by the
/// `csv` crate.
pub fn read_csv(path: &Path, options: &ReadOptions) -> Result<Table> {
    let mut blocks = Blocks::open(path)?;
    // A spreadsheet's UTF-8 byte-order mark is not part of the first label.
    blocks.skip(path, BOM)?;
    if blocks.only_space_left(path)? {
        return Err(Error::in_file(path, "the file is empty"));
    }
    let head = blocks.head(path, |text, at_end| {
        let mut at = LineCursor::default();
        match at.until(text, |l| !l.trim().is_empty()) {
            (_, Some(header)) => Ok(Some(((header.into_owned(), at.line + 1), at.offset))),
            (_, None) if at_end => Err(Error::in_file(path, "the file is empty")),
            (_, None) => Ok(None),
        }
    })?;
    let (header, first_line) = head;
    if crate::emgworks::is_emgworks(&header) {
        return crate::emgworks::read_emgworks(path, options);
    }
    if crate::nexus::is_nexus(&header) {
        return crate::nexus::read_nexus(path, options);
    }
    if header.contains('"') {
        return read_quoted_csv(path, options);
    }
    let labels: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let time_index = time_index_of(path, &labels, options)?;
    let format = RowFormat {
        path,
        labels: &labels,
        time_index,
        options,
        fields: Fields::Comma,
    };
    match blocks.rows(&format, first_line) {
        Ok(parsed) => table_from_columns(path, labels, time_index, parsed),
        // A row the plain reader refuses may hold quoted cells (a quote is never part of a
        // number, so every row with one is refused): the csv crate reads those.
        Err(e) => match std::fs::read(path) {
            Ok(bytes) if bytes.contains(&b'"') => read_quoted_csv(path, options),
            _ => Err(e),
        },
    }
}

/// The UTF-8 byte-order mark some spreadsheets start a file with.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// A CSV file with quoted cells, read whole by the `csv` crate.
fn read_quoted_csv(path: &Path, options: &ReadOptions) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let bytes = bytes.strip_prefix(BOM).unwrap_or(&bytes);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
    let mut records = reader.byte_records();
    let header = match records.next() {
        Some(Ok(r)) => r,
        Some(Err(e)) => {
            return Err(Error::in_file(
                path,
                format!("cannot read the header row: {e}"),
            ))
        }
        None => return Err(Error::in_file(path, "the file is empty")),
    };
    let labels: Vec<String> = header
        .iter()
        .map(|c| String::from_utf8_lossy(c).trim().to_string())
        .collect();
    let mut rows = Vec::new();
    for record in records {
        let record = record.map_err(|e| Error::in_file(path, format!("malformed CSV: {e}")))?;
        let line = record.position().map(|p| p.line() as usize).unwrap_or(0);
        if record.iter().all(|c| c.is_empty()) {
            continue;
        }
        rows.push(Row {
            line,
            cells: record
                .iter()
                .map(|c| std::borrow::Cow::Owned(String::from_utf8_lossy(c).into_owned()))
                .collect(),
        });
    }
    build_table(path, labels, rows, options)
}

/// A table as CSV text (time first; refuses NaN and infinite cells).
pub fn format_csv(table: &Table) -> Result<String> {
    let mut out = csv_header(table)?;
    crate::sto::write_rows(table, ',', &mut out)?;
    Ok(out)
}

/// The CSV header line of `table` (quoted where a label needs it).
fn csv_header(table: &Table) -> Result<String> {
    let mut header = csv::WriterBuilder::new().from_writer(Vec::new());
    let mut labels = vec!["time".to_string()];
    labels.extend(table.labels().iter().cloned());
    header
        .write_record(&labels)
        .map_err(|e| Error::new(e.to_string()))?;
    String::from_utf8(header.into_inner().map_err(|e| Error::new(e.to_string()))?)
        .map_err(|e| Error::new(e.to_string()))
}

/// Write a table as CSV, atomically.
pub fn write_csv(path: &Path, table: &Table) -> Result<()> {
    let header = csv_header(table).map_err(|e| e.with_path(path))?;
    crate::atomic::write_atomic_with(path, |file| {
        crate::sto::stream_rows(path, &header, table, ',', file)
    })
}
