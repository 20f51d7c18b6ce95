//! The EMG-driven mode: EMG → excitation → activation → muscle forces → joint moments,
//! compared with inverse dynamics, per trial.

use crate::emg_stage::RATE_TOLERANCE;
use crate::pipeline::{condition_session, write_output};
use myodyn_io::config::{Config, TendonChoice, TrialSection};
use myodyn_io::{read_table, write_atomic, Error, ReadOptions, Result, Table};
use myodyn_model::{gradient, joint_moments, Subject, SubjectMuscle};
use myodyn_muscle::{MuscleState, MuscleTendonUnit, Tendon};
use myodyn_report::{agreement, show, Agreement};
use rayon::prelude::*;
use std::path::Path;

pub fn load_subject(config: &Config) -> Result<Subject> {
    let section = config.subject.as_ref().ok_or_else(|| {
        Error::in_file(
            &config.source,
            "mode 'emg_driven' needs a [subject] table with file = \"subject.toml\"",
        )
    })?;
    let text = std::fs::read_to_string(&section.file).map_err(|e| Error::io(&section.file, &e))?;
    let mut subject = Subject::parse(&text, &section.file.display().to_string())
        .map_err(|e| Error::new(e.to_string()))?;
    if let Some(choice) = section.tendon {
        let tendon = match choice {
            TendonChoice::Rigid => Tendon::Rigid,
            TendonChoice::Elastic => Tendon::Elastic,
        };
        for m in subject.muscles.iter_mut() {
            let mut p = m.unit.parameters.clone();
            p.tendon = tendon;
            m.unit = MuscleTendonUnit::new(p).map_err(|e| {
                Error::in_file(
                    &config.source,
                    format!("[subject] tendon = {choice:?}: {e}"),
                )
                .with_location("key subject.tendon")
            })?;
        }
    }
    Ok(subject)
}

fn read(path: &Path) -> Result<Table> {
    read_table(path, &ReadOptions::default())
}

/// The trial's window: the configured start and stop, or the overlap of every file, checked to
/// lie inside every file.
fn effective_window(trial: &TrialSection, tables: &[(&str, &Table)]) -> Result<(f64, f64)> {
    let first = |t: &Table| t.time()[0];
    let last = |t: &Table| t.time()[t.n_rows() - 1];
    let start = trial.start_s.unwrap_or_else(|| {
        tables
            .iter()
            .map(|(_, t)| first(t))
            .fold(f64::NEG_INFINITY, f64::max)
    });
    let stop = trial.stop_s.unwrap_or_else(|| {
        tables
            .iter()
            .map(|(_, t)| last(t))
            .fold(f64::INFINITY, f64::min)
    });
    if start >= stop {
        let ranges: Vec<String> = tables
            .iter()
            .map(|(what, t)| {
                format!(
                    "{what} {} covers [{}, {}] s",
                    t.source.as_deref().unwrap_or(Path::new("?")).display(),
                    first(t),
                    last(t)
                )
            })
            .collect();
        return Err(Error::new(format!(
            "trial '{}': the files' time ranges do not overlap: {}",
            trial.name,
            ranges.join("; ")
        )));
    }
    for (what, table) in tables {
        let step = (last(table) - first(table)) / (table.n_rows().max(2) - 1) as f64;
        let slack = 1e-6 * step;
        if start < first(table) - slack || stop > last(table) + slack {
            return Err(Error::in_file(
                table.source.as_deref().unwrap_or(Path::new("?")),
                format!(
                    "trial '{}': the {what} covers [{}, {}] s, shorter than the trial window [{start}, {stop}] s",
                    trial.name,
                    first(table),
                    last(table)
                ),
            ));
        }
    }
    Ok((start, stop))
}

/// `labels` of `table` low-passed zero-phase (butter(2) at `cutoff_hz`), the other columns as
/// they are.
fn lowpass_columns(table: &Table, labels: &[String], cutoff_hz: f64) -> Result<Table> {
    let rate = table.uniform_rate(RATE_TOLERANCE)?;
    let source = table.source.as_deref();
    let sections = myodyn_emg::butter(2, myodyn_emg::FilterKind::Lowpass(cutoff_hz), rate)
        .map_err(|e| crate::emg_stage::emg_error(source, e))?;
    let mut out = table.clone();
    for label in labels {
        let smooth = myodyn_emg::sosfiltfilt(&sections, table.column(label)?)
            .map_err(|e| crate::emg_stage::emg_error(source, e))?;
        *out.column_mut(label)? = smooth;
    }
    Ok(out)
}

/// Lengthening speeds from lengths low-passed zero-phase (butter(2) at `cutoff_hz`, as OpenSim's
/// tools filter coordinates at 6 Hz) and differentiated, on the lengths' clock.
fn smoothed_speeds(lengths: &Table, subject: &Subject, cutoff_hz: f64) -> Result<Table> {
    let names = subject.muscle_names();
    let selected = lengths.select(&names)?;
    let rate = selected.uniform_rate(RATE_TOLERANCE)?;
    let source = lengths.source.as_deref();
    let sections = myodyn_emg::butter(2, myodyn_emg::FilterKind::Lowpass(cutoff_hz), rate)
        .map_err(|e| crate::emg_stage::emg_error(source, e))?;
    let speeds = selected
        .columns()
        .iter()
        .map(|c| {
            let smooth = myodyn_emg::sosfiltfilt(&sections, c)
                .map_err(|e| crate::emg_stage::emg_error(source, e))?;
            Ok(gradient(selected.time(), &smooth))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut table = Table::new(selected.time().to_vec(), names, speeds)?;
    table.source = lengths.source.clone();
    Ok(table)
}

/// Per-muscle columns of a geometry table in subject order, interpolated onto `times`.
fn muscle_columns(table: &Table, subject: &Subject, times: &[f64]) -> Result<Vec<Vec<f64>>> {
    let names = subject.muscle_names();
    let selected = table.select(&names)?;
    Ok(selected.interpolate_onto(times)?.columns().to_vec())
}

pub(crate) struct Inputs {
    pub times: Vec<f64>,
    pub lengths: Vec<Vec<f64>>,
    pub velocities: Vec<Vec<f64>>,
    /// [dof][muscle][frame]
    pub moment_arms: Vec<Vec<Vec<f64>>>,
    /// Inverse-dynamics moment per dof on `times`.
    pub inverse_dynamics: Vec<Vec<f64>>,
    pub dofs: Vec<String>,
}

pub(crate) fn trial_inputs(
    trial: &TrialSection,
    subject: &Subject,
    emg: &Table,
    config: &Config,
) -> Result<Inputs> {
    let id_path = trial.inverse_dynamics.as_ref().ok_or_else(|| {
        Error::in_file(
            &config.source,
            format!(
                "trial '{}': mode 'emg_driven' needs inverse_dynamics and dofs",
                trial.name
            ),
        )
    })?;
    if trial.dofs.is_empty() {
        return Err(Error::in_file(
            &config.source,
            format!(
                "trial '{}': no dofs = {{ dof = \"column\" }} to compare",
                trial.name
            ),
        ));
    }
    let dofs: Vec<String> = trial.dofs.keys().cloned().collect();
    for dof in &dofs {
        if !subject.dofs.contains(dof) {
            return Err(Error::in_file(
                &config.source,
                format!(
                    "trial '{}': dof '{dof}' is not a degree of freedom of the subject ({})",
                    trial.name,
                    subject.dofs.join(", ")
                ),
            ));
        }
    }
    let id = read(id_path)?;
    for column in trial.dofs.values() {
        id.index_of(column)?;
    }
    if trial.muscle_tendon_lengths.is_none() {
        return polynomial_inputs(trial, subject, emg, &id, dofs, config);
    }
    let lengths_path = trial.muscle_tendon_lengths.as_ref().expect("checked above");
    let mut lengths = read(lengths_path)?;
    let raw_lengths = lengths.clone();
    if let Some(cutoff) = config.geometry.length_lowpass_hz {
        lengths = lowpass_columns(&lengths, &subject.muscle_names(), cutoff)?;
    }
    let velocities = trial
        .muscle_tendon_velocities
        .as_ref()
        .map(|p| read(p))
        .transpose()?;
    let mut arms = Vec::with_capacity(dofs.len());
    for dof in &dofs {
        let path = trial.moment_arms.get(dof).ok_or_else(|| {
            Error::in_file(
                &config.source,
                format!(
                    "trial '{}': no moment_arms file for dof '{dof}'",
                    trial.name
                ),
            )
        })?;
        arms.push(read(path)?);
    }
    let mut ranges: Vec<(&str, &Table)> = vec![
        ("EMG", emg),
        ("inverse dynamics", &id),
        ("muscle-tendon lengths", &lengths),
    ];
    if let Some(v) = &velocities {
        ranges.push(("muscle-tendon velocities", v));
    }
    for a in &arms {
        ranges.push(("moment arms", a));
    }
    let (start, stop) = effective_window(trial, &ranges)?;
    let window = id.slice_time(start, stop)?;
    let times = window.time().to_vec();
    let inverse_dynamics = trial
        .dofs
        .values()
        .map(|c| window.column(c).map(<[f64]>::to_vec))
        .collect::<Result<Vec<_>>>()?;
    let length_columns = muscle_columns(&lengths, subject, &times)?;
    let velocity_columns = match (&velocities, config.geometry.velocity_lowpass_hz) {
        (_, Some(cutoff)) => smoothed_speeds(&raw_lengths, subject, cutoff)?
            .interpolate_onto(&times)?
            .columns()
            .to_vec(),
        (Some(v), None) => muscle_columns(v, subject, &times)?,
        (None, None) => {
            // Lengthening speed as the derivative of the lengths on their own clock.
            let names = subject.muscle_names();
            let selected = lengths.select(&names)?;
            let derivatives: Vec<Vec<f64>> = selected
                .columns()
                .iter()
                .map(|c| gradient(selected.time(), c))
                .collect();
            let mut speed = Table::new(selected.time().to_vec(), names, derivatives)?;
            speed.source = lengths.source.clone();
            speed.interpolate_onto(&times)?.columns().to_vec()
        }
    };
    let moment_arms = arms
        .iter()
        .map(|a| muscle_columns(a, subject, &times))
        .collect::<Result<Vec<_>>>()?;
    Ok(Inputs {
        times,
        lengths: length_columns,
        velocities: velocity_columns,
        moment_arms,
        inverse_dynamics,
        dofs,
    })
}

/// Geometry from the subject's polynomial paths, evaluated on the trial's kinematics (joint
/// angles in rad; an OpenSim `.mot` with inDegrees=yes is converted). Moment arms are
/// r_j = −∂l_MT/∂q_j, speeds the derivative of the lengths on the kinematics clock.
fn polynomial_inputs(
    trial: &TrialSection,
    subject: &Subject,
    emg: &Table,
    id: &Table,
    dofs: Vec<String>,
    config: &Config,
) -> Result<Inputs> {
    let kinematics_path = trial.kinematics.as_ref().ok_or_else(|| {
        Error::in_file(
            &config.source,
            format!("trial '{}': no muscle_tendon_lengths file, and no kinematics file for polynomial paths", trial.name),
        )
    })?;
    let mut kinematics = read(kinematics_path)?;
    kinematics.degrees_to_radians(|label| {
        !label.ends_with("_tx") && !label.ends_with("_ty") && !label.ends_with("_tz")
    });
    for m in &subject.muscles {
        let path = m.path.as_ref().ok_or_else(|| {
            Error::new(format!(
                "muscle '{}' has no path in the subject file, and trial '{}' has no muscle_tendon_lengths file",
                m.name(),
                trial.name
            ))
        })?;
        for c in &path.coordinates {
            kinematics.index_of(c)?;
        }
    }
    if let Some(cutoff) = config.geometry.coordinate_lowpass_hz {
        let mut used: Vec<String> = Vec::new();
        for m in &subject.muscles {
            for c in &m.path.as_ref().expect("checked above").coordinates {
                if !used.contains(c) {
                    used.push(c.clone());
                }
            }
        }
        kinematics = lowpass_columns(&kinematics, &used, cutoff)?;
    }
    let (start, stop) = effective_window(
        trial,
        &[
            ("EMG", emg),
            ("inverse dynamics", id),
            ("kinematics", &kinematics),
        ],
    )?;
    let window = id.slice_time(start, stop)?;
    let times = window.time().to_vec();
    let inverse_dynamics = trial
        .dofs
        .values()
        .map(|c| window.column(c).map(<[f64]>::to_vec))
        .collect::<Result<Vec<_>>>()?;
    let clock = kinematics.time().to_vec();
    let mut lengths = Vec::new();
    let mut velocities = Vec::new();
    let mut moment_arms = vec![Vec::new(); dofs.len()];
    for m in &subject.muscles {
        let path = m.path.as_ref().expect("checked above");
        let columns: Vec<&[f64]> = path
            .coordinates
            .iter()
            .map(|c| kinematics.column(c))
            .collect::<Result<_>>()?;
        let q_at = |frame: usize| -> Vec<f64> { columns.iter().map(|c| c[frame]).collect() };
        let length: Vec<f64> = (0..clock.len()).map(|f| path.length(&q_at(f))).collect();
        let speed = gradient(&clock, &length);
        let mut per_muscle = Table::new(
            clock.clone(),
            vec!["length".into(), "speed".into()],
            vec![length, speed],
        )?;
        for (j, dof) in dofs.iter().enumerate() {
            let arm: Vec<f64> = match path.coordinates.iter().position(|c| c == dof) {
                Some(k) => (0..clock.len())
                    .map(|f| path.moment_arm(&q_at(f), k))
                    .collect(),
                None => vec![0.0; clock.len()],
            };
            per_muscle.push_column(format!("arm{j}"), arm)?;
        }
        per_muscle.source = kinematics.source.clone();
        let on_times = per_muscle.interpolate_onto(&times)?;
        lengths.push(on_times.columns()[0].clone());
        velocities.push(on_times.columns()[1].clone());
        for (j, arms) in moment_arms.iter_mut().enumerate() {
            arms.push(on_times.columns()[2 + j].clone());
        }
    }
    Ok(Inputs {
        times,
        lengths,
        velocities,
        moment_arms,
        inverse_dynamics,
        dofs,
    })
}

/// Excitation of each muscle: the weighted mean of its channels, clamped to [0, 1] (the number
/// of clamped samples is reported).
pub(crate) fn excitations(subject: &Subject, emg: &Table) -> Result<(Vec<Vec<f64>>, Vec<usize>)> {
    let mut out = Vec::with_capacity(subject.muscles.len());
    let mut clamped = Vec::with_capacity(subject.muscles.len());
    for m in &subject.muscles {
        if m.channels.is_empty() {
            return Err(Error::new(format!(
                "muscle '{}' is declared without EMG (channels = []), but mode 'emg_driven' needs every muscle driven by EMG",
                m.name()
            )));
        }
        let mut e = vec![0.0; emg.n_rows()];
        for (c, w) in m.channels.iter().zip(&m.weights) {
            let column = emg.column(c).map_err(|err| Error {
                message: format!("muscle '{}': {}", m.name(), err.message),
                ..err
            })?;
            e.iter_mut().zip(column).for_each(|(x, v)| *x += w * v);
        }
        let mut count = 0;
        for x in e.iter_mut() {
            if *x < 0.0 || *x > 1.0 {
                count += 1;
                *x = x.clamp(0.0, 1.0);
            }
        }
        out.push(e);
        clamped.push(count);
    }
    Ok((out, clamped))
}

struct TrialOutcome {
    name: String,
    summary: serde_json::Value,
    tables: Vec<(&'static str, Table)>,
    metrics: Vec<(String, Agreement)>,
    without_flagged: Option<WithoutFlagged>,
}

/// With `[cycles]`: the agreement without the flagged cycles, (count, flagged) and the text of
/// cycles.csv.
type WithoutFlagged = (Vec<(String, Agreement)>, (usize, usize), String);

fn muscle_table(
    times: &[f64],
    subject: &Subject,
    columns: Vec<Vec<f64>>,
    name: &str,
) -> Result<Table> {
    let mut t = Table::new(times.to_vec(), subject.muscle_names(), columns)?;
    t.name = name.to_string();
    Ok(t)
}

fn run_trial(
    config: &Config,
    subject: &Subject,
    trial: &TrialSection,
    emg: &Table,
    rate: f64,
) -> Result<TrialOutcome> {
    let inputs = trial_inputs(trial, subject, emg, config)?;
    let (excitation, clamped) = excitations(subject, emg)?;
    // Activation at the EMG rate over the whole file, then onto the kinematics clock.
    let activation_on_emg_clock: Vec<Vec<f64>> = subject
        .muscles
        .par_iter()
        .zip(&excitation)
        .map(|(m, e)| {
            m.activation
                .simulate(e, rate)
                .map_err(|err| Error::new(format!("muscle '{}': {err}", m.name())))
        })
        .collect::<Result<_>>()?;
    let activation_table =
        muscle_table(emg.time(), subject, activation_on_emg_clock, "activations")?;
    let activations = activation_table
        .interpolate_onto(&inputs.times)?
        .columns()
        .to_vec();
    let states: Vec<Vec<MuscleState>> = subject
        .muscles
        .par_iter()
        .enumerate()
        .map(|(i, m): (usize, &SubjectMuscle)| {
            m.unit
                .evaluate_series(&activations[i], &inputs.lengths[i], &inputs.velocities[i])
        })
        .collect();
    let field = |f: fn(&MuscleState) -> f64| -> Vec<Vec<f64>> {
        states.iter().map(|s| s.iter().map(f).collect()).collect()
    };
    let forces = field(|s| s.tendon_force);
    let moments = joint_moments(&inputs.moment_arms, &forces);
    let metrics: Vec<(String, Agreement)> = inputs
        .dofs
        .iter()
        .zip(moments.iter().zip(&inputs.inverse_dynamics))
        .map(|(d, (m, r))| (d.clone(), agreement(m, r)))
        .collect();

    let times = &inputs.times;
    let mut moment_table = Table::new(times.clone(), Vec::new(), Vec::new())?;
    moment_table.name = "joint moments (N·m): model and inverse dynamics".into();
    for ((dof, m), r) in inputs
        .dofs
        .iter()
        .zip(&moments)
        .zip(&inputs.inverse_dynamics)
    {
        moment_table.push_column(format!("{dof}_model"), m.clone())?;
        moment_table.push_column(format!("{dof}_inverse_dynamics"), r.clone())?;
    }
    let (start, stop) = (times[0], times[times.len() - 1]);
    let mut excitation_table =
        muscle_table(emg.time(), subject, excitation, "excitations")?.slice_time(start, stop)?;
    excitation_table.name = "excitations".into();
    let tables = vec![
        ("excitations", excitation_table),
        (
            "activations",
            muscle_table(times, subject, activations, "activations")?,
        ),
        (
            "fiber_lengths",
            muscle_table(
                times,
                subject,
                field(|s| s.fiber_length),
                "fiber lengths (m)",
            )?,
        ),
        (
            "normalized_fiber_lengths",
            muscle_table(
                times,
                subject,
                field(|s| s.normalized_fiber_length),
                "normalised fibre lengths",
            )?,
        ),
        (
            "fiber_velocities",
            muscle_table(
                times,
                subject,
                field(|s| s.fiber_velocity),
                "fibre velocities (m/s)",
            )?,
        ),
        (
            "pennation_angles",
            muscle_table(
                times,
                subject,
                field(|s| s.pennation_angle),
                "pennation angles (rad)",
            )?,
        ),
        (
            "muscle_forces",
            muscle_table(times, subject, forces, "muscle forces (N)")?,
        ),
        (
            "fiber_velocity_beyond_max",
            muscle_table(
                times,
                subject,
                field(|s| f64::from(u8::from(s.flags.fiber_velocity_beyond_max))),
                "1 where the fibre velocity is beyond ±v_max (or too fast for the curve to give force)",
            )?,
        ),
        ("moments", moment_table),
    ];
    let count = |i: usize, f: fn(&MuscleState) -> bool| states[i].iter().filter(|s| f(s)).count();
    let muscles_json: Vec<serde_json::Value> = subject
        .muscles
        .iter()
        .enumerate()
        .map(|(i, m)| {
            serde_json::json!({
                "muscle": m.name(),
                "excitation_samples_clamped": clamped[i],
                "frames_not_converged": count(i, |s| s.flags.not_converged),
                "frames_fiber_length_out_of_range": count(i, |s| s.flags.fiber_length_out_of_range),
                "frames_slack": count(i, |s| s.flags.slack),
                "frames_negative_stiffness": count(i, |s| s.flags.negative_stiffness),
                "frames_fiber_velocity_beyond_max": count(i, |s| s.flags.fiber_velocity_beyond_max),
            })
        })
        .collect();
    let cycles = crate::cycles::trial_cycles(config, trial, &inputs)?;
    let without_flagged = cycles.as_ref().map(|c| {
        let keep = crate::cycles::keep(times.len(), Some(c));
        let kept: Vec<(String, Agreement)> = inputs
            .dofs
            .iter()
            .zip(moments.iter().zip(&inputs.inverse_dynamics))
            .map(|(d, (m, r))| (d.clone(), crate::cycles::agreement_kept(m, r, &keep)))
            .collect();
        let flagged = c.iter().filter(|c| c.flag.is_some()).count();
        (
            kept,
            (c.len(), flagged),
            crate::cycles::cycles_csv(c, &inputs.dofs),
        )
    });
    let mut dofs_json: Vec<serde_json::Value> =
        metrics.iter().map(|(d, a)| metrics_json(d, a)).collect();
    if let Some((kept, _, _)) = &without_flagged {
        for (j, (d, a)) in kept.iter().enumerate() {
            dofs_json[j]["without_flagged_cycles"] = metrics_json(d, a);
        }
    }
    let mut summary = serde_json::json!({
        "trial": trial.name,
        "start_s": start,
        "stop_s": stop,
        "frames": times.len(),
        "emg_rate_hz": rate,
        "dofs": dofs_json,
        "muscles": muscles_json,
    });
    if let Some(c) = &cycles {
        summary["cycles"] = crate::cycles::cycles_json(c, &inputs.dofs);
    }
    Ok(TrialOutcome {
        name: trial.name.clone(),
        summary,
        tables,
        metrics,
        without_flagged,
    })
}

pub fn metrics_json(dof: &str, a: &Agreement) -> serde_json::Value {
    serde_json::json!({
        "dof": dof,
        "samples": a.samples,
        "rmse_nm": a.rmse,
        "nrmse": a.nrmse,
        "r_squared": a.r_squared,
        "pearson_r": a.pearson_r,
        "peak_model_nm": a.peak_model,
        "peak_inverse_dynamics_nm": a.peak_reference,
    })
}

pub fn run(config: &Config) -> Result<String> {
    let subject = load_subject(config)?;
    run_with_subject(config, &subject, None)
}

/// The EMG channels a run processes: `[emg] channels`, or those the subject uses.
pub(crate) fn channels_for(config: &Config, subject: &Subject) -> Vec<String> {
    if config.emg.channels.is_empty() {
        subject.channels()
    } else {
        config.emg.channels.clone()
    }
}

/// Run every trial with `subject`; `roles` marks trials (e.g. calibration / validation) in the
/// summary and metrics.
pub fn run_with_subject(
    config: &Config,
    subject: &Subject,
    roles: Option<&std::collections::BTreeMap<String, String>>,
) -> Result<String> {
    let channels = channels_for(config, subject);
    let session = condition_session(config, Some(&channels))?;
    let outcomes: Vec<TrialOutcome> = config
        .trials
        .iter()
        .zip(&session)
        .map(|(trial, emg)| {
            emg.envelopes.uniform_rate(RATE_TOLERANCE)?;
            run_trial(config, subject, trial, &emg.envelopes, emg.sampling_rate)
        })
        .collect::<Result<_>>()?;
    // Everything is computed before anything is written.
    let dir = &config.output.dir;
    // Formatting the tables dominates a short run's time: one table per thread.
    outcomes
        .iter()
        .flat_map(|o| o.tables.iter().map(move |(stem, table)| (o, stem, table)))
        .collect::<Vec<_>>()
        .par_iter()
        .map(|(o, stem, table)| write_output(&dir.join(&o.name), stem, table, config.output.format))
        .collect::<Result<Vec<()>>>()?;
    for o in &outcomes {
        if let Some((_, _, csv)) = &o.without_flagged {
            write_atomic(&dir.join(&o.name).join("cycles.csv"), csv.as_bytes())?;
        }
    }
    let mut trials_json: Vec<serde_json::Value> =
        outcomes.iter().map(|o| o.summary.clone()).collect();
    for (t, emg) in trials_json.iter_mut().zip(&session) {
        if let Some(b) = &emg.baselines {
            t["emg_baselines"] = emg
                .envelopes
                .labels()
                .iter()
                .zip(b)
                .map(|(c, b)| serde_json::json!({"channel": c, "baseline": b}))
                .collect();
        }
        if let Some(q) = &emg.quality {
            t["emg_quality"] = q
                .iter()
                .map(|(channel, q)| {
                    let mut v = crate::pipeline::quality_json(q);
                    v["channel"] = serde_json::json!(channel);
                    v
                })
                .collect();
        }
    }
    if let Some(roles) = roles {
        for t in &mut trials_json {
            let name = t["trial"].as_str().unwrap_or_default().to_string();
            t["role"] = serde_json::json!(roles.get(&name));
        }
    }
    let json = serde_json::json!({
        "run": config.run_name(),
        "mode": "emg_driven",
        "config": config.source,
        "subject": subject.name,
        "trials": trials_json,
    });
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::new(e.to_string()))?;
    write_atomic(&dir.join("metrics.json"), text.as_bytes())?;
    let label = |name: &str| match roles.and_then(|r| r.get(name)) {
        Some(role) => format!("{name} ({role})"),
        None => name.to_string(),
    };
    let trial_width = outcomes
        .iter()
        .map(|o| label(&o.name).chars().count())
        .max()
        .unwrap_or(5)
        .max(5);
    let dof_width = outcomes
        .iter()
        .flat_map(|o| o.metrics.iter().map(|(d, _)| d.len()))
        .max()
        .unwrap_or(3)
        .max(3);
    let mut summary = format!(
        "myodyn run '{}' (mode emg_driven, subject '{}', {} muscles)\n\n{:<trial_width$}  {:<dof_width$} {:>10} {:>8} {:>9} {:>9}\n",
        config.run_name(),
        subject.name,
        subject.muscles.len(),
        "trial",
        "dof",
        "RMSE N·m",
        "nRMSE",
        "R²",
        "Pearson r"
    );
    let row = |trial: &str, dof: &str, a: &Agreement| {
        format!(
            "{:<trial_width$}  {:<dof_width$} {:>10.3} {:>8} {:>9} {:>9}",
            label(trial),
            dof,
            a.rmse,
            show(a.nrmse, 3),
            show(a.r_squared, 3),
            show(a.pearson_r, 3)
        )
    };
    for o in &outcomes {
        for (dof, a) in &o.metrics {
            summary.push_str(&row(&o.name, dof, a));
            summary.push('\n');
        }
    }
    if outcomes.iter().any(|o| o.without_flagged.is_some()) {
        summary.push_str("\nwithout flagged cycles ([cycles]):\n");
        for o in &outcomes {
            let Some((kept, (count, flagged), _)) = &o.without_flagged else {
                continue;
            };
            for (dof, a) in kept {
                summary.push_str(&format!(
                    "{}   {flagged} of {count} cycles flagged\n",
                    row(&o.name, dof, a)
                ));
            }
        }
    }
    summary.push_str(&format!(
        "\nwrote {} (per-trial tables and metrics.json)\n",
        dir.display()
    ));
    summary.push_str(&crate::report::write_report(dir)?);
    Ok(summary)
}

/// `myodyn check` for the EMG-driven mode: the subject parses, the trials' dofs, geometry and
/// EMG channels exist.
pub fn check_subject(config: &Config) -> Result<String> {
    let subject = load_subject(config)?;
    let mut out = format!(
        "  subject '{}': {} muscles, dofs {}\n",
        subject.name,
        subject.muscles.len(),
        subject.dofs.join(", ")
    );
    for trial in &config.trials {
        let emg = read_table(
            trial.emg()?,
            &ReadOptions {
                time_column: trial.time_column.clone(),
                allow_gaps: config.emg.allow_gaps,
            },
        )?;
        for c in subject.channels() {
            emg.index_of(&c)?;
        }
        let emg_for_window = match config.emg.resample_hz {
            Some(rate) => crate::pipeline::resample_uniform(&emg, rate)?,
            None => emg,
        };
        let inputs = trial_inputs(trial, &subject, &emg_for_window, config)?;
        out.push_str(&format!(
            "  trial {}: {} frames in [{:.4}, {:.4}] s compared on {}\n",
            trial.name,
            inputs.times.len(),
            inputs.times[0],
            inputs.times[inputs.times.len() - 1],
            inputs.dofs.join(", ")
        ));
        if let Some(cycles) = crate::cycles::trial_cycles(config, trial, &inputs)? {
            out.push_str(&format!(
                "    {} cycles, {} flagged by [cycles]\n",
                cycles.len(),
                cycles.iter().filter(|c| c.flag.is_some()).count()
            ));
        }
    }
    Ok(out)
}
