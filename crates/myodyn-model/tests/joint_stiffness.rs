//! Joint stiffness: the formula against finite differences of the model's own joint moment, and
//! the moment-arm slopes fitted to OpenSim's tables against OpenSim 4.6's own derivative
//! (fixture: tests/fixtures/make_arm26_moment_arm_slopes_fixture.py).

use myodyn_model::geometry::fitted_moment_arm_slopes;
use myodyn_model::stiffness::joint_stiffness;
use myodyn_model::PolynomialPath;
use myodyn_muscle::{Curves, MuscleParameters, MuscleTendonUnit, Pennation, Tendon};
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn unit(family: &str, tendon: Tendon, l_opt: f64, slack: f64, pennation: f64) -> MuscleTendonUnit {
    let mut p = MuscleParameters::new(family, Curves::by_name(family).unwrap());
    p.max_isometric_force = 1200.0;
    p.optimal_fiber_length = l_opt;
    p.tendon_slack_length = slack;
    p.pennation_angle_at_optimal = pennation;
    p.pennation = Pennation::ConstantThickness;
    p.tendon = tendon;
    MuscleTendonUnit::new(p).unwrap()
}

/// K_j = −∂M_j/∂q_j at fixed activations and muscle-tendon speeds: the formula
/// Σ r²·k − F·∂r/∂q with exact path slopes and the units' stiffness, against a central difference
/// of M_j(q) = Σ r_ij(q)·F_i(a, l_i(q), v_i), over two dofs, three curve families, rigid and
/// elastic (quasi-static) tendons, including a muscle on its descending limb.
#[test]
fn joint_stiffness_is_minus_the_derivative_of_the_joint_moment() {
    let coordinates = vec!["elbow".to_string(), "shoulder".to_string()];
    let paths = [
        // A flexor: shortens as the elbow flexes.
        PolynomialPath::new(
            coordinates.clone(),
            vec![
                (0.36, vec![0, 0]),
                (-0.03, vec![1, 0]),
                (-0.004, vec![2, 0]),
                (0.002, vec![1, 1]),
            ],
            "flexor",
        )
        .unwrap(),
        // An extensor: lengthens as the elbow flexes, crosses the shoulder too.
        PolynomialPath::new(
            coordinates.clone(),
            vec![
                (0.30, vec![0, 0]),
                (0.02, vec![1, 0]),
                (0.003, vec![2, 0]),
                (-0.01, vec![0, 1]),
                (0.001, vec![0, 3]),
            ],
            "extensor",
        )
        .unwrap(),
        PolynomialPath::new(
            coordinates.clone(),
            vec![
                (0.25, vec![0, 0]),
                (-0.015, vec![1, 0]),
                (0.0015, vec![3, 0]),
                (0.005, vec![0, 2]),
            ],
            "third",
        )
        .unwrap(),
    ];
    let units = [
        unit("millard2012", Tendon::Rigid, 0.12, 0.20, 0.1),
        unit("thelen2003", Tendon::QuasiStatic, 0.10, 0.17, 0.2),
        unit("degroote2016", Tendon::Rigid, 0.07, 0.17, 0.0),
    ];
    let activations = [0.8, 0.6, 0.3];
    let speeds = [0.05, -0.08, 0.0];
    let mut descending = false;
    for q in [[0.4, 0.2], [1.1, -0.3], [1.9, 0.6]] {
        let moments = |q: &[f64]| -> Vec<f64> {
            (0..2)
                .map(|j| {
                    (0..3)
                        .map(|i| {
                            let force = units[i]
                                .state(activations[i], paths[i].length(q), speeds[i])
                                .tendon_force;
                            paths[i].moment_arm(q, j) * force
                        })
                        .sum()
                })
                .collect()
        };
        let arms: Vec<Vec<Vec<f64>>> = (0..2)
            .map(|j| (0..3).map(|i| vec![paths[i].moment_arm(&q, j)]).collect())
            .collect();
        let slopes: Vec<Vec<Vec<f64>>> = (0..2)
            .map(|j| {
                (0..3)
                    .map(|i| vec![paths[i].moment_arm_slope(&q, j)])
                    .collect()
            })
            .collect();
        let states: Vec<_> = (0..3)
            .map(|i| units[i].evaluate(activations[i], paths[i].length(&q), speeds[i]))
            .collect();
        descending |= states.iter().any(|s| s.normalized_fiber_length > 1.1);
        let forces: Vec<Vec<f64>> = states.iter().map(|s| vec![s.tendon_force]).collect();
        let stiffness: Vec<Vec<f64>> = states.iter().map(|s| vec![s.stiffness]).collect();
        let k = joint_stiffness(&arms, Some(&slopes), &forces, &stiffness, &[1200.0; 3]);
        for j in 0..2 {
            let h = 1e-6;
            let (mut up, mut down) = (q, q);
            up[j] += h;
            down[j] -= h;
            let numeric = -(moments(&up)[j] - moments(&down)[j]) / (2.0 * h);
            let formula = k[j].values[0];
            assert!(
                (formula - numeric).abs() < 1e-5 * numeric.abs().max(1.0),
                "q {q:?} dof {j}: formula {formula} vs finite difference {numeric}"
            );
        }
    }
    assert!(descending, "no muscle reached its descending limb");
}

/// Slopes fitted to arm26's moment-arm tables (written by OpenSim's MuscleAnalysis) against
/// OpenSim 4.6's derivative of its moment arms. The biceps' paths are smooth and fit closely;
/// the triceps wrap over a cylinder and BRA's path has a kink where its wrap engages, which a
/// smooth fit of 121 frames cannot follow exactly.
#[test]
fn fitted_slopes_follow_opensims_derivative_of_its_moment_arms() {
    let fixture: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("tests/fixtures/arm26_moment_arm_slopes.json"))
            .unwrap(),
    )
    .unwrap();
    let options = myodyn_io::ReadOptions::default();
    let mut kinematics = myodyn_io::read_table(
        &root().join("data/arm26/arm26_InverseKinematics.mot"),
        &options,
    )
    .unwrap();
    kinematics.degrees_to_radians(|_| true);
    let arms = myodyn_io::read_table(
        &root().join("data/arm26/moment_arms_r_elbow_flex.sto"),
        &options,
    )
    .unwrap();
    let elbow = kinematics.column("r_elbow_flex").unwrap();
    assert_eq!(elbow.len(), arms.time().len());
    for (muscle, limit) in [
        ("BIClong", 0.005),
        ("BICshort", 0.005),
        ("TRIlong", 0.10),
        ("TRIlat", 0.10),
        ("TRImed", 0.10),
        ("BRA", 0.20),
    ] {
        let (slopes, r_squared) =
            fitted_moment_arm_slopes(&[elbow], arms.column(muscle).unwrap(), 0).unwrap();
        let reference: Vec<f64> = fixture["moment_arm_slopes"][muscle]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let rms = |v: &mut dyn Iterator<Item = f64>| {
            let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
            (sum / n as f64).sqrt()
        };
        let error = rms(&mut slopes.iter().zip(&reference).map(|(a, b)| a - b));
        let scale = rms(&mut reference.iter().copied());
        println!(
            "{muscle}: RMS slope error {:.4} of RMS slope, fit R² {r_squared:.6}",
            error / scale
        );
        assert!(error / scale < limit, "{muscle}: {}", error / scale);
    }
}
