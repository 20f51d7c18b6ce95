//! # myodyn-report — how well the model agrees with inverse dynamics
//!
//! The last stage of the myodyn flow. [`agreement`] computes the metrics of REFERENCES §4 for a
//! model series against its reference (the inverse-dynamics moment): RMSE, nRMSE (RMSE over the
//! reference's range), R² (the coefficient of determination 1 − SS_res/SS_tot, not Pearson r²)
//! and Pearson r. Where a metric is undefined (a constant reference has no R²) it is `None`, and
//! reports say so instead of printing NaN. [`cycles`] judges the reference itself: it segments
//! cyclic trials and flags cycles far from the median cycle. [`html`] writes the comparison report.
//!
//! ```
//! use myodyn_report::agreement;
//! let inverse_dynamics = [0.0, 10.0, 20.0, 10.0];
//! let model = [1.0, 11.0, 21.0, 11.0];
//! let a = agreement(&model, &inverse_dynamics);
//! assert!((a.rmse - 1.0).abs() < 1e-12); // N·m
//! assert!((a.pearson_r.unwrap() - 1.0).abs() < 1e-12);
//! ```

#![warn(missing_docs)]
pub mod cycles;
pub mod html;

/// Agreement of a model series with a reference series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agreement {
    /// Samples compared.
    pub samples: usize,
    /// Root-mean-square error, in the series' unit (N·m for moments).
    pub rmse: f64,
    /// RMSE / (max − min of the reference); `None` for a constant reference.
    pub nrmse: Option<f64>,
    /// 1 − SS_res/SS_tot; `None` for a constant reference.
    pub r_squared: Option<f64>,
    /// Pearson correlation; `None` when either series is constant.
    pub pearson_r: Option<f64>,
    /// Largest |model|.
    pub peak_model: f64,
    /// Largest |reference|.
    pub peak_reference: f64,
}

/// Metrics of `model` against `reference` (same length, finite values).
pub fn agreement(model: &[f64], reference: &[f64]) -> Agreement {
    assert_eq!(
        model.len(),
        reference.len(),
        "series must have the same length"
    );
    let n = model.len();
    let mean = |x: &[f64]| x.iter().sum::<f64>() / n.max(1) as f64;
    let (mean_model, mean_reference) = (mean(model), mean(reference));
    let ss_res: f64 = model
        .iter()
        .zip(reference)
        .map(|(m, r)| (m - r).powi(2))
        .sum();
    let ss_tot: f64 = reference.iter().map(|r| (r - mean_reference).powi(2)).sum();
    let ss_model: f64 = model.iter().map(|m| (m - mean_model).powi(2)).sum();
    let cross: f64 = model
        .iter()
        .zip(reference)
        .map(|(m, r)| (m - mean_model) * (r - mean_reference))
        .sum();
    let max = |x: &[f64]| x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = |x: &[f64]| x.iter().copied().fold(f64::INFINITY, f64::min);
    let range = max(reference) - min(reference);
    let rmse = (ss_res / n.max(1) as f64).sqrt();
    let peak = |x: &[f64]| {
        x.iter()
            .copied()
            .fold(0.0f64, |p, v| if v.abs() > p.abs() { v } else { p })
    };
    Agreement {
        samples: n,
        rmse,
        nrmse: (range > 0.0).then(|| rmse / range),
        r_squared: (ss_tot > 0.0).then(|| 1.0 - ss_res / ss_tot),
        pearson_r: (ss_tot > 0.0 && ss_model > 0.0).then(|| cross / (ss_tot * ss_model).sqrt()),
        peak_model: peak(model),
        peak_reference: peak(reference),
    }
}

/// A metric for a table cell: the value, or "undefined".
pub fn show(value: Option<f64>, decimals: usize) -> String {
    match value {
        Some(v) => format!("{v:.decimals$}"),
        None => "undefined".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_metrics() {
        // reference 1,2,3,4 (mean 2.5, SS_tot 5, range 3); model 1,2,3,5: SS_res 1.
        let a = agreement(&[1.0, 2.0, 3.0, 5.0], &[1.0, 2.0, 3.0, 4.0]);
        assert!((a.rmse - 0.5).abs() < 1e-15);
        assert!((a.nrmse.unwrap() - 0.5 / 3.0).abs() < 1e-15);
        assert!((a.r_squared.unwrap() - 0.8).abs() < 1e-15);
        // Pearson: cov = Σ(m−2.75)(r−2.5) = 5.5... computed by hand: m − 2.75 = −1.75, −0.75, 0.25, 2.25;
        // r − 2.5 = −1.5, −0.5, 0.5, 1.5 → 2.625 + 0.375 + 0.125 + 3.375 = 6.5;
        // SS_m = 3.0625 + 0.5625 + 0.0625 + 5.0625 = 8.75; r = 6.5 / √(5 · 8.75).
        assert!((a.pearson_r.unwrap() - 6.5 / (5.0f64 * 8.75).sqrt()).abs() < 1e-15);
        assert_eq!(a.peak_model, 5.0);
    }

    #[test]
    fn constant_reference_has_no_r_squared() {
        let a = agreement(&[1.0, 2.0], &[3.0, 3.0]);
        assert_eq!(a.r_squared, None);
        assert_eq!(a.nrmse, None);
        assert_eq!(a.pearson_r, None);
        assert_eq!(show(a.r_squared, 3), "undefined");
        assert!((a.rmse - (2.5f64).sqrt()).abs() < 1e-15);
    }
}
