//! C3D files: the analog channels (EMG, force plates, ...) as a table in physical units.
//!
//! Read by hand from the C3D specification (c3d.org, "The C3D File Format User Guide"):
//! the `c3dio` crate was not used because the shipped files need Latin-1 units (`°` as 0xB0)
//! and the analog rate from `ANALOG:RATE` when the point rate is a placeholder (mega.c3d: 1 Hz).
//! Values are `(raw − ANALOG:OFFSET) · ANALOG:SCALE · ANALOG:GEN_SCALE`, as ezc3d computes them.

use crate::error::{Error, Result};
use crate::table::Table;
use std::collections::HashMap;
use std::path::Path;

const BLOCK: usize = 512;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Processor {
    Intel,
    Dec,
    Mips,
}

#[derive(Debug, Clone)]
struct Parameter {
    /// -1 char, 1 byte, 2 int16, 4 float.
    kind: i8,
    dims: Vec<usize>,
    data: Vec<u8>,
}

struct Reader<'a> {
    path: &'a Path,
    bytes: &'a [u8],
    processor: Processor,
}

impl Reader<'_> {
    fn truncated(&self, at: usize, what: &str) -> Error {
        Error::in_file(
            self.path,
            format!(
                "truncated C3D file: {what} needs byte {at} but the file has {} bytes",
                self.bytes.len()
            ),
        )
    }

    fn u8_at(&self, at: usize) -> Result<u8> {
        self.bytes
            .get(at)
            .copied()
            .ok_or_else(|| self.truncated(at, "the parameter section"))
    }

    fn word(&self, at: usize) -> Result<[u8; 2]> {
        match self.bytes.get(at..at + 2) {
            Some(b) => Ok([b[0], b[1]]),
            None => Err(self.truncated(at + 2, "a 16-bit value")),
        }
    }

    fn i16_from(&self, b: [u8; 2]) -> i16 {
        match self.processor {
            Processor::Mips => i16::from_be_bytes(b),
            _ => i16::from_le_bytes(b),
        }
    }

    fn u16_from(&self, b: [u8; 2]) -> u16 {
        match self.processor {
            Processor::Mips => u16::from_be_bytes(b),
            _ => u16::from_le_bytes(b),
        }
    }

    fn f32_from(&self, b: [u8; 4]) -> f32 {
        match self.processor {
            Processor::Intel => f32::from_le_bytes(b),
            Processor::Mips => f32::from_be_bytes(b),
            // DEC F_floating: 16-bit words swapped relative to IEEE little-endian, and an
            // exponent bias two larger, i.e. four times the IEEE value.
            Processor::Dec => f32::from_le_bytes([b[2], b[3], b[0], b[1]]) / 4.0,
        }
    }
}

/// The analog channels of a C3D file, one column per channel, time from 0 at the first frame.
pub fn read_c3d_analogs(path: &Path) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    parse_c3d_analogs(path, &bytes)
}

/// The analog channels of a C3D file's bytes; `path` names it in errors.
pub fn parse_c3d_analogs(path: &Path, bytes: &[u8]) -> Result<Table> {
    if bytes.is_empty() {
        return Err(Error::in_file(path, "the file is empty"));
    }
    if bytes.len() < BLOCK || bytes[1] != 0x50 {
        return Err(Error::in_file(
            path,
            "not a C3D file (the second byte of a C3D header is 0x50)",
        ));
    }
    let parameter_start = (bytes[0] as usize).saturating_sub(1) * BLOCK;
    let processor_byte = *bytes.get(parameter_start + 3).ok_or_else(|| {
        Error::in_file(
            path,
            format!("truncated C3D file: no parameter section at byte {parameter_start}"),
        )
    })?;
    let processor = match processor_byte {
        84 => Processor::Intel,
        85 => Processor::Dec,
        86 => Processor::Mips,
        other => {
            return Err(Error::in_file(
                path,
                format!(
                    "unknown C3D processor type {other} (expected 84 Intel, 85 DEC or 86 MIPS)"
                ),
            ))
        }
    };
    let reader = Reader {
        path,
        bytes,
        processor,
    };
    let parameters = read_parameters(&reader, parameter_start + 4)?;
    let get = |group: &str, name: &str| parameters.get(&(group.to_string(), name.to_string()));
    let number = |group: &str, name: &str| -> Option<Vec<f64>> {
        get(group, name).map(|p| parameter_numbers(&reader, p))
    };

    let header_word = |i: usize| reader.u16_from([bytes[2 * i - 2], bytes[2 * i - 1]]);
    // A count must be a whole number in [0, limit] before anything is sized by it.
    let count = |group: &str, name: &str, limit: f64| -> Result<Option<usize>> {
        match number(group, name).and_then(|v| v.first().copied()) {
            None => Ok(None),
            Some(v) if v.is_finite() && v >= 0.0 && v <= limit && v.fract() == 0.0 => {
                Ok(Some(v as usize))
            }
            Some(v) => Err(Error::in_file(
                path,
                format!("{group}:{name} = {v}: expected a whole number from 0 to {limit}"),
            )
            .with_location(format!("parameter {group}:{name}"))),
        }
    };
    let n_points = count("POINT", "USED", 65535.0)?.unwrap_or(header_word(2) as usize);
    let first_frame = header_word(4) as usize;
    let last_frame = header_word(5) as usize;
    let mut n_frames = (last_frame + 1).saturating_sub(first_frame);
    if let Some(frames) = number("POINT", "FRAMES").and_then(|v| v.first().copied()) {
        // The header's 16-bit frame numbers overflow on long recordings; POINT:FRAMES is kept
        // as a float or an unsigned count by the writers that handle them.
        let frames = if frames < 0.0 {
            frames + 65536.0
        } else {
            frames
        };
        n_frames = n_frames.max(frames as usize);
    }
    let point_scale = number("POINT", "SCALE")
        .and_then(|v| v.first().copied())
        .unwrap_or_else(|| reader.f32_from([bytes[12], bytes[13], bytes[14], bytes[15]]) as f64);
    let stored_as_float = point_scale < 0.0;
    let data_start_block =
        count("POINT", "DATA_START", 65535.0)?.unwrap_or(header_word(9) as usize);
    // The data follow the parameter section: its first block and its block count are the
    // first bytes of the header and of the section.
    let parameter_blocks = bytes.get(parameter_start + 2).copied().unwrap_or(0) as usize;
    let first_data_block = bytes[0] as usize + parameter_blocks.max(1);
    if data_start_block < first_data_block {
        return Err(Error::in_file(
            path,
            format!(
                "the data start at block {data_start_block}, inside the header or the parameters (they end before block {first_data_block})"
            ),
        )
        .with_location("parameter POINT:DATA_START"));
    }
    let n_channels = count("ANALOG", "USED", 65535.0)?.unwrap_or(0);
    if n_channels == 0 {
        return Err(Error::in_file(
            path,
            "the C3D file has no analog channels (ANALOG:USED is 0 or missing)",
        ));
    }
    let rate_error = |name: &str, rate: f64| {
        Error::in_file(
            path,
            format!("{name} = {rate} Hz: expected a finite rate from 0.1 Hz to 1 MHz"),
        )
        .with_location(format!("parameter {name}"))
    };
    let plausible_rate = |r: f64| r.is_finite() && (0.1..=1e6).contains(&r);
    let analog_rate = number("ANALOG", "RATE")
        .and_then(|v| v.first().copied())
        .ok_or_else(|| Error::in_file(path, "ANALOG:RATE is missing"))?;
    if !plausible_rate(analog_rate) {
        return Err(rate_error("ANALOG:RATE", analog_rate));
    }
    let point_rate = number("POINT", "RATE")
        .and_then(|v| v.first().copied())
        .unwrap_or_else(|| reader.f32_from([bytes[20], bytes[21], bytes[22], bytes[23]]) as f64);
    if !plausible_rate(point_rate) {
        return Err(rate_error("POINT:RATE", point_rate));
    }
    // Analog samples come in whole numbers per point frame.
    let ratio = analog_rate / point_rate;
    if !(1.0..=10_000.0).contains(&ratio.round()) || (ratio - ratio.round()).abs() > 1e-3 * ratio {
        return Err(Error::in_file(
            path,
            format!(
                "ANALOG:RATE {analog_rate} Hz over POINT:RATE {point_rate} Hz is {ratio}: expected a whole number of analog samples per frame (1 to 10000)"
            ),
        )
        .with_location("parameter ANALOG:RATE"));
    }
    let samples_per_frame = ratio.round() as usize;
    let unsigned = get("ANALOG", "FORMAT")
        .map(|p| {
            parameter_strings(p)
                .join("")
                .trim()
                .eq_ignore_ascii_case("UNSIGNED")
        })
        .unwrap_or(false);

    let per_channel = |name: &str, default: f64| -> Vec<f64> {
        let mut values = number("ANALOG", name).unwrap_or_default();
        values.resize(n_channels.max(values.len()), default);
        values
    };
    let scale = per_channel("SCALE", 1.0);
    let mut offset = per_channel("OFFSET", 0.0);
    if unsigned {
        offset.iter_mut().for_each(|o| {
            if *o < 0.0 {
                *o += 65536.0
            }
        });
    }
    let general_scale = number("ANALOG", "GEN_SCALE")
        .and_then(|v| v.first().copied())
        .unwrap_or(1.0);
    let labels = continued_strings(&parameters, "LABELS", n_channels);
    let units = continued_strings(&parameters, "UNITS", n_channels);

    let value_size = if stored_as_float { 4 } else { 2 };
    let frame_values = n_points * 4 + samples_per_frame * n_channels;
    let data_start = data_start_block.saturating_sub(1) * BLOCK;
    let needed = n_frames
        .checked_mul(frame_values)
        .and_then(|v| v.checked_mul(value_size))
        .and_then(|v| v.checked_add(data_start))
        .unwrap_or(usize::MAX);
    if bytes.len() < needed {
        return Err(Error::in_file(
            path,
            format!(
                "truncated C3D file: {n_frames} frames of {n_points} points and {n_channels} analog channels need {} bytes, the file has {}",
                if needed == usize::MAX { "more than 2^64".to_string() } else { needed.to_string() },
                bytes.len()
            ),
        ));
    }
    let n_samples = n_frames * samples_per_frame;
    let mut columns = vec![Vec::with_capacity(n_samples); n_channels];
    for frame in 0..n_frames {
        let frame_start =
            data_start + frame * frame_values * value_size + n_points * 4 * value_size;
        for sample in 0..samples_per_frame {
            for (channel, column) in columns.iter_mut().enumerate() {
                let at = frame_start + (sample * n_channels + channel) * value_size;
                let raw = if stored_as_float {
                    reader.f32_from([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as f64
                } else if unsigned {
                    reader.u16_from([bytes[at], bytes[at + 1]]) as f64
                } else {
                    reader.i16_from([bytes[at], bytes[at + 1]]) as f64
                };
                let value = (raw - offset[channel]) * scale[channel] * general_scale;
                if !value.is_finite() {
                    let label = labels.get(channel).map(|l| l.trim()).unwrap_or("");
                    return Err(Error::in_file(
                        path,
                        format!(
                            "analog channel {} ('{label}'), frame {}, sample {}: the value is {value} (a corrupt sample or scale)",
                            channel + 1,
                            first_frame + frame,
                            sample + 1
                        ),
                    ));
                }
                column.push(value);
            }
        }
    }
    let start_time = first_frame.saturating_sub(1) as f64 / point_rate;
    let time: Vec<f64> = (0..n_samples)
        .map(|i| start_time + i as f64 / analog_rate)
        .collect();

    let mut notes = Vec::new();
    let mut unlabeled: Vec<usize> = Vec::new();
    let mut unique_labels: Vec<String> = Vec::with_capacity(n_channels);
    for (i, label) in labels.iter().enumerate() {
        let mut name = label.trim().to_string();
        if name.is_empty() {
            name = format!("analog_{}", i + 1);
            unlabeled.push(i + 1);
        }
        if unique_labels.contains(&name) {
            let renamed = format!("{name}_{}", i + 1);
            notes.push(format!(
                "analog channel {} repeats the label '{name}'; named it '{renamed}'",
                i + 1
            ));
            name = renamed;
        }
        unique_labels.push(name);
    }
    if !unlabeled.is_empty() {
        let list: Vec<String> = unlabeled.iter().map(|i| i.to_string()).collect();
        notes.push(format!(
            "analog channel(s) {} have no label; named analog_<number>",
            list.join(", ")
        ));
    }
    let mut table = Table::new(time, unique_labels, columns).map_err(|e| e.with_path(path))?;
    table.units = units
        .into_iter()
        .map(|u| {
            let u = u.trim().to_string();
            (!u.is_empty()).then_some(u)
        })
        .collect();
    table.notes = notes;
    table.source = Some(path.to_path_buf());
    table.name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(table)
}

fn read_parameters(reader: &Reader, mut at: usize) -> Result<HashMap<(String, String), Parameter>> {
    let mut group_names: HashMap<i8, String> = HashMap::new();
    let mut raw: Vec<(i8, String, Parameter)> = Vec::new();
    loop {
        if at + 1 >= reader.bytes.len() {
            break;
        }
        let name_length = (reader.u8_at(at)? as i8).unsigned_abs() as usize;
        if name_length == 0 {
            break;
        }
        let id = reader.u8_at(at + 1)? as i8;
        let name_bytes = reader
            .bytes
            .get(at + 2..at + 2 + name_length)
            .ok_or_else(|| reader.truncated(at + 2 + name_length, "a parameter name"))?;
        let name = decode_text(name_bytes).trim().to_ascii_uppercase();
        let offset_at = at + 2 + name_length;
        let next = reader.u16_from(reader.word(offset_at)?) as usize;
        let body = offset_at + 2;
        if id < 0 {
            group_names.insert(-id, name);
        } else if id > 0 {
            let kind = reader.u8_at(body)? as i8;
            let n_dims = reader.u8_at(body + 1)? as usize;
            let dims: Vec<usize> = (0..n_dims)
                .map(|d| reader.u8_at(body + 2 + d).map(|v| v as usize))
                .collect::<Result<_>>()?;
            let count: usize = dims.iter().product();
            let size = kind.unsigned_abs() as usize * count;
            let data_at = body + 2 + n_dims;
            let data = reader
                .bytes
                .get(data_at..data_at + size)
                .ok_or_else(|| reader.truncated(data_at + size, "a parameter value"))?
                .to_vec();
            raw.push((id, name, Parameter { kind, dims, data }));
        }
        if next == 0 {
            break;
        }
        at = offset_at + next;
    }
    Ok(raw
        .into_iter()
        .filter_map(|(id, name, p)| group_names.get(&id).map(|g| ((g.clone(), name), p)))
        .collect())
}

fn parameter_numbers(reader: &Reader, p: &Parameter) -> Vec<f64> {
    match p.kind {
        1 => p.data.iter().map(|&b| b as i8 as f64).collect(),
        2 => p
            .data
            .chunks_exact(2)
            .map(|c| reader.i16_from([c[0], c[1]]) as f64)
            .collect(),
        4 => p
            .data
            .chunks_exact(4)
            .map(|c| reader.f32_from([c[0], c[1], c[2], c[3]]) as f64)
            .collect(),
        _ => Vec::new(),
    }
}

fn parameter_strings(p: &Parameter) -> Vec<String> {
    if p.kind != -1 {
        return Vec::new();
    }
    let width = p.dims.first().copied().unwrap_or(p.data.len()).max(1);
    if p.dims.len() <= 1 {
        return vec![decode_text(&p.data).trim_end().to_string()];
    }
    p.data
        .chunks(width)
        .map(|c| decode_text(c).trim_end().to_string())
        .collect()
}

/// `LABELS`, then `LABELS2`, `LABELS3`, ... for files with more than 255 channels; padded with
/// empty strings to `count`.
fn continued_strings(
    parameters: &HashMap<(String, String), Parameter>,
    name: &str,
    count: usize,
) -> Vec<String> {
    let mut out = Vec::new();
    let mut k = 1;
    loop {
        let key = if k == 1 {
            name.to_string()
        } else {
            format!("{name}{k}")
        };
        match parameters.get(&("ANALOG".to_string(), key)) {
            Some(p) => out.extend(parameter_strings(p)),
            None => break,
        }
        k += 1;
    }
    out.resize(count.max(out.len()), String::new());
    out.truncate(count);
    out
}

/// Text in C3D parameters is ASCII in principle; real files carry Latin-1 (`°` as 0xB0).
fn decode_text(bytes: &[u8]) -> String {
    crate::text::utf8_or_latin1(bytes)
        .trim_end_matches('\0')
        .to_string()
}
