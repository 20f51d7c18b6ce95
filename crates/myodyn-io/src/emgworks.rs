//! Delsys EMGworks CSV exports (Trigno sensors): one `Label:` line per channel (its name,
//! sampling frequency, number of points, start and unit), trigger lines, then a header row
//! of `X[s]` and channel name for every channel — each channel carries its own clock, since
//! a sensor's EMG and its accelerometer and gyroscope run at different rates — and one row
//! per sample of the fastest channel, the slower channels' cells left empty past their end.
//!
//! The table holds the channels at the highest sampling rate (the EMG: ~1926 or ~1259 Hz
//! against the IMU's ~148 Hz) on one clock, start + k / rate, checked against every kept
//! channel's own `X[s]` column to the digits it is printed with; the slower channels are left
//! out and named in a note. Units come from the `Label:` lines.

use crate::error::{Error, Result};
use crate::table::Table;
use crate::text::ReadOptions;
use std::path::Path;

/// A channel as its `Label:` line describes it.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Channel {
    pub name: String,
    pub rate_hz: f64,
    /// Samples the header says the channel has, where it says.
    pub points: Option<usize>,
    /// The first sample's time, where the header says (else the first time cell's).
    pub start_s: Option<f64>,
    pub unit: Option<String>,
}

/// Whether a file's first line is an EMGworks export's (`Label: … Sampling frequency: …`).
pub(crate) fn is_emgworks(first_line: &str) -> bool {
    let line = first_line.trim_start_matches('\u{feff}').trim_start();
    line.starts_with("Label:") && line.contains("Sampling frequency:")
}

/// The text after `key` in `line` up to the next key (or the end), trimmed.
fn field<'a>(line: &'a str, key: &str, next_keys: &[&str]) -> Option<&'a str> {
    let from = line.find(key)? + key.len();
    let rest = &line[from..];
    let to = next_keys
        .iter()
        .filter_map(|k| rest.find(k))
        .min()
        .unwrap_or(rest.len());
    Some(rest[..to].trim())
}

fn parse_label(path: &Path, number: usize, line: &str) -> Result<Channel> {
    const KEYS: [&str; 5] = [
        " Sampling frequency:",
        " Number of points:",
        " start:",
        " Unit:",
        " Domain",
    ];
    let bad = |what: &str| {
        Error::at(
            path,
            format!("line {number}"),
            format!("an EMGworks 'Label:' line without {what}: '{line}'"),
        )
    };
    let name = field(line, "Label:", &KEYS)
        .filter(|n| !n.is_empty())
        .ok_or_else(|| bad("a channel name"))?;
    let number_after = |key: &str| -> Option<f64> {
        field(line, key, &KEYS)?
            .split_whitespace()
            .next()?
            .parse::<f64>()
            .ok()
    };
    let rate_hz = number_after("Sampling frequency:")
        .filter(|r| r.is_finite() && *r > 0.0)
        .ok_or_else(|| bad("a positive sampling frequency"))?;
    let points = match field(line, "Number of points:", &KEYS) {
        None => None,
        Some(text) => Some(
            text.parse::<usize>()
                .map_err(|_| bad("a whole number of points"))?,
        ),
    };
    let start_s = match field(line, "start:", &KEYS) {
        None => Some(0.0),
        Some(_) => Some(
            number_after("start:")
                .filter(|s| s.is_finite())
                .ok_or_else(|| bad("a start time"))?,
        ),
    };
    let unit = field(line, "Unit:", &KEYS)
        .filter(|u| !u.is_empty())
        .map(str::to_string);
    Ok(Channel {
        name: name.to_string(),
        rate_hz,
        points,
        start_s,
        unit,
    })
}

/// A line's cells, split at commas (found by `memchr`: these exports' rows hold dozens),
/// trimmed of white space and quotes.
pub(crate) fn cells(line: &str) -> Vec<&str> {
    let mut out = Vec::with_capacity(32);
    let mut start = 0;
    for comma in memchr::memchr_iter(b',', line.as_bytes()).chain(std::iter::once(line.len())) {
        // A comma is one byte of ASCII, so both ends are character boundaries.
        out.push(line[start..comma].trim().trim_matches('"'));
        start = comma + 1;
    }
    out
}

/// Read an EMGworks CSV export (see the module's text).
pub(crate) fn read_emgworks(path: &Path, options: &ReadOptions) -> Result<Table> {
    if fast_pairs() {
        if let Some(table) = emgworks_by_blocks(path, options) {
            return Ok(table);
        }
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    // EMGworks, a Windows program, may write its units (°/s) in Latin-1 rather than UTF-8.
    let text = crate::text::utf8_or_latin1(&bytes);
    let mut lines = crate::text::lines(&text)
        .enumerate()
        .map(|(i, l)| (i + 1, l));
    let Some((channels, _)) = emgworks_head(path, &mut lines)? else {
        return Err(no_header(path));
    };
    let mut table = read_pairs(
        path,
        options,
        &channels,
        (lines, Some(&text)),
        "Delsys EMGworks",
    )?;
    table.time_label = "X[s]".to_string();
    Ok(table)
}

fn no_header(path: &Path) -> Error {
    Error::in_file(
        path,
        "an EMGworks export without its header row (X[s], then each channel's name)",
    )
}

/// The channels of the `Label:` lines and the header row's line number, from an export's
/// first lines (numbered from 1; the header row the last taken), its header checked against
/// them; None where the lines end before the header row.
fn emgworks_head<'a>(
    path: &Path,
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
) -> Result<Option<(Vec<Channel>, usize)>> {
    let mut channels: Vec<Channel> = Vec::new();
    let (header_line, header) = loop {
        let Some((number, line)) = lines.next() else {
            return Ok(None);
        };
        let line = line.trim_start_matches('\u{feff}');
        let content = line.trim_end_matches(|c: char| c == ',' || c.is_whitespace());
        if content.trim_start().starts_with("Label:") {
            channels.push(parse_label(path, number, content.trim_start())?);
        } else if cells(line).first() == Some(&"X[s]") {
            break (number, line);
        }
        // Trigger lines ("Start Trigger Method: None") and blank lines carry no data.
    };
    let names = cells(header);
    let expected: Vec<&str> = channels
        .iter()
        .flat_map(|c| ["X[s]", c.name.as_str()])
        .collect();
    if names != expected {
        return Err(Error::at(
            path,
            format!("line {header_line}"),
            format!(
                "the header row does not pair X[s] with each of the {} channels of the Label: lines in their order (expected '{}')",
                channels.len(),
                expected.join(",")
            ),
        ));
    }
    Ok(Some((channels, header_line)))
}

/// An EMGworks export read a block at a time, as .sto and CSV files are (the next block read
/// while this one is parsed; the text never held whole): the head, then every row by the
/// block reader. None wherever anything is not as [`read_pairs`] would read it without a
/// word — a row that reader refuses, a value not a number, a time cell off the clock by more
/// than a millionth (whose text this does not keep), an error in the head or the rows — and
/// the export is then read whole as before, whose table or error it is.
fn emgworks_by_blocks(path: &Path, options: &ReadOptions) -> Option<Table> {
    let mut blocks = crate::blocks::Blocks::open(path).ok()?;
    let (channels, header_line) = blocks
        .head(path, |bytes, at_end| {
            // Decoded as the whole text would be: the rows after these lines, read as
            // numbers below, are ASCII wherever this path gives the table.
            let text = crate::text::utf8_or_latin1(bytes);
            let mut lines = crate::text::lines(&text)
                .enumerate()
                .map(|(i, l)| (i + 1, l));
            match emgworks_head(path, &mut lines)? {
                Some((channels, header_line)) => {
                    // Through the header row's line end (Latin-1 keeps every byte one
                    // character, so its lines are the bytes' lines).
                    let used = memchr::memchr_iter(b'\n', bytes)
                        .nth(header_line - 1)
                        .map_or(bytes.len(), |end| end + 1);
                    Ok(Some(((channels, header_line), used)))
                }
                None if at_end => Err(no_header(path)),
                None => Ok(None),
            }
        })
        .ok()?;
    let mut rows = PairRows::new(path, options, &channels).ok()?;
    let points = channels[rows.kept[0]].points;
    rows.rest_by_blocks(&mut blocks, header_line + 1, points)?;
    let mut table = rows.table("Delsys EMGworks").ok()?;
    table.time_label = "X[s]".to_string();
    Some(table)
}

/// Half a unit of the last digit of a number printed in fixed notation (`0.0007941` → 5e-8);
/// 0 for scientific notation, whose digits are relative.
fn half_last_digit(cell: &str) -> f64 {
    if cell.contains(['e', 'E']) {
        return 0.0;
    }
    let decimals = cell
        .split_once('.')
        .map_or(0, |(_, fraction)| fraction.len());
    0.5 * 10f64.powi(-(decimals.min(300) as i32))
}

/// A pair's time cell, sample `index` of the clock (`t` s; `step` s apart from `start` s at
/// `rate` Hz): a number within a millionth of `t`, or half its last printed digit. The clock is
/// printed with about 7 significant digits (EMGworks) or 7 decimals (Discover).
fn check_clock(
    path: &Path,
    (clock, index): (&str, usize),
    (t, start, step, rate): (f64, f64, f64, f64),
    at: &dyn Fn() -> String,
) -> Result<()> {
    let printed: f64 = clock.parse().map_err(|_| {
        Error::at(
            path,
            at(),
            format!(
                "time cell '{clock}' is not a number (sample {} at {rate} Hz)",
                index + 1
            ),
        )
    })?;
    if (printed - t).abs() > (1e-6 * t.abs().max(step)).max(half_last_digit(clock)) + 1e-9 {
        return Err(Error::at(
            path,
            at(),
            format!(
                "time {printed} s is not sample {} of a {rate} Hz clock starting at {start} s ({t} s): rows missing or repeated?",
                index + 1
            ),
        ));
    }
    Ok(())
}

/// The channels at the highest rate of a Delsys export whose data rows pair a time cell and a
/// value cell per channel (channel k in columns 2k and 2k + 1), on one clock start + i / rate
/// checked against every kept channel's own time cells to the digits they are printed with.
/// The slower channels are left out and named in a note; `software` names the export in it.
/// The rows come as (numbered) lines, slices of `text` where it is given: then from the first
/// row of just the channels' cells on they are read by the block reader ([`pairs_by_blocks`])
/// where it can.
pub(crate) fn read_pairs<'a>(
    path: &Path,
    options: &ReadOptions,
    channels: &[Channel],
    (lines, text): (impl Iterator<Item = (usize, &'a str)>, Option<&'a str>),
    software: &str,
) -> Result<Table> {
    let mut rows = PairRows::new(path, options, channels)?;
    // Tried once, at the first row of just the channels' cells (a Discover export's first
    // rows may carry a markers table to their right).
    let mut by_blocks = text.filter(|_| fast_pairs());
    for (number, line) in lines {
        if let Some(text) = by_blocks.filter(|_| rows.at_block_row(line)) {
            by_blocks = None;
            // The lines are slices of the text: the rows from this one on.
            let from = line.as_ptr() as usize - text.as_ptr() as usize;
            let block_rows = (&text[from..], number);
            if let Some(more) = pairs_by_blocks(path, options, &rows.kept, rows.clock(), block_rows)
            {
                rows.extend(more);
                #[cfg(test)]
                BY_BLOCKS.with(|count| count.set(count.get() + 1));
                break;
            }
        }
        rows.push(number, line)?;
    }
    rows.table(software)
}

/// The rows of a Delsys export read one at a time, as [`read_pairs`] reads them: the kept
/// channels (those at the `fastest` rate), their clock's start (the header's, else the first
/// time cell's), the times and values so far, and the line where the kept channels' cells
/// ended (past their last point; none may follow).
pub(crate) struct PairRows<'a> {
    path: &'a Path,
    options: &'a ReadOptions,
    channels: &'a [Channel],
    kept: Vec<usize>,
    fastest: f64,
    start_s: Option<f64>,
    time: Vec<f64>,
    columns: Vec<Vec<f64>>,
    ended_at: Option<usize>,
}

impl<'a> PairRows<'a> {
    pub fn new(path: &'a Path, options: &'a ReadOptions, channels: &'a [Channel]) -> Result<Self> {
        let (kept, fastest) = kept_channels(path, channels)?;
        Ok(PairRows {
            path,
            options,
            channels,
            start_s: channels[kept[0]].start_s,
            columns: vec![Vec::new(); kept.len()],
            kept,
            fastest,
            time: Vec::new(),
            ended_at: None,
        })
    }

    /// Cells in a row: a time and a value per channel.
    fn width(&self) -> usize {
        2 * self.channels.len()
    }

    /// Whether the block reader may take the rows from `line` on: the kept channels' cells
    /// have not ended, and the line holds just the channels' cells.
    pub fn at_block_row(&self, line: &str) -> bool {
        self.ended_at.is_none()
            && memchr::memchr_iter(b',', line.as_bytes()).count() + 1 == self.width()
    }

    /// The clock of the rows to come.
    fn clock(&self) -> Clock {
        Clock {
            start_s: self.start_s,
            step: 1.0 / self.fastest,
            width: self.width(),
            first_index: self.time.len(),
        }
    }

    /// The rows from here to the end of `blocks` (their first line is file line
    /// `first_line`; `rows_said` of them, the head says, if it does) by the block reader, as
    /// [`pairs_by_blocks`] checks them; the first block's text is kept for the time cells
    /// off the clock by more than a millionth (none past it). None where that gives None.
    pub fn rest_by_blocks(
        &mut self,
        blocks: &mut crate::blocks::Blocks<std::fs::File>,
        first_line: usize,
        rows_said: Option<usize>,
    ) -> Option<()> {
        let labels = column_labels(self.width());
        let with_gaps = gaps_allowed(self.options);
        let format = pairs_format(self.path, &labels, &self.kept, &with_gaps);
        blocks.rows_said(rows_said);
        blocks.keep_first_block();
        let out = blocks.rows(&format, first_line).ok()?;
        let first_block = blocks.first_block().map(|text| (text, first_line));
        let (path, options) = (self.path, self.options);
        let pairs = checked_pairs(path, options, &self.kept, self.clock(), out, first_block)?;
        self.extend(pairs);
        #[cfg(test)]
        {
            BY_BLOCKS.with(|count| count.set(count.get() + 1));
            STREAMED.with(|count| count.set(count.get() + 1));
        }
        Some(())
    }

    /// The times and values of the rows that follow those read.
    fn extend(&mut self, (time, columns): (Vec<f64>, Vec<Vec<f64>>)) {
        // Taken as they are where no row was read before them (an EMGworks export's rows,
        // all by blocks): not copied.
        if self.time.is_empty() {
            self.time = time;
            self.columns = columns;
            return;
        }
        self.time.extend(time);
        for (column, more) in self.columns.iter_mut().zip(columns) {
            column.extend(more);
        }
    }

    /// Line `number`'s row.
    pub fn push(&mut self, number: usize, line: &str) -> Result<()> {
        let (path, options, fastest) = (self.path, self.options, self.fastest);
        let row = cells(line);
        if row.iter().all(|c| c.is_empty()) {
            return Ok(());
        }
        let cell = |k: usize, offset: usize| row.get(2 * k + offset).copied().unwrap_or("");
        // Past the fastest channels' last point their cells are empty too.
        if (self.kept.iter()).all(|&k| cell(k, 0).is_empty() && cell(k, 1).is_empty()) {
            self.ended_at.get_or_insert(number);
            return Ok(());
        }
        if let Some(end) = self.ended_at {
            return Err(Error::at(
                path,
                format!("line {number}"),
                format!("the channels at {fastest} Hz have values again after their cells ended at line {end}"),
            ));
        }
        let first_kept = self.kept[0];
        let index = self.time.len();
        let start = match self.start_s {
            Some(start) => start,
            None => {
                // The clock starts at the first time cell (the header gives no start).
                let clock = cell(first_kept, 0);
                let start = (clock.parse::<f64>().ok())
                    .filter(|t| t.is_finite())
                    .ok_or_else(|| {
                        Error::at(
                            path,
                            format!(
                                "line {number}, channel '{}'",
                                self.channels[first_kept].name
                            ),
                            format!("time cell '{clock}' is not a number"),
                        )
                    })?;
                *self.start_s.insert(start)
            }
        };
        let step = 1.0 / fastest;
        let t = start + index as f64 * step;
        // The channels of one clock print the same time cell: one that the channel before
        // printed alike has passed the checks already.
        let mut checked_clock: Option<&str> = None;
        for (j, &k) in self.kept.iter().enumerate() {
            let name = &self.channels[k].name;
            let at = || format!("line {number}, channel '{name}'");
            let clock = cell(k, 0);
            if checked_clock != Some(clock) {
                check_clock(path, (clock, index), (t, start, step, fastest), &at)?;
                checked_clock = Some(clock);
            }
            let value = cell(k, 1);
            let parsed = match value.parse::<f64>() {
                Ok(v) if v.is_finite() || (options.allow_gaps && v.is_nan()) => v,
                _ if value.is_empty() && options.allow_gaps => f64::NAN,
                _ => {
                    return Err(Error::at(
                        path,
                        at(),
                        format!("'{value}' is not a number (allow_gaps = true reads empty and NaN cells as gaps)"),
                    ))
                }
            };
            self.columns[j].push(parsed);
        }
        self.time.push(t);
        Ok(())
    }

    /// The table of the rows read ([`pairs_table`]); `software` names the export.
    pub fn table(self, software: &str) -> Result<Table> {
        let first = &self.channels[self.kept[0]];
        pairs_table(
            self.path,
            (self.channels, &self.kept, self.fastest),
            first.points,
            (self.time, self.columns),
            software,
        )
    }
}

thread_local! {
    /// Whether the block reader may read the data rows (tests compare it with the rows read
    /// one by one).
    static FAST_PAIRS: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
}

/// Whether the block reader may read the data rows.
pub(crate) fn fast_pairs() -> bool {
    FAST_PAIRS.with(|f| f.get())
}

#[cfg(test)]
thread_local! {
    /// Reads whose rows the block reader gave (tests check that it is exercised).
    pub(crate) static BY_BLOCKS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    /// Of those, the reads a block at a time, the text never held whole.
    pub(crate) static STREAMED: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// The highest of the channels' rates.
pub(crate) fn fastest_rate(channels: &[Channel]) -> f64 {
    channels.iter().map(|c| c.rate_hz).fold(0.0, f64::max)
}

/// The channels at the highest rate (their indexes) and that rate, checked to start and end
/// together.
fn kept_channels(path: &Path, channels: &[Channel]) -> Result<(Vec<usize>, f64)> {
    let fastest = fastest_rate(channels);
    let same_rate = |c: &Channel| (c.rate_hz - fastest).abs() <= 1e-9 * fastest;
    let kept: Vec<usize> = (0..channels.len())
        .filter(|&k| same_rate(&channels[k]))
        .collect();
    let Some(&first_kept) = kept.first() else {
        return Err(Error::in_file(path, "an export without channels"));
    };
    let first = &channels[first_kept];
    for &k in &kept[1..] {
        let c = &channels[k];
        if c.start_s != first.start_s || c.points != first.points {
            return Err(Error::in_file(
                path,
                format!(
                    "channels '{}' and '{}' run at the same rate but start or end at different times ({:?} s, {:?} points against {:?} s, {:?}): export them on one clock",
                    first.name, c.name, first.start_s, first.points, c.start_s, c.points
                ),
            ));
        }
    }
    Ok((kept, fastest))
}

/// Labels of the block reader's columns (its errors are not shown: they send the rows to
/// the reader of one row at a time).
fn column_labels(width: usize) -> Vec<String> {
    (0..width).map(|k| format!("column {k}")).collect()
}

/// The caller's options with gaps allowed: the slower channels' cells are empty past their
/// end, gaps to the block reader, and left out; the kept channels' values are checked after
/// against the caller's options.
fn gaps_allowed(options: &ReadOptions) -> ReadOptions {
    ReadOptions {
        allow_gaps: true,
        ..options.clone()
    }
}

/// The block reader's format of a Delsys export's rows.
fn pairs_format<'a>(
    path: &'a Path,
    labels: &'a [String],
    kept: &[usize],
    with_gaps: &'a ReadOptions,
) -> crate::text::RowFormat<'a> {
    crate::text::RowFormat {
        path,
        labels,
        time_index: 2 * kept[0],
        options: with_gaps,
        fields: crate::text::Fields::Comma,
    }
}

/// The clock of [`pairs_by_blocks`]: its start where known (from the header or an earlier
/// row; else the first time cell's), the step between samples, the cells in a row, and the
/// sample index of the first row.
struct Clock {
    start_s: Option<f64>,
    step: f64,
    width: usize,
    first_index: usize,
}

/// The kept channels' clock and values from the rows' text (to the end; its first line
/// numbered as given) read by the block reader (`text::parse_block`, every value bit for bit
/// `str::parse`'s), as the rows read one by one give them. None wherever that reader refuses
/// a row, a value is not a number (or a gap where gaps are allowed), or a time cell is off
/// the clock by more than a millionth of its time (or of a step) plus a nanosecond, and by
/// more than half its last printed digit: the rows read one by one then give the error. The
/// first test is on the parsed numbers and implies the second (whose tolerance is never
/// below it), which needs the cell's text and is made only where the first fails.
fn pairs_by_blocks(
    path: &Path,
    options: &ReadOptions,
    kept: &[usize],
    clock: Clock,
    (rows, first_line): (&str, usize),
) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let labels = column_labels(clock.width);
    let with_gaps = gaps_allowed(options);
    let format = pairs_format(path, &labels, kept, &with_gaps);
    let mut out = crate::text::Columns::new(clock.width);
    crate::text::parse_block(&format, rows.as_bytes(), first_line, &mut out).ok()?;
    checked_pairs(path, options, kept, clock, out, Some((rows, first_line)))
}

/// The kept channels' clock and values from the block reader's columns of all the rows, as
/// [`pairs_by_blocks`] checks them; a time cell off the clock by more than a millionth is
/// checked on its text where the rows' text (and its first line's number) is given, else it
/// gives None.
fn checked_pairs(
    path: &Path,
    options: &ReadOptions,
    kept: &[usize],
    clock: Clock,
    mut out: crate::text::Columns,
    text: Option<(&str, usize)>,
) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let first_time = *out.values[2 * kept[0]].first()?;
    let start = match clock.start_s {
        Some(start) => start,
        None => Some(first_time).filter(|t| t.is_finite())?,
    };
    let step = clock.step;
    let first = clock.first_index;
    let time: Vec<f64> = (first..first + out.lines.len())
        .map(|index| start + index as f64 * step)
        .collect();
    // (row, channel) of the time cells further off the clock than a millionth.
    let mut off_clock: Vec<(usize, usize)> = Vec::new();
    let mut columns = Vec::with_capacity(kept.len());
    // NaN (an empty cell) is off the clock too.
    let within = |printed: f64, t: f64| (printed - t).abs() <= 1e-6 * t.abs().max(step) + 1e-9;
    let number = |v: f64| v.is_finite() || (options.allow_gaps && v.is_nan());
    for &k in kept {
        let clock_cells = &out.values[2 * k];
        // 64 rows at a time without a branch per cell, so that the loop is vectorised; the
        // cells off the clock are looked for only where there are some.
        for (at, (printed, times)) in clock_cells.chunks(64).zip(time.chunks(64)).enumerate() {
            let all_within = (printed.iter().zip(times))
                .fold(true, |all, (&printed, &t)| all & within(printed, t));
            if !all_within {
                off_clock.extend(
                    (printed.iter().zip(times).enumerate())
                        .filter(|(_, (&printed, &t))| !within(printed, t))
                        .map(|(row, _)| (64 * at + row, k)),
                );
            }
        }
        let values = std::mem::take(&mut out.values[2 * k + 1]);
        let numbers = values.iter().fold(true, |all, &v| all & number(v));
        if !numbers {
            return None;
        }
        columns.push(values);
    }
    // Those are checked on their text as the rows read one by one check them (a clock printed
    // with 7 decimals, as Discover prints it, is 5e-8 s off in its first rows): their lines
    // found in order, line numbers as the block reader counts them.
    if off_clock.is_empty() {
        return Some((time, columns));
    }
    let (rows, first_line) = text?;
    off_clock.sort_unstable();
    let mut lines = crate::text::lines(rows).zip(first_line..).peekable();
    // The cells of the row last split: a row's channels are off the clock together.
    let mut split: (usize, Vec<&str>) = (usize::MAX, Vec::new());
    for (row, k) in off_clock {
        let number = out.lines[row];
        if split.0 != row {
            while lines.next_if(|&(_, n)| n < number).is_some() {}
            let (line, _) = lines.peek().copied().filter(|&(_, n)| n == number)?;
            split = (row, cells(line));
        }
        let cell = split.1.get(2 * k).copied().unwrap_or("");
        let sample = (time[row], start, step, 1.0 / step);
        check_clock(path, (cell, first + row), sample, &String::new).ok()?;
    }
    Some((time, columns))
}

/// The table of the kept channels (those at the `fastest` rate) from their clock and values,
/// checked against the header's points; the others named in a note.
fn pairs_table(
    path: &Path,
    (channels, kept, fastest): (&[Channel], &[usize], f64),
    points: Option<usize>,
    (time, columns): (Vec<f64>, Vec<Vec<f64>>),
    software: &str,
) -> Result<Table> {
    let same_rate = |c: &Channel| (c.rate_hz - fastest).abs() <= 1e-9 * fastest;
    if time.is_empty() {
        return Err(Error::in_file(
            path,
            format!("a {software} export without data rows"),
        ));
    }
    if let Some(points) = points {
        if points != time.len() {
            return Err(Error::in_file(
                path,
                format!(
                    "the header says {points} points at {fastest} Hz, but {} rows hold them (truncated file?)",
                    time.len()
                ),
            ));
        }
    }
    let labels = kept.iter().map(|&k| channels[k].name.clone()).collect();
    let mut table = Table::new(time, labels, columns).map_err(|e| e.with_path(path))?;
    table.units = kept.iter().map(|&k| channels[k].unit.clone()).collect();
    table.source = Some(path.to_path_buf());
    let left_out: Vec<String> = channels
        .iter()
        .filter(|c| !same_rate(c))
        .map(|c| format!("{} ({} Hz)", c.name, c.rate_hz))
        .collect();
    if !left_out.is_empty() {
        table.notes.push(format!(
            "a {software} export: the {} channel(s) at {fastest} Hz were read; {} slower one(s) left out: {}",
            kept.len(),
            left_out.len(),
            left_out.join(", ")
        ));
    }
    Ok(table)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Cell `column` of data row `row` (0-based; the data rows from byte `rows_start`)
    /// replaced by `cell`.
    fn edit(bytes: &mut Vec<u8>, rows_start: usize, (row, column): (usize, usize), cell: &str) {
        let mut at = rows_start;
        for _ in 0..row {
            at += memchr::memchr(b'\n', &bytes[at..]).unwrap() + 1;
        }
        for _ in 0..column {
            at += memchr::memchr(b',', &bytes[at..]).unwrap() + 1;
        }
        let end = at
            + bytes[at..]
                .iter()
                .position(|b| matches!(b, b',' | b'\r' | b'\n'))
                .unwrap();
        bytes.splice(at..end, cell.bytes());
    }

    /// `read` with the rows read one by one, not by the block reader.
    pub(crate) fn one_by_one<T>(read: impl FnOnce() -> T) -> T {
        FAST_PAIRS.with(|f| f.set(false));
        let out = read();
        FAST_PAIRS.with(|f| f.set(true));
        out
    }

    /// A Delsys export (`fixture`, its data rows from the byte `rows_start` gives, a kept
    /// channel's time and value in `kept_columns`, a slower channel's value in `slow_column`)
    /// read by `read` with the block reader and without: the fixture, 1500 mutants of its
    /// rows (LF and CRLF) and edits the mutants seldom make (a kept value or time empty or
    /// not a finite number, a slower channel's cell not a number, before and after the slower
    /// channels end, a blank line, no last line end), gaps allowed and not. Each gives the
    /// same table (Debug: every value exact, NaN as NaN) or the same error both ways, and
    /// the block reader gives the table for more than `least` of them.
    pub(crate) fn check_rows_by_blocks(
        fixture: &str,
        read: fn(&Path, &ReadOptions) -> Result<Table>,
        rows_start: fn(&[u8]) -> usize,
        (kept_columns, slow_column): ((usize, usize), usize),
        least: usize,
    ) {
        let name = fixture;
        let fixture = std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../tests/fixtures")
                .join(name),
        )
        .unwrap();
        let lf = String::from_utf8_lossy(&fixture).replace("\r\n", "\n");
        let (time, value) = kept_columns;
        type Edit = Box<dyn Fn(&mut Vec<u8>)>;
        let mut edits: Vec<Edit> = Vec::new();
        for row in [5, 600] {
            for (column, cell) in [
                (value, ""),
                (value, "NaN"),
                (value, "-nan"),
                (value, "inf"),
                (value, "-Infinity"),
                (time, ""),
                (time, "NaN"),
                (0, "inf"),
                (slow_column, "abc"),
                (slow_column, "1e999"),
            ] {
                edits.push(Box::new(move |b: &mut Vec<u8>| {
                    edit(b, rows_start(b), (row, column), cell)
                }));
            }
        }
        edits.push(Box::new(move |b: &mut Vec<u8>| {
            let at = rows_start(b) + 4800;
            let at = at + memchr::memchr(b'\n', &b[at..]).unwrap() + 1;
            b.splice(at..at, ",,,,,,,,,,,,,\n".bytes());
        }));
        edits.push(Box::new(|b: &mut Vec<u8>| {
            b.pop();
        }));
        let charset = b"0123456789.,-+eE \r\n\tNan\"";
        let mut next = crate::text::tests::xorshift(0x5eed_de15_0000_0001);
        let dir = std::env::temp_dir().join(format!(
            "myodyn_pairs_{}_{}",
            fixture.len(),
            std::process::id()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("export.csv");
        let (mut by_blocks, mut streamed, mut read_ok) = (0, 0, 0);
        for mutant in 0..1500 + 3 * edits.len() {
            let mut bytes = lf.clone().into_bytes();
            if mutant % 3 == 1 {
                // Delsys's programs run on Windows: CRLF.
                bytes = lf.replace('\n', "\r\n").into_bytes();
            }
            if mutant >= 1500 {
                edits[(mutant - 1500) / 3](&mut bytes);
            } else if mutant > 1 {
                let start = rows_start(&bytes);
                let end = bytes.len();
                crate::text::tests::mutate(&mut bytes, start..end, charset, &mut next);
            }
            std::fs::write(&path, &bytes).unwrap();
            for allow_gaps in [false, true] {
                let options = ReadOptions {
                    allow_gaps,
                    ..ReadOptions::default()
                };
                let before = (BY_BLOCKS.with(|c| c.get()), STREAMED.with(|c| c.get()));
                let fast = read(&path, &options);
                by_blocks += BY_BLOCKS.with(|count| count.get()) - before.0;
                streamed += STREAMED.with(|count| count.get()) - before.1;
                let slow = one_by_one(|| read(&path, &options));
                let start = rows_start(&bytes);
                let context = String::from_utf8_lossy(&bytes[start..start + 300]);
                match (&fast, &slow) {
                    (Ok(a), Ok(b)) => assert_eq!(format!("{a:?}"), format!("{b:?}"), "{context}"),
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{context}"),
                    _ => panic!("{fast:?} against {slow:?}\n{context}"),
                }
                read_ok += usize::from(slow.is_ok());
            }
        }
        std::fs::remove_dir_all(&dir).ok();
        eprintln!("{name}: {by_blocks} by blocks ({streamed} a block at a time), {read_ok} read");
        // Both paths are exercised, and the reads a block at a time.
        assert!(
            by_blocks > least && streamed > least && read_ok > least,
            "{by_blocks} by blocks ({streamed} a block at a time), {read_ok} read"
        );
    }

    #[test]
    fn an_export_read_a_block_at_a_time_as_read_whole() {
        let fixture = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/emgworks_export.csv"
        ))
        .unwrap();
        let dir = std::env::temp_dir().join(format!("myodyn_emgworks_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("export.csv");
        let lf = String::from_utf8_lossy(&fixture).replace("\r\n", "\n");
        // As written (Latin-1, LF), as UTF-8 with CRLF, and with a byte-order mark.
        let crlf = lf.replace('\n', "\r\n").into_bytes();
        let marked = [b"\xEF\xBB\xBF".as_slice(), lf.as_bytes()].concat();
        for bytes in [fixture.clone(), crlf, marked] {
            std::fs::write(&path, &bytes).unwrap();
            for allow_gaps in [false, true] {
                let options = ReadOptions {
                    allow_gaps,
                    ..ReadOptions::default()
                };
                let by_blocks = emgworks_by_blocks(&path, &options).expect("read by blocks");
                let whole = one_by_one(|| read_emgworks(&path, &options)).unwrap();
                assert_eq!(format!("{by_blocks:?}"), format!("{whole:?}"));
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn data_rows_read_by_blocks_as_one_by_one() {
        // The data rows: from the line after the header row (`X[s],…`).
        fn rows_start(bytes: &[u8]) -> usize {
            let header = memchr::memmem::find(bytes, b"\nX[s],").unwrap() + 1;
            header + memchr::memchr(b'\n', &bytes[header..]).unwrap() + 1
        }
        // EMG 10 in columns 0 and 1, EMG 11 in 6 and 7; ACC.X 10's values in 3.
        check_rows_by_blocks(
            "emgworks_export.csv",
            read_emgworks,
            rows_start,
            ((6, 7), 3),
            400,
        );
    }

    #[test]
    fn a_label_line_gives_name_rate_points_start_and_unit() {
        let c = parse_label(
            Path::new("x.csv"),
            1,
            "Label: Mini sensor 10: EMG 10 Sampling frequency: 1.259259e+003 Number of points: 81141 start: 0.000000e+000 Unit: V Domain Unit: s",
        )
        .unwrap();
        assert_eq!(c.name, "Mini sensor 10: EMG 10");
        assert_eq!(c.rate_hz, 1259.259);
        assert_eq!(c.points, Some(81141));
        assert_eq!(c.start_s, Some(0.0));
        assert_eq!(c.unit.as_deref(), Some("V"));
        let gyro = parse_label(
            Path::new("x.csv"),
            2,
            "Label: Mini sensor 10: GYRO.X 10 Sampling frequency: 1.481481e+002 Number of points: 9546 start: 0.000000e+000 Unit: °/s Domain Unit: s",
        )
        .unwrap();
        assert_eq!(gyro.unit.as_deref(), Some("°/s"));
        let err = parse_label(Path::new("x.csv"), 3, "Label: EMG 1 Unit: V").unwrap_err();
        assert!(
            err.to_string().contains("sampling frequency") && err.to_string().contains("line 3")
        );
    }
}
