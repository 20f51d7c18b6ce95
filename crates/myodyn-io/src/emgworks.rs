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
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    // EMGworks, a Windows program, may write its units (°/s) in Latin-1 rather than UTF-8.
    let text = crate::text::utf8_or_latin1(&bytes);
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let mut channels: Vec<Channel> = Vec::new();
    let header = loop {
        let Some((number, line)) = lines.next() else {
            return Err(Error::in_file(
                path,
                "an EMGworks export without its header row (X[s], then each channel's name)",
            ));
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
    let (header_line, header) = header;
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
    // The data rows' text, after the header row's line end, for the block reader.
    let after_header = header.as_ptr() as usize - text.as_ptr() as usize + header.len();
    let rest = &text[after_header..];
    let rows = rest
        .strip_prefix("\r\n")
        .or_else(|| rest.strip_prefix('\n'))
        .unwrap_or(rest);
    let mut table = read_pairs(
        path,
        options,
        &channels,
        (lines, Some((rows, header_line + 1))),
        "Delsys EMGworks",
    )?;
    table.time_label = "X[s]".to_string();
    Ok(table)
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
/// The rows come as (numbered) lines and, where every line has one cell per column, as the
/// text of those lines and the first one's number: then they are read by the block reader
/// ([`pairs_by_blocks`]) where it can.
pub(crate) fn read_pairs<'a>(
    path: &Path,
    options: &ReadOptions,
    channels: &[Channel],
    (lines, rows_text): (
        impl Iterator<Item = (usize, &'a str)>,
        Option<(&str, usize)>,
    ),
    software: &str,
) -> Result<Table> {
    let fastest = channels.iter().map(|c| c.rate_hz).fold(0.0, f64::max);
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
    let mut start_s = first.start_s;
    let step = 1.0 / fastest;
    let fast = rows_text
        .filter(|_| FAST_PAIRS.with(|f| f.get()))
        .and_then(|rows| {
            let clock = Clock {
                start_s,
                step,
                width: 2 * channels.len(),
            };
            pairs_by_blocks(path, options, &kept, clock, rows)
        });
    if let Some((time, columns)) = fast {
        return pairs_table(
            path,
            (channels, &kept, fastest),
            first.points,
            (time, columns),
            software,
        );
    }
    let mut time = Vec::new();
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); kept.len()];
    let mut ended_at: Option<usize> = None;
    for (number, line) in lines {
        let row = cells(line);
        if row.iter().all(|c| c.is_empty()) {
            continue;
        }
        let cell = |k: usize, offset: usize| row.get(2 * k + offset).copied().unwrap_or("");
        // Past the fastest channels' last point their cells are empty too.
        if kept
            .iter()
            .all(|&k| cell(k, 0).is_empty() && cell(k, 1).is_empty())
        {
            ended_at.get_or_insert(number);
            continue;
        }
        if let Some(end) = ended_at {
            return Err(Error::at(
                path,
                format!("line {number}"),
                format!("the channels at {fastest} Hz have values again after their cells ended at line {end}"),
            ));
        }
        let index = time.len();
        if start_s.is_none() {
            // The clock starts at the first time cell (the header gives no start).
            let clock = cell(first_kept, 0);
            start_s = Some(
                clock
                    .parse::<f64>()
                    .ok()
                    .filter(|t| t.is_finite())
                    .ok_or_else(|| {
                        Error::at(
                            path,
                            format!("line {number}, channel '{}'", first.name),
                            format!("time cell '{clock}' is not a number"),
                        )
                    })?,
            );
        }
        let start = start_s.unwrap_or(0.0);
        let t = start + index as f64 * step;
        // The channels of one clock print the same time cell: one that the channel before
        // printed alike has passed the checks already.
        let mut checked_clock: Option<&str> = None;
        for (j, &k) in kept.iter().enumerate() {
            let name = &channels[k].name;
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
            columns[j].push(parsed);
        }
        time.push(t);
    }
    pairs_table(
        path,
        (channels, &kept, fastest),
        first.points,
        (time, columns),
        software,
    )
}

thread_local! {
    /// Whether the block reader may read the data rows (tests compare it with the rows read
    /// one by one).
    static FAST_PAIRS: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
}

/// The clock of [`pairs_by_blocks`]: its start where the header gives one (else the first
/// time cell's), the step between samples, and the cells in a row.
struct Clock {
    start_s: Option<f64>,
    step: f64,
    width: usize,
}

/// The kept channels' clock and values from the data rows' text (its first line numbered as
/// given) read by the block reader (`text::parse_block`, every value bit for bit
/// `str::parse`'s), as the rows read one by one give them. None wherever that reader refuses
/// a row, a value is not a number (or a gap where gaps are allowed), or a time cell is off
/// the clock by more than a millionth of its time (or of a step), plus a nanosecond: the
/// rows read one by one check those cells against half their last printed digit, which needs
/// their text, and give the table or the error. That tolerance is never below this one, so
/// every row that passes here passes there.
fn pairs_by_blocks(
    path: &Path,
    options: &ReadOptions,
    kept: &[usize],
    clock: Clock,
    (rows, first_line): (&str, usize),
) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let labels: Vec<String> = (0..clock.width).map(|k| format!("column {k}")).collect();
    // The slower channels' cells are empty past their end: gaps to the block reader, and left
    // out. The kept channels' values are checked below against the caller's options.
    let with_gaps = ReadOptions {
        allow_gaps: true,
        ..options.clone()
    };
    let format = crate::text::RowFormat {
        path,
        labels: &labels,
        time_index: 2 * kept[0],
        options: &with_gaps,
        fields: crate::text::Fields::Comma,
    };
    let mut out = crate::text::Columns::new(clock.width);
    crate::text::parse_block(&format, rows.as_bytes(), first_line, &mut out).ok()?;
    let first_time = *out.values[2 * kept[0]].first()?;
    let start = match clock.start_s {
        Some(start) => start,
        None => Some(first_time).filter(|t| t.is_finite())?,
    };
    let step = clock.step;
    let time: Vec<f64> = (0..out.lines.len())
        .map(|index| start + index as f64 * step)
        .collect();
    let mut columns = Vec::with_capacity(kept.len());
    for &k in kept {
        let on_clock = out.values[2 * k]
            .iter()
            .zip(&time)
            .all(|(printed, t)| (printed - t).abs() <= 1e-6 * t.abs().max(step) + 1e-9);
        let values = std::mem::take(&mut out.values[2 * k + 1]);
        let numbers = values
            .iter()
            .all(|v| v.is_finite() || (options.allow_gaps && v.is_nan()));
        if !(on_clock && numbers) {
            return None;
        }
        columns.push(values);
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
mod tests {
    use super::*;

    #[test]
    fn data_rows_read_by_blocks_as_one_by_one() {
        let fixture = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/emgworks_export.csv"
        ))
        .unwrap();
        // The data rows: from the line after the header row (`X[s],…`) to the end.
        fn rows_start(bytes: &[u8]) -> usize {
            let header = memchr::memmem::find(bytes, b"\nX[s],").unwrap() + 1;
            header + memchr::memchr(b'\n', &bytes[header..]).unwrap() + 1
        }
        let charset = b"0123456789.,-+eE \r\n\tNan\"";
        let mut next = crate::text::tests::xorshift(0x5eed_de15_0000_0001);
        let dir = std::env::temp_dir().join(format!("myodyn_emgworks_rows_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("export.csv");
        // Cell `column` of data row `row` (0-based) replaced by `cell`.
        fn edit(bytes: &mut Vec<u8>, row: usize, column: usize, cell: &str) {
            let mut at = rows_start(bytes);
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
        // Edits the mutants seldom make: a kept channel's value (column 1 or 7) or time
        // (column 6) empty or not a finite number, a slower channel's cell (column 3) not a
        // number at all, before and after the slower channels end (row 118), a blank line,
        // no line end at the end.
        type Edit = Box<dyn Fn(&mut Vec<u8>)>;
        let mut edits: Vec<Edit> = Vec::new();
        for row in [5, 600] {
            for (column, cell) in [
                (1, ""),
                (7, "NaN"),
                (1, "-nan"),
                (7, "inf"),
                (1, "-Infinity"),
                (6, ""),
                (6, "NaN"),
                (0, "inf"),
                (3, "abc"),
                (3, "1e999"),
            ] {
                edits.push(Box::new(move |b: &mut Vec<u8>| edit(b, row, column, cell)));
            }
        }
        edits.push(Box::new(|b: &mut Vec<u8>| {
            let at = rows_start(b) + 40 * 120;
            let at = at + memchr::memchr(b'\n', &b[at..]).unwrap() + 1;
            b.splice(at..at, ",,,,,,,,,,,,,\n".bytes());
        }));
        edits.push(Box::new(|b: &mut Vec<u8>| {
            b.pop();
        }));
        let (mut by_blocks, mut read) = (0, 0);
        for mutant in 0..1500 + 3 * edits.len() {
            let mut bytes = fixture.clone();
            if mutant % 3 == 1 {
                // EMGworks on Windows: CRLF.
                bytes = String::from_utf8_lossy(&fixture)
                    .replace('\n', "\r\n")
                    .into_bytes();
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
                let fast = read_emgworks(&path, &options);
                FAST_PAIRS.with(|f| f.set(false));
                let slow = read_emgworks(&path, &options);
                FAST_PAIRS.with(|f| f.set(true));
                let start = rows_start(&bytes);
                let context = String::from_utf8_lossy(&bytes[start..start + 300]);
                match (&fast, &slow) {
                    // Debug prints every value exactly (NaN as NaN).
                    (Ok(a), Ok(b)) => assert_eq!(format!("{a:?}"), format!("{b:?}"), "{context}"),
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                    _ => panic!("{fast:?} against {slow:?}\n{context}"),
                }
                read += usize::from(slow.is_ok());
                // Whether the block reader gave the table, as read_pairs asks it.
                let text = crate::text::utf8_or_latin1(&bytes);
                let channels: Vec<Channel> = text
                    .lines()
                    .enumerate()
                    .take_while(|(_, l)| l.starts_with("Label:"))
                    .map(|(i, l)| {
                        let content = l.trim_end_matches(',');
                        parse_label(&path, i + 1, content).unwrap()
                    })
                    .collect();
                let kept: Vec<usize> = (0..channels.len())
                    .filter(|&k| channels[k].rate_hz > 1000.0)
                    .collect();
                let clock = Clock {
                    start_s: Some(0.0),
                    step: 1.0 / channels[kept[0]].rate_hz,
                    width: 2 * channels.len(),
                };
                let start = rows_start(text.as_bytes());
                let rows = (&text[start..], 1);
                by_blocks +=
                    usize::from(pairs_by_blocks(&path, &options, &kept, clock, rows).is_some());
            }
        }
        std::fs::remove_dir_all(&dir).ok();
        // Both paths are exercised.
        assert!(
            by_blocks > 400 && read > 700,
            "{by_blocks} by blocks, {read} read"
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
