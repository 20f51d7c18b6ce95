//! myodyn-optim against independent solvers: bounded least squares against scipy's
//! `lsq_linear`, Newey–West standard errors against statsmodels' HAC covariance, and the
//! per-frame static-optimisation optimum against cvxpy. Fixtures and the scripts that made
//! them: tests/fixtures/ at the repository root.

use myodyn_optim::lsq::{bounded_least_squares, bounded_least_squares_normal};
use nalgebra::{DMatrix, DVector};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The repository root (fixtures live in its tests/fixtures).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A JSON array of numbers.
fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn inner_bounded_least_squares_matches_scipy_lsq_linear() {
    let fixture = json(&root().join("tests/fixtures/lsq_linear.json"));
    for case in fixture["cases"].as_array().unwrap() {
        let rows: Vec<Vec<f64>> = case["a"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                r.as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            })
            .collect();
        let floats = |k: &str| -> Vec<f64> {
            case[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let a = DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j]);
        let b = DVector::from_vec(floats("b"));
        let s = bounded_least_squares(&a, &b, &floats("lower"), &floats("upper")).unwrap();
        for (ours, scipy) in s.x.iter().zip(floats("x")) {
            assert!(
                (ours - scipy).abs() <= 1e-8 * scipy.abs().max(1.0),
                "{ours} vs scipy {scipy}"
            );
        }
        let cost = case["cost"].as_f64().unwrap();
        assert!((s.residual_sum_of_squares - cost).abs() <= 1e-10 * cost);
        let active: Vec<i8> = floats("active").iter().map(|v| *v as i8).collect();
        assert_eq!(s.at_bound, active);
        // The normal-equation path calibration uses (AᵀA, Aᵀb, bᵀb; active-set method).
        let (n, _) = bounded_least_squares_normal(
            &(a.transpose() * &a),
            &(a.transpose() * &b),
            b.norm_squared(),
            &floats("lower"),
            &floats("upper"),
            None,
        )
        .expect("certified");
        for (ours, scipy) in n.x.iter().zip(floats("x")) {
            assert!(
                (ours - scipy).abs() <= 1e-8 * scipy.abs().max(1.0),
                "normal equations: {ours} vs scipy {scipy}"
            );
        }
        assert!(
            (n.residual_sum_of_squares - cost).abs() <= 1e-10 * b.norm_squared(),
            "{} vs {cost}",
            n.residual_sum_of_squares
        );
        assert_eq!(n.at_bound, active);
    }
}

/// The autocorrelation-robust standard errors agree with statsmodels' Newey–West (HAC,
/// Bartlett kernel, small-sample correction) at the same lags to 1e-9, and on smooth noise
/// exceed the ones that take residuals as independent.
#[test]
fn autocorrelation_robust_errors_match_statsmodels_newey_west() {
    let fixture = json(&root().join("tests/fixtures/hac_newey_west.json"));
    for case in fixture["cases"].as_array().unwrap() {
        let rows: Vec<Vec<f64>> = case["x"].as_array().unwrap().iter().map(floats).collect();
        let (n, p) = (rows.len(), rows[0].len());
        let x = DMatrix::from_fn(n, p, |i, j| rows[i][j]);
        let residuals = DVector::from_vec(floats(&case["residuals"]));
        let lags = case["lags"].as_u64().unwrap() as usize;
        let robust =
            myodyn_optim::identify::autocorrelation_robust(&x, &residuals, &[n], Some(lags));
        assert_eq!(robust.lags, lags);
        let classical = myodyn_optim::identify::identifiability(&x, residuals.norm_squared(), 0.95);
        for (k, reference) in floats(&case["standard_errors"]).into_iter().enumerate() {
            let ours = robust.standard_errors[k];
            assert!(
                (ours - reference).abs() <= 1e-9 * reference,
                "lags {lags}, parameter {k}: {ours} vs statsmodels {reference}"
            );
        }
        for (k, reference) in floats(&case["ols_standard_errors"]).into_iter().enumerate() {
            let ours = classical.standard_errors[k];
            assert!(
                (ours - reference).abs() <= 1e-9 * reference,
                "{ours} vs {reference}"
            );
        }
        if robust.lag1_autocorrelation > 0.8 {
            assert!(robust
                .standard_errors
                .iter()
                .zip(&classical.standard_errors)
                .all(|(r, c)| r > c));
        }
    }
}

/// The per-frame optimum against cvxpy (OSQP for the quadratic criteria, its own power-cone
/// canonicalisation for stress cubed) on random frames.
#[test]
fn frame_objectives_match_cvxpy() {
    use myodyn_optim::static_opt::{solve_frame, Criterion};
    let fixture = json(&root().join("tests/fixtures/so_cvxpy.json"));
    for case in fixture["cases"].as_array().unwrap() {
        let c: Vec<Vec<f64>> = case["c"].as_array().unwrap().iter().map(floats).collect();
        let target = floats(&case["target"]);
        let k = floats(&case["stress_per_activation"]);
        let w = case["reserve_weight"].as_f64().unwrap();
        let criterion = match case["criterion"].as_str().unwrap() {
            "activation_squared" => Criterion::ActivationSquared,
            "stress_cubed" => Criterion::StressCubed {
                stress_per_activation: k.clone(),
            },
            "activation_power" => Criterion::ActivationPower {
                exponent: case["exponent"].as_f64().unwrap(),
            },
            _ => Criterion::MinMaxActivation { tie_break: 1e-4 },
        };
        let s = solve_frame(&c, &target, &criterion, w).unwrap();
        let a = &s.activations;
        let j = match &criterion {
            Criterion::ActivationSquared => a.iter().map(|x| x * x).sum::<f64>(),
            Criterion::StressCubed { .. } => {
                a.iter().zip(&k).map(|(x, k)| (k * x).powi(3)).sum::<f64>()
            }
            Criterion::MinMaxActivation { .. } => {
                a.iter().copied().fold(0.0, f64::max) + 1e-4 * a.iter().map(|x| x * x).sum::<f64>()
            }
            Criterion::ActivationPower { exponent } => a.iter().map(|x| x.powf(*exponent)).sum(),
        };
        for (row, m) in c.iter().zip(&target) {
            let made: f64 = row.iter().zip(a).map(|(ci, ai)| ci * ai).sum::<f64>();
            let r = s.reserves[c.iter().position(|x| x == row).unwrap()];
            assert!(
                (made + r - m).abs() < 1e-6 * m.abs().max(1.0),
                "moment constraint"
            );
        }
        let ours = j + w * s.reserves.iter().map(|r| r * r).sum::<f64>();
        let reference = case["objective"].as_f64().unwrap();
        assert!(
            (ours - reference).abs() <= 1e-6 * reference.abs().max(1e-12),
            "{}: {ours} vs cvxpy {reference}",
            case["criterion"]
        );
    }
}
