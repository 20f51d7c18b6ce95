//! The `myodyn` command end to end: example configurations run, `check` validates, and bad
//! configurations fail with one clear line naming the file and the key or label.

mod common;
use common::*;

fn scratch(name: &str) -> PathBuf {
    scratch_in("cli", name)
}

use serde_json::Value;
use std::path::PathBuf;

fn fails_with(args: &[&str], needles: &[&str]) {
    let (ok, _, err) = myodyn(args);
    assert!(!ok, "expected failure of {args:?}");
    for n in needles {
        assert!(err.contains(n), "stderr '{err}' does not contain '{n}'");
    }
}

#[test]
fn gait_c3d_example_runs_and_uses_the_scipy_exact_chain() {
    let dir = scratch("gait");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| t);
    let (ok, out, err) = myodyn(&["check", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("8 channel(s) at 1080"));
    let (ok, out, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("clipped"),
        "the quality table flags RGAS and RTIB:\n{out}"
    );

    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("runs/gait_c3d_emg/emg_summary.json")).unwrap(),
    )
    .unwrap();
    // The folder's page: the channel table (RGAS and RTIB marked clipped) and one envelope
    // panel per channel; `myodyn report` rebuilds it.
    let report_path = dir.join("runs/gait_c3d_emg/report.html");
    let report = std::fs::read_to_string(&report_path).unwrap();
    assert!(report.contains("<h2>Settings</h2>") && report.contains("session_peak"));
    let rows_marked = report
        .matches("<tr class=\"attention\"><td class=\"text\">R")
        .count();
    assert!(rows_marked >= 2, "RGAS and RTIB need attention");
    std::fs::remove_file(&report_path).unwrap();
    let (ok, _, err) = myodyn(&["report", dir.join("runs/gait_c3d_emg").to_str().unwrap()]);
    assert!(ok && report_path.exists(), "{err}");
    let envelopes = myodyn_io::read_table(
        &dir.join("runs/gait_c3d_emg/gait_emg/emg_envelopes.sto"),
        &Default::default(),
    )
    .unwrap();
    let csv = myodyn_io::read_table(
        &dir.join("runs/gait_c3d_emg/gait_emg/emg_envelopes.csv"),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(csv.columns(), envelopes.columns());
    let fixture: Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/fixtures/c3d_chain.json")).unwrap(),
    )
    .unwrap();
    let reference = fixture["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["file"] == "gait_emg.c3d" && r["setting"] == "seed_rms")
        .unwrap();
    for channel in summary["trials"][0]["channels"].as_array().unwrap() {
        let label = channel["channel"].as_str().unwrap();
        let divisor = channel["divisor"].as_f64().unwrap();
        let ours = envelopes.column(label).unwrap();
        let peak = ours.iter().copied().fold(0.0, f64::max);
        assert!(
            (peak - 1.0).abs() < 1e-12,
            "session peak normalisation of {label}"
        );
        assert!(
            report.contains(&format!("aria-label=\"{label} envelope\"")),
            "{label}"
        );
        let expected = &reference["channels"][label];
        for (k, i) in expected["indices"].as_array().unwrap().iter().enumerate() {
            let scipy = expected["envelope"][k].as_f64().unwrap();
            let i = i.as_u64().unwrap() as usize;
            assert!(
                (ours[i] * divisor - scipy).abs() <= 1e-10 * divisor,
                "{label} sample {i}"
            );
        }
    }
}

#[test]
fn mega_example_runs_with_notch_and_window() {
    let dir = scratch("mega");
    let config = config_copy("mega_knee_emg.toml", &dir, |t| t);
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let t = myodyn_io::read_table(
        &dir.join("runs/mega_knee_emg/knee_cycles/emg_envelopes.sto"),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(t.time()[0], 2.0);
    assert!((t.time()[t.n_rows() - 1] - 27.0).abs() < 1e-9);
    assert_eq!(t.n_rows(), 31251);
}

#[test]
fn unknown_key_is_named_with_file_and_line() {
    let dir = scratch("typo");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("band_hz", "bnad_hz")
    });
    fails_with(
        &["check", config.to_str().unwrap()],
        &["gait_c3d_emg.toml", "line 15", "bnad_hz"],
    );
}

#[test]
fn missing_file_is_named() {
    let dir = scratch("missing");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("gait_emg.c3d", "gait_emg_typo.c3d")
    });
    fails_with(
        &["run", config.to_str().unwrap()],
        &["gait_emg_typo.c3d", "does not exist"],
    );
    fails_with(
        &["check", "no/such/config.toml"],
        &["no/such/config.toml", "does not exist"],
    );
}

#[test]
fn cutoff_above_nyquist_names_channel_rate_and_limit() {
    let dir = scratch("nyquist");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("[20.0, 500.0]", "[20.0, 600.0]")
    });
    fails_with(
        &["check", config.to_str().unwrap()],
        &["gait_emg.c3d", "'RVAS'", "1080 Hz", "below 540 Hz"],
    );
}

#[test]
fn unknown_channel_lists_the_existing_ones() {
    let dir = scratch("channel");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("\"RVAS\"", "\"R_VAS\"")
    });
    fails_with(
        &["run", config.to_str().unwrap()],
        &["gait_emg.c3d", "no column 'R_VAS'", "RVAS, RLAT"],
    );
}

#[test]
fn mvc_without_the_channel_names_both_files() {
    let dir = scratch("mvc");
    let mvc = dir.join("mvc.csv");
    std::fs::write(&mvc, "time,OTHER\n0,1\n0.001,2\n").unwrap();
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace(
            "normalisation = \"session_peak\"",
            "normalisation = \"mvc\"",
        )
        .replace(
            "emg = \"",
            &format!("mvc = [\"{}\"]\nemg = \"", mvc.display()),
        )
    });
    fails_with(
        &["run", config.to_str().unwrap()],
        &["mvc.csv", "gait_emg.c3d", "no channel 'RVAS'"],
    );
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace(
            "normalisation = \"session_peak\"",
            "normalisation = \"mvc\"",
        )
    });
    fails_with(&["run", config.to_str().unwrap()], &["lists no mvc files"]);
}

#[test]
fn window_outside_the_emg_is_an_error() {
    let dir = scratch("window");
    let config = config_copy("mega_knee_emg.toml", &dir, |t| {
        t.replace("stop_s = 27.0", "stop_s = 40.0")
    });
    fails_with(
        &["check", config.to_str().unwrap()],
        &["mega.c3d", "shorter than the trial window"],
    );
}

#[test]
fn unsupported_paths_say_so() {
    let dir = scratch("unsupported");
    let config = config_copy("gait_c3d_emg.toml", &dir, |t| {
        t.replace("mode = \"emg\"", "mode = \"forward_dynamics\"")
    });
    fails_with(
        &["run", config.to_str().unwrap()],
        &["forward_dynamics", "unknown variant", "emg_driven"],
    );
    fails_with(&["report", dir.to_str().unwrap()], &["no metrics.json"]);
}

#[test]
fn emg_command_with_mvc_and_qa() {
    let dir = scratch("emg_command");
    let input = root().join("data/c3d/gait_emg.c3d");
    let out = dir.join("env.csv");
    let (ok, stdout, err) = myodyn(&[
        "emg",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--channels",
        "RGAS,LGAS",
        "--lowpass",
        "6",
        "--band",
        "10,450",
        "--mvc",
        input.to_str().unwrap(),
        "--qa",
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("RGAS") && stdout.contains("clipped"));
    let t = myodyn_io::read_table(&out, &Default::default()).unwrap();
    assert_eq!(t.labels(), &["RGAS", "LGAS"]);
    let peak = t
        .column("RGAS")
        .unwrap()
        .iter()
        .copied()
        .fold(0.0, f64::max);
    assert!(
        (peak - 1.0).abs() < 1e-12,
        "normalised by its own MVC peak: {peak}"
    );
    fails_with(
        &[
            "emg",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--channels",
            "RGAS",
            "--band",
            "20,600",
        ],
        &["'RGAS'", "1080 Hz", "below 540 Hz"],
    );
    fails_with(
        &[
            "emg",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--channels",
            "",
        ],
        &[],
    );
}

#[test]
fn curves_command_writes_the_reference_curves() {
    let dir = scratch("curves");
    let out = dir.join("degroote.csv");
    let (ok, _, err) = myodyn(&[
        "curves",
        "--family",
        "degroote2016",
        "--points",
        "5",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<(String, f64, f64)> = text
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].to_string(),
                f[1].parse().unwrap(),
                f[2].parse().unwrap(),
            )
        })
        .collect();
    assert_eq!(rows.len(), 20);
    let value = |curve: &str, x: f64| {
        rows.iter()
            .find(|r| r.0 == curve && (r.1 - x).abs() < 1e-9)
            .map(|r| r.2)
            .unwrap()
    };
    // REFERENCES §3, checked against OpenSim 4.6.
    assert!((value("active_force_length", 0.75) - 0.7781125487).abs() < 1e-9);
    assert!((value("force_velocity", 0.5) - 1.5884234012).abs() < 1e-9);
    assert!((value("force_velocity", -0.5) - 0.2340363935).abs() < 1e-9);
    let vilimek = dir.join("vilimek.csv");
    let (ok, _, _) = myodyn(&[
        "curves",
        "--family",
        "vilimek",
        "-o",
        vilimek.to_str().unwrap(),
    ]);
    assert!(ok);
    let text = std::fs::read_to_string(&vilimek).unwrap();
    assert!(
        !text.contains("tendon_force_length"),
        "vilimek has no tendon curve"
    );
    fails_with(
        &[
            "curves",
            "--family",
            "hill",
            "-o",
            vilimek.to_str().unwrap(),
        ],
        &["unknown muscle family 'hill'"],
    );
}

#[test]
fn a_tendon_override_the_curves_cannot_take_is_named() {
    let dir = scratch("tendon_override");
    let with_tendon = |value: &'static str| {
        move |t: String| {
            t.replace(
                "vilimek_elbow.toml\"\n",
                &format!("vilimek_elbow.toml\"\ntendon = \"{value}\"\n"),
            )
        }
    };
    // Vilimek's curves have no tendon curve: an elastic tendon is an error naming the muscle.
    let config = config_copy("vilimek_elbow.toml", &dir, with_tendon("elastic"));
    fails_with(
        &[
            "simulate",
            config.to_str().unwrap(),
            "-o",
            dir.join("sim").to_str().unwrap(),
        ],
        &[
            "vilimek_elbow.toml",
            "subject.tendon",
            "BIClong",
            "no tendon",
        ],
    );
    let config = config_copy("vilimek_elbow.toml", &dir, with_tendon("stiff"));
    fails_with(
        &["check", config.to_str().unwrap()],
        &["stiff", "rigid", "elastic"],
    );
}

#[test]
fn a_burst_variation_out_of_range_is_named() {
    let dir = scratch("burst_variation");
    let sim = dir.join("sim");
    for (value, expected) in [
        ("1.5", vec!["burst_variation", "[0, 1)", "1.5"]),
        // BIClong's largest burst with its peak at 0.8: 0.03 + 0.77·1.5 > 1.
        ("0.5", vec!["BIClong", "passes excitation 1"]),
    ] {
        let config = config_copy("vilimek_elbow.toml", &dir, move |t: String| {
            t.replace(
                "mvc_duration_s = 3.0\n",
                &format!("mvc_duration_s = 3.0\nburst_variation = {value}\n"),
            )
            .replace("peak = 0.45", "peak = 0.8")
        });
        fails_with(
            &[
                "simulate",
                config.to_str().unwrap(),
                "-o",
                sim.to_str().unwrap(),
            ],
            &expected,
        );
    }
    assert!(!sim.exists(), "nothing is written on an error");
}
