//! What the text formats (OpenSim storage and CSV) share: turning labelled rows of cells into
//! a [`Table`], with errors that name the file, the line and the column.

use crate::error::{Error, Result};
use crate::table::Table;
use std::path::Path;

/// How to read a table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadOptions {
    /// The label of the time column. Default: the first column named `time` (any case).
    pub time_column: Option<String>,
    /// Allow empty or NaN cells (kept as NaN for a later gap policy). Default: an error.
    pub allow_gaps: bool,
}

/// One data row: its 1-based line number in the file and its cells (borrowed from the file's
/// text where the reader can).
pub(crate) struct Row<'a> {
    pub line: usize,
    pub cells: Vec<std::borrow::Cow<'a, str>>,
}

pub(crate) fn build_table(
    path: &Path,
    labels: Vec<String>,
    rows: Vec<Row<'_>>,
    options: &ReadOptions,
) -> Result<Table> {
    if labels.iter().all(|l| l.is_empty()) {
        return Err(Error::in_file(path, "no column labels found"));
    }
    if let Some(i) = labels.iter().position(|l| l.is_empty()) {
        return Err(Error::in_file(
            path,
            format!("column {} has an empty label", i + 1),
        ));
    }
    let time_index = match &options.time_column {
        Some(name) => labels.iter().position(|l| l == name).ok_or_else(|| {
            Error::in_file(
                path,
                format!(
                    "no time column '{name}'; the columns are: {}",
                    labels.join(", ")
                ),
            )
        })?,
        None => labels
            .iter()
            .position(|l| l.eq_ignore_ascii_case("time"))
            .ok_or_else(|| {
                // One label holding separators: the file is delimited by something else than
                // this format expects.
                let hint = match labels.as_slice() {
                    [only] => [',', ';', '\t', '|']
                        .iter()
                        .find(|d| only.contains(**d))
                        .map(|d| {
                            format!(
                                " — the header is one label separated by {:?}: a .sto/.mot is separated by tabs or spaces, a .csv by commas; export the file accordingly or give it the matching extension",
                                d
                            )
                        })
                        .unwrap_or_default(),
                    _ => String::new(),
                };
                Error::in_file(
                    path,
                    format!(
                        "no column named 'time' (name another with the time_column option); the columns are: {}{hint}",
                        labels.join(", ")
                    ),
                )
            })?,
    };
    if rows.is_empty() {
        return Err(Error::in_file(
            path,
            "the file has a header but no data rows",
        ));
    }
    let n_columns = labels.len();
    let mut time = Vec::with_capacity(rows.len());
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(rows.len()); n_columns - 1];
    for row in &rows {
        if row.cells.len() != n_columns {
            return Err(Error::at(
                path,
                format!("line {}", row.line),
                format!(
                    "row has {} values but there are {n_columns} column labels",
                    row.cells.len()
                ),
            ));
        }
        let mut k = 0;
        for (j, cell) in row.cells.iter().enumerate() {
            let is_time = j == time_index;
            let value = parse_cell(cell, options.allow_gaps && !is_time).map_err(|what| {
                Error::at(
                    path,
                    format!("line {}, column '{}'", row.line, labels[j]),
                    what,
                )
            })?;
            if is_time {
                time.push(value);
            } else {
                columns[k].push(value);
                k += 1;
            }
        }
    }
    let time_label = labels[time_index].clone();
    let data_labels: Vec<String> = labels
        .into_iter()
        .enumerate()
        .filter(|&(j, _)| j != time_index)
        .map(|(_, l)| l)
        .collect();
    let mut table = Table::new(time, data_labels, columns).map_err(|e| {
        // Table::new names data rows; translate them into file lines for the user.
        let e = match e
            .location
            .as_deref()
            .and_then(|l| l.strip_prefix("data row "))
        {
            Some(n) => {
                let n: usize = n.parse().unwrap_or(1);
                Error {
                    location: Some(format!("line {}", rows[n - 1].line)),
                    ..e
                }
            }
            None => e,
        };
        e.with_path(path)
    })?;
    table.time_label = time_label;
    table.data_lines = crate::table::FileLines(Some(std::sync::Arc::new(
        rows.iter().map(|r| r.line).collect(),
    )));
    table.source = Some(path.to_path_buf());
    table.name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(table)
}

/// Parse one cell. Empty and NaN cells are gaps; Inf is never accepted.
fn parse_cell(cell: &str, allow_gaps: bool) -> std::result::Result<f64, String> {
    let text = cell.trim();
    if text.is_empty() {
        return if allow_gaps {
            Ok(f64::NAN)
        } else {
            Err(
                "empty cell (gaps are not allowed unless the configuration sets allow_gaps = true)"
                    .into(),
            )
        };
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_nan() => {
            if allow_gaps {
                Ok(f64::NAN)
            } else {
                Err(format!("cell '{text}' is not a number (gaps are not allowed unless the configuration sets allow_gaps = true)"))
            }
        }
        Ok(v) if v.is_infinite() => Err(format!(
            "cell '{text}' is infinite; expected a finite number"
        )),
        Ok(v) => Ok(v),
        Err(_) => Err(format!("cell '{text}' is not a number")),
    }
}

/// Split a line on tabs when it has any (trimming each cell and dropping one empty trailing
/// cell, as OpenSim and CEINMS files end lines with a tab), otherwise on runs of white space.
pub(crate) fn split_fields(line: &str) -> Vec<&str> {
    if line.contains('\t') {
        let mut cells: Vec<&str> = line.split('\t').map(str::trim).collect();
        if cells.len() > 1 && cells.last().is_some_and(|c| c.is_empty()) {
            cells.pop();
        }
        cells
    } else {
        line.split_whitespace().collect()
    }
}

/// The file's text: borrowed when it is valid UTF-8 (the usual case), otherwise with invalid
/// bytes replaced.
pub(crate) fn text_of(bytes: &[u8]) -> std::borrow::Cow<'_, str> {
    match std::str::from_utf8(bytes) {
        Ok(text) => std::borrow::Cow::Borrowed(text),
        Err(_) => String::from_utf8_lossy(bytes),
    }
}
