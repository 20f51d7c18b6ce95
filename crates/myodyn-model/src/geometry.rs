//! Per-trial musculoskeletal geometry: muscle-tendon lengths (m), lengthening speeds (m/s) and
//! moment arms (m) per degree of freedom, on one clock. From OpenSim MuscleAnalysis-style tables
//! (assembled by the pipeline) or from polynomial paths in the joint angles.

use crate::{invalid, ModelError};

/// One trial on its kinematics clock: every muscle's geometry and the inverse-dynamics
/// moments it is compared with. Rows are frames of `times`; muscles are in subject order.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialData {
    /// The frames' times (s).
    pub times: Vec<f64>,
    /// Muscle-tendon lengths (m), `lengths[muscle][frame]`.
    pub lengths: Vec<Vec<f64>>,
    /// Muscle-tendon lengthening speeds (m/s), `velocities[muscle][frame]`.
    pub velocities: Vec<Vec<f64>>,
    /// Moment arms (m), `moment_arms[dof][muscle][frame]`.
    pub moment_arms: Vec<Vec<Vec<f64>>>,
    /// Inverse-dynamics moments (N·m), `inverse_dynamics[dof][frame]`.
    pub inverse_dynamics: Vec<Vec<f64>>,
    /// The degrees of freedom compared, in the order of `moment_arms` and `inverse_dynamics`.
    pub dofs: Vec<String>,
}

/// Derivative of uniformly or non-uniformly sampled data by second-order central differences
/// (one-sided at the ends), as `numpy.gradient(y, t)`.
pub fn gradient(time: &[f64], values: &[f64]) -> Vec<f64> {
    let n = values.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let mut out = vec![0.0; n];
    out[0] = (values[1] - values[0]) / (time[1] - time[0]);
    out[n - 1] = (values[n - 1] - values[n - 2]) / (time[n - 1] - time[n - 2]);
    for i in 1..n - 1 {
        let h0 = time[i] - time[i - 1];
        let h1 = time[i + 1] - time[i];
        out[i] = (h0 * h0 * values[i + 1] + (h1 * h1 - h0 * h0) * values[i]
            - h1 * h1 * values[i - 1])
            / (h0 * h1 * (h0 + h1));
    }
    out
}

/// A muscle-tendon length as a polynomial in joint angles (rad):
/// l_MT(q) = Σ_k c_k · Π_j q_j^{p_kj}; moment arms r_j = −∂l_MT/∂q_j, consistent by construction.
#[derive(Debug, Clone, PartialEq)]
pub struct PolynomialPath {
    /// The joint angles q_j it depends on (rad).
    pub coordinates: Vec<String>,
    /// (coefficient c_k, exponents p_kj per coordinate)
    pub terms: Vec<(f64, Vec<u32>)>,
}

impl PolynomialPath {
    /// A path; `place` names it in errors (exponents per coordinate, at least one term).
    pub fn new(
        coordinates: Vec<String>,
        terms: Vec<(f64, Vec<u32>)>,
        place: &str,
    ) -> Result<Self, ModelError> {
        if coordinates.is_empty() || terms.is_empty() {
            return Err(invalid(
                place,
                "a polynomial path needs coordinates and at least one term",
            ));
        }
        for (c, p) in &terms {
            if p.len() != coordinates.len() || !c.is_finite() {
                return Err(invalid(
                    place,
                    format!(
                        "each term is [coefficient, one exponent per coordinate ({})]",
                        coordinates.join(", ")
                    ),
                ));
            }
        }
        Ok(PolynomialPath { coordinates, terms })
    }

    /// Muscle-tendon length at joint angles `q` (same order as `coordinates`).
    pub fn length(&self, q: &[f64]) -> f64 {
        self.terms
            .iter()
            .map(|(c, p)| {
                c * p
                    .iter()
                    .zip(q)
                    .map(|(&e, &x)| x.powi(e as i32))
                    .product::<f64>()
            })
            .sum()
    }

    /// Moment arm about coordinate `j`: −∂l_MT/∂q_j.
    pub fn moment_arm(&self, q: &[f64], j: usize) -> f64 {
        -self
            .terms
            .iter()
            .filter(|(_, p)| p[j] > 0)
            .map(|(c, p)| {
                c * p
                    .iter()
                    .zip(q)
                    .enumerate()
                    .map(|(k, (&e, &x))| {
                        if k == j {
                            e as f64 * x.powi(e as i32 - 1)
                        } else {
                            x.powi(e as i32)
                        }
                    })
                    .product::<f64>()
            })
            .sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_is_exact_for_quadratics_on_uneven_clocks() {
        let t = [0.0, 0.1, 0.25, 0.3, 0.5];
        let y: Vec<f64> = t.iter().map(|x| 3.0 * x * x - x + 2.0).collect();
        let d = gradient(&t, &y);
        for i in 1..4 {
            assert!((d[i] - (6.0 * t[i] - 1.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn polynomial_moment_arm_is_minus_the_derivative() {
        let p = PolynomialPath::new(
            vec!["elbow".into(), "shoulder".into()],
            vec![
                (0.3, vec![0, 0]),
                (-0.02, vec![1, 0]),
                (0.004, vec![2, 1]),
                (0.001, vec![0, 3]),
            ],
            "test",
        )
        .unwrap();
        let q = [0.7, -0.3];
        for j in 0..2 {
            let h = 1e-6;
            let mut up = q;
            up[j] += h;
            let mut down = q;
            down[j] -= h;
            let numeric = -(p.length(&up) - p.length(&down)) / (2.0 * h);
            assert!((p.moment_arm(&q, j) - numeric).abs() < 1e-9);
        }
    }
}
