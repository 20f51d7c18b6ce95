//! `[cycles]`: each trial's cycles (segmented on one signal of its kinematics or inverse
//! dynamics), their plausibility against the trial's median cycle, and agreement figures with
//! the flagged cycles left out. The algorithm is `myodyn_report::cycles`.

use crate::error::{Error, Result};
use myodyn_io::config::{Config, CrossingChoice, CyclesSection, TrialSection};
use myodyn_io::{read_table, ReadOptions};
use myodyn_model::TrialData;
use myodyn_report::cycles::{assess_cycles, keep_mask, Crossing, Cycle, CycleSettings, SwingRule};
use myodyn_report::{agreement, Agreement};

fn settings(section: &CyclesSection, swing: Option<SwingRule>) -> CycleSettings {
    CycleSettings {
        crossing: match section.crossing {
            CrossingChoice::Rising => Crossing::Rising,
            CrossingChoice::Falling => Crossing::Falling,
        },
        threshold: section.threshold,
        hysteresis: section.hysteresis,
        min_cycle_s: section.min_cycle_s,
        max_cycle_s: section.max_cycle_s,
        outlier_ratio: section.outlier_ratio,
        swing,
    }
}

/// The trial's cycles on its frame clock, or None without a `[cycles]` section.
pub fn trial_cycles(
    config: &Config,
    trial: &TrialSection,
    inputs: &TrialData,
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
    let swing = match (&section.swing_moment_dof, section.swing_moment_limit_nm) {
        (Some(dof), Some(limit)) => {
            let index = inputs.dofs.iter().position(|d| d == dof).ok_or_else(|| {
                Error::in_file(
                    &config.source,
                    format!(
                        "trial '{}': swing_moment_dof '{dof}' is not one of its dofs ({})",
                        trial.name,
                        inputs.dofs.join(", ")
                    ),
                )
                .with_location("key cycles.swing_moment_dof")
            })?;
            Some(SwingRule {
                dof: index,
                limit,
                off_ground: off_ground(config, section, trial, inputs)?,
                swing_only: section.swing_moment_leaves_out
                    == myodyn_io::config::SwingLeavesOut::Swing,
            })
        }
        _ => None,
    };
    Ok(Some(assess_cycles(
        &inputs.times,
        &signal,
        &inputs.inverse_dynamics,
        &settings(section, swing),
    )))
}

/// What a user should know when `[cycles]` found no whole cycle in a trial (it is then judged
/// whole: nothing is flagged): one sentence naming the signal and the crossings found.
pub fn no_cycle_warning(
    config: &Config,
    trial: &TrialSection,
    cycles: Option<&[Cycle]>,
) -> Option<String> {
    let section = config.cycles.as_ref()?;
    if !cycles?.is_empty() {
        return None;
    }
    Some(format!(
        "trial {}: [cycles] found no whole cycle (from one {} crossing of {} to the next), so none of it is flagged: the trial is shorter than one cycle, or the signal's threshold or crossing does not fit it",
        trial.name,
        match section.crossing {
            CrossingChoice::Rising => "rising",
            CrossingChoice::Falling => "falling",
        },
        section.signal
    ))
}

/// Per frame, whether the segmenting leg's foot is off the ground by the trial's
/// `ground_reactions` file (`[cycles] swing_force_column` below `swing_force_threshold_n`), or
/// None when the section or the trial gives no such file (swing then comes from the segmenting
/// signal). Frames the file does not cover are an error: a foot's state cannot be guessed.
fn off_ground(
    config: &Config,
    section: &CyclesSection,
    trial: &TrialSection,
    inputs: &TrialData,
) -> Result<Option<Vec<bool>>> {
    let (Some(column), Some(path)) = (&section.swing_force_column, &trial.ground_reactions) else {
        return Ok(None);
    };
    let table = read_table(path, &ReadOptions::default())?;
    if table.index_of(column).is_err() {
        return Err(Error::in_file(
            path,
            format!(
                "trial '{}': no column '{column}' (the [cycles] swing_force_column of {}); its columns are: {}",
                trial.name,
                config.source.display(),
                table.labels().join(", ")
            ),
        ));
    }
    let time = table.time();
    let (first, last) = (time[0], time[time.len() - 1]);
    let tolerance = 1e-6 * (last - first).abs().max(1e-3);
    if let Some(t) = inputs
        .times
        .iter()
        .find(|&&t| t < first - tolerance || t > last + tolerance)
    {
        return Err(Error::in_file(
            path,
            format!(
                "trial '{}': the ground reaction forces cover {first} to {last} s, but the trial has a frame at {t} s",
                trial.name
            ),
        ));
    }
    let force = table
        .select(std::slice::from_ref(column))?
        .interpolate_onto(&inputs.times)?
        .columns()[0]
        .clone();
    Ok(Some(
        force
            .iter()
            .map(|f| f.abs() < section.swing_force_threshold_n)
            .collect(),
    ))
}

/// Frames to keep: all, or those outside flagged cycles.
pub fn keep(frames: usize, cycles: Option<&[Cycle]>) -> Vec<bool> {
    match cycles {
        Some(c) => keep_mask(frames, c),
        None => vec![true; frames],
    }
}

/// Agreement over the kept frames only.
pub fn agreement_kept(model: &[f64], reference: &[f64], keep: &[bool]) -> Agreement {
    let (m, r): (Vec<f64>, Vec<f64>) = model
        .iter()
        .zip(reference)
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|((m, r), _)| (*m, *r))
        .unzip();
    agreement(&m, &r)
}
