//! `myodyn stability`: the folder it writes, and the settings it refuses.

mod common;
use common::*;

#[test]
fn the_study_folder_is_complete_and_consistent() {
    let dir = scratch_in("stability", "folder");
    let out = dir.join("study");
    let (ok, _, stderr) = myodyn(&[
        "stability",
        "-o",
        out.to_str().unwrap(),
        "--activations",
        "21",
        "--total-lengths",
        "11",
    ]);
    assert!(ok, "{stderr}");
    let study = json(&out.join("stability.json"));
    let families = study["families"].as_array().unwrap();
    assert_eq!(families.len(), 4);
    for f in families {
        assert_eq!(f["points"], 11 * 21 * 21);
        let fraction = f["fraction_unstable"].as_f64().unwrap();
        let count = f["points_unstable"].as_f64().unwrap();
        assert!((fraction - count / (11.0 * 441.0)).abs() < 1e-12);
    }
    let start = &study["pair_simulation"]["start"];
    assert_eq!(start["unstable"], true);
    assert!(start["stiffness"].as_f64().unwrap() < 0.0);
    let csv = std::fs::read_to_string(out.join("unstable_fractions.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    for name in [
        "figure4_millard2012.svg",
        "figure5_equilibria.svg",
        "figure5_simulation.svg",
        "figure3_chain_descending.svg",
        "figure3_chain_ascending.svg",
        "stability.html",
        "pair_simulation.csv",
        "chain_descending.csv",
    ] {
        let text = std::fs::read_to_string(out.join(name)).unwrap();
        assert!(!text.contains("NaN") && !text.contains("inf"), "{name}");
    }
    let chain = std::fs::read_to_string(out.join("chain_descending.csv")).unwrap();
    assert_eq!(chain.lines().next().unwrap().split(',').count(), 102);
}

#[test]
fn impossible_settings_are_refused_before_anything_is_written() {
    let dir = scratch_in("stability", "refused");
    let out = dir.join("study");
    for (args, expected) in [
        (vec!["--scan-step", "0"], "scan step"),
        (vec!["--scan-step", "inf"], "finite"),
        (vec!["--activations", "0"], "at least one"),
        (
            vec!["--total-length-min", "2.5", "--total-length-max", "2.0"],
            "total lengths",
        ),
        (
            vec!["--families", "hill1938"],
            "unknown muscle family 'hill1938'",
        ),
        (vec!["--activations", "100000"], "beyond"),
    ] {
        let mut all = vec!["stability", "-o", out.to_str().unwrap()];
        all.extend(args.iter());
        let (ok, _, stderr) = myodyn(&all);
        assert!(!ok, "{args:?}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!out.exists());
    }
}

/// Every run carries the muscles' joint stiffness: the table, and per dof in metrics.json the
/// frames where it is negative (the same count as the table's) and the unstable pairs.
#[test]
fn runs_write_the_joint_stiffness_and_its_unstable_frames() {
    let dir = scratch_in("stability", "runs");
    for example in ["arm26_elbow.toml", "arm26_elbow_so.toml"] {
        let config = config_copy(example, &dir, |t| t);
        let (ok, _, stderr) = myodyn(&["run", config.to_str().unwrap()]);
        assert!(ok, "{example}: {stderr}");
    }
    for run in ["arm26_elbow", "arm26_elbow_so"] {
        let folder = dir.join("runs").join(run);
        let metrics = json(&folder.join("metrics.json"));
        let trial = &metrics["trials"][0];
        let source = trial["moment_arm_slopes"].as_str().unwrap();
        assert!(
            source.starts_with("fitted to the moment-arm tables"),
            "{source}"
        );
        assert!(
            source.contains("left out about r_shoulder_elev"),
            "{source}"
        );
        let table = std::fs::read_to_string(folder.join("elbow_flexion/joint_stiffness.sto"))
            .unwrap_or_else(|_| panic!("{run}: no joint_stiffness.sto"));
        let rows: Vec<Vec<f64>> = table
            .lines()
            .skip_while(|l| *l != "endheader")
            .skip(2)
            .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
            .collect();
        for (j, dof) in trial["dofs"].as_array().unwrap().iter().enumerate() {
            let k = &dof["joint_stiffness"];
            let negative = rows.iter().filter(|r| r[1 + j] < 0.0).count();
            assert_eq!(
                k["frames_negative"].as_u64().unwrap() as usize,
                negative,
                "{run}"
            );
            let with_pair = k["frames_with_unstable_pair"].as_u64().unwrap();
            let dofs = trial["dofs"].as_array().unwrap().len();
            let frames_with_pair = rows.iter().filter(|r| r[1 + dofs + j] > 0.0).count();
            assert_eq!(with_pair as usize, frames_with_pair, "{run}");
            let listed: u64 = k["unstable_pairs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["frames"].as_u64().unwrap())
                .max()
                .unwrap_or(0);
            assert!(listed <= with_pair && with_pair as usize <= rows.len());
        }
    }
}

/// Every run's settings are in metrics.json and in the report's "Settings" table.
#[test]
fn the_settings_of_a_run_are_in_its_metrics_and_report() {
    let dir = scratch_in("stability", "settings");
    let config = config_copy("arm26_elbow_so.toml", &dir, |t| t);
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let folder = dir.join("runs/arm26_elbow_so");
    let metrics = json(&folder.join("metrics.json"));
    let settings: Vec<(String, String)> = metrics["settings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["setting"].as_str().unwrap().to_string(),
                s["value"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let value = |key: &str| {
        settings
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
    };
    assert_eq!(value("mode").as_deref(), Some("static_optimization"));
    let so = value("static optimisation").unwrap();
    assert!(
        so.contains("activation_squared") && so.contains("reserve weight"),
        "{so}"
    );
    assert_eq!(value("curve families").as_deref(), Some("thelen2003 ×6"));
    let report = std::fs::read_to_string(folder.join("report.html")).unwrap();
    assert!(report.contains("<h2>Settings</h2>") && report.contains("thelen2003 ×6"));
}

/// The reports open offline: no script, no stylesheet link, no image or font from elsewhere
/// (the only URL is SVG's namespace, which is a name, not a fetch).
#[test]
fn reports_load_nothing_from_elsewhere() {
    let dir = scratch_in("stability", "offline");
    let config = config_copy("arm26_elbow_so.toml", &dir, |t| t);
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let study = dir.join("study");
    let (ok, _, err) = myodyn(&[
        "stability",
        "-o",
        study.to_str().unwrap(),
        "--activations",
        "11",
        "--total-lengths",
        "5",
    ]);
    assert!(ok, "{err}");
    // The multi-combination page links only to its combinations' own pages.
    let simulation = config_copy("vilimek_elbow.toml", &dir, |t| t);
    let sim = dir.join("sim");
    let (ok, _, err) = myodyn(&[
        "simulate",
        simulation.to_str().unwrap(),
        "-o",
        sim.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let combinations = config_copy("vilimek_elbow_so.toml", &dir, |t| {
        t.replace(
            &format!("\"{}/runs/vilimek_sim/", dir.display()),
            &format!("\"{}/", sim.display()),
        )
    });
    let (ok, _, err) = myodyn(&["run", combinations.to_str().unwrap()]);
    assert!(ok, "{err}");
    for page in [
        dir.join("runs/arm26_elbow_so/report.html"),
        study.join("stability.html"),
        dir.join("runs/vilimek_elbow_so/report.html"),
    ] {
        let html = std::fs::read_to_string(&page).unwrap();
        let without_namespace = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
        for needle in [
            "<script", "<link", "http://", "https://", "@import", "url(", "<img", "<iframe",
        ] {
            assert!(
                !without_namespace.contains(needle),
                "{}: {needle}",
                page.display()
            );
        }
    }
}
