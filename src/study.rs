//! `myodyn study`: one manifest for many subjects and variants. Every run is the study's
//! configuration with the subject's name filled into its paths and the subject's and the
//! variant's overrides applied; runs go in parallel (rayon, at most `jobs` at a time), each into
//! its own folder, and are skipped when their folder holds the same configuration and inputs
//! (resumable, idempotent); `--shard i/n` runs a stable share for cluster job arrays, and the
//! gather step merges the run folders into `study.csv`, `study.json` and `study.html`.
//! Manifest keys: docs/study.md.

use crate::error::{Error, Result};
use myodyn_io::config::Config;
use myodyn_io::write_atomic;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// `[study]` of a manifest.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudySection {
    name: String,
    /// The configuration every run starts from; `{subject}` in it is the subject's name.
    config: PathBuf,
    /// Where the runs and the study's outputs go.
    output: PathBuf,
    /// "calibrate" or "run"; default: calibrate when the configuration has `[calibration]`.
    #[serde(default)]
    step: Option<String>,
}

/// One `[[subject]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SubjectEntry {
    name: String,
    /// Replaces `[subject] file` (a subject .toml).
    #[serde(default)]
    file: Option<PathBuf>,
    /// An OpenSim model to import as the subject (as `myodyn import-osim`), instead of `file`.
    #[serde(default)]
    osim: Option<PathBuf>,
    /// With `osim`: the EMG map (CSV emg_channel,muscle), the muscles and the dofs to import.
    #[serde(default)]
    emg_map: Option<PathBuf>,
    #[serde(default)]
    muscles: Vec<String>,
    #[serde(default)]
    dofs: Vec<String>,
    /// Configuration keys (dotted) and their values for this subject.
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
}

/// `[subjects]`: subjects from a folder layout.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SubjectPattern {
    /// A path with one `*` in a folder name: every match is a subject named by its `*` part
    /// (e.g. "subjects/*/subject.toml"); a file match becomes the subject's `[subject] file`.
    pattern: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    study: StudySection,
    #[serde(default)]
    subject: Vec<SubjectEntry>,
    #[serde(default)]
    subjects: Option<SubjectPattern>,
    /// Dotted configuration keys and the values each variant takes: every combination is run.
    #[serde(default)]
    variants: BTreeMap<String, Vec<toml::Value>>,
}

/// One run of a study: a subject under a variant.
#[derive(Debug, Clone)]
pub struct StudyRun {
    /// "subject/variant", unique; what the shard is drawn from.
    pub id: String,
    /// The subject.
    pub subject: String,
    /// The variant ("base" without variants; else "key=value,key=value").
    pub variant: String,
    /// The run's configuration, validated.
    pub config: Config,
    /// FNV-1a 64 of the configuration's text and of every input's bytes: what a rerun checks.
    pub key: String,
    /// Calibrate (else run).
    pub calibrate: bool,
}

/// A study's runs and where it writes.
#[derive(Debug, Clone)]
pub struct StudyPlan {
    /// The study's name.
    pub name: String,
    /// The study's folder.
    pub output: PathBuf,
    /// Every run, in manifest order (subjects outer, variants inner).
    pub runs: Vec<StudyRun>,
    /// The variants' names, in order.
    pub variants: Vec<String>,
}

/// What a study run left in its folder beside the run's own files (`study_run.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The run.
    pub id: String,
    /// Its subject.
    pub subject: String,
    /// Its variant.
    pub variant: String,
    /// The key it was made with.
    pub key: String,
    /// "ok" or "failed".
    pub status: String,
    /// The error, when failed.
    pub error: Option<String>,
}

use crate::output::{fnv1a64 as fnv, FNV_OFFSET as FNV_START};

/// Which of `n` shards a run belongs to: from its id alone, so reordering the manifest moves
/// no run to another shard.
pub fn shard_of(id: &str, n: usize) -> usize {
    (fnv(id.as_bytes(), FNV_START) % n as u64) as usize
}

/// Set a dotted key (`a.b.c`) of a TOML table, making the tables on the way.
fn set_key(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
) -> std::result::Result<(), String> {
    let mut parts = key.split('.').peekable();
    let mut current = table;
    while let Some(part) = parts.next() {
        if parts.peek().is_none() {
            current.insert(part.to_string(), value);
            return Ok(());
        }
        let entry = current
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(format!("'{part}' of '{key}' is not a table")),
        };
    }
    Ok(())
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The subjects of a pattern with one `*` in a folder name.
fn pattern_subjects(base: &Path, pattern: &str, manifest: &Path) -> Result<Vec<SubjectEntry>> {
    let stars = pattern.matches('*').count();
    if stars != 1 {
        return Err(Error::at(
            manifest,
            "key subjects.pattern",
            format!("'{pattern}' has {stars} '*': expected one, standing for the subject's folder"),
        ));
    }
    let (before, after) = pattern.split_once('*').expect("one star");
    let parent = base.join(before);
    let (folder_prefix, parent) = match before.rsplit_once('/') {
        Some((dir, prefix)) => (prefix.to_string(), base.join(dir)),
        None => (
            before.to_string(),
            parent.parent().map(Path::to_path_buf).unwrap_or_default(),
        ),
    };
    let (folder_suffix, rest) = match after.split_once('/') {
        Some((suffix, rest)) => (suffix.to_string(), Some(rest.to_string())),
        None => (after.to_string(), None),
    };
    let mut out = Vec::new();
    let entries = std::fs::read_dir(&parent).map_err(|e| Error::io(&parent, &e))?;
    let mut names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| {
            n.starts_with(&folder_prefix)
                && n.ends_with(&folder_suffix)
                && n.len() >= folder_prefix.len() + folder_suffix.len()
        })
        .collect();
    names.sort();
    for n in names {
        let matched = parent.join(&n);
        let path = match &rest {
            Some(r) => matched.join(r),
            None => matched.clone(),
        };
        if !path.exists() {
            continue;
        }
        let name = n[folder_prefix.len()..n.len() - folder_suffix.len()].to_string();
        let is = |ext: &str| path.is_file() && path.extension().is_some_and(|x| x == ext);
        out.push(SubjectEntry {
            file: is("toml").then(|| path.clone()),
            osim: is("osim").then(|| path.clone()),
            emg_map: None,
            muscles: Vec::new(),
            dofs: Vec::new(),
            name,
            set: BTreeMap::new(),
        });
    }
    if out.is_empty() {
        return Err(Error::at(
            manifest,
            "key subjects.pattern",
            format!("'{pattern}' matches nothing under {}", parent.display()),
        ));
    }
    Ok(out)
}

/// Read a manifest and build every run's configuration (each validated as `myodyn check` would
/// read it; the data are read when the run is).
pub fn plan_study(manifest_path: &Path) -> Result<StudyPlan> {
    let text = std::fs::read_to_string(manifest_path).map_err(|e| Error::io(manifest_path, &e))?;
    let manifest: Manifest = toml::from_str(&text)
        .map_err(|e| Error::in_file(manifest_path, format!("not a study manifest: {e}")))?;
    let base = manifest_path.parent().unwrap_or(Path::new(""));
    let template_path = base.join(&manifest.study.config);
    let template = std::fs::read_to_string(&template_path).map_err(|e| {
        Error::io(&template_path, &e)
            .with_location(format!("key study.config of {}", manifest_path.display()))
    })?;
    let output = base.join(&manifest.study.output);
    let mut subjects = manifest.subject.clone();
    if let Some(p) = &manifest.subjects {
        subjects.extend(pattern_subjects(base, &p.pattern, manifest_path)?);
    }
    if subjects.is_empty() {
        return Err(Error::in_file(
            manifest_path,
            "no subjects: give [[subject]] entries (name, file, set) or [subjects] pattern",
        ));
    }
    let mut seen = std::collections::BTreeSet::new();
    for s in &subjects {
        if !seen.insert(s.name.clone()) {
            return Err(Error::in_file(
                manifest_path,
                format!("subject '{}' is listed twice", s.name),
            ));
        }
        if s.name.is_empty() || s.name.contains(['/', '\\']) {
            return Err(Error::in_file(
                manifest_path,
                format!(
                    "subject name '{}': expected a non-empty name without '/'",
                    s.name
                ),
            ));
        }
    }
    // Every combination of the variants' values.
    let mut variants: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for (key, values) in &manifest.variants {
        if values.is_empty() {
            return Err(Error::at(
                manifest_path,
                format!("key variants.{key}"),
                "an empty list: give the values the variants take",
            ));
        }
        variants = variants
            .into_iter()
            .flat_map(|v| {
                values.iter().map(move |x| {
                    let mut w = v.clone();
                    w.push((key.clone(), x.clone()));
                    w
                })
            })
            .collect();
    }
    let variant_name = |v: &[(String, toml::Value)]| {
        if v.is_empty() {
            "base".to_string()
        } else {
            v.iter()
                .map(|(k, x)| format!("{}={}", k.rsplit('.').next().unwrap_or(k), value_text(x)))
                .collect::<Vec<_>>()
                .join(",")
        }
    };
    let step_calibrate = match manifest.study.step.as_deref() {
        None => None,
        Some("calibrate") => Some(true),
        Some("run") => Some(false),
        Some(other) => {
            return Err(Error::at(
                manifest_path,
                "key study.step",
                format!("'{other}': expected calibrate or run"),
            ))
        }
    };
    let absolute = |p: &Path| -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            std::env::current_dir().unwrap_or_default().join(p)
        }
    };
    let mut runs = Vec::new();
    for s in &subjects {
        if s.file.is_some() && s.osim.is_some() {
            return Err(Error::in_file(
                manifest_path,
                format!("subject '{}': give file or osim, not both", s.name),
            ));
        }
        let file = match &s.osim {
            Some(model) => {
                // Imported once per subject into the study's folder (same bytes, same key).
                let target = output.join("subjects").join(format!("{}.toml", s.name));
                let resolve = |p: &Path| {
                    if p.is_absolute() {
                        p.to_path_buf()
                    } else {
                        base.join(p)
                    }
                };
                let imported = crate::import::import_osim(
                    &resolve(model),
                    s.muscles.clone(),
                    s.emg_map.as_deref().map(resolve).as_deref(),
                    s.dofs.clone(),
                    &target,
                )?;
                std::fs::create_dir_all(target.parent().expect("has a parent"))
                    .map_err(|e| Error::io(&target, &e))?;
                if std::fs::read_to_string(&target).ok().as_deref() != Some(imported.text.as_str())
                {
                    write_atomic(&target, imported.text.as_bytes())?;
                }
                Some(absolute(&target))
            }
            None => s.file.clone(),
        };
        for v in &variants {
            let variant = variant_name(v);
            let id = format!("{}/{}", s.name, variant);
            let filled = template.replace("{subject}", &s.name);
            let mut table: toml::Table = toml::from_str(&filled).map_err(|e| {
                Error::in_file(&template_path, format!("run '{id}': not valid TOML: {e}"))
            })?;
            let place = |e: String| Error::in_file(manifest_path, format!("run '{id}': {e}"));
            if let Some(file) = &file {
                let file = if file.is_absolute() {
                    file.clone()
                } else {
                    absolute(&base.join(file))
                };
                set_key(
                    &mut table,
                    "subject.file",
                    toml::Value::String(file.display().to_string()),
                )
                .map_err(place)?;
            }
            for (k, x) in s
                .set
                .iter()
                .map(|(k, x)| (k.clone(), x.clone()))
                .chain(v.iter().cloned())
            {
                set_key(&mut table, &k, x).map_err(place)?;
            }
            let run_dir = absolute(&output.join("runs").join(&s.name).join(&variant));
            set_key(
                &mut table,
                "output.dir",
                toml::Value::String(run_dir.display().to_string()),
            )
            .map_err(place)?;
            let text = toml::to_string(&table)
                .map_err(|e| Error::in_file(manifest_path, format!("run '{id}': {e}")))?;
            // Relative paths resolve against the template's folder, as when it is run alone.
            // The text is the template with the overrides applied: its line numbers are not
            // the template's, so the error names the run, the template and the manifest.
            let config = Config::parse(&text, &template_path).map_err(|e| {
                Error::Input(myodyn_io::Error {
                    message: format!(
                        "run '{id}' ({} with the overrides of {}): {}",
                        template_path.display(),
                        manifest_path.display(),
                        e.message
                    ),
                    path: Some(manifest_path.to_path_buf()),
                    location: e.location.filter(|l| l.starts_with("key ")),
                })
            })?;
            let calibrate = step_calibrate.unwrap_or(config.calibration.is_some());
            runs.push(StudyRun {
                id,
                subject: s.name.clone(),
                variant,
                calibrate,
                key: String::new(),
                config,
            });
            let last = runs.last_mut().expect("pushed");
            last.key = format!("{:016x}", fnv(text.as_bytes(), FNV_START));
        }
    }
    Ok(StudyPlan {
        name: manifest.study.name,
        output: absolute(&output),
        variants: variants.iter().map(|v| variant_name(v)).collect(),
        runs,
    })
}

/// The run's key with its inputs: the configuration's text and every input file's bytes.
fn run_key(run: &StudyRun) -> String {
    let mut hash = u64::from_str_radix(&run.key, 16).unwrap_or(FNV_START);
    let inputs = run.config.input_files();
    for p in &inputs {
        hash = fnv(p.display().to_string().as_bytes(), hash);
        match std::fs::read(p) {
            Ok(bytes) => hash = fnv(&bytes, hash),
            Err(_) => hash = fnv(b"missing", hash),
        }
    }
    format!("{hash:016x}")
}

fn record_path(run: &StudyRun) -> PathBuf {
    run.config.output.dir.join("study_run.json")
}

fn read_record(run: &StudyRun) -> Option<RunRecord> {
    let text = std::fs::read_to_string(record_path(run)).ok()?;
    serde_json::from_str(&text).ok()
}

/// How a study invocation went.
#[derive(Debug, Clone, Default)]
pub struct StudyProgress {
    /// Runs in this shard.
    pub in_shard: usize,
    /// Runs done now.
    pub done: usize,
    /// Runs skipped: their folder holds the same configuration and inputs.
    pub skipped: usize,
    /// Runs that failed now: (id, error).
    pub failed: Vec<(String, String)>,
}

/// Run the study's runs of shard `shard` = (i, n) (all with `None`), at most `jobs` at a time
/// (each run's own stages share the same threads), skipping runs that are up to date unless
/// `force`. Per-run lines go to `study.log` in the study's folder; `progress` is called after
/// each run with (finished, total).
pub fn run_study(
    plan: &StudyPlan,
    shard: Option<(usize, usize)>,
    force: bool,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<StudyProgress> {
    std::fs::create_dir_all(&plan.output).map_err(|e| {
        Error::in_file(&plan.output, format!("cannot create the study folder: {e}"))
    })?;
    let log_path = plan.output.join(match shard {
        Some((i, n)) => format!("study_shard_{i}_of_{n}.log"),
        None => "study.log".to_string(),
    });
    let log = Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
            .map_err(|e| Error::io(&log_path, &e))?,
    );
    let mine: Vec<&StudyRun> = plan
        .runs
        .iter()
        .filter(|r| shard.is_none_or(|(i, n)| shard_of(&r.id, n) == i))
        .collect();
    let mut outcome = StudyProgress {
        in_shard: mine.len(),
        ..Default::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| Error::new(format!("cannot start {jobs} threads: {e}")))?;
    // Hashing the inputs reads every file: in parallel too.
    let keys: Vec<String> = pool.install(|| mine.par_iter().map(|r| run_key(r)).collect());
    let todo: Vec<(&StudyRun, &String)> = mine
        .iter()
        .zip(&keys)
        .filter(|(r, k)| {
            force || !read_record(r).is_some_and(|rec| rec.status == "ok" && rec.key == **k)
        })
        .map(|(r, k)| (*r, k))
        .collect();
    outcome.skipped = mine.len() - todo.len();
    let finished = std::sync::atomic::AtomicUsize::new(outcome.skipped);
    let total = mine.len();
    progress(outcome.skipped, total);
    let results: Vec<(String, Option<String>)> = pool.install(|| {
        todo.par_iter()
            .map(|(run, key)| {
                let started = std::time::Instant::now();
                let result = if run.calibrate {
                    crate::plan::Plan::build(run.config.clone(), crate::plan::Purpose::Calibrate)
                        .and_then(|p| {
                            let outcome =
                                crate::modes::calibrate::calibrate_showing_progress(&p, false)?;
                            crate::pipeline::write(&p, outcome, "calibrate")
                        })
                } else {
                    crate::pipeline::run(&run.config)
                };
                let error = result.err().map(|e| e.to_string());
                let record = RunRecord {
                    id: run.id.clone(),
                    subject: run.subject.clone(),
                    variant: run.variant.clone(),
                    key: (*key).clone(),
                    status: if error.is_none() { "ok" } else { "failed" }.into(),
                    error: error.clone(),
                };
                let dir = &run.config.output.dir;
                let written = std::fs::create_dir_all(dir)
                    .map_err(|e| Error::io(dir, &e))
                    .and_then(|_| {
                        let text = serde_json::to_string_pretty(&record)
                            .map_err(|e| Error::json("study_run.json", e))?;
                        Ok(write_atomic(&record_path(run), text.as_bytes())?)
                    });
                let error = match (error, written) {
                    (Some(e), _) => Some(e),
                    (None, Err(e)) => Some(e.to_string()),
                    (None, Ok(())) => None,
                };
                if let Ok(mut f) = log.lock() {
                    use std::io::Write as _;
                    let _ = writeln!(
                        f,
                        "{} {:.2} s {}",
                        run.id,
                        started.elapsed().as_secs_f64(),
                        error
                            .as_deref()
                            .map(|e| format!("FAILED: {e}"))
                            .unwrap_or_else(|| "ok".into())
                    );
                }
                let n = finished.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
                progress(n, total);
                (run.id.clone(), error)
            })
            .collect()
    });
    for (id, error) in results {
        match error {
            Some(e) => outcome.failed.push((id, e)),
            None => outcome.done += 1,
        }
    }
    Ok(outcome)
}

/// One row of study.csv.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyRow {
    /// Subject.
    pub subject: String,
    /// Variant.
    pub variant: String,
    /// Trial.
    pub trial: String,
    /// calibration / validation / "".
    pub role: String,
    /// Degree of freedom.
    pub dof: String,
    /// RMSE (N·m).
    pub rmse_nm: Option<f64>,
    /// nRMSE.
    pub nrmse: Option<f64>,
    /// R².
    pub r_squared: Option<f64>,
    /// Pearson r.
    pub pearson_r: Option<f64>,
    /// R² without the flagged cycles.
    pub r_squared_without_flagged: Option<f64>,
    /// RMSE without the flagged cycles (N·m).
    pub rmse_without_flagged_nm: Option<f64>,
    /// nRMSE without the flagged cycles.
    pub nrmse_without_flagged: Option<f64>,
    /// Pearson r without the flagged cycles.
    pub pearson_r_without_flagged: Option<f64>,
}

/// One calibrated parameter of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterRow {
    /// Subject.
    pub subject: String,
    /// Variant.
    pub variant: String,
    /// Parameter.
    pub parameter: String,
    /// Calibrated value.
    pub calibrated: f64,
    /// 95 % CI half width.
    pub ci95_half_width: f64,
}

/// The study's gathered results.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Gathered {
    /// Agreement rows.
    pub rows: Vec<StudyRow>,
    /// Calibrated parameters.
    pub parameters: Vec<ParameterRow>,
    /// Runs that failed (id, error) or have no results yet (id, "not run").
    pub missing: Vec<(String, String)>,
}

fn read_json(path: &Path) -> Option<Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// Merge every run folder of the plan (whichever shard made it) into the study's results.
pub fn gather(plan: &StudyPlan) -> Gathered {
    let mut out = Gathered::default();
    for run in &plan.runs {
        let dir = &run.config.output.dir;
        match read_record(run) {
            Some(r) if r.status == "ok" => {}
            Some(r) => {
                out.missing
                    .push((run.id.clone(), r.error.unwrap_or_else(|| "failed".into())));
                continue;
            }
            None => {
                out.missing.push((run.id.clone(), "not run".into()));
                continue;
            }
        }
        let Some(metrics) = read_json(&dir.join("metrics.json")) else {
            out.missing.push((run.id.clone(), "no metrics.json".into()));
            continue;
        };
        for t in metrics["trials"].as_array().into_iter().flatten() {
            for d in t["dofs"].as_array().into_iter().flatten() {
                let w = &d["without_flagged_cycles"];
                out.rows.push(StudyRow {
                    subject: run.subject.clone(),
                    variant: run.variant.clone(),
                    trial: t["trial"].as_str().unwrap_or_default().into(),
                    role: t["role"].as_str().unwrap_or_default().into(),
                    dof: d["dof"].as_str().unwrap_or_default().into(),
                    rmse_nm: d["rmse_nm"].as_f64(),
                    nrmse: d["nrmse"].as_f64(),
                    r_squared: d["r_squared"].as_f64(),
                    pearson_r: d["pearson_r"].as_f64(),
                    r_squared_without_flagged: w["r_squared"].as_f64(),
                    rmse_without_flagged_nm: w["rmse_nm"].as_f64(),
                    nrmse_without_flagged: w["nrmse"].as_f64(),
                    pearson_r_without_flagged: w["pearson_r"].as_f64(),
                });
            }
        }
        if let Some(c) = read_json(&dir.join("calibration.json")) {
            for p in c["parameters"].as_array().into_iter().flatten() {
                out.parameters.push(ParameterRow {
                    subject: run.subject.clone(),
                    variant: run.variant.clone(),
                    parameter: p["parameter"].as_str().unwrap_or_default().into(),
                    calibrated: p["calibrated"].as_f64().unwrap_or(f64::NAN),
                    ci95_half_width: p["ci95_half_width"].as_f64().unwrap_or(f64::NAN),
                });
            }
        }
    }
    out
}

fn cell(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// Write study.csv, study_parameters.csv, study.json and study.html; returns the summary.
pub fn write_gathered(plan: &StudyPlan, gathered: &Gathered) -> Result<String> {
    let mut csv = String::from("subject,variant,trial,role,dof,rmse_nm,nrmse,r_squared,pearson_r,rmse_without_flagged_nm,nrmse_without_flagged,r_squared_without_flagged,pearson_r_without_flagged\n");
    for r in &gathered.rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.subject,
            r.variant,
            r.trial,
            r.role,
            r.dof,
            cell(r.rmse_nm),
            cell(r.nrmse),
            cell(r.r_squared),
            cell(r.pearson_r),
            cell(r.rmse_without_flagged_nm),
            cell(r.nrmse_without_flagged),
            cell(r.r_squared_without_flagged),
            cell(r.pearson_r_without_flagged)
        ));
    }
    let mut parameters = String::from("subject,variant,parameter,calibrated,ci95_half_width\n");
    for p in &gathered.parameters {
        parameters.push_str(&format!(
            "{},{},{},{},{}\n",
            p.subject, p.variant, p.parameter, p.calibrated, p.ci95_half_width
        ));
    }
    let json = serde_json::json!({
        "study": plan.name,
        "runs": plan.runs.len(),
        "variants": plan.variants,
        "rows": gathered.rows,
        "parameters": gathered.parameters,
        "failed_or_missing": gathered.missing.iter().map(|(id, e)| serde_json::json!({"run": id, "error": e})).collect::<Vec<_>>(),
    });
    let json_text =
        serde_json::to_string_pretty(&json).map_err(|e| Error::json("study.json", e))?;
    let html = crate::study_report::render(plan, gathered);
    for (name, text) in [
        ("study.csv", csv.as_str()),
        ("study_parameters.csv", parameters.as_str()),
        ("study.json", json_text.as_str()),
        ("study.html", html.as_str()),
    ] {
        write_atomic(&plan.output.join(name), text.as_bytes())?;
    }
    let mut out = format!(
        "study '{}': {} runs, {} rows, {} parameters gathered\n",
        plan.name,
        plan.runs.len(),
        gathered.rows.len(),
        gathered.parameters.len()
    );
    for (id, e) in &gathered.missing {
        out.push_str(&format!("not in the results: {id}: {e}\n"));
    }
    out.push_str(&format!(
        "wrote {} (study.csv, study_parameters.csv, study.json, study.html)\n",
        plan.output.display()
    ));
    Ok(out)
}
