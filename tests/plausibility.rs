//! Impossible input is refused at the plan, naming the input: artefacts in raw EMG, envelopes
//! that are not envelopes, angles in the other unit than the header says, muscle parameters
//! that cannot fit the geometry, delays and windows longer than the trial.

mod common;
use common::*;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    scratch_in("plausibility", name)
}

/// `check` and `run` both refuse `config`, both naming every needle.
fn refused(config: &Path, needles: &[&str]) {
    for command in ["check", "run"] {
        let (ok, _, err) = myodyn(&[command, config.to_str().unwrap()]);
        assert!(!ok, "myodyn {command} accepted {}", config.display());
        for n in needles {
            assert!(
                err.contains(n),
                "myodyn {command}: '{err}' does not contain '{n}'"
            );
        }
    }
}

/// The shipped gait C3D's EMG channels as an .sto, with `edit` applied to the table.
fn raw_emg_copy(dir: &Path, edit: impl Fn(&mut myodyn_io::Table)) -> PathBuf {
    let c3d = myodyn_io::read_c3d_analogs(&root().join("data/c3d/gait_emg.c3d")).unwrap();
    let mut table = c3d
        .select(&["RGAS".to_string(), "RTIB".to_string()])
        .unwrap();
    edit(&mut table);
    let path = dir.join("raw.sto");
    myodyn_io::write_table(&path, &table).unwrap();
    path
}

fn raw_config(dir: &Path, emg: &Path) -> PathBuf {
    config_copy("gait_c3d_emg.toml", dir, |t| {
        let start = t.find("emg = \"").unwrap();
        let end = start + t[start..].find('\n').unwrap();
        let channels_start = t.find("channels = [").unwrap();
        let channels_end = channels_start + t[channels_start..].find('\n').unwrap();
        let t = format!(
            "{}emg = {:?}{}",
            &t[..start],
            emg.display().to_string(),
            &t[end..]
        );
        let (a, b) = (channels_start, channels_end);
        format!("{}channels = [\"RGAS\", \"RTIB\"]{}", &t[..a], &t[b..])
    })
}

#[test]
fn a_raw_emg_artefact_is_an_error_naming_the_file_channel_and_time() {
    let dir = scratch("artefact");
    // The clean copy runs; one sample of 1e308 does not.
    let clean = raw_emg_copy(&dir, |_| {});
    let config = raw_config(&dir, &clean);
    let (ok, _, err) = myodyn(&["check", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let clean_summary = json(&dir.join("runs/gait_c3d_emg/emg_summary.json"));
    let spiked = raw_emg_copy(&dir, |t| t.column_mut("RTIB").unwrap()[1000] = 1e308);
    let config = raw_config(&dir, &spiked);
    // The file's line: 6 header lines and the labels, then data row 1001 (index 1000) on line 1008.
    refused(
        &config,
        &[
            "raw.sto",
            "channel 'RTIB'",
            "artefact",
            "line 1008",
            "artefacts = \"interpolate\"",
        ],
    );
    // Bridged only when asked, and said: on the terminal and in the summary.
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("[emg]\n", "[emg]\nartefacts = \"interpolate\"\n");
    std::fs::write(&config, text).unwrap();
    let (ok, out, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("warning: trial") && out.contains("1 artefact sample(s) of channel RTIB"),
        "{out}"
    );
    let summary = json(&dir.join("runs/gait_c3d_emg/emg_summary.json"));
    let warnings = summary["trials"][0]["warnings"].to_string();
    assert!(warnings.contains("bridged linearly"), "{warnings}");
    // One bridged sample of 2 kHz EMG barely moves the envelope's peak.
    let peak = |s: &serde_json::Value| {
        s["trials"][0]["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["channel"] == "RTIB")
            .unwrap()["peak_in_window"]
            .as_f64()
            .unwrap()
    };
    let (before, after) = (peak(&clean_summary), peak(&summary));
    assert!((after / before - 1.0).abs() < 0.05, "{before} → {after}");
    // A whole column × 1e160: its squares overflow.
    let scaled = raw_emg_copy(&dir, |t| {
        t.column_mut("RGAS")
            .unwrap()
            .iter_mut()
            .for_each(|v| *v *= 1e160)
    });
    let config = raw_config(&dir, &scaled);
    refused(&config, &["raw.sto", "channel 'RGAS'"]);
}

#[test]
fn an_envelope_that_is_not_one_is_an_error() {
    let dir = scratch("envelope");
    let source = root().join("data/gait_lowerlimb/walk36/emgFilt.sto");
    let mut table = myodyn_io::read_table(&source, &Default::default()).unwrap();
    for label in table.labels().to_vec() {
        table
            .column_mut(&label)
            .unwrap()
            .iter_mut()
            .for_each(|v| *v = -*v);
    }
    let negated = dir.join("negated.sto");
    myodyn_io::write_table(&negated, &table).unwrap();
    let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replacen(
            &format!(
                "{}/data/gait_lowerlimb/walk36/emgFilt.sto",
                root().display()
            ),
            &negated.display().to_string(),
            1,
        )
    });
    refused(&config, &["negated.sto", "negative", "input = \"raw\""]);
}

#[test]
fn angles_in_the_other_unit_than_the_header_says_are_an_error() {
    let dir = scratch("angles");
    let config = simulated_elbow(&dir, "vilimek_elbow.toml");
    let (ok, _, err) = myodyn(&["check", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let kinematics = dir.join("sim/trial_1/kinematics.mot");
    let text = std::fs::read_to_string(&kinematics).unwrap();
    // Degrees marked as radians.
    std::fs::write(&kinematics, text.replace("inDegrees=yes", "inDegrees=no")).unwrap();
    refused(
        &config,
        &["kinematics.mot", "inDegrees=yes", "r_elbow_flex"],
    );
    // Radians marked as degrees.
    let mut table = myodyn_io::read_table(&kinematics, &Default::default()).unwrap();
    table
        .column_mut("r_elbow_flex")
        .unwrap()
        .iter_mut()
        .for_each(|v| *v = v.to_radians());
    table.in_degrees = true;
    myodyn_io::write_table(&kinematics, &table).unwrap();
    refused(&config, &["kinematics.mot", "look like radians"]);
}

#[test]
fn muscle_parameters_that_cannot_fit_the_geometry_are_an_error() {
    let dir = scratch("slack");
    let subject =
        std::fs::read_to_string(root().join("configs/subjects/gait2392_right_leg.toml")).unwrap();
    // soleus_r's tendon slack length set to 1 cm (0 ran on to 2.4e16 N before): its fibres
    // would span nearly the whole muscle-tendon unit.
    let start = subject.find("name = \"soleus_r\"").unwrap();
    let slack = start + subject[start..].find("tendon_slack_length = ").unwrap();
    let end = slack + subject[slack..].find('\n').unwrap();
    let with_slack = |value: &str| {
        format!(
            "{}tendon_slack_length = {value}{}",
            &subject[..slack],
            &subject[end..]
        )
    };
    let config = config_with_subject(
        "gait_lowerlimb.toml",
        &dir,
        "gait2392_right_leg.toml",
        &with_slack("0.01"),
    );
    refused(
        &config,
        &[
            "muscle 'soleus_r'",
            "tendon_slack_length 0.01 m",
            "optimal lengths",
        ],
    );
    // A slack length of 0 with the subject's elastic tendon is refused with the subject.
    let config = config_with_subject(
        "gait_lowerlimb.toml",
        &dir,
        "gait2392_right_leg.toml",
        &with_slack("0.0"),
    );
    refused(
        &config,
        &[
            "subject.toml",
            "muscle 'soleus_r'",
            "tendon_slack_length = 0",
            "elastic tendon",
        ],
    );
}

#[test]
fn a_delay_or_a_window_longer_than_the_trial_is_an_error() {
    let dir = scratch("delay");
    let subject =
        std::fs::read_to_string(root().join("configs/subjects/gait2392_right_leg.toml")).unwrap();
    let edited = subject.replacen("delay_s = ", "delay_s = 100.0 # was ", 1);
    assert_ne!(edited, subject, "the subject sets a delay");
    let config = config_with_subject(
        "gait_lowerlimb.toml",
        &dir,
        "gait2392_right_leg.toml",
        &edited,
    );
    // Refused as beyond physiology (at most 0.5 s) before the trial length is looked at.
    refused(&config, &["delay_s = 100", "[0, 0.5] s"]);
    let window = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("rms_window_s = 0.075", "rms_window_s = 30.0")
    });
    refused(&window, &["key emg.rms_window_s", "not shorter than trial"]);
}

/// Defects the fuzz harness found (tests/fuzz.rs), kept as regression tests.
#[test]
fn fuzz_findings_stay_fixed() {
    // A moment arm of 1e308 made moments of ±inf.
    let dir = scratch("fuzz_moment_arm");
    let source = root().join("data/arm26/moment_arms_r_elbow_flex.sto");
    let text = std::fs::read_to_string(&source).unwrap();
    let arms = dir.join("moment_arms_r_elbow_flex.sto");
    std::fs::write(&arms, text.replacen("0.0465968594", "1e308", 1)).unwrap();
    let config = config_copy("arm26_elbow.toml", &dir, |t| {
        t.replace(&source.display().to_string(), &arms.display().to_string())
    });
    refused(
        &config,
        &[
            "moment_arms_r_elbow_flex.sto",
            "a moment arm of 1e308",
            "column '",
        ],
    );

    // A muscle-tendon length of −0 (seed 20261218) was blamed on the speeds file: the speeds
    // check named only it. A length ≤ 0 is refused in the lengths file, naming its line.
    let dir = scratch("fuzz_length_zero");
    let source = root().join("data/arm26/muscle_tendon_lengths.sto");
    let text = std::fs::read_to_string(&source).unwrap();
    let lengths = dir.join("muscle_tendon_lengths.sto");
    std::fs::write(&lengths, text.replacen("0.189207729", "-0", 1)).unwrap();
    let config = config_copy("arm26_elbow_so.toml", &dir, |t| {
        t.replace(
            &source.display().to_string(),
            &lengths.display().to_string(),
        )
    });
    refused(
        &config,
        &[
            "muscle_tendon_lengths.sto",
            "a muscle-tendon length of -0 m",
            "line 77",
        ],
    );

    // Flen = 1 made Thelen's force–velocity curve divide by zero (forces of inf).
    let dir = scratch("fuzz_flen");
    let subject = std::fs::read_to_string(root().join("configs/subjects/arm26.toml")).unwrap();
    let config = config_with_subject(
        "arm26_elbow.toml",
        &dir,
        "arm26.toml",
        &subject.replacen("Flen = 1.8", "Flen = 1", 1),
    );
    refused(&config, &["subject.toml", "Flen = 1 must exceed 1"]);

    // A joint angle of 1e308 (degrees) made NaN fibre velocities through polynomial paths.
    let dir = scratch("fuzz_angle");
    let config = simulated_elbow(&dir, "vilimek_elbow.toml");
    let kinematics = dir.join("sim/trial_1/kinematics.mot");
    let text = std::fs::read_to_string(&kinematics).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    let at = rows.iter().position(|l| *l == "endheader").unwrap() + 50;
    let mut cells: Vec<String> = rows[at].split('\t').map(str::to_string).collect();
    cells[1] = "1e308".into();
    let mut rows: Vec<String> = rows.iter().map(|l| l.to_string()).collect();
    rows[at] = cells.join("\t");
    std::fs::write(&kinematics, rows.join("\n") + "\n").unwrap();
    refused(
        &config,
        &[
            "kinematics.mot",
            "a joint angle of 1e308",
            &format!("line {}", at + 1),
        ],
    );

    // The last time of that kinematics file turned into 1e308 (seed 99): the step of 1e308 s
    // made NaN fibre velocities through the derivative of the path lengths.
    let dir = scratch("fuzz_time");
    let config = simulated_elbow(&dir, "vilimek_elbow.toml");
    let kinematics = dir.join("sim/trial_1/kinematics.mot");
    let text = std::fs::read_to_string(&kinematics).unwrap();
    let mut rows: Vec<String> = text.lines().map(str::to_string).collect();
    let last = rows.len() - 1;
    let (time, rest) = rows[last].split_once('\t').unwrap();
    assert_eq!(time, "8.0");
    rows[last] = format!("1e308\t{rest}");
    std::fs::write(&kinematics, rows.join("\n") + "\n").unwrap();
    refused(
        &config,
        &[
            "kinematics.mot",
            &format!("line {}", last + 1),
            "time step 1e308 s from t = 7.99 s",
        ],
    );

    // A float C3D sample of -inf was read into the table.
    let path = root().join("data/c3d/gait_emg.c3d");
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[101138] = 0x80;
    bytes[101139] = 0x7f;
    let err = myodyn_io::parse_c3d_analogs(&path, &bytes)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("gait_emg.c3d") && err.contains("analog channel"),
        "{err}"
    );
}

#[test]
fn what_a_lab_should_see_is_said_on_the_terminal() {
    // An MVC below the trial's activity: the clamped excitation is a warning, not only a count
    // in metrics.json.
    let dir = scratch("mvc_below");
    let config = simulated_elbow(&dir, "vilimek_elbow.toml");
    let sim = dir.join("sim");
    let mvc = sim.join("mvc.sto");
    let mut table = myodyn_io::read_table(&mvc, &Default::default()).unwrap();
    for label in table.labels().to_vec() {
        table
            .column_mut(&label)
            .unwrap()
            .iter_mut()
            .for_each(|v| *v *= 0.2);
    }
    myodyn_io::write_table(&mvc, &table).unwrap();
    let (ok, out, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("warning: trial trial_1: channel") && out.contains("clamped"),
        "{out}"
    );
    // The same warnings in metrics.json and at the top of the trial in report.html.
    let run = dir.join("runs/vilimek_elbow");
    let metrics = json(&run.join("metrics.json"));
    let warnings = metrics["trials"][0]["warnings"].as_array().unwrap();
    assert!(!warnings.is_empty() && warnings[0].as_str().unwrap().contains("clamped"));
    let report = std::fs::read_to_string(run.join("report.html")).unwrap();
    assert!(report.contains("<p class=\"warning\">warning: trial trial_1: channel"));

    // `myodyn emg` refuses an artefact as the pipeline does.
    let raw = dir.join("raw.sto");
    let c3d = myodyn_io::read_c3d_analogs(&root().join("data/c3d/gait_emg.c3d")).unwrap();
    let mut t = c3d.select(&["RGAS".to_string()]).unwrap();
    t.column_mut("RGAS").unwrap()[500] = 1e308;
    myodyn_io::write_table(&raw, &t).unwrap();
    let out_file = dir.join("envelopes.sto");
    let (ok, _, err) = myodyn(&[
        "emg",
        raw.to_str().unwrap(),
        "-o",
        out_file.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("raw.sto") && err.contains("artefact"),
        "{err}"
    );
    assert!(!out_file.exists());
    let (ok, _, err) = myodyn(&[
        "emg",
        raw.to_str().unwrap(),
        "--repair-artefacts",
        "-o",
        out_file.to_str().unwrap(),
    ]);
    assert!(
        ok && err.contains("1 artefact sample(s) of channel 'RGAS' bridged"),
        "{err}"
    );
    assert!(out_file.exists());

    // An output folder that cannot be made says so, not "file does not exist".
    let proc_config = config_copy("arm26_elbow_so.toml", &dir, |t| {
        t.replace(
            &format!("\"{}/runs/arm26_elbow_so\"", dir.display()),
            "\"/proc/myodyn_cannot_write_here/run\"",
        )
    });
    let (ok, _, err) = myodyn(&["run", proc_config.to_str().unwrap()]);
    assert!(
        !ok && err.contains("cannot create the output folder"),
        "{err}"
    );
}

/// A configuration with a [simulation] whose trials have not been simulated yet says which
/// command makes them (a fresh clone's `myodyn run configs/vilimek_elbow.toml`).
#[test]
fn missing_simulated_trials_name_the_command_that_makes_them() {
    let dir = scratch("unsimulated");
    let config = config_copy("vilimek_elbow.toml", &dir, |t| t);
    refused(
        &config,
        &[
            "trial_1/emg.sto",
            "file does not exist",
            "myodyn simulate",
            "vilimek_elbow.toml",
        ],
    );
}

/// A configuration without a [simulation] that reads trials another configuration beside it
/// simulates (a fresh clone's `myodyn run configs/vilimek_elbow_so.toml`) names that
/// configuration and the simulate command; a missing calibrated subject names `myodyn calibrate`.
#[test]
fn missing_inputs_name_the_command_and_configuration_that_write_them() {
    let dir = scratch("unsimulated_so");
    config_copy("vilimek_elbow.toml", &dir, |t| t);
    let config = config_copy("vilimek_elbow_so.toml", &dir, |t| t);
    refused(
        &config,
        &[
            "trial_1/kinematics.mot",
            "file does not exist",
            "myodyn simulate",
            "vilimek_elbow.toml -o",
        ],
    );
    let calibrated = config_copy("vilimek_elbow_so.toml", &dir, |t| {
        t.replace(
            &format!(
                "\"{}/configs/subjects/vilimek_elbow.toml\"",
                root().display()
            ),
            "\"../elsewhere/calibrated_subject.toml\"",
        )
    });
    refused(
        &calibrated,
        &["calibrated_subject.toml", "myodyn calibrate"],
    );
}

/// Calibration bounds that some muscle cannot take are refused by `check`, before a
/// calibration would run into them; so are activation parameters beyond physiology.
#[test]
fn bounds_and_activation_parameters_beyond_physiology_are_refused_at_the_plan() {
    let dir = scratch("bounds_range");
    for (from, to, needles) in [
        (
            "name = \"delay_s\"\nbounds = [0.0, 0.15]",
            "name = \"delay_s\"\nbounds = [0.0, 2.0]",
            vec!["delay_s = 2", "[0, 0.5] s"],
        ),
        (
            "name = \"shape_factor\"\nbounds = [-3.0, -0.01]",
            "name = \"shape_factor\"\nbounds = [-5.0, -0.01]",
            vec!["shape_factor = -5", "[-3, 3]"],
        ),
    ] {
        let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
            assert!(t.contains(from), "{from}");
            t.replace(from, to)
        });
        let (ok, _, err) = myodyn(&["check", config.to_str().unwrap()]);
        assert!(!ok, "{to}");
        for n in needles {
            assert!(err.contains(n), "'{err}' does not say '{n}'");
        }
        assert!(err.contains("gait_lowerlimb.toml"), "{err}");
    }
    let subject = std::fs::read_to_string(root().join("configs/subjects/arm26.toml"))
        .unwrap()
        .replacen(
            "deactivation_time_constant_s = 0.04",
            "deactivation_time_constant_s = 40.0",
            1,
        );
    let config = config_with_subject("arm26_elbow.toml", &dir, "arm26.toml", &subject);
    let (ok, _, err) = myodyn(&["check", config.to_str().unwrap()]);
    assert!(
        !ok && err.contains("deactivation_time_constant_s") && err.contains("(0, 1] s"),
        "{err}"
    );
}

/// `myodyn emg --normalise`: session peak without an MVC file, the unit in the .sto header,
/// and the combinations that cannot be meant refused.
#[test]
fn myodyn_emg_normalises_as_asked_and_says_the_unit() {
    let dir = scratch("emg_normalise");
    let c3d = root().join("data/c3d/gait_emg.c3d");
    let out = dir.join("peak.sto");
    let (ok, _, err) = myodyn(&[
        "emg",
        c3d.to_str().unwrap(),
        "--channels",
        "RGAS,RTIB",
        "--normalise",
        "session-peak",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let table = myodyn_io::read_table(&out, &Default::default()).unwrap();
    assert_eq!(table.name, "myodyn emg envelopes (× session peak)");
    for column in table.columns() {
        let peak = column.iter().copied().fold(f64::MIN, f64::max);
        assert!((peak - 1.0).abs() < 1e-12, "{peak}");
    }
    let volts = dir.join("volts.sto");
    let (ok, _, err) = myodyn(&[
        "emg",
        c3d.to_str().unwrap(),
        "--channels",
        "RGAS",
        "-o",
        volts.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert_eq!(
        myodyn_io::read_table(&volts, &Default::default())
            .unwrap()
            .name,
        "myodyn emg envelopes (V)"
    );
    let (ok, _, err) = myodyn(&[
        "emg",
        c3d.to_str().unwrap(),
        "--normalise",
        "mvc",
        "-o",
        volts.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("needs the MVC trial"), "{err}");
    let (ok, _, err) = myodyn(&[
        "emg",
        c3d.to_str().unwrap(),
        "--mvc",
        c3d.to_str().unwrap(),
        "--normalise",
        "none",
        "-o",
        volts.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("would not be used"), "{err}");
}

/// `[cycles] swing_moment_leaves_out` says what the swing rule leaves out: without the rule it
/// has nothing to say, and only "cycle" and "swing" are values.
#[test]
fn what_the_swing_rule_leaves_out_needs_the_rule_and_a_known_value() {
    let dir = scratch("swing_leaves_out");
    let without_rule = config_copy("gait_lowerlimb.toml", &dir, |t| {
        let edited = t.replacen(
            "swing_moment_dof = \"ankle_angle_r\"\nswing_moment_limit_nm = 20.0\n",
            "",
            1,
        );
        assert_ne!(edited, t, "the shipped configuration has the swing rule");
        edited
    });
    refused(
        &without_rule,
        &["cycles.swing_moment_leaves_out", "needs swing_moment_dof"],
    );
    let unknown = config_copy("gait_lowerlimb.toml", &dir, |t| {
        t.replacen(
            "swing_moment_leaves_out = \"swing\"",
            "swing_moment_leaves_out = \"stance\"",
            1,
        )
    });
    refused(&unknown, &["stance", "cycle", "swing"]);
}
