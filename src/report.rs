//! The report of a run folder: `report.html` and `metrics.csv`, built from the files the run
//! wrote (so `myodyn report RUN_DIR` rebuilds it at any time, and its numbers are those of
//! `metrics.json`).

use crate::error::{Error, Result};
use crate::output::{CalibrationFile, DofMetrics};
use myodyn_io::{read_table, write_atomic, ReadOptions, Table};
use myodyn_report::html::{
    metrics_csv, render, CalibrationSection, DofComparison, ParameterRow, Report, Series,
    TrialSection,
};
use myodyn_report::Agreement;
use serde::Deserialize;
use serde_json::Value;
use std::path::Path;

fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
    serde_json::from_str(&text).map_err(|e| Error::in_file(path, format!("not valid JSON: {e}")))
}

/// A number of a JSON document to `decimals`, or "n/a".
fn number(v: &Value, decimals: usize) -> String {
    v.as_f64()
        .map(|x| format!("{x:.decimals$}"))
        .unwrap_or_else(|| "n/a".into())
}

/// The signal-quality cells of one channel's `quality` object (clipped share and flag, flat,
/// mains ratio, mean and median frequency, SNR) and whether it needs attention (flat, clipped,
/// mains above 10 % or SNR below 2).
fn quality_cells(q: &Value) -> (Vec<(String, String)>, bool) {
    let yes = |v: &Value| if v.as_bool() == Some(true) { "yes" } else { "" }.to_string();
    let attention = q["flat"].as_bool().unwrap_or(false)
        || q["clipped"].as_bool().unwrap_or(false)
        || q["mains_ratio"].as_f64().unwrap_or(0.0) > 0.1
        || q["signal_to_noise"].as_f64().is_some_and(|s| s < 2.0);
    let cells = vec![
        (
            "clipped %".to_string(),
            q["clipped_fraction"]
                .as_f64()
                .map(|v| format!("{:.3}", 100.0 * v))
                .unwrap_or_default(),
        ),
        ("clipped".to_string(), yes(&q["clipped"])),
        ("flat".to_string(), yes(&q["flat"])),
        ("mains ratio".to_string(), number(&q["mains_ratio"], 4)),
        ("mean Hz".to_string(), number(&q["mean_frequency_hz"], 1)),
        (
            "median Hz".to_string(),
            number(&q["median_frequency_hz"], 1),
        ),
        ("SNR".to_string(), number(&q["signal_to_noise"], 1)),
    ];
    (cells, attention)
}

/// The (setting, value) lines a run wrote into its metrics.json or emg_summary.json.
fn settings_of(document: &Value) -> Vec<(String, String)> {
    document["settings"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|s| {
            Some((
                s["setting"].as_str()?.to_string(),
                s["value"].as_str()?.to_string(),
            ))
        })
        .collect()
}

fn series(table: &Table) -> Vec<Series> {
    table
        .labels()
        .iter()
        .zip(table.columns())
        .map(|(l, c)| Series {
            label: l.clone(),
            time: table.time().to_vec(),
            values: c.clone(),
        })
        .collect()
}

/// One line on a dof's joint stiffness from its metrics.json entry.
fn stiffness_note(d: &Value) -> Option<String> {
    let k = d.get("joint_stiffness")?;
    let pairs: Vec<String> = k["unstable_pairs"]
        .as_array()
        .into_iter()
        .flatten()
        .take(3)
        .map(|p| {
            format!(
                "{}–{} ({} frames)",
                p["agonist"].as_str().unwrap_or("?"),
                p["antagonist"].as_str().unwrap_or("?"),
                p["frames"]
            )
        })
        .collect();
    let number = |key: &str| {
        k[key]
            .as_f64()
            .map(|v| format!("{v:.1}"))
            .unwrap_or_else(|| "–".into())
    };
    Some(format!(
        "{}: mean co-contraction index {}; median K {} N·m/rad (range {} to {}); K < 0 in {} frames; an unstable co-contracted pair in {} frames{}",
        d["dof"].as_str().unwrap_or("?"),
        k["co_contraction_index_mean"]
            .as_f64()
            .map(|v| format!("{v:.3}"))
            .unwrap_or_else(|| "–".into()),
        number("median_nm_per_rad"),
        number("min_nm_per_rad"),
        number("max_nm_per_rad"),
        k["frames_negative"],
        k["frames_with_unstable_pair"],
        if pairs.is_empty() {
            String::new()
        } else {
            format!(", most often {}", pairs.join(", "))
        }
    ))
}

/// The strings of a JSON list (none where it is not one).
fn strings(list: &serde_json::Value) -> Vec<String> {
    list.as_array()
        .into_iter()
        .flatten()
        .filter_map(|w| w.as_str().map(str::to_string))
        .collect()
}

/// The tables a report reads: those a run has just written, as it holds them (the files' text
/// is Ryū's shortest round-trip digits, so reading them back gives the same numbers), else the
/// files themselves.
#[derive(Default)]
pub struct Written<'a> {
    tables: std::collections::HashMap<std::path::PathBuf, &'a Table>,
}

impl<'a> Written<'a> {
    /// `table` is what the file at `path` holds.
    pub fn insert(&mut self, path: std::path::PathBuf, table: &'a Table) {
        self.tables.insert(path, table);
    }

    fn read(&self, path: &Path) -> Result<Table> {
        match self.tables.get(path) {
            Some(table) => Ok((*table).clone()),
            None => Ok(read_table(path, &ReadOptions::default())?),
        }
    }
}

/// Build the report of `dir` (a folder written by `myodyn run` in mode emg_driven or by
/// `myodyn calibrate`) and write `report.html` and `metrics.csv` into it.
pub fn write_report(dir: &Path) -> Result<String> {
    write_report_of(dir, &Written::default())
}

/// [`write_report`], taking the tables in `written` from memory instead of their files.
pub fn write_report_of(dir: &Path, written: &Written<'_>) -> Result<String> {
    let metrics_path = dir.join("metrics.json");
    if !metrics_path.exists() && dir.join("combinations.json").exists() {
        return write_combinations_report_of(dir, written);
    }
    if !metrics_path.exists() && dir.join("emg_summary.json").exists() {
        return write_emg_report_of(dir, written);
    }
    if !metrics_path.exists() {
        let hint = if dir.join("stability.json").exists() {
            ": a stability study's folder, whose page stability.html `myodyn stability -o DIR` writes"
        } else {
            ""
        };
        return Err(Error::in_file(
            dir,
            format!(
                "no metrics.json: not a folder written by `myodyn run` or `myodyn calibrate`{hint}"
            ),
        ));
    }
    let metrics = read_json(&metrics_path)?;
    // Each trial's tables are read back and its section built in parallel.
    use rayon::prelude::*;
    let trial_list = metrics["trials"]
        .as_array()
        .ok_or_else(|| Error::in_file(&metrics_path, "no 'trials' list"))?;
    let trials: Vec<TrialSection> = trial_list
        .par_iter()
        .map(|t| -> Result<TrialSection> {
            let name = t["trial"].as_str().unwrap_or_default().to_string();
            let trial_dir = dir.join(&name);
            let table = |stem: &str| -> Result<Table> {
                let sto = trial_dir.join(format!("{stem}.sto"));
                let path = if sto.exists() {
                    sto
                } else {
                    trial_dir.join(format!("{stem}.csv"))
                };
                written.read(&path)
            };
            let moments = table("moments")?;
            let mut dofs = Vec::new();
            for d in t["dofs"].as_array().into_iter().flatten() {
                let dof = d["dof"].as_str().unwrap_or_default().to_string();
                // The writers' own type: a renamed or missing key is an error naming the file.
                let read_agreement = |d: &serde_json::Value| -> Result<Agreement> {
                    let m = DofMetrics::deserialize(d).map_err(|e| {
                        Error::in_file(&metrics_path, format!("a dof of trial '{name}': {e}"))
                    })?;
                    Ok(Agreement {
                        samples: m.samples,
                        rmse: m.rmse_nm,
                        nrmse: m.nrmse,
                        r_squared: m.r_squared,
                        pearson_r: m.pearson_r,
                        peak_model: m.peak_model_nm,
                        peak_reference: m.peak_inverse_dynamics_nm,
                    })
                };
                let agreement = read_agreement(d)?;
                let without_flagged_cycles = match d.get("without_flagged_cycles") {
                    Some(w) if w.is_object() => Some(read_agreement(w)?),
                    _ => None,
                };
                dofs.push(DofComparison {
                    time: moments.time().to_vec(),
                    model: moments.column(&format!("{dof}_model"))?.to_vec(),
                    inverse_dynamics: moments.column(&format!("{dof}_inverse_dynamics"))?.to_vec(),
                    dof,
                    agreement,
                    without_flagged_cycles,
                });
            }
            let mut flags = Vec::new();
            for m in t["muscles"].as_array().into_iter().flatten() {
                let counts: Vec<(String, u64)> = [
                    ("negative stiffness", "frames_negative_stiffness"),
                    (
                        "fibre length out of range",
                        "frames_fiber_length_out_of_range",
                    ),
                    ("slack", "frames_slack"),
                    ("no equilibrium", "frames_not_converged"),
                    (
                        "velocity beyond the curve",
                        "frames_fiber_velocity_beyond_max",
                    ),
                    (
                        "excitation samples clamped to [0, 1]",
                        "excitation_samples_clamped",
                    ),
                ]
                .iter()
                .filter_map(|(label, key)| {
                    m[*key]
                        .as_u64()
                        .filter(|n| *n > 0)
                        .map(|n| (label.to_string(), n))
                })
                .collect();
                if !counts.is_empty() {
                    flags.push((m["muscle"].as_str().unwrap_or_default().to_string(), counts));
                }
            }
            let quality: Vec<_> = t["emg_quality"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|q| {
                    let (cells, attention) = quality_cells(q);
                    (
                        q["channel"].as_str().unwrap_or_default().to_string(),
                        cells,
                        attention,
                    )
                })
                .collect();
            Ok(TrialSection {
                role: t["role"].as_str().map(str::to_string),
                dofs,
                excitations: table("excitations").map(|t| series(&t)).unwrap_or_default(),
                activations: series(&table("activations")?),
                forces: series(&table("muscle_forces")?),
                // The reserve moments, without the per-frame solver status column.
                reserves: table("reserves")
                    .map(|t| {
                        let mut s = series(&t);
                        s.retain(|s| s.label != "solved_exactly");
                        s
                    })
                    .unwrap_or_default(),
                frames_not_solved: t["frames_not_solved_exactly"].as_u64(),
                cycles: t["cycles"]["cycles"]
                    .as_array()
                    .map(|list| {
                        list.iter()
                            .map(|c| myodyn_report::html::CycleRow {
                                start_s: c["start_s"].as_f64().unwrap_or(f64::NAN),
                                end_s: c["end_s"].as_f64().unwrap_or(f64::NAN),
                                flag: c["flag"].as_str().unwrap_or_default().to_string(),
                            })
                            .collect()
                    })
                    .unwrap_or_default(),
                flags,
                quality,
                joint_stiffness: table("joint_stiffness")
                    .map(|t| {
                        let mut s = series(&t);
                        s.retain(|s| {
                            !s.label.ends_with("_unstable_pairs")
                                && !s.label.ends_with("_co_contraction")
                        });
                        s
                    })
                    .unwrap_or_default(),
                stiffness_notes: t["dofs"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(stiffness_note)
                    .collect(),
                moment_arm_slopes: t["moment_arm_slopes"].as_str().map(str::to_string),
                warnings: strings(&t["warnings"]),
                emg_comparison: t["emg_comparison"]["muscles"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|m| myodyn_report::html::EmgComparisonRow {
                        muscle: m["muscle"].as_str().unwrap_or_default().to_string(),
                        emg_on_fraction: m["emg_on_fraction"].as_f64().unwrap_or(f64::NAN),
                        activation_on_fraction: m["activation_on_fraction"]
                            .as_f64()
                            .unwrap_or(f64::NAN),
                        on_off_agreement: m["on_off_agreement"].as_f64().unwrap_or(f64::NAN),
                        pearson_r: m["pearson_r"].as_f64(),
                    })
                    .collect(),
                emg_on_threshold: t["emg_comparison"]["threshold_of_peak"].as_f64(),
                co_contraction_pairs: t["dofs"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .flat_map(|d| {
                        let dof = d["dof"].as_str().unwrap_or_default().to_string();
                        d["joint_stiffness"]["co_contraction_pairs"]
                            .as_array()
                            .into_iter()
                            .flatten()
                            .map(move |p| myodyn_report::html::PairRow {
                                dof: dof.clone(),
                                agonist: p["agonist"].as_str().unwrap_or_default().to_string(),
                                antagonist: p["antagonist"]
                                    .as_str()
                                    .unwrap_or_default()
                                    .to_string(),
                                mean_index: p["mean_index"].as_f64().unwrap_or(f64::NAN),
                            })
                    })
                    .collect(),
                name,
            })
        })
        .collect::<Result<_>>()?;
    let calibration_path = dir.join("calibration.json");
    let calibration = if calibration_path.exists() {
        let c: CalibrationFile = serde_json::from_value(read_json(&calibration_path)?)
            .map_err(|e| Error::in_file(&calibration_path, e.to_string()))?;
        Some(CalibrationSection {
            trials: c.calibration_trials,
            parameters: c
                .parameters
                .into_iter()
                .map(|p| ParameterRow {
                    name: p.parameter,
                    initial: p.initial,
                    calibrated: p.calibrated,
                    lower: p.lower,
                    upper: p.upper,
                    at_bound: p.at_bound,
                    ci95: p.ci95_half_width,
                    flags: p.flags,
                })
                .collect(),
            warnings: c.warnings,
            condition_number: c.condition_number,
            aic: c.aic,
            bic: c.bic,
            objective: c.objective,
            objective_initial: c.objective_initial,
            moment_term: c.moment_term.is_finite().then_some(c.moment_term),
            history: c.objective_history,
        })
    } else {
        None
    };
    let report = Report {
        mode: metrics["mode"].as_str().unwrap_or_default().to_string(),
        title: format!(
            "myodyn report: {}",
            metrics["run"].as_str().unwrap_or("run")
        ),
        subtitle: format!(
            "mode {}, subject '{}', configuration {}",
            metrics["mode"].as_str().unwrap_or("?"),
            metrics["subject"].as_str().unwrap_or("?"),
            metrics["config"].as_str().unwrap_or("?")
        ),
        trials,
        calibration,
        settings: settings_of(&metrics),
        model_notes: metrics["model_notes"]
            .as_array()
            .map(|notes| {
                notes
                    .iter()
                    .filter_map(|n| n.as_str().map(str::to_string))
                    .collect()
            })
            .unwrap_or_default(),
    };
    write_atomic(&dir.join("report.html"), render(&report).as_bytes())?;
    write_atomic(&dir.join("metrics.csv"), metrics_csv(&report).as_bytes())?;
    Ok(format!(
        "wrote {} and {}\n",
        dir.join("report.html").display(),
        dir.join("metrics.csv").display()
    ))
}

/// `myodyn compare`: one Markdown table of the agreement of several run folders (each with its
/// `metrics.json`), row by row per trial, degree of freedom and run, with and without the cycles
/// flagged by `[cycles]`. `runs` are (label, folder).
pub fn compare(runs: &[(String, std::path::PathBuf)]) -> Result<String> {
    if runs.is_empty() {
        return Err(Error::new(
            "no runs to compare: give LABEL=RUN_FOLDER arguments".to_string(),
        ));
    }
    // A multi-combination folder stands for its combinations, each labelled LABEL/folder.
    let mut expanded = Vec::new();
    for (label, dir) in runs {
        let list = dir.join("combinations.json");
        if !dir.join("metrics.json").exists() && list.exists() {
            for c in read_json(&list)?["combinations"]
                .as_array()
                .into_iter()
                .flatten()
            {
                let folder = c["folder"].as_str().unwrap_or_default();
                expanded.push((format!("{label}/{folder}"), dir.join(folder)));
            }
        } else {
            expanded.push((label.clone(), dir.clone()));
        }
    }
    let mut loaded = Vec::new();
    for (label, dir) in &expanded {
        let path = dir.join("metrics.json");
        if !path.exists() {
            let what = if dir.join("emg_summary.json").exists() {
                "a mode-emg folder: it has EMG envelopes but no moments or muscles to compare (its report.html shows them)"
            } else if dir.join("stability.json").exists() {
                "a stability study's folder: stability.json and unstable_fractions.csv hold its numbers"
            } else {
                "not a folder written by `myodyn run` or `myodyn calibrate` (nor a multi-combination folder with combinations.json)"
            };
            return Err(Error::in_file(dir, format!("no metrics.json: {what}")));
        }
        loaded.push((label.clone(), read_json(&path)?, path));
    }
    // Trials and dofs in the order of the first run; roles from whichever run has them.
    let first = &loaded[0].1;
    let mut role = std::collections::BTreeMap::new();
    for (_, m, _) in &loaded {
        for t in m["trials"].as_array().into_iter().flatten() {
            if let (Some(n), Some(r)) = (t["trial"].as_str(), t["role"].as_str()) {
                role.entry(n.to_string()).or_insert_with(|| r.to_string());
            }
        }
    }
    let cell =
        |v: Option<f64>, d: usize| v.map(|x| format!("{x:.d$}")).unwrap_or_else(|| "–".into());
    let mut out = String::from(
        "| trial | dof | run | RMSE (N·m) | R² | r | RMSE (N·m), flagged cycles excluded | R², excl. | r, excl. | cycles flagged |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for t in first["trials"].as_array().into_iter().flatten() {
        let trial = t["trial"].as_str().unwrap_or_default();
        for d in t["dofs"].as_array().into_iter().flatten() {
            let dof = d["dof"].as_str().unwrap_or_default();
            for (label, m, path) in &loaded {
                let Some(other) = m["trials"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .find(|x| x["trial"] == trial)
                else {
                    return Err(Error::in_file(path, format!("no trial '{trial}'")));
                };
                let Some(e) = other["dofs"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .find(|x| x["dof"] == dof)
                else {
                    return Err(Error::in_file(
                        path,
                        format!("trial '{trial}' has no dof '{dof}'"),
                    ));
                };
                let w = &e["without_flagged_cycles"];
                let flagged = match (
                    other["cycles"]["flagged"].as_u64(),
                    other["cycles"]["count"].as_u64(),
                ) {
                    (Some(f), Some(c)) => format!("{f} of {c}"),
                    _ => "–".into(),
                };
                out.push_str(&format!(
                    "| {trial}{} | {dof} | {label} | {} | {} | {} | {} | {} | {} | {flagged} |\n",
                    role.get(trial)
                        .map(|r| format!(" ({r})"))
                        .unwrap_or_default(),
                    cell(e["rmse_nm"].as_f64(), 2),
                    cell(e["r_squared"].as_f64(), 3),
                    cell(e["pearson_r"].as_f64(), 3),
                    cell(w["rmse_nm"].as_f64(), 2),
                    cell(w["r_squared"].as_f64(), 3),
                    cell(w["pearson_r"].as_f64(), 3),
                ));
            }
        }
    }
    out.push_str(&muscle_differences(&expanded, first)?);
    Ok(out)
}

/// Per trial and muscle, how far each run's activations and forces are from the first run's
/// (on the first run's frames): RMS and largest |Δ activation|, RMS Δ force, and peak force.
fn muscle_differences(runs: &[(String, std::path::PathBuf)], first: &Value) -> Result<String> {
    let read = |dir: &Path, trial: &str, stem: &str| -> Result<Option<Table>> {
        for ext in ["sto", "csv"] {
            let path = dir.join(trial).join(format!("{stem}.{ext}"));
            if path.exists() {
                return Ok(Some(read_table(&path, &ReadOptions::default())?));
            }
        }
        Ok(None)
    };
    let mut out = String::from("\nActivations and forces against the first run, on its frames:\n\n| trial | muscle | run | RMS Δ activation | max abs Δ activation | RMS Δ force (N) | peak force (N) |\n| --- | --- | --- | --- | --- | --- | --- |\n");
    let mut rows = 0;
    let (reference_label, reference_dir) = &runs[0];
    for t in first["trials"].as_array().into_iter().flatten() {
        let trial = t["trial"].as_str().unwrap_or_default();
        let (Some(a0), Some(f0)) = (
            read(reference_dir, trial, "activations")?,
            read(reference_dir, trial, "muscle_forces")?,
        ) else {
            continue;
        };
        for muscle in a0.labels() {
            for (label, dir) in runs {
                let (Some(a), Some(f)) = (
                    read(dir, trial, "activations")?,
                    read(dir, trial, "muscle_forces")?,
                ) else {
                    continue;
                };
                if a.index_of(muscle).is_err() {
                    continue;
                }
                let a = a
                    .select(std::slice::from_ref(muscle))?
                    .interpolate_onto(a0.time())?;
                let f = f
                    .select(std::slice::from_ref(muscle))?
                    .interpolate_onto(f0.time())?;
                let (da, df): (Vec<f64>, Vec<f64>) = a.columns()[0]
                    .iter()
                    .zip(a0.column(muscle)?)
                    .map(|(x, y)| x - y)
                    .zip(
                        f.columns()[0]
                            .iter()
                            .zip(f0.column(muscle)?)
                            .map(|(x, y)| x - y),
                    )
                    .unzip();
                let rms = |d: &[f64]| {
                    (d.iter().map(|v| v * v).sum::<f64>() / d.len().max(1) as f64).sqrt()
                };
                let largest = da.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let peak = f.columns()[0].iter().copied().fold(0.0, f64::max);
                out.push_str(&format!(
                    "| {trial} | {muscle} | {label}{} | {:.4} | {largest:.4} | {:.2} | {peak:.1} |\n",
                    if label == reference_label { " (reference)" } else { "" },
                    rms(&da),
                    rms(&df),
                ));
                rows += 1;
            }
        }
    }
    Ok(if rows == 0 { String::new() } else { out })
}

/// The page of a multi-combination static-optimisation folder (`combinations.json` lists the
/// combinations' folders): every combination's own report, then `report.html` with the
/// combinations side by side.
pub fn write_combinations_report(dir: &Path) -> Result<String> {
    write_combinations_report_of(dir, &Written::default())
}

fn write_combinations_report_of(dir: &Path, written: &Written<'_>) -> Result<String> {
    use myodyn_report::html::{
        render_combinations, CombinationColumn, CombinationDof, CombinationTrial, CombinationsPage,
        OpposingForce,
    };
    let list_path = dir.join("combinations.json");
    let list = read_json(&list_path)?;
    let mut combinations = Vec::new();
    let mut settings = Vec::new();
    for c in list["combinations"]
        .as_array()
        .ok_or_else(|| Error::in_file(&list_path, "no 'combinations' list"))?
    {
        let folder = c["folder"]
            .as_str()
            .ok_or_else(|| Error::in_file(&list_path, "a combination without 'folder'"))?;
        let sub = dir.join(folder);
        write_report_of(&sub, written)?;
        let metrics_path = sub.join("metrics.json");
        let metrics = read_json(&metrics_path)?;
        if settings.is_empty() {
            settings = settings_of(&metrics);
        }
        let mut trials = Vec::new();
        for t in metrics["trials"].as_array().into_iter().flatten() {
            let name = t["trial"].as_str().unwrap_or_default().to_string();
            let table = |stem: &str| -> Result<Table> {
                let sto = sub.join(&name).join(format!("{stem}.sto"));
                let path = if sto.exists() {
                    sto
                } else {
                    sub.join(&name).join(format!("{stem}.csv"))
                };
                written.read(&path)
            };
            let (forces, moments) = (table("muscle_forces")?, table("moments")?);
            let mut dofs = Vec::new();
            for d in t["dofs"].as_array().into_iter().flatten() {
                let dof = d["dof"].as_str().unwrap_or_default().to_string();
                let id = moments.column(&format!("{dof}_inverse_dynamics"))?;
                let mut opposing = Vec::new();
                for (sign, positive_moment) in [("+", true), ("−", false)] {
                    let frames: Vec<usize> = (0..id.len())
                        .filter(|&f| {
                            if positive_moment {
                                id[f] > 1.0
                            } else {
                                id[f] < -1.0
                            }
                        })
                        .collect();
                    for arm in d["mean_moment_arms_m"].as_array().into_iter().flatten() {
                        let r = arm["mean_moment_arm_m"].as_f64().unwrap_or(0.0);
                        let against = if positive_moment { r < -1e-4 } else { r > 1e-4 };
                        if !against || frames.is_empty() {
                            continue;
                        }
                        let muscle = arm["muscle"].as_str().unwrap_or_default();
                        let f = forces.column(muscle)?;
                        let peak = frames.iter().map(|&k| f[k]).fold(0.0, f64::max);
                        let mean = frames.iter().map(|&k| f[k]).sum::<f64>() / frames.len() as f64;
                        opposing.push(OpposingForce {
                            muscle: muscle.to_string(),
                            moment_sign: sign.to_string(),
                            frames: frames.len(),
                            peak_n: peak,
                            mean_n: mean,
                        });
                    }
                }
                dofs.push(CombinationDof {
                    rmse: d["rmse_nm"].as_f64().unwrap_or(f64::NAN),
                    peak_reserve: d["peak_reserve_nm"].as_f64().unwrap_or(f64::NAN),
                    opposing,
                    dof,
                });
            }
            trials.push(CombinationTrial {
                muscles: t["muscles"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|m| {
                        (
                            m["muscle"].as_str().unwrap_or_default().to_string(),
                            m["peak_force_n"].as_f64().unwrap_or(f64::NAN),
                            m["mean_force_n"].as_f64().unwrap_or(f64::NAN),
                        )
                    })
                    .collect(),
                forces: series(&forces),
                dofs,
                name,
            });
        }
        combinations.push(CombinationColumn {
            folder: folder.to_string(),
            criterion: c["criterion"].as_str().unwrap_or_default().to_string(),
            model: c["model"].as_str().unwrap_or_default().to_string(),
            trials,
        });
    }
    let page = CombinationsPage {
        title: format!(
            "myodyn static optimisation: {}",
            list["run"].as_str().unwrap_or("run")
        ),
        subtitle: format!(
            "{} combinations, subject '{}', configuration {}",
            combinations.len(),
            list["subject"].as_str().unwrap_or("?"),
            list["config"].as_str().unwrap_or("?")
        ),
        settings,
        combinations,
    };
    write_atomic(
        &dir.join("report.html"),
        render_combinations(&page).as_bytes(),
    )?;
    Ok(format!("wrote {}\n", dir.join("report.html").display()))
}

/// The page of a run in mode `emg` (emg_summary.json and each trial's envelopes).
pub fn write_emg_report(dir: &Path) -> Result<String> {
    write_emg_report_of(dir, &Written::default())
}

fn write_emg_report_of(dir: &Path, written: &Written<'_>) -> Result<String> {
    let summary_path = dir.join("emg_summary.json");
    let summary = read_json(&summary_path)?;
    let mut trials = Vec::new();
    for t in summary["trials"]
        .as_array()
        .ok_or_else(|| Error::in_file(&summary_path, "no 'trials' list"))?
    {
        let name = t["trial"].as_str().unwrap_or_default().to_string();
        let sto = dir.join(&name).join("emg_envelopes.sto");
        let path = if sto.exists() {
            sto
        } else {
            dir.join(&name).join("emg_envelopes.csv")
        };
        let envelopes = series(&written.read(&path)?);
        let channels = t["channels"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|c| {
                let (quality, attention) = quality_cells(&c["quality"]);
                let mut cells = vec![
                    ("divisor".to_string(), number(&c["divisor"], 5)),
                    ("peak".to_string(), number(&c["peak_in_window"], 4)),
                    (
                        "samples > 1".to_string(),
                        c["samples_above_one"]
                            .as_u64()
                            .map(|n| n.to_string())
                            .unwrap_or_else(|| "n/a".into()),
                    ),
                ];
                cells.extend(quality);
                (
                    c["channel"].as_str().unwrap_or_default().to_string(),
                    cells,
                    attention || c["samples_above_one"].as_u64().unwrap_or(0) > 0,
                )
            })
            .collect();
        trials.push(myodyn_report::html::EmgTrial {
            source: format!(
                "{} at {} Hz, window {}–{} s",
                t["emg_file"].as_str().unwrap_or("?"),
                t["sampling_rate_hz"],
                t["start_s"],
                t["stop_s"]
            ),
            warnings: strings(&t["warnings"]),
            channels,
            envelopes,
            name,
        });
    }
    let settings = settings_of(&summary);
    let html = myodyn_report::html::render_emg(
        &format!("myodyn EMG: {}", summary["run"].as_str().unwrap_or("run")),
        &format!(
            "mode emg (conditioning only), configuration {}",
            summary["config"].as_str().unwrap_or("?")
        ),
        &settings,
        &trials,
    );
    write_atomic(&dir.join("report.html"), html.as_bytes())?;
    Ok(format!("wrote {}\n", dir.join("report.html").display()))
}
