//! Mode `static_optimization`: per frame, activations chosen by a criterion under the
//! inverse-dynamics moment constraint (no EMG), with penalised reserve moments. Frames are
//! independent and solved in parallel.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::output::{metrics_json, moment_table, DofMetrics, Outcome};
use crate::plan::{CriterionChoice, ForceModel, Plan, StaticOptimizationPlan};
use myodyn_io::Table;
use myodyn_muscle::{MuscleTendonUnit, Tendon};
use myodyn_optim::static_opt::{solve_emg_assisted, Criterion, FrameSolution, FrameSolver};
use myodyn_report::{agreement, show};
use rayon::prelude::*;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// (force per unit activation, passive force, normalised fibre length) of a muscle at a frame,
/// rigid tendon.
fn force_terms(
    unit: &MuscleTendonUnit,
    model: ForceModel,
    length: f64,
    velocity: f64,
) -> (f64, f64, f64) {
    let p = &unit.parameters;
    let f_max = p.strength_gain * p.max_isometric_force;
    // Full activation gives the active force with f_V at a = 1, as OpenSim's Static Optimization
    // takes it (calcInextensibleTendonActiveFiberForce at activation 1).
    let s = unit.state(1.0, length, velocity);
    let cos = s.pennation_angle.cos();
    let f_l = p.curves.active_force_length(s.normalized_fiber_length);
    let l = s.normalized_fiber_length;
    match model {
        ForceModel::Fmax => (f_max, 0.0, l),
        ForceModel::FmaxFl => (f_max * f_l, 0.0, l),
        ForceModel::Hill => (s.active_fiber_force * cos, s.passive_fiber_force * cos, l),
        ForceModel::Opensim => (opensim_active_force(unit, &s), 0.0, l),
    }
}

/// The force per unit activation OpenSim 4.6's Static Optimization takes for the muscle:
/// `calcInextensibleTendonActiveFiberForce(s, 1)`, F_max·f_L·f_V·cos φ with the tendon rigid.
/// Where OpenSim 4.6 departs from the paper it is reproduced: Millard2012EquilibriumMuscle
/// evaluates the pennation angle of that force at the *normalised* fibre length taken as metres
/// (`calcPennationAngle(lceN)` in `calcActiveFiberForceAlongTendon`), so cos φ ≈ 1 there, and
/// returns 0 at or below its minimum fibre length (tests/fixtures/make_millard_fixture.py,
/// docs/models.md).
fn opensim_active_force(unit: &MuscleTendonUnit, s: &myodyn_muscle::MuscleState) -> f64 {
    let p = &unit.parameters;
    match &p.curves {
        myodyn_muscle::Curves::Millard2012(curves) => {
            let thickness = p.optimal_fiber_length * p.pennation_angle_at_optimal.sin();
            let maximum_sin = p.maximum_pennation_angle.sin();
            let minimum_fiber_length = (curves.shape.min_norm_active_fiber_length
                * p.optimal_fiber_length)
                .max(if maximum_sin > 0.0 {
                    thickness / maximum_sin
                } else {
                    0.0
                });
            let fiber_length = s.normalized_fiber_length * p.optimal_fiber_length;
            if fiber_length <= minimum_fiber_length {
                return 0.0;
            }
            let sin_as_opensim = thickness / s.normalized_fiber_length;
            let cos_as_opensim = if sin_as_opensim < maximum_sin {
                (1.0 - sin_as_opensim * sin_as_opensim).sqrt()
            } else {
                p.maximum_pennation_angle.cos()
            };
            s.active_fiber_force * cos_as_opensim
        }
        _ => s.active_fiber_force * s.pennation_angle.cos(),
    }
}

/// One frame's force terms per muscle, moment per unit activation [dof][muscle], and the
/// moment the activations must make (inverse dynamics minus the passive moment).
#[allow(clippy::type_complexity)]
fn frame_problem(
    units: &[MuscleTendonUnit],
    model: ForceModel,
    inputs: &myodyn_model::TrialData,
    f: usize,
) -> (Vec<(f64, f64, f64)>, Vec<Vec<f64>>, Vec<f64>) {
    let terms: Vec<(f64, f64, f64)> = units
        .iter()
        .enumerate()
        .map(|(i, u)| force_terms(u, model, inputs.lengths[i][f], inputs.velocities[i][f]))
        .collect();
    let per_activation = (0..inputs.dofs.len())
        .map(|j| {
            (0..units.len())
                .map(|i| inputs.moment_arms[j][i][f] * terms[i].0)
                .collect()
        })
        .collect();
    let target = (0..inputs.dofs.len())
        .map(|j| {
            inputs.inverse_dynamics[j][f]
                - (0..units.len())
                    .map(|i| inputs.moment_arms[j][i][f] * terms[i].1)
                    .sum::<f64>()
        })
        .collect();
    (terms, per_activation, target)
}

/// The muscles' joint stiffness under the run's force model at the solved activations (the
/// joint_stiffness table and one JSON object per dof): each muscle's dF/dl_MT by a central
/// difference of a·(force per activation) + passive force in the muscle-tendon length.
fn stiffness_outputs(
    units: &[MuscleTendonUnit],
    model: ForceModel,
    inputs: &myodyn_model::TrialData,
    subject: &myodyn_model::Subject,
    activations: &[Vec<f64>],
    forces: &[Vec<f64>],
) -> Result<(Table, Vec<serde_json::Value>)> {
    let unit_stiffness: Vec<Vec<f64>> = units
        .par_iter()
        .enumerate()
        .map(|(i, u)| {
            let step = 1e-6 * u.parameters.optimal_fiber_length;
            (0..inputs.times.len())
                .map(|f| {
                    let (l, v) = (inputs.lengths[i][f], inputs.velocities[i][f]);
                    let ahead = force_terms(u, model, l + step, v);
                    let behind = force_terms(u, model, l - step, v);
                    (activations[i][f] * (ahead.0 - behind.0) + (ahead.1 - behind.1)) / (2.0 * step)
                })
                .collect()
        })
        .collect();
    let stiffness = super::joint_stiffness_of(inputs, subject, forces, &unit_stiffness);
    let table = crate::output::stiffness_table(inputs, &stiffness)?;
    let json = stiffness
        .iter()
        .map(|d| crate::output::stiffness_json(d, subject))
        .collect();
    Ok((table, json))
}

/// A frame's solver failure, naming the trial and the time.
fn frame_error(trial: &str, time: f64, error: myodyn_optim::OptimError) -> Error {
    Error::Frame {
        trial: trial.to_string(),
        time_s: time,
        source: error,
    }
}

/// Activations and forces [muscle][frame] of a trial's solved frames.
#[allow(clippy::type_complexity)]
fn activations_and_forces(
    solutions: &[(FrameSolution, Vec<(f64, f64, f64)>)],
    muscles: usize,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let frames = solutions.len();
    let mut activations = vec![vec![0.0; frames]; muscles];
    let mut forces = vec![vec![0.0; frames]; muscles];
    for (f, (s, terms)) in solutions.iter().enumerate() {
        for i in 0..muscles {
            activations[i][f] = s.activations[i];
            forces[i][f] = s.activations[i] * terms[i].0 + terms[i].1;
        }
    }
    (activations, forces)
}

fn rigid_units(subject: &myodyn_model::Subject) -> Result<Vec<MuscleTendonUnit>> {
    subject
        .muscles
        .iter()
        .map(|m| {
            let mut p = m.unit.parameters.clone();
            p.tendon = Tendon::Rigid;
            MuscleTendonUnit::new(p).map_err(|source| Error::Muscle {
                context: format!("muscle '{}' with a rigid tendon", m.name()),
                source,
            })
        })
        .collect()
}

/// Mode `emg_assisted`: per frame, activations close to the EMG-driven ones while tracking the
/// inverse-dynamics moments (a convex QP; muscles without EMG have no tracking term).
pub fn compute_assisted(plan: &Plan) -> Result<Outcome> {
    let config = &plan.config;
    let assisted = plan.emg_assisted.expect("built for mode emg_assisted");
    let (weights, model) = (assisted.weights, assisted.model);
    let subject = plan.subject()?;
    let units = rigid_units(subject)?;
    let names = subject.muscle_names();
    let mut summary = format!(
        "myodyn run '{}' (mode emg_assisted, model {}, subject '{}', {} muscles)\n\n",
        config.run_name(),
        model.name(),
        subject.name,
        names.len()
    );
    let mut trials_json = Vec::new();
    let mut outputs = Vec::new();
    for (k, trial) in config.trials.iter().enumerate() {
        let emg = plan.emg(k);
        let inputs = plan.inputs(k);
        let frames = inputs.times.len();
        // Activation from EMG at the EMG rate, then on the kinematics clock (None without EMG).
        let mut emg_activation: Vec<Option<Vec<f64>>> = Vec::with_capacity(names.len());
        for m in &subject.muscles {
            if m.channels.is_empty() {
                emg_activation.push(None);
                continue;
            }
            let mut e = vec![0.0; emg.envelopes.n_rows()];
            for (c, w) in m.channels.iter().zip(&m.weights) {
                let column = emg.envelopes.column(c)?;
                e.iter_mut().zip(column).for_each(|(x, v)| *x += w * v);
            }
            e.iter_mut().for_each(|x| *x = x.clamp(0.0, 1.0));
            let a = m
                .activation
                .simulate(&e, emg.sampling_rate)
                .map_err(|source| Error::Activation {
                    muscle: m.name().to_string(),
                    source,
                })?;
            let table = Table::new(emg.envelopes.time().to_vec(), vec!["a".into()], vec![a])?;
            emg_activation.push(Some(
                table.interpolate_onto(&inputs.times)?.columns()[0].clone(),
            ));
        }
        let variances: Vec<f64> = inputs
            .inverse_dynamics
            .iter()
            .map(|m| {
                let mean = m.iter().sum::<f64>() / m.len() as f64;
                (m.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m.len() as f64).max(1e-12)
            })
            .collect();
        let solutions: Vec<_> = (0..frames)
            .into_par_iter()
            .map(|f| {
                let (terms, per_activation, target) = frame_problem(&units, model, inputs, f);
                let e: Vec<Option<f64>> = emg_activation
                    .iter()
                    .map(|a| a.as_ref().map(|a| a[f]))
                    .collect();
                solve_emg_assisted(&per_activation, &target, &variances, &e, weights)
                    .map(|s| (s, terms))
                    .map_err(|err| frame_error(&trial.name, inputs.times[f], err))
            })
            .collect::<Result<Vec<_>>>()?;
        let (activations, forces) = activations_and_forces(&solutions, units.len());
        let moments = myodyn_model::joint_moments(&inputs.moment_arms, &forces);
        let moment_table = moment_table(
            inputs,
            &moments,
            "joint moments (N·m): muscles and inverse dynamics",
        )?;
        let (stiffness_table, stiffness_json) =
            stiffness_outputs(&units, model, inputs, subject, &activations, &forces)?;
        let mut dofs_json = Vec::new();
        for (j, dof) in inputs.dofs.iter().enumerate() {
            let a = agreement(&moments[j], &inputs.inverse_dynamics[j]);
            summary.push_str(&format!(
                "{:<16} {:<18} RMSE {:.4} N·m, R² {}\n",
                trial.name,
                dof,
                a.rmse,
                show(a.r_squared, 4)
            ));
            let mut m = metrics_json(dof, &a);
            m["joint_stiffness"] = stiffness_json[j].clone();
            dofs_json.push(m);
        }
        let emg_columns: Vec<(String, Vec<f64>)> = names
            .iter()
            .zip(&emg_activation)
            .filter_map(|(n, a)| a.as_ref().map(|a| (n.clone(), a.clone())))
            .collect();
        let distance: Vec<serde_json::Value> = emg_columns
            .iter()
            .map(|(n, a)| {
                let i = names.iter().position(|x| x == n).expect("a subject muscle");
                let rms = (a
                    .iter()
                    .zip(&activations[i])
                    .map(|(x, y)| (x - y).powi(2))
                    .sum::<f64>()
                    / frames as f64)
                    .sqrt();
                serde_json::json!({"muscle": n, "rms_difference_from_emg_activation": rms})
            })
            .collect();
        let mut emg_table = Table::new(inputs.times.clone(), Vec::new(), Vec::new())?;
        for (n, a) in emg_columns {
            emg_table.push_column(n, a)?;
        }
        emg_table.name = "activations from EMG (the tracking targets)".into();
        trials_json.push(serde_json::json!({
            "trial": trial.name,
            "frames": frames,
            "dofs": dofs_json,
            "muscles": distance,
            "moment_arm_slopes": crate::output::slopes_source(&inputs.moment_arm_slopes, subject, &inputs.dofs),
        }));
        outputs.push((
            trial.name.clone(),
            vec![
                (
                    "activations",
                    Table::new(inputs.times.clone(), names.clone(), activations)?,
                ),
                ("emg_activations", emg_table),
                (
                    "muscle_forces",
                    Table::new(inputs.times.clone(), names.clone(), forces)?,
                ),
                ("moments", moment_table),
                ("joint_stiffness", stiffness_table),
            ],
        ));
    }
    let dir = &config.output.dir;
    let json = serde_json::json!({"run": config.run_name(), "mode": "emg_assisted", "model": model.name(), "config": config.source, "subject": subject.name, "trials": trials_json});
    summary.push_str(&format!("\nwrote {}\n", dir.display()));
    Ok(Outcome {
        summary,
        tables: outputs
            .into_iter()
            .flat_map(|(name, tables)| {
                tables
                    .into_iter()
                    .map(move |(stem, table)| (PathBuf::from(&name), stem, table))
            })
            .collect(),
        documents: vec![(PathBuf::from("metrics.json"), json)],
        files: Vec::new(),
        reports: vec![PathBuf::new()],
    })
}

/// One criterion × model combination of a static-optimisation run, computed but not written.
struct Combination {
    criterion: String,
    model: String,
    summary: String,
    /// Per trial: its name and its tables (file stem, table).
    outputs: Vec<(String, Vec<(&'static str, Table)>)>,
    trials_json: Vec<serde_json::Value>,
}

fn criterion_of(choice: CriterionChoice, exponent: f64, muscles: usize) -> Criterion {
    match choice {
        CriterionChoice::ActivationSquared if exponent == 2.0 => Criterion::ActivationSquared,
        CriterionChoice::ActivationSquared => Criterion::ActivationPower { exponent },
        CriterionChoice::MinMaxActivation => Criterion::MinMaxActivation { tie_break: 1e-4 },
        // Stress at full activation over the seed's specific tension, filled per frame.
        CriterionChoice::StressCubed => Criterion::StressCubed {
            stress_per_activation: vec![0.0; muscles],
        },
    }
}

/// Compute a plan of mode `static_optimization`: every criterion × model combination.
pub fn compute(plan: &Plan) -> Result<Outcome> {
    let config = &plan.config;
    let section = plan
        .static_optimization
        .as_ref()
        .expect("built for mode static_optimization");
    let subject = plan.subject()?;
    let (criteria, models) = (&section.criteria, &section.models);
    let mut combinations = Vec::new();
    for criterion in criteria {
        for model in models {
            combinations.push(run_combination(plan, subject, section, *criterion, *model)?);
        }
    }
    let dir = &config.output.dir;
    let mut outcome = Outcome::default();
    if let [only] = combinations.as_slice() {
        outcome.summary =
            add_combination(config, subject, section, only, Path::new(""), &mut outcome);
        return Ok(outcome);
    }
    // Several combinations: one folder (with its report) each, and one table over all of them.
    let mut summary = format!(
        "myodyn run '{}' (mode static_optimization, {} criteria × {} models, subject '{}')\n",
        config.run_name(),
        criteria.len(),
        models.len(),
        subject.name
    );
    let mut forces = String::from("criterion,model,trial,muscle,peak_force_n,mean_force_n\n");
    let mut moments = String::from("criterion,model,trial,dof,rmse_nm,r_squared,peak_reserve_nm\n");
    for c in &combinations {
        for t in &c.trials_json {
            for m in t["muscles"].as_array().into_iter().flatten() {
                forces.push_str(&format!(
                    "{},{},{},{},{},{}\n",
                    c.criterion,
                    c.model,
                    t["trial"].as_str().unwrap_or(""),
                    m["muscle"].as_str().unwrap_or(""),
                    m["peak_force_n"],
                    m["mean_force_n"]
                ));
            }
            for d in t["dofs"].as_array().into_iter().flatten() {
                let metrics = DofMetrics::deserialize(d)
                    .map_err(|e| Error::new(format!("a dof entry of metrics.json: {e}")))?;
                let cell = |v: f64| {
                    if v.is_finite() {
                        v.to_string()
                    } else {
                        String::new()
                    }
                };
                moments.push_str(&format!(
                    "{},{},{},{},{},{},{}\n",
                    c.criterion,
                    c.model,
                    t["trial"].as_str().unwrap_or(""),
                    metrics.dof,
                    cell(metrics.rmse_nm),
                    metrics.r_squared.map(|r| r.to_string()).unwrap_or_default(),
                    d["peak_reserve_nm"]
                ));
            }
        }
    }
    summary.push_str(&combination_table(&combinations, &subject.muscle_names()));
    for c in &combinations {
        let sub = PathBuf::from(format!("{}-{}", c.criterion, c.model));
        add_combination(config, subject, section, c, &sub, &mut outcome);
    }
    outcome
        .files
        .push(("combinations_forces.csv".into(), forces));
    outcome
        .files
        .push(("combinations_moments.csv".into(), moments));
    // The folder's own report compares the combinations (built after theirs).
    outcome.documents.push((
        PathBuf::from("combinations.json"),
        serde_json::json!({
            "run": config.run_name(),
            "mode": "static_optimization",
            "config": config.source,
            "subject": subject.name,
            "combinations": combinations.iter().map(|c| serde_json::json!({
                "folder": format!("{}-{}", c.criterion, c.model),
                "criterion": c.criterion,
                "model": c.model,
            })).collect::<Vec<_>>(),
        }),
    ));
    outcome.reports.push(PathBuf::new());
    summary.push_str(&format!(
        "\nwrote {} (one folder per combination, combinations_forces.csv, combinations_moments.csv)\n",
        dir.display()
    ));
    outcome.summary = summary;
    Ok(outcome)
}

/// Peak / mean force per muscle (rows) for every combination (columns), first trial.
fn combination_table(combinations: &[Combination], names: &[String]) -> String {
    let mut text = String::new();
    let Some(first_trial) = combinations
        .first()
        .and_then(|c| c.trials_json.first())
        .and_then(|t| t["trial"].as_str())
    else {
        return text;
    };
    text.push_str(&format!(
        "\npeak / mean force (N), trial '{first_trial}'\n{:<12}",
        "muscle"
    ));
    for c in combinations {
        text.push_str(&format!(
            " {:>22}",
            format!("{}/{}", short(&c.criterion), c.model)
        ));
    }
    text.push('\n');
    for (i, name) in names.iter().enumerate() {
        text.push_str(&format!("{name:<12}"));
        for c in combinations {
            let m = &c.trials_json[0]["muscles"][i];
            let cell = format!(
                "{:.1} / {:.1}",
                m["peak_force_n"].as_f64().unwrap_or(f64::NAN),
                m["mean_force_n"].as_f64().unwrap_or(f64::NAN)
            );
            text.push_str(&format!(" {cell:>22}"));
        }
        text.push('\n');
    }
    text
}

fn short(criterion: &str) -> &str {
    match criterion {
        "activation_squared" => "Σa²",
        "stress_cubed" => "Σσ³",
        "min_max_activation" => "max a",
        other => other,
    }
}

fn run_combination(
    plan: &Plan,
    subject: &myodyn_model::Subject,
    section: &StaticOptimizationPlan,
    choice: CriterionChoice,
    model: ForceModel,
) -> Result<Combination> {
    let config = &plan.config;
    let criterion = criterion_of(choice, section.activation_exponent, subject.muscles.len());
    // Static optimisation assumes a rigid tendon (as OpenSim's does).
    let units = rigid_units(subject)?;
    // Each muscle is bounded below by its own minimum activation (as OpenSim bounds each by its
    // minimum control), or by the run's minimum_activation where that is higher.
    let minimum_activations: Vec<f64> = subject
        .muscles
        .iter()
        .map(|m| {
            m.activation
                .dynamics
                .minimum_activation()
                .max(section.minimum_activation)
        })
        .collect();
    let names = subject.muscle_names();
    let mut outputs = Vec::new();
    let mut summary = String::new();
    let mut trials_json = Vec::new();
    for (k, trial) in config.trials.iter().enumerate() {
        let inputs = plan.inputs(k);
        let frames = inputs.times.len();
        // One solver per worker: the problem is built once and updated frame to frame.
        let solutions: Vec<_> = (0..frames)
            .into_par_iter()
            .map_init(
                || {
                    FrameSolver::new(criterion.clone(), section.reserve_weight)
                        .with_minimum_activations(minimum_activations.clone())
                },
                |solver, f| {
                    let (terms, per_activation, target) = frame_problem(&units, model, inputs, f);
                    // σ_i/σ_ref at full activation = (force per activation / F_max)·(F_max/PCSA)/σ_ref;
                    // with PCSA = F_max/σ_ref this is the force per activation over F_max.
                    let stress: Option<Vec<f64>> =
                        matches!(criterion, Criterion::StressCubed { .. }).then(|| {
                            units
                                .iter()
                                .enumerate()
                                .map(|(i, u)| {
                                    (terms[i].0
                                        / (u.parameters.strength_gain
                                            * u.parameters.max_isometric_force))
                                        .max(1e-9)
                                })
                                .collect()
                        });
                    solver
                        .solve(&per_activation, &target, stress.as_deref())
                        .map(|s| (s, terms))
                        .map_err(|e| frame_error(&trial.name, inputs.times[f], e))
                },
            )
            .collect::<Result<Vec<_>>>()?;
        let (activations, forces) = activations_and_forces(&solutions, units.len());
        let mut fibre_lengths = vec![vec![0.0; frames]; units.len()];
        let mut reserves = vec![vec![0.0; frames]; inputs.dofs.len()];
        let mut not_solved = 0;
        // Per frame: 1 when the solver reported the optimum as solved to its tolerances, 0 when
        // only "almost solved" (reduced tolerances).
        let mut solved_exactly = vec![1.0; frames];
        for (f, (s, terms)) in solutions.iter().enumerate() {
            for i in 0..units.len() {
                fibre_lengths[i][f] = terms[i].2;
            }
            for j in 0..inputs.dofs.len() {
                reserves[j][f] = s.reserves[j];
            }
            if s.status != "Solved" {
                not_solved += 1;
                solved_exactly[f] = 0.0;
            }
        }
        let moments = myodyn_model::joint_moments(&inputs.moment_arms, &forces);
        let moment_table = moment_table(
            inputs,
            &moments,
            "joint moments (N·m): muscles and inverse dynamics",
        )?;
        let (stiffness_table, stiffness_json) =
            stiffness_outputs(&units, model, inputs, subject, &activations, &forces)?;
        let mut reserve_table = Table::new(inputs.times.clone(), Vec::new(), Vec::new())?;
        reserve_table.push_column("solved_exactly", solved_exactly)?;
        let mut dofs_json = Vec::new();
        for (j, dof) in inputs.dofs.iter().enumerate() {
            reserve_table.push_column(format!("{dof}_reserve"), reserves[j].clone())?;
            let a = agreement(&moments[j], &inputs.inverse_dynamics[j]);
            let peak_reserve = reserves[j].iter().map(|r| r.abs()).fold(0.0, f64::max);
            let mut m = metrics_json(dof, &a);
            m["peak_reserve_nm"] = serde_json::json!(peak_reserve);
            // Which side of the dof each muscle is on (the report's antagonist tables).
            m["mean_moment_arms_m"] = names
                .iter()
                .zip(&inputs.moment_arms[j])
                .map(|(n, r)| {
                    serde_json::json!({"muscle": n, "mean_moment_arm_m": r.iter().sum::<f64>() / r.len().max(1) as f64})
                })
                .collect();
            m["joint_stiffness"] = stiffness_json[j].clone();
            summary.push_str(&format!(
                "{:<16} {:<18} muscles reproduce ID with RMSE {:.4} N·m (R² {}); largest reserve {:.4} N·m\n",
                trial.name,
                dof,
                a.rmse,
                show(a.r_squared, 4),
                peak_reserve
            ));
            dofs_json.push(m);
        }
        let mut activation_table = Table::new(inputs.times.clone(), names.clone(), activations)?;
        activation_table.name = "static optimisation activations".into();
        let mut force_table = Table::new(inputs.times.clone(), names.clone(), forces)?;
        force_table.name = "static optimisation muscle forces (N)".into();
        reserve_table.name = "reserve moments (N·m) and solver status per frame".into();
        let peaks: Vec<serde_json::Value> = names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                let f = force_table.columns()[i].iter().copied().fold(0.0, f64::max);
                let mean = force_table.columns()[i].iter().sum::<f64>() / frames as f64;
                serde_json::json!({"muscle": n, "peak_force_n": f, "mean_force_n": mean})
            })
            .collect();
        let mut trial_json = serde_json::json!({
            "trial": trial.name,
            "frames": frames,
            "frames_not_solved_exactly": not_solved,
            "dofs": dofs_json,
            "muscles": peaks,
            "moment_arm_slopes": crate::output::slopes_source(&inputs.moment_arm_slopes, subject, &inputs.dofs),
        });
        let comparison = match &plan.trials[k].emg {
            Some(emg) => Some(emg_comparison(
                subject,
                emg,
                &inputs.times,
                activation_table.columns(),
                section.emg_on_threshold,
            )?),
            None => None,
        };
        let mut fibre_table = Table::new(inputs.times.clone(), names.clone(), fibre_lengths)?;
        fibre_table.name = "normalised fibre lengths (rigid tendon)".into();
        let mut tables = vec![
            ("normalized_fiber_lengths", fibre_table),
            ("activations", activation_table),
            ("muscle_forces", force_table),
            ("moments", moment_table),
            ("reserves", reserve_table),
            ("joint_stiffness", stiffness_table),
        ];
        if let Some(c) = &plan.trials[k].cycles {
            trial_json["cycles"] = crate::output::cycles_json(c, &inputs.dofs);
        }
        if let Some((excitations, json)) = comparison {
            trial_json["emg_comparison"] = json;
            tables.push(("excitations", excitations));
        }
        trials_json.push(trial_json);
        outputs.push((trial.name.clone(), tables));
    }
    Ok(Combination {
        criterion: choice.name().to_string(),
        model: model.name().to_string(),
        summary,
        outputs,
        trials_json,
    })
}

/// Activations against the trial's EMG: each muscle's excitation (the weighted mean of its
/// channels, on the static-optimisation clock) and, per muscle, how often the two are "on"
/// (above `threshold` of their own peak in the trial) and off together, and their Pearson r.
/// Muscles without channels are left out.
fn emg_comparison(
    subject: &myodyn_model::Subject,
    emg: &crate::trial::TrialEmg,
    times: &[f64],
    activations: &[Vec<f64>],
    threshold: f64,
) -> Result<(Table, serde_json::Value)> {
    let on_emg = emg
        .envelopes
        .interpolate_onto(times)
        .map_err(|e| Error::from(e).with_path(&emg.file))?;
    let mut table = Table::new(times.to_vec(), Vec::new(), Vec::new())?;
    table.name = "EMG excitations (weighted mean of each muscle's channels) on the frames".into();
    let mut muscles = Vec::new();
    for (m, activation) in subject.muscles.iter().zip(activations) {
        if m.channels.is_empty() {
            continue;
        }
        let mut excitation = vec![0.0; times.len()];
        for (channel, weight) in m.channels.iter().zip(&m.weights) {
            let column = on_emg.column(channel)?;
            excitation
                .iter_mut()
                .zip(column)
                .for_each(|(e, v)| *e += weight * v);
        }
        let on = |x: &[f64]| -> Vec<bool> {
            let peak = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let floor = x.iter().copied().fold(f64::INFINITY, f64::min);
            // A series that never rises above its floor is never "on".
            x.iter()
                .map(|v| peak > floor && *v > floor + threshold * (peak - floor))
                .collect()
        };
        let (emg_on, activation_on) = (on(&excitation), on(activation));
        let fraction = |b: &[bool]| b.iter().filter(|x| **x).count() as f64 / b.len() as f64;
        let agree = emg_on
            .iter()
            .zip(&activation_on)
            .filter(|(a, b)| a == b)
            .count() as f64
            / times.len() as f64;
        muscles.push(serde_json::json!({
            "muscle": m.name(),
            "channels": m.channels,
            "emg_on_fraction": fraction(&emg_on),
            "activation_on_fraction": fraction(&activation_on),
            "on_off_agreement": agree,
            "pearson_r": agreement(activation, &excitation).pearson_r,
        }));
        table.push_column(m.name(), excitation)?;
    }
    Ok((
        table,
        serde_json::json!({
            "threshold_of_peak": threshold,
            "emg_file": emg.file,
            "muscles": muscles,
        }),
    ))
}

/// One combination's tables and metrics.json, in `folder` of the run's output; returns its
/// summary.
fn add_combination(
    config: &myodyn_io::config::Config,
    subject: &myodyn_model::Subject,
    section: &StaticOptimizationPlan,
    combination: &Combination,
    folder: &Path,
    outcome: &mut Outcome,
) -> String {
    for (name, tables) in &combination.outputs {
        for (stem, table) in tables {
            outcome
                .tables
                .push((folder.join(name), stem, table.clone()));
        }
    }
    outcome.documents.push((
        folder.join("metrics.json"),
        serde_json::json!({
            "run": config.run_name(),
            "mode": "static_optimization",
            "criterion": combination.criterion,
            "model": combination.model,
            "activation_exponent": section.activation_exponent,
            "config": config.source,
            "subject": subject.name,
            "trials": combination.trials_json,
        }),
    ));
    outcome.reports.push(folder.to_path_buf());
    format!(
        "myodyn run '{}' (mode static_optimization, criterion {}, model {}, subject '{}', {} muscles)\n\n{}\nwrote {}\n",
        config.run_name(),
        combination.criterion,
        combination.model,
        subject.name,
        subject.muscles.len(),
        combination.summary,
        if folder.as_os_str().is_empty() {
            config.output.dir.clone()
        } else {
            config.output.dir.join(folder)
        }
        .display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use myodyn_muscle::{Curves, MillardCurves, MillardShape, MuscleParameters, Pennation};

    /// OpenSim 4.6's calcInextensibleTendonActiveFiberForce of a pennated, damped Millard muscle
    /// over lengths and speeds (tests/fixtures/make_millard_fixture.py) against `model =
    /// "opensim"`'s force per unit activation.
    #[test]
    fn millard_force_per_activation_is_opensims() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/millard_curves.json");
        let data: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let case = &data["inextensible_active_fiber_force"];
        let number = |k: &str| case[k].as_f64().unwrap();
        // The damped model as OpenSim uses it.
        let shape = MillardShape::default().as_opensim_uses(true);
        let curves = Curves::Millard2012(std::sync::Arc::new(MillardCurves::new(shape).unwrap()));
        let mut p = MuscleParameters::new("soleus", curves);
        p.max_isometric_force = number("max_isometric_force");
        p.optimal_fiber_length = number("optimal_fiber_length");
        p.tendon_slack_length = number("tendon_slack_length");
        p.pennation_angle_at_optimal = number("pennation_angle_at_optimal");
        p.max_contraction_velocity = number("max_contraction_velocity");
        p.fiber_damping = number("fiber_damping");
        p.pennation = Pennation::ConstantThickness;
        p.tendon = Tendon::Rigid;
        let unit = MuscleTendonUnit::new(p).unwrap();
        let mut worst = 0.0f64;
        for row in case["rows"].as_array().unwrap() {
            let (length, speed) = (
                row["length"].as_f64().unwrap(),
                row["speed"].as_f64().unwrap(),
            );
            let theirs = row["force_per_activation"].as_f64().unwrap();
            let (ours, passive, _) = force_terms(&unit, ForceModel::Opensim, length, speed);
            assert_eq!(passive, 0.0);
            worst = worst.max((ours - theirs).abs());
            assert!(
                (ours - theirs).abs() <= 1e-9 * theirs.abs().max(1.0),
                "l = {length}, v = {speed}: {ours} vs OpenSim {theirs}"
            );
        }
        eprintln!("largest difference from OpenSim 4.6: {worst:.2e} N");
    }
}
