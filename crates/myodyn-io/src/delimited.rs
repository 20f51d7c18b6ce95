//! CSV tables: a header row, then one row per sample. The time column is the first column
//! named `time` (any case) unless the caller names another.

use crate::error::{Error, Result};
use crate::table::Table;
use crate::text::{
    build_table, parse_columns, table_from_columns, text_of, time_index_of, Fields, LineCursor,
    ReadOptions, Row,
};
use std::path::Path;

/// Read a CSV table.
pub fn read_csv(path: &Path, options: &ReadOptions) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    // A spreadsheet's UTF-8 byte-order mark is not part of the first label.
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(Error::in_file(path, "the file is empty"));
    }
    if !bytes.contains(&b'"') {
        return read_plain_csv(path, &text_of(bytes), options);
    }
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

/// CSV without quoted cells (what numeric exports are): the header is the first non-blank
/// line, the rows are parsed straight into columns, in parallel for large files.
fn read_plain_csv(path: &Path, text: &str, options: &ReadOptions) -> Result<Table> {
    let mut at = LineCursor::default();
    let (_, header) = at.until(text, |l| !l.trim().is_empty());
    let header = header.ok_or_else(|| Error::in_file(path, "the file is empty"))?;
    let labels: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let time_index = time_index_of(path, &labels, options)?;
    let parsed = parse_columns(
        path,
        &text[at.offset..],
        at.line + 1,
        &labels,
        time_index,
        options,
        Fields::Comma,
    )?;
    table_from_columns(path, labels, time_index, parsed)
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
