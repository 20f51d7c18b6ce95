//! Dispatch: a configuration's plan to the mode that runs it.

use crate::error::Result;
use crate::output::{Outcome, Provenance};
use crate::plan::{Plan, Purpose};
use myodyn_io::config::{Config, Mode};

/// Run a configuration; returns the text summary that `myodyn run` prints.
pub fn run(config: &Config) -> Result<String> {
    run_plan(&Plan::build(config.clone(), Purpose::Run)?)
}

/// Run a plan built for [`Purpose::Run`]: compute everything, then write the run folder.
pub fn run_plan(plan: &Plan) -> Result<String> {
    write(plan, compute(plan)?, "run")
}

/// Compute a plan built for [`Purpose::Run`] in its mode, writing nothing.
pub fn compute(plan: &Plan) -> Result<Outcome> {
    match plan.config.run.mode {
        Mode::Emg => crate::modes::emg::compute(plan),
        Mode::EmgDriven => crate::modes::driven::compute(plan),
        Mode::StaticOptimization => crate::modes::static_opt::compute(plan),
        Mode::EmgAssisted => crate::modes::static_opt::compute_assisted(plan),
    }
}

/// Write an outcome as the plan's output folder (replacing it whole); returns the summary to
/// print. `command` ("run", "calibrate") goes into the folder's run.json.
pub fn write(plan: &Plan, mut outcome: Outcome, command: &'static str) -> Result<String> {
    let config = &plan.config;
    let mut inputs: Vec<std::path::PathBuf> =
        config.subject.iter().map(|s| s.file.clone()).collect();
    for t in &config.trials {
        inputs.extend(t.emg_file.iter().cloned());
        inputs.extend(t.mvc.iter().cloned());
        inputs.extend(t.inverse_dynamics.iter().cloned());
        inputs.extend(t.muscle_tendon_lengths.iter().cloned());
        inputs.extend(t.muscle_tendon_velocities.iter().cloned());
        inputs.extend(t.moment_arms.values().cloned());
        inputs.extend(t.kinematics.iter().cloned());
    }
    inputs.sort();
    inputs.dedup();
    let provenance = Provenance {
        command,
        config: config.source.clone(),
        inputs,
    };
    // The subject's notes (what an import could not reproduce) go into every metrics.json, so
    // that the report shows them.
    let notes: Vec<String> = plan
        .subject
        .iter()
        .flat_map(|s| &s.muscles)
        .filter_map(|m| {
            m.note
                .as_ref()
                .map(|n| format!("muscle '{}': {n}", m.name()))
        })
        .collect();
    if !notes.is_empty() {
        for (file, document) in outcome.documents.iter_mut() {
            if file.file_name().is_some_and(|n| n == "metrics.json") {
                if let Some(object) = document.as_object_mut() {
                    object.insert("model_notes".into(), serde_json::json!(notes));
                }
            }
        }
    }
    crate::output::write(
        &config.output.dir,
        config.output.format,
        &outcome,
        &provenance,
    )
}

/// Calibrate a configuration (`myodyn calibrate`); returns the text summary it prints.
pub fn calibrate(config: &Config) -> Result<String> {
    let plan = Plan::build(config.clone(), Purpose::Calibrate)?;
    write(
        &plan,
        crate::modes::calibrate::calibrate(&plan)?,
        "calibrate",
    )
}

/// `myodyn check`: build the plan that `run` would build, and print it.
pub fn check(config: &Config) -> Result<String> {
    Ok(Plan::build(config.clone(), Purpose::Run)?.summary())
}
