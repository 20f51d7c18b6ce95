//! Simulated annealing over a box (the CEINMS calibration's method, after Goffe et al. 1994 in
//! spirit: random steps per coordinate, step sizes adapted to an acceptance ratio near one half,
//! geometric cooling). Used as the baseline of the calibration benchmark.

use crate::Random;

#[derive(Debug, Clone, Copy, PartialEq)]
/// Simulated annealing's settings (the CEINMS-style baseline).
pub struct Settings {
    /// Starting temperature.
    pub initial_temperature: f64,
    /// Temperature factor per stage (0.85).
    pub cooling: f64,
    /// Sweeps over all coordinates per temperature stage (20).
    pub sweeps_per_stage: usize,
    /// Evaluations before it stops.
    pub max_evaluations: usize,
    /// Stop when the objective reaches this value.
    pub target: f64,
    /// Seed of its random moves.
    pub seed: u64,
}

pub use crate::Minimum as Outcome;

/// Minimise `f` in the box `bounds` from `start`.
pub fn minimize(
    f: impl Fn(&[f64]) -> f64,
    bounds: &[(f64, f64)],
    start: &[f64],
    settings: &Settings,
) -> Outcome {
    let d = bounds.len();
    let mut random = Random::new(settings.seed);
    let mut x = start.to_vec();
    let mut value = f(&x);
    let mut best = (x.clone(), value);
    let mut steps: Vec<f64> = bounds.iter().map(|(lo, hi)| 0.5 * (hi - lo)).collect();
    let mut temperature = settings.initial_temperature;
    let mut evaluations = 1;
    while evaluations < settings.max_evaluations && best.1 > settings.target {
        let mut accepted = vec![0usize; d];
        for _ in 0..settings.sweeps_per_stage {
            for j in 0..d {
                let (lo, hi) = bounds[j];
                let mut y = x.clone();
                y[j] = (x[j] + steps[j] * (2.0 * random.uniform() - 1.0)).clamp(lo, hi);
                let v = f(&y);
                evaluations += 1;
                if v <= value || random.uniform() < ((value - v) / temperature).exp() {
                    x = y;
                    value = v;
                    accepted[j] += 1;
                    if v < best.1 {
                        best = (x.clone(), v);
                    }
                }
                if evaluations >= settings.max_evaluations || best.1 <= settings.target {
                    return Outcome {
                        best: best.0,
                        value: best.1,
                        evaluations,
                    };
                }
            }
        }
        for j in 0..d {
            let ratio = accepted[j] as f64 / settings.sweeps_per_stage as f64;
            let (lo, hi) = bounds[j];
            steps[j] = (steps[j]
                * if ratio > 0.6 {
                    1.0 + 2.0 * (ratio - 0.6) / 0.4
                } else if ratio < 0.4 {
                    1.0 / (1.0 + 2.0 * (0.4 - ratio) / 0.4)
                } else {
                    1.0
                })
            .min(hi - lo);
        }
        temperature *= settings.cooling;
    }
    Outcome {
        best: best.0,
        value: best.1,
        evaluations,
    }
}
