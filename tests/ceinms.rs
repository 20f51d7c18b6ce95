//! CEINMS import and the `points` curve family: the curves against OpenSim's SimmSpline (the
//! same Forsythe–Malcolm–Moler spline as CEINMS), the imported values against the XML, and the
//! imported muscles' forces against CEINMS's stiff-tendon equations recomputed in numpy
//! (tests/fixtures/make_ceinms_fixture.py).

mod common;
use common::*;
use myodyn_activation::{Dynamics, Shape};

fn import(xml: &str, extra: &[&str]) -> (myodyn_model::Subject, String) {
    let dir = scratch_in("ceinms", xml.trim_end_matches(".xml"));
    let out = dir.join("subject.toml");
    let path = root().join("data/gait_lowerlimb").join(xml);
    let mut args = vec![
        "import-ceinms",
        path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (ok, stdout, err) = myodyn(&args);
    assert!(ok, "{err}");
    assert!(stdout.contains("11 muscles"), "{stdout}");
    let text = std::fs::read_to_string(&out).unwrap();
    (
        myodyn_model::Subject::parse(&text, out.to_str().unwrap()).unwrap(),
        text,
    )
}

/// The value of `<tag>` of muscle `name` in a CEINMS subject file, found by plain text search.
fn xml_value(xml: &str, name: &str, tag: &str) -> f64 {
    let text = std::fs::read_to_string(root().join("data/gait_lowerlimb").join(xml)).unwrap();
    let start = text.find(&format!("<name>{name}</name>")).unwrap();
    let rest = &text[start..];
    let open = format!("<{tag}>");
    let from = rest.find(&open).unwrap() + open.len();
    let to = rest[from..].find('<').unwrap();
    rest[from..from + to].trim().parse().unwrap()
}

#[test]
fn import_reproduces_the_calibrated_subject() {
    let xml = "subject_calibrated.xml";
    let (subject, text) = import(xml, &["--delay", "0.1"]);
    assert_eq!(
        subject.dofs,
        ["ankle_angle_r", "knee_angle_r", "hip_flexion_r"]
    );
    let names = subject.muscle_names();
    assert_eq!(
        names,
        [
            "tib_ant_r",
            "soleus_r",
            "med_gas_r",
            "lat_gas_r",
            "rect_fem_r",
            "vas_med_r",
            "vas_int_r",
            "vas_lat_r",
            "bifemlh_r",
            "semimem_r",
            "bifemsh_r"
        ]
    );
    for m in &subject.muscles {
        let n = m.name();
        let p = &m.unit.parameters;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
        assert!(
            close(
                p.max_isometric_force,
                xml_value(xml, n, "maxIsometricForce")
            ),
            "{n}"
        );
        assert!(
            close(p.strength_gain, xml_value(xml, n, "strengthCoefficient")),
            "{n}"
        );
        assert!(
            close(
                p.optimal_fiber_length,
                xml_value(xml, n, "optimalFiberLength")
            ),
            "{n}"
        );
        assert!(
            close(
                p.tendon_slack_length,
                xml_value(xml, n, "tendonSlackLength")
            ),
            "{n}"
        );
        assert!(
            close(
                p.pennation_angle_at_optimal,
                xml_value(xml, n, "pennationAngle").to_radians()
            ),
            "{n}: pennation in degrees becomes radians"
        );
        assert_eq!(p.curves.family_name(), "points");
        assert_eq!(p.tendon, myodyn_muscle::Tendon::Rigid);
        assert_eq!(p.fiber_damping, 0.5);
        assert_eq!(p.activation_fiber_length_change, 0.15);
        match m.activation.dynamics {
            Dynamics::Recursive {
                c1,
                c2,
                reference_rate_hz,
            } => {
                assert_eq!(
                    (c1, c2, reference_rate_hz),
                    (xml_value(xml, n, "C1"), xml_value(xml, n, "C2"), 100.0)
                );
            }
            ref other => panic!("{n}: {other:?}"),
        }
        assert_eq!(
            m.activation.shape,
            Shape::Exponential {
                shape_factor: xml_value(xml, n, "shapeFactor")
            }
        );
        assert_eq!(m.activation.delay_s, 0.1);
    }
    // Spot checks written out, and the channel map (vas_int_r by two channels, bifemsh_r by
    // the biceps femoris long head's).
    let tib = &subject.muscles[0];
    assert_eq!(tib.unit.parameters.strength_gain, 0.980261801573182);
    assert!(text.contains("shape_factor = -2.99739296052703"));
    let channels = |n: &str| {
        let m = subject.muscles.iter().find(|m| m.name() == n).unwrap();
        (m.channels.clone(), m.weights.clone())
    };
    assert_eq!(
        channels("vas_int_r"),
        (
            vec!["vas_med_r".to_string(), "vas_lat_r".into()],
            vec![0.5, 0.5]
        )
    );
    assert_eq!(channels("bifemsh_r").0, ["bifemlh_r"]);
    assert_eq!(channels("soleus_r").0, ["soleus_r"]);
}

#[test]
fn import_of_the_uncalibrated_subject_and_an_excitation_generator() {
    let (subject, _) = import("subject_uncalibrated.xml", &[]);
    let soleus = subject
        .muscles
        .iter()
        .find(|m| m.name() == "soleus_r")
        .unwrap();
    assert_eq!(soleus.unit.parameters.strength_gain, 0.23);
    assert_eq!(
        soleus.activation.shape,
        Shape::Exponential { shape_factor: 0.1 }
    );
    assert_eq!(soleus.activation.delay_s, 0.0);
    // A CEINMS excitation generator replaces the subject's channels; weights are kept.
    let dir = scratch_in("ceinms", "generator");
    let generator = dir.join("excitationGenerator.xml");
    std::fs::write(
        &generator,
        r#"<?xml version="1.0" ?>
<excitationGenerator>
  <inputSignals type="EMG">SOL GM GL TA</inputSignals>
  <mapping>
    <excitation id="soleus_r"><input weight="1">SOL</input></excitation>
    <excitation id="med_gas_r"><input weight="0.7">GM</input><input weight="0.3">GL</input></excitation>
    <excitation id="tib_ant_r"><input weight="1">TA</input></excitation>
  </mapping>
</excitationGenerator>"#,
    )
    .unwrap();
    let out = dir.join("subject.toml");
    let xml = root().join("data/gait_lowerlimb/subject_uncalibrated.xml");
    let (ok, _, err) = myodyn(&[
        "import-ceinms",
        xml.to_str().unwrap(),
        "--excitations",
        generator.to_str().unwrap(),
        "--muscles",
        "soleus_r,med_gas_r,tib_ant_r,lat_gas_r",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let s = myodyn_model::Subject::parse(&std::fs::read_to_string(&out).unwrap(), "s").unwrap();
    let gm = s.muscles.iter().find(|m| m.name() == "med_gas_r").unwrap();
    assert_eq!(gm.channels, ["GM", "GL"]);
    assert!((gm.weights[0] - 0.7).abs() < 1e-12 && (gm.weights[1] - 0.3).abs() < 1e-12);
    let gl = s.muscles.iter().find(|m| m.name() == "lat_gas_r").unwrap();
    assert!(gl.channels.is_empty(), "not in the generator: no EMG");
    // Bad input is named.
    let (ok, _, err) = myodyn(&[
        "import-ceinms",
        generator.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("excitationGenerator") && err.contains("<subject>"),
        "{err}"
    );
    let (ok, _, err) = myodyn(&[
        "import-ceinms",
        xml.to_str().unwrap(),
        "--muscles",
        "nope_r",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("nope_r"), "{err}");
}

#[test]
fn imported_muscles_follow_ceinms_stiff_tendon_equations() {
    let (subject, _) = import("subject_calibrated.xml", &[]);
    let fixture = json(&root().join("tests/fixtures/ceinms_points.json"));
    let mut checked = 0;
    for (name, rows) in fixture["muscles"].as_object().unwrap() {
        let unit = &subject
            .muscles
            .iter()
            .find(|m| m.name() == name)
            .unwrap()
            .unit;
        for row in rows.as_array().unwrap() {
            let r = floats(row);
            let s = unit.evaluate(r[0], r[1], r[2]);
            assert!(
                (s.tendon_force - r[3]).abs() <= 1e-9 * r[3].abs().max(1.0),
                "{name} a {} l {} v {}: {} N vs {} N",
                r[0],
                r[1],
                r[2],
                s.tendon_force,
                r[3]
            );
            assert!(
                (s.fiber_length - r[4]).abs() <= 1e-12,
                "{name} fibre length"
            );
            checked += 1;
        }
    }
    assert!(checked > 1000);
}

/// A points curve whose x values do not increase is an error naming the muscle and the key.
#[test]
fn bad_point_curves_are_named() {
    let text = r#"
name = "s"
dofs = ["knee"]
[[muscle]]
name = "vas"
family = "points"
max_isometric_force = 1000.0
optimal_fiber_length = 0.1
tendon_slack_length = 0.2
channels = ["vas"]
[muscle.curve]
active_force_length = { x = [0.5, 1.0, 0.9], y = [0.0, 1.0, 0.5] }
"#;
    let err = myodyn_model::Subject::parse(text, "subject.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("vas") && err.contains("active_force_length") && err.contains("increase"),
        "{err}"
    );
    // A points key in another family is refused too.
    let other = text.replace("family = \"points\"", "family = \"thelen2003\"");
    let err = myodyn_model::Subject::parse(&other, "subject.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("family = \"points\""), "{err}");
}
