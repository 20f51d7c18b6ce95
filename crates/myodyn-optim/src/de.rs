//! Differential evolution (Storn & Price 1997, rand/1/bin) over a box.

use crate::Random;
use rayon::prelude::*;

/// Settings with their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Candidates per generation (default 15 per parameter, at least 10).
    pub population: Option<usize>,
    /// Generations (default 30).
    pub generations: usize,
    /// Differential weight F (default 0.7).
    pub weight: f64,
    /// Crossover probability CR (default 0.9).
    pub crossover: f64,
    /// Seed of the population and mutations.
    pub seed: u64,
    /// Stop when the population's objective spread falls below this relative value (1e-8).
    pub tolerance: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            population: None,
            generations: 30,
            weight: 0.7,
            crossover: 0.9,
            seed: 1,
            tolerance: 1e-8,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
/// Differential evolution's result.
pub struct Outcome {
    /// The best point.
    pub best: Vec<f64>,
    /// Its value.
    pub value: f64,
    /// Evaluations made.
    pub evaluations: usize,
    /// Best objective after each generation (the convergence curve).
    pub history: Vec<f64>,
}

/// Minimise `f` over the box `bounds`. Candidates of a generation are evaluated in parallel;
/// the random draws are made in one sequence before, so the result depends only on the seed.
pub fn minimize(
    f: impl Fn(&[f64]) -> f64 + Sync,
    bounds: &[(f64, f64)],
    settings: &Settings,
    start: Option<&[f64]>,
    mut progress: impl FnMut(usize, f64),
) -> Outcome {
    let d = bounds.len();
    let n = settings.population.unwrap_or((15 * d).max(10)).max(4);
    let mut random = Random::new(settings.seed);
    let mut population: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            bounds
                .iter()
                .map(|&(lo, hi)| lo + (hi - lo) * random.uniform())
                .collect()
        })
        .collect();
    if let Some(s) = start {
        population[0] = s.to_vec();
    }
    let mut values: Vec<f64> = population.par_iter().map(|x| f(x)).collect();
    let mut evaluations = n;
    let mut history = Vec::new();
    for generation in 0..settings.generations {
        let trials: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let pick = |random: &mut Random, not: &[usize]| loop {
                    let k = random.below(n);
                    if !not.contains(&k) {
                        return k;
                    }
                };
                let a = pick(&mut random, &[i]);
                let b = pick(&mut random, &[i, a]);
                let c = pick(&mut random, &[i, a, b]);
                let forced = random.below(d);
                (0..d)
                    .map(|j| {
                        let (lo, hi) = bounds[j];
                        if j == forced || random.uniform() < settings.crossover {
                            let v = population[a][j]
                                + settings.weight * (population[b][j] - population[c][j]);
                            // Reflect back into the box.
                            if v < lo {
                                lo + (lo - v).min(hi - lo) * random.uniform()
                            } else if v > hi {
                                hi - (v - hi).min(hi - lo) * random.uniform()
                            } else {
                                v
                            }
                        } else {
                            population[i][j]
                        }
                    })
                    .collect()
            })
            .collect();
        let trial_values: Vec<f64> = trials.par_iter().map(|x| f(x)).collect();
        evaluations += n;
        for i in 0..n {
            if trial_values[i] <= values[i] || values[i].is_nan() {
                population[i] = trials[i].clone();
                values[i] = trial_values[i];
            }
        }
        let (best, worst) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(b, w), &v| {
                (b.min(v), w.max(v))
            });
        history.push(best);
        progress(generation + 1, best);
        if worst - best <= settings.tolerance * best.abs().max(1e-300) {
            break;
        }
    }
    let (index, value) =
        values.iter().enumerate().fold(
            (0, f64::INFINITY),
            |(bi, bv), (i, &v)| if v < bv { (i, v) } else { (bi, bv) },
        );
    Outcome {
        best: population[index].clone(),
        value,
        evaluations,
        history,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_minimum_of_rosenbrock_and_is_deterministic() {
        let rosenbrock = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        let settings = Settings {
            generations: 300,
            population: Some(30),
            ..Settings::default()
        };
        let a = minimize(
            rosenbrock,
            &[(-2.0, 2.0), (-1.0, 3.0)],
            &settings,
            None,
            |_, _| {},
        );
        let b = minimize(
            rosenbrock,
            &[(-2.0, 2.0), (-1.0, 3.0)],
            &settings,
            None,
            |_, _| {},
        );
        assert_eq!(a, b);
        assert!(
            (a.best[0] - 1.0).abs() < 1e-3 && (a.best[1] - 1.0).abs() < 2e-3,
            "{:?}",
            a.best
        );
    }
}
