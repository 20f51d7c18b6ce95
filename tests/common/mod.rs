//! Helpers shared by the integration tests.
#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// An empty scratch folder `target/tmp/<group>/<name>`.
pub fn scratch_in(group: &str, name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(group)
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A copy of an example configuration in `dir` that reads the repository's data and subjects
/// and writes its runs under `dir/runs`, edited by `edit`.
pub fn config_copy(example: &str, dir: &Path, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(root().join("configs").join(example)).unwrap();
    let text = text
        .replace("\"../data/", &format!("\"{}/data/", root().display()))
        .replace(
            "\"subjects/",
            &format!("\"{}/configs/subjects/", root().display()),
        )
        .replace("\"../runs/", &format!("\"{}/runs/", dir.display()));
    let path = dir.join(example);
    std::fs::write(&path, edit(text)).unwrap();
    path
}

/// Run the `myodyn` binary: (success, stdout, stderr).
pub fn myodyn(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_myodyn"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

pub fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

pub fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The seed's elbow simulated into `dir/sim` (`myodyn simulate` of configs/vilimek_elbow.toml),
/// and a copy of `example` in `dir` that reads it.
pub fn simulated_elbow(dir: &Path, example: &str) -> PathBuf {
    let sim_config = config_copy("vilimek_elbow.toml", dir, |t| t);
    let sim = dir.join("sim");
    let (ok, _, err) = myodyn(&[
        "simulate",
        sim_config.to_str().unwrap(),
        "-o",
        sim.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    config_copy(example, dir, |t| {
        t.replace(
            &format!("\"{}/runs/vilimek_sim/", dir.display()),
            &format!("\"{}/sim/", dir.display()),
        )
    })
}

/// A copy of `example` in `dir` whose subject file is `subject` (the text of an edited
/// subject, written to `dir/subject.toml`); `shipped` is the subject file the example names.
pub fn config_with_subject(example: &str, dir: &Path, shipped: &str, subject: &str) -> PathBuf {
    let subject_path = dir.join("subject.toml");
    std::fs::write(&subject_path, subject).unwrap();
    config_copy(example, dir, |t| {
        t.replace(
            &format!("{}/configs/subjects/{shipped}", root().display()),
            &subject_path.display().to_string(),
        )
    })
}

/// A trial's entry in a run's metrics.json.
pub fn metrics_trial<'a>(metrics: &'a Value, trial: &str) -> &'a Value {
    metrics["trials"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["trial"] == trial)
        .unwrap_or_else(|| panic!("no trial {trial} in metrics.json"))
}

/// A trial's dof entry in a run's metrics.json (RMSE, R², r, ...).
pub fn metrics_dof<'a>(metrics: &'a Value, trial: &str, dof: &str) -> &'a Value {
    metrics_trial(metrics, trial)["dofs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|d| d["dof"] == dof)
        .unwrap_or_else(|| panic!("no dof {dof} of {trial} in metrics.json"))
}
