//! The EMG-driven run end to end on real data: against OpenSim's own CMC simulation of arm26,
//! against an independent Python recomputation on walk36, Σ r·F exactly, and bad input.

mod common;
use common::*;

fn scratch(name: &str) -> PathBuf {
    scratch_in("driven", name)
}

use serde_json::Value;
use std::path::{Path, PathBuf};

fn run_ok(config: &Path) -> String {
    let (ok, out, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    out
}

fn fails_with(config: &Path, needles: &[&str]) {
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(!ok, "expected a failure");
    for n in needles {
        assert!(err.contains(n), "'{err}' does not contain '{n}'");
    }
}

fn table(path: &Path) -> myodyn_io::Table {
    myodyn_io::read_table(path, &Default::default()).unwrap()
}

#[test]
fn arm26_activations_and_fibre_lengths_match_opensim_cmc() {
    let dir = scratch("arm26");
    let out = run_ok(&config_copy("arm26_elbow.toml", &dir, |t| t));
    assert!(out.contains("r_elbow_flex") && out.contains("r_shoulder_elev"));
    let trial = dir.join("runs/arm26_elbow/elbow_flexion");
    let ours = table(&trial.join("activations.sto"));
    let fibres = table(&trial.join("fiber_lengths.sto"));
    // OpenSim's CMC integrated these very excitations through arm26's Thelen activation and
    // fibre dynamics: its states are the reference.
    let states = table(&root().join("data/arm26/arm26_CMC_states.sto"));
    let reference = states.interpolate_onto(ours.time()).unwrap();
    for muscle in ours.labels() {
        let a = ours.column(muscle).unwrap();
        let a_ref = reference.column(&format!("{muscle}.activation")).unwrap();
        let worst = a
            .iter()
            .zip(a_ref)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.01,
            "{muscle}: activation differs from OpenSim by {worst}"
        );
        let l = fibres.column(muscle).unwrap();
        let l_ref = reference.column(&format!("{muscle}.fiber_length")).unwrap();
        let worst = l
            .iter()
            .zip(l_ref)
            .map(|(x, y)| ((x - y) / y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.01,
            "{muscle}: fibre length differs from OpenSim by {worst} (relative)"
        );
    }
}

#[test]
fn walk36_moments_match_an_independent_recomputation() {
    let dir = scratch("walk36_python");
    let subject = root().join("tests/data/gait2392_rigid.toml");
    let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
        let first_trial_end = t.find("\n[[trial]]\nname = \"walk45\"").unwrap();
        let output = t.find("\n[output]").unwrap();
        // The recomputation used the shipped speeds and envelopes as they are.
        let mut s = format!("{}{}", &t[..first_trial_end], &t[output..])
            .replace(
                "trials = [\"walk36\", \"run81_first20\"]",
                "trials = [\"walk36\"]",
            )
            .replace("baseline = \"percentile\"\nbaseline_percentile = 1.0\n", "")
            .replace("[geometry]\nvelocity_lowpass_hz = 6.0\n", "");
        s = s.replace(
            &format!(
                "{}/configs/subjects/gait2392_right_leg.toml",
                root().display()
            ),
            &subject.display().to_string(),
        );
        s.replace(
            "start_s = 19.0\nstop_s = 29.0",
            "start_s = 19.0\nstop_s = 24.0",
        )
    });
    run_ok(&config);
    let moments = table(&dir.join("runs/gait_lowerlimb/walk36/moments.sto"));
    let fixture: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/fixtures/driven_walk36_moments.json")).unwrap(),
    )
    .unwrap();
    let time: Vec<f64> = fixture["time"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(moments.time(), time.as_slice());
    for dof in ["ankle_angle_r", "knee_angle_r"] {
        let ours = moments.column(&format!("{dof}_model")).unwrap();
        let reference: Vec<f64> = fixture["moments"][dof]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let scale = reference.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (a, b) in ours.iter().zip(&reference) {
            assert!((a - b).abs() <= 1e-9 * scale, "{dof}: {a} vs {b}");
        }
    }
}

#[test]
fn gait_run_is_finite_and_moments_are_sum_of_r_times_f() {
    let dir = scratch("gait");
    let out = run_ok(&config_copy("gait_lowerlimb.toml", &dir, |t| t));
    for trial in ["walk36", "walk45", "run81_first20", "run81_rest"] {
        assert!(out.contains(trial));
    }
    let metrics: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("runs/gait_lowerlimb/metrics.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(metrics["trials"].as_array().unwrap().len(), 4);
    let trial = dir.join("runs/gait_lowerlimb/walk45");
    let forces = table(&trial.join("muscle_forces.sto"));
    let moments = table(&trial.join("moments.sto"));
    assert_eq!(forces.n_rows(), 5904);
    assert_eq!(forces.n_columns(), 11);
    for name in [
        "excitations",
        "activations",
        "fiber_lengths",
        "normalized_fiber_lengths",
        "fiber_velocities",
        "pennation_angles",
    ] {
        let t = table(&trial.join(format!("{name}.sto")));
        assert_eq!(t.n_columns(), 11, "{name}");
        assert!(
            t.columns().iter().flatten().all(|v| v.is_finite()),
            "{name}"
        );
    }
    let arms = table(&root().join("data/gait_lowerlimb/walk45/moment_arms_ankle_angle_r.sto"));
    let model = moments.column("ankle_angle_r_model").unwrap();
    for t in (0..forces.n_rows()).step_by(97) {
        let sum: f64 = forces
            .labels()
            .iter()
            .map(|m| arms.column(m).unwrap()[t] * forces.column(m).unwrap()[t])
            .sum();
        assert!(
            (sum - model[t]).abs() <= 1e-12 * sum.abs().max(1.0),
            "frame {t}"
        );
    }
    let id = table(&root().join("data/gait_lowerlimb/walk45/id.sto"));
    assert_eq!(
        moments.column("ankle_angle_r_inverse_dynamics").unwrap(),
        id.column("ankle_angle_r_moment").unwrap()
    );
}

#[test]
fn bad_driven_input_names_file_and_label() {
    let dir = scratch("bad");
    let one_trial = |t: String| {
        let end = t.find("\n[[trial]]\nname = \"walk45\"").unwrap();
        let output = t.find("\n[output]").unwrap();
        format!("{}{}", &t[..end], &t[output..]).replace(
            "trials = [\"walk36\", \"run81_first20\"]",
            "trials = [\"walk36\"]",
        )
    };
    // A dof missing from the inverse-dynamics file.
    let c = config_copy("gait_lowerlimb.toml", &dir, |t| {
        one_trial(t).replacen(
            "ankle_angle_r = \"ankle_angle_r_moment\"",
            "ankle_angle_r = \"ankle_moment\"",
            1,
        )
    });
    fails_with(&c, &["id.sto", "no column 'ankle_moment'"]);
    // A muscle missing from a geometry file.
    let lengths = dir.join("lengths.sto");
    let original = std::fs::read_to_string(
        root().join("data/gait_lowerlimb/walk36/muscle_tendon_lengths.sto"),
    )
    .unwrap();
    std::fs::write(&lengths, original.replace("\tsoleus_r\t", "\tsoleus\t")).unwrap();
    let c = config_copy("gait_lowerlimb.toml", &dir, |t| {
        one_trial(t).replacen(
            &format!(
                "{}/data/gait_lowerlimb/walk36/muscle_tendon_lengths.sto",
                root().display()
            ),
            &lengths.display().to_string(),
            1,
        )
    });
    fails_with(&c, &["lengths.sto", "no column 'soleus_r'"]);
    // EMG shorter than the window.
    let c = config_copy("gait_lowerlimb.toml", &dir, |t| {
        one_trial(t).replace(
            "start_s = 19.0\nstop_s = 29.0",
            "start_s = 50.0\nstop_s = 70.0",
        )
    });
    fails_with(&c, &["emgFilt.sto", "shorter than the trial window"]);
    // Files whose time ranges do not overlap.
    let shifted = dir.join("id_shifted.csv");
    std::fs::write(
        &shifted,
        "time,ankle_angle_r_moment,knee_angle_r_moment\n100,1,1\n100.01,1,1\n",
    )
    .unwrap();
    let c = config_copy("gait_lowerlimb.toml", &dir, |t| {
        one_trial(t)
            .replace("start_s = 19.0\nstop_s = 29.0\n", "")
            .replacen(
                &format!("{}/data/gait_lowerlimb/walk36/id.sto", root().display()),
                &shifted.display().to_string(),
                1,
            )
    });
    fails_with(&c, &["do not overlap", "id_shifted.csv"]);
    // A channel of the excitation map that the EMG file does not have.
    let subject = dir.join("subject.toml");
    let text =
        std::fs::read_to_string(root().join("configs/subjects/gait2392_right_leg.toml")).unwrap();
    std::fs::write(
        &subject,
        text.replacen("channels = [\"soleus_r\"]", "channels = [\"soleus\"]", 1),
    )
    .unwrap();
    let c = config_copy("gait_lowerlimb.toml", &dir, |t| {
        one_trial(t).replace(
            &format!(
                "{}/configs/subjects/gait2392_right_leg.toml",
                root().display()
            ),
            &subject.display().to_string(),
        )
    });
    fails_with(&c, &["emgFilt.sto", "no column 'soleus'"]);
    // A muscle declared without EMG in the EMG-driven mode.
    std::fs::write(
        &subject,
        text.replacen("channels = [\"soleus_r\"]", "channels = []", 1),
    )
    .unwrap();
    fails_with(&c, &["soleus_r", "without EMG"]);
    // A typo in the subject file.
    std::fs::write(
        &subject,
        text.replacen("tendon_slack_length", "tendon_slak_length", 1),
    )
    .unwrap();
    fails_with(&c, &["subject.toml", "tendon_slak_length"]);
}

#[test]
fn import_osim_reads_arm26_and_gait2392() {
    let dir = scratch("import");
    let out = dir.join("arm26.toml");
    let (ok, _, err) = myodyn(&[
        "import-osim",
        root().join("data/arm26/arm26.osim").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let subject =
        myodyn_model::Subject::parse(&std::fs::read_to_string(&out).unwrap(), "arm26.toml")
            .unwrap();
    assert_eq!(
        subject.muscle_names(),
        ["TRIlong", "TRIlat", "TRImed", "BIClong", "BICshort", "BRA"]
    );
    let tri = &subject.muscles[0].unit.parameters;
    // data/arm26/muscles.csv, read from the model with the OpenSim API.
    assert_eq!(
        (
            tri.max_isometric_force,
            tri.optimal_fiber_length,
            tri.tendon_slack_length
        ),
        (798.52, 0.134, 0.143)
    );
    assert!((tri.pennation_angle_at_optimal - 0.20943951).abs() < 1e-12);
    let gait = dir.join("gait.toml");
    let (ok, _, err) = myodyn(&[
        "import-osim",
        root()
            .join("data/gait_lowerlimb/gait2392.osim")
            .to_str()
            .unwrap(),
        "--emg-map",
        root()
            .join("data/gait_lowerlimb/emg_channel_map.csv")
            .to_str()
            .unwrap(),
        "-o",
        gait.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let subject =
        myodyn_model::Subject::parse(&std::fs::read_to_string(&gait).unwrap(), "gait.toml")
            .unwrap();
    assert_eq!(subject.muscles.len(), 92);
    let soleus = subject
        .muscles
        .iter()
        .find(|m| m.name() == "soleus_r")
        .unwrap();
    assert_eq!(soleus.unit.parameters.max_isometric_force, 3549.0);
    let vas_int = subject
        .muscles
        .iter()
        .find(|m| m.name() == "vas_int_r")
        .unwrap();
    assert_eq!(vas_int.channels, ["vas_med_r", "vas_lat_r"]);
    let (ok, _, err) = myodyn(&[
        "import-osim",
        root().join("data/arm26/arm26.osim").to_str().unwrap(),
        "--muscles",
        "BIC",
        "-o",
        gait.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("no supported muscle 'BIC'"), "{err}");
}

/// The vilimek example: simulate into `dir`, rewrite the configuration to read from there.
fn vilimek_in(dir: &Path, subject_edit: impl Fn(String) -> String) -> PathBuf {
    let subject = dir.join("vilimek_subject.toml");
    let text = std::fs::read_to_string(root().join("configs/subjects/vilimek_elbow.toml")).unwrap();
    std::fs::write(&subject, subject_edit(text)).unwrap();
    let config = config_copy("vilimek_elbow.toml", dir, |t| {
        t.replace(
            &format!("\"{}/runs/vilimek_sim/", dir.display()),
            &format!("\"{}/sim/", dir.display()),
        )
        .replace(
            &format!("{}/configs/subjects/vilimek_elbow.toml", root().display()),
            &subject.display().to_string(),
        )
    });
    let (ok, out, err) = myodyn(&[
        "simulate",
        config.to_str().unwrap(),
        "-o",
        dir.join("sim").to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("trial_4"));
    config
}

#[test]
fn vilimek_simulation_is_deterministic_and_its_truth_reproduces_its_moments() {
    let dir = scratch("vilimek");
    let config = vilimek_in(&dir, |t| t);
    let first = std::fs::read(dir.join("sim/trial_2/emg.sto")).unwrap();
    let (ok, _, _) = myodyn(&[
        "simulate",
        config.to_str().unwrap(),
        "-o",
        dir.join("sim_again").to_str().unwrap(),
    ]);
    assert!(ok);
    assert_eq!(
        first,
        std::fs::read(dir.join("sim_again/trial_2/emg.sto")).unwrap(),
        "same seed, same EMG"
    );
    let truth: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sim/truth/truth.json")).unwrap())
            .unwrap();
    let r2 = |metrics: &Path| -> Vec<f64> {
        let m: Value = serde_json::from_str(&std::fs::read_to_string(metrics).unwrap()).unwrap();
        m["trials"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["dofs"][0]["r_squared"].as_f64().unwrap())
            .collect()
    };
    // Uncalibrated (all gains 1): good shape, wrong scale.
    run_ok(&config);
    let uncalibrated = r2(&dir.join("runs/vilimek_elbow/metrics.json"));
    // With the true gains, the EMG-driven model recovers the true moments up to what EMG
    // noise leaves: the peak of a noisy MVC envelope overestimates the true full-excitation
    // level (by 20–30 % here), so normalised excitations come out low and so do the moments.
    let true_gains = truth["true_strength_gain"].as_object().unwrap().clone();
    let truth_dir = dir.join("with_truth");
    std::fs::create_dir_all(&truth_dir).unwrap();
    let subject_text = std::fs::read_to_string(dir.join("vilimek_subject.toml")).unwrap();
    let mut with_gains = String::new();
    for line in subject_text.lines() {
        with_gains.push_str(line);
        with_gains.push('\n');
        if let Some(name) = line
            .strip_prefix("name = \"")
            .and_then(|l| l.strip_suffix('"'))
        {
            if let Some(g) = true_gains.get(name) {
                with_gains.push_str(&format!("strength_gain = {}\n", g.as_f64().unwrap()));
            }
        }
    }
    std::fs::write(dir.join("vilimek_subject.toml"), with_gains).unwrap();
    run_ok(&config);
    let calibrated = r2(&dir.join("runs/vilimek_elbow/metrics.json"));
    for (u, c) in uncalibrated.iter().zip(&calibrated) {
        assert!(*c > 0.95, "true gains: R² {c}");
        assert!(c > u, "true gains beat gains of 1: {c} vs {u}");
    }
    // The processed, MVC-normalised EMG follows the true excitation.
    let excitations = table(&dir.join("runs/vilimek_elbow/trial_1/excitations.sto"));
    let reference = table(&dir.join("sim/truth/trial_1_excitations.sto"))
        .interpolate_onto(excitations.time())
        .unwrap();
    let ours = excitations.column("BICshort").unwrap();
    let truth_e = reference.column("BIClong").unwrap();
    let a = myodyn_report::agreement(ours, truth_e);
    assert!(a.pearson_r.unwrap() > 0.97, "{a:?}");
}
