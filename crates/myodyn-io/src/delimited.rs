//! CSV tables: a header row, then one row per sample. The time column is the first column
//! named `time` (any case) unless the caller names another. Delsys EMGworks exports, which
//! start with `Label:` lines, Delsys Trigno Discover exports (`Application:, Trigno Discover`)
//! and Vicon Nexus exports, which start with a section name (`Devices`), go to their own
//! readers (`emgworks.rs`, `discover.rs`, `nexus.rs`).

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
    if crate::discover::is_discover(&header) {
        return crate::discover::read_discover(path, options);
    }
    // Spreadsheets in locales whose decimal mark is a comma separate cells by semicolons.
    if header.contains(';') && !header.contains(',') {
        return read_whole_csv(path, options, Separator::Semicolon);
    }
    if header.contains('"') {
        return read_whole_csv(path, options, Separator::Comma);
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
            Ok(bytes) if bytes.contains(&b'"') => read_whole_csv(path, options, Separator::Comma),
            _ => Err(e),
        },
    }
}

/// The UTF-8 byte-order mark some spreadsheets start a file with.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// How the cells of a file read whole are separated.
#[derive(Clone, Copy, PartialEq)]
enum Separator {
    Comma,
    /// Semicolons, a comma being the decimal mark (`0,125;-1,5E-03`), as spreadsheets write
    /// CSV in most of Europe.
    Semicolon,
}

/// A CSV file with quoted cells, or separated by semicolons, read whole by the `csv` crate.
fn read_whole_csv(path: &Path, options: &ReadOptions, separator: Separator) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let bytes = bytes.strip_prefix(BOM).unwrap_or(&bytes);
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(match separator {
            Separator::Comma => b',',
            Separator::Semicolon => b';',
        })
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
    // The line of a record counted here: the csv crate's record starts at the previous
    // line's end (its '\n' after a CRLF), so its own line count is one short there. A
    // record's first byte is the first past the line ends (blank lines are no records).
    let (mut counted_to, mut line) = (0usize, 1usize);
    for record in records {
        let record = record.map_err(|e| Error::in_file(path, format!("malformed CSV: {e}")))?;
        let mut offset = record.position().map_or(counted_to, |p| p.byte() as usize);
        offset = offset.clamp(counted_to, bytes.len());
        while offset < bytes.len() && (bytes[offset] == b'\n' || bytes[offset] == b'\r') {
            offset += 1;
        }
        line += bytes[counted_to..offset]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        counted_to = offset;
        if record.iter().all(|c| c.is_empty()) {
            continue;
        }
        rows.push(Row {
            line,
            cells: record
                .iter()
                .map(|c| {
                    let cell = String::from_utf8_lossy(c);
                    // A decimal comma; a cell with a point as well is left to be refused.
                    let cell = if separator == Separator::Semicolon && !cell.contains('.') {
                        cell.replacen(',', ".", 1)
                    } else {
                        cell.into_owned()
                    };
                    std::borrow::Cow::Owned(cell)
                })
                .collect(),
        });
    }
    let mut table = build_table(path, labels, rows, options)?;
    if separator == Separator::Semicolon {
        table
            .notes
            .push("cells separated by semicolons, with decimal commas (0,5 = 0.5)".to_string());
    }
    Ok(table)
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
