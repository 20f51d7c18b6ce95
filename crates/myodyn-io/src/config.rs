//! The run configuration: one TOML file per run. Every table rejects unknown keys, so a typo
//! is an error naming the key and the file, never a silent default. Every path is relative to
//! the configuration file. Each key is documented in `docs/configuration.md`.

use crate::error::{Error, Result};
use myodyn_emg::defaults as emg_defaults;
use myodyn_report::cycles::defaults as cycle_defaults;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// A run configuration: one TOML file (docs/configuration.md), its paths resolved.
pub struct Config {
    #[serde(default)]
    /// `[run]`: the run's name and mode.
    pub run: RunSection,
    #[serde(default)]
    /// `[subject]`: the subject file (modes with muscles).
    pub subject: Option<SubjectSection>,
    #[serde(default)]
    /// `[emg]`: how EMG is conditioned.
    pub emg: EmgSection,
    #[serde(default)]
    /// `[geometry]`: smoothing of kinematics-derived quantities.
    pub geometry: GeometrySection,
    /// Cycle segmentation and plausibility of the inverse dynamics (cyclic trials).
    #[serde(default)]
    pub cycles: Option<CyclesSection>,
    #[serde(default)]
    /// A reserved table: refused with a message (activation is set per muscle).
    pub activation: Option<ActivationSection>,
    #[serde(default)]
    /// A reserved table: refused with a message (families are set per muscle).
    pub muscle: Option<MuscleSection>,
    #[serde(default, rename = "trial")]
    /// `[[trial]]`: the trials, in order.
    pub trials: Vec<TrialSection>,
    #[serde(default)]
    /// `[calibration]`: what `myodyn calibrate` tunes.
    pub calibration: Option<CalibrationSection>,
    /// Mode static_optimization: criterion, muscle force model, reserves.
    #[serde(default)]
    pub static_optimization: Option<StaticOptimizationSection>,
    /// Mode emg_assisted: the weights of the objective.
    #[serde(default)]
    pub emg_assisted: Option<EmgAssistedSection>,
    /// Only for `myodyn simulate`: the synthetic dataset to generate.
    #[serde(default)]
    pub simulation: Option<SimulationSection>,
    /// `[output]`: where and how results are written.
    pub output: OutputSection,
    /// Folder of the configuration file; every relative path was resolved against it.
    #[serde(skip)]
    pub base_dir: PathBuf,
    #[serde(skip)]
    /// The configuration file itself.
    pub source: PathBuf,
}

/// What a run does.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Condition the EMG of every trial and write envelopes and signal quality.
    #[default]
    Emg,
    /// EMG → activation → muscle forces → joint moments, compared with inverse dynamics.
    EmgDriven,
    /// Activations chosen by a criterion under the inverse-dynamics moment constraint.
    StaticOptimization,
    /// Close to the EMG while enforcing the inverse-dynamics moments.
    EmgAssisted,
}

impl Mode {
    /// The mode's name as a configuration writes it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Emg => "emg",
            Mode::EmgDriven => "emg_driven",
            Mode::StaticOptimization => "static_optimization",
            Mode::EmgAssisted => "emg_assisted",
        }
    }
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// `[run]`.
pub struct RunSection {
    /// A name for the run (default: the configuration file's stem).
    pub name: Option<String>,
    #[serde(default)]
    /// What the run does (default `emg`).
    pub mode: Mode,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// `[subject]`.
pub struct SubjectSection {
    /// The subject file (TOML): degrees of freedom, muscles, excitation map.
    pub file: PathBuf,
    /// Every muscle's tendon, overriding the subject file (CEINMS chooses it at execution).
    pub tendon: Option<TendonChoice>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
/// `[subject] tendon`: every muscle's tendon, overriding the subject file.
pub enum TendonChoice {
    /// An inextensible tendon.
    Rigid,
    /// An elastic tendon with fibre dynamics.
    Elastic,
    /// An elastic tendon in quasi-static equilibrium frame by frame.
    QuasiStatic,
}

/// Whether the EMG files hold raw signals (volts) or already-processed envelopes.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum EmgInput {
    #[default]
    /// Raw signals (V): conditioned by the whole chain.
    Raw,
    /// Envelopes already processed: only normalised.
    Envelope,
}

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
/// `[emg] offset`: what is removed before filtering.
pub enum OffsetRemoval {
    #[default]
    /// The channel's mean.
    Mean,
    /// Nothing.
    None,
}

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
/// `[emg] envelope`: how the rectified signal is smoothed.
pub enum Envelope {
    /// Centred moving RMS window of `rms_window_s`.
    #[default]
    Rms,
    /// Zero-phase Butterworth low-pass at `lowpass_hz` of the rectified signal.
    Lowpass,
}

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
/// `[emg] normalisation`: what each channel is divided by.
pub enum Normalisation {
    /// Each channel ÷ the peak of its processed MVC trial(s).
    #[default]
    Mvc,
    /// Each channel ÷ its peak over every trial of the session (MVC trials included).
    SessionPeak,
    /// No normalisation (envelopes already normalised, or volts wanted).
    None,
}

/// The `[emg]` table. Defaults are the seed protocol (Vilimek 2007): offset removal, band-pass
/// 20–500 Hz (`butter(2, ...)`, applied zero-phase), full-wave rectification, 75 ms RMS, ÷ MVC.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EmgSection {
    #[serde(default)]
    /// Raw EMG (default) or envelopes.
    pub input: EmgInput,
    /// Channels to process (labels in the EMG files). Empty: every channel of the first trial.
    #[serde(default)]
    pub channels: Vec<String>,
    #[serde(default)]
    /// Offset removal before filtering (default the mean).
    pub offset: OffsetRemoval,
    /// Band-pass corner frequencies (Hz); `[]` for no band-pass.
    #[serde(default = "default_band")]
    pub band_hz: Vec<f64>,
    /// Butterworth prototype order N as in `scipy.signal.butter(N, ...)`.
    #[serde(default = "default_order")]
    pub order: usize,
    /// Mains frequency to notch out (Hz), e.g. 50 or 60; absent for no notch.
    pub notch_hz: Option<f64>,
    /// How many multiples of `notch_hz` to notch (1 = the fundamental only).
    #[serde(default = "default_harmonics")]
    pub notch_harmonics: usize,
    /// Width of each notch (Hz): a band-stop from f − w/2 to f + w/2.
    #[serde(default = "default_notch_width")]
    pub notch_width_hz: f64,
    #[serde(default)]
    /// RMS (default) or linear envelope.
    pub envelope: Envelope,
    #[serde(default = "default_rms_window")]
    /// Centred RMS window (s; default 0.075).
    pub rms_window_s: f64,
    #[serde(default = "default_lowpass")]
    /// Cutoff of the linear envelope's low-pass (Hz; default 6).
    pub lowpass_hz: f64,
    /// Butterworth order N of the envelope low-pass.
    #[serde(default = "default_order")]
    pub lowpass_order: usize,
    #[serde(default)]
    /// MVC (default), session peak or none.
    pub normalisation: Normalisation,
    /// Accept empty or NaN cells in EMG files (they are then an error only if used).
    #[serde(default)]
    pub allow_gaps: bool,
    /// Resample EMG files linearly onto a uniform clock at this rate (Hz) before processing,
    /// for inputs logged at irregular times.
    pub resample_hz: Option<f64>,
    /// Envelope baseline removed before normalisation: none | percentile | rest.
    #[serde(default)]
    pub baseline: Baseline,
    /// For baseline = "percentile": the percentile (0–100) of each channel's envelope.
    #[serde(default = "default_baseline_percentile")]
    pub baseline_percentile: f64,
    /// For baseline = "rest": the rest window [start, stop] (s) of each trial.
    pub baseline_rest_s: Option<[f64; 2]>,
    /// The MVC reference is the peak of the envelope's moving average over this window (s);
    /// 0 takes the peak sample.
    #[serde(default)]
    pub mvc_window_s: f64,
    /// Raw EMG artefacts (samples orders of magnitude beyond the channel's robust scale): an
    /// error (default), or bridged linearly from the neighbouring good samples and reported.
    #[serde(default)]
    pub artefacts: Artefacts,
}

/// What a raw EMG artefact does to a run.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Artefacts {
    #[default]
    /// Stop with an error naming the file, the channel and the time.
    Error,
    /// Replace each artefact sample by the straight line between the nearest good samples
    /// around it, count them per channel, and warn.
    Interpolate,
}

/// How the resting level of an envelope is found.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Baseline {
    #[default]
    /// No baseline removed.
    None,
    /// A low percentile of the trial's own envelope.
    Percentile,
    /// The mean over a rest window of the trial.
    Rest,
}

fn default_baseline_percentile() -> f64 {
    1.0
}

/// `[geometry]`: how kinematics-derived quantities are smoothed.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GeometrySection {
    /// Muscle-tendon speeds from the lengths low-passed at this cutoff (zero-phase
    /// butter(2)) and differentiated, instead of a velocity file (OpenSim's tools use 6 Hz).
    pub velocity_lowpass_hz: Option<f64>,
    /// Muscle-tendon lengths low-passed at this cutoff (zero-phase butter(2)) before use.
    pub length_lowpass_hz: Option<f64>,
    /// Joint angles of the kinematics file low-passed at this cutoff before polynomial paths are
    /// evaluated on them.
    pub coordinate_lowpass_hz: Option<f64>,
}

/// Which threshold crossing starts a cycle.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CrossingChoice {
    /// The signal falls through the threshold.
    #[default]
    Falling,
    /// The signal rises through the threshold.
    Rising,
}

/// `[cycles]`: segment cyclic trials and flag implausible cycles (docs/configuration.md).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CyclesSection {
    /// Column that segments the trial: in the trial's kinematics file, else its
    /// inverse-dynamics file (e.g. "knee_angle_r").
    pub signal: String,
    /// The threshold crossing that starts a cycle: "falling" (default) or "rising".
    #[serde(default)]
    pub crossing: CrossingChoice,
    /// Threshold; default midway between the signal's 10th and 90th percentiles.
    pub threshold: Option<f64>,
    /// Fraction of the 10th–90th percentile range the signal must recross before the next event.
    #[serde(default = "default_hysteresis")]
    pub hysteresis: f64,
    #[serde(default = "default_min_cycle_s")]
    /// Shortest plausible cycle (s; default 0.4).
    pub min_cycle_s: f64,
    #[serde(default = "default_max_cycle_s")]
    /// Longest plausible cycle (s; default 2.5).
    pub max_cycle_s: f64,
    /// A cycle is flagged when its distance to the median cycle exceeds this many times the
    /// trial's median distance.
    #[serde(default = "default_outlier_ratio")]
    pub outlier_ratio: f64,
    /// Leave flagged cycles out of the calibration objective.
    #[serde(default = "default_true")]
    pub exclude_from_calibration: bool,
    /// The swing-phase rule's degree of freedom (the ankle of the segmenting leg, e.g.
    /// "ankle_angle_r"): a cycle whose inverse-dynamics moment of it exceeds
    /// `swing_moment_limit_nm` while the segmenting signal is on its swing side is flagged.
    pub swing_moment_dof: Option<String>,
    /// The swing-phase rule's limit (N·m); with `swing_moment_dof`.
    pub swing_moment_limit_nm: Option<f64>,
    /// What a cycle flagged by the swing rule leaves out of the calibration objective and of
    /// the "without flagged" figures: the whole cycle (default), or only its swing frames —
    /// where the corruption is the other foot's force applied to a foot in the air, the
    /// cycle's stance is sound and stays in.
    #[serde(default)]
    pub swing_moment_leaves_out: SwingLeavesOut,
    /// The vertical ground-reaction-force column of the segmenting leg's foot in each trial's
    /// `ground_reactions` file (e.g. "ground_force_vy"): where a trial has that file, its swing
    /// is where the force is below `swing_force_threshold_n`; trials without one take swing
    /// from the segmenting signal.
    pub swing_force_column: Option<String>,
    /// Below this vertical force (N) the foot is off the ground (default 20).
    #[serde(default = "default_swing_force_threshold")]
    pub swing_force_threshold_n: f64,
}

/// What a cycle flagged by the swing rule leaves out (`[cycles] swing_moment_leaves_out`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwingLeavesOut {
    /// The whole cycle.
    #[default]
    Cycle,
    /// Only the frames of its swing.
    Swing,
}

fn default_swing_force_threshold() -> f64 {
    20.0
}

fn default_true() -> bool {
    true
}
// Defaults are the stage crates' (myodyn_report::cycles::defaults, myodyn_emg::defaults).
fn default_hysteresis() -> f64 {
    cycle_defaults::HYSTERESIS
}
fn default_min_cycle_s() -> f64 {
    cycle_defaults::MIN_CYCLE_S
}
fn default_max_cycle_s() -> f64 {
    cycle_defaults::MAX_CYCLE_S
}
fn default_outlier_ratio() -> f64 {
    cycle_defaults::OUTLIER_RATIO
}

fn default_band() -> Vec<f64> {
    vec![emg_defaults::BAND_HZ.0, emg_defaults::BAND_HZ.1]
}
fn default_order() -> usize {
    emg_defaults::ORDER
}
fn default_harmonics() -> usize {
    emg_defaults::NOTCH_HARMONICS
}
fn default_notch_width() -> f64 {
    emg_defaults::NOTCH_WIDTH_HZ
}
fn default_rms_window() -> f64 {
    emg_defaults::RMS_WINDOW_S
}
fn default_lowpass() -> f64 {
    emg_defaults::LOWPASS_HZ
}

impl Default for EmgSection {
    fn default() -> Self {
        EmgSection {
            input: EmgInput::default(),
            channels: Vec::new(),
            offset: OffsetRemoval::default(),
            band_hz: default_band(),
            order: default_order(),
            notch_hz: None,
            notch_harmonics: default_harmonics(),
            notch_width_hz: default_notch_width(),
            envelope: Envelope::default(),
            rms_window_s: default_rms_window(),
            lowpass_hz: default_lowpass(),
            lowpass_order: default_order(),
            normalisation: Normalisation::default(),
            allow_gaps: false,
            resample_hz: None,
            baseline: Baseline::None,
            baseline_percentile: default_baseline_percentile(),
            baseline_rest_s: None,
            mvc_window_s: 0.0,
            artefacts: Artefacts::Error,
        }
    }
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// A reserved table of older configurations; refused.
pub struct ActivationSection {
    /// vilimek | first_order | degroote2016 | recursive
    pub model: String,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// A reserved table of older configurations; refused.
pub struct MuscleSection {
    /// vilimek | thelen2003 | degroote2016
    pub family: String,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// `[[trial]]`: one trial's files and window.
pub struct TrialSection {
    /// The trial's name (unique): its folder in the output.
    pub name: String,
    /// EMG file (C3D, .sto/.mot or CSV): raw EMG or envelopes, per `[emg] input`. Every mode
    /// but static optimisation needs it.
    #[serde(default, rename = "emg")]
    pub emg_file: Option<PathBuf>,
    /// MVC trials for normalisation (same channel labels as `emg`).
    #[serde(default)]
    pub mvc: Vec<PathBuf>,
    /// Time column of the EMG file if it is not the first column named `time`.
    pub time_column: Option<String>,
    /// Inverse-dynamics file (.sto/.mot/CSV).
    pub inverse_dynamics: Option<PathBuf>,
    /// Degree of freedom → its column in the inverse-dynamics file.
    #[serde(default)]
    pub dofs: BTreeMap<String, String>,
    /// Muscle-tendon lengths (m), one column per muscle (OpenSim MuscleAnalysis layout).
    pub muscle_tendon_lengths: Option<PathBuf>,
    /// Muscle-tendon lengthening speeds (m/s), one column per muscle.
    pub muscle_tendon_velocities: Option<PathBuf>,
    /// Degree of freedom → moment-arm file (m), one column per muscle.
    #[serde(default)]
    pub moment_arms: BTreeMap<String, PathBuf>,
    /// Joint angles (OpenSim IK `.mot`) for muscles with polynomial paths in the subject file.
    pub kinematics: Option<PathBuf>,
    /// Ground reaction forces (an OpenSim external-loads `.mot`, or any table): with `[cycles]
    /// swing_force_column`, the segmenting leg's foot is off the ground where that column's
    /// magnitude is below `swing_force_threshold_n` (the swing rule's swing).
    pub ground_reactions: Option<PathBuf>,
    /// Start and stop of the analysed window (s); default: the whole overlap of the files.
    pub start_s: Option<f64>,
    /// End of the analysed window (s).
    pub stop_s: Option<f64>,
}

/// `[calibration]`: what `myodyn calibrate` tunes and how (docs/calibration.md).
impl TrialSection {
    /// The EMG file, or an error naming the trial.
    pub fn emg(&self) -> Result<&PathBuf> {
        self.emg_file.as_ref().ok_or_else(|| {
            Error::new(format!(
                "trial '{}' has no emg file; this mode needs one (emg = \"...\")",
                self.name
            ))
        })
    }
}

/// `[calibration]` (docs/calibration.md). A setting left out takes the value of
/// `myodyn_calibrate::CalibrationSettings::default()`, where every default is documented.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSection {
    /// Names of the trials used for calibration; the others are validation trials.
    pub trials: Vec<String>,
    /// Absolute bounds of every muscle's strength gain.
    pub strength_gain_bounds: Option<[f64; 2]>,
    /// Nonlinear parameters to tune besides the gains.
    #[serde(default, rename = "parameter")]
    pub parameters: Vec<CalibrationParameter>,
    /// Named groups of muscles, `[[calibration.group]]`: a group's name can stand wherever a
    /// muscle is named in a parameter's `muscles`, and `scope = "per_group"` gives one value
    /// per group.
    #[serde(default, rename = "group")]
    pub groups: Vec<MuscleGroup>,
    /// Normalised fibre lengths outside this range are penalised.
    pub fiber_length_range: Option<[f64; 2]>,
    /// Weight of the fibre-length penalty (mean squared excess per muscle and trial).
    pub fiber_length_penalty: Option<f64>,
    /// Weight of the prior pulling parameters to their initial values (0: none).
    pub prior_weight: Option<f64>,
    /// Seed of differential evolution.
    pub seed: Option<u64>,
    /// Differential-evolution population (default 15 per nonlinear parameter, at least 10).
    pub population: Option<usize>,
    /// Differential-evolution generations.
    pub generations: Option<usize>,
    /// Estimates correlated beyond this are reported as not identifiable apart.
    pub correlation_threshold: Option<f64>,
    /// A parameter whose 95 % confidence half-width exceeds this fraction of its value is
    /// reported as poorly determined.
    pub relative_ci_threshold: Option<f64>,
    /// Polish differential evolution's best point with a bounded Nelder–Mead search.
    pub polish: Option<bool>,
    /// Also cross-validate the calibration over this many folds of contiguous blocks of the
    /// calibration trials' frames (≥ 2; absent: no cross-validation).
    pub cross_validation_folds: Option<usize>,
}

/// A named group of muscles: `[[calibration.group]]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MuscleGroup {
    /// Its name (not a muscle's).
    pub name: String,
    /// Its muscles (at least one).
    pub muscles: Vec<String>,
}

/// One nonlinear calibration parameter: `[[calibration.parameter]]`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationParameter {
    /// shape_factor | delay_s | activation_time_constant_s | deactivation_time_constant_s |
    /// rise_time_constant_s | fall_time_constant_s | c1 | c2 | optimal_fiber_length_scale |
    /// tendon_slack_length_scale | max_contraction_velocity | strength_gain (which ties the
    /// gains of its muscles to one, solved exactly like every gain)
    pub name: String,
    /// One value for every muscle it names ("global", default), one per muscle
    /// ("per_muscle"), one for the muscles listed ("group"), or one per named group
    /// ("per_group").
    #[serde(default)]
    pub scope: Scope,
    /// Muscles it applies to (default: every muscle); a `[[calibration.group]]` name stands for
    /// its muscles.
    #[serde(default)]
    pub muscles: Vec<String>,
    /// With `scope = "per_group"`: the groups, each its own value (default: every group).
    #[serde(default)]
    pub groups: Vec<String>,
    /// Its bounds [lower, upper], lower < upper.
    pub bounds: [f64; 2],
    /// Bounds are multiples of the subject's value rather than absolute values.
    #[serde(default)]
    pub relative: bool,
}

/// How many values a calibration parameter has.
#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// One value for every muscle it applies to.
    #[default]
    Global,
    /// One value per muscle.
    PerMuscle,
    /// One value for the muscles listed.
    Group,
    /// One value per `[[calibration.group]]`.
    PerGroup,
}

/// `[static_optimization]` (docs/static_optimization.md).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StaticOptimizationSection {
    /// activation_squared | stress_cubed | min_max_activation, or a list of them.
    #[serde(default = "default_criterion")]
    pub criterion: OneOrMany,
    /// fmax | fmax_fl | hill | opensim, or a list of them.
    #[serde(default = "default_force_model_list")]
    pub model: OneOrMany,
    /// p of activation_squared's Σ a^p (≥ 1).
    #[serde(default = "default_activation_exponent")]
    pub activation_exponent: f64,
    /// Weight of Σ reserve² (per (N·m)²) in the objective.
    #[serde(default = "default_reserve_weight")]
    pub reserve_weight: f64,
    /// Lower bound of every activation (0; OpenSim 4 uses each muscle's minimum control).
    #[serde(default)]
    pub minimum_activation: f64,
    /// With EMG in the trials: a muscle is "on" where its EMG excitation (and, for the
    /// comparison, its static-optimisation activation) is above its minimum in the trial by
    /// more than this fraction of its range (0.2).
    #[serde(default = "default_emg_on_threshold")]
    pub emg_on_threshold: f64,
}

fn default_emg_on_threshold() -> f64 {
    0.2
}

impl Default for StaticOptimizationSection {
    fn default() -> Self {
        StaticOptimizationSection {
            criterion: default_criterion(),
            model: default_force_model_list(),
            activation_exponent: default_activation_exponent(),
            reserve_weight: default_reserve_weight(),
            minimum_activation: 0.0,
            emg_on_threshold: default_emg_on_threshold(),
        }
    }
}

/// A key that takes one name or a list of names.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum OneOrMany {
    /// One name.
    One(String),
    /// A list of names.
    Many(Vec<String>),
}

impl OneOrMany {
    /// The names, one or many.
    pub fn names(&self) -> Vec<String> {
        match self {
            OneOrMany::One(name) => vec![name.clone()],
            OneOrMany::Many(names) => names.clone(),
        }
    }
}

/// `[emg_assisted]` (docs/static_optimization.md).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EmgAssistedSection {
    /// w_M on Σ (M − M_ID)²/var(M_ID).
    #[serde(default = "default_one")]
    pub moment_weight: f64,
    /// w_E on Σ (a − a_EMG)².
    #[serde(default = "default_one")]
    pub emg_weight: f64,
    /// w_A on Σ a².
    #[serde(default = "default_activation_weight")]
    pub activation_weight: f64,
    /// Muscle force model, as in `[static_optimization]`: fmax | fmax_fl | hill | opensim.
    #[serde(default = "default_force_model")]
    pub model: String,
}

fn default_one() -> f64 {
    1.0
}
fn default_activation_weight() -> f64 {
    0.01
}

fn default_criterion() -> OneOrMany {
    OneOrMany::One("activation_squared".into())
}
fn default_force_model_list() -> OneOrMany {
    OneOrMany::One(default_force_model())
}
fn default_activation_exponent() -> f64 {
    2.0
}
fn default_force_model() -> String {
    "opensim".into()
}
fn default_reserve_weight() -> f64 {
    1e4
}

/// `[simulation]`: a synthetic single-joint movement with known truth (`myodyn simulate`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimulationSection {
    /// Seed of the pseudo-random EMG noise: the same seed gives the same files.
    pub seed: u64,
    /// Number of movement trials.
    pub trials: usize,
    /// Length of each trial (s).
    pub duration_s: f64,
    #[serde(default = "default_emg_rate")]
    /// EMG sampling rate (Hz; default 2000).
    pub emg_rate_hz: f64,
    #[serde(default = "default_kinematics_rate")]
    /// Kinematics and inverse-dynamics rate (Hz; default 100).
    pub kinematics_rate_hz: f64,
    /// The joint angle that moves (a polynomial-path coordinate of the subject).
    pub coordinate: String,
    /// Smallest joint angle of the movement (°).
    pub min_angle_deg: f64,
    /// Largest joint angle of the movement (°).
    pub max_angle_deg: f64,
    /// Period of one flexion–extension cycle; trial k uses cycle_s · (1 + 0.15·(k − 1)).
    pub cycle_s: f64,
    /// RMS of the EMG (V) at excitation 1.
    pub emg_amplitude_v: f64,
    #[serde(default)]
    /// DC offset added to the EMG (V).
    pub offset_v: f64,
    #[serde(default)]
    /// Mains interference frequency (Hz), if any.
    pub mains_hz: Option<f64>,
    #[serde(default)]
    /// Mains interference amplitude (V).
    pub mains_amplitude_v: f64,
    /// RMS of white electrode noise added to every sample (V).
    #[serde(default)]
    pub noise_v: f64,
    #[serde(default = "default_mvc_duration")]
    /// Length of the MVC trial (s; default 3).
    pub mvc_duration_s: f64,
    /// Per EMG channel: the true excitation, baseline + (peak − baseline)·max(0, sin(2π(t/T − phase)))².
    pub excitation: BTreeMap<String, ExcitationPattern>,
    /// Cycle-to-cycle variation of each burst (default 0): every burst of every channel has its
    /// peak − baseline scaled by its own factor drawn uniformly from [1 − v, 1 + v] (from the
    /// seed), as real bursts vary from stride to stride.
    #[serde(default)]
    pub burst_variation: f64,
    /// True strength gain per muscle (default 1): what calibration should recover.
    #[serde(default)]
    pub true_strength_gain: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// One channel's true excitation over a cycle.
pub struct ExcitationPattern {
    /// Excitation between bursts.
    pub baseline: f64,
    /// Excitation at a burst's peak.
    pub peak: f64,
    /// Fraction of the cycle at which the burst starts.
    pub phase: f64,
}

fn default_emg_rate() -> f64 {
    2000.0
}
fn default_kinematics_rate() -> f64 {
    100.0
}
fn default_mvc_duration() -> f64 {
    3.0
}

#[derive(Debug, Clone, Copy, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
/// `[output] format`: the tables' file format.
pub enum TableFormat {
    #[default]
    /// OpenSim storage (.sto), the default.
    Sto,
    /// CSV.
    Csv,
    /// Both .sto and .csv.
    Both,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
/// `[output]`.
pub struct OutputSection {
    /// Folder the run writes into (created if missing).
    pub dir: PathBuf,
    #[serde(default)]
    /// The tables' file format (default .sto).
    pub format: TableFormat,
}

impl Config {
    /// Read and check a configuration file, resolving its paths against its folder.
    pub fn load(path: &Path) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
        Config::parse(&text, path)
    }

    /// Parse and check a configuration's text; `path` is where it came from (paths resolve
    /// against its folder).
    pub fn parse(text: &str, path: &Path) -> Result<Config> {
        let mut config: Config = toml::from_str(text).map_err(|e| {
            let message = e.message().trim().to_string();
            // A required table missing from the file is reported at line 1: name the table.
            if message == "missing field `output`"
                && text
                    .parse::<toml::Table>()
                    .is_ok_and(|top| !top.contains_key("output"))
            {
                return Error::in_file(
                    path,
                    "there is no [output] table, which every configuration needs: \
                     [output] dir = \"…\" names the folder the run writes \
                     (docs/configuration.md)",
                );
            }
            let location = e.span().map(|span| {
                let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                format!("line {line}")
            });
            let err = Error::in_file(path, message);
            match location {
                Some(l) => err.with_location(l),
                None => err,
            }
        })?;
        let base = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        config.resolve_paths(&base);
        config.base_dir = base;
        config.source = path.to_path_buf();
        config.validate()?;
        Ok(config)
    }

    fn resolve_paths(&mut self, base: &Path) {
        let join = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = normalise_lexically(&base.join(&*p));
            }
        };
        if let Some(s) = &mut self.subject {
            join(&mut s.file);
        }
        join(&mut self.output.dir);
        for trial in &mut self.trials {
            if let Some(p) = &mut trial.emg_file {
                join(p);
            }
            trial.mvc.iter_mut().for_each(join);
            if let Some(p) = &mut trial.inverse_dynamics {
                join(p);
            }
            if let Some(p) = &mut trial.muscle_tendon_lengths {
                join(p);
            }
            if let Some(p) = &mut trial.muscle_tendon_velocities {
                join(p);
            }
            trial.moment_arms.values_mut().for_each(join);
            if let Some(p) = &mut trial.kinematics {
                join(p);
            }
            if let Some(p) = &mut trial.ground_reactions {
                join(p);
            }
        }
    }

    /// Checks that need no data: names unique, windows ordered, values in range.
    fn validate(&self) -> Result<()> {
        let err = |key: &str, message: String| {
            Error::in_file(&self.source, message).with_location(format!("key {key}"))
        };
        if self.trials.is_empty() {
            return Err(err(
                "trial",
                "no [[trial]] tables: a run needs at least one trial".into(),
            ));
        }
        for (i, trial) in self.trials.iter().enumerate() {
            if self.trials[..i].iter().any(|t| t.name == trial.name) {
                return Err(err(
                    "trial.name",
                    format!("trial name '{}' is used twice", trial.name),
                ));
            }
            for (key, value) in [("start_s", trial.start_s), ("stop_s", trial.stop_s)] {
                if let Some(v) = value {
                    if !v.is_finite() {
                        return Err(err(
                            &format!("trial.{key}"),
                            format!(
                                "trial '{}': {key} = {v} must be a finite time in s",
                                trial.name
                            ),
                        ));
                    }
                }
            }
            if let (Some(start), Some(stop)) = (trial.start_s, trial.stop_s) {
                if stop <= start {
                    return Err(err(
                        "trial.stop_s",
                        format!(
                            "trial '{}': stop_s = {stop} is not after start_s = {start}",
                            trial.name
                        ),
                    ));
                }
            }
        }
        let emg = &self.emg;
        match emg.band_hz.as_slice() {
            [] => {}
            [low, high] if *low > 0.0 && high > low => {}
            other => {
                return Err(err(
                    "emg.band_hz",
                    format!("band_hz = {other:?}: expected [low, high] with 0 < low < high, or [] for no band-pass"),
                ))
            }
        }
        // Above order 20 a Butterworth design loses its accuracy in double precision, and a
        // huge order would be allocated before any data is read.
        for (key, order) in [
            ("emg.order", emg.order),
            ("emg.lowpass_order", emg.lowpass_order),
        ] {
            if !(1..=MAX_FILTER_ORDER).contains(&order) {
                return Err(err(
                    key,
                    format!("filter order {order} must lie in 1–{MAX_FILTER_ORDER}"),
                ));
            }
        }
        if let Some([low, high]) = emg.band_hz.get(..2).map(|b| [b[0], b[1]]) {
            if !(low.is_finite() && high.is_finite()) {
                return Err(err(
                    "emg.band_hz",
                    format!("band_hz = [{low}, {high}]: both corners must be finite frequencies"),
                ));
            }
        }
        if let Some(activation) = &self.activation {
            return Err(err(
                "activation.model",
                format!("[activation] model = \"{}\" is not a run setting: activation dynamics are set per muscle in the subject file (docs/subject.md); remove the [activation] table", activation.model),
            ));
        }
        if let Some(muscle) = &self.muscle {
            return Err(err(
                "muscle.family",
                format!("[muscle] family = \"{}\" is not a run setting: muscle curve families are set per muscle in the subject file (docs/subject.md); remove the [muscle] table", muscle.family),
            ));
        }
        if let Some(mvc) = self
            .trials
            .iter()
            .find(|t| t.mvc.iter().any(|p| p.as_os_str().is_empty()))
        {
            return Err(err(
                "trial.mvc",
                format!("trial '{}': an empty MVC path", mvc.name),
            ));
        }
        if emg.channels.iter().any(|c| c.trim().is_empty()) {
            return Err(err(
                "emg.channels",
                "an empty channel name; list the channel labels of the EMG files, or leave channels out to use every channel".into(),
            ));
        }
        if !(emg.mvc_window_s.is_finite() && emg.mvc_window_s >= 0.0) {
            return Err(err(
                "emg.mvc_window_s",
                format!("mvc_window_s = {} must be ≥ 0 s", emg.mvc_window_s),
            ));
        }
        if !(emg.rms_window_s.is_finite() && emg.rms_window_s > 0.0) {
            return Err(err(
                "emg.rms_window_s",
                format!(
                    "rms_window_s = {} must be a positive, finite window in s",
                    emg.rms_window_s
                ),
            ));
        }
        if !(0.0..=100.0).contains(&emg.baseline_percentile) {
            return Err(err(
                "emg.baseline_percentile",
                format!(
                    "baseline_percentile = {} must lie in [0, 100]",
                    emg.baseline_percentile
                ),
            ));
        }
        if emg.baseline == Baseline::Rest {
            match emg.baseline_rest_s {
                Some([a, b]) if a.is_finite() && b.is_finite() && b > a => {}
                _ => return Err(err(
                    "emg.baseline_rest_s",
                    "baseline = \"rest\" needs baseline_rest_s = [start, stop] with start < stop"
                        .into(),
                )),
            }
        }
        if let Some(c) = &self.cycles {
            if let Some(threshold) = c.threshold {
                if !threshold.is_finite() {
                    return Err(err(
                        "cycles.threshold",
                        format!("threshold = {threshold} must be finite"),
                    ));
                }
            }
            if !(c.min_cycle_s > 0.0 && c.max_cycle_s.is_finite() && c.max_cycle_s > c.min_cycle_s)
            {
                return Err(err(
                    "cycles.max_cycle_s",
                    format!(
                        "min_cycle_s = {} and max_cycle_s = {}: expected 0 < min < max",
                        c.min_cycle_s, c.max_cycle_s
                    ),
                ));
            }
            if !(c.outlier_ratio.is_finite() && c.outlier_ratio > 1.0) {
                return Err(err(
                    "cycles.outlier_ratio",
                    format!("outlier_ratio = {} must be above 1", c.outlier_ratio),
                ));
            }
            if !(0.0..1.0).contains(&c.hysteresis) {
                return Err(err(
                    "cycles.hysteresis",
                    format!("hysteresis = {} must lie in [0, 1)", c.hysteresis),
                ));
            }
            match (&c.swing_moment_dof, c.swing_moment_limit_nm) {
                (None, None) => {}
                (Some(_), Some(limit)) if limit.is_finite() && limit > 0.0 => {}
                (Some(_), Some(limit)) => {
                    return Err(err(
                        "cycles.swing_moment_limit_nm",
                        format!("swing_moment_limit_nm = {limit} must be a positive number of N·m"),
                    ))
                }
                (Some(_), None) => {
                    return Err(err(
                        "cycles.swing_moment_limit_nm",
                        "swing_moment_dof needs swing_moment_limit_nm (N·m)".into(),
                    ))
                }
                (None, Some(_)) => {
                    return Err(err(
                        "cycles.swing_moment_dof",
                        "swing_moment_limit_nm needs swing_moment_dof (the ankle, e.g. \"ankle_angle_r\")".into(),
                    ))
                }
            }
            if c.swing_moment_leaves_out == SwingLeavesOut::Swing && c.swing_moment_dof.is_none() {
                return Err(err(
                    "cycles.swing_moment_leaves_out",
                    "swing_moment_leaves_out = \"swing\" says what the swing rule leaves out: it needs swing_moment_dof and swing_moment_limit_nm".into(),
                ));
            }
            if c.swing_force_column.is_some() && c.swing_moment_dof.is_none() {
                return Err(err(
                    "cycles.swing_force_column",
                    "swing_force_column says where the swing rule's swing is: it needs swing_moment_dof and swing_moment_limit_nm".into(),
                ));
            }
            if !(c.swing_force_threshold_n.is_finite() && c.swing_force_threshold_n > 0.0) {
                return Err(err(
                    "cycles.swing_force_threshold_n",
                    format!(
                        "swing_force_threshold_n = {} must be a positive number of N",
                        c.swing_force_threshold_n
                    ),
                ));
            }
        }
        for (key, value) in [
            ("velocity_lowpass_hz", self.geometry.velocity_lowpass_hz),
            ("length_lowpass_hz", self.geometry.length_lowpass_hz),
            ("coordinate_lowpass_hz", self.geometry.coordinate_lowpass_hz),
        ] {
            if let Some(f) = value {
                if !(f.is_finite() && f > 0.0) {
                    return Err(err(
                        &format!("geometry.{key}"),
                        format!("{key} = {f} must be a positive frequency"),
                    ));
                }
            }
        }
        if let Some(rate) = emg.resample_hz {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(err(
                    "emg.resample_hz",
                    format!("resample_hz = {rate} must be a positive rate in Hz"),
                ));
            }
        }
        if !(emg.lowpass_hz.is_finite() && emg.lowpass_hz > 0.0) {
            return Err(err(
                "emg.lowpass_hz",
                format!(
                    "lowpass_hz = {} must be a positive, finite frequency",
                    emg.lowpass_hz
                ),
            ));
        }
        if let Some(f) = emg.notch_hz {
            if !(f.is_finite() && emg.notch_width_hz.is_finite())
                || emg.notch_harmonics > MAX_NOTCH_HARMONICS
                || f <= 0.0
                || emg.notch_harmonics == 0
                || emg.notch_width_hz <= 0.0
                || emg.notch_width_hz >= f
            {
                return Err(err(
                    "emg.notch_hz",
                    format!("notch_hz = {f}, notch_width_hz = {}, notch_harmonics = {}: expected a positive frequency, a width below it and at least one harmonic", emg.notch_width_hz, emg.notch_harmonics),
                ));
            }
        }
        if let Some(calibration) = &self.calibration {
            for name in &calibration.trials {
                if !self.trials.iter().any(|t| &t.name == name) {
                    return Err(err(
                        "calibration.trials",
                        format!("calibration trial '{name}' is not one of the [[trial]] names"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every file the run reads (the subject file and each trial's EMG, MVC, kinematics,
    /// inverse dynamics and geometry), sorted, each once.
    pub fn input_files(&self) -> Vec<PathBuf> {
        let mut inputs: Vec<PathBuf> = self.subject.iter().map(|s| s.file.clone()).collect();
        for t in &self.trials {
            inputs.extend(t.emg_file.iter().cloned());
            inputs.extend(t.mvc.iter().cloned());
            inputs.extend(t.inverse_dynamics.iter().cloned());
            inputs.extend(t.muscle_tendon_lengths.iter().cloned());
            inputs.extend(t.muscle_tendon_velocities.iter().cloned());
            inputs.extend(t.moment_arms.values().cloned());
            inputs.extend(t.kinematics.iter().cloned());
            inputs.extend(t.ground_reactions.iter().cloned());
        }
        inputs.sort();
        inputs.dedup();
        inputs
    }

    /// The run's name: `[run] name`, or the configuration file's stem.
    pub fn run_name(&self) -> String {
        self.run.name.clone().unwrap_or_else(|| {
            self.source
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "run".into())
        })
    }
}

/// The highest Butterworth order accepted (`order`, `lowpass_order`).
pub const MAX_FILTER_ORDER: usize = 20;
/// The most notch harmonics accepted.
pub const MAX_NOTCH_HARMONICS: usize = 50;

/// `configs/../data/x` → `data/x`, without touching the file system (so that a missing file
/// is still reported with the path the user wrote, only tidier).
fn normalise_lexically(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.last() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                _ => out.push(c),
            },
            other => out.push(other),
        }
    }
    if out.is_empty() {
        return PathBuf::from(".");
    }
    out.iter().collect()
}
