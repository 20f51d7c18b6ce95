//! The only place that knows every stage: it reads a configuration's files, runs the stages
//! in the order of the flow and writes the run folder.

use crate::emg_stage::{self, RATE_TOLERANCE};
use myodyn_emg::chain::Exceedance;
use myodyn_emg::quality::ChannelQuality;
use myodyn_emg::ChainSettings;
use myodyn_io::config::{Config, EmgInput, Mode, Normalisation, TableFormat, TrialSection};
use myodyn_io::{read_table, write_atomic, write_table, Error, ReadOptions, Result, Table};
use std::path::{Path, PathBuf};

/// The conditioned EMG of one trial, on its own clock, inside the trial's window.
#[derive(Debug, Clone)]
pub struct TrialEmg {
    pub trial: String,
    pub file: PathBuf,
    pub sampling_rate: f64,
    /// Normalised envelopes (or envelopes in the input's units with normalisation = none), over
    /// the whole file: activation dynamics need what precedes the window.
    pub envelopes: Table,
    /// The trial's analysis window (s).
    pub window: (f64, f64),
    /// Per channel: the divisor used (MVC or session peak), if any.
    pub peaks: Option<Vec<f64>>,
    pub exceedances: Vec<Exceedance>,
    /// Signal quality of the raw channels (raw input only).
    pub quality: Option<Vec<(String, ChannelQuality)>>,
    /// Per channel, the envelope baseline removed before normalisation (if any).
    pub baselines: Option<Vec<f64>>,
}

/// The resting level of each envelope channel, per `[emg] baseline`.
fn baselines(config: &Config, envelopes: &Table) -> Result<Option<Vec<f64>>> {
    use myodyn_io::config::Baseline;
    match config.emg.baseline {
        Baseline::None => Ok(None),
        Baseline::Percentile => Ok(Some(
            envelopes
                .columns()
                .iter()
                .map(|c| myodyn_emg::chain::percentile(c, config.emg.baseline_percentile))
                .collect(),
        )),
        Baseline::Rest => {
            let [start, stop] = config
                .emg
                .baseline_rest_s
                .expect("validated with the configuration");
            let rest = envelopes.slice_time(start, stop)?;
            Ok(Some(
                rest.columns()
                    .iter()
                    .map(|c| c.iter().sum::<f64>() / c.len() as f64)
                    .collect(),
            ))
        }
    }
}

fn read_options(trial: &TrialSection, allow_gaps: bool) -> ReadOptions {
    ReadOptions {
        time_column: trial.time_column.clone(),
        allow_gaps,
    }
}

/// The trial's analysis window, checked against a table's time range.
pub fn trial_window(trial: &TrialSection, table: &Table, what: &str) -> Result<(f64, f64)> {
    let (t0, t1) = (table.time()[0], table.time()[table.n_rows() - 1]);
    let start = trial.start_s.unwrap_or(t0);
    let stop = trial.stop_s.unwrap_or(t1);
    let step = if table.n_rows() > 1 {
        (t1 - t0) / (table.n_rows() - 1) as f64
    } else {
        0.0
    };
    let slack = 1e-6 * step.max(1e-9);
    if start < t0 - slack || stop > t1 + slack {
        let path = table.source.clone().unwrap_or_default();
        return Err(Error::in_file(
            &path,
            format!(
                "trial '{}': the {what} covers [{t0}, {t1}] s, shorter than the trial window [{start}, {stop}] s",
                trial.name
            ),
        ));
    }
    Ok((start, stop))
}

/// A table linearly resampled onto a uniform clock at `rate_hz` over its own time span (for
/// EMG-like inputs logged at irregular times, such as OpenSim CMC controls).
pub fn resample_uniform(table: &Table, rate_hz: f64) -> Result<Table> {
    let (t0, t1) = (table.time()[0], table.time()[table.n_rows() - 1]);
    let n = ((t1 - t0) * rate_hz).floor() as usize + 1;
    let times: Vec<f64> = (0..n).map(|i| t0 + i as f64 / rate_hz).collect();
    table.interpolate_onto(&times)
}

/// Condition the EMG of every trial of a configuration and normalise it. `channels` overrides
/// `[emg] channels` (the EMG-driven mode processes the channels the subject uses).
pub fn condition_session(config: &Config, channels: Option<&[String]>) -> Result<Vec<TrialEmg>> {
    let settings: ChainSettings = emg_stage::chain_settings(&config.emg);
    let input = config.emg.input;
    struct Processed {
        raw: Table,
        channels: Vec<String>,
        envelopes: Table,
        rate: f64,
        mvc: Vec<Table>,
    }
    let mut processed = Vec::with_capacity(config.trials.len());
    for trial in &config.trials {
        let read = |path: &Path| -> Result<Table> {
            let table = read_table(path, &read_options(trial, config.emg.allow_gaps))?;
            match config.emg.resample_hz {
                Some(rate) => resample_uniform(&table, rate),
                None => Ok(table),
            }
        };
        let raw = read(trial.emg()?)?;
        let channels = emg_stage::channels_of(&raw, channels.unwrap_or(&config.emg.channels))?;
        let (envelopes, rate) = emg_stage::condition(&raw, &channels, &settings, input)?;
        let mvc = trial
            .mvc
            .iter()
            .map(|p| read(p))
            .collect::<Result<Vec<_>>>()?;
        processed.push(Processed {
            raw,
            channels,
            envelopes,
            rate,
            mvc,
        });
    }
    let session_peaks = if config.emg.normalisation == Normalisation::SessionPeak {
        let channels = &processed[0].channels;
        let mut peaks = vec![f64::NEG_INFINITY; channels.len()];
        for p in &processed {
            let mut tables = vec![p.envelopes.clone()];
            for m in &p.mvc {
                tables.push(emg_stage::condition(m, channels, &settings, input)?.0);
            }
            for t in tables {
                for (k, c) in channels.iter().enumerate() {
                    let column = t.column(c)?;
                    peaks[k] = peaks[k].max(myodyn_emg::chain::peak(column));
                }
            }
        }
        Some(peaks)
    } else {
        None
    };

    let mut out = Vec::with_capacity(processed.len());
    for (trial, p) in config.trials.iter().zip(processed) {
        let peaks = match config.emg.normalisation {
            Normalisation::None => None,
            Normalisation::SessionPeak => session_peaks.clone(),
            Normalisation::Mvc => {
                if p.mvc.is_empty() {
                    return Err(Error::in_file(
                        &config.source,
                        format!(
                            "trial '{}' lists no mvc files but [emg] normalisation = \"mvc\"; add mvc = [\"...\"] to the trial, or set normalisation = \"session_peak\" or \"none\"",
                            trial.name
                        ),
                    ));
                }
                Some(emg_stage::mvc_peaks(
                    trial.emg()?,
                    &p.mvc,
                    &p.channels,
                    &settings,
                    input,
                    config.emg.mvc_window_s,
                )?)
            }
        };
        let mut envelopes = p.envelopes;
        // Baseline first: (e − b)/(peak − b), so a resting channel reads 0 and the MVC reads 1.
        let baselines = baselines(config, &envelopes)?;
        let peaks = match (&baselines, peaks) {
            (Some(b), Some(peaks)) => {
                Some(peaks.iter().zip(b).map(|(p, b)| p - b).collect::<Vec<_>>())
            }
            (_, peaks) => peaks,
        };
        if let Some(b) = &baselines {
            let labels = envelopes.labels().to_vec();
            for (label, b) in labels.iter().zip(b) {
                envelopes
                    .column_mut(label)?
                    .iter_mut()
                    .for_each(|v| *v -= b);
            }
        }
        let exceedances = match &peaks {
            Some(peaks) => emg_stage::normalise_table(&mut envelopes, peaks)?,
            None => Vec::new(),
        };
        let window = trial_window(trial, &envelopes, "EMG")?;
        let quality = match input {
            EmgInput::Raw => Some(emg_stage::quality_of(&p.raw, &p.channels)?),
            EmgInput::Envelope => None,
        };
        out.push(TrialEmg {
            trial: trial.name.clone(),
            file: trial.emg()?.clone(),
            sampling_rate: p.rate,
            envelopes,
            window,
            peaks,
            exceedances,
            quality,
            baselines,
        });
    }
    Ok(out)
}

/// Write a table in the configured format(s) as `<dir>/<stem>.sto` and/or `.csv`.
pub fn write_output(dir: &Path, stem: &str, table: &Table, format: TableFormat) -> Result<()> {
    if matches!(format, TableFormat::Sto | TableFormat::Both) {
        write_table(&dir.join(format!("{stem}.sto")), table)?;
    }
    if matches!(format, TableFormat::Csv | TableFormat::Both) {
        write_table(&dir.join(format!("{stem}.csv")), table)?;
    }
    Ok(())
}

/// Run a configuration; returns the text summary that `myodyn run` prints.
pub fn run(config: &Config) -> Result<String> {
    match config.run.mode {
        Mode::Emg => run_emg(config),
        Mode::EmgDriven => crate::driven::run(config),
        Mode::StaticOptimization => crate::static_opt::run(config),
        Mode::EmgAssisted => crate::static_opt::run_assisted(config),
    }
}

pub(crate) fn quality_json(quality: &ChannelQuality) -> serde_json::Value {
    serde_json::json!({
        "samples": quality.samples,
        "clipped_fraction": quality.clipped_fraction,
        "clipped": quality.clipped,
        "flat": quality.flat,
        "mains_hz": quality.mains_hz,
        "mains_ratio": quality.mains_ratio,
        "mean_frequency_hz": quality.mean_frequency_hz,
        "median_frequency_hz": quality.median_frequency_hz,
        "baseline_noise": quality.baseline_noise,
        "signal_to_noise": quality.signal_to_noise,
    })
}

fn run_emg(config: &Config) -> Result<String> {
    let mut session = condition_session(config, None)?;
    for t in &mut session {
        t.envelopes = t.envelopes.slice_time(t.window.0, t.window.1)?;
    }
    // Everything is computed before anything is written: a failing run leaves old outputs.
    let mut summary = format!("myodyn run '{}' (mode emg)\n", config.run_name());
    let mut trials_json = Vec::new();
    for t in &session {
        summary.push_str(&format!(
            "\ntrial {}: {} channels at {} Hz, {} samples in [{:.4}, {:.4}] s, from {}\n",
            t.trial,
            t.envelopes.n_columns(),
            t.sampling_rate,
            t.envelopes.n_rows(),
            t.envelopes.time()[0],
            t.envelopes.time()[t.envelopes.n_rows() - 1],
            t.file.display()
        ));
        let width = t
            .envelopes
            .labels()
            .iter()
            .map(|l| l.len())
            .max()
            .unwrap_or(7)
            .max(7);
        summary.push_str(&format!(
            "  {:width$}  {:>12}  {:>10}  {:>12}\n",
            "channel", "divisor", "peak", "samples > 1"
        ));
        let mut channels_json = Vec::new();
        for (k, label) in t.envelopes.labels().iter().enumerate() {
            let column = t.envelopes.column(label)?;
            let peak = myodyn_emg::chain::peak(column);
            let divisor = t.peaks.as_ref().map(|p| p[k]);
            let above = t
                .exceedances
                .get(k)
                .map(|e| e.samples_above_one)
                .unwrap_or(0);
            summary.push_str(&format!(
                "  {label:width$}  {:>12}  {:>10.4}  {:>12}\n",
                divisor
                    .map(|d| format!("{d:.5e}"))
                    .unwrap_or_else(|| "none".into()),
                peak,
                if divisor.is_some() {
                    above.to_string()
                } else {
                    "-".into()
                }
            ));
            let mut channel = serde_json::json!({
                "channel": label,
                "divisor": divisor,
                "peak_in_window": peak,
                "samples_above_one": divisor.map(|_| above),
            });
            if let Some(q) = t.quality.as_ref().and_then(|q| q.get(k)) {
                channel["quality"] = quality_json(&q.1);
            }
            channels_json.push(channel);
        }
        if let Some(q) = &t.quality {
            summary.push_str("  signal quality of the raw channels (whole file):\n");
            for line in emg_stage::format_quality(q).lines() {
                summary.push_str(&format!("  {line}\n"));
            }
        }
        trials_json.push(serde_json::json!({
            "trial": t.trial,
            "emg_file": t.file,
            "sampling_rate_hz": t.sampling_rate,
            "start_s": t.envelopes.time()[0],
            "stop_s": t.envelopes.time()[t.envelopes.n_rows() - 1],
            "channels": channels_json,
        }));
    }
    let dir = &config.output.dir;
    for t in &session {
        write_output(
            &dir.join(&t.trial),
            "emg_envelopes",
            &t.envelopes,
            config.output.format,
        )?;
    }
    let json = serde_json::json!({
        "run": config.run_name(),
        "mode": "emg",
        "config": config.source,
        "trials": trials_json,
    });
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::new(e.to_string()))?;
    write_atomic(&dir.join("emg_summary.json"), text.as_bytes())?;
    summary.push_str(&format!("\nwrote {}\n", dir.display()));
    Ok(summary)
}

/// `myodyn check`: every file exists and parses, every named column exists, rates and windows
/// are compatible. Returns the summary printed on success.
pub fn check(config: &Config) -> Result<String> {
    if config.run.mode == Mode::StaticOptimization {
        return crate::static_opt::check(config);
    }
    let settings = emg_stage::chain_settings(&config.emg);
    let mut summary = format!(
        "{}: mode {}, {} trial(s)\n",
        config.source.display(),
        config.run.mode.name(),
        config.trials.len()
    );
    for trial in &config.trials {
        let emg_path = trial.emg()?;
        let mut raw = read_table(emg_path, &read_options(trial, config.emg.allow_gaps))?;
        if let Some(rate) = config.emg.resample_hz {
            raw = resample_uniform(&raw, rate)?;
        }
        let channels = emg_stage::channels_of(&raw, &config.emg.channels)?;
        let rate = raw.select(&channels)?.uniform_rate(RATE_TOLERANCE)?;
        if config.emg.input == EmgInput::Raw {
            myodyn_emg::chain::chain_for_channel(&settings, rate, &channels[0])
                .map_err(|e| emg_stage::emg_error(Some(emg_path), e))?;
            let pad = myodyn_emg::filter::default_pad_length(
                &myodyn_emg::butter(
                    settings.order,
                    myodyn_emg::FilterKind::Lowpass(rate / 4.0),
                    rate,
                )
                .map_err(|e| emg_stage::emg_error(Some(emg_path), e))?,
            );
            if raw.n_rows() <= 4 * pad {
                return Err(Error::in_file(
                    trial.emg()?,
                    format!("only {} samples: too short to filter", raw.n_rows()),
                ));
            }
        }
        let (start, stop) = trial_window(trial, &raw, "EMG")?;
        summary.push_str(&format!(
            "  trial {}: EMG {} channel(s) at {rate:.6} Hz over [{:.4}, {:.4}] s; window [{start:.4}, {stop:.4}] s\n",
            trial.name,
            channels.len(),
            raw.time()[0],
            raw.time()[raw.n_rows() - 1],
        ));
        summary.push_str(&format!("    channels: {}\n", channels.join(", ")));
        for notes in raw.notes.iter() {
            summary.push_str(&format!("    note: {notes}\n"));
        }
        for mvc_path in &trial.mvc {
            let mvc = read_table(mvc_path, &read_options(trial, config.emg.allow_gaps))?;
            for c in &channels {
                if mvc.index_of(c).is_err() {
                    return Err(Error::in_file(
                        mvc_path,
                        format!(
                            "MVC file has no channel '{c}' that the EMG file {} uses; its channels are: {}",
                            emg_path.display(),
                            mvc.labels().join(", ")
                        ),
                    ));
                }
            }
            summary.push_str(&format!(
                "    MVC {}: {} samples\n",
                mvc_path.display(),
                mvc.n_rows()
            ));
        }
        if let Some(id_path) = &trial.inverse_dynamics {
            let id = read_table(id_path, &ReadOptions::default())?;
            for column in trial.dofs.values() {
                id.index_of(column)?;
            }
            trial_window(trial, &id, "inverse dynamics")?;
            summary.push_str(&format!(
                "    inverse dynamics {}: {}\n",
                id_path.display(),
                trial
                    .dofs
                    .iter()
                    .map(|(dof, column)| format!("{dof} <- {column}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        } else if !trial.dofs.is_empty() {
            return Err(Error::in_file(
                &config.source,
                format!(
                    "trial '{}' names dofs but no inverse_dynamics file",
                    trial.name
                ),
            ));
        }
        let geometry: Vec<(&str, &PathBuf)> = trial
            .muscle_tendon_lengths
            .iter()
            .map(|p| ("muscle-tendon lengths", p))
            .chain(
                trial
                    .muscle_tendon_velocities
                    .iter()
                    .map(|p| ("muscle-tendon velocities", p)),
            )
            .chain(trial.moment_arms.values().map(|p| ("moment arms", p)))
            .collect();
        for (what, path) in geometry {
            let table = read_table(path, &ReadOptions::default())?;
            trial_window(trial, &table, what)?;
            summary.push_str(&format!(
                "    {what} {}: {} muscles\n",
                path.display(),
                table.n_columns()
            ));
        }
    }
    if matches!(config.run.mode, Mode::EmgDriven | Mode::EmgAssisted) {
        summary.push_str(&crate::driven::check_subject(config)?);
    }
    summary.push_str("configuration and data are consistent\n");
    Ok(summary)
}
