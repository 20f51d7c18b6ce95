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
        let mut t = t
            .replace(
                "normalisation = \"none\"",
                &format!("normalisation = \"none\"\n{emg_extra}"),
            )
            .replace("[emg]", &format!("{geometry}\n[emg]"));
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
        let walk45 = metrics["trials"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["trial"] == "walk45")
            .unwrap();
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
        "[geometry]\nvelocity_lowpass_hz = 6.0\n",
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
