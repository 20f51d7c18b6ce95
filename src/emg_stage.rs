//! The EMG stage as the pipeline and `myodyn emg` use it: tables in, conditioned and
//! normalised envelope tables out, with errors that name the file and the channel.

use crate::error::{Error, Result};
use myodyn_emg::chain::{chain_for_channel, fill_gaps, normalise, windowed_peak, Exceedance};
use myodyn_emg::quality::{channel_quality, ChannelQuality};
use myodyn_emg::{ChainSettings, EmgError, EnvelopeSettings, GapPolicy, NotchSettings, Offset};
use myodyn_io::config::{EmgInput, EmgSection, Envelope, OffsetRemoval};
use myodyn_io::Table;
use std::path::Path;

/// Tolerance on the time step when deciding a file is uniformly sampled: files print times
/// with a few digits (OpenSim: 8 decimals), so 0.1 % of a step.
pub const RATE_TOLERANCE: f64 = 1e-3;

/// The EMG chain of an `[emg]` table.
pub fn chain_settings(emg: &EmgSection) -> ChainSettings {
    ChainSettings {
        offset: match emg.offset {
            OffsetRemoval::Mean => Offset::Mean,
            OffsetRemoval::None => Offset::None,
        },
        band_hz: match emg.band_hz.as_slice() {
            [low, high] => Some((*low, *high)),
            _ => None,
        },
        order: emg.order,
        notch: emg.notch_hz.map(|frequency_hz| NotchSettings {
            frequency_hz,
            harmonics: emg.notch_harmonics,
            width_hz: emg.notch_width_hz,
        }),
        rectify: true,
        envelope: match emg.envelope {
            Envelope::Rms => EnvelopeSettings::Rms {
                window_s: emg.rms_window_s,
            },
            Envelope::Lowpass => EnvelopeSettings::Lowpass {
                cutoff_hz: emg.lowpass_hz,
                order: emg.lowpass_order,
            },
        },
        gaps: if emg.allow_gaps {
            GapPolicy::Interpolate
        } else {
            GapPolicy::Error
        },
    }
}

/// An EMG-chain error with the file it came from.
pub fn emg_error(path: Option<&Path>, e: EmgError) -> Error {
    Error::Emg {
        path: path.map(Path::to_path_buf),
        source: e,
    }
}

/// Channels to process: the configured ones, or every column of the table.
pub fn channels_of(table: &Table, configured: &[String]) -> Result<Vec<String>> {
    if configured.is_empty() {
        if table.n_columns() == 0 {
            let path = table.source.clone().unwrap_or_default();
            return Err(Error::in_file(&path, "the EMG file has no channels"));
        }
        return Ok(table.labels().to_vec());
    }
    for c in configured {
        table.index_of(c)?;
    }
    Ok(configured.to_vec())
}

/// Condition the named channels of a raw-EMG table (or take envelopes as they are): a table
/// of envelopes on the same clock, plus the sampling rate.
pub fn condition(
    table: &Table,
    channels: &[String],
    settings: &ChainSettings,
    input: EmgInput,
) -> Result<(Table, f64)> {
    let source = table.source.as_deref();
    if channels.is_empty() {
        return Err(emg_error(source, EmgError::NoChannels));
    }
    if input == EmgInput::Envelope {
        let selected = table.select(channels)?;
        let rate = selected.uniform_rate(RATE_TOLERANCE)?;
        let mut out = selected.clone();
        for label in selected.labels() {
            let column = out.column_mut(label)?;
            *column = fill_gaps(column, settings.gaps).map_err(|e| {
                emg_error(
                    source,
                    EmgError::Channel {
                        channel: label.clone(),
                        sampling_rate: rate,
                        source: Box::new(e),
                    },
                )
            })?;
        }
        return Ok((out, rate));
    }
    // The raw channels are borrowed, not copied: a long trial's samples are held once.
    let inputs: Vec<(&str, &[f64])> = channels
        .iter()
        .map(|c| Ok((c.as_str(), table.column(c)?)))
        .collect::<Result<_>>()?;
    let (chain, rate) = raw_chain(table, channels, settings)?;
    let envelopes = chain
        .process_channels(&inputs)
        .map_err(|e| emg_error(source, e))?;
    let out = envelope_table(
        &table.name,
        table.source.clone(),
        table.time().to_vec(),
        channels,
        envelopes,
    )?;
    Ok((out, rate))
}

/// The chain that conditions `table`'s raw channels, designed for its sampling rate.
fn raw_chain(
    table: &Table,
    channels: &[String],
    settings: &ChainSettings,
) -> Result<(myodyn_emg::EmgChain, f64)> {
    let rate = table.uniform_rate(RATE_TOLERANCE)?;
    let chain = chain_for_channel(settings, rate, &channels[0])
        .map_err(|e| emg_error(table.source.as_deref(), e))?;
    Ok((chain, rate))
}

/// The envelopes of a raw table's channels as a table on its clock `time`, named after it
/// (`raw_name`) and keeping its source file for later errors.
fn envelope_table(
    raw_name: &str,
    source: Option<std::path::PathBuf>,
    time: Vec<f64>,
    channels: &[String],
    envelopes: Vec<Vec<f64>>,
) -> Result<Table> {
    let mut out = Table::new(time, channels.to_vec(), envelopes)?;
    out.name = format!("{raw_name} envelopes");
    out.source = source;
    Ok(out)
}

/// [`condition`] of a raw-EMG table that is not needed afterwards: each group of channels'
/// raw samples is freed as soon as its envelopes are made, so that a long recording is not
/// held twice at once (`myodyn emg` on a 60 s × 16 channel × 2 kHz trial: peak memory
/// docs/PERFORMANCE.md). The result is the same as [`condition`]'s.
pub fn condition_owned(
    table: Table,
    channels: &[String],
    settings: &ChainSettings,
    input: EmgInput,
) -> Result<(Table, f64)> {
    let repeated = channels
        .iter()
        .enumerate()
        .any(|(i, c)| channels[..i].contains(c));
    if input == EmgInput::Envelope || channels.is_empty() || repeated {
        return condition(&table, channels, settings, input);
    }
    let indices = channels
        .iter()
        .map(|c| table.index_of(c))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let (chain, rate) = raw_chain(&table, channels, settings)?;
    let (name, source) = (table.name.clone(), table.source.clone());
    let (time, _, mut columns) = table.into_parts();
    let signals: Vec<(&str, Vec<f64>)> = channels
        .iter()
        .zip(&indices)
        .map(|(c, &k)| (c.as_str(), std::mem::take(&mut columns[k])))
        .collect();
    drop(columns);
    let envelopes = chain
        .process_owned_channels(signals)
        .map_err(|e| emg_error(source.as_deref(), e))?;
    let out = envelope_table(&name, source, time, channels, envelopes)?;
    Ok((out, rate))
}

/// Each channel's session peak: the highest sample of its envelope over `envelopes` (already
/// conditioned) and over the raw `mvc` tables conditioned by `settings`. A flat channel's peak
/// is 0 (callers refuse it, naming their input).
pub fn session_peaks(
    envelopes: &[&Table],
    mvc: &[&Table],
    channels: &[String],
    settings: &ChainSettings,
    input: EmgInput,
) -> Result<Vec<f64>> {
    let mut peaks = vec![f64::NEG_INFINITY; channels.len()];
    let mut fold = |table: &Table| -> Result<()> {
        for (k, c) in channels.iter().enumerate() {
            peaks[k] = peaks[k].max(myodyn_emg::chain::peak(table.column(c)?));
        }
        Ok(())
    };
    for e in envelopes {
        fold(e)?;
    }
    for m in mvc {
        let source = m.source.clone();
        let conditioned =
            condition(m, channels, settings, input).map_err(|e| match (e, &source) {
                (crate::Error::Input(inner), Some(path)) => {
                    crate::Error::Input(inner.with_path(path))
                }
                (other, _) => other,
            })?;
        fold(&conditioned.0)?;
    }
    Ok(peaks)
}

/// Per-channel peaks of the processed MVC trials (the largest over all of them). A channel
/// missing from an MVC file is an error naming both files.
/// With `window_s` > 0 the reference is the peak of the envelope's moving average over that
/// window instead of its highest sample.
pub fn mvc_peaks(
    trial_file: &Path,
    mvc_tables: &[Table],
    channels: &[String],
    settings: &ChainSettings,
    input: EmgInput,
    window_s: f64,
) -> Result<Vec<f64>> {
    let mut peaks = vec![f64::NEG_INFINITY; channels.len()];
    for mvc in mvc_tables {
        let mvc_path = mvc.source.clone().unwrap_or_default();
        for c in channels {
            if mvc.index_of(c).is_err() {
                return Err(Error::in_file(
                    &mvc_path,
                    format!(
                        "MVC file has no channel '{c}' that the EMG file {} uses; its channels are: {}",
                        trial_file.display(),
                        mvc.labels().join(", ")
                    ),
                ));
            }
        }
        let (envelopes, _) = condition(mvc, channels, settings, input)?;
        let window = if window_s > 0.0 {
            let rate = envelopes.uniform_rate(1e-3)?;
            (window_s * rate).round().max(1.0) as usize
        } else {
            1
        };
        for (p, column) in peaks.iter_mut().zip(envelopes.columns()) {
            *p = p.max(windowed_peak(column, window));
        }
    }
    for (c, p) in channels.iter().zip(&peaks) {
        if !(p.is_finite() && *p > 0.0) {
            let files: Vec<String> = mvc_tables
                .iter()
                .filter_map(|t| t.source.as_ref().map(|s| s.display().to_string()))
                .collect();
            return Err(Error::in_file(
                trial_file,
                format!(
                    "channel '{c}': the MVC peak over {} is {p}; a channel needs a positive MVC peak to be normalised (is the MVC channel flat?)",
                    files.join(", ")
                ),
            ));
        }
    }
    Ok(peaks)
}

/// The largest value an envelope taken as normalised (`normalisation = "none"`) may reach
/// before it is refused: ten times full activation. Fast movements reach 2–3 times an
/// isometric MVC; percent of MVC (peaks of 20–100), mV against V or µV are far beyond.
pub const NORMALISED_PEAK_LIMIT: f64 = 10.0;

/// The largest multiple of its MVC peak that EMG normalised here may reach before it is
/// refused: an MVC in another unit is 100 (percent) to 1000 times off; a weak MVC (a patient
/// who cannot contract maximally) can leave a trial several times above it, so this is looser
/// than [`NORMALISED_PEAK_LIMIT`].
pub const MVC_MULTIPLE_LIMIT: f64 = 50.0;

/// "its MVC peak in <files>", for [`refuse_beyond_reference`].
pub fn mvc_reference(mvc_files: &[std::path::PathBuf]) -> String {
    let files: Vec<String> = mvc_files.iter().map(|f| f.display().to_string()).collect();
    format!("its MVC peak in {}", files.join(", "))
}

/// Normalised EMG far above its reference is a reference in another unit or of another muscle,
/// not effort: an error naming the EMG file, the channel (of `trial`, when not empty) and the
/// reference for the first channel beyond [`MVC_MULTIPLE_LIMIT`] times it.
pub fn refuse_beyond_reference(
    emg_file: &Path,
    trial: &str,
    channels: &[String],
    exceedances: &[Exceedance],
    reference: &str,
) -> Result<()> {
    let whose = if trial.is_empty() {
        String::new()
    } else {
        format!(" ({trial})")
    };
    for (channel, e) in channels.iter().zip(exceedances) {
        if e.peak > MVC_MULTIPLE_LIMIT {
            return Err(Error::in_file(
                emg_file,
                format!(
                    "channel '{channel}'{whose} reaches {:.1} times {reference} (at most {MVC_MULTIPLE_LIMIT}; sprinting reaches 2–3 times an isometric MVC): the MVC is in another unit (mV against V?) or of another channel",
                    e.peak
                ),
            )
            .with_location(format!("column '{channel}'")));
        }
    }
    Ok(())
}

/// Divide each channel by its peak; the exceedances (samples above 1) per channel.
pub fn normalise_table(table: &mut Table, peaks: &[f64]) -> Result<Vec<Exceedance>> {
    let labels = table.labels().to_vec();
    let mut reports = Vec::with_capacity(labels.len());
    for (label, &p) in labels.iter().zip(peaks) {
        reports.push(normalise(table.column_mut(label)?, p));
    }
    Ok(reports)
}

/// Quality figures of the named raw channels.
pub fn quality_of(table: &Table, channels: &[String]) -> Result<Vec<(String, ChannelQuality)>> {
    use rayon::prelude::*;
    let rate = table.uniform_rate(RATE_TOLERANCE)?;
    channels
        .par_iter()
        .map(|c| Ok((c.clone(), channel_quality(table.column(c)?, rate))))
        .collect()
}

/// A plain-text quality table, one row per channel, with the channels that need attention
/// marked.
pub fn format_quality(quality: &[(String, ChannelQuality)]) -> String {
    let width = quality
        .iter()
        .map(|(c, _)| c.len())
        .max()
        .unwrap_or(7)
        .max(7);
    let mut out = format!(
        "{:width$}  {:>8}  {:>8}  {:>10}  {:>9}  {:>9}  {:>11}  {:>6}  attention\n",
        "channel", "clipped%", "mains Hz", "mains ratio", "mean Hz", "median Hz", "baseline", "SNR"
    );
    for (c, q) in quality {
        let mut attention = Vec::new();
        if q.flat {
            attention.push("flat");
        }
        if q.clipped {
            attention.push("clipped");
        }
        if q.mains_ratio > 0.1 {
            attention.push("mains noise");
        }
        if !q.flat && q.signal_to_noise < 2.0 {
            attention.push("low SNR");
        }
        let frequency =
            |f: Option<f64>| f.map(|v| format!("{v:.1}")).unwrap_or_else(|| "n/a".into());
        out.push_str(&format!(
            "{c:width$}  {:>8.3}  {:>8}  {:>10.4}  {:>9}  {:>9}  {:>11.4e}  {:>6.1}  {}\n",
            100.0 * q.clipped_fraction,
            q.mains_hz,
            q.mains_ratio,
            frequency(q.mean_frequency_hz),
            frequency(q.median_frequency_hz),
            q.baseline_noise,
            q.signal_to_noise,
            attention.join(", ")
        ));
    }
    out
}
