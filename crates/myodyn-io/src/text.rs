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
    let mut parsed = Columns {
        lines: Vec::with_capacity(rows.len()),
        values: vec![Vec::with_capacity(rows.len()); n_columns],
    };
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
    /// Consume lines up to and including the first for which `stop` holds (line ends removed):
    /// the lines before it and that line, or every remaining line and None.
    pub fn until<'a>(
        &mut self,
        text: &'a str,
        stop: impl Fn(&str) -> bool,
    ) -> (Vec<&'a str>, Option<&'a str>) {
        let mut before = Vec::new();
        for raw in text[self.offset..].split_inclusive('\n') {
            self.line += 1;
            self.offset += raw.len();
            let line = raw.trim_end_matches(['\n', '\r']);
            if stop(line) {
                return (before, Some(line));
            }
            before.push(line);
        }
        (before, None)
    }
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
}

/// Files above this size are parsed in parallel chunks of whole lines.
const PARALLEL_FROM_BYTES: usize = 1 << 18;

/// Parse the data rows `text` (its first line is file line `first_line`) into columns. Blank
/// lines are skipped; a row with another number of cells than `labels`, or a cell that is not
/// a number, is an error naming the line and the column. Large texts are cut at line ends into
/// one chunk per thread and parsed in parallel; the result is the same as in one piece.
pub(crate) fn parse_columns(
    path: &Path,
    text: &str,
    first_line: usize,
    labels: &[String],
    time_index: usize,
    options: &ReadOptions,
    fields: Fields,
) -> Result<Columns> {
    let threads = rayon::current_num_threads().min(16);
    if text.len() < PARALLEL_FROM_BYTES || threads < 2 {
        return parse_chunk(path, text, first_line, labels, time_index, options, fields);
    }
    // Chunk boundaries just after a newline, and each chunk's first line number.
    let bytes = text.as_bytes();
    let mut bounds = vec![0];
    for k in 1..threads {
        let mut at = k * bytes.len() / threads;
        while at < bytes.len() && bytes[at - 1] != b'\n' {
            at += 1;
        }
        if at > *bounds.last().expect("starts with 0") && at < bytes.len() {
            bounds.push(at);
        }
    }
    bounds.push(bytes.len());
    let chunks: Vec<&str> = bounds.windows(2).map(|w| &text[w[0]..w[1]]).collect();
    use rayon::prelude::*;
    let newlines: Vec<usize> = chunks
        .par_iter()
        .map(|c| memchr::memchr_iter(b'\n', c.as_bytes()).count())
        .collect();
    let mut starts = Vec::with_capacity(chunks.len());
    let mut line = first_line;
    for n in &newlines {
        starts.push(line);
        line += n;
    }
    let parts: Vec<Result<Columns>> = chunks
        .par_iter()
        .zip(starts)
        .map(|(c, start)| parse_chunk(path, c, start, labels, time_index, options, fields))
        .collect();
    let mut out = Columns {
        lines: Vec::new(),
        values: vec![Vec::new(); labels.len()],
    };
    let total: usize = parts
        .iter()
        .map(|p| p.as_ref().map_or(0, |c| c.lines.len()))
        .sum();
    out.lines.reserve(total);
    for v in out.values.iter_mut() {
        v.reserve(total);
    }
    for part in parts {
        let part = part?;
        out.lines.extend(part.lines);
        for (all, mine) in out.values.iter_mut().zip(part.values) {
            all.extend(mine);
        }
    }
    Ok(out)
}

/// The lines of `bytes` as `split(|b| *b == b'\n')` gives them (the last one after the final
/// newline included, empty or not), found with memchr's vectorised search.
fn split_lines(bytes: &[u8]) -> impl Iterator<Item = &[u8]> {
    let mut start = 0;
    let mut done = false;
    std::iter::from_fn(move || {
        if done {
            return None;
        }
        match memchr::memchr(b'\n', &bytes[start..]) {
            Some(k) => {
                let line = &bytes[start..start + k];
                start += k + 1;
                Some(line)
            }
            None => {
                done = true;
                Some(&bytes[start..])
            }
        }
    })
}

fn parse_chunk(
    path: &Path,
    text: &str,
    first_line: usize,
    labels: &[String],
    time_index: usize,
    options: &ReadOptions,
    fields: Fields,
) -> Result<Columns> {
    let n = labels.len();
    let estimate = text.len() / (8 * n).max(1);
    let mut out = Columns {
        lines: Vec::with_capacity(estimate),
        values: (0..n).map(|_| Vec::with_capacity(estimate)).collect(),
    };
    let mut row = vec![0.0; n];
    for (k, raw) in split_lines(text.as_bytes()).enumerate() {
        let line = raw.strip_suffix(b"\r").unwrap_or(raw);
        let line_number = first_line + k;
        let separator = match fields {
            Fields::Comma => b',',
            Fields::Storage if line.contains(&b'\t') => b'\t',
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
        if fast_row(line, separator, &mut row).is_some() {
            for (column, &value) in out.values.iter_mut().zip(&row) {
                column.push(value);
            }
            out.lines.push(line_number);
            continue;
        }
        let mut count = 0;
        let mut store = |cell: &[u8], out: &mut Columns| -> Result<()> {
            if count < n {
                let value = match fast_number(cell) {
                    Some(v) => v,
                    // Cells are cut at ASCII bytes of valid UTF-8 text: still valid UTF-8.
                    None => parse_cell(
                        std::str::from_utf8(cell).unwrap_or("\u{fffd}"),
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
                out.values[count].push(value);
            }
            count += 1;
            Ok(())
        };
        if separator == b' ' {
            for cell in line
                .split(|b| b.is_ascii_whitespace())
                .filter(|c| !c.is_empty())
            {
                store(cell, &mut out)?;
            }
        } else {
            for cell in line.split(|b| *b == separator) {
                store(cell.trim_ascii(), &mut out)?;
            }
        }
        if count != n {
            return Err(Error::at(
                path,
                format!("line {line_number}"),
                format!("row has {count} values but there are {n} column labels"),
            ));
        }
        out.lines.push(line_number);
    }
    Ok(out)
}

/// Exact powers of ten up to 10^22 (each is an f64 exactly).
const POWERS_OF_TEN: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A plain decimal number (`-1.234e-05`, `0.5`, `12`) when its value is exact by Clinger's
/// fast path — at most 2^53 as a significand and a power of ten up to 10^22, so one correctly
/// rounded multiplication or division gives the same f64 as `str::parse` — and `None` for
/// anything else (more digits, larger exponents, NaN, text), which the full parser then reads.
fn fast_number(cell: &[u8]) -> Option<f64> {
    match fast_prefix(cell) {
        Some((value, used)) if used == cell.len() => Some(value),
        _ => None,
    }
}

/// Whether the eight bytes of `word` (little-endian) are all ASCII digits: each byte's high
/// nibble is 3 and adding 6 does not carry into it (bytes 0x3A–0x3F would).
#[inline]
fn eight_digits(word: u64) -> bool {
    let high_nibbles = word & 0xF0F0_F0F0_F0F0_F0F0;
    let carried = (word.wrapping_add(0x0606_0606_0606_0606) & 0xF0F0_F0F0_F0F0_F0F0) >> 4;
    (high_nibbles | carried) == 0x3333_3333_3333_3333
}

/// The number the eight ASCII digits of `word` (little-endian, first digit in the low byte)
/// spell: pairs, then quadruples, then the eight combined by multiplications (SWAR).
#[inline]
fn value_of_eight_digits(word: u64) -> u64 {
    let digits = word.wrapping_sub(0x3030_3030_3030_3030);
    // Each byte pair → 10·first + second, in the low byte of each pair.
    let pairs = digits.wrapping_mul(10).wrapping_add(digits >> 8);
    let low = pairs & 0x0000_00FF_0000_00FF;
    let high = (pairs >> 16) & 0x0000_00FF_0000_00FF;
    // 100 + 10^6·2^32 and 1 + 10^4·2^32: the four pairs weighed 10^6, 10^4, 10^2, 1.
    (low.wrapping_mul(100 + (1_000_000 << 32)) + high.wrapping_mul(1 + (10_000 << 32))) >> 32
}

/// [`fast_number`] of the number that starts `bytes`, and how many bytes it took: the row
/// scanner reads a cell's digits in the same pass that finds where the cell ends.
#[inline]
fn fast_prefix(bytes: &[u8]) -> Option<(f64, usize)> {
    let (negative, sign_length, rest) = match bytes.first()? {
        b'-' => (true, 1, &bytes[1..]),
        b'+' => (false, 1, &bytes[1..]),
        _ => (false, 0, bytes),
    };
    // Up to 19 digits (leading zeros included) cannot overflow u64; more fall through to the
    // full parser. Wrapping arithmetic: a longer number is refused below, whatever it summed to.
    let mut significand: u64 = 0;
    let mut exponent: i64 = 0;
    let mut i = 0;
    while i < rest.len() && rest[i].is_ascii_digit() {
        significand = significand
            .wrapping_mul(10)
            .wrapping_add(u64::from(rest[i] - b'0'));
        i += 1;
    }
    let mut digits = i;
    if i < rest.len() && rest[i] == b'.' {
        i += 1;
        let fraction = i;
        // Eight digits at a time while they last (the usual 9–17 significant digits).
        while let Some(chunk) = rest.get(i..i + 8) {
            let word = u64::from_le_bytes(chunk.try_into().expect("eight bytes"));
            if !eight_digits(word) {
                break;
            }
            significand = significand
                .wrapping_mul(100_000_000)
                .wrapping_add(value_of_eight_digits(word));
            i += 8;
        }
        while i < rest.len() && rest[i].is_ascii_digit() {
            significand = significand
                .wrapping_mul(10)
                .wrapping_add(u64::from(rest[i] - b'0'));
            i += 1;
        }
        exponent = -((i - fraction) as i64);
        digits += i - fraction;
    }
    if digits > 19 {
        return None;
    }
    let any_digit = digits > 0;
    if !any_digit {
        return None;
    }
    if i < rest.len() && (rest[i] == b'e' || rest[i] == b'E') {
        i += 1;
        let (sign, start) = match rest.get(i) {
            Some(b'-') => (-1, i + 1),
            Some(b'+') => (1, i + 1),
            _ => (1, i),
        };
        i = start;
        let mut e: i64 = 0;
        let mut exponent_digits = 0;
        while i < rest.len() && rest[i].is_ascii_digit() {
            e = e * 10 + i64::from(rest[i] - b'0');
            exponent_digits += 1;
            if exponent_digits > 4 {
                return None;
            }
            i += 1;
        }
        if exponent_digits == 0 {
            return None;
        }
        exponent += sign * e;
    }
    if significand > (1u64 << 53) {
        return None;
    }
    let magnitude = if significand == 0 {
        0.0
    } else if (0..=22).contains(&exponent) {
        significand as f64 * POWERS_OF_TEN[exponent as usize]
    } else if (-22..0).contains(&exponent) {
        significand as f64 / POWERS_OF_TEN[(-exponent) as usize]
    } else {
        return None;
    };
    Some((
        if negative { -magnitude } else { magnitude },
        sign_length + i,
    ))
}

/// Every cell of a data row that holds only plain decimals the fast path reads exactly
/// (separated by exactly `separator`, or by runs of white space when it is b' '), written to
/// `row`; None for anything else — surrounding spaces, gaps, other numbers, a wrong count —
/// which the general loop then reads, with its errors.
#[inline]
fn fast_row(line: &[u8], separator: u8, row: &mut [f64]) -> Option<()> {
    let n = row.len();
    let mut count = 0;
    let mut i = 0;
    if separator == b' ' {
        loop {
            while i < line.len() && line[i].is_ascii_whitespace() {
                i += 1;
            }
            if i == line.len() {
                break;
            }
            let (value, used) = fast_prefix(&line[i..])?;
            *row.get_mut(count)? = value;
            count += 1;
            i += used;
            if i < line.len() && !line[i].is_ascii_whitespace() {
                return None;
            }
        }
    } else {
        loop {
            let (value, used) = fast_prefix(&line[i..])?;
            *row.get_mut(count)? = value;
            count += 1;
            i += used;
            if i == line.len() {
                break;
            }
            if line[i] != separator {
                return None;
            }
            i += 1;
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
    let time = std::mem::take(&mut parsed.values[time_index]);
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

/// The file's text: borrowed when it is valid UTF-8 (the usual case), otherwise with invalid
/// bytes replaced.
pub(crate) fn text_of(bytes: &[u8]) -> std::borrow::Cow<'_, str> {
    match std::str::from_utf8(bytes) {
        Ok(text) => std::borrow::Cow::Borrowed(text),
        Err(_) => String::from_utf8_lossy(bytes),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

    fn parse_on(threads: usize, text: &str) -> Result<Columns> {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                parse_columns(
                    Path::new("t.sto"),
                    text,
                    2,
                    &labels(),
                    0,
                    &ReadOptions::default(),
                    Fields::Storage,
                )
            })
    }

    #[test]
    fn the_fast_path_reads_every_number_as_str_parse_does() {
        let mut state = 88172645463325252u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut checked = 0;
        for _ in 0..200_000 {
            let bits = next();
            let v = f64::from_bits(bits);
            let scale = 10f64.powi((next() % 40) as i32 - 20);
            let x = (v.fract() * scale) as f32 as f64 * if bits % 2 == 0 { 1.0 } else { -1.0 };
            for text in [
                format!("{x}"),
                format!("{x:e}"),
                format!("{x:.9e}"),
                format!("{x:.6}"),
                format!("{:.9}", x),
            ] {
                let expected: f64 = text.parse().unwrap();
                if let Some(fast) = fast_number(text.as_bytes()) {
                    assert_eq!(fast.to_bits(), expected.to_bits(), "{text}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 500_000, "the fast path took {checked}");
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
    fn chunks_in_parallel_give_the_one_piece_result_and_its_line_numbers() {
        let body = text(20_000);
        assert!(body.len() > PARALLEL_FROM_BYTES);
        let (one, four) = (parse_on(1, &body).unwrap(), parse_on(4, &body).unwrap());
        assert_eq!(one.lines, four.lines);
        assert_eq!(one.values, four.values);
        assert_eq!(four.lines[12_345], 12_347);
        // A bad cell deep in the file names its own line, whichever chunk it is in.
        let bad = body.replacen("-15000\n", "-15x00\n", 1);
        for threads in [1, 3] {
            let e = parse_on(threads, &bad).unwrap_err().to_string();
            assert!(
                e.contains("line 15002, column 'c'") && e.contains("'-15x00'"),
                "{e}"
            );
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
        ];
        let labels: Vec<String> = ["a", "b", "c"].iter().map(|s| s.to_string()).collect();
        for row in rows {
            for separator in ["\t", ",", " "] {
                let line = if separator == "\t" {
                    row.to_string()
                } else {
                    row.replace('\t', separator)
                };
                let parsed = parse_chunk(
                    Path::new("t.sto"),
                    &line,
                    1,
                    &labels,
                    0,
                    &ReadOptions::default(),
                    if separator == "," {
                        Fields::Comma
                    } else {
                        Fields::Storage
                    },
                );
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

    #[test]
    fn eight_digits_at_a_time_read_as_one_at_a_time() {
        let mut state = 2463534242u64;
        for _ in 0..100_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let text = format!("{:08}", state % 100_000_000);
            let word = u64::from_le_bytes(text.as_bytes().try_into().unwrap());
            assert!(eight_digits(word), "{text}");
            assert_eq!(
                value_of_eight_digits(word),
                text.parse::<u64>().unwrap(),
                "{text}"
            );
            // Any byte that is not a digit, anywhere, is seen.
            let at = (state % 8) as usize;
            for other in [b'/', b':', b'.', b' ', b'e', b'-', 0x3f, 0xb0, 0x00] {
                let mut bytes = text.clone().into_bytes();
                bytes[at] = other;
                let word = u64::from_le_bytes(bytes[..].try_into().unwrap());
                assert!(!eight_digits(word), "{bytes:?}");
            }
        }
    }

    #[test]
    fn lines_are_split_as_the_slice_split_does() {
        for text in ["", "\n", "a", "a\n", "a\nb", "\n\nab\n\ncd", "x\r\ny\r\n"] {
            let ours: Vec<&[u8]> = split_lines(text.as_bytes()).collect();
            let std: Vec<&[u8]> = text.as_bytes().split(|b| *b == b'\n').collect();
            assert_eq!(ours, std, "{text:?}");
        }
    }
}
