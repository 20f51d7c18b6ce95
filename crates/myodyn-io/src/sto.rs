//! OpenSim storage files (`.sto`, `.mot`): a header block ending in `endheader`, a label row,
//! then one row per frame, tab- or space-separated.

use crate::blocks::Blocks;
use crate::error::{Error, Result};
use crate::table::Table;
use crate::text::{
    split_fields, table_from_columns, time_index_of, Fields, LineCursor, ReadOptions, RowFormat,
};
use std::fmt::Write as _;
use std::path::Path;

/// What the header block says.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StoHeader {
    pub name: Option<String>,
    pub version: Option<i64>,
    pub n_rows: Option<usize>,
    pub n_columns: Option<usize>,
    pub in_degrees: bool,
    /// Whether an `inDegrees=` line was there (`in_degrees` is otherwise the default).
    pub in_degrees_given: bool,
}

/// Read an OpenSim storage or motion file (a block at a time: its text is never held whole).
pub fn read_sto(path: &Path, options: &ReadOptions) -> Result<Table> {
    read_blocks(path, Blocks::open(path)?, options)
}

/// Parse an OpenSim storage or motion file's text; `path` names it in errors.
pub fn parse_sto(path: &Path, text: &str, options: &ReadOptions) -> Result<Table> {
    read_blocks(
        path,
        Blocks::new(text.as_bytes(), Some(text.len() as u64)),
        options,
    )
}

/// What precedes the data rows: the header block, the labels and the time column among them,
/// and the file line of the first data row.
struct Head {
    header: StoHeader,
    labels: Vec<String>,
    time_index: usize,
    first_line: usize,
}

/// The head of a storage file from its first `text` (whole lines; `at_end` when that is the
/// whole file) and the bytes it takes, or None when it goes on past `text`.
fn head_of(
    path: &Path,
    text: &[u8],
    at_end: bool,
    options: &ReadOptions,
) -> Result<Option<(Head, usize)>> {
    if at_end && text.iter().all(u8::is_ascii_whitespace) {
        return Err(Error::in_file(path, "the file is empty"));
    }
    let mut at = LineCursor::default();
    let (header_lines, end) = at.until(text, |l| l.trim().eq_ignore_ascii_case("endheader"));
    if end.is_none() {
        return if at_end {
            Err(Error::in_file(
                path,
                "no 'endheader' line: an OpenSim .sto/.mot file needs a header block ending in 'endheader'",
            ))
        } else {
            Ok(None)
        };
    }
    let header_lines: Vec<&str> = header_lines.iter().map(|l| l.as_ref()).collect();
    let header = parse_header(path, &header_lines)?;
    let (_, label_line) = at.until(text, |l| !l.trim().is_empty());
    let Some(label_line) = label_line else {
        return if at_end {
            Err(Error::in_file(
                path,
                "nothing after 'endheader': expected a column-label row starting with 'time'",
            ))
        } else {
            Ok(None)
        };
    };
    let labels: Vec<String> = split_fields(&label_line)
        .into_iter()
        .map(str::to_string)
        .collect();
    let time_index = time_index_of(path, &labels, options)?;
    Ok(Some((
        Head {
            header,
            labels,
            time_index,
            first_line: at.line + 1,
        },
        at.offset,
    )))
}

fn read_blocks(
    path: &Path,
    mut blocks: Blocks<impl std::io::Read + Send>,
    options: &ReadOptions,
) -> Result<Table> {
    let Head {
        header,
        labels,
        time_index,
        first_line,
    } = blocks.head(path, |text, at_end| head_of(path, text, at_end, options))?;
    blocks.rows_said(header.n_rows);
    let parsed = blocks.rows(
        &RowFormat {
            path,
            labels: &labels,
            time_index,
            options,
            fields: Fields::Storage,
        },
        first_line,
    )?;
    let n_labels = labels.len();
    let mut table = table_from_columns(path, labels, time_index, parsed)?;
    if let Some(n_rows) = header.n_rows {
        if n_rows != table.n_rows() {
            return Err(Error::in_file(
                path,
                format!(
                    "the header says nRows={n_rows} but {} data rows follow (truncated file?)",
                    table.n_rows()
                ),
            ));
        }
    }
    if let Some(n_columns) = header.n_columns {
        if n_columns != n_labels {
            // Real OpenSim outputs carry wrong nColumns (e.g. Moco's coordinates.sto); the label
            // row is what the data follows, so trust it and say so.
            table.notes.push(format!(
                "header says nColumns={n_columns} but the label row has {n_labels} labels; the labels were used"
            ));
        }
    }
    if let Some(name) = header.name {
        table.name = name;
    }
    table.in_degrees = header.in_degrees;
    let motion = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mot"));
    if motion && header.version.is_none() && !header.in_degrees_given {
        // OpenSim's Storage reads a motion file of the old format (no version= line) without
        // inDegrees as degrees ("Old version storage/motion file encountered .. assuming
        // rotations in Degrees"; a .sto so is radians): SIMM-era IK output.
        table.in_degrees = true;
        table.notes.push(
            "no version= and no inDegrees= line (an old-format motion file): its angles are read in degrees, as OpenSim reads them".to_string(),
        );
    }
    Ok(table)
}

fn parse_header(path: &Path, lines: &[&str]) -> Result<StoHeader> {
    let mut header = StoHeader::default();
    for (i, raw) in lines.iter().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            if i == 0 {
                header.name = Some(line.to_string());
            }
            continue;
        };
        let key = key.trim();
        let value = value.trim();
        let bad = |what: &str| {
            Error::at(
                path,
                format!("line {}", i + 1),
                format!("header value '{line}': {what}"),
            )
        };
        match key.to_ascii_lowercase().as_str() {
            "version" => {
                header.version = Some(value.parse().map_err(|_| bad("expected an integer"))?)
            }
            "nrows" | "datarows" => {
                header.n_rows = Some(value.parse().map_err(|_| bad("expected a row count"))?)
            }
            "ncolumns" | "datacolumns" => {
                header.n_columns = Some(value.parse().map_err(|_| bad("expected a column count"))?)
            }
            "indegrees" => {
                header.in_degrees_given = true;
                header.in_degrees = match value.to_ascii_lowercase().as_str() {
                    "yes" | "true" => true,
                    "no" | "false" => false,
                    _ => return Err(bad("expected yes or no")),
                }
            }
            _ => {} // free text such as "Units are S.I. units (second, meters, Newtons, ...)"
        }
    }
    Ok(header)
}

/// Render a table as an OpenSim 4 storage file.
pub fn format_sto(table: &Table) -> Result<String> {
    let mut out = sto_header(table);
    write_rows(table, '\t', &mut out)?;
    Ok(out)
}

/// The storage header and column labels of `table`.
fn sto_header(table: &Table) -> String {
    let mut out = String::new();
    let name = if table.name.is_empty() {
        "myodyn"
    } else {
        table.name.as_str()
    };
    let _ = writeln!(out, "{name}");
    let _ = writeln!(out, "version=1");
    let _ = writeln!(out, "nRows={}", table.n_rows());
    let _ = writeln!(out, "nColumns={}", table.n_columns() + 1);
    let _ = writeln!(
        out,
        "inDegrees={}",
        if table.in_degrees { "yes" } else { "no" }
    );
    let _ = writeln!(out, "endheader");
    out.push_str("time");
    for label in table.labels() {
        out.push('\t');
        out.push_str(label);
    }
    out.push('\n');
    out
}

/// Write every row as `time<sep>v1<sep>v2...`, refusing non-finite values so that no NaN
/// ever reaches an output file.
pub(crate) fn write_rows(table: &Table, separator: char, out: &mut String) -> Result<()> {
    assert!(separator.is_ascii(), "a separator of one byte");
    // SAFETY: only ASCII (digits, '.', '-', 'e', the separator, '\n') is appended.
    write_row_range(table, separator as u8, 0..table.n_rows(), unsafe {
        out.as_mut_vec()
    })
}

/// Rows in batches this long are formatted and written two batches at a time (the text of
/// 4096 rows in memory, as when one batch of 4096 was written at a time).
const ROWS_PER_BATCH: usize = 2048;

/// Write `header` and then every row of `table` into `file`, a batch of rows at a time: the
/// text of a large table is never held whole. Two batches are formatted at once, on two
/// threads where there are, then written in order.
pub(crate) fn stream_rows(
    path: &Path,
    header: &str,
    table: &Table,
    separator: char,
    file: &mut impl std::io::Write,
) -> Result<()> {
    assert!(separator.is_ascii(), "a separator of one byte");
    let io = |e: std::io::Error| Error::io(path, &e);
    file.write_all(header.as_bytes()).map_err(io)?;
    let (mut first, mut second) = (Vec::new(), Vec::new());
    let rows = table.n_rows();
    let mut start = 0;
    while start < rows {
        let middle = (start + ROWS_PER_BATCH).min(rows);
        let end = (middle + ROWS_PER_BATCH).min(rows);
        first.clear();
        second.clear();
        let (written_first, written_second) = rayon::join(
            || write_row_range(table, separator as u8, start..middle, &mut first),
            || write_row_range(table, separator as u8, middle..end, &mut second),
        );
        // The earlier row's refusal is the one reported, as when written one after the other.
        written_first
            .and(written_second)
            .map_err(|e| e.with_path(path))?;
        file.write_all(&first).map_err(io)?;
        file.write_all(&second).map_err(io)?;
        start = end;
    }
    Ok(())
}

/// [`write_rows`] for the rows `rows`, appended to `out` a whole row at a time.
fn write_row_range(
    table: &Table,
    separator: u8,
    rows: std::ops::Range<usize>,
    out: &mut Vec<u8>,
) -> Result<()> {
    // Shortest round-trip digits (Ryū), as `{:?}` writes them, at several times its speed,
    // written straight into the text: at most 24 bytes a number, and a separator or line end.
    const MOST_BYTES: usize = 25;
    let row_bytes = MOST_BYTES * (table.labels().len() + 1);
    // Once for the whole range rather than doubling as it fills.
    out.reserve(row_bytes * rows.len());
    for i in rows {
        let t = table.time()[i];
        if !t.is_finite() {
            return Err(Error::new(format!(
                "refusing to write time {t} (row {})",
                i + 1
            )));
        }
        out.reserve(row_bytes);
        // SAFETY: `row_bytes` spare bytes were reserved just above and the row takes at most
        // that many (MOST_BYTES per number with its separator or line end); they are
        // initialised before the length covers them (a refused row is never covered).
        unsafe {
            let start = out.as_mut_ptr().add(out.len());
            let mut end = start.add(ryu::raw::format64(t, start));
            for (label, column) in table.labels().iter().zip(table.columns()) {
                let v = column[i];
                if !v.is_finite() {
                    return Err(Error::new(format!(
                        "refusing to write {v} in column '{label}' at t = {t} s (row {})",
                        i + 1
                    )));
                }
                *end = separator;
                end = end.add(1);
                end = end.add(ryu::raw::format64(v, end));
            }
            *end = b'\n';
            end = end.add(1);
            out.set_len(out.len() + end.offset_from(start) as usize);
        }
    }
    Ok(())
}

/// Write a table as OpenSim storage, atomically.
pub fn write_sto(path: &Path, table: &Table) -> Result<()> {
    let header = sto_header(table);
    crate::atomic::write_atomic_with(path, |file| stream_rows(path, &header, table, '\t', file))
}
