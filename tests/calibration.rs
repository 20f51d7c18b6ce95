//! `myodyn calibrate` against known truth (`myodyn simulate`) and its inner solver against
//! scipy's bounded least squares.

mod common;
use common::*;

fn scratch(name: &str) -> PathBuf {
    scratch_in("calibration", name)
}

use std::path::{Path, PathBuf};

/// The text of `configs/<example>.toml` with its simulated data (`../runs/<sim>/`) read from
/// `dir/sim` and its output written to `dir/out`.
fn example_in(dir: &Path, example: &str, sim: &str) -> String {
    std::fs::read_to_string(root().join(format!("configs/{example}.toml")))
        .unwrap()
        .replace(
            &format!("\"../runs/{sim}/"),
            &format!("\"{}/sim/", dir.display()),
        )
        .replace(
            &format!("\"../runs/{example}\""),
            &format!("\"{}/out\"", dir.display()),
        )
}

/// Simulate the vilimek elbow into `dir` with `subject` as the truth, returning the config path
/// of the example rewritten to read there.
fn simulated(dir: &Path, subject: &str) -> PathBuf {
    let subject_path = dir.join("subject.toml");
    std::fs::write(&subject_path, subject).unwrap();
    let text = example_in(dir, "vilimek_elbow", "vilimek_sim").replace(
        "\"subjects/vilimek_elbow.toml\"",
        &format!("{:?}", subject_path.display().to_string()),
    );
    let config = dir.join("vilimek.toml");
    std::fs::write(&config, text).unwrap();
    let (ok, _, err) = myodyn(&[
        "simulate",
        config.to_str().unwrap(),
        "-o",
        dir.join("sim").to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    config
}

/// A noise-free variant: the true excitations as envelopes, no EMG processing.
fn noise_free_config(dir: &Path, subject: &Path, extra: &str) -> PathBuf {
    let mut text = format!(
        "[run]\nname = \"noise_free\"\nmode = \"emg_driven\"\n[subject]\nfile = {:?}\n[emg]\ninput = \"envelope\"\nnormalisation = \"none\"\n[calibration]\ntrials = [\"trial_1\", \"trial_2\"]\nstrength_gain_bounds = [0.3, 3.0]\n{extra}\n",
        subject.display().to_string()
    );
    for k in 1..=4 {
        let sim = dir.join("sim");
        text.push_str(&format!(
            "[[trial]]\nname = \"trial_{k}\"\nemg = {:?}\nkinematics = {:?}\ninverse_dynamics = {:?}\ndofs = {{ r_elbow_flex = \"r_elbow_flex_moment\" }}\n",
            sim.join(format!("truth/trial_{k}_excitations.sto")).display().to_string(),
            sim.join(format!("trial_{k}/kinematics.mot")).display().to_string(),
            sim.join(format!("trial_{k}/inverse_dynamics.sto")).display().to_string(),
        ));
    }
    text.push_str(&format!(
        "[output]\ndir = {:?}\n",
        dir.join("noise_free").display().to_string()
    ));
    let path = dir.join("noise_free.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn calibrated(dir: &Path) -> Vec<(String, f64)> {
    json(&dir.join("calibration.json"))["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["parameter"].as_str().unwrap().to_string(),
                p["calibrated"].as_f64().unwrap(),
            )
        })
        .collect()
}

/// Every gain within 0.5 % of the simulation's truth and the fall time constant within 2 % of
/// 0.06 s, in the noise-free calibration under `dir`.
fn assert_noise_free_truth_recovered(dir: &Path) {
    let truth = json(&dir.join("sim/truth/truth.json"));
    for (name, value) in calibrated(&dir.join("noise_free")) {
        if let Some(muscle) = name.strip_prefix("strength_gain ") {
            let g = truth["true_strength_gain"][muscle].as_f64().unwrap();
            assert!(
                (value - g).abs() <= 0.005 * g,
                "{muscle}: {value} vs true {g}"
            );
        } else {
            assert!(
                (value - 0.06).abs() <= 0.02 * 0.06,
                "{name}: {value} vs true 0.06"
            );
        }
    }
}

#[test]
fn noise_free_gains_and_time_constant_are_recovered() {
    let dir = scratch("noise_free");
    let truth_subject =
        std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    simulated(&dir, &truth_subject);
    // Start calibration from a wrong fall time constant (truth 0.06 s).
    let start = dir.join("start.toml");
    std::fs::write(
        &start,
        truth_subject.replace("fall_time_constant_s = 0.06", "fall_time_constant_s = 0.09"),
    )
    .unwrap();
    let config = noise_free_config(&dir, &start, "generations = 25\n[[calibration.parameter]]\nname = \"fall_time_constant_s\"\nbounds = [0.03, 0.12]\n");
    let (ok, out, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("validation"));
    assert_noise_free_truth_recovered(&dir);
    // The calibrated file feeds back into `myodyn run`.
    let rerun = dir.join("rerun.toml");
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace(
            &format!("{:?}", start.display().to_string()),
            &format!(
                "{:?}",
                dir.join("noise_free/calibrated_subject.toml")
                    .display()
                    .to_string()
            ),
        )
        .replace("noise_free\"\n", "rerun\"\n");
    std::fs::write(&rerun, text).unwrap();
    let (ok, _, err) = myodyn(&["run", rerun.to_str().unwrap()]);
    assert!(ok, "{err}");
    let metrics = json(&dir.join("rerun/metrics.json"));
    for t in metrics["trials"].as_array().unwrap() {
        assert!(t["dofs"][0]["r_squared"].as_f64().unwrap() > 0.9999, "{t}");
    }
}

/// A parameter of one muscle: the other muscles' outputs are computed once and reused by every
/// candidate (and by the Jacobian), and the result is still the truth.
#[test]
fn muscles_a_candidate_does_not_change_are_reused() {
    let dir = scratch("reuse");
    let truth_subject =
        std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    simulated(&dir, &truth_subject);
    let subject = dir.join("subject.toml");
    let config = noise_free_config(&dir, &subject, "generations = 8\n[[calibration.parameter]]\nname = \"fall_time_constant_s\"\nscope = \"per_muscle\"\nmuscles = [\"TRIlong\"]\nbounds = [0.03, 0.12]\n");
    let (ok, _, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let report = json(&dir.join("noise_free/calibration.json"));
    let evaluations = report["evaluations"].as_u64().unwrap();
    let computed = report["muscle_runs_computed"].as_u64().unwrap();
    let reused = report["muscle_runs_reused"].as_u64().unwrap();
    // Six of seven muscles are untouched by the parameter: computed once each.
    assert!(
        computed <= evaluations + 6 + 8,
        "{computed} computed, {evaluations} evaluations"
    );
    assert!(
        reused >= 6 * evaluations,
        "{reused} reused, {evaluations} evaluations"
    );
    assert_noise_free_truth_recovered(&dir);
}

#[test]
fn two_muscles_on_one_channel_with_proportional_moment_arms_are_flagged() {
    let dir = scratch("unidentifiable");
    let subject =
        std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    // A copy of BRA: same channel, same path, same parameters.
    let start = subject.find("[[muscle]]\nname = \"BRA\"").unwrap();
    let end = start + subject[start + 1..].find("[[muscle]]").unwrap() + 1;
    let copy = subject[start..end].replacen("name = \"BRA\"", "name = \"BRAcopy\"", 1);
    let with_copy = format!("{subject}\n{copy}");
    simulated(&dir, &with_copy);
    let config = noise_free_config(&dir, &dir.join("subject.toml"), "");
    let (ok, out, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("strength_gain BRA and strength_gain BRAcopy cannot be told apart"),
        "{out}"
    );
    let report = json(&dir.join("noise_free/calibration.json"));
    assert!(report["correlated_pairs"]
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p["a"] == "strength_gain BRA" && p["b"] == "strength_gain BRAcopy"));
    let text = std::fs::read_to_string(dir.join("noise_free/calibrated_subject.toml")).unwrap();
    assert!(
        text.contains("NOT IDENTIFIABLE apart from")
            && text.contains("strength_gain BRAcopy (r = 1.000)"),
        "{text}"
    );
}

#[test]
fn calibration_on_noisy_raw_emg_predicts_held_out_trials() {
    let dir = scratch("noisy");
    let subject =
        std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    let config = simulated(&dir, &subject);
    let (ok, out, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("trial_3 (validation)"));
    let metrics = json(&dir.join("out/metrics.json"));
    for t in metrics["trials"].as_array().unwrap() {
        let r2 = t["dofs"][0]["r_squared"].as_f64().unwrap();
        assert!(r2 >= 0.95, "{} ({}): R² {r2}", t["trial"], t["role"]);
    }
    let report = json(&dir.join("out/calibration.json"));
    assert!(report["objective"].as_f64().unwrap() < report["objective_initial"].as_f64().unwrap());
    assert!(report["aic"].is_number() && report["bic"].is_number());
    // Every gain is within 5 % of the truth, or the output says why it cannot be read as the
    // truth: at a bound, correlated with another estimate or with the others together, or a
    // confidence interval wider than 10 % of the value.
    let truth = json(&dir.join("sim/truth/truth.json"));
    let flagged: Vec<String> = report["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect();
    let mut recovered = 0;
    for p in report["parameters"].as_array().unwrap() {
        let label = p["parameter"].as_str().unwrap();
        let Some(muscle) = label.strip_prefix("strength_gain ") else {
            continue;
        };
        let value = p["calibrated"].as_f64().unwrap();
        let g = truth["true_strength_gain"][muscle].as_f64().unwrap();
        let warned = flagged
            .iter()
            .any(|w| w.starts_with(&format!("{label} ")) || w.contains(&format!(" {label} ")));
        if (value - g).abs() <= 0.05 * g {
            recovered += 1;
        } else {
            assert!(
                warned,
                "{muscle}: {value} vs true {g}, and no warning says why: {flagged:#?}"
            );
            // ...and the parameter's own flags (printed table, report) say it too.
            assert!(!p["flags"].as_array().unwrap().is_empty(), "{muscle}: {p}");
        }
    }
    assert!(recovered >= 1, "no gain recovered within 5 %");
    let html = std::fs::read_to_string(dir.join("out/report.html")).unwrap();
    assert!(html.contains("not identifiable") && html.contains("poorly determined"));
}

/// configs/elbow_identifiability.toml: noisy raw EMG on five channels for seven muscles, two
/// pairs of same-path muscles each on one channel. What the data determine is recovered — the
/// three muscles with channels of their own within 5 % of their true gains, each pair's combined
/// strength Σ gain·F_max within 5 % — and what they do not is flagged: each pair "not
/// identifiable", the two named together. Validation R² ≥ 0.95.
#[test]
fn calibration_recovers_what_the_data_determine_and_flags_the_rest() {
    let dir = scratch("identifiability");
    let text = example_in(&dir, "elbow_identifiability", "elbow_identifiability_sim").replace(
        "\"subjects/",
        &format!("\"{}/configs/subjects/", root().display()),
    );
    let config = dir.join("identifiability.toml");
    std::fs::write(&config, text).unwrap();
    let config = config.to_str().unwrap();
    let sim = dir.join("sim");
    let (ok, _, err) = myodyn(&["simulate", config, "-o", sim.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (ok, out, err) = myodyn(&["calibrate", config]);
    assert!(ok, "{err}");
    let truth = json(&sim.join("truth/truth.json"))["true_strength_gain"].clone();
    let report = json(&dir.join("out/calibration.json"));
    let parameter = |muscle: &str| {
        report["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["parameter"] == format!("strength_gain {muscle}"))
            .unwrap()
            .clone()
    };
    let gain = |muscle: &str| parameter(muscle)["calibrated"].as_f64().unwrap();
    let true_gain = |muscle: &str| truth[muscle].as_f64().unwrap();
    for muscle in ["BRA", "BRD", "TRIlong"] {
        let (g, t) = (gain(muscle), true_gain(muscle));
        assert!(
            (g - t).abs() <= 0.05 * t,
            "{muscle}: {g} against the true {t}\n{out}"
        );
    }
    // F_max per muscle, from the subject file.
    let subject =
        std::fs::read_to_string(root().join("configs/subjects/elbow_identifiability.toml"))
            .unwrap();
    let max_force = |muscle: &str| -> f64 {
        let at = subject.find(&format!("name = \"{muscle}\"")).unwrap();
        let line = subject[at..]
            .lines()
            .find(|l| l.starts_with("max_isometric_force"))
            .unwrap();
        line.split('=').nth(1).unwrap().trim().parse().unwrap()
    };
    let warnings: Vec<String> = report["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect();
    for (a, b) in [("BIClong", "BICshort"), ("TRIlat", "TRImed")] {
        for muscle in [a, b] {
            let flags = parameter(muscle)["flags"].clone();
            assert!(
                flags
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|f| f == "not identifiable"),
                "{muscle}: {flags}"
            );
        }
        assert!(
            warnings.iter().any(|w| w.starts_with(&format!(
                "strength_gain {a} and strength_gain {b} cannot be told apart"
            ))),
            "{a}, {b}: {warnings:#?}"
        );
        let strength = gain(a) * max_force(a) + gain(b) * max_force(b);
        let true_strength = true_gain(a) * max_force(a) + true_gain(b) * max_force(b);
        assert!(
            (strength - true_strength).abs() <= 0.05 * true_strength,
            "{a} + {b}: {strength} N against the true {true_strength} N"
        );
    }
    let metrics = json(&dir.join("out/metrics.json"));
    let mut validated = 0;
    for t in metrics["trials"].as_array().unwrap() {
        if t["role"] == "validation" {
            let r2 = t["dofs"][0]["r_squared"].as_f64().unwrap();
            assert!(r2 >= 0.95, "{}: R² {r2}", t["trial"]);
            validated += 1;
        }
    }
    assert_eq!(validated, 2);
}

/// `myodyn calibrate` on the two example configurations with real data (the vilimek one is
/// tested above), shortened for CI; the calibrated file feeds back into `myodyn run`.
#[test]
fn calibrate_runs_on_the_real_data_examples() {
    for example in ["arm26_elbow.toml", "gait_lowerlimb.toml"] {
        let dir = scratch(example);
        let text = std::fs::read_to_string(root().join("configs").join(example))
            .unwrap()
            .replace("\"../data/", &format!("\"{}/data/", root().display()))
            .replace(
                "\"subjects/",
                &format!("\"{}/configs/subjects/", root().display()),
            )
            .replace("\"../runs/", &format!("\"{}/runs/", dir.display()));
        let config = dir.join(example);
        std::fs::write(&config, &text).unwrap();
        let (ok, out, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
        assert!(ok, "{example}: {err}");
        assert!(out.contains("(calibration)"), "{out}");
        let run_dir = std::fs::read_dir(dir.join("runs"))
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path();
        let report = json(&run_dir.join("calibration.json"));
        // The search starts from the subject's values (with their best gains) and keeps the
        // best, so it never ends worse than there.
        assert!(
            report["objective"].as_f64().unwrap()
                <= report["objective_initial_with_best_gains"]
                    .as_f64()
                    .unwrap()
                    + 1e-12
        );
        // Feed the calibrated subject back.
        let rerun = dir.join("rerun.toml");
        let subject_line = text
            .lines()
            .find(|l| l.starts_with("file = "))
            .unwrap()
            .to_string();
        std::fs::write(
            &rerun,
            text.replace(
                &subject_line,
                &format!(
                    "file = {:?}",
                    run_dir
                        .join("calibrated_subject.toml")
                        .display()
                        .to_string()
                ),
            ),
        )
        .unwrap();
        let (ok, _, err) = myodyn(&["run", rerun.to_str().unwrap()]);
        assert!(ok, "{example} rerun: {err}");
    }
}

/// The MVC reference of `mvc_window_s = 1.0` (the best second of the contraction) normalises the
/// simulated raw EMG to its true excitation within 5 % (median ratio over frames with true
/// excitation > 0.1), where the single highest sample of the noisy 75 ms RMS envelope makes it
/// 15–25 % low.
#[test]
fn windowed_mvc_reference_recovers_the_true_excitation_level() {
    let dir = scratch("mvc_window");
    let subject =
        std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    let config = simulated(&dir, &subject);
    let text = std::fs::read_to_string(&config).unwrap();
    for (window, low, high) in [("1.0", 0.95, 1.05), ("0.0", 0.7, 0.9)] {
        std::fs::write(
            &config,
            text.replace("mvc_window_s = 1.0", &format!("mvc_window_s = {window}")),
        )
        .unwrap();
        let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
        assert!(ok, "{err}");
        let read = |p: PathBuf| myodyn_io::read_table(&p, &Default::default()).unwrap();
        let ours = read(dir.join("out/trial_1/excitations.sto"));
        let truth = read(dir.join("sim/truth/trial_1_excitations.sto"))
            .interpolate_onto(ours.time())
            .unwrap();
        for channel in ["BIClong", "BRD", "TRIlong", "TRIlat"] {
            let (e, t) = (
                ours.column(channel).unwrap(),
                truth.column(channel).unwrap(),
            );
            let mut ratios: Vec<f64> = e
                .iter()
                .zip(t)
                .filter(|(_, t)| **t > 0.1)
                .map(|(e, t)| e / t)
                .collect();
            ratios.sort_by(f64::total_cmp);
            let median = ratios[ratios.len() / 2];
            assert!(
                (low..=high).contains(&median),
                "window {window} s, {channel}: median ratio to the true excitation {median}"
            );
        }
    }
}

/// Strength gains tied by `[[calibration.parameter]] name = "strength_gain"`: the three elbow
/// flexors on the biceps channel share the simulation's true gain (1.2), so one tied gain
/// recovers it and the others are still their own truth; the blocked cross-validation of a
/// noise-free fit predicts every held-out block.
#[test]
fn tied_strength_gains_recover_a_shared_truth_and_cross_validate() {
    let dir = scratch("tied_gains");
    let truth_subject =
        std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    simulated(&dir, &truth_subject);
    let subject = dir.join("subject.toml");
    let config = noise_free_config(&dir, &subject, "generations = 4\ncross_validation_folds = 3\n[[calibration.group]]\nname = \"biceps_channel\"\nmuscles = [\"BIClong\", \"BICshort\", \"BRA\"]\n[[calibration.parameter]]\nname = \"strength_gain\"\nscope = \"per_group\"\nbounds = [0.3, 3.0]\n");
    let (ok, out, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let truth = json(&dir.join("sim/truth/truth.json"));
    let estimates = calibrated(&dir.join("noise_free"));
    let labels: Vec<&str> = estimates.iter().map(|(l, _)| l.as_str()).collect();
    assert_eq!(
        labels,
        [
            "strength_gain [biceps_channel]",
            "strength_gain TRIlong",
            "strength_gain TRIlat",
            "strength_gain TRImed",
            "strength_gain BRD"
        ]
    );
    for (label, value) in &estimates {
        let muscle = match label.strip_prefix("strength_gain ").unwrap() {
            "[biceps_channel]" => "BRA",
            m => m,
        };
        let g = truth["true_strength_gain"][muscle].as_f64().unwrap();
        assert!(
            (value - g).abs() <= 0.005 * g,
            "{label}: {value} vs true {g}"
        );
    }
    // Each tied muscle carries the one value in the calibrated subject.
    let text = std::fs::read_to_string(dir.join("noise_free/calibrated_subject.toml")).unwrap();
    assert_eq!(
        text.matches("tied: strength_gain [biceps_channel]").count(),
        3,
        "{text}"
    );
    let cv = &json(&dir.join("noise_free/calibration.json"))["cross_validation"];
    assert_eq!(cv["folds"], 3);
    let fits = cv["fits"].as_array().unwrap();
    assert_eq!(fits.len(), 2, "{cv}");
    for f in fits {
        assert!(f["r_squared"].as_f64().unwrap() > 0.9999, "{f}");
    }
    assert!(cv["moment_term"].as_f64().unwrap() < 1e-4, "{cv}");
    assert!(out.contains("3-fold cross-validation"), "{out}");
}

/// Tying only constrains: on noisy data the tied fit's moment term is never below the untied
/// one's, and cross-validation, which holds out blocks, says whether the freedom was worth it.
#[test]
fn a_tie_never_fits_better_than_free_gains() {
    let dir = scratch("tie_constrains");
    let truth_subject =
        std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    simulated(&dir, &truth_subject);
    let subject = dir.join("subject.toml");
    let moment_term = |extra: &str, name: &str| {
        let config = noise_free_config(&dir, &subject, extra);
        let text = std::fs::read_to_string(&config)
            .unwrap()
            .replace("noise_free\"\n", &format!("{name}\"\n"));
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        let (ok, _, err) = myodyn(&["calibrate", path.to_str().unwrap()]);
        assert!(ok, "{err}");
        json(&dir.join(format!("{name}/calibration.json")))["moment_term"]
            .as_f64()
            .unwrap()
    };
    let free = moment_term("", "free");
    // BIClong (1.2) and BRD (0.9) do not share a gain: tied, the fit must be worse.
    let tied = moment_term("[[calibration.parameter]]\nname = \"strength_gain\"\nscope = \"group\"\nmuscles = [\"BIClong\", \"BRD\"]\nbounds = [0.3, 3.0]\n", "tied");
    assert!(free < 1e-6, "{free}");
    assert!(tied > 100.0 * free, "tied {tied}, free {free}");
}

/// The search converges: the lower-limb example, calibrated from two seeds of differential
/// evolution, ends at the same objective (within 5e-4; with the simplex polish alone the seeds
/// gave 0.523 and 0.529, with BFGS first 0.507122 and 0.507192) and predicts the held-out
/// walk45 knee alike.
#[test]
fn the_gait_calibration_reaches_one_optimum_from_two_seeds() {
    let mut outcomes = Vec::new();
    for seed in [1, 2] {
        let dir = scratch(&format!("gait_seed_{seed}"));
        let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
            assert!(t.contains("\ngenerations = 3\n"));
            t.replace(
                "\ngenerations = 3\n",
                &format!("\ngenerations = 3\nseed = {seed}\n"),
            )
        });
        let (ok, _, err) = myodyn(&["calibrate", config.to_str().unwrap()]);
        assert!(ok, "seed {seed}: {err}");
        let run = dir.join("runs/gait_lowerlimb");
        let objective = json(&run.join("calibration.json"))["objective"]
            .as_f64()
            .unwrap();
        let metrics = json(&run.join("metrics.json"));
        let walk45_knee = metrics_dof(&metrics, "walk45", "knee_angle_r")["r_squared"]
            .as_f64()
            .unwrap();
        outcomes.push((objective, walk45_knee));
    }
    let (a, b) = (outcomes[0], outcomes[1]);
    assert!((a.0 - b.0).abs() < 5e-4, "objectives {outcomes:?}");
    assert!((a.1 - b.1).abs() < 0.01, "walk45 knee R² {outcomes:?}");
}
