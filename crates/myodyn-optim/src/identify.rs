//! What the data can and cannot tell apart, from the Jacobian of the weighted residuals at the
//! optimum (Gauss–Newton): condition number, covariance s²(JᵀJ)⁻¹ with s² = SSR/(n − p),
//! correlations (pairwise and multiple), approximate 95 % confidence intervals, AIC and BIC;
//! and standard errors that allow for residuals correlated in time ([`autocorrelation_robust`]).

use nalgebra::{DMatrix, DVector};

#[derive(Debug, Clone, PartialEq)]
/// What a least-squares fit's Jacobian says of its estimates.
pub struct Identifiability {
    /// σ_max/σ_min of J with unit-norm columns (∞ if a column is zero or J is rank-deficient).
    pub condition_number: f64,
    /// Standard errors per parameter (NaN where the covariance is undefined).
    pub standard_errors: Vec<f64>,
    /// Correlation matrix of the estimates.
    pub correlations: Vec<Vec<f64>>,
    /// Pairs (i, j, r) with |r| > the threshold.
    pub correlated_pairs: Vec<(usize, usize, f64)>,
    /// Per parameter: its multiple correlation with all the others, R_j = √(1 − 1/VIF_j) with
    /// VIF_j = (JᵀJ)_jj·((JᵀJ)⁻¹)_jj — near 1 when its column is nearly a combination of the
    /// others, which pairwise correlations miss when three or more share the work (NaN where
    /// undefined).
    pub multiple_correlations: Vec<f64>,
    /// Akaike's information criterion, n·ln(RSS/n) + 2k.
    pub aic: f64,
    /// Schwarz's criterion, n·ln(RSS/n) + k·ln n.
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
    let multiple_correlations = (0..p)
        .map(|j| {
            let inflation = information[(j, j)] * covariance[(j, j)] / s2;
            if inflation.is_finite() && inflation >= 1.0 && s2 > 0.0 {
                (1.0 - 1.0 / inflation).sqrt()
            } else if inflation.is_finite() && inflation > 0.0 && s2 > 0.0 {
                // Rounding just below 1: no correlation with the others.
                0.0
            } else {
                f64::NAN
            }
        })
        .collect();
    let n_f = n as f64;
    let log_likelihood_term = n_f * (ssr.max(1e-300) / n_f).ln();
    Identifiability {
        condition_number,
        standard_errors,
        correlations,
        correlated_pairs,
        multiple_correlations,
        aic: log_likelihood_term + 2.0 * p as f64,
        bic: log_likelihood_term + p as f64 * n_f.ln(),
    }
}

/// Standard errors that allow for residuals correlated in time, and how they were formed.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustErrors {
    /// Standard errors per parameter.
    pub standard_errors: Vec<f64>,
    /// Bartlett-window lags L.
    pub lags: usize,
    /// The residuals' lag-1 autocorrelation ρ̂ (pooled over the series).
    pub lag1_autocorrelation: f64,
}

/// Newey–West (1987) heteroscedasticity- and autocorrelation-consistent standard errors of the
/// least-squares estimates: the covariance (JᵀJ)⁻¹ S (JᵀJ)⁻¹ · n/(n − p) with
/// S = Σ_series Σ_|k|≤L (1 − |k|/(L+1)) Σ_t u_t u_{t−k}ᵀ, u_t = e_t·J_t (row t of J times its
/// residual). Moment errors at 100 Hz are smooth, so s²(JᵀJ)⁻¹, which takes every residual as
/// independent, understates the uncertainty.
///
/// The rows of `jacobian` and `residuals` are consecutive `series` (e.g. one per trial and
/// dof), each in time order; lags do not cross a series boundary. `lags`: L, or None for
/// Andrews' (1991) AR(1) plug-in L = 1.1447·(α̂·n)^{1/3}, α̂ = 4ρ̂²/((1 − ρ̂)²(1 + ρ̂)²), at most the
/// shortest series' length − 1.
pub fn autocorrelation_robust(
    jacobian: &DMatrix<f64>,
    residuals: &DVector<f64>,
    series: &[usize],
    lags: Option<usize>,
) -> RobustErrors {
    let (n, p) = jacobian.shape();
    let mut blocks = Vec::new();
    let mut start = 0;
    for &length in series {
        let end = (start + length).min(n);
        if end > start {
            blocks.push(start..end);
        }
        start = end;
    }
    if start < n {
        blocks.push(start..n);
    }
    let (mut lagged, mut squared) = (0.0, 0.0);
    for b in &blocks {
        let e = &residuals.as_slice()[b.clone()];
        squared += e.iter().map(|v| v * v).sum::<f64>();
        lagged += e.windows(2).map(|w| w[0] * w[1]).sum::<f64>();
    }
    let rho = if squared > 0.0 { lagged / squared } else { 0.0 };
    let shortest = blocks.iter().map(|b| b.len()).min().unwrap_or(1);
    let lags = lags
        .unwrap_or_else(|| {
            let r = rho.clamp(-0.999, 0.999);
            let alpha = 4.0 * r * r / ((1.0 - r).powi(2) * (1.0 + r).powi(2));
            (1.1447 * (alpha * n as f64).cbrt()).ceil() as usize
        })
        .min(shortest.saturating_sub(1));
    // Bartlett's weights are the autocorrelation of a window of L + 1 ones: Σ_s v_s v_sᵀ over
    // the moving sums v_s = Σ_{j=0..L} u_{s−j} (zero outside the series) is exactly
    // Σ_k (L + 1 − |k|) Γ_k, in (n + L)·p² operations instead of n·L·p².
    let mut meat = DMatrix::<f64>::zeros(p, p);
    let mut window = DVector::<f64>::zeros(p);
    for b in &blocks {
        window.fill(0.0);
        let score = |t: usize| jacobian.row(t).transpose() * residuals[t];
        for s in b.start..b.end + lags {
            if s < b.end {
                window += score(s);
            }
            if s > b.start + lags {
                window -= score(s - lags - 1);
            }
            meat.ger(1.0, &window, &window, 1.0);
        }
    }
    meat /= (lags + 1) as f64;
    let information = jacobian.transpose() * jacobian;
    let bread = information
        .clone()
        .pseudo_inverse(1e-12 * information.norm())
        .unwrap_or_else(|_| DMatrix::from_element(p, p, f64::NAN));
    let correction = n as f64 / (n as f64 - p as f64).max(1.0);
    let covariance = &bread * meat * &bread * correction;
    RobustErrors {
        standard_errors: (0..p).map(|i| covariance[(i, i)].max(0.0).sqrt()).collect(),
        lags,
        lag1_autocorrelation: rho,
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

    /// Five columns that share the work: the last is the sum of four others plus a little of
    /// its own. No pair of estimates correlates beyond 0.95, but the last column's multiple
    /// correlation does, and each equals the R of regressing that column on all the others
    /// (uncentred least squares, solved here by SVD; R ≥ every pairwise |r| of that parameter).
    #[test]
    fn a_group_that_shares_the_work_has_a_high_multiple_correlation() {
        let base = |i: usize, t: f64| ((i + 1) as f64 * 0.7 * t + i as f64).sin();
        let j = DMatrix::from_fn(200, 5, |row, k| {
            let t = row as f64 / 20.0;
            if k < 4 {
                base(k, t)
            } else {
                (0..4).map(|i| base(i, t)).sum::<f64>() + 0.4 * (7.3 * t).sin()
            }
        });
        let id = identifiability(&j, 1.0, 0.95);
        assert!(id.correlated_pairs.is_empty(), "{:?}", id.correlated_pairs);
        assert!(
            id.multiple_correlations[4] > 0.95,
            "{:?}",
            id.multiple_correlations
        );
        for k in 0..5 {
            let others: Vec<usize> = (0..5).filter(|&o| o != k).collect();
            let x = DMatrix::from_fn(200, 4, |i, c| j[(i, others[c])]);
            let y = j.column(k).into_owned();
            let fit = x.clone().svd(true, true).solve(&y, 1e-14).unwrap();
            let residual = (&x * fit - &y).norm_squared();
            let r = (1.0 - residual / y.norm_squared()).sqrt();
            assert!(
                (id.multiple_correlations[k] - r).abs() < 1e-9,
                "{k}: {} vs regression {r}",
                id.multiple_correlations[k]
            );
        }
    }
}
