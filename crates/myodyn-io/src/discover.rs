//! Delsys Trigno Discover CSV exports (Trigno Avanti sensors; Discover 1.x–2.x): key lines
//! (`Application:, Trigno Discover (2.1.0.7)`, `Date/Time:`, `Collection Length (seconds):`),
//! a row of sensor names written over the first column of each sensor's block, a row of sensor
//! modes, a row of column names pairing `<channel> Time Series (s)` with `<channel> (<unit>)`
//! for every channel, a row of rates (`1259.2593 Hz` under each value column), in 2.x a row of
//! sample periods, then one row per sample of the fastest channels — each channel with its own
//! time cell, the slower channels' cells empty past their end, and columns to the right (a
//! markers table) that are not channels.
//!
//! Read as EMGworks exports are (`emgworks::read_pairs`): the channels at the highest rate
//! (the EMG: ~1259 to ~4370 Hz against the IMU's ~148 Hz) on one clock from the first time
//! cell, checked against each kept channel's own time cells; the slower channels left out and
//! named in a note. A channel is named as Discover names it (`EMG 1`) where that is unique,
//! else by its sensor too (`Avanti Sensor 3 (89563): EMG 1`); units come from the names.

use crate::emgworks::{cells, read_pairs, Channel};
use crate::error::{Error, Result};
use crate::table::Table;
use crate::text::ReadOptions;
use std::path::Path;

const TIME_SERIES: &str = "Time Series (s)";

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

/// Read a Trigno Discover CSV export (see the module's text).
pub(crate) fn read_discover(path: &Path, options: &ReadOptions) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let text = crate::text::utf8_or_latin1(&bytes);
    let numbered = || crate::text::lines(&text).enumerate().map(|(i, l)| (i + 1, l));
    // The head's lines: the column names are within the first 40, then the rates and the
    // periods; the data follow.
    let lines: Vec<(usize, &str)> = numbered().take(HEAD_LINES).collect();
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
    let mut table = read_pairs(
        path,
        options,
        &channels,
        (numbered().skip(data_from), Some(&text)),
        "Delsys Trigno Discover",
    )?;
    table.time_label = format!("{} {TIME_SERIES}", channels[0].name);
    // The collection length gives the fastest channels' samples: fewer rows is a cut file.
    let length_s = lines.iter().take(names_at).find_map(|(_, l)| {
        let row = cells(l);
        (row.first() == Some(&"Collection Length (seconds):"))
            .then(|| row.get(1).and_then(|c| c.parse::<f64>().ok()))
            .flatten()
    });
    let fastest = channels.iter().map(|c| c.rate_hz).fold(0.0, f64::max);
    if let Some(length_s) = length_s.filter(|l| l.is_finite() && *l > 0.0) {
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
    Ok(table)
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
