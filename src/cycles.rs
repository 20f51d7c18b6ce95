//! `[cycles]`: each trial's cycles (segmented on one signal of its kinematics or inverse
//! dynamics), their plausibility against the trial's median cycle, and agreement figures with
//! the flagged cycles left out. The algorithm is `myodyn_report::cycles`.

use crate::driven::Inputs;
use myodyn_io::config::{Config, CyclesSection, TrialSection};
use myodyn_io::{read_table, Error, ReadOptions, Result};
use myodyn_report::cycles::{assess_cycles, keep_mask, Crossing, Cycle, CycleSettings, FlagReason};
use myodyn_report::{agreement, Agreement};

fn settings(section: &CyclesSection) -> CycleSettings {
    CycleSettings {
        crossing: if section.crossing == "rising" {
            Crossing::Rising
        } else {
            Crossing::Falling
        },
        threshold: section.threshold,
        hysteresis: section.hysteresis,
        min_cycle_s: section.min_cycle_s,
        max_cycle_s: section.max_cycle_s,
        outlier_ratio: section.outlier_ratio,
    }
}

/// The trial's cycles on its frame clock, or None without a `[cycles]` section.
pub(crate) fn trial_cycles(
    config: &Config,
    trial: &TrialSection,
    inputs: &Inputs,
) -> Result<Option<Vec<Cycle>>> {
    let Some(section) = &config.cycles else {
        return Ok(None);
    };
    let mut tried = Vec::new();
    let mut signal = None;
    for path in [trial.kinematics.as_ref(), trial.inverse_dynamics.as_ref()]
        .into_iter()
        .flatten()
    {
        let table = read_table(path, &ReadOptions::default())?;
        if table.index_of(&section.signal).is_ok() {
            let selected = table.select(std::slice::from_ref(&section.signal))?;
            signal = Some(selected.interpolate_onto(&inputs.times)?.columns()[0].clone());
            break;
        }
        tried.push(path.display().to_string());
    }
    let signal = signal.ok_or_else(|| {
        Error::in_file(
            &config.source,
            format!(
                "trial '{}': [cycles] signal '{}' is not a column of {}",
                trial.name,
                section.signal,
                if tried.is_empty() {
                    "any file (give the trial a kinematics or inverse_dynamics file)".to_string()
                } else {
                    tried.join(" or ")
                }
            ),
        )
        .with_location("key cycles.signal")
    })?;
    Ok(Some(assess_cycles(
        &inputs.times,
        &signal,
        &inputs.inverse_dynamics,
        &settings(section),
    )))
}

/// Frames to keep: all, or those outside flagged cycles.
pub(crate) fn keep(frames: usize, cycles: Option<&[Cycle]>) -> Vec<bool> {
    match cycles {
        Some(c) => keep_mask(frames, c),
        None => vec![true; frames],
    }
}

/// Agreement over the kept frames only.
pub(crate) fn agreement_kept(model: &[f64], reference: &[f64], keep: &[bool]) -> Agreement {
    let (m, r): (Vec<f64>, Vec<f64>) = model
        .iter()
        .zip(reference)
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|((m, r), _)| (*m, *r))
        .unzip();
    agreement(&m, &r)
}

fn reason(c: &Cycle) -> &'static str {
    match c.flag {
        None => "",
        Some(FlagReason::Outlier) => "outlier",
        Some(FlagReason::Duration) => "duration",
    }
}

/// metrics.json's "cycles" entry of a trial.
pub(crate) fn cycles_json(cycles: &[Cycle], dofs: &[String]) -> serde_json::Value {
    let number = |v: f64| {
        if v.is_finite() {
            serde_json::json!(v)
        } else {
            serde_json::Value::Null
        }
    };
    serde_json::json!({
        "count": cycles.len(),
        "flagged": cycles.iter().filter(|c| c.flag.is_some()).count(),
        "cycles": cycles.iter().map(|c| serde_json::json!({
            "start_s": c.start_s,
            "end_s": c.end_s,
            "flag": reason(c),
            "distance": dofs.iter().zip(&c.distance).map(|(d, v)| (d.clone(), number(*v))).collect::<serde_json::Map<_, _>>(),
            "distance_ratio": dofs.iter().zip(&c.distance_ratio).map(|(d, v)| (d.clone(), number(*v))).collect::<serde_json::Map<_, _>>(),
        })).collect::<Vec<_>>(),
    })
}

/// cycles.csv of a trial: one row per cycle; empty cells where a value is undefined.
pub(crate) fn cycles_csv(cycles: &[Cycle], dofs: &[String]) -> String {
    let mut out = String::from("cycle,start_s,end_s,duration_s,flag");
    for d in dofs {
        out.push_str(&format!(",distance_{d},distance_ratio_{d}"));
    }
    out.push('\n');
    let cell = |v: f64| {
        if v.is_finite() {
            format!("{v}")
        } else {
            String::new()
        }
    };
    for (k, c) in cycles.iter().enumerate() {
        out.push_str(&format!(
            "{},{},{},{},{}",
            k + 1,
            c.start_s,
            c.end_s,
            c.end_s - c.start_s,
            reason(c)
        ));
        for j in 0..dofs.len() {
            out.push_str(&format!(
                ",{},{}",
                cell(c.distance[j]),
                cell(c.distance_ratio[j])
            ));
        }
        out.push('\n');
    }
    out
}
