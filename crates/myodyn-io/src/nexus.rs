//! Vicon Nexus CSV exports ("Export ASCII" / "Export CSV"): sections one after another, each
//! opened by its name on a line of its own (`Devices`, `Joints`, `Model Outputs`, `Segments`,
//! `Trajectories`), then its rate in Hz on the next line, a row of device (or object) names
//! written once over the first of their columns, a row `Frame,Sub Frame,` + channel names, a
//! row of units, the data rows, and a blank line.
//!
//! The analog devices (EMG, force plates) are in `Devices`, one row per analog sample: `Frame`
//! is the camera frame (numbered from 1 over the whole capture, as in the C3D) and `Sub Frame`
//! the analog sample within it (0 … rate / frame rate − 1). The table holds that section, its
//! time the C3D reader's: (Frame − 1) / frame rate + Sub Frame / analog rate, so an export of
//! a cropped region keeps the capture's clock and lines up with the IK of the same trial. The
//! frame rate is the `Trajectories` section's rate where there is one, else the analog rate
//! over the number of sub frames a frame holds. A channel is named as in the file where its
//! name is unique (`EMG1`, `RTIB`), else `device - channel` (two force plates' `Fx`). The
//! other sections (markers, Plug-in Gait outputs) are left out and named in a note.

use crate::error::{Error, Result};
use crate::table::{FileLines, Table};
use crate::text::ReadOptions;
use std::path::Path;

/// The section names a Nexus export opens with.
const SECTIONS: [&str; 5] = [
    "Devices",
    "Joints",
    "Model Outputs",
    "Segments",
    "Trajectories",
];

/// A line's name if it opens a section (Nexus may pad the line with commas).
fn section_name(line: &str) -> Option<&'static str> {
    let name = line
        .trim_start_matches('\u{feff}')
        .trim_end_matches(|c: char| c == ',' || c.is_whitespace())
        .trim_start();
    SECTIONS.into_iter().find(|s| *s == name)
}

/// Whether a file's first line opens a Nexus export section.
pub(crate) fn is_nexus(first_line: &str) -> bool {
    section_name(first_line).is_some()
}

fn cells(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

/// One section as found: its name, the line its name is on, and its lines up to the blank
/// line that ends it.
struct Section<'a> {
    name: &'static str,
    line: usize,
    lines: Vec<(usize, &'a str)>,
}

fn sections(text: &str) -> Vec<Section<'_>> {
    let mut found: Vec<Section> = Vec::new();
    let mut open = false;
    for (i, line) in crate::text::lines(text).enumerate() {
        let number = i + 1;
        let blank = line
            .trim_matches(|c: char| c == ',' || c.is_whitespace())
            .is_empty();
        if blank {
            open = false;
            continue;
        }
        if !open {
            if let Some(name) = section_name(line) {
                found.push(Section {
                    name,
                    line: number,
                    lines: Vec::new(),
                });
                open = true;
                continue;
            }
        }
        match found.last_mut() {
            Some(section) if open => section.lines.push((number, line)),
            // Text between sections (or before the first) that opens none is kept where it
            // is found, so that the Devices section's reader can name it.
            _ => {
                found.push(Section {
                    name: "",
                    line: number,
                    lines: vec![(number, line)],
                });
                open = true;
            }
        }
    }
    found
}

/// Frame, sub frame and line of each data row, and the channels' columns.
type DataRows = (Vec<(i64, i64, usize)>, Vec<Vec<f64>>);

thread_local! {
    /// Whether the block reader may read the Devices rows (tests compare it with the rows
    /// read one by one).
    static FAST_ROWS: std::cell::Cell<bool> = const { std::cell::Cell::new(true) };
}

/// The Devices section's data rows read by the block reader (`text::parse_block`, every
/// value bit for bit `str::parse`'s), the frame and sub frame of each as
/// [`rows_one_by_one`] reads them. None wherever that reader refuses a row, or a frame or
/// sub frame is not a whole number: the rows are then read one by one, whose table or error
/// it is.
fn rows_by_blocks(
    path: &Path,
    options: &ReadOptions,
    text: &str,
    rows: &[(usize, &str)],
    width: usize,
) -> Option<DataRows> {
    let (&(first_number, first), &(_, last)) = (rows.first()?, rows.last()?);
    // The rows are consecutive lines of `text` (a blank line ends a section).
    let start = first.as_ptr() as usize - text.as_ptr() as usize;
    let end = last.as_ptr() as usize - text.as_ptr() as usize + last.len();
    let labels: Vec<String> = (0..width).map(|k| format!("column {k}")).collect();
    let format = crate::text::RowFormat {
        path,
        labels: &labels,
        time_index: 0,
        options,
        fields: crate::text::Fields::Comma,
    };
    let mut out = crate::text::Columns::new(width);
    crate::text::parse_block(
        &format,
        &text.as_bytes()[start..end],
        first_number,
        &mut out,
    )
    .ok()?;
    if out.lines.len() != rows.len() {
        return None;
    }
    let mut frames = Vec::with_capacity(rows.len());
    for (k, &(number, line)) in rows.iter().enumerate() {
        // The lines' first bytes are far apart and long out of the cache: asked for ahead.
        #[cfg(target_arch = "x86_64")]
        if let Some((_, ahead)) = rows.get(k + 16) {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            // SAFETY: a prefetch only hints; it reads nothing the program sees.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(ahead.as_ptr() as *const i8) };
        }
        let (frame, subframe) = match plain_frame(line.as_bytes()) {
            Some(both) => both,
            None => {
                let mut cells = line.splitn(3, ',').map(str::trim);
                let frame = cells.next()?.parse::<i64>().ok()?;
                let subframe = cells.next()?.parse::<i64>().ok()?;
                (frame, subframe)
            }
        };
        frames.push((frame, subframe, number));
    }
    let columns = out.values.split_off(2);
    Some((frames, columns))
}

/// A row's frame and sub frame where both are written plainly (up to 18 digits, a `-` at
/// most, each followed by a comma): what `str::parse::<i64>` gives them. None for any other
/// text, which is then parsed so (a sign, spaces around, no comma after).
fn plain_frame(line: &[u8]) -> Option<(i64, i64)> {
    let mut at = 0;
    let mut whole = || {
        let negative = line.get(at) == Some(&b'-');
        at += usize::from(negative);
        let (magnitude, end) = crate::text::digit_run(line, at, 0);
        let digits = end - at;
        if digits == 0 || digits > 18 || line.get(end) != Some(&b',') {
            return None;
        }
        at = end + 1;
        // Below 10^18: exact, and within i64.
        let magnitude = magnitude as i64;
        Some(if negative { -magnitude } else { magnitude })
    };
    Some((whole()?, whole()?))
}

/// The Devices section's data rows read one cell at a time, naming what is wrong.
fn rows_one_by_one(
    path: &Path,
    options: &ReadOptions,
    rows: &[(usize, &str)],
    width: usize,
    labels: &[String],
) -> Result<DataRows> {
    let mut frames_subframes: Vec<(i64, i64, usize)> = Vec::new();
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); width - 2];
    for &(number, line) in rows {
        let row = cells(line);
        let whole = |k: usize| -> Result<i64> {
            let cell = row.get(k).copied().unwrap_or("");
            cell.parse::<i64>().map_err(|_| {
                Error::at(
                    path,
                    format!(
                        "line {number}, column '{}'",
                        if k == 0 { "Frame" } else { "Sub Frame" }
                    ),
                    format!("'{cell}' is not a whole number"),
                )
            })
        };
        let frame = whole(0)?;
        let subframe = whole(1)?;
        if row.len() > width && row[width..].iter().any(|c| !c.is_empty()) {
            return Err(Error::at(
                path,
                format!("line {number}"),
                format!("{} cells where the header names {width}", row.len()),
            ));
        }
        for (j, column) in columns.iter_mut().enumerate() {
            let cell = row.get(j + 2).copied().unwrap_or("");
            let value = match cell.parse::<f64>() {
                Ok(v) if v.is_finite() || (options.allow_gaps && v.is_nan()) => v,
                _ if cell.is_empty() && options.allow_gaps => f64::NAN,
                _ => {
                    let what = if cell.is_empty() {
                        "an empty cell"
                    } else {
                        "not a number"
                    };
                    return Err(Error::at(
                        path,
                        format!("line {number}, column '{}'", labels[j]),
                        format!("'{cell}' is {what} (allow_gaps = true reads empty and NaN cells as gaps)"),
                    ));
                }
            };
            column.push(value);
        }
        frames_subframes.push((frame, subframe, number));
    }
    Ok((frames_subframes, columns))
}

/// The rate on a section's second line.
fn rate_of(path: &Path, section: &Section) -> Result<f64> {
    let (number, line) = section.lines.first().copied().ok_or_else(|| {
        Error::at(
            path,
            format!("line {}", section.line + 1),
            format!(
                "the '{}' section has no rate line (its rate in Hz under its name)",
                section.name
            ),
        )
    })?;
    let first = cells(line).into_iter().next().unwrap_or("");
    crate::text::rate_hz(first).ok_or_else(|| {
        Error::at(
            path,
            format!("line {number}"),
            format!(
                "the '{}' section's rate is '{first}', expected its rate in Hz (e.g. 1000)",
                section.name
            ),
        )
    })
}

/// Read the Devices section of a Nexus CSV export (see the module's text).
pub(crate) fn read_nexus(path: &Path, options: &ReadOptions) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    // Nexus runs on Windows; a unit or a device name may be Latin-1 (µ, °).
    let text = crate::text::utf8_or_latin1(&bytes);
    let all = sections(&text);
    let names: Vec<&str> = all
        .iter()
        .map(|s| s.name)
        .filter(|n| !n.is_empty())
        .collect();
    if let Some(stray) = all.iter().find(|s| s.name.is_empty()) {
        return Err(Error::at(
            path,
            format!("line {}", stray.line),
            format!(
                "a Vicon Nexus export, but this line opens none of its sections ({}) after a blank line",
                SECTIONS.join(", ")
            ),
        ));
    }
    let devices = all.iter().find(|s| s.name == "Devices").ok_or_else(|| {
        Error::in_file(
            path,
            format!(
                "a Vicon Nexus export without a Devices section (it holds {}): myodyn reads EMG from the analog devices; export the trial with Devices ticked",
                names.join(", ")
            ),
        )
    })?;
    let analog_rate = rate_of(path, devices)?;
    let header_row = |k: usize, what: &str| {
        devices.lines.get(k).copied().ok_or_else(|| {
            Error::at(
                path,
                format!("line {}", devices.line + k + 1),
                format!("the Devices section ends before its {what}"),
            )
        })
    };
    let (_, device_line) = header_row(1, "row of device names")?;
    let (channel_number, channel_line) = header_row(2, "row 'Frame,Sub Frame,' + channel names")?;
    let (_, unit_line) = header_row(3, "row of units")?;
    let mut channels = cells(channel_line);
    while channels.len() > 2 && channels.last() == Some(&"") {
        channels.pop();
    }
    if channels.len() < 3
        || !channels[0].eq_ignore_ascii_case("Frame")
        || !channels[1].eq_ignore_ascii_case("Sub Frame")
    {
        return Err(Error::at(
            path,
            format!("line {channel_number}"),
            format!(
                "expected the Devices section's row 'Frame,Sub Frame,' and its channel names, found '{channel_line}'"
            ),
        ));
    }
    let width = channels.len();
    let channels = &channels[2..];
    if let Some(k) = channels.iter().position(|c| c.is_empty()) {
        return Err(Error::at(
            path,
            format!("line {channel_number}, column {}", k + 3),
            "a Devices column without a channel name",
        ));
    }
    // A device's name is written over its first column only.
    let devices_of = crate::text::carried_forward(&cells(device_line), 2..width);
    let channel_names: Vec<String> = channels.iter().map(|c| c.to_string()).collect();
    let (labels, repeated) = crate::text::qualified_names(&channel_names, &devices_of, " - ");
    if let Some(k) = repeated {
        return Err(Error::at(
            path,
            format!("line {channel_number}"),
            format!(
                "channel '{}' is named twice within one device; rename one in Nexus",
                labels[k]
            ),
        ));
    }
    let units_written = cells(unit_line);
    let units: Vec<Option<String>> = (2..width)
        .map(|k| {
            units_written
                .get(k)
                .filter(|u| !u.is_empty())
                .map(|u| u.to_string())
        })
        .collect();

    // The data rows: frame and sub frame counted on, every cell a number.
    let rows = &devices.lines[4..];
    let fast = if FAST_ROWS.with(|f| f.get()) {
        rows_by_blocks(path, options, &text, rows, width)
    } else {
        None
    };
    let (frames_subframes, columns) = match fast {
        Some(read) => read,
        None => rows_one_by_one(path, options, rows, width, &labels)?,
    };
    let Some(&(first_frame, first_subframe, first_line)) = frames_subframes.first() else {
        return Err(Error::in_file(path, "the Devices section has no data rows"));
    };

    // Sub frames per frame: from the Trajectories' rate where exported, else from the rows.
    let most_subframes = frames_subframes.iter().map(|f| f.1).max().unwrap_or(0) + 1;
    let frame_rate = match all.iter().find(|s| s.name == "Trajectories") {
        Some(trajectories) => rate_of(path, trajectories)?,
        None => analog_rate / most_subframes as f64,
    };
    let per_frame = analog_rate / frame_rate;
    // (A frame of more than 10⁵ analog samples is no capture's: 100 Hz cameras and 10 MHz.)
    if (per_frame - per_frame.round()).abs() > 1e-9 * per_frame
        || per_frame.round() < 1.0
        || per_frame > 1e5
    {
        return Err(Error::in_file(
            path,
            format!(
                "the Devices' rate {analog_rate} Hz is not a whole multiple of the frame rate {frame_rate} Hz"
            ),
        ));
    }
    let per_frame = per_frame.round() as i64;
    // Frames past 10¹² (four centuries at 100 Hz) are no capture's, and would overflow samples.
    if !(1..=1_000_000_000_000).contains(&first_frame)
        || first_subframe < 0
        || first_subframe >= per_frame
    {
        return Err(Error::at(
            path,
            format!("line {first_line}"),
            format!(
                "frame {first_frame}, sub frame {first_subframe}: frames count from 1 and sub frames from 0 to {}",
                per_frame - 1
            ),
        ));
    }
    // Nexus exports whole frames; a section that stops within one was cut short.
    let &(last_frame, last_subframe, last_line) = frames_subframes.last().unwrap_or(&(0, 0, 0));
    if last_subframe != per_frame - 1 {
        return Err(Error::at(
            path,
            format!("line {last_line}"),
            format!(
                "the Devices section ends at sub frame {last_subframe} of frame {last_frame}, where a frame holds {per_frame} (0 to {}): the file cut short?",
                per_frame - 1
            ),
        ));
    }
    let first_sample = (first_frame - 1) * per_frame + first_subframe;
    let mut time = Vec::with_capacity(frames_subframes.len());
    for (index, &(frame, subframe, number)) in frames_subframes.iter().enumerate() {
        let sample = first_sample + index as i64;
        let (expected_frame, expected_subframe) = (sample / per_frame + 1, sample % per_frame);
        if (frame, subframe) != (expected_frame, expected_subframe) {
            return Err(Error::at(
                path,
                format!("line {number}"),
                format!(
                    "frame {frame}, sub frame {subframe} where frame {expected_frame}, sub frame {expected_subframe} comes next ({per_frame} sub frames per frame at {analog_rate} Hz): rows missing or repeated?"
                ),
            ));
        }
        time.push(sample as f64 / analog_rate);
    }
    let lines = frames_subframes.iter().map(|f| f.2).collect();
    let mut table = Table::new(time, labels, columns).map_err(|e| e.with_path(path))?;
    table.units = units;
    table.time_label = "Frame".to_string();
    table.source = Some(path.to_path_buf());
    table.data_lines = FileLines(Some(std::sync::Arc::new(lines)));
    let others: Vec<&str> = names.iter().copied().filter(|n| *n != "Devices").collect();
    let mut device_names: Vec<&str> = Vec::new();
    for d in &devices_of {
        if !device_names.contains(&d.as_str()) && !d.is_empty() {
            device_names.push(d);
        }
    }
    table.notes.push(format!(
        "a Vicon Nexus export: the Devices section read, {} channel(s) at {analog_rate} Hz of {} device(s) ({}), {per_frame} sub frames per frame at {frame_rate} Hz{}",
        channels.len(),
        device_names.len(),
        device_names.join("; "),
        if others.is_empty() {
            String::new()
        } else {
            format!("; left out: {}", others.join(", "))
        }
    ));
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn section_lines_are_known_with_or_without_padding() {
        assert!(is_nexus("Devices"));
        assert!(is_nexus("\u{feff}Trajectories,,,"));
        assert!(is_nexus("Model Outputs\r"));
        assert!(!is_nexus("Device"));
        assert!(!is_nexus("time,EMG1"));
    }

    #[test]
    fn frames_and_rates_no_capture_has_are_refused_not_overflowed() {
        let dir = std::env::temp_dir().join(format!("myodyn_nexus_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A Trajectories section at 1 Hz sets the frame rate.
        let export = |rate: &str, frame: &str| {
            format!("Devices\n{rate}\n,,EMG\nFrame,Sub Frame,EMG1\n,,V\n{frame},0,0.5\n{frame},1,0.25\n\nTrajectories\n1\n,,M\nFrame,Sub Frame,X\n,,mm\n{frame},,1\n")
        };
        for (name, rate, frame, needle) in [
            (
                "huge_frame.csv",
                "2",
                "9000000000000000000",
                "frames count from 1",
            ),
            ("huge_rate.csv", "1e300", "1", "whole multiple"),
            ("fine.csv", "2", "3", ""),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, export(rate, frame)).unwrap();
            match read_nexus(&path, &ReadOptions::default()) {
                Ok(table) => {
                    assert!(needle.is_empty(), "{name} read");
                    // Frame 3 of a 1 Hz camera with 2 Hz analogs: samples 4 and 5 at 2 Hz.
                    assert_eq!(table.time(), &[2.0, 2.5]);
                }
                Err(e) => assert!(!needle.is_empty() && e.to_string().contains(needle), "{e}"),
            }
        }
        std::fs::remove_dir_all(&dir).ok();
    }
    /// The shipped Nexus export and 1500 mutants of its Devices rows (one to three bytes
    /// replaced, inserted or deleted; gaps allowed and not), CRLF too: the block reader's
    /// rows give the table or error the rows read one by one give.
    #[test]
    fn devices_rows_read_by_blocks_as_one_by_one() {
        let fixture = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/nexus_export.csv"
        ))
        .unwrap();
        // As LF; every third mutant goes back to Nexus's CRLF.
        let text = String::from_utf8(fixture).unwrap().replace("\r\n", "\n");
        // The bytes of the Devices rows: after the section's five head lines, up to the blank
        // line.
        let devices_rows = |bytes: &[u8]| {
            let start = memchr::memchr_iter(b'\n', bytes).nth(4).unwrap() + 1;
            let end = (start..bytes.len())
                .find(|&k| bytes[k] == b'\n' && matches!(bytes.get(k + 1), Some(b'\n' | b'\r')))
                .unwrap();
            (start, end)
        };
        let (rows_start, _) = devices_rows(text.as_bytes());
        let charset = b"0123456789.,-+eE \r\n\tNan";
        let mut next = crate::text::tests::xorshift(0x9e37_79b9_7f4a_7c15);
        let dir = std::env::temp_dir().join(format!("myodyn_nexus_rows_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("export.csv");
        let (mut by_blocks, mut read) = (0, 0);
        for mutant in 0..1500 {
            let mut bytes = text.clone().into_bytes();
            if mutant % 3 == 1 {
                bytes = text.replace('\n', "\r\n").into_bytes();
            }
            if mutant > 1 {
                // Within the Devices rows, wherever CRLF has moved them.
                let (start, end) = devices_rows(&bytes);
                crate::text::tests::mutate(&mut bytes, start..end, charset, &mut next);
            }
            std::fs::write(&path, &bytes).unwrap();
            for allow_gaps in [false, true] {
                let options = ReadOptions {
                    allow_gaps,
                    ..ReadOptions::default()
                };
                let fast = read_nexus(&path, &options);
                FAST_ROWS.with(|f| f.set(false));
                let slow = read_nexus(&path, &options);
                FAST_ROWS.with(|f| f.set(true));
                let context = String::from_utf8_lossy(&bytes[rows_start..rows_start + 400]);
                match (&fast, &slow) {
                    (Ok(a), Ok(b)) => assert_eq!(a, b, "{context}"),
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                    _ => panic!("{fast:?} against {slow:?}"),
                }
                read += usize::from(slow.is_ok());
                let bytes_text = crate::text::utf8_or_latin1(&bytes);
                let all = sections(&bytes_text);
                if let Some(devices) = all.iter().find(|s| s.name == "Devices") {
                    let width = cells(devices.lines[2].1).len();
                    let rows = &devices.lines[4..];
                    by_blocks += usize::from(
                        rows_by_blocks(&path, &options, &bytes_text, rows, width).is_some(),
                    );
                }
            }
        }
        std::fs::remove_dir_all(&dir).ok();
        // Both paths are exercised.
        assert!(
            by_blocks > 1000 && read > 1000,
            "{by_blocks} by blocks, {read} read"
        );
    }
}
