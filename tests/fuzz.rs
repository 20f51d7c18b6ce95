//! The fuzz harness: mutants of the shipped files (byte flips, truncations, duplicated and
//! deleted lines, numbers replaced by NaN, 1e308, −0 or nothing) through the readers, the
//! configuration and subject parsers, and the whole pipeline in-process (`Plan::build` then
//! `pipeline::compute`). Each mutant must end in a result or in an error that names the input;
//! a panic fails the harness with the mutant that caused it; a result's tables must hold no
//! NaN or infinity.
//!
//! Stable Rust, no fuzzing engine: a seeded generator, so a failure reproduces. Budget and seed
//! from the environment:
//!
//! ```sh
//! MYODYN_FUZZ_SECONDS=1800 cargo test --release --test fuzz -- --nocapture   # 30 minutes
//! MYODYN_FUZZ_SEED=7 cargo test --release --test fuzz -- --nocapture
//! ```
//!
//! Default: 20 seconds (`cargo test`); `.ci/run` runs it for longer.

mod common;
use common::*;
use myodyn::plan::{Plan, Purpose};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// xorshift64*: deterministic for a seed.
struct Random(u64);

impl Random {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One mutation of a file's bytes, described for a failure message.
fn mutate(bytes: &[u8], random: &mut Random, text: bool) -> (Vec<u8>, String) {
    let mut out = bytes.to_vec();
    let kind = random.below(if text { 6 } else { 3 });
    let at = random.below(out.len().max(1));
    match kind {
        0 => {
            let value = random.next() as u8;
            if let Some(b) = out.get_mut(at) {
                *b = value;
            }
            (out, format!("byte {at} = {value:#x}"))
        }
        1 => {
            out.truncate(at);
            (out, format!("cut at byte {at}"))
        }
        2 => {
            // Two bytes at once: a float's exponent bytes.
            for (k, value) in [(0, 0x80u8), (1, 0x7f)] {
                if let Some(b) = out.get_mut(at + k) {
                    *b = value;
                }
            }
            (out, format!("bytes {at}.. = 0x80 0x7f"))
        }
        _ => {
            let text = String::from_utf8_lossy(bytes).into_owned();
            let lines: Vec<&str> = text.split('\n').collect();
            let line = random.below(lines.len());
            let mut lines: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
            let what = match kind {
                3 => {
                    let copy = lines[line].clone();
                    lines.insert(line, copy);
                    format!("line {} duplicated", line + 1)
                }
                4 => {
                    lines.remove(line);
                    format!("line {} deleted", line + 1)
                }
                _ => {
                    // A number of the line replaced by NaN, 1e308, -0 or nothing.
                    let replacement = ["NaN", "1e308", "-0", "", "inf", "-1e308"][random.below(6)];
                    let cells: Vec<&str> = lines[line].split(['\t', ',', ' ']).collect();
                    let numeric: Vec<usize> = (0..cells.len())
                        .filter(|&i| cells[i].trim().parse::<f64>().is_ok())
                        .collect();
                    if numeric.is_empty() {
                        return (out, "unchanged".into());
                    }
                    let cell = numeric[random.below(numeric.len())];
                    let old = cells[cell].to_string();
                    lines[line] = lines[line].replacen(&old, replacement, 1);
                    format!("line {}: '{old}' → '{replacement}'", line + 1)
                }
            };
            (lines.join("\n").into_bytes(), what)
        }
    }
}

/// Every table of an outcome holds finite numbers only.
fn finite_outcome(outcome: &myodyn::output::Outcome) -> Result<(), String> {
    for (folder, stem, table) in &outcome.tables {
        for (label, column) in table.labels().iter().zip(table.columns()) {
            if let Some(v) = column.iter().find(|v| !v.is_finite()) {
                return Err(format!(
                    "{}/{stem} column {label} holds {v}",
                    folder.display()
                ));
            }
        }
    }
    Ok(())
}

/// What a target did with a mutant: fine, or the reason it is a defect.
type Verdict = Result<(), String>;

/// The seeds: (file, how it is used).
#[derive(Clone, Copy)]
enum Target {
    /// A table read on its own.
    Table,
    /// A configuration parsed.
    Config,
    /// A subject file parsed.
    Subject,
    /// An input of an example run through the pipeline: (example config, the config's path
    /// to replace).
    Pipeline(&'static str, &'static str),
    /// A file of the gait2392 coordinate sweep, fitted by `myodyn fit-paths`.
    Sweep,
    /// A study manifest, planned (every run's configuration built).
    Study,
}

/// The simulated seven-muscle elbow (polynomial paths, raw EMG, MVC trials) as a pipeline target.
const SIMULATED_ELBOW: &str = "simulated elbow";

/// An example cut down so that a mutant runs in a fraction of a second: the gait examples keep
/// their first trial, 2 s of it.
fn fuzz_sized(example: &str, text: String) -> String {
    if !example.starts_with("gait_lowerlimb") {
        return text;
    }
    // Tables by their header lines; the calibration's go (its trials are cut), and every trial
    // but the first.
    let mut kept = String::new();
    let (mut keep, mut trials) = (true, 0);
    for line in text.lines() {
        if line.starts_with('[') {
            trials += usize::from(line.starts_with("[[trial]]"));
            keep = !line.contains("calibration") && trials <= 1 || line.starts_with("[output]");
            if line.starts_with("[[trial]]") && trials > 1 {
                keep = false;
            }
        }
        if keep {
            kept.push_str(line);
            kept.push('\n');
        }
    }
    kept.replace("stop_s = 29.0", "stop_s = 21.0")
}

fn run_one(target: Target, original: &Path, mutant: &Path, dir: &Path, case: usize) -> Verdict {
    let name = mutant.file_name().unwrap().to_string_lossy().into_owned();
    let names_input = |message: &str, inputs: &[&str]| -> Verdict {
        if inputs.iter().any(|i| message.contains(i)) {
            Ok(())
        } else {
            Err(format!("the error names no input ({inputs:?}): {message}"))
        }
    };
    match target {
        Target::Table => match myodyn_io::read_table(mutant, &Default::default()) {
            Ok(table) => {
                for (label, column) in table.labels().iter().zip(table.columns()) {
                    if let Some(v) = column.iter().find(|v| !v.is_finite()) {
                        return Err(format!("read a table with {v} in column {label}"));
                    }
                }
                Ok(())
            }
            Err(e) => names_input(&e.to_string(), &[&name]),
        },
        Target::Config => {
            let text = std::fs::read_to_string(mutant).unwrap_or_default();
            match myodyn_io::config::Config::parse(&text, mutant) {
                Ok(_) => Ok(()),
                Err(e) => names_input(&e.to_string(), &[&name]),
            }
        }
        Target::Subject => {
            let text = String::from_utf8_lossy(&std::fs::read(mutant).unwrap()).into_owned();
            match myodyn_model::Subject::parse(&text, &name) {
                Ok(_) => Ok(()),
                Err(e) => names_input(&e.to_string(), &[&name]),
            }
        }
        Target::Sweep => {
            // The fixture's sweep with this one file replaced by the mutant.
            let sweep = dir.join(format!("sweep_{case}"));
            let fixture = root().join("tests/fixtures/gait2392_sweep");
            std::fs::create_dir_all(&sweep).unwrap();
            for entry in std::fs::read_dir(&fixture).unwrap() {
                let p = entry.unwrap().path();
                std::fs::copy(&p, sweep.join(p.file_name().unwrap())).unwrap();
            }
            std::fs::copy(mutant, sweep.join(original.file_name().unwrap())).unwrap();
            let subject = root().join("configs/subjects/gait2392_right_leg.toml");
            match myodyn::paths::fit_paths(&sweep, &subject, 4) {
                Ok(fitted) => {
                    for (muscle, fit) in &fitted.fits {
                        let values = fit
                            .path
                            .terms
                            .iter()
                            .map(|t| t.0)
                            .chain([fit.length_rms_m, fit.moment_arm_rms_m]);
                        if values.into_iter().any(|v| !v.is_finite()) {
                            return Err(format!("a non-finite fit of {muscle}"));
                        }
                    }
                    Ok(())
                }
                Err(e) => names_input(
                    &e.to_string(),
                    &[original.file_name().unwrap().to_str().unwrap(), "sweep_"],
                ),
            }
        }
        Target::Study => match myodyn::study::plan_study(mutant) {
            Ok(_) => Ok(()),
            Err(e) => names_input(&e.to_string(), &[&name, "template.toml"]),
        },
        Target::Pipeline(example, replaced) => {
            let edit = |t: String| {
                fuzz_sized(example, t)
                    .replace(
                        &original.display().to_string(),
                        &mutant.display().to_string(),
                    )
                    .replace(
                        &format!("{}/runs/", dir.display()),
                        &format!("{}/runs/{case}/", dir.display()),
                    )
            };
            let config_path = if example == SIMULATED_ELBOW {
                // The seed's elbow simulated once into `dir/sim`, its configuration beside it.
                let text = std::fs::read_to_string(dir.join("vilimek_elbow.toml")).unwrap();
                let path = dir.join(format!("simulated_{case}.toml"));
                std::fs::write(&path, edit(text)).unwrap();
                path
            } else {
                config_copy(example, dir, edit)
            };
            let _ = replaced;
            let config = match myodyn_io::config::Config::load(&config_path) {
                Ok(c) => c,
                Err(e) => return Err(format!("the example's configuration failed: {e}")),
            };
            let config_name = config_path
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            let result =
                Plan::build(config, Purpose::Run).and_then(|plan| myodyn::pipeline::compute(&plan));
            match result {
                Ok(outcome) => finite_outcome(&outcome),
                Err(e) => names_input(&e.to_string(), &[&name, &config_name]),
            }
        }
    }
}

#[test]
fn mutants_of_the_shipped_files_end_in_a_result_or_an_error_naming_the_input() {
    let seconds: f64 = std::env::var("MYODYN_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    let seed: u64 = std::env::var("MYODYN_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2007);
    // One folder per process: two harnesses at once must not share their mutants.
    let dir = scratch_in("fuzz", &format!("mutants-{}", std::process::id()));
    let data = root().join("data");
    simulated_elbow(&dir, "vilimek_elbow.toml");
    // A study of two subjects and two variants over the arm26 example.
    config_copy("arm26_elbow_so.toml", &dir, |t| t);
    std::fs::rename(dir.join("arm26_elbow_so.toml"), dir.join("template.toml")).unwrap();
    std::fs::write(
        dir.join("study.toml"),
        "[study]\nname = \"fuzzed\"\nconfig = \"template.toml\"\noutput = \"study_out\"\nstep = \"run\"\n\n[[subject]]\nname = \"one\"\nset = { \"static_optimization.reserve_weight\" = 100.0 }\n\n[[subject]]\nname = \"two\"\n\n[variants]\n\"static_optimization.criterion\" = [\"activation_squared\", \"stress_cubed\"]\n",
    )
    .unwrap();
    let seeds: Vec<(PathBuf, Target)> = vec![
        (data.join("c3d/gait_emg.c3d"), Target::Table),
        (data.join("c3d/mega.c3d"), Target::Table),
        (
            data.join("arm26/arm26_InverseDynamics_filtered.sto"),
            Target::Table,
        ),
        (data.join("arm26/arm26_CMC_controls.sto"), Target::Table),
        (data.join("c3d/analog_channels.csv"), Target::Table),
        (
            root().join("tests/fixtures/emgworks_export.csv"),
            Target::Table,
        ),
        (
            root().join("tests/fixtures/nexus_export.csv"),
            Target::Table,
        ),
        (
            root().join("tests/fixtures/discover_export.csv"),
            Target::Table,
        ),
        (root().join("configs/gait_lowerlimb.toml"), Target::Config),
        (root().join("configs/vilimek_elbow.toml"), Target::Config),
        (
            root().join("configs/subjects/gait2392_right_leg.toml"),
            Target::Subject,
        ),
        (root().join("configs/subjects/arm26.toml"), Target::Subject),
        (
            data.join("arm26/muscle_tendon_lengths.sto"),
            Target::Pipeline("arm26_elbow_so.toml", "muscle_tendon_lengths"),
        ),
        (
            data.join("arm26/arm26_InverseDynamics_filtered.sto"),
            Target::Pipeline("arm26_elbow_so.toml", "inverse_dynamics"),
        ),
        (
            data.join("arm26/moment_arms_r_elbow_flex.sto"),
            Target::Pipeline("arm26_elbow.toml", "moment_arms"),
        ),
        (
            data.join("arm26/arm26_CMC_controls.sto"),
            Target::Pipeline("arm26_elbow.toml", "emg"),
        ),
        (
            root().join("configs/subjects/arm26.toml"),
            Target::Pipeline("arm26_elbow.toml", "subject"),
        ),
        (
            data.join("arm26/arm26_InverseKinematics.mot"),
            Target::Pipeline("arm26_elbow.toml", "kinematics"),
        ),
        // Real gait data, EMG-driven with OpenSim tables, one trial of 2 s.
        (
            data.join("gait_lowerlimb/walk36/emgFilt.sto"),
            Target::Pipeline("gait_lowerlimb.toml", "emg"),
        ),
        (
            data.join("gait_lowerlimb/walk36/ik.sto"),
            Target::Pipeline("gait_lowerlimb.toml", "kinematics"),
        ),
        (
            data.join("gait_lowerlimb/walk36/id.sto"),
            Target::Pipeline("gait_lowerlimb.toml", "inverse_dynamics"),
        ),
        (
            data.join("gait_lowerlimb/walk36/muscle_tendon_lengths.sto"),
            Target::Pipeline("gait_lowerlimb.toml", "muscle_tendon_lengths"),
        ),
        (
            data.join("gait_lowerlimb/walk36/moment_arms_knee_angle_r.sto"),
            Target::Pipeline("gait_lowerlimb.toml", "moment_arms"),
        ),
        (
            root().join("configs/subjects/gait2392_right_leg.toml"),
            Target::Pipeline("gait_lowerlimb.toml", "subject"),
        ),
        (
            data.join("gait_lowerlimb/walk36/muscle_tendon_velocities.sto"),
            Target::Pipeline("gait_lowerlimb_so.toml", "muscle_tendon_velocities"),
        ),
        (
            data.join("gait_lowerlimb/walk36/emgFilt.sto"),
            Target::Pipeline("gait_lowerlimb_assisted.toml", "emg"),
        ),
        // Raw C3D EMG through the seed protocol.
        (
            data.join("c3d/gait_emg.c3d"),
            Target::Pipeline("gait_c3d_emg.toml", "emg"),
        ),
        // Simulated raw EMG, MVC files and kinematics through polynomial paths.
        (
            dir.join("sim/trial_1/emg.sto"),
            Target::Pipeline(SIMULATED_ELBOW, "emg"),
        ),
        (
            dir.join("sim/mvc.sto"),
            Target::Pipeline(SIMULATED_ELBOW, "mvc"),
        ),
        (
            dir.join("sim/trial_1/kinematics.mot"),
            Target::Pipeline(SIMULATED_ELBOW, "kinematics"),
        ),
        (
            root().join("configs/subjects/vilimek_elbow.toml"),
            Target::Pipeline(SIMULATED_ELBOW, "subject"),
        ),
        (
            root().join("tests/fixtures/gait2392_sweep/coordinates.sto"),
            Target::Sweep,
        ),
        (
            root().join("tests/fixtures/gait2392_sweep/moment_arms_knee_angle_r.sto"),
            Target::Sweep,
        ),
        (dir.join("study.toml"), Target::Study),
    ];
    let originals: Vec<Vec<u8>> = seeds
        .iter()
        .map(|(p, _)| std::fs::read(p).unwrap())
        .collect();
    // Panics are the harness's findings, caught and reported with their mutant.
    std::panic::set_hook(Box::new(|_| {}));
    let mut random = Random(seed.max(1));
    let started = Instant::now();
    let mut mutants = 0usize;
    let mut defects: Vec<String> = Vec::new();
    while started.elapsed() < Duration::from_secs_f64(seconds) && defects.len() < 10 {
        let k = random.below(seeds.len());
        let (path, target) = &seeds[k];
        let text = path.extension() != Some(std::ffi::OsStr::new("c3d"));
        let (bytes, what) = mutate(&originals[k], &mut random, text);
        let mutant = dir
            .join(format!("m{}", mutants % 8))
            .join(path.file_name().unwrap());
        std::fs::create_dir_all(mutant.parent().unwrap()).unwrap();
        std::fs::write(&mutant, &bytes).unwrap();
        let case = mutants % 8;
        let verdict = catch_unwind(AssertUnwindSafe(|| {
            run_one(*target, path, &mutant, &dir, case)
        }))
        .unwrap_or_else(|panic| {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!("panicked: {message}"))
        });
        if let Err(defect) = verdict {
            defects.push(format!(
                "{} ({what}, mutant {mutants} of seed {seed}): {defect}",
                path.display()
            ));
        }
        mutants += 1;
    }
    let _ = std::panic::take_hook();
    let elapsed = started.elapsed().as_secs_f64();
    println!(
        "fuzz: {mutants} mutants in {elapsed:.1} s ({:.0} per second), seed {seed}, {} defects",
        mutants as f64 / elapsed,
        defects.len()
    );
    assert!(defects.is_empty(), "defects:\n{}", defects.join("\n"));
    assert!(mutants > 50, "only {mutants} mutants in {seconds} s");
}
