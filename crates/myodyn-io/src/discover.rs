//! Delsys Trigno Discover CSV exports (Trigno Avanti sensors; Discover 1.x–2.x): key lines
//! (`Application:, Trigno Discover (2.1.0.7)`, `Date/Time:`, `Collection Length (seconds):`),
//! a row of sensor names written over the first column of each sensor's block, a row of sensor
//! modes, a row of column names pairing `<channel> Time Series (s)` with `<channel> (<unit>)`
//! for every channel, a row of rates (`1259.2593 Hz` under each value column), in 2.x a row of
//! sample periods, then one row per sample of the fastest channels — each channel with its own
//! time cell, the slower channels' cells empty past their end, and columns to the right (a
//! markers table) that are not channels.
//!
//! Read as EMGworks exports are (`emgworks::read_pairs`; a block at a time where the rows
//! allow it, `discover_by_blocks`): the channels at the highest rate (the EMG: ~1259 to
//! ~4370 Hz against the IMU's ~148 Hz) on one clock from the first time cell, checked against
//! each kept channel's own time cells; the slower channels left out and named in a note. A channel is named as Discover names it (`EMG 1`) where that is unique,
//! else by its sensor too (`Avanti Sensor 3 (89563): EMG 1`); units come from the names.

use crate::emgworks::{cells, fastest_rate, read_pairs, Channel, PairRows};
use crate::error::{Error, Result};
use crate::table::Table;
use crate::text::ReadOptions;
use std::path::Path;

const TIME_SERIES: &str = "Time Series (s)";

/// The export's name in notes and errors.
const SOFTWARE: &str = "Delsys Trigno Discover";

/// Lines that may hold the head: the row of column names within the first 40, then the rows
/// of rates and of sample periods.
const HEAD_LINES: usize = 43;

/// Whether a file's first line is a Trigno Discover export's.
pub(crate) fn is_discover(first_line: &str) -> bool {
    let line = first_line.trim_start_matches('\u{feff}').trim_start();
    line.starts_with("Application:") && line.contains("Trigno Discover")
}

/// `EMG 1 (mV)` → (`EMG 1`, `mV`); a name without a unit in brackets keeps its whole text.
fn name_and_unit(cell: &str) -> (String, Option<String>) {
    match (cell.rfind('('), cell.ends_with(')')) {
        (Some(open), true) if open > 0 => (
            cell[..open].trim().to_string(),
            Some(cell[open + 1..cell.len() - 1].trim().to_string()).filter(|u| !u.is_empty()),
        ),
        _ => (cell.trim().to_string(), None),
    }
}

/// What a Discover export's head says: its channels (named), the index among its lines of
/// the first data row, and the collection length where given.
struct Head {
    channels: Vec<Channel>,
    data_from: usize,
    length_s: Option<f64>,
}

/// The head of an export from its first lines (numbered; `text` is the file's beginning).
fn read_head(path: &Path, text: &str, lines: &[(usize, &str)]) -> Result<Head> {
    // The column names are within the first 40 lines.
    let Some(names_at) = lines
        .iter()
        .take(HEAD_LINES - 3)
        .position(|(_, l)| cells(l).iter().any(|c| c.ends_with(TIME_SERIES)))
    else {
        let hint = if text.lines().take(10).any(|l| l.contains(';')) {
            " (this file is separated by semicolons: export it with commas)"
        } else {
            ""
        };
        return Err(Error::in_file(
            path,
            format!("a Trigno Discover export without its row of column names ('EMG 1 {TIME_SERIES}', 'EMG 1 (mV)', …){hint}"),
        ));
    };
    let (names_line, names_text) = lines[names_at];
    let names = cells(names_text);
    // Sensor names: the line above the names, or above the sensor modes' line.
    let sensor_row = match names_at.checked_sub(1).map(|i| lines[i].1) {
        Some(modes) if modes.trim_start().starts_with("sensor mode") => {
            names_at.checked_sub(2).map(|i| cells(lines[i].1))
        }
        Some(row) => Some(cells(row)),
        None => None,
    }
    .filter(|row| !row.first().is_some_and(|c| c.ends_with(':')));
    let Some((rates_line, rates_text)) = lines.get(names_at + 1).copied() else {
        return Err(Error::at(
            path,
            format!("line {}", names_line + 1),
            "the export ends before its row of rates ('1259.2593 Hz' under each channel)",
        ));
    };
    let rates = cells(rates_text);

    let mut channels: Vec<Channel> = Vec::new();
    for k in 0.. {
        let (time_cell, value_cell) = match (names.get(2 * k), names.get(2 * k + 1)) {
            (Some(t), Some(v)) if t.ends_with(TIME_SERIES) => (*t, *v),
            // Past the channels: empty columns, or a markers table.
            _ => break,
        };
        let (name, unit) = name_and_unit(value_cell);
        if time_cell.trim_end_matches(TIME_SERIES).trim() != name {
            return Err(Error::at(
                path,
                format!("line {names_line}, column {}", 2 * k + 1),
                format!("'{time_cell}' is not the time column of the channel beside it ('{value_cell}')"),
            ));
        }
        let rate_cell = rates.get(2 * k + 1).copied().unwrap_or("");
        let rate_hz = crate::text::rate_hz(rate_cell).ok_or_else(|| {
                Error::at(
                    path,
                    format!("line {rates_line}, column {}", 2 * k + 2),
                    format!("channel '{name}': rate '{rate_cell}', expected its rate in Hz (e.g. '1259.2593 Hz')"),
                )
            })?;
        channels.push(Channel {
            name,
            rate_hz,
            points: None,
            start_s: None,
            unit,
        });
    }
    if channels.is_empty() {
        return Err(Error::at(
            path,
            format!("line {names_line}"),
            format!(
                "no channel: the row of column names does not start with '<channel> {TIME_SERIES}'"
            ),
        ));
    }
    // A name several sensors share (each sensor's `EMG 1`) is qualified by its sensor.
    let sensors = crate::text::carried_forward(
        sensor_row.as_deref().unwrap_or(&[]),
        (0..channels.len()).map(|k| 2 * k),
    );
    let as_written: Vec<String> = channels.iter().map(|c| c.name.clone()).collect();
    let (names, repeated) = crate::text::qualified_names(&as_written, &sensors, ": ");
    if let Some(k) = repeated {
        return Err(Error::at(
            path,
            format!("line {names_line}"),
            format!(
                "channel '{}' is named twice; rename a sensor in Trigno Discover",
                names[k]
            ),
        ));
    }
    for (channel, name) in channels.iter_mut().zip(names) {
        channel.name = name;
    }
    // 2.x writes each channel's sample period under its rate: no data.
    let mut data_from = names_at + 2;
    if lines
        .get(data_from)
        .is_some_and(|(_, l)| cells(l).first().is_some_and(|c| c.is_empty()))
    {
        data_from += 1;
    }
    // The collection length gives the fastest channels' samples: fewer rows is a cut file.
    let length_s = lines.iter().take(names_at).find_map(|(_, l)| {
        let row = cells(l);
        (row.first() == Some(&"Collection Length (seconds):"))
            .then(|| row.get(1).and_then(|c| c.parse::<f64>().ok()))
            .flatten()
    });
    Ok(Head {
        channels,
        data_from,
        length_s,
    })
}

/// Read a Trigno Discover CSV export (see the module's text).
pub(crate) fn read_discover(path: &Path, options: &ReadOptions) -> Result<Table> {
    if crate::emgworks::fast_pairs() {
        if let Some(table) = discover_by_blocks(path, options) {
            return Ok(table);
        }
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let text = crate::text::utf8_or_latin1(&bytes);
    let numbered = || {
        crate::text::lines(&text)
            .enumerate()
            .map(|(i, l)| (i + 1, l))
    };
    let lines: Vec<(usize, &str)> = numbered().take(HEAD_LINES).collect();
    let head = read_head(path, &text, &lines)?;
    let mut table = read_pairs(
        path,
        options,
        &head.channels,
        (numbered().skip(head.data_from), Some(&text)),
        SOFTWARE,
    )?;
    finish(path, &head, &mut table)?;
    Ok(table)
}

/// The table's time label, and its rows checked against the collection length.
fn finish(path: &Path, head: &Head, table: &mut Table) -> Result<()> {
    table.time_label = format!("{} {TIME_SERIES}", head.channels[0].name);
    let fastest = fastest_rate(&head.channels);
    if let Some(length_s) = head.length_s.filter(|l| l.is_finite() && *l > 0.0) {
        let expected = (length_s * fastest).round();
        if (table.n_rows() as f64) + 1.0 < expected {
            return Err(Error::in_file(
                path,
                format!(
                    "the collection length of {length_s} s at {fastest} Hz is {expected} samples, but {} rows hold them (truncated file?)",
                    table.n_rows()
                ),
            ));
        }
    }
    Ok(())
}

/// An export read a block at a time (the text never held whole): the head and the rows
/// before the first of just the channels' cells (those carrying a markers table) read one
/// by one, then the rest by the block reader, as [`read_pairs`] reads them from the whole
/// text. None wherever anything is not as that reads it without a word — a row the block
/// reader refuses, a value not a number, a time cell off the clock by more than a millionth
/// past the first block (whose text is kept), an error — and the export is then read whole,
/// whose table or error it is.
fn discover_by_blocks(path: &Path, options: &ReadOptions) -> Option<Table> {
    let mut blocks = crate::blocks::Blocks::open(path).ok()?;
    // Any error here sends the export to be read whole, which gives its own.
    let read_whole = || Error::in_file(path, "read whole");
    let (head, before_blocks, first_block_line) = blocks
        .head(path, |bytes, at_end| {
            let text = crate::text::utf8_or_latin1(bytes);
            let lines: Vec<(usize, &str)> = (crate::text::lines(&text).enumerate())
                .map(|(i, l)| (i + 1, l))
                .collect();
            if !at_end && lines.len() <= HEAD_LINES {
                return Ok(None);
            }
            let head = read_head(path, &text, &lines[..lines.len().min(HEAD_LINES)])?;
            let width = 2 * head.channels.len();
            let wide = |line: &str| memchr::memchr_iter(b',', line.as_bytes()).count() + 1;
            let Some(first) =
                (lines.iter().skip(head.data_from)).position(|&(_, l)| wide(l) == width)
            else {
                // Read on to the first row of just the channels' cells; an export without
                // one is read whole.
                return if at_end { Err(read_whole()) } else { Ok(None) };
            };
            let first = head.data_from + first;
            let before: Vec<(usize, String)> = (lines[head.data_from..first].iter())
                .map(|&(number, line)| (number, line.to_string()))
                .collect();
            let number = lines[first].0;
            // Through the line end before that row (Latin-1 keeps every byte one character,
            // so its lines are the bytes' lines).
            let used = match number - 1 {
                0 => 0,
                ends => {
                    let end = memchr::memchr_iter(b'\n', bytes).nth(ends - 1);
                    end.ok_or_else(read_whole)? + 1
                }
            };
            Ok(Some(((head, before, number), used)))
        })
        .ok()?;
    let mut rows = PairRows::new(path, options, &head.channels).ok()?;
    for (number, line) in &before_blocks {
        rows.push(*number, line).ok()?;
    }
    // The collection length says the rows to come.
    let fastest = fastest_rate(&head.channels);
    let rows_said = head.length_s.map(|l| (l * fastest).round() as usize);
    rows.rest_by_blocks(&mut blocks, first_block_line, rows_said)?;
    let mut table = rows.table(SOFTWARE).ok()?;
    finish(path, &head, &mut table).ok()?;
    Some(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_rows_read_by_blocks_as_one_by_one() {
        // The data rows: after the row of sample periods (`, 0.000794 s, …`).
        fn rows_start(bytes: &[u8]) -> usize {
            let periods = memchr::memmem::find(bytes, b"\n, 0.000794 s").unwrap() + 1;
            periods + memchr::memchr(b'\n', &bytes[periods..]).unwrap() + 1
        }
        // Sensor 1's EMG in columns 0 and 1, sensor 3's in 4 and 5; ACC X's values in 3. Its
        // first two rows carry the markers table: read one by one, the rest by blocks.
        crate::emgworks::tests::check_rows_by_blocks(
            "discover_export.csv",
            read_discover,
            rows_start,
            ((4, 5), 3),
            400,
        );
    }

    #[test]
    fn a_long_export_read_a_block_at_a_time_as_read_whole() {
        use crate::emgworks::{tests::one_by_one, STREAMED};
        let fixture = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/discover_export.csv"
        ))
        .unwrap();
        let fixture = String::from_utf8_lossy(&fixture).replace("\r\n", "\n");
        // The head and the two rows with the markers table, then 2.4 MB of rows (the first
        // block is 1 MB): 7-decimal clocks, off by more than a millionth in the first rows.
        let (rate, rows) = (1259.2593, 40_000);
        let mut text: String = fixture.lines().take(10).map(|l| format!("{l}\n")).collect();
        text = text.replace(
            "Collection Length (seconds):, 0.7941",
            &format!("Collection Length (seconds):, {:.4}", rows as f64 / rate),
        );
        for row in 2..rows {
            let t = row as f64 / rate;
            let (a, b) = ((row * 7919 % 20001) as f64, (row * 104729 % 30011) as f64);
            let (a, b) = (a * 1e-7 - 0.001, 0.0015 - b * 1e-7);
            text.push_str(&format!("{t:.7}, {a:.7}, , , {t:.7}, {b:.7}, , \n"));
        }
        let dir = std::env::temp_dir().join(format!("myodyn_discover_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("export.csv");
        let options = ReadOptions::default();
        let late_row = format!("{:.7}, ", 30_000.0 / rate);
        for edited in [false, true] {
            let text = if edited {
                // A time cell past the first block off the clock: the same error both ways.
                text.replacen(&late_row, "23.8000000, ", 1)
            } else {
                text.clone()
            };
            std::fs::write(&path, &text).unwrap();
            let before = STREAMED.with(|count| count.get());
            let fast = read_discover(&path, &options);
            let streamed = STREAMED.with(|count| count.get()) - before;
            let whole = one_by_one(|| read_discover(&path, &options));
            match (&fast, &whole) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(format!("{a:?}"), format!("{b:?}"));
                    assert_eq!(a.n_rows(), rows);
                    assert_eq!(streamed, 1);
                }
                (Err(a), Err(b)) => {
                    assert!(edited, "{a}");
                    assert_eq!(a.to_string(), b.to_string());
                    assert!(a.to_string().contains("line 30009"), "{a}");
                    assert_eq!(streamed, 0);
                }
                _ => panic!("{fast:?} against {whole:?}"),
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_column_name_gives_channel_and_unit() {
        assert_eq!(
            name_and_unit("EMG 1 (mV)"),
            ("EMG 1".to_string(), Some("mV".to_string()))
        );
        assert_eq!(
            name_and_unit("GYRO X (deg/s)"),
            ("GYRO X".to_string(), Some("deg/s".to_string()))
        );
        assert_eq!(name_and_unit("Analog A"), ("Analog A".to_string(), None));
        assert!(is_discover("Application:, Trigno Discover (2.1.0.7)"));
        assert!(!is_discover("Label: EMG 1 Sampling frequency: 1259"));
    }
}
