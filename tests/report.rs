//! The report: it parses as HTML, holds one moment plot per degree of freedom, and its summary
//! numbers are those of metrics.json; `myodyn report` rebuilds it.

mod common;
use common::*;

use serde_json::Value;
use std::path::Path;

fn run_example(example: &str, dir: &Path) {
    let text = std::fs::read_to_string(root().join("configs").join(example))
        .unwrap()
        .replace("\"../data/", &format!("\"{}/data/", root().display()))
        .replace(
            "\"subjects/",
            &format!("\"{}/configs/subjects/", root().display()),
        )
        .replace("\"../runs/", &format!("\"{}/runs/", dir.display()));
    let config = dir.join(example);
    std::fs::write(&config, text).unwrap();
    let (ok, out, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("report.html"));
}

fn check_report(run: &Path) {
    let html = std::fs::read_to_string(run.join("report.html")).unwrap();
    let dom = tl::parse(&html, tl::ParserOptions::default()).expect("report.html parses");
    let parser = dom.parser();
    let metrics: Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    let trials = metrics["trials"].as_array().unwrap();
    let dof_count: usize = trials
        .iter()
        .map(|t| t["dofs"].as_array().unwrap().len())
        .sum();
    let plots = dom.query_selector("div[data-dof-plot]").unwrap().count();
    assert_eq!(
        plots, dof_count,
        "one moment plot (with its scatter) per trial and dof"
    );
    let svgs = dom.query_selector("svg").unwrap().count();
    assert!(svgs >= 2 * dof_count + 3 * trials.len(), "{svgs} plots");
    assert!(!html.contains("NaN"), "no NaN anywhere in the report");
    assert!(
        !html.contains("http://")
            || html.matches("http://").count()
                == html.matches("xmlns=\"http://www.w3.org/2000/svg\"").count(),
        "no network references"
    );
    // With [cycles], one more row per trial and dof: the agreement without flagged cycles.
    let excluded: Vec<_> = dom
        .query_selector("tr[data-excluded-trial]")
        .unwrap()
        .collect();
    let with_cycles = trials
        .iter()
        .flat_map(|t| t["dofs"].as_array().unwrap())
        .filter(|d| d["without_flagged_cycles"].is_object())
        .count();
    assert_eq!(excluded.len(), with_cycles);
    // The row's (trial, dof) attributes and that dof's entry in metrics.json.
    let entry = |tag: &tl::HTMLTag, trial_key: &str, dof_key: &str| {
        let attr = |k: &str| {
            tag.attributes()
                .get(k)
                .flatten()
                .unwrap()
                .as_utf8_str()
                .to_string()
        };
        let (trial, dof) = (attr(trial_key), attr(dof_key));
        let found = metrics_dof(&metrics, &trial, &dof).clone();
        (trial, dof, found)
    };
    for row in excluded {
        let tag = row.get(parser).unwrap().as_tag().unwrap();
        let (trial, dof, found) = entry(tag, "data-excluded-trial", "data-excluded-dof");
        let expected = &found["without_flagged_cycles"];
        let rmse = tag
            .query_selector(parser, "td.rmse")
            .unwrap()
            .next()
            .unwrap()
            .get(parser)
            .unwrap()
            .inner_text(parser)
            .to_string();
        assert_eq!(
            rmse,
            format!("{:.3}", expected["rmse_nm"].as_f64().unwrap()),
            "{trial} {dof} without flagged cycles"
        );
    }
    let rows: Vec<_> = dom.query_selector("tr[data-trial]").unwrap().collect();
    assert_eq!(rows.len(), dof_count);
    for row in rows {
        let tag = row.get(parser).unwrap().as_tag().unwrap();
        let (trial, dof, expected) = entry(tag, "data-trial", "data-dof");
        let cell = |class: &str| -> String {
            let selector = format!("td.{class}");
            let mut cells = tag.query_selector(parser, &selector).unwrap();
            let text = cells
                .next()
                .unwrap()
                .get(parser)
                .unwrap()
                .inner_text(parser)
                .to_string();
            text
        };
        assert_eq!(
            cell("rmse"),
            format!("{:.3}", expected["rmse_nm"].as_f64().unwrap()),
            "{trial} {dof}"
        );
        match expected["r_squared"].as_f64() {
            Some(r2) => assert_eq!(cell("r2"), format!("{r2:.3}")),
            None => assert_eq!(cell("r2"), "undefined"),
        }
    }
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), dof_count + 1);
}

/// The report a run builds from the tables it holds equals, byte for byte, the one `myodyn
/// report` builds from the folder's files.
fn assert_rebuilt_from_files_alike(run: &Path) {
    let pages = ["report.html", "metrics.csv"];
    let before: Vec<Option<Vec<u8>>> = pages
        .iter()
        .map(|p| std::fs::read(run.join(p)).ok())
        .collect();
    assert!(before[0].is_some(), "{} has no report.html", run.display());
    let (ok, _, err) = myodyn(&["report", run.to_str().unwrap()]);
    assert!(ok, "{err}");
    for (page, before) in pages.iter().zip(before) {
        assert!(
            std::fs::read(run.join(page)).ok() == before,
            "{page} of {} differs when rebuilt from the files",
            run.display()
        );
    }
}

#[test]
fn example_runs_write_a_report_that_matches_metrics_json() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (example, run) in [
        ("arm26_elbow.toml", "arm26_elbow"),
        ("gait_lowerlimb.toml", "gait_lowerlimb"),
    ] {
        run_example(example, &dir);
        check_report(&dir.join("runs").join(run));
        assert_rebuilt_from_files_alike(&dir.join("runs").join(run));
    }
    // Static optimisation's and the EMG mode's pages too.
    for (example, run) in [
        ("arm26_elbow_so.toml", "arm26_elbow_so"),
        ("gait_c3d_emg.toml", "gait_c3d_emg"),
    ] {
        run_example(example, &dir);
        assert_rebuilt_from_files_alike(&dir.join("runs").join(run));
    }
    // Rebuilt from the folder alone.
    let run = dir.join("runs/arm26_elbow");
    std::fs::remove_file(run.join("report.html")).unwrap();
    let (ok, _, err) = myodyn(&["report", run.to_str().unwrap()]);
    assert!(ok, "{err}");
    check_report(&run);
    let (ok, _, err) = myodyn(&["report", dir.to_str().unwrap()]);
    assert!(!ok && err.contains("no metrics.json"), "{err}");
    // The report reads metrics.json with the writers' own type: a renamed key is an error
    // naming the file and the key, not a silent null (as combinations_moments.csv once had).
    let metrics = run.join("metrics.json");
    let text = std::fs::read_to_string(&metrics).unwrap();
    std::fs::write(&metrics, text.replace("\"rmse_nm\"", "\"rmse\"")).unwrap();
    let (ok, _, err) = myodyn(&["report", run.to_str().unwrap()]);
    assert!(
        !ok && err.contains("metrics.json") && err.contains("rmse_nm"),
        "{err}"
    );
}
