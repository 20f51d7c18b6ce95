//! myodyn-muscle against OpenSim 4.6: De Groote curves on a grid and arm26's Thelen muscles at
//! static equilibrium (fixture: tests/fixtures/make_opensim_fixtures.py); the `points` family
//! against OpenSim's SimmSpline (tests/fixtures/make_ceinms_fixture.py).

use myodyn_muscle::{
    Curves, DeGrooteCurves, MuscleParameters, MuscleTendonUnit, Pennation, Tendon, ThelenCurves,
};
use serde_json::Value;
use std::path::Path;

/// A JSON array of numbers.
fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}
fn fixture() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join("tests/fixtures/opensim_muscles.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn degroote_curves_match_opensim_on_a_grid() {
    let data = fixture();
    let d = &data["degroote2016"];
    let c = Curves::DeGroote2016(DeGrooteCurves::default());
    let check = |xs: &str, ys: &str, f: &dyn Fn(f64) -> f64| {
        for (x, y) in floats(&d[xs]).iter().zip(floats(&d[ys])) {
            assert!(
                (f(*x) - y).abs() <= 1e-9 * y.abs().max(1.0),
                "{ys} at {x}: {} vs OpenSim {y}",
                f(*x)
            );
        }
    };
    check("normalized_fiber_length", "active_force_length", &|x| {
        c.active_force_length(x)
    });
    check("normalized_fiber_length", "passive_force_length", &|x| {
        c.passive_force_length(x)
    });
    check("normalized_fiber_velocity", "force_velocity", &|x| {
        c.force_velocity(x, 1.0)
    });
    check("normalized_tendon_length", "tendon_force_length", &|x| {
        c.tendon_force_length(x).unwrap()
    });
}

fn arm26_unit(name: &str, m: &Value, tendon: Tendon) -> MuscleTendonUnit {
    let curves = Curves::Thelen2003(ThelenCurves {
        fmax_tendon_strain: m["FmaxTendonStrain"].as_f64().unwrap(),
        fmax_muscle_strain: m["FmaxMuscleStrain"].as_f64().unwrap(),
        kshape_active: m["KshapeActive"].as_f64().unwrap(),
        kshape_passive: m["KshapePassive"].as_f64().unwrap(),
        af: m["Af"].as_f64().unwrap(),
        flen: m["Flen"].as_f64().unwrap(),
        ..ThelenCurves::default()
    });
    let mut p = MuscleParameters::new(name, curves);
    p.max_isometric_force = m["max_isometric_force"].as_f64().unwrap();
    p.optimal_fiber_length = m["optimal_fiber_length"].as_f64().unwrap();
    p.tendon_slack_length = m["tendon_slack_length"].as_f64().unwrap();
    p.pennation_angle_at_optimal = m["pennation_angle_at_optimal"].as_f64().unwrap();
    p.max_contraction_velocity = m["max_contraction_velocity"].as_f64().unwrap();
    p.maximum_pennation_angle = m["maximum_pennation_angle"].as_f64().unwrap();
    p.pennation = Pennation::ConstantThickness;
    p.tendon = tendon;
    MuscleTendonUnit::new(p).unwrap()
}

#[test]
fn arm26_thelen_equilibrium_matches_opensim() {
    let data = fixture();
    let mut checked = 0;
    let mut worst = 0.0f64;
    for (name, m) in data["arm26_thelen_equilibrium"]["muscles"]
        .as_object()
        .unwrap()
    {
        let unit = arm26_unit(name, m, Tendon::Elastic);
        for row in m["equilibria"].as_array().unwrap() {
            let a = row["activation"].as_f64().unwrap();
            let l = row["muscle_tendon_length"].as_f64().unwrap();
            let s = unit.evaluate(a, l, 0.0);
            assert!(!s.flags.not_converged, "{name} at {l}");
            for (ours, key) in [
                (s.fiber_length, "fiber_length"),
                (s.pennation_angle, "pennation_angle"),
                (s.tendon_force, "tendon_force"),
            ] {
                let reference = row[key].as_f64().unwrap();
                let relative = (ours - reference).abs() / reference.abs().max(1e-12);
                worst = worst.max(if reference == 0.0 {
                    ours.abs()
                } else {
                    relative
                });
                assert!(
                    relative <= 1e-6 || (reference == 0.0 && ours.abs() < 1e-12),
                    "{name} a = {a}, l_MT = {l}: {key} {ours} vs OpenSim {reference} ({relative:e})"
                );
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 6 * 48);
    eprintln!("worst relative difference from OpenSim: {worst:e}");
}

#[test]
fn rigid_and_elastic_agree_as_the_tendon_stiffens() {
    let data = fixture();
    let m = &data["arm26_thelen_equilibrium"]["muscles"]["BIClong"];
    let rigid = arm26_unit("BIClong", m, Tendon::Rigid);
    let l = 0.36;
    let reference = rigid.evaluate(0.7, l, 0.0).tendon_force;
    let mut previous_gap = f64::INFINITY;
    for strain in [0.033, 0.01, 0.003, 0.001, 0.0003] {
        let mut stiff = arm26_unit("BIClong", m, Tendon::Elastic).parameters;
        if let Curves::Thelen2003(c) = &mut stiff.curves {
            c.fmax_tendon_strain = strain;
        }
        let unit = MuscleTendonUnit::new(stiff).unwrap();
        let gap = (unit.evaluate(0.7, l, 0.0).tendon_force - reference).abs();
        assert!(
            gap < previous_gap,
            "strain {strain}: gap {gap} did not shrink"
        );
        previous_gap = gap;
    }
    assert!(previous_gap / reference < 2e-3, "{previous_gap}");
}

#[test]
fn forces_are_finite_and_nonnegative_and_problems_are_flagged() {
    let data = fixture();
    let m = &data["arm26_thelen_equilibrium"]["muscles"]["TRIlong"];
    for tendon in [Tendon::Rigid, Tendon::Elastic] {
        let unit = arm26_unit("TRIlong", m, tendon);
        let rest = unit.parameters.optimal_fiber_length + unit.parameters.tendon_slack_length;
        for i in 0..=60 {
            let l = rest * (0.75 + 0.01 * i as f64);
            for a in [0.0, 0.01, 0.3, 1.0] {
                for v in [-0.5, 0.0, 0.4] {
                    let s = unit.evaluate(a, l, v);
                    assert!(
                        s.tendon_force.is_finite() && s.tendon_force >= 0.0,
                        "{tendon:?} {a} {l} {v}: {s:?}"
                    );
                    assert!(s.fiber_force >= 0.0);
                    if s.tendon_force == 0.0 {
                        assert!(
                            s.flags.slack || a == 0.0 || s.flags.fiber_velocity_beyond_max,
                            "a zero force comes with a reason: {s:?}"
                        );
                    }
                }
            }
        }
        // Shorter than the tendon: slack, flagged.
        let s = unit.evaluate(1.0, 0.5 * unit.parameters.tendon_slack_length, 0.0);
        assert!(s.flags.slack && s.tendon_force == 0.0);
    }
}

#[test]
fn bad_parameters_name_the_muscle() {
    let mut p = MuscleParameters::new("soleus_r", Curves::by_name("thelen2003").unwrap());
    p.optimal_fiber_length = -0.05;
    let e = MuscleTendonUnit::new(p).unwrap_err().to_string();
    assert!(
        e.contains("soleus_r") && e.contains("optimal_fiber_length"),
        "{e}"
    );
    let mut p = MuscleParameters::new("BIC", Curves::by_name("vilimek").unwrap());
    p.tendon = Tendon::Elastic;
    let e = MuscleTendonUnit::new(p).unwrap_err().to_string();
    assert!(e.contains("BIC") && e.contains("no tendon"), "{e}");
}

#[test]
fn descending_limb_dip_is_flagged() {
    // Vilimek curves, rigid tendon: past l̃ = 1 the parabola falls faster than the passive
    // exponential rises until about l̃ = 1.3, so the unit's stiffness is negative there.
    let mut p = MuscleParameters::new("dip", Curves::by_name("vilimek").unwrap());
    p.pennation = Pennation::None;
    let unit = MuscleTendonUnit::new(p.clone()).unwrap();
    let at = |l_norm: f64| {
        unit.evaluate(
            1.0,
            p.tendon_slack_length + l_norm * p.optimal_fiber_length,
            0.0,
        )
    };
    assert!(at(1.15).flags.negative_stiffness);
    assert!(!at(0.9).flags.negative_stiffness);
    assert!(at(1.15).stiffness < 0.0);
}

#[test]
fn point_curves_match_opensim_simmspline() {
    let fixture = {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/ceinms_points.json");
        serde_json::from_str::<Value>(&std::fs::read_to_string(path).unwrap()).unwrap()
    };
    let Some(Curves::Points(points)) = Curves::by_name("points") else {
        panic!("points family");
    };
    for (name, curve) in [
        ("activeForceLength", &points.active_force_length),
        ("passiveForceLength", &points.passive_force_length),
        ("forceVelocity", &points.force_velocity),
    ] {
        let x = floats(&fixture["curves"][name]["x"]);
        let y = floats(&fixture["curves"][name]["y"]);
        for (at, expected) in x.iter().zip(&y) {
            let ours = curve.value(*at);
            assert!(
                (ours - expected).abs() <= 1e-12 * expected.abs().max(1.0),
                "{name}({at}) = {ours}, SimmSpline {expected}"
            );
        }
    }
    // Outside the points the curve stays at its end values (CEINMS), and the family clamps ṽ.
    let c = Curves::by_name("points").unwrap();
    assert_eq!(c.active_force_length(7.0), 0.0);
    assert_eq!(c.force_velocity(3.0, 1.0), c.force_velocity(1.0, 1.0));
}

fn millard_fixture() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join("tests/fixtures/millard_curves.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The shape a fixture entry describes, from OpenSim's property names.
fn millard_shape(parameters: &Value) -> myodyn_muscle::MillardShape {
    let mut s = myodyn_muscle::MillardShape::default();
    let get = |curve: &str, key: &str| parameters[curve][key].as_f64();
    let set = |target: &mut f64, v: Option<f64>| {
        if let Some(v) = v {
            *target = v;
        }
    };
    set(
        &mut s.min_norm_active_fiber_length,
        get("active", "min_norm_active_fiber_length"),
    );
    set(
        &mut s.transition_norm_fiber_length,
        get("active", "transition_norm_fiber_length"),
    );
    set(
        &mut s.max_norm_active_fiber_length,
        get("active", "max_norm_active_fiber_length"),
    );
    set(
        &mut s.shallow_ascending_slope,
        get("active", "shallow_ascending_slope"),
    );
    set(&mut s.minimum_value, get("active", "minimum_value"));
    set(
        &mut s.concentric_slope_at_vmax,
        get("fv", "concentric_slope_at_vmax"),
    );
    set(
        &mut s.concentric_slope_near_vmax,
        get("fv", "concentric_slope_near_vmax"),
    );
    set(&mut s.isometric_slope, get("fv", "isometric_slope"));
    set(
        &mut s.eccentric_slope_at_vmax,
        get("fv", "eccentric_slope_at_vmax"),
    );
    set(
        &mut s.eccentric_slope_near_vmax,
        get("fv", "eccentric_slope_near_vmax"),
    );
    set(
        &mut s.max_eccentric_velocity_force_multiplier,
        get("fv", "max_eccentric_velocity_force_multiplier"),
    );
    set(
        &mut s.concentric_curviness,
        get("fv", "concentric_curviness"),
    );
    set(&mut s.eccentric_curviness, get("fv", "eccentric_curviness"));
    set(
        &mut s.fiber_strain_at_zero_force,
        get("fiber", "strain_at_zero_force"),
    );
    set(
        &mut s.fiber_strain_at_one_norm_force,
        get("fiber", "strain_at_one_norm_force"),
    );
    s.fiber_stiffness_at_low_force = get("fiber", "stiffness_at_low_force");
    s.fiber_stiffness_at_one_norm_force = get("fiber", "stiffness_at_one_norm_force");
    s.fiber_curviness = get("fiber", "curviness");
    set(
        &mut s.tendon_strain_at_one_norm_force,
        get("tendon", "strain_at_one_norm_force"),
    );
    s.tendon_stiffness_at_one_norm_force = get("tendon", "stiffness_at_one_norm_force");
    s.tendon_norm_force_at_toe_end = get("tendon", "norm_force_at_toe_end");
    s.tendon_curviness = get("tendon", "curviness");
    s
}

/// Every Millard curve, value and slope, against OpenSim 4.6 to 1e-9 over and beyond its
/// domain, for the default shape, a shape with every parameter moved, and one with only the
/// strains moved (OpenSim then fills the optional parameters itself).
#[test]
fn millard_curves_match_opensim() {
    let data = millard_fixture();
    for (name, entry) in data["shapes"].as_object().unwrap() {
        let shape = millard_shape(&entry["parameters"]);
        let in_use = shape.in_use();
        for (key, ours) in [
            (
                "fiber_stiffness_at_low_force",
                in_use.fiber_stiffness_at_low_force,
            ),
            (
                "fiber_stiffness_at_one_norm_force",
                in_use.fiber_stiffness_at_one_norm_force,
            ),
            ("fiber_curviness", in_use.fiber_curviness),
            (
                "tendon_stiffness_at_one_norm_force",
                in_use.tendon_stiffness_at_one_norm_force,
            ),
            (
                "tendon_norm_force_at_toe_end",
                in_use.tendon_norm_force_at_toe_end,
            ),
            ("tendon_curviness", in_use.tendon_curviness),
        ] {
            let theirs = entry["in_use"][key].as_f64().unwrap();
            assert!(
                (ours - theirs).abs() <= 1e-12 * theirs.abs(),
                "{name} {key}: {ours} vs {theirs}"
            );
        }
        let curves = myodyn_muscle::MillardCurves::new(shape).unwrap();
        let mut worst = 0.0f64;
        for (curve, ours) in [
            ("active_force_length", &curves.active_force_length),
            ("force_velocity", &curves.force_velocity),
            ("force_velocity_inverse", &curves.force_velocity_inverse),
            ("fiber_force_length", &curves.fiber_force_length),
            ("tendon_force_length", &curves.tendon_force_length),
        ] {
            let c = &entry[curve];
            for ((x, value), slope) in floats(&c["x"])
                .iter()
                .zip(floats(&c["value"]))
                .zip(floats(&c["slope"]))
            {
                let (v, s) = ours.value_and_slope(*x);
                let (dv, ds) = ((v - value).abs(), (s - slope).abs());
                worst = worst.max(dv).max(ds / slope.abs().max(1.0));
                assert!(
                    dv <= 1e-9 * value.abs().max(1.0) && ds <= 1e-9 * slope.abs().max(1.0),
                    "{name} {curve} at {x}: ({v}, {s}) vs OpenSim ({value}, {slope})"
                );
            }
        }
        eprintln!("{name}: largest difference from OpenSim 4.6 {worst:.2e}");
    }
}

/// The elastic tendon's fibre dynamics against OpenSim 4.6 forward simulations of one muscle
/// with a prescribed muscle-tendon length and excitation (tests/fixtures/
/// make_fiber_dynamics_fixture.py; OpenSim's integrator at accuracy 1e-9): a sine with two
/// bursts of excitation, and gait2392's soleus on its walk36 length and EMG, for the damped and
/// classic Millard muscle, De Groote's and Thelen's. Fibre length within 1e-4 relative and
/// tendon force within 1e-4 of F_max; for the muscles whose activation OpenSim takes as given
/// (all but Thelen's), the force also within 1e-4 of the larger of itself and 1 % of F_max. (Thelen2003Muscle cannot ignore
/// its activation dynamics: the fixture's activation lags its excitation by its 0.01 ms time
/// constant, which a millisecond frame does not resolve where the activation is 0.01.)
#[test]
fn elastic_tendon_fibre_dynamics_match_opensim() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join("tests/fixtures/fiber_dynamics.json");
    let data: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut failures = Vec::new();
    for (name, case) in data["cases"].as_object().unwrap() {
        let kind = case["kind"].as_str().unwrap();
        let samples = &case["samples"];
        let parameter = |k: &str| case["parameters"][k].as_f64().unwrap();
        let curves = match kind {
            "thelen" => {
                let t = &samples["thelen"];
                let get = |k: &str| t[k].as_f64().unwrap();
                Curves::Thelen2003(ThelenCurves {
                    fmax_tendon_strain: get("FmaxTendonStrain"),
                    fmax_muscle_strain: get("FmaxMuscleStrain"),
                    kshape_active: get("KshapeActive"),
                    kshape_passive: get("KshapePassive"),
                    af: get("Af"),
                    flen: get("Flen"),
                    fv_linear_extrap_threshold: get("fv_linear_extrap_threshold"),
                })
            }
            "degroote" => Curves::DeGroote2016(DeGrooteCurves::default()),
            _ => Curves::Millard2012(std::sync::Arc::new(
                myodyn_muscle::MillardCurves::new(
                    myodyn_muscle::MillardShape::default()
                        .as_opensim_uses(kind == "millard_damped"),
                )
                .unwrap(),
            )),
        };
        let mut p = MuscleParameters::new("muscle", curves);
        p.max_isometric_force = parameter("max_isometric_force");
        p.optimal_fiber_length = parameter("optimal_fiber_length");
        p.tendon_slack_length = parameter("tendon_slack_length");
        p.pennation_angle_at_optimal = parameter("pennation_angle_at_optimal");
        p.max_contraction_velocity = parameter("max_contraction_velocity");
        p.fiber_damping = if kind == "millard_damped" { 0.1 } else { 0.0 };
        p.pennation = Pennation::ConstantThickness;
        p.tendon = Tendon::Elastic;
        let unit = MuscleTendonUnit::new(p).unwrap();
        let (times, activation, length, speed) = (
            floats(&samples["time"]),
            floats(&samples["activation"]),
            floats(&samples["length"]),
            floats(&samples["speed"]),
        );
        // Every `stride`-th sample: 1 ms frames, and 10 ms frames as gait data come.
        for stride in [1usize, 10] {
            if stride == 10 && kind == "thelen" {
                continue;
            }
            let name = format!("{name} ({stride} ms frames)");
            let pick = |v: &Vec<f64>| -> Vec<f64> { v.iter().copied().step_by(stride).collect() };
            let (times, activation, length, speed) =
                (pick(&times), pick(&activation), pick(&length), pick(&speed));
            let states = unit.evaluate_series(&times, &activation, &length, &speed);
            let (fibre, force) = (
                pick(&floats(&samples["fiber_length"])),
                pick(&floats(&samples["tendon_force"])),
            );
            let f_max = parameter("max_isometric_force");
            let (mut worst_length, mut worst_force, mut worst_of_max) = (0.0f64, 0.0f64, 0.0f64);
            for (i, s) in states.iter().enumerate() {
                let length_error = (s.fiber_length - fibre[i]).abs() / fibre[i];
                let force_error =
                    (s.tendon_force - force[i]).abs() / force[i].abs().max(0.01 * f_max);
                worst_length = worst_length.max(length_error);
                if force_error > worst_force && std::env::var("MYODYN_DEBUG").is_ok() {
                    eprintln!(
                        "  worst so far at t {:.3}: ours {:.3} OpenSim {:.3}",
                        times[i], s.tendon_force, force[i]
                    );
                }
                worst_force = worst_force.max(force_error);
                worst_of_max = worst_of_max.max((s.tendon_force - force[i]).abs() / f_max);
            }
            eprintln!("{name}: fibre length {worst_length:.2e} relative; tendon force {worst_of_max:.2e} of F_max, {worst_force:.2e} relative");
            let millard = kind.starts_with("millard");
            if !(worst_length <= 1e-4 && worst_of_max <= 1e-4 && (!millard || worst_force <= 1e-4))
            {
                failures.push(format!(
                "{name}: fibre length {worst_length:.2e}, tendon force {worst_force:.2e} from OpenSim 4.6"
            ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
