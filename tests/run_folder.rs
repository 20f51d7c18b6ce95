//! A run folder is one unit: written whole into a staging folder and swapped in, so a failed
//! run leaves the previous folder exactly as it was, a calibration and a plain run never mix,
//! a folder myodyn did not write is never replaced, and run.json says what the folder holds.

mod common;
use common::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Every file below `dir` with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                out.insert(
                    e.path().strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(e.path()).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn a_run_that_fails_while_writing_leaves_the_previous_folder_as_it_was() {
    use myodyn::output::{write, Outcome, Provenance};
    let dir = scratch_in("run_folder", "fails_while_writing");
    let config = config_copy("arm26_elbow_so.toml", &dir, |t| t);
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let run = dir.join("runs/arm26_elbow_so");
    let before = snapshot(&run);
    assert!(before.contains_key(Path::new("run.json")));
    // An outcome whose second table cannot be written (a NaN is refused by the writer).
    let good =
        myodyn_io::Table::new(vec![0.0, 0.01], vec!["a".into()], vec![vec![1.0, 2.0]]).unwrap();
    let bad = myodyn_io::Table::new(vec![0.0, 0.01], vec!["a".into()], vec![vec![1.0, f64::NAN]])
        .unwrap();
    let outcome = Outcome {
        summary: String::new(),
        tables: vec![("t".into(), "good", good), ("t".into(), "bad", bad)],
        ..Outcome::default()
    };
    let provenance = Provenance {
        command: "run",
        config: config.clone(),
        inputs: Vec::new(),
    };
    let err = write(
        &run,
        myodyn_io::config::TableFormat::Sto,
        &outcome,
        &provenance,
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("NaN"), "{err}");
    assert_eq!(snapshot(&run), before, "the previous run folder changed");
    let leftovers: Vec<_> = std::fs::read_dir(dir.join("runs"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "staging left behind: {leftovers:?}");
}

#[test]
fn calibrate_and_run_never_mix_in_one_folder_and_run_json_says_what_is_there() {
    let dir = scratch_in("run_folder", "no_mixing");
    let config = config_copy("gait_lowerlimb.toml", &dir, |t| t);
    let run = dir.join("runs/gait_lowerlimb");
    // A stale staging folder of a killed run, and a stale temporary file inside the folder.
    std::fs::create_dir_all(dir.join("runs/.gait_lowerlimb.staging-1")).unwrap();
    let (ok, _, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(run.join("calibration.json").exists());
    std::fs::write(run.join(".moments.sto.tmp-1"), b"stale").unwrap();
    assert!(!dir.join("runs/.gait_lowerlimb.staging-1").exists());
    let manifest = json(&run.join("run.json"));
    assert_eq!(manifest["command"], "calibrate");
    let files: Vec<&str> = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in [
        "calibration.json",
        "calibrated_subject.toml",
        "metrics.json",
        "report.html",
    ] {
        assert!(files.contains(&f), "run.json lists {files:?}");
    }
    assert!(manifest["inputs"].as_array().unwrap().len() >= 10);
    assert_eq!(manifest["config"]["fnv1a64"].as_str().unwrap().len(), 16);
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        !run.join("calibration.json").exists() && !run.join("calibrated_subject.toml").exists(),
        "a plain run kept the calibration's files"
    );
    assert!(
        !run.join(".moments.sto.tmp-1").exists(),
        "a stale temporary file stayed"
    );
    assert_eq!(json(&run.join("run.json"))["command"], "run");
}

#[test]
fn a_folder_myodyn_did_not_write_is_never_replaced() {
    let dir = scratch_in("run_folder", "foreign");
    std::fs::create_dir_all(dir.join("mine")).unwrap();
    std::fs::write(dir.join("mine/thesis.docx"), b"years of work").unwrap();
    let config = config_copy("arm26_elbow_so.toml", &dir, |t| {
        t.replace(
            &format!("\"{}/runs/arm26_elbow_so\"", dir.display()),
            &format!("\"{}/mine\"", dir.display()),
        )
    });
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(!ok, "the run replaced a foreign folder");
    assert!(
        err.contains("mine") && err.contains("not written by myodyn"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(dir.join("mine/thesis.docx")).unwrap(),
        b"years of work"
    );
}
