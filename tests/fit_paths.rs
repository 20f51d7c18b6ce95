//! `myodyn fit-paths` on a coordinate sweep of gait2392's right leg (OpenSim 4.6,
//! `tests/fixtures/make_gait2392_sweep.sh`): the fitted polynomial paths against OpenSim's own
//! lengths and moment arms over the gait trials in data/ (computed from the model and the trials'
//! kinematics, not from the sweep), and an EMG-driven run that needs only the kinematics.

mod common;
use common::*;
use myodyn_io::{read_table, ReadOptions};

fn fitted(dir: &std::path::Path) -> std::path::PathBuf {
    let out = dir.join("gait2392_right_leg_paths.toml");
    let (ok, summary, err) = myodyn(&[
        "fit-paths",
        root()
            .join("tests/fixtures/gait2392_sweep")
            .to_str()
            .unwrap(),
        "--subject",
        root()
            .join("configs/subjects/gait2392_right_leg.toml")
            .to_str()
            .unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(summary.contains("worst held-out RMS"), "{summary}");
    out
}

/// Held out from the sweep and over every frame of walk36, walk45 and run81: length RMS below
/// 0.1 mm and moment-arm RMS below 1 mm for each of the 11 muscles (issue goal).
#[test]
fn fitted_paths_reproduce_opensim_over_the_gait_trials() {
    let dir = scratch_in("fit_paths", "gait2392");
    let subject_file = fitted(&dir);
    let csv = std::fs::read_to_string(subject_file.with_extension("fit.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 11);
    for r in &rows {
        let (length_rms, arm_rms): (f64, f64) = (r[5].parse().unwrap(), r[7].parse().unwrap());
        assert!(length_rms < 0.1 && arm_rms < 1.0, "{r:?}");
    }
    let text = std::fs::read_to_string(&subject_file).unwrap();
    let subject = myodyn_model::Subject::parse(&text, "fitted").unwrap();
    for trial in ["walk36", "walk45", "run81"] {
        let data = root().join("data/gait_lowerlimb").join(trial);
        let read = |f: &str| read_table(&data.join(f), &ReadOptions::default()).unwrap();
        let mut kinematics = read("ik.sto");
        kinematics.degrees_to_radians(|c| !c.starts_with("pelvis_t"));
        let lengths = read("muscle_tendon_lengths.sto");
        let arms: Vec<(String, myodyn_io::Table)> =
            ["knee_angle_r", "ankle_angle_r", "hip_flexion_r"]
                .iter()
                .map(|c| (c.to_string(), read(&format!("moment_arms_{c}.sto"))))
                .collect();
        for m in &subject.muscles {
            let path = m.path.as_ref().expect("every muscle fitted");
            let columns: Vec<&[f64]> = path
                .coordinates
                .iter()
                .map(|c| kinematics.column(c).unwrap())
                .collect();
            let q = |f: usize| -> Vec<f64> { columns.iter().map(|c| c[f]).collect() };
            let frames = kinematics.n_rows();
            let reference = lengths.column(m.name()).unwrap();
            let rms = |e: &dyn Fn(usize) -> f64| {
                ((0..frames).map(|f| e(f).powi(2)).sum::<f64>() / frames as f64).sqrt()
            };
            let length_rms = rms(&|f| path.length(&q(f)) - reference[f]);
            assert!(
                length_rms < 1e-4,
                "{trial} {}: length RMS {length_rms} m",
                m.name()
            );
            for (coordinate, table) in &arms {
                let reference = table.column(m.name()).unwrap();
                let arm_rms = match path.coordinates.iter().position(|c| c == coordinate) {
                    Some(j) => rms(&|f| path.moment_arm(&q(f), j) - reference[f]),
                    None => rms(&|f| reference[f]),
                };
                assert!(
                    arm_rms < 1e-3,
                    "{trial} {} about {coordinate}: moment-arm RMS {arm_rms} m",
                    m.name()
                );
            }
        }
    }
}

/// The gait example on the fitted paths and the kinematics alone (no geometry tables) makes
/// the moments it makes on OpenSim's tables.
#[test]
fn an_emg_driven_run_needs_only_the_kinematics() {
    let dir = scratch_in("fit_paths", "driven");
    let subject_file = fitted(&dir);
    let only_walk36 = |t: &str| {
        let cut = t.find("[[trial]]\nname = \"walk45\"").unwrap();
        let out = t.find("[output]").unwrap();
        format!("{}{}", &t[..cut], &t[out..]).replace(
            "trials = [\"walk36\", \"run81_first20\"]",
            "trials = [\"walk36\"]",
        )
    };
    let tables_written = config_copy("gait_lowerlimb.toml", &dir, |t| {
        only_walk36(&t).replace("runs/gait_lowerlimb\"", "runs/tables\"")
    });
    let tables = dir.join("gait_tables.toml");
    std::fs::rename(&tables_written, &tables).unwrap();
    let paths = config_copy("gait_lowerlimb.toml", &dir, |t| {
        let t = only_walk36(&t)
            .replace(
                &format!(
                    "\"{}/configs/subjects/gait2392_right_leg.toml\"",
                    root().display()
                ),
                &format!("\"{}\"", subject_file.display()),
            )
            .replace("velocity_lowpass_hz = 6.0", "coordinate_lowpass_hz = 6.0")
            .replace("runs/gait_lowerlimb\"", "runs/paths\"");
        t.lines()
            .filter(|l| {
                !l.starts_with("muscle_tendon_lengths")
                    && !l.starts_with("muscle_tendon_velocities")
                    && !l.starts_with("moment_arms")
            })
            .collect::<Vec<_>>()
            .join("\n")
    });
    let paths_copy = dir.join("gait_paths.toml");
    std::fs::rename(&paths, &paths_copy).unwrap();
    for config in [&tables, &paths_copy] {
        let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
        assert!(ok, "{}: {err}", config.display());
    }
    let moments = |run: &str| {
        read_table(
            &dir.join("runs").join(run).join("walk36/moments.sto"),
            &ReadOptions::default(),
        )
        .unwrap()
    };
    let (a, b) = (moments("tables"), moments("paths"));
    for dof in ["ankle_angle_r", "knee_angle_r"] {
        let (x, y) = (
            a.column(&format!("{dof}_model")).unwrap(),
            b.column(&format!("{dof}_model")).unwrap(),
        );
        let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let rms =
            (x.iter().zip(y).map(|(p, q)| (p - q).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
        println!("{dof}: RMS difference {rms:.3} N·m of a peak {peak:.1} N·m");
        assert!(rms < 0.01 * peak, "{dof}: {rms} N·m of {peak}");
    }
}

/// A sweep folder without its moment arms, or with tables of other lengths, says what it needs.
#[test]
fn a_broken_sweep_says_what_is_missing() {
    let dir = scratch_in("fit_paths", "broken");
    let sweep = dir.join("sweep");
    std::fs::create_dir_all(&sweep).unwrap();
    let fixture = root().join("tests/fixtures/gait2392_sweep");
    for f in ["coordinates.sto", "muscle_tendon_lengths.sto"] {
        std::fs::copy(fixture.join(f), sweep.join(f)).unwrap();
    }
    let subject = root().join("configs/subjects/gait2392_right_leg.toml");
    let out = dir.join("out.toml");
    let run = || {
        myodyn(&[
            "fit-paths",
            sweep.to_str().unwrap(),
            "--subject",
            subject.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
    };
    let (ok, _, err) = run();
    assert!(
        !ok && err.contains("moment_arms_hip_flexion_r.sto") && err.contains("opensim_sweep.py"),
        "{err}"
    );
    for entry in std::fs::read_dir(&fixture).unwrap() {
        let p = entry.unwrap().path();
        std::fs::copy(&p, sweep.join(p.file_name().unwrap())).unwrap();
    }
    let text = std::fs::read_to_string(sweep.join("moment_arms_knee_angle_r.sto")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.pop();
    std::fs::write(
        sweep.join("moment_arms_knee_angle_r.sto"),
        lines.join("\n").replace("nRows=1000", "nRows=999") + "\n",
    )
    .unwrap();
    let (ok, _, err) = run();
    assert!(
        !ok && err.contains("moment_arms_knee_angle_r.sto") && err.contains("999 samples"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
    // A swept coordinate that does not vary has nothing to fit against.
    std::fs::copy(
        fixture.join("moment_arms_knee_angle_r.sto"),
        sweep.join("moment_arms_knee_angle_r.sto"),
    )
    .unwrap();
    let text = std::fs::read_to_string(fixture.join("coordinates.sto")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let labels = lines.iter().position(|l| l.starts_with("time")).unwrap();
    let knee = lines[labels]
        .split('\t')
        .position(|c| c == "knee_angle_r")
        .unwrap();
    for line in lines.iter_mut().skip(labels + 1) {
        let mut cells: Vec<&str> = line.split('\t').collect();
        cells[knee] = "-1";
        *line = cells.join("\t");
    }
    std::fs::write(sweep.join("coordinates.sto"), lines.join("\n") + "\n").unwrap();
    let (ok, _, err) = run();
    assert!(!ok && err.contains("'knee_angle_r' does not vary"), "{err}");
    assert!(!out.exists(), "nothing written");
    // One digit of a moment arm turned into an exponent (the fuzz harness's seed 20261217:
    // 0.0422948044545216 → 0.042294804454e216) is refused with its line, not fitted to inf.
    std::fs::copy(
        fixture.join("coordinates.sto"),
        sweep.join("coordinates.sto"),
    )
    .unwrap();
    let text = std::fs::read_to_string(fixture.join("moment_arms_knee_angle_r.sto")).unwrap();
    assert!(text.contains("0.0422948044545216"));
    std::fs::write(
        sweep.join("moment_arms_knee_angle_r.sto"),
        text.replacen("0.0422948044545216", "0.042294804454e216", 1),
    )
    .unwrap();
    let (ok, _, err) = run();
    assert!(
        !ok && err.contains("moment_arms_knee_angle_r.sto")
            && err.contains("a moment arm of 4.2294804454e214 m")
            && err.contains("line "),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
}
