//! What the data can and cannot tell apart, from the Jacobian of the weighted residuals at the
//! optimum (Gauss–Newton): condition number, covariance s²(JᵀJ)⁻¹ with s² = SSR/(n − p),
//! correlations, approximate 95 % confidence intervals, AIC and BIC.

use nalgebra::DMatrix;

#[derive(Debug, Clone, PartialEq)]
pub struct Identifiability {
    /// σ_max/σ_min of J with unit-norm columns (∞ if a column is zero or J is rank-deficient).
    pub condition_number: f64,
    /// Standard errors per parameter (NaN where the covariance is undefined).
    pub standard_errors: Vec<f64>,
    /// Correlation matrix of the estimates.
    pub correlations: Vec<Vec<f64>>,
    /// Pairs (i, j, r) with |r| > the threshold.
    pub correlated_pairs: Vec<(usize, usize, f64)>,
    pub aic: f64,
    pub bic: f64,
}

/// `jacobian` is n × p (residuals × parameters), `ssr` the weighted residual sum of squares at the
/// optimum.
pub fn identifiability(jacobian: &DMatrix<f64>, ssr: f64, threshold: f64) -> Identifiability {
    let (n, p) = jacobian.shape();
    let norms: Vec<f64> = (0..p).map(|j| jacobian.column(j).norm()).collect();
    let mut unit = jacobian.clone();
    for j in 0..p {
        if norms[j] > 0.0 {
            unit.column_mut(j).scale_mut(1.0 / norms[j]);
        }
    }
    let singular = unit.clone().svd(false, false).singular_values;
    let (high, low) = singular
        .iter()
        .fold((0.0f64, f64::INFINITY), |(h, l), &s| (h.max(s), l.min(s)));
    let condition_number = if low > 0.0 && norms.iter().all(|&v| v > 0.0) {
        high / low
    } else {
        f64::INFINITY
    };
    let dof = (n as f64 - p as f64).max(1.0);
    let s2 = ssr / dof;
    let information = jacobian.transpose() * jacobian;
    let covariance = information
        .clone()
        .pseudo_inverse(1e-12 * information.norm())
        .unwrap_or_else(|_| DMatrix::from_element(p, p, f64::NAN))
        * s2;
    let standard_errors: Vec<f64> = (0..p).map(|i| covariance[(i, i)].max(0.0).sqrt()).collect();
    let mut correlations = vec![vec![0.0; p]; p];
    let mut correlated_pairs = Vec::new();
    for i in 0..p {
        for j in 0..p {
            let denominator = standard_errors[i] * standard_errors[j];
            correlations[i][j] = if denominator > 0.0 {
                covariance[(i, j)] / denominator
            } else if i == j {
                1.0
            } else {
                f64::NAN
            };
            if j > i && (correlations[i][j].abs() > threshold || correlations[i][j].is_nan()) {
                correlated_pairs.push((i, j, correlations[i][j]));
            }
        }
    }
    let n_f = n as f64;
    let log_likelihood_term = n_f * (ssr.max(1e-300) / n_f).ln();
    Identifiability {
        condition_number,
        standard_errors,
        correlations,
        correlated_pairs,
        aic: log_likelihood_term + 2.0 * p as f64,
        bic: log_likelihood_term + p as f64 * n_f.ln(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collinear_columns_are_flagged() {
        let j = DMatrix::from_fn(50, 3, |i, k| {
            let t = i as f64 / 10.0;
            match k {
                0 => t.sin(),
                1 => 2.0 * t.sin() + 1e-4 * t.cos(),
                _ => t,
            }
        });
        let id = identifiability(&j, 1.0, 0.95);
        assert!(id
            .correlated_pairs
            .iter()
            .any(|&(a, b, _)| (a, b) == (0, 1)));
        assert!(!id
            .correlated_pairs
            .iter()
            .any(|&(a, b, _)| (a, b) == (0, 2)));
        assert!(id.condition_number > 1e3);
    }
}
