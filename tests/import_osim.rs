//! `myodyn import-osim` on a model with one muscle of every OpenSim 4.6 muscle class
//! (tests/fixtures/make_osim_classes_fixture.py): each class maps to its family, the Millard
//! curves equal what OpenSim 4.6 evaluates for the loaded model, the dofs leave out the
//! translation, and what cannot be reproduced is printed per muscle.

mod common;
use common::*;
use myodyn_muscle::Curves;

/// A curve's (value, slope) at x.
type Curve<'a> = dyn Fn(f64) -> (f64, f64) + 'a;

fn import(dir: &std::path::Path, extra: &[&str]) -> (bool, String, String, std::path::PathBuf) {
    let out = dir.join("subject.toml");
    let model = root().join("tests/fixtures/osim_all_classes.osim");
    let mut args = vec![
        "import-osim",
        model.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (ok, stdout, stderr) = myodyn(&args);
    (ok, stdout, stderr, out)
}

#[test]
fn every_muscle_class_imports_with_its_own_curves() {
    let dir = scratch_in("import_osim", "classes");
    let (ok, stdout, stderr, out) = import(&dir, &[]);
    assert!(ok, "{stderr}");
    let subject =
        myodyn_model::Subject::parse(&std::fs::read_to_string(&out).unwrap(), "subject.toml")
            .unwrap();
    assert_eq!(
        subject.dofs,
        ["knee_angle"],
        "the slider's sled_tx is a translation"
    );
    assert!(stdout.contains("left out sled_tx"), "{stdout}");
    let family = |name: &str| {
        subject
            .muscles
            .iter()
            .find(|m| m.name() == name)
            .unwrap()
            .unit
            .parameters
            .curves
            .family_name()
    };
    for (muscle, expected) in [
        ("millard", "millard2012"),
        ("accel", "millard2012"),
        ("thelen", "thelen2003"),
        ("degroote", "degroote2016"),
        ("rigid", "points"),
        ("schutte", "points"),
        ("delp", "points"),
    ] {
        assert_eq!(family(muscle), expected, "{muscle}");
    }
    // What departs from OpenSim is said on the terminal, per muscle.
    for needle in [
        "muscle 'accel' (Millard2012AccelerationMuscle): its fibre mass",
        "muscle 'schutte' (Schutte1993Muscle_Deprecated): Schutte's force–velocity formula",
        "muscle 'delp' (Delp1990Muscle_Deprecated): its activation dynamics",
    ] {
        assert!(stdout.contains(needle), "{needle} not in:\n{stdout}");
    }
    assert!(
        !stdout.contains("muscle 'millard'"),
        "the equilibrium muscle is reproduced exactly: {stdout}"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("# concentric_slope_at_vmax 0.05 in the model is 0 as OpenSim 4.6 uses it")
    );
    // The rigid-tendon and activation switches.
    let unit = |name: &str| {
        &subject
            .muscles
            .iter()
            .find(|m| m.name() == name)
            .unwrap()
            .unit
            .parameters
    };
    assert_eq!(unit("rigid").tendon, myodyn_muscle::Tendon::Rigid);
    assert_eq!(unit("degroote").tendon, myodyn_muscle::Tendon::Rigid);
    assert_eq!(unit("millard").tendon, myodyn_muscle::Tendon::Elastic);
    assert_eq!(unit("millard").fiber_damping, 0.05);
    // The deprecated classes' tendon curve is over 1 + strain.
    let Curves::Points(schutte) = &unit("schutte").curves else {
        panic!("points")
    };
    let tendon = schutte.tendon_force_length.as_ref().unwrap();
    assert!((tendon.value(1.0123) - 0.227).abs() < 1e-12);

    // The Millard curves as OpenSim 4.6 evaluates them for this model.
    let fixture = json(&root().join("tests/fixtures/osim_all_classes_curves.json"));
    for name in ["millard", "accel"] {
        let curves = &unit(name).curves;
        let checks: [(&str, &Curve); 4] = [
            ("active_force_length", &|x| {
                curves.active_force_length_with_slope(x)
            }),
            ("force_velocity", &|x| {
                let h = 1e-7;
                (
                    curves.force_velocity(x, 1.0),
                    (curves.force_velocity(x + h, 1.0) - curves.force_velocity(x - h, 1.0))
                        / (2.0 * h),
                )
            }),
            ("fiber_force_length", &|x| {
                curves.passive_force_length_with_slope(x)
            }),
            ("tendon_force_length", &|x| {
                curves.tendon_force_length_with_slope(x).unwrap()
            }),
        ];
        for (key, ours) in checks {
            let c = &fixture[name][key];
            for ((x, value), slope) in floats(&c["x"])
                .iter()
                .zip(floats(&c["value"]))
                .zip(floats(&c["slope"]))
            {
                let (v, s) = ours(*x);
                assert!(
                    (v - value).abs() <= 1e-9 * value.abs().max(1.0),
                    "{name} {key} at {x}: {v} vs OpenSim {value}"
                );
                // The force–velocity slope here is a central difference.
                let tolerance = if key == "force_velocity" { 1e-6 } else { 1e-9 };
                assert!(
                    (s - slope).abs() <= tolerance * slope.abs().max(1.0),
                    "{name} {key} slope at {x}: {s} vs OpenSim {slope}"
                );
            }
        }
    }
}

#[test]
fn dofs_are_chosen_and_checked() {
    let dir = scratch_in("import_osim", "dofs");
    let (ok, _, stderr, out) = import(&dir, &["--dofs", "knee_angle,sled_tx"]);
    assert!(ok, "{stderr}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("dofs = [\"knee_angle\", \"sled_tx\"]"),
        "{text}"
    );
    let (ok, _, stderr, _) = import(&dir, &["--dofs", "knee"]);
    assert!(!ok);
    assert!(
        stderr.contains("no coordinate 'knee'") && stderr.contains("knee_angle, sled_tx"),
        "{stderr}"
    );
}

/// An EMG map whose channel cell names two channels ("a;b") drives the muscle by their mean.
#[test]
fn an_emg_map_cell_with_two_channels_drives_the_muscle_by_their_mean() {
    let dir = scratch_in("import_osim", "emg_map");
    let map = dir.join("map.csv");
    std::fs::write(
        &map,
        "emg_channel,muscle,basis\nVL;VM,millard,mean of the vasti\nTA,thelen,direct\n",
    )
    .unwrap();
    let (ok, _, stderr, out) = import(&dir, &["--emg-map", map.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    let subject =
        myodyn_model::Subject::parse(&std::fs::read_to_string(&out).unwrap(), "subject.toml")
            .unwrap();
    let millard = subject
        .muscles
        .iter()
        .find(|m| m.name() == "millard")
        .unwrap();
    assert_eq!(millard.channels, ["VL", "VM"]);
    assert_eq!(millard.weights, [0.5, 0.5]);
}

/// The Moco walking model's 18 right-leg muscles (Millard2012EquilibriumMuscle, compliant
/// tendons, fibre damping 0.01), imported by `import-osim` with no edit, reproduce OpenSim 4.6's
/// own forward simulation of each muscle on its muscle-tendon length over the trial with its
/// EMG envelope as activation (tests/fixtures/make_moco_forces_fixture.py; accuracy 1e-9, the
/// activation piecewise linear between the fixture's 2 ms frames): fibre length within 1e-4
/// relative and tendon force within 1e-4 of F_max (measured: 2e-5 and 5e-5 at worst, gaslat_r;
/// the others 1e-6). Coarser frames than the activation's knots are checked by
/// crates/myodyn-muscle/tests/opensim.rs on gait data.
#[test]
fn moco_walking_muscles_reproduce_opensims_fibre_dynamics() {
    let dir = scratch_in("import_osim", "moco");
    let fixture = json(&root().join("tests/fixtures/moco_forces.json"));
    let muscles = fixture["muscles"].as_object().unwrap();
    let names: Vec<&str> = muscles.keys().map(String::as_str).collect();
    let out = dir.join("subject.toml");
    let model = root().join("data/walking_moco/subject_walk_scaled.osim");
    let (ok, _, err) = myodyn(&[
        "import-osim",
        model.to_str().unwrap(),
        "--muscles",
        &names.join(","),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let subject =
        myodyn_model::Subject::parse(&std::fs::read_to_string(&out).unwrap(), "moco").unwrap();
    let floats = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let mut failures = Vec::new();
    for (name, samples) in muscles {
        let muscle = subject.muscles.iter().find(|m| m.name() == name).unwrap();
        let f_max = muscle.unit.parameters.max_isometric_force;
        let states = muscle.unit.evaluate_series(
            &floats(&samples["time"]),
            &floats(&samples["activation"]),
            &floats(&samples["length"]),
            &floats(&samples["speed"]),
        );
        let (fibre, force) = (
            floats(&samples["fiber_length"]),
            floats(&samples["tendon_force"]),
        );
        let (mut worst_length, mut worst_force) = (0.0f64, 0.0f64);
        for (i, s) in states.iter().enumerate() {
            worst_length = worst_length.max((s.fiber_length - fibre[i]).abs() / fibre[i]);
            worst_force = worst_force.max((s.tendon_force - force[i]).abs() / f_max);
        }
        eprintln!(
            "{name}: fibre length {worst_length:.1e} relative, tendon force {worst_force:.1e} of F_max"
        );
        if !(worst_length <= 1e-4 && worst_force <= 1e-4) {
            failures.push(format!("{name}: {worst_length:.2e}, {worst_force:.2e}"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
