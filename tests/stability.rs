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
