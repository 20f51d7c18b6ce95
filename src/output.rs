//! Writers: tables, JSON summaries and cycle files of a computed outcome. Nothing here
//! computes a result.

use crate::error::Result;
use myodyn_emg::quality::ChannelQuality;
use myodyn_io::config::TableFormat;
use myodyn_io::{write_table, Table};
use myodyn_report::cycles::{Cycle, FlagReason};
use myodyn_report::Agreement;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// joint_stiffness: per dof, K (N·m/rad) and `<dof>_unstable_pairs` (how many co-contracted
/// antagonist pairs have a negative stiffness) on the trial's frames.
pub fn stiffness_table(
    inputs: &myodyn_model::TrialData,
    stiffness: &[myodyn_model::stiffness::DofStiffness],
) -> Result<Table> {
    let mut t = Table::new(
        inputs.times.clone(),
        inputs.dofs.clone(),
        stiffness.iter().map(|d| d.values.clone()).collect(),
    )?;
    for (dof, d) in inputs.dofs.iter().zip(stiffness) {
        t.push_column(
            format!("{dof}_unstable_pairs"),
            d.unstable_pairs_per_frame
                .iter()
                .map(|n| *n as f64)
                .collect(),
        )?;
    }
    t.name = "joint stiffness of the muscles, K = -dM/dq (N·m/rad), and unstable antagonist pairs per frame".into();
    Ok(t)
}

/// A dof's joint stiffness in metrics.json: its range, the frames where it or a co-contracted
/// antagonist pair is negative, and the pairs (at most ten, most frames first).
pub fn stiffness_json(
    d: &myodyn_model::stiffness::DofStiffness,
    subject: &myodyn_model::Subject,
) -> serde_json::Value {
    let mut sorted = d.values.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2);
    let names = subject.muscle_names();
    serde_json::json!({
        "median_nm_per_rad": median,
        "min_nm_per_rad": sorted.first(),
        "max_nm_per_rad": sorted.last(),
        "frames_negative": d.frames_negative,
        "frames_with_unstable_pair": d.frames_with_unstable_pair,
        "co_contraction_index_mean": if d.co_contraction.is_empty() {
            serde_json::Value::Null
        } else {
            serde_json::json!(d.co_contraction.iter().sum::<f64>() / d.co_contraction.len() as f64)
        },
        "unstable_pairs": d.unstable_pairs.iter().take(10).map(|p| serde_json::json!({
            "agonist": names[p.agonist],
            "antagonist": names[p.antagonist],
            "frames": p.frames,
        })).collect::<Vec<_>>(),
        "co_contraction_pairs": d.co_contraction_pairs.iter().map(|p| serde_json::json!({
            "agonist": names[p.agonist],
            "antagonist": names[p.antagonist],
            "mean_index": p.mean_index,
        })).collect::<Vec<_>>(),
    })
}

/// Where the moment-arm slopes of the joint stiffness came from, in words.
pub fn slopes_source(
    slopes: &myodyn_model::MomentArmSlopes,
    subject: &myodyn_model::Subject,
    dofs: &[String],
) -> String {
    use myodyn_model::MomentArmSlopes;
    match slopes {
        MomentArmSlopes::Paths(_) => "exact, from the subject's polynomial paths".into(),
        MomentArmSlopes::Fitted {
            worst_fit, still, ..
        } => {
            let mut text = match worst_fit {
                Some((r_squared, i, j)) => format!(
                    "fitted to the moment-arm tables against the kinematics (worst fit R² {r_squared:.4}: '{}' about '{}')",
                    subject.muscle_names()[*i],
                    dofs[*j]
                ),
                None => "fitted to the moment-arm tables (no muscle crosses a moving compared dof)".into(),
            };
            if !still.is_empty() {
                let names: Vec<&str> = still.iter().map(|j| dofs[*j].as_str()).collect();
                text.push_str(&format!(
                    "; left out about {} (moves less than 0.05 rad in the trial)",
                    names.join(", ")
                ));
            }
            text
        }
        MomentArmSlopes::Unavailable(why) => {
            format!("left out of the joint stiffness (the F·dr/dq term): {why}")
        }
    }
}

/// Write a table in the configured format(s) as `<dir>/<stem>.sto` and/or `.csv`.
pub fn write_output(dir: &Path, stem: &str, table: &Table, format: TableFormat) -> Result<()> {
    if matches!(format, TableFormat::Sto | TableFormat::Both) {
        write_table(&dir.join(format!("{stem}.sto")), table)?;
    }
    if matches!(format, TableFormat::Csv | TableFormat::Both) {
        write_table(&dir.join(format!("{stem}.csv")), table)?;
    }
    Ok(())
}

pub(crate) fn quality_json(quality: &ChannelQuality) -> serde_json::Value {
    serde_json::json!({
        "samples": quality.samples,
        "clipped_fraction": quality.clipped_fraction,
        "clipped": quality.clipped,
        "flat": quality.flat,
        "mains_hz": quality.mains_hz,
        "mains_ratio": quality.mains_ratio,
        "mean_frequency_hz": quality.mean_frequency_hz,
        "median_frequency_hz": quality.median_frequency_hz,
        "baseline_noise": quality.baseline_noise,
        "signal_to_noise": quality.signal_to_noise,
    })
}

/// moments.sto: per dof, the model's moment (`DOF_model`) beside inverse dynamics
/// (`DOF_inverse_dynamics`), on the trial's frames.
pub fn moment_table(
    inputs: &myodyn_model::TrialData,
    moments: &[Vec<f64>],
    name: &str,
) -> Result<Table> {
    let mut table = Table::new(inputs.times.clone(), Vec::new(), Vec::new())?;
    table.name = name.to_string();
    for ((dof, m), r) in inputs
        .dofs
        .iter()
        .zip(moments)
        .zip(&inputs.inverse_dynamics)
    {
        table.push_column(format!("{dof}_model"), m.clone())?;
        table.push_column(format!("{dof}_inverse_dynamics"), r.clone())?;
    }
    Ok(table)
}

/// One degree of freedom's agreement in `metrics.json` (`dofs[]` of each trial): the type the
/// writers serialise and the readers (the static-optimisation combination tables) read back.
/// Undefined figures (NaN) are written as `null` and read back as NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DofMetrics {
    /// The degree of freedom.
    pub dof: String,
    /// Frames compared.
    pub samples: usize,
    /// Root-mean-square difference model − inverse dynamics (N·m).
    #[serde(deserialize_with = "nullable")]
    pub rmse_nm: f64,
    /// RMSE over the inverse dynamics' range (None where undefined: a constant reference).
    pub nrmse: Option<f64>,
    /// Coefficient of determination of the model against inverse dynamics (None where undefined: a constant reference).
    pub r_squared: Option<f64>,
    /// Pearson's correlation coefficient (None where undefined: a constant reference).
    pub pearson_r: Option<f64>,
    /// Largest |model moment| (N·m).
    #[serde(deserialize_with = "nullable")]
    pub peak_model_nm: f64,
    /// Largest |inverse-dynamics moment| (N·m).
    #[serde(deserialize_with = "nullable")]
    pub peak_inverse_dynamics_nm: f64,
}

impl DofMetrics {
    /// The figures of an agreement.
    pub fn of(dof: &str, a: &Agreement) -> DofMetrics {
        DofMetrics {
            dof: dof.to_string(),
            samples: a.samples,
            rmse_nm: a.rmse,
            nrmse: a.nrmse,
            r_squared: a.r_squared,
            pearson_r: a.pearson_r,
            peak_model_nm: a.peak_model,
            peak_inverse_dynamics_nm: a.peak_reference,
        }
    }
}

fn nullable<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A dof's agreement as a JSON object ([`DofMetrics`]), for entries that add keys to it.
pub fn metrics_json(dof: &str, a: &Agreement) -> serde_json::Value {
    serde_json::to_value(DofMetrics::of(dof, a)).expect("plain numbers and strings serialise")
}

/// Why a cycle is flagged, as cycles.csv and metrics.json name it ("" when it is not).
pub(crate) fn reason(c: &Cycle) -> &'static str {
    match c.flag {
        None => "",
        Some(FlagReason::Outlier) => "outlier",
        Some(FlagReason::Duration) => "duration",
        Some(FlagReason::SwingMoment) => "swing_moment",
    }
}

/// What a cycle leaves out of the objective and the "without flagged" figures: "cycle",
/// "swing" (its swing frames only) or "" when it is not flagged.
fn left_out(c: &Cycle) -> &'static str {
    match (&c.flag, &c.left_out) {
        (None, _) => "",
        (Some(_), None) => "cycle",
        (Some(_), Some(_)) => "swing",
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
            "left_out": left_out(c),
            "swing_peak_nm": number(c.swing_peak),
            "distance": dofs.iter().zip(&c.distance).map(|(d, v)| (d.clone(), number(*v))).collect::<serde_json::Map<_, _>>(),
            "distance_ratio": dofs.iter().zip(&c.distance_ratio).map(|(d, v)| (d.clone(), number(*v))).collect::<serde_json::Map<_, _>>(),
        })).collect::<Vec<_>>(),
    })
}

/// cycles.csv of a trial: one row per cycle; empty cells where a value is undefined.
pub(crate) fn cycles_csv(cycles: &[Cycle], dofs: &[String]) -> String {
    let mut out = String::from("cycle,start_s,end_s,duration_s,flag,left_out,swing_peak_nm");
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
            "{},{},{},{},{},{},{}",
            k + 1,
            c.start_s,
            c.end_s,
            c.end_s - c.start_s,
            reason(c),
            left_out(c),
            cell(c.swing_peak)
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

/// What a mode computed, not yet written: every table, document and file of the run folder,
/// and the summary `myodyn run` prints. Paths are relative to the run's output folder.
/// [`write()`] writes it; nothing is written while a mode computes, so a failing run leaves the
/// folder as it was.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// The summary (the lines saying where results went included).
    pub summary: String,
    /// (folder, file stem, table): written as .sto and/or .csv per `[output] format`.
    pub tables: Vec<(std::path::PathBuf, &'static str, Table)>,
    /// (file, JSON document): metrics.json, calibration.json, …
    pub documents: Vec<(std::path::PathBuf, serde_json::Value)>,
    /// (file, text): cycles.csv, calibrated_subject.toml, combination tables, …
    pub files: Vec<(std::path::PathBuf, String)>,
    /// Folders whose report.html is built from what was written, last.
    pub reports: Vec<std::path::PathBuf>,
}

/// Where a run came from, for its folder's manifest (run.json).
#[derive(Debug, Clone)]
pub struct Provenance {
    /// The command that made the folder: "run" or "calibrate".
    pub command: &'static str,
    /// The configuration file.
    pub config: std::path::PathBuf,
    /// Every input file the run read (subject, EMG, MVC, inverse dynamics, geometry).
    pub inputs: Vec<std::path::PathBuf>,
}

/// run.json: what a run folder holds and what made it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The command that made the folder.
    pub command: String,
    /// myodyn's version.
    pub version: String,
    /// The configuration file and its FNV-1a 64-bit hash (hex).
    pub config: FileHash,
    /// Every input file the run read, with its hash.
    pub inputs: Vec<FileHash>,
    /// Every file written, relative to the folder.
    pub files: Vec<std::path::PathBuf>,
}

/// A file and the FNV-1a 64-bit hash of its bytes (hex), to tell whether it changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileHash {
    /// The file.
    pub path: std::path::PathBuf,
    /// FNV-1a 64 of its bytes, 16 hex digits.
    pub fnv1a64: String,
}

/// FNV-1a 64's starting value.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a 64 of `bytes`, continuing from `hash` ([`FNV_OFFSET`] to start): what run.json and a
/// study's run keys tell changed inputs by.
pub fn fnv1a64(bytes: &[u8], mut hash: u64) -> u64 {
    for b in bytes {
        hash ^= u64::from(*b);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    hash
}

fn file_hash(path: &Path) -> crate::error::Result<FileHash> {
    let bytes = std::fs::read(path).map_err(|e| crate::error::Error::io(path, &e))?;
    Ok(FileHash {
        path: path.to_path_buf(),
        fnv1a64: format!("{:016x}", fnv1a64(&bytes, FNV_OFFSET)),
    })
}

/// Whether a folder may be replaced by a run: it does not exist, is empty, or was written by
/// myodyn (it has run.json, or the metrics of an older version).
fn is_run_folder(dir: &Path) -> bool {
    match std::fs::read_dir(dir) {
        Err(_) => true,
        Ok(mut entries) => {
            entries.next().is_none()
                || [
                    "run.json",
                    "metrics.json",
                    "emg_summary.json",
                    "calibration.json",
                ]
                .iter()
                .any(|f| dir.join(f).is_file())
        }
    }
}

/// Write an outcome as the run folder `dir`, as one unit: everything is written into a staging
/// folder beside it (tables in parallel, files, documents, run.json, then the reports built
/// from them), which then replaces `dir`. A failed run removes its staging folder and leaves
/// `dir` as it was; stale staging folders of killed runs are removed first. A folder that
/// myodyn did not write is never replaced. Returns the summary with the reports' lines.
pub fn write(
    dir: &Path,
    format: TableFormat,
    outcome: &Outcome,
    provenance: &Provenance,
) -> crate::error::Result<String> {
    use crate::error::Error;
    if !is_run_folder(dir) {
        return Err(Error::in_file(
            dir,
            "the output folder exists and was not written by myodyn (no run.json or metrics.json): a run replaces its whole folder, so choose a new or empty [output] dir",
        ));
    }
    let name = dir
        .file_name()
        .ok_or_else(|| Error::in_file(dir, "the output folder has no name"))?
        .to_string_lossy()
        .into_owned();
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| {
        Error::in_file(
            dir,
            format!(
                "cannot create the output folder's parent {}: {e}",
                parent.display()
            ),
        )
    })?;
    // Stale staging and previous folders of killed runs.
    if let Ok(entries) = std::fs::read_dir(&parent) {
        for entry in entries.flatten() {
            let file = entry.file_name().to_string_lossy().into_owned();
            if file.starts_with(&format!(".{name}.staging-"))
                || file.starts_with(&format!(".{name}.previous-"))
            {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
    }
    let pid = std::process::id();
    let staging = parent.join(format!(".{name}.staging-{pid}"));
    // The staging folder becomes visible in one rename: its files are synced to disk together
    // before it, not one by one.
    let deferred = myodyn_io::DeferredSync::new(&staging);
    let result = write_into(&staging, format, outcome, provenance).and_then(|summary| {
        deferred.sync()?;
        Ok(summary)
    });
    let summary = match result {
        Ok(summary) => summary,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    let previous = parent.join(format!(".{name}.previous-{pid}"));
    let swap = (|| -> std::io::Result<()> {
        if dir.exists() {
            std::fs::rename(dir, &previous)?;
        }
        if let Err(e) = std::fs::rename(&staging, dir) {
            // Put the old folder back.
            let _ = std::fs::rename(&previous, dir);
            return Err(e);
        }
        Ok(())
    })();
    if let Err(e) = swap {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(Error::io(dir, &e));
    }
    let _ = std::fs::remove_dir_all(&previous);
    // The reports' lines name the staging folder: say where the files are now.
    Ok(summary.replace(&staging.display().to_string(), &dir.display().to_string()))
}

fn write_into(
    dir: &Path,
    format: TableFormat,
    outcome: &Outcome,
    provenance: &Provenance,
) -> crate::error::Result<String> {
    use rayon::prelude::*;
    std::fs::create_dir_all(dir).map_err(|e| {
        crate::error::Error::in_file(dir, format!("cannot create the output folder: {e}"))
    })?;
    outcome
        .tables
        .par_iter()
        .map(|(folder, stem, table)| write_output(&dir.join(folder), stem, table, format))
        .collect::<Result<Vec<()>>>()?;
    for (file, text) in &outcome.files {
        myodyn_io::write_atomic(&dir.join(file), text.as_bytes())?;
    }
    for (file, document) in &outcome.documents {
        let text = serde_json::to_string_pretty(document)
            .map_err(|e| crate::error::Error::json(&file.display().to_string(), e))?;
        myodyn_io::write_atomic(&dir.join(file), text.as_bytes())?;
    }
    let mut summary = outcome.summary.clone();
    // The reports read the tables just written from memory rather than parse them back.
    let mut written = crate::report::Written::default();
    for (folder, stem, table) in &outcome.tables {
        if matches!(format, TableFormat::Sto | TableFormat::Both) {
            written.insert(dir.join(folder).join(format!("{stem}.sto")), table);
        }
        if matches!(format, TableFormat::Csv | TableFormat::Both) {
            written.insert(dir.join(folder).join(format!("{stem}.csv")), table);
        }
    }
    for folder in &outcome.reports {
        let line = crate::report::write_report_of(&dir.join(folder), &written)?;
        if folder.as_os_str().is_empty() {
            summary.push_str(&line);
        }
    }
    let mut files = Vec::new();
    list_files(dir, Path::new(""), &mut files);
    files.sort();
    let manifest = Manifest {
        command: provenance.command.to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        config: file_hash(&provenance.config)?,
        inputs: provenance
            .inputs
            .par_iter()
            .map(|p| file_hash(p))
            .collect::<crate::error::Result<_>>()?,
        files,
    };
    let text = serde_json::to_string_pretty(&manifest)
        .map_err(|e| crate::error::Error::json("run.json", e))?;
    myodyn_io::write_atomic(&dir.join("run.json"), text.as_bytes())?;
    Ok(summary)
}

fn list_files(root: &Path, relative: &Path, out: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(root.join(relative)) else {
        return;
    };
    for entry in entries.flatten() {
        let path = relative.join(entry.file_name());
        if entry.path().is_dir() {
            list_files(root, &path, out);
        } else {
            out.push(path);
        }
    }
}

fn nullable_list<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}

/// calibration.json: what `myodyn calibrate` wrote and the report reads back, one type for
/// both. Undefined figures (NaN, an infinite condition number) are `null` in the file and read
/// back as NaN.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFile {
    /// The configuration calibrated.
    pub config: std::path::PathBuf,
    /// The calibration trials.
    pub calibration_trials: Vec<String>,
    /// Seconds from the start of the calibration to its validation run's end.
    #[serde(deserialize_with = "nullable")]
    pub seconds: f64,
    /// How the gains relate to the forces with this tendon model.
    pub tendon: String,
    /// What a user should know before reading the estimates.
    pub warnings: Vec<String>,
    /// Per trial with `[cycles]`: the cycles left out of the objective.
    pub flagged_cycles_excluded: Vec<FlaggedCycles>,
    /// Every estimate: the strength gains in subject order, then the nonlinear parameters.
    pub parameters: Vec<EstimateRow>,
    /// The best objective: moment term + fibre-length penalty + prior.
    #[serde(deserialize_with = "nullable")]
    pub objective: f64,
    /// The moment term of the subject as given.
    #[serde(deserialize_with = "nullable")]
    pub objective_initial: f64,
    /// The objective at the initial nonlinear parameters with their best gains.
    #[serde(deserialize_with = "nullable")]
    pub objective_initial_with_best_gains: f64,
    /// The moment term at the optimum.
    #[serde(deserialize_with = "nullable")]
    pub moment_term: f64,
    /// The fibre-length penalty at the optimum.
    #[serde(deserialize_with = "nullable")]
    pub fiber_length_penalty: f64,
    /// The prior at the optimum.
    #[serde(deserialize_with = "nullable")]
    pub prior: f64,
    /// Candidates evaluated.
    pub evaluations: usize,
    /// Muscle runs computed.
    pub muscle_runs_computed: usize,
    /// Muscle runs reused.
    pub muscle_runs_reused: usize,
    /// Best objective after each generation (and the polish).
    #[serde(deserialize_with = "nullable_list")]
    pub objective_history: Vec<f64>,
    /// Seconds in the search.
    #[serde(deserialize_with = "nullable")]
    pub search_seconds: f64,
    /// How the standard errors were computed.
    pub standard_errors: StandardErrorsRow,
    /// Condition number of JᵀJ.
    #[serde(deserialize_with = "nullable")]
    pub condition_number: f64,
    /// Estimates the data cannot tell apart.
    pub correlated_pairs: Vec<CorrelatedPairRow>,
    /// Residuals in the objective.
    #[serde(deserialize_with = "nullable")]
    pub residuals: f64,
    /// Akaike's information criterion of the fit.
    #[serde(deserialize_with = "nullable")]
    pub aic: f64,
    /// Schwarz's criterion of the fit.
    #[serde(deserialize_with = "nullable")]
    pub bic: f64,
    /// The blocked cross-validation (`[calibration] cross_validation_folds`), if asked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_validation: Option<CrossValidationRow>,
}

/// calibration.json's cross-validation ([`myodyn_calibrate::CrossValidation`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossValidationRow {
    /// How the folds were made.
    pub method: String,
    /// How many folds.
    pub folds: usize,
    /// Σ over calibration trials and dofs of the held-out squared errors over N·var(M_ID)
    /// (the calibration's moment term on frames each fit did not see).
    #[serde(deserialize_with = "nullable")]
    pub moment_term: f64,
    /// Per calibration trial and dof: the held-out predictions pooled over the folds.
    pub fits: Vec<HeldOutFitRow>,
    /// Per fold: the objective its calibration reached.
    #[serde(deserialize_with = "nullable_list")]
    pub fold_objectives: Vec<f64>,
    /// Seconds for all folds.
    #[serde(deserialize_with = "nullable")]
    pub seconds: f64,
}

/// One trial and dof of the cross-validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct HeldOutFitRow {
    pub trial: String,
    pub dof: String,
    pub frames: usize,
    #[serde(deserialize_with = "nullable")]
    pub rmse_nm: f64,
    #[serde(deserialize_with = "nullable")]
    pub r_squared: f64,
}

impl CrossValidationRow {
    /// The row of a cross-validation.
    pub fn new(cv: &myodyn_calibrate::CrossValidation) -> CrossValidationRow {
        CrossValidationRow {
            method: format!(
                "each calibration trial's kept frames in {} contiguous blocks, block b in fold b mod {}; each fold calibrated on the others and predicting its own",
                2 * cv.folds,
                cv.folds
            ),
            folds: cv.folds,
            moment_term: cv.moment_term,
            fits: cv
                .fits
                .iter()
                .map(|f| HeldOutFitRow {
                    trial: f.trial.clone(),
                    dof: f.dof.clone(),
                    frames: f.frames,
                    rmse_nm: f.rmse,
                    r_squared: f.r_squared,
                })
                .collect(),
            fold_objectives: cv.fold_objectives.clone(),
            seconds: cv.seconds,
        }
    }
}

/// A trial's cycles left out of the objective.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlaggedCycles {
    /// The trial.
    pub trial: String,
    /// Its cycles.
    pub cycles: usize,
    /// Those flagged and left out.
    pub flagged_and_excluded: usize,
}

/// One estimate in calibration.json ([`myodyn_calibrate::Estimate`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct EstimateRow {
    pub parameter: String,
    #[serde(deserialize_with = "nullable")]
    pub initial: f64,
    #[serde(deserialize_with = "nullable")]
    pub calibrated: f64,
    #[serde(deserialize_with = "nullable")]
    pub lower: f64,
    #[serde(deserialize_with = "nullable")]
    pub upper: f64,
    pub at_bound: bool,
    #[serde(deserialize_with = "nullable")]
    pub standard_error: f64,
    #[serde(deserialize_with = "nullable")]
    pub standard_error_if_independent: f64,
    #[serde(deserialize_with = "nullable")]
    pub multiple_correlation: f64,
    pub poorly_determined: bool,
    pub flags: Vec<String>,
    #[serde(deserialize_with = "nullable")]
    pub ci95_half_width: f64,
}

/// How calibration.json's standard errors were computed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct StandardErrorsRow {
    pub method: String,
    pub lags: usize,
    #[serde(deserialize_with = "nullable")]
    pub lag1_autocorrelation: f64,
}

/// Two estimates the data cannot tell apart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct CorrelatedPairRow {
    pub a: String,
    pub b: String,
    #[serde(deserialize_with = "nullable")]
    pub correlation: f64,
}

impl CalibrationFile {
    /// The file of a calibration, with where it came from.
    pub fn new(
        calibration: &myodyn_calibrate::Calibration,
        config: &Path,
        calibration_trials: &[String],
        seconds: f64,
        tendon: &str,
        flagged_cycles_excluded: Vec<FlaggedCycles>,
    ) -> CalibrationFile {
        let c = calibration;
        CalibrationFile {
            config: config.to_path_buf(),
            calibration_trials: calibration_trials.to_vec(),
            seconds,
            tendon: tendon.to_string(),
            warnings: c.warnings.iter().map(|w| w.to_string()).collect(),
            flagged_cycles_excluded,
            parameters: c
                .parameters
                .iter()
                .map(|e| EstimateRow {
                    parameter: e.parameter.clone(),
                    initial: e.initial,
                    calibrated: e.calibrated,
                    lower: e.lower,
                    upper: e.upper,
                    at_bound: e.at_bound,
                    standard_error: e.standard_error,
                    standard_error_if_independent: e.standard_error_if_independent,
                    multiple_correlation: e.multiple_correlation,
                    poorly_determined: e.poorly_determined,
                    flags: e.flags.iter().map(|f| f.to_string()).collect(),
                    ci95_half_width: e.ci95_half_width,
                })
                .collect(),
            objective: c.objective,
            objective_initial: c.objective_initial,
            objective_initial_with_best_gains: c.objective_initial_with_best_gains,
            moment_term: c.moment_term,
            fiber_length_penalty: c.fiber_length_penalty,
            prior: c.prior,
            evaluations: c.evaluations,
            muscle_runs_computed: c.muscle_runs_computed,
            muscle_runs_reused: c.muscle_runs_reused,
            objective_history: c.objective_history.clone(),
            search_seconds: c.search_seconds,
            standard_errors: StandardErrorsRow {
                method: c.standard_errors.method.to_string(),
                lags: c.standard_errors.lags,
                lag1_autocorrelation: c.standard_errors.lag1_autocorrelation,
            },
            condition_number: c.condition_number,
            correlated_pairs: c
                .correlated_pairs
                .iter()
                .map(|p| CorrelatedPairRow {
                    a: p.a.clone(),
                    b: p.b.clone(),
                    correlation: p.correlation,
                })
                .collect(),
            residuals: c.residuals,
            aic: c.aic,
            bic: c.bic,
            cross_validation: None,
        }
    }
}
