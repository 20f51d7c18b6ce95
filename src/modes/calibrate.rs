//! `myodyn calibrate` from a plan: the calibration trials prepared from the plan's inputs, the
//! calibration itself (crates/myodyn-calibrate), the calibrated model on every trial, and then
//! the writers: calibrated_subject.toml, calibration.json and the run folder of the calibrated
//! model. Method: docs/calibration.md.

use super::driven::{drive, outcome};
use crate::error::{Error, Result};
use crate::output::{CalibrationFile, FlaggedCycles, Outcome};
use crate::plan::Plan;
use crate::trial::excitations;
use myodyn_calibrate::{Calibration, CalibrationSettings, CalibrationTrial, Variable};
use myodyn_model::subject::subject_to_toml;
use myodyn_model::Subject;
use myodyn_muscle::Tendon;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// Seconds of EMG before a calibration window that activation is simulated over.
const LEAD_IN_S: f64 = 1.0;

/// Everything a calibration needs, from a plan built for calibration.
pub struct Setup {
    /// The subject as given.
    pub subject: Subject,
    /// The nonlinear parameters.
    pub variables: Vec<Variable>,
    /// The calibration trials.
    pub trials: Vec<CalibrationTrial>,
    /// The calibration stage's settings.
    pub settings: CalibrationSettings,
}

/// The calibration trials of a plan: each with its excitations from a lead-in before its
/// window, and its frames outside flagged cycles.
pub fn setup(plan: &Plan) -> Result<Setup> {
    let config = &plan.config;
    let section = config
        .calibration
        .as_ref()
        .ok_or_else(|| Error::in_file(&config.source, "no [calibration] table"))?;
    let calibration = plan.calibration.as_ref().ok_or_else(|| {
        Error::in_file(
            &config.source,
            "the plan was built without its [calibration] table",
        )
    })?;
    let subject = plan.subject()?.clone();
    let mut trials = Vec::new();
    for (k, trial) in config.trials.iter().enumerate() {
        if !section.trials.contains(&trial.name) {
            continue;
        }
        let emg = plan.emg(k);
        let inputs = plan.inputs(k).clone();
        let (mut excitation, _) = excitations(&subject, &emg.envelopes)?;
        // Activation needs only a lead-in before the window (time constants ≤ 0.1 s, delays
        // ≤ 0.2 s): simulating from 1 s before it gives the same activation in the window as
        // the whole file, at a fraction of the cost per candidate.
        let lead_in_start = inputs.times[0] - LEAD_IN_S;
        let first = emg.envelopes.time().partition_point(|&t| t < lead_in_start);
        let last = emg
            .envelopes
            .time()
            .partition_point(|&t| t <= inputs.times[inputs.times.len() - 1])
            .min(emg.envelopes.n_rows() - 1);
        let emg_time = emg.envelopes.time()[first..=last].to_vec();
        for e in excitation.iter_mut() {
            *e = e[first..=last].to_vec();
        }
        let cycles = match &config.cycles {
            Some(c) if c.exclude_from_calibration => plan.trials[k].cycles.as_deref(),
            _ => None,
        };
        let keep = crate::cycles::keep(inputs.times.len(), cycles);
        let counts = cycles.map(|c| (c.len(), c.iter().filter(|c| c.flag.is_some()).count()));
        trials.push(
            CalibrationTrial::new(
                &trial.name,
                inputs,
                excitation,
                &emg_time,
                emg.sampling_rate,
                &keep,
                counts,
            )
            .map_err(|e| calibration_error(config.source.as_path(), e))?,
        );
    }
    Ok(Setup {
        subject,
        variables: calibration.variables.clone(),
        trials,
        settings: calibration.settings.clone(),
    })
}

/// A calibration error, with the configuration it came from.
fn calibration_error(config: &Path, e: myodyn_calibrate::CalibrateError) -> Error {
    Error::Calibration {
        config: config.to_path_buf(),
        source: e,
    }
}

fn progress_reporter(generations: usize, polish: bool) -> Box<dyn FnMut(usize, f64)> {
    use std::io::IsTerminal;
    let total = generations + polish as usize;
    let step_name = move |step: usize| {
        if step > generations {
            "polish".to_string()
        } else {
            format!("generation {step}/{generations}")
        }
    };
    if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("calibrating {bar:30} {msg}")
                .expect("valid template"),
        );
        Box::new(move |step, best| {
            bar.set_position(step as u64);
            let next = if step < generations {
                step_name(step + 1)
            } else {
                step_name(generations + 1)
            };
            bar.set_message(format!("{next}, best objective so far {best:.6}"));
            if step >= total {
                bar.finish_and_clear();
            }
        })
    } else {
        Box::new(move |step, best| {
            eprintln!("calibration {}: best objective {best:.6}", step_name(step))
        })
    }
}

/// The comments calibrated_subject.toml carries: a header, and per muscle its gain's line.
fn subject_comments(
    calibration: &Calibration,
    variables: &[Variable],
    names: &[String],
    source_line: String,
) -> (Vec<String>, BTreeMap<String, Vec<String>>) {
    let estimates = &calibration.parameters;
    let mut comments: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for (i, n) in names.iter().enumerate() {
        let gain = calibration.gain_of_muscle[i];
        let e = &estimates[gain];
        let mut line = format!(
            "calibrated strength_gain {:.6} (initial {}, bounds [{}, {}], 95 % CI ±{:.4})",
            e.calibrated, e.initial, e.lower, e.upper, e.ci95_half_width
        );
        if e.at_bound {
            line.push_str(", AT BOUND");
        }
        if e.parameter != format!("strength_gain {n}") {
            line.push_str(&format!(", tied: {}", e.parameter));
        }
        let with = calibration.correlated_with(gain);
        if !with.is_empty() {
            line.push_str(&format!(
                ", NOT IDENTIFIABLE apart from {}",
                with.iter()
                    .map(|(label, r)| format!("{label} (r = {r:.3})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        } else if e.flags.contains(&"not identifiable") {
            line.push_str(&format!(
                ", NOT IDENTIFIABLE on its own (multiple correlation {:.3})",
                e.multiple_correlation
            ));
        }
        if e.poorly_determined {
            line.push_str(", POORLY DETERMINED");
        }
        comments.entry(n.clone()).or_default().push(line);
    }
    let mut header = vec![
        source_line,
        format!(
            "Objective {:.6} (moments {:.6}, fibre-length penalty {:.6}, prior {:.6}); the subject as given: moments {:.6}.",
            calibration.objective,
            calibration.moment_term,
            calibration.fiber_length_penalty,
            calibration.prior,
            calibration.objective_initial
        ),
    ];
    for v in variables {
        let Some(e) = estimates.iter().find(|e| e.parameter == v.label) else {
            continue;
        };
        header.push(format!(
            "{}: {:.6} (initial {}, bounds [{}, {}], 95 % CI ±{:.4}){}",
            v.label,
            e.calibrated,
            v.initial,
            v.lower,
            v.upper,
            e.ci95_half_width,
            if e.at_bound { ", AT BOUND" } else { "" }
        ));
    }
    for w in &calibration.warnings {
        header.push(format!("warning: {w}"));
    }
    (header, comments)
}

/// Calibrate a plan built for [`crate::plan::Purpose::Calibrate`]: the calibration, the
/// calibrated model on every trial, and the files that say what was found — computed, not
/// yet written.
pub fn calibrate(plan: &Plan) -> Result<Outcome> {
    calibrate_showing_progress(plan, true)
}

/// [`calibrate`], with the per-generation progress (a bar on a terminal, lines otherwise) on
/// stderr or not: a study runs many calibrations at once and shows its own progress.
pub fn calibrate_showing_progress(plan: &Plan, show_progress: bool) -> Result<Outcome> {
    let started = Instant::now();
    let config = &plan.config;
    let section = config
        .calibration
        .as_ref()
        .ok_or_else(|| Error::in_file(&config.source, "no [calibration] table"))?;
    let Setup {
        subject,
        variables,
        trials,
        settings,
    } = setup(plan)?;
    let elastic = subject
        .muscles
        .iter()
        .any(|m| m.unit.parameters.tendon != Tendon::Rigid);
    let calibration = myodyn_calibrate::calibrate(
        &subject,
        &variables,
        &trials,
        &settings,
        if show_progress {
            progress_reporter(settings.generations, settings.polish)
        } else {
            Box::new(|_, _| {})
        },
    )
    .map_err(|e| calibration_error(&config.source, e))?;
    let cross_validation = match section.cross_validation_folds {
        Some(folds) => Some(
            myodyn_calibrate::cross_validate(&subject, &variables, &trials, &settings, folds)
                .map_err(|e| calibration_error(&config.source, e))?,
        ),
        None => None,
    };
    let names = subject.muscle_names();
    let (header, comments) = subject_comments(
        &calibration,
        &variables,
        &names,
        format!(
            "Calibrated by `myodyn calibrate {}` on trials {}.",
            config.source.display(),
            section.trials.join(", ")
        ),
    );
    let toml = subject_to_toml(&calibration.subject, &header, &comments);
    let dir = &config.output.dir;
    // The calibrated model on every trial, before anything is written: a failing validation
    // run leaves the folder as it was.
    let driven = drive(plan, &calibration.subject)?;
    let calibration_seconds = started.elapsed().as_secs_f64();
    let tendon = if elastic {
        "elastic (fibre dynamics or quasi-static): forces are exactly proportional to the gains (the gain scales tendon and fibre force alike, and the fibre's dynamics are per F_max), one exact bounded least squares per candidate"
    } else {
        "rigid: gains by one exact bounded least squares per candidate"
    };
    let flagged = trials
        .iter()
        .filter_map(|t| {
            t.cycles.map(|(cycles, flagged)| FlaggedCycles {
                trial: t.name.clone(),
                cycles,
                flagged_and_excluded: flagged,
            })
        })
        .collect();
    let mut file = CalibrationFile::new(
        &calibration,
        &config.source,
        &section.trials,
        calibration_seconds,
        tendon,
        flagged,
    );
    file.cross_validation = cross_validation
        .as_ref()
        .map(crate::output::CrossValidationRow::new);
    let warnings = file.warnings.clone();
    let text =
        serde_json::to_string_pretty(&file).map_err(|e| Error::json("calibration.json", e))?;

    let estimates = &calibration.parameters;
    let mut out = format!(
        "myodyn calibrate '{}': {} parameter(s) on {} trial(s), {} evaluations, {calibration_seconds:.2} s ({:.2} s in the search)\n\n{:<40} {:>10} {:>10} {:>18} {:>10}\n",
        config.run_name(),
        estimates.len(),
        trials.len(),
        calibration.evaluations,
        calibration.search_seconds,
        "parameter",
        "initial",
        "calibrated",
        "bounds",
        "95% CI ±"
    );
    for e in estimates {
        out.push_str(&format!(
            "{:<40} {:>10.4} {:>10.4} {:>18} {:>10.4}{}\n",
            e.parameter,
            e.initial,
            e.calibrated,
            format!("[{:.3}, {:.3}]", e.lower, e.upper),
            e.ci95_half_width,
            if e.flags.is_empty() {
                String::new()
            } else {
                format!("  {}", e.flags.join(", "))
            }
        ));
    }
    out.push_str(&format!(
        "\nobjective {:.6} = moments {:.6} + fibre-length penalty {:.6} + prior {:.6} (the subject as given: moments {:.6}); condition number {:.3e}; AIC {:.1}; BIC {:.1}\n",
        calibration.objective,
        calibration.moment_term,
        calibration.fiber_length_penalty,
        calibration.prior,
        calibration.objective_initial,
        calibration.condition_number,
        calibration.aic,
        calibration.bic
    ));
    for w in &warnings {
        out.push_str(&format!("warning: {w}\n"));
    }
    if let Some(cv) = &cross_validation {
        out.push_str(&format!(
            "\n{}-fold cross-validation over contiguous blocks of the calibration trials ({:.1} s): held-out moment term {:.6} (the fit's: {:.6})\n",
            cv.folds, cv.seconds, cv.moment_term, calibration.moment_term
        ));
        for f in &cv.fits {
            out.push_str(&format!(
                "  {:<28} {:<16} held-out RMSE {:>8.3} N·m  R² {:>7.3}\n",
                f.trial, f.dof, f.rmse, f.r_squared
            ));
        }
    }
    for t in trials.iter() {
        if let Some((count, flagged)) = t.cycles {
            out.push_str(&format!(
                "{}: {flagged} of {count} cycles flagged by [cycles] and left out of the objective\n",
                t.name
            ));
        }
    }
    out.push_str(&format!(
        "wrote {} and {}\n\n",
        dir.join("calibrated_subject.toml").display(),
        dir.join("calibration.json").display()
    ));
    let roles: BTreeMap<String, String> = config
        .trials
        .iter()
        .map(|t| {
            let role = if section.trials.contains(&t.name) {
                "calibration"
            } else {
                "validation"
            };
            (t.name.clone(), role.to_string())
        })
        .collect();
    let mut run = outcome(plan, driven, Some(&roles))?;
    out.push_str(&run.summary);
    run.summary = out;
    // Before the documents: the report reads calibration.json.
    run.files.push(("calibrated_subject.toml".into(), toml));
    run.files.push(("calibration.json".into(), text));
    crate::pipeline::add_plan_warnings(plan, &mut run);
    Ok(run)
}
