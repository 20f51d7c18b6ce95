//! `myodyn study` against known truth: 20 simulated elbow subjects, each with gains of its own,
//! calibrated in one study; the union of shards, a resumed study and a one-thread study are the
//! same study, bit for bit.

mod common;
use common::*;
use std::path::{Path, PathBuf};

const SUBJECTS: usize = 20;

/// Deterministic gains in [0.7, 1.4] for subject `k` (a linear congruential sequence).
fn gains(k: usize) -> Vec<(&'static str, f64)> {
    let mut state = 12345u64 + 7919 * k as u64;
    [
        "BIClong", "BICshort", "BRA", "BRD", "TRIlong", "TRIlat", "TRImed",
    ]
    .iter()
    .map(|m| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*m, 0.7 + 0.7 * ((state >> 33) as f64 / (1u64 << 31) as f64))
    })
    .collect()
}

/// Simulate every subject into `dir/data/<subject>` and write the study's template (the
/// noise-free elbow: the true excitations as envelopes) and manifest.
fn synthetic_study(dir: &Path) -> PathBuf {
    let example = std::fs::read_to_string(root().join("configs/vilimek_elbow.toml")).unwrap();
    let start = example.find("[simulation.true_strength_gain]").unwrap();
    let end = start + example[start..].find("\n\n").unwrap();
    for k in 0..SUBJECTS {
        let name = format!("s{k:02}");
        let mut truth = String::from("[simulation.true_strength_gain]\n");
        for (m, g) in gains(k) {
            truth.push_str(&format!("{m} = {g}\n"));
        }
        let text = format!("{}{}{}", &example[..start], truth, &example[end..]).replace(
            "\"subjects/",
            &format!("\"{}/configs/subjects/", root().display()),
        );
        let config = dir.join(format!("simulate_{name}.toml"));
        std::fs::write(&config, text).unwrap();
        let (ok, _, err) = myodyn(&[
            "simulate",
            config.to_str().unwrap(),
            "-o",
            dir.join("data").join(&name).to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
    }
    let mut template = format!(
        "[run]\nname = \"elbow\"\nmode = \"emg_driven\"\n[subject]\nfile = {:?}\n[emg]\ninput = \"envelope\"\nnormalisation = \"none\"\n[calibration]\ntrials = [\"trial_1\", \"trial_2\"]\nstrength_gain_bounds = [0.3, 3.0]\n",
        root().join("configs/subjects/vilimek_elbow.toml").display().to_string()
    );
    for k in 1..=4 {
        template.push_str(&format!(
            "[[trial]]\nname = \"trial_{k}\"\nemg = \"data/{{subject}}/truth/trial_{k}_excitations.sto\"\nkinematics = \"data/{{subject}}/trial_{k}/kinematics.mot\"\ninverse_dynamics = \"data/{{subject}}/trial_{k}/inverse_dynamics.sto\"\ndofs = {{ r_elbow_flex = \"r_elbow_flex_moment\" }}\n"
        ));
    }
    template.push_str("[output]\ndir = \"unused\"\n");
    std::fs::write(dir.join("template.toml"), template).unwrap();
    manifest(dir, "study.toml", "study_out")
}

fn manifest(dir: &Path, name: &str, output: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!("[study]\nname = \"elbow20\"\nconfig = \"template.toml\"\noutput = \"{output}\"\n\n[subjects]\npattern = \"data/*/truth/truth.json\"\n"),
    )
    .unwrap();
    path
}

fn study(args: &[&str]) -> String {
    let (ok, out, err) = myodyn(args);
    assert!(ok, "{err}");
    out
}

#[test]
fn a_synthetic_study_recovers_every_subject_and_shards_and_resumes_exactly() {
    let dir = scratch_in("study", "elbow20");
    let manifest_path = synthetic_study(&dir);
    let m = manifest_path.to_str().unwrap();
    let out = study(&["study", m, "--jobs", "2"]);
    assert!(
        out.contains("20 runs in the study, 20 done, 0 up to date (skipped), 0 failed"),
        "{out}"
    );
    let results = dir.join("study_out");
    // Every subject's gains, recovered within 0.5 % (noise-free, as tests/calibration.rs).
    let parameters = std::fs::read_to_string(results.join("study_parameters.csv")).unwrap();
    let mut checked = 0;
    for line in parameters.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let k: usize = cells[0][1..].parse().unwrap();
        let muscle = cells[2].strip_prefix("strength_gain ").unwrap();
        let truth = gains(k).iter().find(|(m, _)| *m == muscle).unwrap().1;
        let value: f64 = cells[3].parse().unwrap();
        assert!(
            (value - truth).abs() <= 0.005 * truth,
            "{line}: truth {truth}"
        );
        checked += 1;
    }
    assert_eq!(checked, SUBJECTS * 7);
    let csv = std::fs::read_to_string(results.join("study.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + SUBJECTS * 4,
        "20 subjects × 4 trials × 1 dof"
    );
    let html = std::fs::read_to_string(results.join("study.html")).unwrap();
    assert!(html.contains("R² across subjects") && html.contains("href=\"runs/s"));

    // A rerun skips everything; a run folder removed is redone alone, and the study is the same.
    let out = study(&["study", m]);
    assert!(out.contains("0 done, 20 up to date"), "{out}");
    std::fs::remove_dir_all(results.join("runs/s07")).unwrap();
    let out = study(&["study", m]);
    assert!(out.contains("1 done, 19 up to date"), "{out}");
    assert_eq!(
        std::fs::read_to_string(results.join("study.csv")).unwrap(),
        csv
    );
    // A changed input is noticed: that subject is redone.
    let kinematics = dir.join("data/s03/trial_1/kinematics.mot");
    let text = std::fs::read_to_string(&kinematics).unwrap();
    std::fs::write(&kinematics, format!("{text}\n")).unwrap();
    let out = study(&["study", m]);
    assert!(out.contains("1 done, 19 up to date"), "{out}");

    // Three shards into another folder, gathered: the same study, bit for bit; and on one thread.
    let sharded = manifest(&dir, "sharded.toml", "sharded_out");
    let s = sharded.to_str().unwrap();
    let mut in_shards = 0;
    for i in 0..3 {
        let out = study(&["study", s, "--shard", &format!("{i}/3"), "--jobs", "1"]);
        let n: usize = out
            .split(" runs in shard")
            .next()
            .unwrap()
            .rsplit(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        in_shards += n;
    }
    assert_eq!(in_shards, SUBJECTS);
    study(&["study", s, "--gather"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("sharded_out/study.csv")).unwrap(),
        csv
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("sharded_out/study_parameters.csv")).unwrap(),
        parameters
    );
}

/// A run that fails does not stop the others; it is listed with its error.
#[test]
fn a_failing_run_is_listed_and_the_others_finish() {
    let dir = scratch_in("study", "failing");
    std::fs::create_dir_all(dir.join("data")).unwrap();
    let template = std::fs::read_to_string(root().join("configs/arm26_elbow_so.toml"))
        .unwrap()
        .replace(
            "\"subjects/",
            &format!("\"{}/configs/subjects/", root().display()),
        )
        .replace(
            "\"../data/arm26/arm26_InverseDynamics_filtered.sto\"",
            "\"{subject}_id.sto\"",
        )
        .replace("\"../data/", &format!("\"{}/data/", root().display()));
    std::fs::write(dir.join("template.toml"), template).unwrap();
    std::fs::copy(
        root().join("data/arm26/arm26_InverseDynamics_filtered.sto"),
        dir.join("good_id.sto"),
    )
    .unwrap();
    std::fs::write(dir.join("bad_id.sto"), "not a table\n").unwrap();
    std::fs::copy(
        root().join("data/arm26/arm26_InverseDynamics_filtered.sto"),
        dir.join("imported_id.sto"),
    )
    .unwrap();
    std::fs::copy(root().join("data/arm26/arm26.osim"), dir.join("arm26.osim")).unwrap();
    std::fs::write(
        dir.join("study.toml"),
        "[study]\nname = \"two\"\nconfig = \"template.toml\"\noutput = \"out\"\n\n[[subject]]\nname = \"good\"\n\n[[subject]]\nname = \"bad\"\n\n[[subject]]\nname = \"imported\"\nosim = \"arm26.osim\"\n\n[variants]\n\"static_optimization.criterion\" = [\"activation_squared\", \"min_max_activation\"]\n",
    )
    .unwrap();
    let (ok, out, err) = myodyn(&["study", dir.join("study.toml").to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("6 runs in the study, 4 done, 0 up to date (skipped), 2 failed"),
        "{out}"
    );
    assert!(
        out.contains("failed: bad/criterion=activation_squared") && out.contains("bad_id.sto"),
        "{out}"
    );
    let json = json(&dir.join("out/study.json"));
    assert_eq!(json["failed_or_missing"].as_array().unwrap().len(), 2);
    let imported_study = std::fs::read_to_string(dir.join("out/study.csv")).unwrap();
    assert!(imported_study.contains("imported,"), "{imported_study}");
    let html = std::fs::read_to_string(dir.join("out/study.html")).unwrap();
    assert!(html.contains("Failed or missing runs") && html.contains("Paired differences"));
    // The OpenSim model imported as a subject gives the shipped subject's static optimisation
    // (the shipped subjects/arm26.toml was imported from the same model).
    assert!(dir.join("out/subjects/imported.toml").exists());
    let activations = |subject: &str| {
        myodyn_io::read_table(
            &dir.join(format!(
                "out/runs/{subject}/criterion=activation_squared/elbow_flexion/activations.sto"
            )),
            &Default::default(),
        )
        .unwrap()
    };
    let (imported, shipped) = (activations("imported"), activations("good"));
    for m in shipped.labels() {
        let worst = imported
            .column(m)
            .unwrap()
            .iter()
            .zip(shipped.column(m).unwrap())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{m}: {worst}");
    }
}
