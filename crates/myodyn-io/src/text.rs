//! What the text formats (OpenSim storage and CSV) share: turning labelled rows of cells into
//! a [`Table`], with errors that name the file, the line and the column.

use crate::cells::FastRows;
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

/// Group names written once over the first of their columns (Nexus's devices, Discover's
/// sensors), carried to each of `columns`; "" before the first name.
pub(crate) fn carried_forward(
    written: &[&str],
    columns: impl Iterator<Item = usize>,
) -> Vec<String> {
    let mut current = String::new();
    columns
        .map(|k| {
            if let Some(name) = written.get(k).filter(|n| !n.is_empty()) {
                current = name.to_string();
            }
            current.clone()
        })
        .collect()
}

/// Channel names as an export's table takes them: a name several channels share is
/// `<group><separator><name>` (two plates' `Fx`, every sensor's `EMG 1`); the others stay.
/// Also the index of a name that is still repeated (two channels of one group), if any.
pub(crate) fn qualified_names(
    names: &[String],
    groups: &[String],
    separator: &str,
) -> (Vec<String>, Option<usize>) {
    let qualified: Vec<String> = names
        .iter()
        .zip(groups)
        .map(|(name, group)| {
            let shared = names.iter().filter(|n| *n == name).count() > 1;
            if shared && !group.is_empty() {
                format!("{group}{separator}{name}")
            } else {
                name.clone()
            }
        })
        .collect();
    let repeated = (0..qualified.len()).find(|&k| qualified[..k].contains(&qualified[k]));
    (qualified, repeated)
}

/// A sampling rate written in a header (`1259.2593`, `1080`, `2148.1481 Hz`): a positive
/// finite number of Hz, or `None`.
pub(crate) fn rate_hz(cell: &str) -> Option<f64> {
    cell.trim()
        .trim_end_matches("Hz")
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|r| r.is_finite() && *r > 0.0)
}

/// Text as UTF-8, or as Latin-1 where it is not UTF-8 (C3D parameters and Windows exports
/// carry `°` as the byte 0xB0): borrowed where it is UTF-8 (a file's text is not copied).
pub(crate) fn utf8_or_latin1(bytes: &[u8]) -> std::borrow::Cow<'_, str> {
    match std::str::from_utf8(bytes) {
        Ok(text) => std::borrow::Cow::Borrowed(text),
        Err(_) => std::borrow::Cow::Owned(bytes.iter().map(|&b| char::from(b)).collect()),
    }
}

/// The lines of `text` as `str::lines` gives them (split at `\n`, a `\r` before it left
/// out), found by `memchr`: several times faster on a file of long lines.
pub(crate) fn lines(text: &str) -> Lines<'_> {
    Lines {
        text,
        ends: memchr::memchr_iter(b'\n', text.as_bytes()),
        start: 0,
    }
}

/// The iterator of [`lines`].
pub(crate) struct Lines<'a> {
    text: &'a str,
    ends: memchr::Memchr<'a>,
    start: usize,
}

impl<'a> Iterator for Lines<'a> {
    type Item = &'a str;

    fn next(&mut self) -> Option<&'a str> {
        let line = match self.ends.next() {
            Some(end) => {
                let line = &self.text[self.start..end];
                self.start = end + 1;
                line.strip_suffix('\r').unwrap_or(line)
            }
            // The last line has no line end; a text ending with one has no line after it.
            None if self.start < self.text.len() => {
                let line = &self.text[self.start..];
                self.start = self.text.len();
                line
            }
            None => return None,
        };
        Some(line)
    }
}

/// One data row: its 1-based line number in the file and its cells (borrowed from the file's
/// text where the reader can).
pub(crate) struct Row<'a> {
    pub line: usize,
    pub cells: Vec<std::borrow::Cow<'a, str>>,
}

/// The labels checked (none empty) and the index of the time column among them.
pub(crate) fn time_index_of(
    path: &Path,
    labels: &[String],
    options: &ReadOptions,
) -> Result<usize> {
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
            .or_else(|| labels.iter().position(|l| seconds_per_unit(l).is_some()))
            .ok_or_else(|| {
                // One label holding separators: the file is delimited by something else than
                // this format expects.
                let hint = match labels {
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
    Ok(time_index)
}

/// Seconds per unit of a time column labelled with its unit, as spreadsheets and acquisition
/// software export them: `Time (s)`, `time[s]`, `Time_s`, `TIME (ms)`, `time_ms` — `None`
/// for any other label.
pub(crate) fn seconds_per_unit(label: &str) -> Option<f64> {
    let lower = label.trim().to_ascii_lowercase();
    let rest = lower.strip_prefix("time")?;
    let rest = rest.trim_start_matches([' ', '_', '-']);
    let unit = match rest.strip_prefix(['(', '[']) {
        Some(inner) => inner.strip_suffix([')', ']'])?.trim(),
        None => rest,
    };
    match unit {
        "s" | "sec" | "secs" | "second" | "seconds" => Some(1.0),
        "ms" | "msec" | "millisecond" | "milliseconds" => Some(1e-3),
        _ => None,
    }
}

/// A table from rows of cells (the quoted-CSV reader's): each cell parsed, then as
/// [`table_from_columns`].
pub(crate) fn build_table(
    path: &Path,
    labels: Vec<String>,
    rows: Vec<Row<'_>>,
    options: &ReadOptions,
) -> Result<Table> {
    let time_index = time_index_of(path, &labels, options)?;
    let n_columns = labels.len();
    let mut parsed = Columns::new(n_columns);
    parsed.reserve(rows.len());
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
        for (j, cell) in row.cells.iter().enumerate() {
            let value =
                parse_cell(cell, options.allow_gaps && j != time_index).map_err(|what| {
                    Error::at(
                        path,
                        format!("line {}, column '{}'", row.line, labels[j]),
                        what,
                    )
                })?;
            parsed.values[j].push(value);
        }
        parsed.lines.push(row.line);
    }
    table_from_columns(path, labels, time_index, parsed)
}

/// Where a reader is in a file's text: the byte offset after the lines consumed and the number
/// of the last one (1-based).
#[derive(Debug, Default)]
pub(crate) struct LineCursor {
    pub offset: usize,
    pub line: usize,
}

impl LineCursor {
    /// Consume lines up to and including the first for which `stop` holds (line ends removed,
    /// invalid UTF-8 replaced): the lines before it and that line, or every remaining line
    /// and None.
    pub fn until<'a>(
        &mut self,
        text: &'a [u8],
        stop: impl Fn(&str) -> bool,
    ) -> (
        Vec<std::borrow::Cow<'a, str>>,
        Option<std::borrow::Cow<'a, str>>,
    ) {
        let mut before = Vec::new();
        for raw in text[self.offset..].split_inclusive(|b| *b == b'\n') {
            self.line += 1;
            self.offset += raw.len();
            let line = String::from_utf8_lossy(without_line_end(raw));
            if stop(&line) {
                return (before, Some(line));
            }
            before.push(line);
        }
        (before, None)
    }
}

/// A line without the `\n` and `\r` that end it.
fn without_line_end(mut line: &[u8]) -> &[u8] {
    while let [rest @ .., b'\n' | b'\r'] = line {
        line = rest;
    }
    line
}

/// How a data line splits into cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Fields {
    /// OpenSim storage: tabs when the line has any (one empty trailing cell dropped), otherwise
    /// runs of white space.
    Storage,
    /// CSV without quoting: commas, each cell trimmed.
    Comma,
}

/// Data rows parsed straight into columns: the file line of each row, and each label's
/// values in label order (the time column included).
#[derive(Debug)]
pub(crate) struct Columns {
    pub lines: Vec<usize>,
    pub values: Vec<Vec<f64>>,
    /// Times the columns had to grow past their sizing (tests).
    #[cfg(test)]
    pub grown: usize,
}

impl Columns {
    pub fn new(n_columns: usize) -> Columns {
        Columns {
            lines: Vec::new(),
            values: vec![Vec::new(); n_columns],
            #[cfg(test)]
            grown: 0,
        }
    }

    pub fn reserve(&mut self, rows: usize) {
        self.lines.reserve(rows);
        self.values.iter_mut().for_each(|v| v.reserve(rows));
    }

    pub fn shrink_to_fit(&mut self) {
        self.lines.shrink_to_fit();
        self.values.iter_mut().for_each(Vec::shrink_to_fit);
    }

    /// Rows written in place after those held: part k (its state `parts[k].1`) gets a
    /// window of `parts[k].0` rows, side by side in file order, and `parse` fills them (in
    /// parallel where there are several); then the parts' rows are closed up in order (a part
    /// may write fewer rows than its window holds: blank lines). Each part's result.
    pub fn fill<S: Send, T: Send>(
        &mut self,
        parts: Vec<(usize, S)>,
        parse: impl Fn(S, &mut Window) -> T + Sync,
    ) -> Vec<T> {
        let held = self.lines.len();
        let total: usize = parts.iter().map(|(rows, _)| rows).sum();
        // Past the columns' sizing (a file whose first rows were longer than the rest): an
        // eighth more at a time rather than double, a copy of every column and twice its
        // memory. (No-ops where there is room.)
        let more = total.max(held / 8);
        if self.lines.capacity() - held < total {
            self.lines.reserve_exact(more);
            #[cfg(test)]
            {
                self.grown += 1;
            }
        }
        for column in &mut self.values {
            if column.capacity() - held < total {
                column.reserve_exact(more);
            }
        }
        let mut windows = Vec::with_capacity(parts.len());
        let mut states = Vec::with_capacity(parts.len());
        let mut offset = held;
        for (capacity, state) in parts {
            // SAFETY: `offset + capacity` is within the capacity reserved just above, and the
            // windows do not overlap.
            windows.push(unsafe {
                Window {
                    lines: self.lines.as_mut_ptr().add(offset),
                    values: self
                        .values
                        .iter_mut()
                        .map(|v| v.as_mut_ptr().add(offset))
                        .collect(),
                    start: offset,
                    len: 0,
                    capacity,
                }
            });
            states.push(state);
            offset += capacity;
        }
        let results: Vec<T> = if windows.len() == 1 {
            let state = states.pop().expect("one part");
            vec![parse(state, &mut windows[0])]
        } else {
            use rayon::prelude::*;
            windows
                .par_iter_mut()
                .zip(states)
                .map(|(window, state)| parse(state, window))
                .collect()
        };
        let mut end = held;
        for window in &windows {
            if window.start != end {
                // SAFETY: rows start..start + len were written, and end <= start.
                unsafe {
                    let lines = self.lines.as_mut_ptr();
                    std::ptr::copy(lines.add(window.start), lines.add(end), window.len);
                    for column in &mut self.values {
                        let values = column.as_mut_ptr();
                        std::ptr::copy(values.add(window.start), values.add(end), window.len);
                    }
                }
            }
            end += window.len;
        }
        // SAFETY: rows held..end of every column are written (the parts' rows closed up).
        unsafe {
            self.lines.set_len(end);
            self.values.iter_mut().for_each(|v| v.set_len(end));
        }
        results
    }
}

/// Room for one part's rows in columns sized beforehand ([`Columns::fill`]): `capacity`
/// rows from row `start`, written in place (the line number, each label's value).
pub(crate) struct Window {
    lines: *mut usize,
    values: Vec<*mut f64>,
    start: usize,
    /// Rows written.
    len: usize,
    capacity: usize,
}

// SAFETY: a window's rows are its own: no other window, and nothing else while it is filled,
// reaches them.
unsafe impl Send for Window {}

impl Window {
    /// Rows it has room for after those.
    pub fn room(&self) -> usize {
        self.capacity - self.len
    }

    /// Where the next row's line number and values go.
    pub fn next_slots(&self) -> (*mut usize, impl Iterator<Item = *mut f64> + '_) {
        // SAFETY: within the window, or at its end (where nothing is written: no room).
        unsafe {
            (
                self.lines.add(self.len),
                self.values.iter().map(|v| v.add(self.len)),
            )
        }
    }

    /// Count `rows` rows written from [`Window::next_slots`] on.
    ///
    /// # Safety
    /// They were written, every value and the line, and there was room for them.
    pub unsafe fn wrote(&mut self, rows: usize) {
        debug_assert!(rows <= self.room());
        self.len += rows;
    }

    /// Value `column` of the next row (the row counts once [`Window::end_row`] is called).
    fn set(&mut self, column: usize, value: f64) {
        assert!(self.len < self.capacity && column < self.values.len());
        // SAFETY: within the window, checked just above.
        unsafe { self.values[column].add(self.len).write(value) };
    }

    /// The next row is complete: its line number.
    fn end_row(&mut self, line: usize) {
        assert!(self.len < self.capacity);
        // SAFETY: within the window, checked just above; its values were set.
        unsafe { self.lines.add(self.len).write(line) };
        self.len += 1;
    }
}

/// What the data rows are read with: the file (for errors), the labels, the time column and
/// how cells split.
pub(crate) struct RowFormat<'a> {
    pub path: &'a Path,
    pub labels: &'a [String],
    pub time_index: usize,
    pub options: &'a ReadOptions,
    pub fields: Fields,
}

/// Blocks above this size are parsed in parallel chunks of whole lines.
const PARALLEL_FROM_BYTES: usize = 1 << 18;

/// Chunks a block is cut into per thread: more than one, so that a thread that finishes its
/// chunk early (the other reading the next block meanwhile) takes another instead of waiting.
const CHUNKS_PER_THREAD: usize = 4;

/// Parse the data rows of `block` (whole lines; its first line is file line `first_line`),
/// appending them to `out`: the number of newlines in the block. Blank lines are skipped; a
/// row with another number of cells than the labels, or a cell that is not a number, is an
/// error naming the line and the column (the first in the file where there are several). A
/// large block is cut at line ends into chunks, a few per thread, parsed in parallel, each
/// straight into its place in `out` (rows come from lines, so a chunk's lines are room
/// enough); the result is the same as in one piece.
pub(crate) fn parse_block(
    format: &RowFormat<'_>,
    block: &[u8],
    first_line: usize,
    out: &mut Columns,
) -> Result<usize> {
    let threads = rayon::current_num_threads().min(16);
    // Lines of a chunk: its newlines, and a last line without one.
    let lines_of = |chunk: &[u8], newlines: usize| newlines + usize::from(!chunk.ends_with(b"\n"));
    if block.len() < PARALLEL_FROM_BYTES || threads < 2 {
        let (fast, newlines) = prepare_chunk(format, block);
        let parts = vec![(lines_of(block, newlines), fast)];
        let mut results = out.fill(parts, |fast, window| {
            parse_chunk(format, block, first_line, window, fast)
        });
        results.pop().expect("one part")?;
        return Ok(newlines);
    }
    // Chunk boundaries just after a newline.
    let pieces = threads * CHUNKS_PER_THREAD;
    let mut bounds = vec![0];
    for k in 1..pieces {
        let mut at = k * block.len() / pieces;
        while at < block.len() && block[at - 1] != b'\n' {
            at += 1;
        }
        if at > *bounds.last().expect("starts with 0") && at < block.len() {
            bounds.push(at);
        }
    }
    bounds.push(block.len());
    let chunks: Vec<&[u8]> = bounds.windows(2).map(|w| &block[w[0]..w[1]]).collect();
    use rayon::prelude::*;
    let prepared: Vec<_> = chunks
        .par_iter()
        .map(|c| prepare_chunk(format, c))
        .collect();
    // Each chunk's first line number, and its room.
    let mut parts = Vec::with_capacity(chunks.len());
    let mut line = first_line;
    for (chunk, (fast, newlines)) in chunks.iter().zip(prepared) {
        parts.push((lines_of(chunk, newlines), (*chunk, line, fast)));
        line += newlines;
    }
    let results = out.fill(parts, |(chunk, start, fast), window| {
        parse_chunk(format, chunk, start, window, fast)
    });
    // The first error in the file.
    results.into_iter().collect::<Result<Vec<()>>>()?;
    Ok(line - first_line)
}

/// The vector reader of a chunk of whole lines, where the processor has one, and the chunk's
/// count of line ends (which that reader's first pass has found already).
fn prepare_chunk<'a>(format: &RowFormat<'_>, text: &'a [u8]) -> (Option<FastRows<'a>>, usize) {
    // A .sto/.mot's rows are split on tabs where they have any, else on runs of white space
    // (as in `parse_chunk`): the chunk's first line decides which the vector reader takes;
    // rows of the other kind are left to the row-by-row reader.
    let first_line = &text[..memchr::memchr(b'\n', text).unwrap_or(text.len())];
    let separator = match format.fields {
        Fields::Comma => b',',
        Fields::Storage if memchr::memchr(b'\t', first_line).is_some() => b'\t',
        Fields::Storage => b' ',
    };
    let gaps = format.options.allow_gaps.then_some(format.time_index);
    let fast = FastRows::new(text, separator, format.labels.len(), gaps);
    let newlines = match &fast {
        Some(fast) => fast.line_count(),
        None => memchr::memchr_iter(b'\n', text).count(),
    };
    (fast, newlines)
}

/// Parse the rows of `text` (whole lines, the first numbered `first_line`) into `out`: those
/// of plain numbers by `fast` (from [`prepare_chunk`]) where there is one, the others row by
/// row here.
fn parse_chunk(
    format: &RowFormat<'_>,
    text: &[u8],
    first_line: usize,
    out: &mut Window,
    mut fast: Option<FastRows<'_>>,
) -> Result<()> {
    let RowFormat {
        path,
        labels,
        time_index,
        options,
        fields,
    } = *format;
    let n = labels.len();
    let mut row = vec![0.0; n];
    let mut start = 0;
    let mut line_number = first_line;
    // Rows of plain numbers many cells at a time where the processor allows; the loop below
    // reads each row that reader stops at, and it goes on from the next.
    while start <= text.len() {
        if let Some(fast) = fast.as_mut() {
            (start, line_number) = fast.read(start, line_number, out);
        }
        // The line from `start` (its `\n` not included), and where the next one starts.
        let (raw, next) = match memchr::memchr(b'\n', &text[start..]) {
            Some(k) => (&text[start..start + k], start + k + 1),
            None => (&text[start..], text.len() + 1),
        };
        // The rest of the text from this line on: the row scanner may read past a number
        // into the bytes after it, which end it (a separator, `\r`, `\n`).
        let tail = &text[start..];
        let this_line = line_number;
        start = next;
        line_number += 1;
        let line = raw.strip_suffix(b"\r").unwrap_or(raw);
        let separator = match fields {
            Fields::Comma => b',',
            Fields::Storage if memchr::memchr(b'\t', line).is_some() => b'\t',
            Fields::Storage => b' ',
        };
        if line
            .iter()
            .all(|b| b.is_ascii_whitespace() || (separator == b',' && *b == b','))
        {
            // Blank, or a CSV row of empty cells (",,,", as spreadsheets export): no sample.
            continue;
        }
        // OpenSim and CEINMS end lines with a tab: one empty trailing cell is not a cell.
        let line = match separator {
            b'\t' => match line.iter().rposition(|b| *b == b'\t') {
                Some(last) if line[last + 1..].iter().all(|b| b.is_ascii_whitespace()) => {
                    &line[..last]
                }
                _ => line,
            },
            _ => line,
        };
        if fast_row(tail, line.len(), separator, &mut row).is_some() {
            for (column, &value) in row.iter().enumerate() {
                out.set(column, value);
            }
            out.end_row(this_line);
            continue;
        }
        let line_number = this_line;
        let mut count = 0;
        let mut store = |cell: &[u8], out: &mut Window| -> Result<()> {
            if count < n {
                let value = match fast_number(cell) {
                    Some(v) => v,
                    None => parse_cell(
                        &String::from_utf8_lossy(cell),
                        options.allow_gaps && count != time_index,
                    )
                    .map_err(|what| {
                        Error::at(
                            path,
                            format!("line {line_number}, column '{}'", labels[count]),
                            what,
                        )
                    })?,
                };
                out.set(count, value);
            }
            count += 1;
            Ok(())
        };
        if separator == b' ' {
            for cell in line
                .split(|b| b.is_ascii_whitespace())
                .filter(|c| !c.is_empty())
            {
                store(cell, out)?;
            }
        } else {
            for cell in line.split(|b| *b == separator) {
                store(cell.trim_ascii(), out)?;
            }
        }
        if count != n {
            return Err(Error::at(
                path,
                format!("line {line_number}"),
                format!("row has {count} values but there are {n} column labels"),
            ));
        }
        out.end_row(line_number);
    }
    Ok(())
}

/// Exact powers of ten up to 10^22 (each is an f64 exactly).
pub(crate) const POWERS_OF_TEN: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A plain decimal number (`-1.234e-05`, `0.5`, `12`): by Clinger's fast path where it is
/// exact — at most 2^53 as a significand and a power of ten up to 10^22, so one correctly
/// rounded multiplication or division gives the same f64 as `str::parse` — otherwise by
/// `str::parse` on its bytes; `None` for anything else (NaN, infinite, text, a malformed
/// exponent), which the full parser then reads and reports.
fn fast_number(cell: &[u8]) -> Option<f64> {
    match fast_prefix(cell) {
        Some((value, used)) if used == cell.len() => Some(value),
        _ => None,
    }
}

/// The number eight decimal digits spell, one digit value (0–9) per byte of `digits`
/// (little-endian, the first digit in the low byte): pairs, then quadruples, then the eight
/// combined by multiplications (SWAR).
#[inline(always)]
fn value_of_digit_bytes(digits: u64) -> u64 {
    // Each byte pair → 10·first + second, in the low byte of each pair.
    let pairs = digits.wrapping_mul(10).wrapping_add(digits >> 8);
    let low = pairs & 0x0000_00FF_0000_00FF;
    let high = (pairs >> 16) & 0x0000_00FF_0000_00FF;
    // 100 + 10^6·2^32 and 1 + 10^4·2^32: the four pairs weighed 10^6, 10^4, 10^2, 1.
    (low.wrapping_mul(100 + (1_000_000 << 32)) + high.wrapping_mul(1 + (10_000 << 32))) >> 32
}

/// 10^k for the eight-digit runs of [`leading_digits`].
const POWERS_OF_TEN_U64: [u64; 9] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
];

/// The value and the count of the ASCII digits that start `bytes`, at most eight. Where eight
/// bytes are there to read they are read as one word, without a branch per digit: the first
/// byte that is not a digit ends the run, and the run is shifted to the word's top so that
/// the bytes below it count as leading zeros.
#[inline(always)]
fn leading_digits(bytes: &[u8]) -> (u64, usize) {
    let Some(chunk) = bytes.get(..8) else {
        let mut value = 0;
        let mut count = 0;
        while count < bytes.len() && bytes[count].is_ascii_digit() {
            value = value * 10 + u64::from(bytes[count] - b'0');
            count += 1;
        }
        return (value, count);
    };
    let word = u64::from_le_bytes(chunk.try_into().expect("eight bytes"));
    // Digits become their values 0–9; any other byte becomes 0x0A or more.
    let values = word ^ 0x3030_3030_3030_3030;
    // A byte's high bit, set where its value is 10 or more (the mask keeps the sum in its byte).
    let not_digit = ((values & 0x7F7F_7F7F_7F7F_7F7F).wrapping_add(0x7676_7676_7676_7676) | values)
        & 0x8080_8080_8080_8080;
    let count = (not_digit.trailing_zeros() / 8) as usize;
    if count == 0 {
        return (0, 0);
    }
    (value_of_digit_bytes(values << (8 * (8 - count))), count)
}

/// A run of digits from `bytes[at..]` appended to `significand` (wrapping: a run too long to
/// be exact is refused by its caller by its count): the new significand and the end of the run.
#[inline(always)]
pub(crate) fn digit_run(bytes: &[u8], mut at: usize, mut significand: u64) -> (u64, usize) {
    loop {
        let (value, count) = leading_digits(&bytes[at..]);
        significand = significand
            .wrapping_mul(POWERS_OF_TEN_U64[count])
            .wrapping_add(value);
        at += count;
        if count < 8 {
            return (significand, at);
        }
    }
}

/// [`fast_number`] of the number that starts `bytes`, and how many bytes it took: the row
/// scanner reads a cell's digits in the same pass that finds where the cell ends. Bytes after
/// the number may follow (the rest of the row, the next line): the number ends at the first
/// byte that cannot continue it.
#[inline]
fn fast_prefix(bytes: &[u8]) -> Option<(f64, usize)> {
    let first = *bytes.first()?;
    let negative = first == b'-';
    let sign_length = usize::from(negative || first == b'+');
    let rest = &bytes[sign_length..];
    // Up to 19 digits (leading zeros included) cannot overflow u64; more fall through to the
    // full parser.
    // The integer part is short (one digit, as usual) one at a time; the fraction's digits a
    // word at a time. Leading zeros (`0.000123…`, as shortest round-trip writers print small
    // numbers) are not significant digits: they move the exponent only.
    let mut significand: u64 = 0;
    let mut i = 0;
    let mut leading_zeros = 0;
    while i < rest.len() && rest[i] == b'0' {
        i += 1;
        leading_zeros += 1;
    }
    while i < rest.len() && rest[i].is_ascii_digit() {
        significand = significand
            .wrapping_mul(10)
            .wrapping_add(u64::from(rest[i] - b'0'));
        i += 1;
    }
    let mut digits = i;
    let mut exponent: i64 = 0;
    if rest.get(i) == Some(&b'.') {
        let fraction = i + 1;
        let mut at = fraction;
        if i == leading_zeros {
            while at < rest.len() && rest[at] == b'0' {
                at += 1;
                leading_zeros += 1;
            }
        }
        (significand, i) = digit_run(rest, at, significand);
        exponent = -((i - fraction) as i64);
        digits += i - fraction;
    }
    if digits == 0 {
        return None;
    }
    if rest.get(i).is_some_and(|c| c | 0x20 == b'e') {
        i += 1;
        let sign = match rest.get(i) {
            Some(b'-') => -1,
            _ => 1,
        };
        i += usize::from(matches!(rest.get(i), Some(b'-' | b'+')));
        let (e, exponent_digits) = leading_digits(&rest[i..]);
        if exponent_digits == 0 || exponent_digits > 4 {
            return None;
        }
        i += exponent_digits;
        exponent += sign * e as i64;
    }
    let used = sign_length + i;
    let fits = digits - leading_zeros <= 19 && (-22..=22).contains(&exponent);
    let magnitude = if fits && significand == 0 {
        0.0
    } else if fits && significand <= (1u64 << 53) && exponent >= 0 {
        significand as f64 * POWERS_OF_TEN[exponent as usize]
    } else if fits && significand <= (1u64 << 53) {
        significand as f64 / POWERS_OF_TEN[(-exponent) as usize]
    } else if let Some(nearest) = fits
        .then(|| nearest_f64(significand, exponent as i32))
        .flatten()
    {
        nearest
    } else {
        // A valid decimal beyond both: the standard library's correctly rounded parser, on the
        // number's own bytes (ASCII, so valid UTF-8). Infinite is left to the full path's
        // error.
        let value: f64 = std::str::from_utf8(&bytes[..used]).ok()?.parse().ok()?;
        return value.is_finite().then_some((value, used));
    };
    Some((if negative { -magnitude } else { magnitude }, used))
}

/// 5^k for k ≤ 22 (each below 2^52).
const POWERS_OF_FIVE: [u64; 23] = {
    let mut powers = [1u64; 23];
    let mut k = 1;
    while k < 23 {
        powers[k] = powers[k - 1] * 5;
        k += 1;
    }
    powers
};

/// The f64 nearest to w·10^q (ties to even) for a significand past Clinger's fast path
/// (2^53 < w < 2^64: the 17 significant digits shortest round-trip writers print) and
/// |q| ≤ 22; None where this does not decide (the caller then asks `str::parse`). A candidate
/// from floating point (within an ulp or two), checked and moved an ulp at a time in exact
/// integer arithmetic: x = m·2^e is the nearest iff w·10^q lies within half an ulp of it,
/// between (2m − 1)·2^(e−1) and (2m + 1)·2^(e−1) — compared as w·5^max(q,0) against
/// (2m ± 1)·5^max(−q,0)·2^(e−1−q), all in u128.
fn nearest_f64(w: u64, q: i32) -> Option<f64> {
    let five = u128::from(POWERS_OF_FIVE[q.unsigned_abs() as usize]);
    let mut x = if q >= 0 {
        w as f64 * POWERS_OF_TEN[q as usize]
    } else {
        w as f64 / POWERS_OF_TEN[(-q) as usize]
    };
    for _ in 0..4 {
        let bits = x.to_bits();
        let biased = ((bits >> 52) & 0x7FF) as i32;
        let m = u128::from((bits & ((1 << 52) - 1)) | (1 << 52));
        // Subnormal or infinite, or a power of two (its ulp below is half the one above):
        // left to the full parser.
        if biased == 0 || biased == 0x7FF || m == 1 << 52 {
            return None;
        }
        let e = biased - 1075;
        let mut value = u128::from(w) * if q > 0 { five } else { 1 };
        let scale = if q < 0 { five } else { 1 };
        let (mut below, mut above) = ((2 * m - 1) * scale, (2 * m + 1) * scale);
        let shift = e - 1 - q;
        if shift >= 0 {
            if shift as u32 >= above.leading_zeros() {
                return None;
            }
            below <<= shift;
            above <<= shift;
        } else {
            if (-shift) as u32 >= value.leading_zeros() {
                return None;
            }
            value <<= -shift;
        }
        if value < below {
            x = f64::from_bits(bits - 1);
        } else if value > above {
            x = f64::from_bits(bits + 1);
        } else if value == below || value == above {
            // Half way between x and a neighbour: the one with the even significand.
            return Some(match (m % 2 == 0, value == above) {
                (true, _) => x,
                (false, true) => f64::from_bits(bits + 1),
                (false, false) => f64::from_bits(bits - 1),
            });
        } else {
            return Some(x);
        }
    }
    None
}

/// Every cell of a data row that holds only plain decimals the fast path reads exactly
/// (separated by exactly `separator`, or by runs of white space when it is b' '), written to
/// `row`; None for anything else — surrounding spaces, gaps, other numbers, a wrong count —
/// which the general loop then reads, with its errors. The row is the first `length` bytes
/// of `text`; the bytes after it (its line end, the next lines) may be read, not parsed.
#[inline]
fn fast_row(text: &[u8], length: usize, separator: u8, row: &mut [f64]) -> Option<()> {
    let n = row.len();
    let mut count = 0;
    let mut i = 0;
    if separator == b' ' {
        let line = &text[..length];
        loop {
            while i < line.len() && line[i].is_ascii_whitespace() {
                i += 1;
            }
            if i == line.len() {
                break;
            }
            let (value, used) = fast_prefix(&text[i..])?;
            *row.get_mut(count)? = value;
            count += 1;
            i += used;
            if i > line.len() || (i < line.len() && !line[i].is_ascii_whitespace()) {
                return None;
            }
        }
    } else {
        // Cells may be padded with spaces (OpenSim writes `\t     17.20262546`), which the
        // cell-by-cell loop trims too.
        let skip_spaces = |mut i: usize| {
            // Eight bytes at a time: XOR with spaces zeroes the spaces, and the first non-zero
            // byte is where the padding ends.
            while let Some(chunk) = text.get(i..i + 8) {
                let others = u64::from_le_bytes(chunk.try_into().expect("eight bytes"))
                    ^ 0x2020_2020_2020_2020;
                if others != 0 {
                    return (i + (others.trailing_zeros() / 8) as usize).min(length);
                }
                i += 8;
            }
            while i < length && text[i] == b' ' {
                i += 1;
            }
            i.min(length)
        };
        loop {
            i = skip_spaces(i);
            let (value, used) = fast_prefix(&text[i..])?;
            *row.get_mut(count)? = value;
            count += 1;
            i = skip_spaces(i + used);
            if i >= length {
                break;
            }
            if text[i] != separator {
                return None;
            }
            i += 1;
        }
        if i > length {
            return None;
        }
    }
    (count == n).then_some(())
}

/// A table from columns parsed by [`parse_columns`] (checks as [`build_table`]).
pub(crate) fn table_from_columns(
    path: &Path,
    labels: Vec<String>,
    time_index: usize,
    mut parsed: Columns,
) -> Result<Table> {
    if parsed.lines.is_empty() {
        return Err(Error::in_file(
            path,
            "the file has a header but no data rows",
        ));
    }
    let mut time = std::mem::take(&mut parsed.values[time_index]);
    let mut notes = Vec::new();
    if seconds_per_unit(&labels[time_index]) == Some(1e-3) {
        // Divided, not multiplied by 1e-3: a whole number of milliseconds gives the double
        // nearest to its seconds.
        time.iter_mut().for_each(|t| *t /= 1000.0);
        notes.push(format!(
            "time column '{}' is in milliseconds: read as seconds (÷ 1000)",
            labels[time_index]
        ));
    }
    let mut data_labels = Vec::with_capacity(labels.len() - 1);
    let mut columns = Vec::with_capacity(labels.len() - 1);
    let time_label = labels[time_index].clone();
    for (j, (label, values)) in labels.into_iter().zip(parsed.values).enumerate() {
        if j != time_index {
            data_labels.push(label);
            columns.push(values);
        }
    }
    let lines = parsed.lines;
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
                    location: Some(format!("line {}", lines[n - 1])),
                    ..e
                }
            }
            None => e,
        };
        e.with_path(path)
    })?;
    table.time_label = time_label;
    table.notes.extend(notes);
    table.data_lines = crate::table::FileLines(Some(std::sync::Arc::new(lines)));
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Marsaglia's xorshift64: reproducible pseudo-random test inputs.
    pub(crate) fn xorshift(mut state: u64) -> impl FnMut() -> u64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        }
    }

    /// `bytes` with one to three bytes in `within` replaced, inserted or deleted, each new
    /// byte one of `charset`.
    pub(crate) fn mutate(
        bytes: &mut Vec<u8>,
        within: std::ops::Range<usize>,
        charset: &[u8],
        next: &mut impl FnMut() -> u64,
    ) {
        let mut end = within.end;
        for _ in 0..1 + next() % 3 {
            if end <= within.start {
                return;
            }
            let at = within.start + (next() as usize) % (end - within.start);
            let byte = charset[(next() as usize) % charset.len()];
            match next() % 3 {
                0 => bytes[at] = byte,
                1 => {
                    bytes.insert(at, byte);
                    end += 1;
                }
                _ => {
                    bytes.remove(at);
                    end -= 1;
                }
            }
        }
    }

    #[test]
    fn lines_are_those_of_str_lines() {
        let mut next = xorshift(0x11e5_0000_0000_0001);
        let alphabet = ["a", "bc", "\n", "\r", "\r\n", "\n\n", " ", "é"];
        for _ in 0..20_000 {
            let text: String = (0..next() % 12)
                .map(|_| alphabet[(next() % alphabet.len() as u64) as usize])
                .collect();
            assert_eq!(
                lines(&text).collect::<Vec<_>>(),
                text.lines().collect::<Vec<_>>(),
                "{text:?}"
            );
        }
    }

    /// A table text of `rows` rows (time and three columns) after a label row at line 1.
    fn text(rows: usize) -> String {
        (0..rows)
            .map(|k| {
                format!(
                    "{}\t{}\t{:.9e}\t-{}\n",
                    k as f64 / 2000.0,
                    k % 7,
                    (k as f64).sin(),
                    k
                )
            })
            .collect()
    }

    fn labels() -> Vec<String> {
        ["time", "a", "b", "c"]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    /// The row format of the tests' `t.sto`: time first, `fields` splitting.
    fn format<'a>(labels: &'a [String], options: &'a ReadOptions, fields: Fields) -> RowFormat<'a> {
        RowFormat {
            path: Path::new("t.sto"),
            labels,
            time_index: 0,
            options,
            fields,
        }
    }

    fn parse_on(threads: usize, block_bytes: usize, text: &str) -> Result<Columns> {
        let labels = labels();
        let options = ReadOptions::default();
        let format = format(&labels, &options, Fields::Storage);
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                crate::blocks::Blocks::new(text.as_bytes(), Some(text.len() as u64))
                    .in_blocks_of(block_bytes)
                    .rows(&format, 2)
            })
    }

    #[test]
    fn columns_sized_to_the_rows_said_do_not_grow() {
        // As in a Delsys export: the first rows hold the slower channels' cells too, so the
        // first block's bytes per row say too few rows.
        let mut text = String::new();
        for row in 0..3000 {
            let t = row as f64 * 0.001;
            if row < 300 {
                text.push_str(&format!("{t}\t0.123456789\t-0.98765432\t1.23456789e-05\n"));
            } else {
                text.push_str(&format!("{t}\t0.12345\t-0.9876\t1.2345e-05\n"));
            }
        }
        let labels = labels();
        let options = ReadOptions::default();
        let format = format(&labels, &options, Fields::Storage);
        let read = |said: Option<usize>| {
            let mut blocks = crate::blocks::Blocks::new(text.as_bytes(), Some(text.len() as u64))
                .in_blocks_of(4096);
            blocks.rows_said(said);
            blocks.rows(&format, 2).unwrap()
        };
        let unsaid = read(None);
        assert!(
            unsaid.grown > 0,
            "the test's first block is not a short estimate"
        );
        let said = read(Some(3000));
        assert_eq!(said.grown, 0);
        assert_eq!(format!("{:?}", said.values), format!("{:?}", unsaid.values));
        // A count far from what the text holds (a stale or made-up header) is not taken:
        // the columns are sized as without it.
        for far in [3, 300, 30_000, 3_000_000] {
            let stale = read(Some(far));
            assert_eq!(stale.grown, unsaid.grown, "{far} rows said");
            assert_eq!(stale.lines, said.lines);
        }
    }

    #[test]
    fn the_fast_path_reads_every_number_as_str_parse_does() {
        let mut next = xorshift(88172645463325252);
        let mut checked = 0;
        for _ in 0..200_000 {
            let bits = next();
            let v = f64::from_bits(bits);
            let scale = 10f64.powi((next() % 40) as i32 - 20);
            let x =
                (v.fract() * scale) as f32 as f64 * if bits.is_multiple_of(2) { 1.0 } else { -1.0 };
            // Full f64 precision too: 17 significant digits, past the exact fast path.
            let y = v.fract() * scale;
            for text in [
                format!("{x}"),
                format!("{x:e}"),
                format!("{x:.9e}"),
                format!("{x:.6}"),
                format!("{:.9}", x),
                format!("{y}"),
                format!("{y:e}"),
                format!("{:.25}", y),
            ] {
                let expected: f64 = text.parse().unwrap();
                if let Some(fast) = fast_number(text.as_bytes()) {
                    assert_eq!(fast.to_bits(), expected.to_bits(), "{text}");
                    checked += 1;
                }
                // Followed by the rest of a row or the next line, the number ends where it
                // ends and reads the same.
                for after in ["\t12345678", "\n9.5e7", ",1", " 0"] {
                    let row = format!("{text}{after}");
                    if let Some((fast, used)) = fast_prefix(row.as_bytes()) {
                        assert_eq!(
                            (fast.to_bits(), used),
                            (expected.to_bits(), text.len()),
                            "{row:?}"
                        );
                    }
                }
            }
        }
        assert!(checked > 1_500_000, "the fast path took {checked}");
        for text in [
            "", "-", ".", "e5", "1e", "nan", "inf", "1.2.3", "0x10", "1e99999", "١",
        ] {
            assert_eq!(fast_number(text.as_bytes()), None, "{text}");
        }
        assert_eq!(
            fast_number(b"-0").map(f64::to_bits),
            Some((-0.0f64).to_bits())
        );
    }

    #[test]
    fn blocks_and_chunks_in_parallel_give_the_one_piece_result_and_its_line_numbers() {
        let body = text(20_000);
        assert!(body.len() > 2 * PARALLEL_FROM_BYTES);
        let one = parse_on(1, 1 << 30, &body).unwrap();
        assert_eq!(one.lines.len(), 20_000);
        assert_eq!(one.lines[12_345], 12_347);
        // Blocks that end mid-line, blocks below and above the parallel size, 1–4 threads.
        for (threads, block_bytes) in [(4, 1 << 30), (1, 1000), (3, 4096), (2, 300_000), (4, 7)] {
            let more = parse_on(threads, block_bytes, &body).unwrap();
            assert_eq!(
                one.lines, more.lines,
                "{threads} threads, blocks of {block_bytes}"
            );
            assert_eq!(
                one.values, more.values,
                "{threads} threads, blocks of {block_bytes}"
            );
        }
        // A bad cell deep in the file names its own line, whichever block and chunk it is in;
        // of two, the first in the file.
        let bad = body.replacen("-15000\n", "-15x00\n", 1);
        let worse = bad.replacen("-17000\n", "-17x00\n", 1);
        for (threads, block_bytes) in [(1, 1 << 30), (3, 1 << 30), (2, 300_000), (1, 4096)] {
            for text in [&bad, &worse] {
                let e = parse_on(threads, block_bytes, text)
                    .unwrap_err()
                    .to_string();
                assert!(
                    e.contains("line 15002, column 'c'") && e.contains("'-15x00'"),
                    "{e}"
                );
            }
        }
    }

    /// A file whose first block has rows three times as long as the rest (the columns, sized
    /// from it, are too short) and blank lines here and there (fewer rows than a chunk's room):
    /// read in blocks, on 1 to 3 threads, it gives the one-piece table and line numbers.
    #[test]
    fn columns_grown_past_their_sizing_and_rows_closed_up_read_as_in_one_piece() {
        let mut body = String::new();
        for k in 0..30_000 {
            if k < 2_000 {
                body += &format!("{k}\t{:>30}\t{:>30}\t{:>30}\n", k % 7, "1.5e-3", -k);
            } else {
                body += &format!("{k}\t{}\t2.5\t-{k}\n", k % 7);
            }
            if k % 997 == 0 {
                body += "\n  \n";
            }
        }
        let one = parse_on(1, 1 << 30, &body).unwrap();
        assert_eq!(one.lines.len(), 30_000);
        for (threads, block_bytes) in [(1, 100_000), (2, 150_000), (3, 400_000), (2, 1 << 30)] {
            let more = parse_on(threads, block_bytes, &body).unwrap();
            assert_eq!(one.lines, more.lines, "{threads} threads, {block_bytes}");
            assert_eq!(one.values, more.values, "{threads} threads, {block_bytes}");
        }
    }

    /// The row scanner reads a row exactly as the cell-by-cell loop does, or hands it over:
    /// every line below, in each separator, gives the values (or the error) of splitting the
    /// line into cells and parsing each with `str::parse`.
    #[test]
    fn the_row_scanner_agrees_with_the_cell_by_cell_loop() {
        let rows = [
            "0.5\t-1.25e-3\t7",
            "0.5\t-1.25e-3\t7\t",
            "0.5\t -1.25e-3\t7",
            "0.5\t0.12345678901234567\t7",
            "1e3\t+2\t-0",
            "0.5\t\t7",
            "0.5\t1.5.2\t7",
            "0.5\t2\t7\t8",
            "0.5\t2",
            "  0.5   2 7  ",
            "0.5 2\t7",
            "      0.00000000\t     17.20262546\t    -8.14780315",
            "0.5 \t 2 \t7 ",
            "0.5\t  \t7",
            "0.5\t2 3\t7",
        ];
        let labels: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        for row in rows {
            for separator in ["\t", ",", " "] {
                let line = if separator == "\t" {
                    row.to_string()
                } else {
                    row.replace('\t', separator)
                };
                let options = ReadOptions::default();
                let fields = if separator == "," {
                    Fields::Comma
                } else {
                    Fields::Storage
                };
                let format = format(&labels, &options, fields);
                let mut columns = Columns::new(3);
                let parsed = columns
                    .fill(vec![(1, ())], |(), window| {
                        parse_chunk(&format, line.as_bytes(), 1, window, None)
                    })
                    .pop()
                    .expect("one part")
                    .map(|_| columns);
                // The reference: cells as the general loop cuts them, parsed by str::parse.
                let cells: Vec<&str> = if separator == "," {
                    line.split(',').map(str::trim).collect()
                } else {
                    split_fields(&line)
                };
                let reference: Option<Vec<f64>> = (cells.len() == 3)
                    .then(|| cells.iter().map(|c| c.parse::<f64>().ok()).collect())
                    .flatten();
                match (parsed, reference) {
                    (Ok(columns), Some(values)) => {
                        let got: Vec<u64> = columns.values.iter().map(|c| c[0].to_bits()).collect();
                        let want: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
                        assert_eq!(got, want, "{line:?}");
                    }
                    (Err(_), None) => {}
                    (parsed, reference) => {
                        panic!("{line:?}: parsed {parsed:?}, reference {reference:?}")
                    }
                }
            }
        }
    }

    /// Significands past 2^53 (17–19 digits) with exponents in ±22, ties included: the
    /// integer-checked nearest f64 is str::parse's, or it declines.
    #[test]
    fn long_significands_read_as_str_parse_does() {
        let mut next = xorshift(0x9E37_79B9_7F4A_7C15);
        let mut decided = 0;
        for k in 0..300_000 {
            // A 55-bit integer 2 (mod 4) lies half way between two doubles (4 apart there).
            let tie = ((next() % (1 << 54)) | (1 << 54)) & !3 | 2;
            let (w, q) = match k % 4 {
                // Any significand past 2^53, any exponent.
                0 | 1 => (
                    (1u64 << 53) + next() % (u64::MAX - (1u64 << 53)),
                    (next() % 45) as i32 - 22,
                ),
                // Ties and their neighbours.
                2 => (tie, 0),
                _ => (tie + 1 - 2 * (next() % 2), 0),
            };
            let text = format!("{w}e{q}");
            let expected: f64 = text.parse().unwrap();
            if let Some(got) = nearest_f64(w, q) {
                assert_eq!(got.to_bits(), expected.to_bits(), "{text}");
                decided += 1;
            }
        }
        assert!(decided > 290_000, "decided {decided}");
    }

    #[test]
    fn eight_digits_at_a_time_read_as_one_at_a_time() {
        let mut next = xorshift(2463534242);
        for _ in 0..100_000 {
            let state = next();
            let text = format!("{:08}", state % 100_000_000);
            assert_eq!(
                leading_digits(text.as_bytes()),
                (text.parse::<u64>().unwrap(), 8),
                "{text}"
            );
            // Any byte that is not a digit, anywhere, ends the run there.
            let at = (state % 8) as usize;
            for other in [b'/', b':', b'.', b' ', b'e', b'-', 0x3f, 0xb0, 0x00] {
                let mut bytes = text.clone().into_bytes();
                bytes[at] = other;
                let prefix = text[..at].parse::<u64>().unwrap_or(0);
                assert_eq!(leading_digits(&bytes), (prefix, at), "{bytes:?}");
            }
        }
    }
}
