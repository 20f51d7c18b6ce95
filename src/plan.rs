//! A run's plan: a configuration checked against its data, with every input read once.
//!
//! Building the plan is where a run is refused: `myodyn check` builds it and prints it, and
//! `run` and `calibrate` build the same plan and then compute from it without reading an input
//! file again. So whatever `run` would reject, `check` rejects.

use crate::cycles::{no_cycle_warning, trial_cycles};
use crate::error::{Error, Result};
use crate::parameters::variables;
use crate::trial::{
    channels_for, condition_session, excitation_columns, inputs_of, load_subject, trial_inputs,
    unnormalised_envelopes, TrialEmg,
};
use myodyn_calibrate::{CalibrationSettings, Variable};
use myodyn_io::config::CalibrationSection;
use myodyn_io::config::{Config, Mode};
use myodyn_model::{Subject, TrialData};
use myodyn_optim::static_opt::AssistedWeights;
use myodyn_report::cycles::Cycle;
use std::path::{Path, PathBuf};

/// How a muscle's force depends on its activation in static and EMG-assisted optimisation
/// (Vilimek 2007's models and OpenSim's); `model = "..."` in the configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceModel {
    /// "fmax": F = F_max·a (Vilimek 2007, eq. 8).
    Fmax,
    /// "fmax_fl": F = F_max·f_L·a (eq. 9).
    FmaxFl,
    /// "hill": F = F_max·(a·f_L·f_V + f_P)·cos φ (eq. 5): the passive part is a constant of
    /// the frame.
    Hill,
    /// "opensim": F = F_max·f_L·f_V·cos φ·a, no passive force: OpenSim's Static Optimization.
    Opensim,
}

impl ForceModel {
    /// Every choice, as written in a configuration.
    pub const NAMES: [&'static str; 4] = ["fmax", "fmax_fl", "hill", "opensim"];

    /// The model a configuration names, or None.
    pub fn parse(name: &str) -> Option<ForceModel> {
        Some(match name {
            "fmax" => ForceModel::Fmax,
            "fmax_fl" => ForceModel::FmaxFl,
            "hill" => ForceModel::Hill,
            "opensim" => ForceModel::Opensim,
            _ => return None,
        })
    }

    /// The name a configuration uses for it.
    pub fn name(self) -> &'static str {
        match self {
            ForceModel::Fmax => "fmax",
            ForceModel::FmaxFl => "fmax_fl",
            ForceModel::Hill => "hill",
            ForceModel::Opensim => "opensim",
        }
    }
}

/// A static-optimisation criterion, as written in `[static_optimization] criterion`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CriterionChoice {
    /// Σ a^p (p = `activation_exponent`, 2 by default).
    ActivationSquared,
    /// Σ (F/PCSA)³ (Crowninshield and Brand 1981).
    StressCubed,
    /// min max a (with a small Σ a² tie-break).
    MinMaxActivation,
}

impl CriterionChoice {
    /// The criterion a configuration names, or None.
    pub fn parse(name: &str) -> Option<CriterionChoice> {
        Some(match name {
            "activation_squared" => CriterionChoice::ActivationSquared,
            "stress_cubed" => CriterionChoice::StressCubed,
            "min_max_activation" => CriterionChoice::MinMaxActivation,
            _ => return None,
        })
    }

    /// The name a configuration uses for it.
    pub fn name(self) -> &'static str {
        match self {
            CriterionChoice::ActivationSquared => "activation_squared",
            CriterionChoice::StressCubed => "stress_cubed",
            CriterionChoice::MinMaxActivation => "min_max_activation",
        }
    }
}

/// `[static_optimization]`, validated: the criteria × models to run.
#[derive(Debug, Clone)]
pub struct StaticOptimizationPlan {
    /// Every criterion to run, in the configuration's order.
    pub criteria: Vec<CriterionChoice>,
    /// Every muscle force model to run, in the configuration's order.
    pub models: Vec<ForceModel>,
    /// p of Σ a^p (≥ 1).
    pub activation_exponent: f64,
    /// Weight of Σ reserve² (per (N·m)²).
    pub reserve_weight: f64,
    /// Lower bound of every activation, in [0, 1).
    pub minimum_activation: f64,
    /// "On" above this fraction of the trial's peak, in (0, 1) (EMG and activation alike).
    pub emg_on_threshold: f64,
}

/// `[emg_assisted]`, validated.
#[derive(Debug, Clone, Copy)]
pub struct EmgAssistedPlan {
    /// The objective's weights.
    pub weights: AssistedWeights,
    /// The muscle force model.
    pub model: ForceModel,
}

/// `[calibration]`, validated against the subject.
#[derive(Debug, Clone)]
pub struct CalibrationPlan {
    /// The calibration stage's settings: `[calibration]` over the stage's defaults, checked.
    pub settings: CalibrationSettings,
    /// The nonlinear parameters, one per tuned number.
    pub variables: Vec<Variable>,
}

/// One trial of the plan, in the configuration's order.
#[derive(Debug, Clone)]
pub struct PlannedTrial {
    /// Its conditioned EMG (modes that use EMG).
    pub emg: Option<TrialEmg>,
    /// Geometry and inverse dynamics on its kinematics clock (modes with muscles).
    pub inputs: Option<TrialData>,
    /// Its cycles, with `[cycles]`.
    pub cycles: Option<Vec<Cycle>>,
    /// What matching the files' clocks left out, one sentence each (inverse-dynamics frames
    /// outside the range every file covers).
    pub warnings: Vec<String>,
}

/// What the plan is for: a run in the configuration's mode, or a calibration (which runs the
/// EMG-driven model whatever the mode).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// `myodyn run` or `myodyn check`.
    Run,
    /// `myodyn calibrate`.
    Calibrate,
}

/// A run, validated against its data: every input read and prepared once.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The configuration it was built from.
    pub config: Config,
    /// What it is for.
    pub purpose: Purpose,
    /// The subject (modes with muscles).
    pub subject: Option<Subject>,
    /// The trials, in the configuration's order.
    pub trials: Vec<PlannedTrial>,
    /// With `[static_optimization]` mode.
    pub static_optimization: Option<StaticOptimizationPlan>,
    /// With `[emg_assisted]` mode.
    pub emg_assisted: Option<EmgAssistedPlan>,
    /// With a `[calibration]` table.
    pub calibration: Option<CalibrationPlan>,
    /// What the readers tolerated in the input files (a header's wrong nColumns, a C3D's
    /// unnamed channels), one sentence each naming the file.
    pub notes: Vec<String>,
}

fn setting_error(config: &Config, key: &str, message: String) -> Error {
    Error::in_file(&config.source, message).with_location(format!("key {key}"))
}

fn static_optimization_plan(config: &Config) -> Result<StaticOptimizationPlan> {
    let section = config.static_optimization.clone().unwrap_or_default();
    let bad =
        |key: &str, m: String| setting_error(config, &format!("static_optimization.{key}"), m);
    if !(section.reserve_weight.is_finite() && section.reserve_weight > 0.0) {
        return Err(bad(
            "reserve_weight",
            format!(
                "reserve_weight = {} must be positive",
                section.reserve_weight
            ),
        ));
    }
    if !(section.activation_exponent.is_finite() && section.activation_exponent >= 1.0) {
        return Err(bad(
            "activation_exponent",
            format!(
                "activation_exponent = {} must be ≥ 1 (Σ a^p is convex only then)",
                section.activation_exponent
            ),
        ));
    }
    if !(0.0..1.0).contains(&section.minimum_activation) {
        return Err(bad(
            "minimum_activation",
            format!(
                "minimum_activation = {} must be in [0, 1)",
                section.minimum_activation
            ),
        ));
    }
    if !(section.emg_on_threshold > 0.0 && section.emg_on_threshold < 1.0) {
        return Err(bad(
            "emg_on_threshold",
            format!(
                "emg_on_threshold = {} must be in (0, 1): a fraction of each signal's range above its minimum",
                section.emg_on_threshold
            ),
        ));
    }
    let criteria = section
        .criterion
        .names()
        .iter()
        .map(|c| {
            CriterionChoice::parse(c).ok_or_else(|| {
                bad(
                    "criterion",
                    format!("criterion '{c}': expected activation_squared, stress_cubed or min_max_activation"),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let models = section
        .model
        .names()
        .iter()
        .map(|m| {
            ForceModel::parse(m).ok_or_else(|| {
                bad(
                    "model",
                    format!("model '{m}': expected {}", ForceModel::NAMES.join(", ")),
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if criteria.is_empty() || models.is_empty() {
        return Err(bad(
            if criteria.is_empty() {
                "criterion"
            } else {
                "model"
            },
            "an empty list: give at least one name".into(),
        ));
    }
    Ok(StaticOptimizationPlan {
        criteria,
        models,
        activation_exponent: section.activation_exponent,
        reserve_weight: section.reserve_weight,
        minimum_activation: section.minimum_activation,
        emg_on_threshold: section.emg_on_threshold,
    })
}

fn emg_assisted_plan(config: &Config) -> Result<EmgAssistedPlan> {
    let section = config
        .emg_assisted
        .clone()
        .unwrap_or(myodyn_io::config::EmgAssistedSection {
            moment_weight: 1.0,
            emg_weight: 1.0,
            activation_weight: 0.01,
            model: "opensim".into(),
        });
    for (key, w) in [
        ("moment_weight", section.moment_weight),
        ("emg_weight", section.emg_weight),
        ("activation_weight", section.activation_weight),
    ] {
        if !(w.is_finite() && w >= 0.0) {
            return Err(setting_error(
                config,
                &format!("emg_assisted.{key}"),
                format!("{key} = {w} must be a finite number ≥ 0"),
            ));
        }
    }
    let model = ForceModel::parse(&section.model).ok_or_else(|| {
        setting_error(
            config,
            "emg_assisted.model",
            format!(
                "model '{}': expected {}",
                section.model,
                ForceModel::NAMES.join(", ")
            ),
        )
    })?;
    Ok(EmgAssistedPlan {
        weights: AssistedWeights {
            moment: section.moment_weight,
            emg: section.emg_weight,
            activation: section.activation_weight,
        },
        model,
    })
}

/// The calibration stage's settings: each `[calibration]` key, or the stage's default.
pub fn calibration_settings(section: &CalibrationSection) -> CalibrationSettings {
    let d = CalibrationSettings::default();
    CalibrationSettings {
        strength_gain_bounds: section
            .strength_gain_bounds
            .unwrap_or(d.strength_gain_bounds),
        fiber_length_range: section.fiber_length_range.unwrap_or(d.fiber_length_range),
        fiber_length_penalty: section
            .fiber_length_penalty
            .unwrap_or(d.fiber_length_penalty),
        prior_weight: section.prior_weight.unwrap_or(d.prior_weight),
        seed: section.seed.unwrap_or(d.seed),
        population: section.population.or(d.population),
        generations: section.generations.unwrap_or(d.generations),
        correlation_threshold: section
            .correlation_threshold
            .unwrap_or(d.correlation_threshold),
        relative_ci_threshold: section
            .relative_ci_threshold
            .unwrap_or(d.relative_ci_threshold),
        polish: section.polish.unwrap_or(d.polish),
    }
}

fn calibration_plan(config: &Config, subject: &Subject) -> Result<Option<CalibrationPlan>> {
    let Some(section) = &config.calibration else {
        return Ok(None);
    };
    if section.trials.is_empty() {
        return Err(setting_error(
            config,
            "calibration.trials",
            "calibration.trials is empty: name the trials to calibrate on".into(),
        ));
    }
    let settings = calibration_settings(section);
    let [low, high] = settings.strength_gain_bounds;
    if !(low.is_finite() && high.is_finite() && low > 0.0 && low < high) {
        return Err(setting_error(
            config,
            "calibration.strength_gain_bounds",
            format!(
                "strength_gain_bounds = [{low}, {high}]: expected 0 < lower < upper, both finite"
            ),
        ));
    }
    let [a, b] = settings.fiber_length_range;
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(setting_error(
            config,
            "calibration.fiber_length_range",
            format!("fiber_length_range = [{a}, {b}]: expected two finite numbers, lower < upper"),
        ));
    }
    for (key, value) in [
        ("fiber_length_penalty", settings.fiber_length_penalty),
        ("prior_weight", settings.prior_weight),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(setting_error(
                config,
                &format!("calibration.{key}"),
                format!("{key} = {value} must be a finite number ≥ 0"),
            ));
        }
    }
    for (key, value) in [
        ("correlation_threshold", settings.correlation_threshold),
        ("relative_ci_threshold", settings.relative_ci_threshold),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(setting_error(
                config,
                &format!("calibration.{key}"),
                format!("{key} = {value} must be a positive number"),
            ));
        }
    }
    if let Some(folds) = section.cross_validation_folds {
        if !(2..=20).contains(&folds) {
            return Err(setting_error(
                config,
                "calibration.cross_validation_folds",
                format!("cross_validation_folds = {folds}: expected 2 to 20 folds (each fold is one more calibration)"),
            ));
        }
    }
    Ok(Some(CalibrationPlan {
        variables: variables(config, subject, section)?,
        settings,
    }))
}

/// Longest plausible fibre, in optimal fibre lengths: active force is gone by 1.8 and passive
/// curves are calibrated to about 1.6; beyond 3, the lengths or the muscle's parameters are
/// wrong (a zero tendon slack length, millimetres for metres).
const MAX_NORMALIZED_FIBER_LENGTH: f64 = 3.0;

/// Muscle-tendon lengths and muscle parameters that cannot belong together: with an
/// inextensible tendon (the longest the fibre can be), the fibre would be longer than
/// [`MAX_NORMALIZED_FIBER_LENGTH`] optimal lengths.
fn plausible_fibres(
    subject: &Subject,
    inputs: &TrialData,
    trial: &str,
    config: &Config,
) -> Result<()> {
    for (m, lengths) in subject.muscles.iter().zip(&inputs.lengths) {
        let p = &m.unit.parameters;
        let thickness = p.optimal_fiber_length * p.pennation_angle_at_optimal.sin();
        let (frame, longest) = lengths
            .iter()
            .enumerate()
            .map(|(f, l)| {
                let along = (l - p.tendon_slack_length).max(0.0);
                (
                    f,
                    (along * along + thickness * thickness).sqrt() / p.optimal_fiber_length,
                )
            })
            .fold((0, 0.0f64), |a, b| if b.1 > a.1 { b } else { a });
        if longest.is_nan() || longest > MAX_NORMALIZED_FIBER_LENGTH {
            return Err(Error::in_file(
                &config.source,
                format!(
                    "muscle '{}', trial '{trial}': at t = {} s its muscle-tendon length {:.4} m with tendon_slack_length {} m and optimal_fiber_length {} m makes fibres {longest:.2} optimal lengths long (at most {MAX_NORMALIZED_FIBER_LENGTH}): check the subject's lengths (m) against the geometry",
                    m.name(),
                    inputs.times[frame],
                    lengths[frame],
                    p.tendon_slack_length,
                    p.optimal_fiber_length
                ),
            ));
        }
    }
    Ok(())
}

/// How far inverse-dynamics moments may exceed what the subject's muscles produce about a
/// degree of freedom at full activation and optimal length (Σ max_isometric_force × |moment
/// arm|, flexors and extensors) before they are refused. The shipped trials peak at 0.05
/// (arm26's shoulder) to 1.35 (running's ankle) of it; moments in N·mm are 1000× theirs.
const MAX_MOMENT_OVER_CAPACITY: f64 = 20.0;

/// Inverse dynamics that no muscle of the subject could balance: a dof whose moment peaks
/// beyond [`MAX_MOMENT_OVER_CAPACITY`] times its muscles' largest capacity over the trial.
fn plausible_moments(
    subject: &Subject,
    inputs: &TrialData,
    trial: &myodyn_io::config::TrialSection,
    config: &Config,
) -> Result<()> {
    for (j, dof) in inputs.dofs.iter().enumerate() {
        let capacity = (0..inputs.times.len())
            .map(|f| {
                subject
                    .muscles
                    .iter()
                    .zip(&inputs.moment_arms[j])
                    .map(|(m, arms)| m.unit.parameters.max_isometric_force * arms[f].abs())
                    .sum::<f64>()
            })
            .fold(0.0f64, f64::max);
        let (frame, peak) = inputs.inverse_dynamics[j]
            .iter()
            .enumerate()
            .map(|(f, v)| (f, v.abs()))
            .fold((0, 0.0f64), |a, b| if b.1 > a.1 { b } else { a });
        if capacity > 0.0 && peak > MAX_MOMENT_OVER_CAPACITY * capacity {
            let file = trial
                .inverse_dynamics
                .as_deref()
                .unwrap_or(config.source.as_path());
            let column = trial.dofs.get(dof).map(String::as_str).unwrap_or(dof);
            return Err(Error::in_file(
                file,
                format!(
                    "column '{column}' (dof {dof}, trial '{}') reaches {peak:.4e} N·m at t = {} s, {:.0} times the most the subject's muscles produce about it at full activation ({capacity:.1} N·m = Σ max_isometric_force × |moment arm|): moments must be in N·m (N·mm?), for a model of the subject's size, and the subject needs the muscles that produce them",
                    trial.name,
                    inputs.times[frame],
                    peak / capacity
                ),
            ));
        }
    }
    Ok(())
}

/// Every input a run reads exists, or the error says which myodyn command writes it: the
/// configuration's own `[simulation]`, another configuration beside it whose `[simulation]`
/// trials or `[output] dir` hold the file, or the command that writes a file of that name.
fn inputs_exist(config: &Config) -> Result<()> {
    let subject = config
        .subject
        .iter()
        .map(|s| (&s.file, "the [subject] file".to_string()));
    let trials = config.trials.iter().flat_map(|t| {
        t.emg_file
            .iter()
            .chain(&t.mvc)
            .chain(&t.kinematics)
            .chain(&t.inverse_dynamics)
            .chain(&t.muscle_tendon_lengths)
            .chain(&t.muscle_tendon_velocities)
            .chain(t.moment_arms.values())
            .map(|f| (f, format!("trial '{}'", t.name)))
    });
    for (file, what) in subject.chain(trials) {
        if !file.exists() {
            let hint = if config.simulation.is_some() && !what.starts_with("the [subject]") {
                format!(
                    ": this configuration has a [simulation], and `myodyn simulate {} -o DIR` writes its trials — run it first, with DIR the folder the [[trial]] paths point into",
                    config.source.display()
                )
            } else {
                writer_of(config, file)
            };
            return Err(Error::in_file(
                file,
                format!("file does not exist ({what}){hint}"),
            ));
        }
    }
    Ok(())
}

/// Which myodyn command writes `missing` (a file an input names), or "" when none is known.
fn writer_of(config: &Config, missing: &Path) -> String {
    let name = missing.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let beside = config
        .source
        .parent()
        .and_then(|dir| std::fs::read_dir(dir).ok())
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && *p != config.source);
    let mut siblings: Vec<PathBuf> = beside.collect();
    siblings.sort();
    for other in siblings {
        let Ok(other_config) = Config::load(&other) else {
            continue;
        };
        let reads_it = other_config.trials.iter().any(|t| {
            t.emg_file.as_deref() == Some(missing)
                || t.mvc.iter().any(|m| m == missing)
                || t.kinematics.as_deref() == Some(missing)
                || t.inverse_dynamics.as_deref() == Some(missing)
        });
        if other_config.simulation.is_some() && reads_it {
            return format!(
                ": `myodyn simulate {} -o {}` writes it (that configuration's [simulation] trials are read from there) — run it first",
                other.display(),
                missing
                    .parent()
                    .and_then(Path::parent)
                    .unwrap_or(Path::new("DIR"))
                    .display()
            );
        }
        if missing.starts_with(&other_config.output.dir) {
            let command = if name == "calibrated_subject.toml" || name == "calibration.json" {
                "calibrate"
            } else {
                "run"
            };
            return format!(
                ": `myodyn {command} {}` writes it (its [output] dir is {}) — run it first",
                other.display(),
                other_config.output.dir.display()
            );
        }
    }
    match name {
        "emg.sto" | "mvc.sto" | "kinematics.mot" | "inverse_dynamics.sto" => {
            ": a file of this name is what `myodyn simulate CONFIG -o DIR` writes into DIR/TRIAL/ — run it first".into()
        }
        "calibrated_subject.toml" => {
            ": `myodyn calibrate CONFIG` writes calibrated_subject.toml into the configuration's [output] dir — run it first".into()
        }
        _ => String::new(),
    }
}

/// Static optimisation's EMG, to compare activations with (per trial, `None` without EMG):
/// every trial has an `emg` file or none has; the subject's channels are conditioned by the
/// `[emg]` chain as in an EMG-driven run.
fn comparison_emg(config: &Config, subject: &Subject) -> Result<Vec<Option<TrialEmg>>> {
    let with_emg = config
        .trials
        .iter()
        .filter(|t| t.emg_file.is_some())
        .count();
    if with_emg == 0 {
        return Ok(vec![None; config.trials.len()]);
    }
    if with_emg < config.trials.len() {
        let without: Vec<&str> = config
            .trials
            .iter()
            .filter(|t| t.emg_file.is_none())
            .map(|t| t.name.as_str())
            .collect();
        return Err(Error::in_file(
            &config.source,
            format!(
                "static optimisation compares activations with EMG when every trial has an emg file: trial(s) {} have none (give them one, or leave emg out of every trial)",
                without.join(", ")
            ),
        ));
    }
    let channels = channels_for(config, subject);
    if channels.is_empty() {
        return Err(Error::in_file(
            &config.source,
            "the trials have emg files, but no muscle of the subject names an EMG channel to compare with",
        ));
    }
    Ok(condition_session(config, Some(&channels))?
        .into_iter()
        .map(Some)
        .collect())
}

/// The trials with their EMG conditioned and, given a subject, their geometry and cycles.
fn emg_trials(
    config: &Config,
    subject: Option<&Subject>,
    driven: bool,
) -> Result<Vec<PlannedTrial>> {
    let channels = subject.map(|s| channels_for(config, s));
    let session = condition_session(config, channels.as_deref())?;
    // Each trial's kinematics, inverse dynamics and checks in parallel; the first error in
    // the configuration's order is the one raised.
    use rayon::prelude::*;
    let planned: Vec<Result<PlannedTrial>> = config
        .trials
        .par_iter()
        .zip(session)
        .map(|(trial, emg)| {
            let Some(subject) = subject else {
                return Ok(PlannedTrial {
                    emg: Some(emg),
                    inputs: None,
                    cycles: None,
                    warnings: Vec::new(),
                });
            };
            emg.envelopes
                .uniform_rate(crate::emg_stage::RATE_TOLERANCE)
                .map_err(|e| e.with_path(&emg.file))?;
            if driven {
                // Every muscle must be driven by channels the file has.
                excitation_columns(subject, &emg.envelopes).map_err(|e| e.with_path(&emg.file))?;
            }
            let (inputs, mut warnings) = trial_inputs(trial, subject, &emg.envelopes, config)?;
            warnings.extend(unnormalised_envelopes(config, subject, &trial.name, &emg)?);
            plausible_fibres(subject, &inputs, &trial.name, config)?;
            plausible_moments(subject, &inputs, trial, config)?;
            let duration = emg.envelopes.time()[emg.envelopes.n_rows() - 1] - emg.envelopes.time()[0];
            for m in &subject.muscles {
                if m.activation.delay_s >= duration {
                    return Err(Error::in_file(
                        &config.source,
                        format!(
                            "muscle '{}': delay_s = {} s is not shorter than trial '{}''s EMG ({duration} s)",
                            m.name(),
                            m.activation.delay_s,
                            trial.name
                        ),
                    ));
                }
            }
            let cycles = trial_cycles(config, trial, &inputs)?;
            warnings.extend(no_cycle_warning(config, trial, cycles.as_deref()));
            Ok(PlannedTrial {
                emg: Some(emg),
                inputs: Some(inputs),
                cycles,
                warnings,
            })
        })
        .collect();
    planned.into_iter().collect()
}

impl Plan {
    /// Validate `config` against its data and read every input: the plan a run computes from.
    pub fn build(config: Config, purpose: Purpose) -> Result<Plan> {
        // Trials that share a file (an MVC trial, two windows of one recording) parse it once.
        let _scope = myodyn_io::read_scope();
        let mode = match purpose {
            Purpose::Calibrate => {
                if config.calibration.is_none() {
                    return Err(Error::in_file(
                        &config.source,
                        "myodyn calibrate needs a [calibration] table with trials = [...] (docs/calibration.md)",
                    ));
                }
                Mode::EmgDriven
            }
            Purpose::Run => config.run.mode,
        };
        inputs_exist(&config)?;
        let needs_subject = mode != Mode::Emg || config.calibration.is_some();
        let subject = if needs_subject {
            Some(load_subject(&config)?)
        } else {
            None
        };
        let mut static_optimization = None;
        let mut emg_assisted = None;
        let trials = match mode {
            Mode::Emg => emg_trials(&config, None, false)?,
            Mode::EmgDriven => emg_trials(&config, subject.as_ref(), true)?,
            Mode::EmgAssisted => {
                emg_assisted = Some(emg_assisted_plan(&config)?);
                emg_trials(&config, subject.as_ref(), false)?
            }
            Mode::StaticOptimization => {
                static_optimization = Some(static_optimization_plan(&config)?);
                let subject = subject.as_ref().expect("loaded for this mode");
                let session = comparison_emg(&config, subject)?;
                config
                    .trials
                    .iter()
                    .zip(session)
                    .map(|(trial, emg)| {
                        let (inputs, mut warnings) = inputs_of(&config, subject, trial)?;
                        plausible_fibres(subject, &inputs, &trial.name, &config)?;
                        plausible_moments(subject, &inputs, trial, &config)?;
                        let cycles = trial_cycles(&config, trial, &inputs)?;
                        warnings.extend(no_cycle_warning(&config, trial, cycles.as_deref()));
                        Ok(PlannedTrial {
                            emg,
                            inputs: Some(inputs),
                            cycles,
                            warnings,
                        })
                    })
                    .collect::<Result<_>>()?
            }
        };
        let calibration = match &subject {
            Some(subject) => calibration_plan(&config, subject)?,
            None => None,
        };
        let notes = myodyn_io::notes_of(&config.input_files());
        Ok(Plan {
            config,
            purpose,
            subject,
            trials,
            static_optimization,
            emg_assisted,
            calibration,
            notes,
        })
    }

    /// The mode the plan runs (EMG-driven for a calibration).
    pub fn mode(&self) -> Mode {
        match self.purpose {
            Purpose::Calibrate => Mode::EmgDriven,
            Purpose::Run => self.config.run.mode,
        }
    }

    /// The subject; only for plans of modes with muscles.
    pub fn subject(&self) -> Result<&Subject> {
        self.subject
            .as_ref()
            .ok_or_else(|| Error::in_file(&self.config.source, "this run has no [subject] table"))
    }

    /// A trial's conditioned EMG.
    pub fn emg(&self, trial: usize) -> &TrialEmg {
        self.trials[trial]
            .emg
            .as_ref()
            .expect("the plan conditions the EMG of every trial of a mode that uses it")
    }

    /// A trial's inputs on its kinematics clock.
    pub fn inputs(&self, trial: usize) -> &TrialData {
        self.trials[trial]
            .inputs
            .as_ref()
            .expect("the plan reads the geometry of every trial of a mode with muscles")
    }

    /// What `myodyn check` prints: the plan, trial by trial.
    pub fn summary(&self) -> String {
        let config = &self.config;
        let mut out = format!(
            "{}: mode {}, {} trial(s)\n",
            config.source.display(),
            self.mode().name(),
            config.trials.len()
        );
        if let Some(s) = &self.subject {
            out.push_str(&format!(
                "  subject '{}': {} muscles, dofs {}\n",
                s.name,
                s.muscles.len(),
                s.dofs.join(", ")
            ));
        }
        for note in &self.notes {
            out.push_str(&format!("  note: {note}\n"));
        }
        for (trial, planned) in config.trials.iter().zip(&self.trials) {
            out.push_str(&format!("  trial {}:\n", trial.name));
            if let Some(emg) = &planned.emg {
                let e = &emg.envelopes;
                out.push_str(&format!(
                    "    EMG {}: {} channel(s) at {:.6} Hz over [{:.4}, {:.4}] s; window [{:.4}, {:.4}] s\n",
                    emg.file.display(),
                    e.n_columns(),
                    emg.sampling_rate,
                    e.time()[0],
                    e.time()[e.n_rows() - 1],
                    emg.window.0,
                    emg.window.1
                ));
                out.push_str(&format!("    channels: {}\n", e.labels().join(", ")));
                for mvc in &trial.mvc {
                    out.push_str(&format!("    MVC {}\n", mvc.display()));
                }
            }
            if let Some(inputs) = &planned.inputs {
                out.push_str(&format!(
                    "    {} frames in [{:.4}, {:.4}] s compared on {}\n",
                    inputs.times.len(),
                    inputs.times[0],
                    inputs.times[inputs.times.len() - 1],
                    inputs.dofs.join(", ")
                ));
            }
            if let Some(cycles) = &planned.cycles {
                // How many each rule flagged, in the order the rules apply.
                let by_rule: Vec<String> = ["duration", "swing_moment", "outlier"]
                    .iter()
                    .filter_map(|rule| {
                        let n = cycles
                            .iter()
                            .filter(|c| crate::output::reason(c) == *rule)
                            .count();
                        (n > 0).then(|| format!("{n} {rule}"))
                    })
                    .collect();
                out.push_str(&format!(
                    "    {} cycles, {} flagged by [cycles]{}\n",
                    cycles.len(),
                    cycles.iter().filter(|c| c.flag.is_some()).count(),
                    if by_rule.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", by_rule.join(", "))
                    }
                ));
            }
            for w in &planned.warnings {
                out.push_str(&format!("    warning: {w}\n"));
            }
        }
        if let Some(so) = &self.static_optimization {
            out.push_str(&format!(
                "  static optimisation: criteria {}; models {}\n",
                so.criteria
                    .iter()
                    .map(|c| c.name())
                    .collect::<Vec<_>>()
                    .join(", "),
                so.models
                    .iter()
                    .map(|m| m.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        if let Some(c) = &self.calibration {
            out.push_str(&format!(
                "  calibration: strength gains in [{}, {}]{}\n",
                c.settings.strength_gain_bounds[0],
                c.settings.strength_gain_bounds[1],
                c.variables
                    .iter()
                    .map(|v| format!("; {} in [{}, {}]", v.label, v.lower, v.upper))
                    .collect::<String>()
            ));
        }
        out.push_str("configuration and data are consistent\n");
        out
    }
}
