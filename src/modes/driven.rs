//! The EMG-driven mode: EMG → excitation → activation → muscle forces → joint moments,
//! compared with inverse dynamics, per trial.

use crate::error::{Error, Result};
use crate::output::{cycles_csv, cycles_json, metrics_json, moment_table, quality_json, Outcome};
use crate::plan::Plan;
use crate::trial::excitations;
use myodyn_io::Table;
use myodyn_model::{joint_moments, Subject, SubjectMuscle};
use myodyn_muscle::MuscleState;
use myodyn_report::{agreement, show, Agreement};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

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

fn run_trial(plan: &Plan, k: usize, subject: &Subject) -> Result<TrialOutcome> {
    let trial = &plan.config.trials[k];
    let emg = &plan.emg(k).envelopes;
    let rate = plan.emg(k).sampling_rate;
    let inputs = plan.inputs(k);
    let (excitation, clamped) = excitations(subject, emg)?;
    // Activation at the EMG rate over the whole file, then onto the kinematics clock.
    // The muscles' dynamics side by side (each response the same as alone, several times
    // faster than one after another: docs/PERFORMANCE.md).
    let lanes: Vec<(&myodyn_activation::Activation, &[f64])> = subject
        .muscles
        .iter()
        .zip(&excitation)
        .map(|(m, e)| (&m.activation, e.as_slice()))
        .collect();
    let activation_on_emg_clock: Vec<Vec<f64>> = myodyn_activation::respond_together(&lanes, rate)
        .into_iter()
        .zip(&subject.muscles)
        .map(|(response, m)| {
            response
                .map(|r| m.activation.read(&r))
                .map_err(|source| Error::Activation {
                    muscle: m.name().to_string(),
                    source,
                })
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
            m.unit.evaluate_series(
                &inputs.times,
                &activations[i],
                &inputs.lengths[i],
                &inputs.velocities[i],
            )
        })
        .collect();
    let field = |f: fn(&MuscleState) -> f64| -> Vec<Vec<f64>> {
        states.iter().map(|s| s.iter().map(f).collect()).collect()
    };
    let forces = field(|s| s.tendon_force);
    let moments = joint_moments(&inputs.moment_arms, &forces);
    let stiffness = super::joint_stiffness_of(inputs, subject, &forces, &field(|s| s.stiffness));
    let metrics: Vec<(String, Agreement)> = inputs
        .dofs
        .iter()
        .zip(moments.iter().zip(&inputs.inverse_dynamics))
        .map(|(d, (m, r))| (d.clone(), agreement(m, r)))
        .collect();

    let times = &inputs.times;
    let moment_table = moment_table(
        inputs,
        &moments,
        "joint moments (N·m): model and inverse dynamics",
    )?;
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
        (
            "joint_stiffness",
            crate::output::stiffness_table(inputs, &stiffness)?,
        ),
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
    let cycles = plan.trials[k].cycles.clone();
    let without_flagged = cycles.as_ref().map(|c| {
        let keep = crate::cycles::keep(times.len(), Some(c));
        let kept: Vec<(String, Agreement)> = inputs
            .dofs
            .iter()
            .zip(moments.iter().zip(&inputs.inverse_dynamics))
            .map(|(d, (m, r))| (d.clone(), crate::cycles::agreement_kept(m, r, &keep)))
            .collect();
        let flagged = c.iter().filter(|c| c.flag.is_some()).count();
        (kept, (c.len(), flagged), cycles_csv(c, &inputs.dofs))
    });
    let mut dofs_json: Vec<serde_json::Value> =
        metrics.iter().map(|(d, a)| metrics_json(d, a)).collect();
    for (j, d) in stiffness.iter().enumerate() {
        dofs_json[j]["joint_stiffness"] = crate::output::stiffness_json(d, subject);
    }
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
        "moment_arm_slopes": crate::output::slopes_source(&inputs.moment_arm_slopes, subject, &inputs.dofs),
    });
    if let Some(c) = &cycles {
        summary["cycles"] = cycles_json(c, &inputs.dofs);
    }
    Ok(TrialOutcome {
        name: trial.name.clone(),
        summary,
        tables,
        metrics,
        without_flagged,
    })
}

/// Compute a plan of mode `emg_driven` with its own subject.
pub fn compute(plan: &Plan) -> Result<Outcome> {
    outcome(plan, drive(plan, plan.subject()?)?, None)
}

/// The EMG-driven model run on every trial of a plan: computed, not yet written.
pub struct Driven {
    subject_name: String,
    muscles: usize,
    outcomes: Vec<TrialOutcome>,
}

impl Driven {
    /// Per trial: its name and, per dof, the agreement of the model with inverse dynamics.
    pub fn agreement(&self) -> Vec<(&str, &[(String, Agreement)])> {
        self.outcomes
            .iter()
            .map(|o| (o.name.as_str(), o.metrics.as_slice()))
            .collect()
    }
}

/// Run every trial of `plan` with `subject`, writing nothing.
pub fn drive(plan: &Plan, subject: &Subject) -> Result<Driven> {
    // The trials are independent: run in parallel, the first error in order raised.
    use rayon::prelude::*;
    let outcomes: Vec<Result<TrialOutcome>> = (0..plan.trials.len())
        .into_par_iter()
        .map(|k| run_trial(plan, k, subject))
        .collect();
    let outcomes = outcomes.into_iter().collect::<Result<Vec<_>>>()?;
    Ok(Driven {
        subject_name: subject.name.clone(),
        muscles: subject.muscles.len(),
        outcomes,
    })
}

/// What [`drive`] computed, as the run folder's contents (tables, cycles.csv, metrics.json,
/// the report); `roles` marks trials (e.g. calibration / validation) in the summary and
/// metrics.
pub fn outcome(
    plan: &Plan,
    mut driven: Driven,
    roles: Option<&std::collections::BTreeMap<String, String>>,
) -> Result<Outcome> {
    let config = &plan.config;
    // The tables move into the outcome: they are the largest part of a run, not to be copied.
    let tables = driven
        .outcomes
        .iter_mut()
        .flat_map(|o| {
            let folder = PathBuf::from(&o.name);
            std::mem::take(&mut o.tables)
                .into_iter()
                .map(move |(stem, table)| (folder.clone(), stem, table))
        })
        .collect();
    let outcomes = &driven.outcomes;
    let session: Vec<_> = (0..plan.trials.len()).map(|k| plan.emg(k)).collect();
    let dir = &config.output.dir;
    let files = outcomes
        .iter()
        .filter_map(|o| {
            o.without_flagged
                .as_ref()
                .map(|(_, _, csv)| (Path::new(&o.name).join("cycles.csv"), csv.clone()))
        })
        .collect();
    let mut trials_json: Vec<serde_json::Value> =
        outcomes.iter().map(|o| o.summary.clone()).collect();
    for (t, emg) in trials_json.iter_mut().zip(&session) {
        // What the user should see on the terminal, in metrics.json and in the report.
        t["warnings"] = serde_json::json!(emg.warnings());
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
                    let mut v = quality_json(q);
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
        "subject": driven.subject_name,
        "trials": trials_json,
    });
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
        driven.subject_name,
        driven.muscles,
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
    for o in outcomes {
        for (dof, a) in &o.metrics {
            summary.push_str(&row(&o.name, dof, a));
            summary.push('\n');
        }
    }
    if outcomes.iter().any(|o| o.without_flagged.is_some()) {
        summary.push_str("\nwithout flagged cycles ([cycles]):\n");
        for o in outcomes {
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
    for w in trials_json
        .iter()
        .flat_map(|t| t["warnings"].as_array().cloned().unwrap_or_default())
    {
        summary.push_str(&format!("\nwarning: {}", w.as_str().unwrap_or_default()));
    }
    summary.push_str(&format!(
        "\nwrote {} (per-trial tables and metrics.json)\n",
        dir.display()
    ));
    Ok(Outcome {
        summary,
        tables,
        documents: vec![(PathBuf::from("metrics.json"), json)],
        files,
        reports: vec![PathBuf::new()],
    })
}
