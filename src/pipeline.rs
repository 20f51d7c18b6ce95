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
    let mut outcome = match plan.config.run.mode {
        Mode::Emg => crate::modes::emg::compute(plan),
        Mode::EmgDriven => crate::modes::driven::compute(plan),
        Mode::StaticOptimization => crate::modes::static_opt::compute(plan),
        Mode::EmgAssisted => crate::modes::static_opt::compute_assisted(plan),
    }?;
    add_plan_warnings(plan, &mut outcome);
    Ok(outcome)
}

/// What building the plan left out (frames no other file covers) goes, per trial, into the
/// "warnings" of every metrics.json and onto the terminal; what the readers tolerated in the
/// input files (the plan's notes) onto the terminal.
pub fn add_plan_warnings(plan: &Plan, outcome: &mut Outcome) {
    let mut printed = false;
    for note in &plan.notes {
        outcome.summary.push_str(&format!(
            "{}note: {note}\n",
            if printed { "" } else { "\n" }
        ));
        printed = true;
    }
    for (trial, planned) in plan.config.trials.iter().zip(&plan.trials) {
        if planned.warnings.is_empty() {
            continue;
        }
        for (file, document) in outcome.documents.iter_mut() {
            if file.file_name().is_none_or(|n| n != "metrics.json") {
                continue;
            }
            for t in document["trials"].as_array_mut().into_iter().flatten() {
                if t["trial"] != trial.name.as_str() {
                    continue;
                }
                let mut list: Vec<serde_json::Value> =
                    t["warnings"].as_array().cloned().unwrap_or_default();
                list.extend(planned.warnings.iter().map(|w| serde_json::json!(w)));
                t["warnings"] = serde_json::Value::Array(list);
            }
        }
        for w in &planned.warnings {
            outcome.summary.push_str(&format!(
                "{}warning: {w}\n",
                if printed { "" } else { "\n" }
            ));
            printed = true;
        }
    }
}

/// Write an outcome as the plan's output folder (replacing it whole); returns the summary to
/// print. `command` ("run", "calibrate") goes into the folder's run.json.
pub fn write(plan: &Plan, mut outcome: Outcome, command: &'static str) -> Result<String> {
    let config = &plan.config;
    let inputs = config.input_files();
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
    let settings = run_settings(plan);
    for (file, document) in outcome.documents.iter_mut() {
        if file
            .file_name()
            .is_some_and(|n| n == "metrics.json" || n == "emg_summary.json")
        {
            if let Some(object) = document.as_object_mut() {
                object.insert(
                    "settings".into(),
                    settings
                        .iter()
                        .map(|(k, v)| serde_json::json!({"setting": k, "value": v}))
                        .collect(),
                );
            }
        }
    }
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

/// `CamelCase` of an enum's Debug name as the configuration's `snake_case`.
fn snake(debug: impl std::fmt::Debug) -> String {
    snake_text(&format!("{debug:?}"))
}

fn snake_text(text: &str) -> String {
    let mut out = String::new();
    for (i, c) in text.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            out.push('_');
        }
        out.extend(c.to_lowercase());
    }
    out
}

/// "a ×3, b ×1": how often each value occurs, in order of first occurrence.
fn counted(values: impl Iterator<Item = String>) -> String {
    let mut seen: Vec<(String, usize)> = Vec::new();
    for v in values {
        match seen.iter_mut().find(|(k, _)| *k == v) {
            Some((_, n)) => *n += 1,
            None => seen.push((v, 1)),
        }
    }
    seen.iter()
        .map(|(k, n)| format!("{k} ×{n}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The settings a run was made with, as (setting, value) lines for metrics.json and the
/// report: the mode, the EMG chain, the subject's muscle models, geometry smoothing, the
/// optimisation and the cycle rules.
pub fn run_settings(plan: &Plan) -> Vec<(String, String)> {
    let c = &plan.config;
    let mut out: Vec<(String, String)> = vec![("mode".into(), snake(c.run.mode))];
    let e = &c.emg;
    if c.trials.iter().any(|t| t.emg_file.is_some()) {
        out.push(("EMG input".into(), snake(e.input)));
        if e.input == myodyn_io::config::EmgInput::Raw {
            out.push((
                "EMG chain".into(),
                format!(
                    "offset {}, band-pass {} (butter order {}), notch {}, envelope {}",
                    snake(e.offset),
                    if e.band_hz.is_empty() {
                        "none".to_string()
                    } else {
                        format!("{:?} Hz", e.band_hz)
                    },
                    e.order,
                    e.notch_hz.map_or("none".into(), |f| format!("{f} Hz")),
                    match e.envelope {
                        myodyn_io::config::Envelope::Rms => format!("RMS {} s", e.rms_window_s),
                        _ => format!("low-pass {} Hz (order {})", e.lowpass_hz, e.lowpass_order),
                    }
                ),
            ));
            out.push(("EMG artefacts".into(), snake(e.artefacts)));
        }
        out.push(("EMG normalisation".into(), snake(e.normalisation)));
        out.push(("EMG baseline".into(), snake(e.baseline)));
    }
    if let Some(subject) = &plan.subject {
        out.push((
            "subject".into(),
            format!("{}, {} muscles", subject.name, subject.muscles.len()),
        ));
        out.push((
            "curve families".into(),
            counted(
                subject
                    .muscles
                    .iter()
                    .map(|m| m.unit.parameters.curves.family_name().to_string()),
            ),
        ));
        let optimised = matches!(
            c.run.mode,
            myodyn_io::config::Mode::StaticOptimization | myodyn_io::config::Mode::EmgAssisted
        );
        out.push((
            "tendons".into(),
            if optimised {
                "rigid (static and EMG-assisted optimisation take every tendon as rigid)".into()
            } else {
                counted(
                    subject
                        .muscles
                        .iter()
                        .map(|m| snake(m.unit.parameters.tendon)),
                )
            },
        ));
        out.push((
            "activation".into(),
            counted(subject.muscles.iter().map(|m| {
                let d = format!("{:?}", m.activation.dynamics);
                snake_text(d.split([' ', '{', '(']).next().unwrap_or(""))
            })),
        ));
    }
    if let Some(so) = &c.static_optimization {
        out.push((
            "static optimisation".into(),
            format!(
                "criteria {}, force models {}, exponent {}, reserve weight {}, minimum activation {}",
                so.criterion.names().join(", "),
                so.model.names().join(", "),
                so.activation_exponent,
                so.reserve_weight,
                so.minimum_activation
            ),
        ));
    }
    if let Some(a) = &c.emg_assisted {
        out.push(("EMG-assisted weights".into(), format!("{a:?}")));
    }
    let g = &c.geometry;
    for (key, value) in [
        ("velocity low-pass", g.velocity_lowpass_hz),
        ("length low-pass", g.length_lowpass_hz),
        ("coordinate low-pass", g.coordinate_lowpass_hz),
    ] {
        if let Some(f) = value {
            out.push((key.into(), format!("{f} Hz")));
        }
    }
    if let Some(cy) = &c.cycles {
        let mut rule = format!(
            "segmented on {} ({}), outlier ratio {}",
            cy.signal,
            snake(cy.crossing),
            cy.outlier_ratio
        );
        if let (Some(dof), Some(limit)) = (&cy.swing_moment_dof, cy.swing_moment_limit_nm) {
            rule.push_str(&format!(", swing rule on {dof} at {limit} N·m"));
            if cy.swing_moment_leaves_out == myodyn_io::config::SwingLeavesOut::Swing {
                rule.push_str(" (leaving out the swing frames only)");
            }
        }
        out.push(("cycles".into(), rule));
    }
    out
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
