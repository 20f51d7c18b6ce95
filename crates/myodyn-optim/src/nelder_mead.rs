//! Nelder–Mead simplex search in a box (Nelder & Mead 1965; the coefficients of Lagarias et al.
//! 1998: reflection 1, expansion 2, contraction ½, shrink ½), points projected onto the box. It
//! polishes the best point of differential evolution, as scipy's `differential_evolution`
//! polishes its result with a local method.

/// Settings with their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// First simplex: the start and one point per coordinate moved by this fraction of the
    /// box width (default 0.05; towards the inside where the start is on the upper side).
    pub initial_step: f64,
    /// Stop when the simplex's values agree within this (relative, default 1e-10)...
    pub value_tolerance: f64,
    /// ...and its points within this fraction of the box width (default 1e-6).
    pub point_tolerance: f64,
    /// Evaluation cap (default 200) over all rounds, checked before each step (a step takes
    /// one to d + 1 evaluations, so the last may pass it by up to d).
    pub max_evaluations: usize,
    /// Rounds (default 1): a round ends at its share of the cap or at the tolerances, and the
    /// next starts a fresh simplex at the best point so far with a fifth of the previous
    /// round's step. A simplex whose points have been projected onto a face of the box has
    /// lost a dimension and crawls along the face; a fresh one has not.
    pub rounds: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            initial_step: 0.05,
            value_tolerance: 1e-10,
            point_tolerance: 1e-6,
            max_evaluations: 200,
            rounds: 1,
        }
    }
}

pub use crate::Minimum as Outcome;

/// Minimise `f` over the box `bounds` from `start` (inside the box).
pub fn minimize(
    f: impl Fn(&[f64]) -> f64,
    bounds: &[(f64, f64)],
    start: &[f64],
    settings: &Settings,
) -> Outcome {
    let rounds = settings.rounds.max(1);
    let mut outcome = Outcome {
        best: start.to_vec(),
        value: f64::INFINITY,
        evaluations: 0,
    };
    let mut step = settings.initial_step;
    for round in 0..rounds {
        // The cap's share of this round, the last taking what the others left.
        let cap = if round + 1 == rounds {
            settings.max_evaluations.saturating_sub(outcome.evaluations)
        } else {
            settings.max_evaluations / rounds
        };
        let this = simplex_search(&f, bounds, &outcome.best, step, cap, settings);
        outcome.evaluations += this.evaluations;
        if this.value < outcome.value {
            outcome.best = this.best;
            outcome.value = this.value;
        }
        step /= 5.0;
    }
    outcome
}

/// One round of [`minimize`]: a simplex with `initial_step` from `start`, at most `cap`
/// evaluations.
fn simplex_search(
    f: impl Fn(&[f64]) -> f64,
    bounds: &[(f64, f64)],
    start: &[f64],
    initial_step: f64,
    cap: usize,
    settings: &Settings,
) -> Outcome {
    let d = bounds.len();
    let project = |x: &mut Vec<f64>| {
        for (v, &(lo, hi)) in x.iter_mut().zip(bounds) {
            *v = v.clamp(lo, hi);
        }
    };
    let evaluations = std::cell::Cell::new(0usize);
    let eval = |x: &[f64]| {
        evaluations.set(evaluations.get() + 1);
        let v = f(x);
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let mut first = start.to_vec();
    project(&mut first);
    let mut simplex: Vec<(Vec<f64>, f64)> = vec![(first.clone(), eval(&first))];
    for k in 0..d {
        let (lo, hi) = bounds[k];
        let step = initial_step * (hi - lo);
        let mut x = first.clone();
        x[k] = if x[k] + step <= hi {
            x[k] + step
        } else {
            x[k] - step
        };
        project(&mut x);
        let v = eval(&x);
        simplex.push((x, v));
    }
    while evaluations.get() < cap {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (best, worst) = (simplex[0].1, simplex[d].1);
        let spread_points = (1..=d)
            .flat_map(|i| (0..d).map(move |k| (i, k)))
            .map(|(i, k)| {
                let (lo, hi) = bounds[k];
                (simplex[i].0[k] - simplex[0].0[k]).abs() / (hi - lo).max(f64::MIN_POSITIVE)
            })
            .fold(0.0, f64::max);
        if (worst - best).abs() <= settings.value_tolerance * best.abs().max(1e-300)
            && spread_points <= settings.point_tolerance
        {
            break;
        }
        let centroid: Vec<f64> = (0..d)
            .map(|k| simplex[..d].iter().map(|(x, _)| x[k]).sum::<f64>() / d as f64)
            .collect();
        let along = |t: f64| -> Vec<f64> {
            let mut x: Vec<f64> = (0..d)
                .map(|k| centroid[k] + t * (simplex[d].0[k] - centroid[k]))
                .collect();
            project(&mut x);
            x
        };
        let reflected = along(-1.0);
        let reflected_value = eval(&reflected);
        if reflected_value < simplex[0].1 {
            let expanded = along(-2.0);
            let expanded_value = eval(&expanded);
            simplex[d] = if expanded_value < reflected_value {
                (expanded, expanded_value)
            } else {
                (reflected, reflected_value)
            };
            continue;
        }
        if reflected_value < simplex[d - 1].1 {
            simplex[d] = (reflected, reflected_value);
            continue;
        }
        // Contract: outside when the reflection beat the worst, inside otherwise.
        let (contracted, contracted_value) = if reflected_value < simplex[d].1 {
            let x = along(-0.5);
            let v = eval(&x);
            (x, v)
        } else {
            let x = along(0.5);
            let v = eval(&x);
            (x, v)
        };
        if contracted_value < reflected_value.min(simplex[d].1) {
            simplex[d] = (contracted, contracted_value);
            continue;
        }
        // Shrink towards the best point.
        let best_point = simplex[0].0.clone();
        for item in simplex.iter_mut().skip(1) {
            let mut x: Vec<f64> = (0..d)
                .map(|k| best_point[k] + 0.5 * (item.0[k] - best_point[k]))
                .collect();
            project(&mut x);
            let v = eval(&x);
            *item = (x, v);
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (best, value) = simplex.swap_remove(0);
    Outcome {
        best,
        value,
        evaluations: evaluations.get(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_rosenbrock_minimum() {
        let rosenbrock = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        let out = minimize(
            rosenbrock,
            &[(-2.0, 2.0), (-1.0, 3.0)],
            &[-1.2, 1.0],
            &Settings {
                max_evaluations: 2000,
                ..Settings::default()
            },
        );
        assert!(
            (out.best[0] - 1.0).abs() < 1e-4 && (out.best[1] - 1.0).abs() < 1e-4,
            "{out:?}"
        );
        assert!(out.value < 1e-8);
    }

    #[test]
    fn a_minimum_outside_the_box_ends_on_its_face() {
        // min (x − 3)² + (y + 1)² over [0, 2] × [0, 1]: at (2, 0), value 2.
        let out = minimize(
            |x| (x[0] - 3.0).powi(2) + (x[1] + 1.0).powi(2),
            &[(0.0, 2.0), (0.0, 1.0)],
            &[0.5, 0.5],
            &Settings {
                max_evaluations: 500,
                ..Settings::default()
            },
        );
        assert!(
            (out.best[0] - 2.0).abs() < 1e-6 && out.best[1].abs() < 1e-6,
            "{out:?}"
        );
        assert!((out.value - 2.0).abs() < 1e-9);
    }

    /// A curved valley whose floor lies on a face of the box (z = 0): three rounds, each a
    /// fresh simplex at the best point so far, reach its minimum (1, 1, 0), value 0, within
    /// the cap, as one round does.
    #[test]
    fn rounds_reach_a_minimum_on_a_face_within_the_cap() {
        let valley = |x: &[f64]| {
            100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2) + (x[2] + 0.5).powi(2)
                - 0.25
        };
        let bounds = [(-2.0, 2.0), (-1.0, 3.0), (0.0, 1.0)];
        let start = [-0.5, 0.5, 0.6];
        let run = |rounds: usize| {
            minimize(
                valley,
                &bounds,
                &start,
                &Settings {
                    max_evaluations: 300,
                    rounds,
                    ..Settings::default()
                },
            )
        };
        for rounds in [1, 3] {
            let out = run(rounds);
            assert!(out.value < 1e-8, "{rounds} round(s): {out:?}");
            assert!(out.best[2] < 1e-6, "{out:?}");
            assert!(out.evaluations <= 300 + bounds.len(), "{out:?}");
        }
    }
}
