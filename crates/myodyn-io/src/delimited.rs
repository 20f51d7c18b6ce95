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
    // Spreadsheets in locales whose decimal mark is a comma separate cells by semicolons (a
    // label may hold a comma: `EMG, links`; the separator is the more frequent).
    let separator = if header.matches(';').count() > header.matches(',').count() {
        Separator::Semicolon
    } else {
        Separator::Comma
    };
    if separator == Separator::Semicolon || header.contains('"') {
        // Quoted labels (spreadsheets quote them all) and semicolon files: the block reader
        // where it can ([`read_labelled`]), else the csv crate's whole-file reading, whose
        // table or error it is.
        return read_labelled(path, options, separator)
            .or_else(|_| read_whole_csv(path, options, separator));
    }
    let labels: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let time_index = time_index_of(path, &labels, options)?;
    match rows_of(path, options, blocks, (labels, time_index), first_line) {
        Ok(table) => Ok(table),
        // A row the plain reader refuses may hold quoted cells (a quote is never part of a
        // number, so every row with one is refused): the csv crate reads those.
        Err(e) => match std::fs::read(path) {
            Ok(bytes) if bytes.contains(&b'"') => read_whole_csv(path, options, Separator::Comma),
            _ => Err(e),
        },
    }
}

/// A CSV with quoted labels or separated by semicolons, read as [`read_whole_csv`] reads it:
/// the labels by the csv crate, the rows by the block reader — a semicolon file's bytes
/// translated on the way in (`;` → `,`, `,` → `.`). An error where that reader cannot be
/// sure to agree: a header below blank lines or spread over lines, and every row it refuses
/// (quoted cells, a cell with both a point and a comma, …).
fn read_labelled(path: &Path, options: &ReadOptions, separator: Separator) -> Result<Table> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
    let length = file.metadata().ok().map(|m| m.len());
    let lone_return = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let source = RowBytes {
        inner: file,
        separator,
        last_was_return: false,
        lone_return: lone_return.clone(),
    };
    let mut blocks = Blocks::new(source, length);
    blocks.skip(path, BOM)?;
    let (header_line, data_line) = blocks.head(path, |text, at_end| {
        let mut at = LineCursor::default();
        match at.until(text, |l| !l.trim().is_empty()) {
            (_, Some(_)) => Ok(Some(((at.line, at.line + 1), at.offset))),
            (_, None) if at_end => Err(Error::in_file(path, "the file is empty")),
            (_, None) => Ok(None),
        }
    })?;
    // The header line as the file has it (the translation is for the rows alone).
    let mut first_line = Vec::new();
    if header_line == 1 {
        use std::io::BufRead;
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
        std::io::BufReader::new(file)
            .read_until(b'\n', &mut first_line)
            .map_err(|e| Error::io(path, &e))?;
    }
    let header = String::from_utf8_lossy(first_line.strip_prefix(BOM).unwrap_or(&first_line));
    let labels = header_cells(header.trim_end_matches(['\r', '\n']), separator)
        .filter(|_| header_line == 1)
        .ok_or_else(|| Error::in_file(path, "the header is not the first line's cells"))?;
    let time_index = time_index_of(path, &labels, options)?;
    let mut table = rows_of(path, options, blocks, (labels, time_index), data_line)?;
    if lone_return.load(std::sync::atomic::Ordering::Relaxed) {
        return Err(Error::in_file(path, "a carriage return within a line"));
    }
    if separator == Separator::Semicolon {
        table.notes.push(SEMICOLON_NOTE.to_string());
    }
    Ok(table)
}

/// The rows of a CSV whose labels (and time column among them) are read, by the block reader.
fn rows_of<R: std::io::Read + Send>(
    path: &Path,
    options: &ReadOptions,
    mut blocks: Blocks<R>,
    (labels, time_index): (Vec<String>, usize),
    first_line: usize,
) -> Result<Table> {
    let format = RowFormat {
        path,
        labels: &labels,
        time_index,
        options,
        fields: Fields::Comma,
    };
    let parsed = blocks.rows(&format, first_line)?;
    table_from_columns(path, labels, time_index, parsed)
}

/// The header line's cells as [`read_whole_csv`] reads them; None where its quotes do not
/// close on the line.
fn header_cells(header: &str, separator: Separator) -> Option<Vec<String>> {
    if header.bytes().filter(|&b| b == b'"').count() % 2 == 1 {
        return None;
    }
    let mut reader = csv_reader(header.as_bytes(), separator);
    let record = reader.byte_records().next()?.ok()?;
    Some(
        record
            .iter()
            .map(|c| String::from_utf8_lossy(c).trim().to_string())
            .collect(),
    )
}

/// The bytes of a CSV read by [`read_labelled`]: a semicolon file's as the comma CSV they
/// stand for (`;` → `,`, `,` → `.`; only its rows are read through this, a label may hold a
/// comma), a comma file's as they are. A carriage return not followed by a line feed ends a
/// record for the csv crate but is blank space to the block reader: `lone_return` records
/// one, and the block reader's table is then not taken.
struct RowBytes<R> {
    inner: R,
    separator: Separator,
    last_was_return: bool,
    lone_return: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl<R: std::io::Read> std::io::Read for RowBytes<R> {
    fn read(&mut self, buffer: &mut [u8]) -> std::io::Result<usize> {
        let read = self.inner.read(buffer)?;
        let bytes = &mut buffer[..read];
        // A return at the end of the last read is lone unless this one starts with a line
        // feed (at the end of the file, nothing does).
        let lone = (self.last_was_return && bytes.first() != Some(&b'\n'))
            || memchr::memchr_iter(b'\r', bytes)
                .any(|k| bytes.get(k + 1).is_some_and(|&b| b != b'\n'));
        if lone {
            self.lone_return
                .store(true, std::sync::atomic::Ordering::Relaxed);
        }
        if read > 0 {
            self.last_was_return = bytes[read - 1] == b'\r';
        }
        if self.separator == Separator::Semicolon {
            for byte in bytes.iter_mut() {
                *byte = match *byte {
                    b',' => b'.',
                    b';' => b',',
                    other => other,
                };
            }
        }
        Ok(read)
    }
}

/// What a semicolon file's table says of how it was read.
const SEMICOLON_NOTE: &str = "cells separated by semicolons, with decimal commas (0,5 = 0.5)";

/// The csv crate's reader as [`read_whole_csv`] uses it.
fn csv_reader(bytes: &[u8], separator: Separator) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .delimiter(match separator {
            Separator::Comma => b',',
            Separator::Semicolon => b';',
        })
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes)
}

/// The UTF-8 byte-order mark some spreadsheets start a file with.
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// How the cells of a file read whole are separated.
#[derive(Clone, Copy, PartialEq, Debug)]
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
    let mut reader = csv_reader(bytes, separator);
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
        table.notes.push(SEMICOLON_NOTE.to_string());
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Quoted-label and semicolon CSVs — as spreadsheets write them, and mutated a byte or
    /// three at a time — read by the block reader give the csv crate's table whenever the
    /// block reader reads them at all (and the csv crate's table or error is what
    /// `read_csv` returns otherwise).
    #[test]
    fn labelled_csvs_read_by_blocks_as_the_csv_crate_reads_them() {
        let rows = |separator: char, decimal: char| -> String {
            (0..40)
                .map(|k| {
                    let t = format!("{}", k as f64 * 0.0005).replace('.', &decimal.to_string());
                    let a = format!("{:e}", (k as f64 * 0.37).sin() * 1e-4)
                        .replace('.', &decimal.to_string());
                    let b =
                        format!("{}", -1.0 / (k as f64 + 3.0)).replace('.', &decimal.to_string());
                    format!("{t}{separator}{a}{separator}{b}\n")
                })
                .collect()
        };
        let bases = [
            format!("\"time\",\"EMG 1\",\"Force, N\"\n{}", rows(',', '.')),
            format!(
                "\"Time (s)\", \"RTIB\" ,\"RGAS\"\r\n{}",
                rows(',', '.').replace('\n', "\r\n")
            ),
            format!("\u{feff}\"time\",\"a\",\"b\"\n{}", rows(',', '.')),
            format!("time;EMG, links;EMG 2\n{}", rows(';', ',')),
            format!(
                "\"Time (s)\";\"EMG 1\";\"EMG 2\"\r\n{}",
                rows(';', ',').replace('\n', "\r\n")
            ),
            format!("time;a;b\n{}", rows(';', '.')),
        ];
        let charset = b"0123456789.,;-+eE \"\r\n\tNa";
        let mut next = crate::text::tests::xorshift(0x2545_f491_4f6c_dd1d);
        let dir = std::env::temp_dir().join(format!("myodyn_labelled_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("table.csv");
        let (mut read_by_blocks, mut cases) = (0, 0);
        for (b, base) in bases.iter().enumerate() {
            for mutant in 0..400 {
                let mut text = base.as_bytes().to_vec();
                if mutant > 0 {
                    let all = 0..text.len();
                    crate::text::tests::mutate(&mut text, all, charset, &mut next);
                }
                std::fs::write(&path, &text).unwrap();
                for allow_gaps in [false, true] {
                    let options = ReadOptions {
                        allow_gaps,
                        ..ReadOptions::default()
                    };
                    let separator = if b < 3 {
                        Separator::Comma
                    } else {
                        Separator::Semicolon
                    };
                    cases += 1;
                    let whole = read_whole_csv(&path, &options, separator);
                    if let Ok(table) = read_labelled(&path, &options, separator) {
                        read_by_blocks += 1;
                        let context = String::from_utf8_lossy(&text);
                        match &whole {
                            Ok(expected) => assert_eq!(&table, expected, "{context}"),
                            Err(e) => {
                                panic!("the csv crate refuses ({e}) what blocks read:\n{context}")
                            }
                        }
                    }
                    if mutant == 0 {
                        assert!(
                            read_labelled(&path, &options, separator).is_ok(),
                            "base {b}"
                        );
                    }
                    // What read_csv returns is the csv crate's, table or error.
                    match (read_csv(&path, &options), whole) {
                        (Ok(a), Ok(b)) => assert_eq!(a, b),
                        (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                        (a, b) => panic!("{a:?} against {b:?}"),
                    }
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
        // Most mutants still read by blocks: the comparison is not vacuous.
        assert!(read_by_blocks * 3 > cases, "{read_by_blocks} of {cases}");
    }
}
