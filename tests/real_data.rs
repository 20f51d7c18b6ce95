//! Real lab data: envelope baselines against numpy, smoothed muscle-tendon speeds against scipy,
//! both through a real EMG-driven run on the shipped gait trials.

mod common;
use common::*;

fn gait_config(
    dir: &std::path::Path,
    emg_extra: &str,
    geometry: &str,
    subject: Option<&str>,
) -> std::path::PathBuf {
    config_copy("gait_lowerlimb.toml", dir, |t| {
        // The example already removes a 1st-percentile baseline and smooths the speeds at 6 Hz;
        // `emg_extra` and `geometry` replace those lines.
        let mut t = t.replace(
            "baseline = \"percentile\"\nbaseline_percentile = 1.0",
            emg_extra,
        );
        if !geometry.is_empty() {
            t = t.replace("[geometry]\nvelocity_lowpass_hz = 6.0", geometry);
        }
        if let Some(s) = subject {
            t = t.replace(
                &format!(
                    "{}/configs/subjects/gait2392_right_leg.toml",
                    root().display()
                ),
                s,
            );
        }
        t
    })
}

#[test]
fn envelope_baselines_match_numpy_percentiles() {
    let fixture = json(&root().join("tests/fixtures/gait_smoothing.json"));
    for (p, key) in [(1.0, "p1"), (5.0, "p5")] {
        let dir = scratch_in("real_data", &format!("baseline_{key}"));
        let config = gait_config(
            &dir,
            &format!("baseline = \"percentile\"\nbaseline_percentile = {p:?}"),
            "",
            None,
        );
        let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
        assert!(ok, "{err}");
        let metrics = json(&dir.join("runs/gait_lowerlimb/metrics.json"));
        let walk45 = metrics_trial(&metrics, "walk45");
        for b in walk45["emg_baselines"].as_array().unwrap() {
            let channel = b["channel"].as_str().unwrap();
            let expected = fixture["walk45_baselines"][channel][key].as_f64().unwrap();
            assert!(
                (b["baseline"].as_f64().unwrap() - expected).abs() < 1e-12,
                "{channel} {key}"
            );
        }
        // walk45's soleus rests at about 0.06 (data README); the corrected excitation starts there.
        let soleus = fixture["walk45_baselines"]["soleus_r"][key]
            .as_f64()
            .unwrap();
        assert!(soleus > 0.05 && soleus < 0.08);
    }
}

#[test]
fn smoothed_speeds_match_scipy() {
    let fixture = json(&root().join("tests/fixtures/gait_smoothing.json"));
    let dir = scratch_in("real_data", "speeds");
    // Rigid tendons: fibre velocity = lengthening speed × cos φ, so the speed is recoverable.
    let subject = root().join("tests/data/gait2392_rigid.toml");
    let config = gait_config(
        &dir,
        "",
        "[geometry]\nvelocity_lowpass_hz = 6.0",
        Some(&subject.display().to_string()),
    );
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let run = dir.join("runs/gait_lowerlimb/walk36");
    let read = |stem: &str| {
        myodyn_io::read_table(&run.join(format!("{stem}.sto")), &Default::default()).unwrap()
    };
    let (velocities, pennation) = (read("fiber_velocities"), read("pennation_angles"));
    let time = floats(&fixture["walk36_time"]);
    for muscle in ["soleus_r", "vas_lat_r", "bifemlh_r"] {
        let expected = floats(&fixture["walk36_smoothed_speeds_6hz"][muscle]);
        let scale = expected.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let v = velocities.column(muscle).unwrap();
        let phi = pennation.column(muscle).unwrap();
        for (k, &t) in velocities.time().iter().enumerate() {
            let i = time.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
            let ours = v[k] / phi[k].cos();
            assert!(
                (ours - expected[i]).abs() <= 1e-9 * scale,
                "{muscle} at {t}: {ours} vs {}",
                expected[i]
            );
        }
    }
}

/// A walk36-only configuration with `[cycles]` (the distance rule alone: the shipped swing rule
/// is left out), the given window and inverse-dynamics file.
fn walk36_cycles_config(
    dir: &std::path::Path,
    window: &str,
    id: &std::path::Path,
) -> std::path::PathBuf {
    config_copy("gait_lowerlimb.toml", dir, |t| {
        let end = t.find("\n[[trial]]\nname = \"walk45\"").unwrap();
        let output = t.find("\n[output]").unwrap();
        format!("{}{}", &t[..end], &t[output..])
            .replace(
                "trials = [\"walk36\", \"run81_first20\"]",
                "trials = [\"walk36\"]",
            )
            .replace("start_s = 19.0\nstop_s = 29.0\n", window)
            .replace(
                "swing_moment_dof = \"ankle_angle_r\"\nswing_moment_limit_nm = 20.0\nswing_moment_leaves_out = \"swing\"\n",
                "",
            )
            .replace(
                &format!("{}/data/gait_lowerlimb/walk36/id.sto", root().display()),
                &id.display().to_string(),
            )
    })
}

fn cycles_of(dir: &std::path::Path) -> Vec<(f64, f64, String)> {
    let text = std::fs::read_to_string(dir.join("runs/gait_lowerlimb/walk36/cycles.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            (
                cells[1].parse().unwrap(),
                cells[2].parse().unwrap(),
                cells[4].to_string(),
            )
        })
        .collect()
}

/// Cycle segmentation on the knee angle finds walk36's strides: every cycle holds exactly one
/// knee-flexion peak found independently by scipy (tests/fixtures/make_gait_cycles_fixture.py),
/// and every such peak between the first and last cycle boundary is in a cycle.
#[test]
fn cycles_are_walk36_strides() {
    let dir = scratch_in("real_data", "cycles");
    let id = root().join("data/gait_lowerlimb/walk36/id.sto");
    let config = walk36_cycles_config(&dir, "", &id);
    let (ok, out, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("without flagged cycles"), "{out}");
    let cycles = cycles_of(&dir);
    let peaks = floats(
        &json(&root().join("tests/fixtures/gait_knee_peaks.json"))["walk36"]
            ["knee_flexion_peak_times_s"],
    );
    let (first, last) = (cycles[0].0, cycles[cycles.len() - 1].1);
    let inside: Vec<f64> = peaks
        .iter()
        .copied()
        .filter(|p| *p > first && *p < last)
        .collect();
    assert_eq!(cycles.len(), inside.len(), "one cycle per stride");
    assert_eq!(cycles.len(), 53);
    for (start, end, _) in &cycles {
        let n = inside
            .iter()
            .filter(|p| **p >= *start && **p < *end)
            .count();
        assert_eq!(n, 1, "cycle {start}–{end} s holds {n} knee-flexion peaks");
    }
}

/// The plausibility check flags a corrupted stride inserted into a clean stretch of walk36 (a
/// second plantarflexion peak in swing, as the other foot's force in run81) and none of the
/// clean ones; the report shows it and the metrics leave it out.
#[test]
fn a_corrupted_stride_is_flagged_and_only_it() {
    let dir = scratch_in("real_data", "corrupted");
    let window = "start_s = 10.0\nstop_s = 33.0\n";
    let clean_id = root().join("data/gait_lowerlimb/walk36/id.sto");
    let config = walk36_cycles_config(&dir, window, &clean_id);
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let clean = cycles_of(&dir);
    assert!(clean.len() >= 18, "{} cycles", clean.len());
    assert!(
        clean.iter().all(|c| c.2.is_empty()),
        "a clean stretch: {clean:?}"
    );
    // Corrupt the stride that starts after 20 s: −250 N·m at 25 % of it, 60 ms wide.
    let (start, end, _) = clean.iter().find(|c| c.0 > 20.0).cloned().unwrap();
    let mut id = myodyn_io::read_table(&clean_id, &Default::default()).unwrap();
    let k = id.index_of("ankle_angle_r_moment").unwrap();
    let time = id.time().to_vec();
    let mut columns = id.columns().to_vec();
    let peak_at = start + 0.25 * (end - start);
    for (v, t) in columns[k].iter_mut().zip(&time) {
        *v -= 250.0 * (-((t - peak_at) / 0.03).powi(2)).exp();
    }
    id = myodyn_io::Table::new(time, id.labels().to_vec(), columns).unwrap();
    let corrupted_id = dir.join("id_corrupted.sto");
    myodyn_io::write_table(&corrupted_id, &id).unwrap();
    let config = walk36_cycles_config(&dir, window, &corrupted_id);
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let flagged: Vec<_> = cycles_of(&dir)
        .into_iter()
        .filter(|c| !c.2.is_empty())
        .collect();
    assert_eq!(flagged.len(), 1, "{flagged:?}");
    assert!((flagged[0].0 - start).abs() < 1e-9 && flagged[0].2 == "outlier");
    let metrics = json(&dir.join("runs/gait_lowerlimb/metrics.json"));
    let ankle = &metrics["trials"][0]["dofs"][0];
    assert_eq!(ankle["dof"], "ankle_angle_r");
    let without = &ankle["without_flagged_cycles"];
    assert!(without["samples"].as_u64().unwrap() < ankle["samples"].as_u64().unwrap());
    let html = std::fs::read_to_string(dir.join("runs/gait_lowerlimb/report.html")).unwrap();
    assert!(
        html.contains("1 flagged")
            && html.contains("flagged-cycle")
            && html.contains("without flagged cycles")
    );
}

/// `[geometry] length_lowpass_hz`: the lengths the muscles see are scipy's zero-phase
/// butter(2) of the shipped lengths (recovered from the rigid-tendon fibre state:
/// l_MT = l_TS + l_M·cos φ).
#[test]
fn smoothed_lengths_match_scipy() {
    let fixture = json(&root().join("tests/fixtures/gait_smoothing.json"));
    let dir = scratch_in("real_data", "lengths");
    let subject_path = root().join("tests/data/gait2392_rigid.toml");
    let config = gait_config(
        &dir,
        "",
        "[geometry]\nlength_lowpass_hz = 4.0",
        Some(&subject_path.display().to_string()),
    );
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let subject =
        myodyn_model::Subject::parse(&std::fs::read_to_string(&subject_path).unwrap(), "rigid")
            .unwrap();
    let run = dir.join("runs/gait_lowerlimb/walk36");
    let read = |stem: &str| {
        myodyn_io::read_table(&run.join(format!("{stem}.sto")), &Default::default()).unwrap()
    };
    let (fibres, pennation) = (read("fiber_lengths"), read("pennation_angles"));
    let time = floats(&fixture["walk36_time"]);
    for muscle in ["soleus_r", "vas_lat_r", "bifemlh_r"] {
        let expected = floats(&fixture["walk36_smoothed_lengths_4hz"][muscle]);
        let slack = subject
            .muscles
            .iter()
            .find(|m| m.name() == muscle)
            .unwrap()
            .unit
            .parameters
            .tendon_slack_length;
        let (l, phi) = (
            fibres.column(muscle).unwrap(),
            pennation.column(muscle).unwrap(),
        );
        for (k, &t) in fibres.time().iter().enumerate() {
            let i = time.iter().position(|&x| (x - t).abs() < 1e-9).unwrap();
            let ours = slack + l[k] * phi[k].cos();
            assert!(
                (ours - expected[i]).abs() <= 1e-12,
                "{muscle} at {t}: {ours} vs {}",
                expected[i]
            );
        }
    }
}

/// A `[cycles]` signal that no file of the trial has is an error naming the key and the files.
#[test]
fn unknown_cycle_signal_is_named() {
    let dir = scratch_in("real_data", "bad_signal");
    let id = root().join("data/gait_lowerlimb/walk36/id.sto");
    let config = walk36_cycles_config(&dir, "", &id);
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("signal = \"knee_angle_r\"", "signal = \"knee_r\"");
    std::fs::write(&config, text).unwrap();
    for command in ["check", "run"] {
        let (ok, _, err) = myodyn(&[command, config.to_str().unwrap()]);
        assert!(!ok, "{command}");
        assert!(
            err.contains("cycles.signal") && err.contains("knee_r") && err.contains("ik.sto"),
            "{command}: {err}"
        );
    }
}

/// Fibre velocities beyond ±v_max are flagged per frame (`fiber_velocity_beyond_max.sto`, 1 or
/// 0 per muscle), and the per-muscle counts in metrics.json are those frames.
#[test]
fn fibre_velocity_flags_per_frame_match_the_counts() {
    let dir = scratch_in("real_data", "velocity_flags");
    // The shipped, unfiltered speeds: glitches push some fibres beyond v_max.
    let config = gait_config(&dir, "", "", None);
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("[geometry]\nvelocity_lowpass_hz = 6.0", "");
    std::fs::write(&config, text).unwrap();
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let metrics = json(&dir.join("runs/gait_lowerlimb/metrics.json"));
    let mut flagged_somewhere = 0;
    for t in metrics["trials"].as_array().unwrap() {
        let name = t["trial"].as_str().unwrap();
        let flags = myodyn_io::read_table(
            &dir.join(format!(
                "runs/gait_lowerlimb/{name}/fiber_velocity_beyond_max.sto"
            )),
            &Default::default(),
        )
        .unwrap();
        for m in t["muscles"].as_array().unwrap() {
            let muscle = m["muscle"].as_str().unwrap();
            let column = flags.column(muscle).unwrap();
            assert!(column.iter().all(|v| *v == 0.0 || *v == 1.0));
            let frames = column.iter().filter(|v| **v == 1.0).count() as u64;
            assert_eq!(
                frames,
                m["frames_fiber_velocity_beyond_max"].as_u64().unwrap(),
                "{name} {muscle}"
            );
            flagged_somewhere += frames;
        }
    }
    assert!(
        flagged_somewhere > 0,
        "the unfiltered speeds exceed v_max somewhere"
    );
}

/// The swing-phase rule on the shipped running trial: the other foot's force plate puts a
/// plantarflexion moment into the right ankle's inverse dynamics while the right foot is in the
/// air (data/README.md). With a 20 N·m limit the rule flags such strides of run81 and none of
/// the walking trials; each flagged stride's swing peak is beyond the limit, each kept one within.
#[test]
fn the_swing_rule_flags_runnings_corrupted_strides_and_no_walking_stride() {
    let dir = scratch_in("real_data", "swing_rule");
    // The shipped configuration has the rule.
    let config = config_copy("gait_lowerlimb.toml", &dir, |t| {
        assert!(
            t.contains("swing_moment_dof = \"ankle_angle_r\"\nswing_moment_limit_nm = 20.0\nswing_moment_leaves_out = \"swing\"\n"),
            "{t}"
        );
        t
    });
    let (ok, _, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let count = |trial: &str| -> (usize, usize, usize) {
        let text =
            std::fs::read_to_string(dir.join(format!("runs/gait_lowerlimb/{trial}/cycles.csv")))
                .unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let peak_at = header.iter().position(|h| *h == "swing_peak_nm").unwrap();
        let (mut cycles, mut swing, mut wrong) = (0, 0, 0);
        for line in text.lines().skip(1) {
            let cells: Vec<&str> = line.split(',').collect();
            cycles += 1;
            let peak: f64 = cells[peak_at].parse().unwrap_or(f64::NAN);
            if cells[4] == "swing_moment" {
                swing += 1;
                wrong += usize::from(peak.is_nan() || peak <= 20.0);
            } else if cells[4].is_empty() {
                wrong += usize::from(peak > 20.0);
            }
        }
        (cycles, swing, wrong)
    };
    for trial in ["walk36", "walk45"] {
        let (_, swing, wrong) = count(trial);
        assert_eq!((swing, wrong), (0, 0), "{trial}");
    }
    let (cycles, swing, wrong) = count("run81_rest");
    assert_eq!(wrong, 0);
    // `check` counts each rule's strides as cycles.csv flags them.
    let outliers = std::fs::read_to_string(dir.join("runs/gait_lowerlimb/run81_rest/cycles.csv"))
        .unwrap()
        .lines()
        .filter(|l| l.split(',').nth(4) == Some("outlier"))
        .count();
    let (ok, out, err) = myodyn(&["check", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    let line = format!(
        "{cycles} cycles, {} flagged by [cycles] ({swing} swing_moment, {outliers} outlier)",
        swing + outliers
    );
    assert!(out.contains(&line), "{line} not in {out}");
    // 31 of 48 strides: the count an independent analysis of these data made with the same rule.
    assert_eq!((cycles, swing), (48, 31));
    let metrics = json(&dir.join("runs/gait_lowerlimb/metrics.json"));
    let run81 = metrics_trial(&metrics, "run81_rest");
    let flags: Vec<&str> = run81["cycles"]["cycles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["flag"].as_str().unwrap())
        .collect();
    assert_eq!(flags.iter().filter(|f| **f == "swing_moment").count(), 31);
    // The shipped rule leaves out the swing frames of the strides it flags, and the outliers
    // whole: left out that way, about three quarters of run81_rest's frames stay in (each
    // flagged stride keeps its stance, two thirds of it); whole strides would keep a third.
    for c in run81["cycles"]["cycles"].as_array().unwrap() {
        let expected = match c["flag"].as_str().unwrap() {
            "" => "",
            "swing_moment" => "swing",
            _ => "cycle",
        };
        assert_eq!(c["left_out"], expected, "{c}");
    }
    let frames = run81["frames"].as_f64().unwrap();
    let whole_strides_out: f64 = run81["cycles"]["cycles"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["flag"] != "")
        .map(|c| (c["end_s"].as_f64().unwrap() - c["start_s"].as_f64().unwrap()) * 100.0)
        .sum();
    for dof in run81["dofs"].as_array().unwrap() {
        let kept = dof["without_flagged_cycles"]["samples"].as_f64().unwrap();
        assert!(
            kept / frames > 0.6 && kept / frames < 0.9,
            "{kept} of {frames}"
        );
        assert!(kept > frames - whole_strides_out + 1000.0, "{kept}");
    }
}

/// The swing rule's swing from a ground-reaction-force file: where the foot's vertical force is
/// below the threshold. walk36 with a force file that lifts the foot only from 0.30 to 0.50 s
/// into one stride: that stride's swing peak is the largest |ankle moment| of the ID file over
/// exactly those frames (computed here from the file), and only it can be flagged; a force that
/// never leaves the ground flags nothing; a missing column or a file that does not cover the
/// trial is an error naming the file.
#[test]
fn the_swing_rule_takes_swing_from_ground_reaction_forces_when_given() {
    let dir = scratch_in("real_data", "swing_grf");
    let id_path = root().join("data/gait_lowerlimb/walk36/id.sto");
    let id = myodyn_io::read_table(&id_path, &Default::default()).unwrap();
    let time = id.time().to_vec();
    let ankle = id.columns()[id.index_of("ankle_angle_r_moment").unwrap()].clone();
    let (lift, land) = (21.30, 21.50);
    let grf = |name: &str, force: &dyn Fn(f64) -> f64, column: &str| {
        let path = dir.join(name);
        let table = myodyn_io::Table::new(
            time.clone(),
            vec![column.to_string()],
            vec![time.iter().map(|&t| force(t)).collect()],
        )
        .unwrap();
        myodyn_io::write_table(&path, &table).unwrap();
        path
    };
    let config_with = |grf: &std::path::Path, limit: f64| {
        let base = walk36_cycles_config(&dir, "start_s = 19.0\nstop_s = 29.0\n", &id_path);
        let text = std::fs::read_to_string(&base)
            .unwrap()
            .replacen(
                "crossing = \"falling\"\n",
                &format!("crossing = \"falling\"\nswing_moment_dof = \"ankle_angle_r\"\nswing_moment_limit_nm = {limit:?}\nswing_force_column = \"ground_force_vy\"\n"),
                1,
            )
            .replacen(
                "name = \"walk36\"\n",
                &format!("name = \"walk36\"\nground_reactions = {:?}\n", grf.display().to_string()),
                1,
            );
        std::fs::write(&base, text).unwrap();
        base
    };
    let swing_peaks = || -> Vec<(f64, f64, String, f64)> {
        let text =
            std::fs::read_to_string(dir.join("runs/gait_lowerlimb/walk36/cycles.csv")).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let peak_at = header.iter().position(|h| *h == "swing_peak_nm").unwrap();
        text.lines()
            .skip(1)
            .map(|l| {
                let c: Vec<&str> = l.split(',').collect();
                (
                    c[1].parse().unwrap(),
                    c[2].parse().unwrap(),
                    c[4].to_string(),
                    c[peak_at].parse().unwrap_or(f64::NAN),
                )
            })
            .collect()
    };
    let lifted = grf(
        "lifted.mot",
        &|t| {
            if (lift..=land).contains(&t) {
                3.0
            } else {
                750.0
            }
        },
        "ground_force_vy",
    );
    let (ok, _, err) = myodyn(&["run", config_with(&lifted, 5.0).to_str().unwrap()]);
    assert!(ok, "{err}");
    let expected = time
        .iter()
        .zip(&ankle)
        .filter(|(t, _)| (lift..=land).contains(*t))
        .map(|(_, m)| m.abs())
        .fold(0.0, f64::max);
    let cycles = swing_peaks();
    let mut seen = 0;
    for (start, end, flag, peak) in &cycles {
        if *start <= lift && land < *end {
            seen += 1;
            assert!(
                (peak - expected).abs() <= 1e-9 * expected.max(1.0),
                "{peak} vs {expected}"
            );
            assert_eq!(flag, if expected > 5.0 { "swing_moment" } else { "" });
        } else {
            assert!(
                peak.is_nan() && flag != "swing_moment",
                "{start}: {flag} {peak}"
            );
        }
    }
    assert_eq!(seen, 1, "{cycles:?}");
    let grounded = grf("grounded.mot", &|_| 750.0, "ground_force_vy");
    let (ok, _, err) = myodyn(&["run", config_with(&grounded, 5.0).to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(swing_peaks().iter().all(|c| c.2.is_empty() && c.3.is_nan()));
    let renamed = grf("renamed.mot", &|_| 750.0, "Fy");
    let (ok, _, err) = myodyn(&["check", config_with(&renamed, 5.0).to_str().unwrap()]);
    assert!(
        !ok && err.contains("renamed.mot")
            && err.contains("no column 'ground_force_vy'")
            && err.contains("Fy"),
        "{err}"
    );
    let short_time: Vec<f64> = time.iter().copied().filter(|&t| t < 25.0).collect();
    let short = dir.join("short.mot");
    let table = myodyn_io::Table::new(
        short_time.clone(),
        vec!["ground_force_vy".into()],
        vec![vec![750.0; short_time.len()]],
    )
    .unwrap();
    myodyn_io::write_table(&short, &table).unwrap();
    let (ok, _, err) = myodyn(&["run", config_with(&short, 5.0).to_str().unwrap()]);
    assert!(
        !ok && err.contains("short.mot") && err.contains("cover"),
        "{err}"
    );
}

/// OpenSim 4's states and Moco's tables label a coordinate by its path: `[cycles] signal =
/// "knee_angle_r"` finds `/jointset/walker_knee_r/knee_angle_r/value` of the Moco walking
/// kinematics (data/walking_moco). That trial holds one stride, so no whole cycle: `check`,
/// the terminal and metrics.json say so instead of a silent "0 of 0 cycles"; `check` also
/// notes the file's wrong nColumns.
#[test]
fn coordinates_labelled_by_opensim_paths_are_found_and_one_stride_is_said() {
    let dir = scratch_in("real_data", "moco_paths");
    let config = config_copy("moco_walk.toml", &dir, |t| {
        format!("{t}\n[cycles]\nsignal = \"knee_angle_r\"\ncrossing = \"falling\"\n")
    });
    let warning =
        "[cycles] found no whole cycle (from one falling crossing of knee_angle_r to the next)";
    let (ok, out, err) = myodyn(&["check", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("0 cycles, 0 flagged") && out.contains(warning),
        "{out}"
    );
    // Its header's nColumns=40 against 32 labels is tolerated, and said.
    assert!(
        out.contains("note: ") && out.contains("coordinates.sto: header says nColumns=40"),
        "{out}"
    );
    let (ok, out, err) = myodyn(&["run", config.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains(warning), "{out}");
    let metrics = json(&dir.join("runs/moco_walk/metrics.json"));
    let warnings = metrics["trials"][0]["warnings"].as_array().unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.as_str().unwrap().contains(warning)),
        "{warnings:?}"
    );
}
