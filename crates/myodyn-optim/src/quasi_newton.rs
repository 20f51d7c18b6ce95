//! A projected quasi-Newton (BFGS) search in a box, with gradients by forward differences: the
//! local polish of differential evolution's best point where the objective is smooth. In
//! coordinates scaled to the unit box, each step goes along −H g (H the BFGS estimate of the
//! inverse Hessian, Nocedal & Wright 2006, eq. 6.17) over the coordinates that are not held on a
//! bound by their gradient, projected back onto the box, with an Armijo backtracking line
//! search. Where a calibration's optimum lies along a long curved valley (time constants traded
//! against a delay), it converges in a few hundred evaluations where a simplex needs thousands.

pub use crate::Minimum as Outcome;

/// Settings with their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Forward-difference step, as a fraction of each box width (default 1e-6).
    pub difference_step: f64,
    /// Stop when an iteration lowers the value by less than this, relative, twice running
    /// (default 1e-9)...
    pub value_tolerance: f64,
    /// ...or when the projected gradient (scaled coordinates) is below this (default 1e-8).
    pub gradient_tolerance: f64,
    /// Evaluation cap (default 2000), gradients included, checked before each iteration.
    pub max_evaluations: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            difference_step: 1e-6,
            value_tolerance: 1e-9,
            gradient_tolerance: 1e-8,
            max_evaluations: 2000,
        }
    }
}

/// Minimise `f` over the box `bounds` from `start` (clamped into the box). Non-finite values
/// count as worse than any finite one (a line search step onto them is refused).
pub fn minimize(
    f: impl Fn(&[f64]) -> f64 + Sync,
    bounds: &[(f64, f64)],
    start: &[f64],
    settings: &Settings,
) -> Outcome {
    let n = bounds.len();
    let width: Vec<f64> = bounds.iter().map(|(lo, hi)| hi - lo).collect();
    let to_x = |z: &[f64]| -> Vec<f64> {
        z.iter()
            .zip(bounds)
            .zip(&width)
            .map(|((z, (lo, _)), w)| lo + z * w)
            .collect()
    };
    let mut evaluations = 0;
    let value_at = |z: &[f64], evaluations: &mut usize| {
        *evaluations += 1;
        let v = f(&to_x(z));
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let mut z: Vec<f64> = start
        .iter()
        .zip(bounds)
        .zip(&width)
        .map(|((x, (lo, _)), w)| {
            if *w > 0.0 {
                ((x - lo) / w).clamp(0.0, 1.0)
            } else {
                0.0
            }
        })
        .collect();
    let mut value = value_at(&z, &mut evaluations);
    if !value.is_finite() || n == 0 {
        return Outcome {
            best: to_x(&z),
            value,
            evaluations,
        };
    }
    let h = settings.difference_step;
    // The points of one gradient are independent: evaluated in parallel.
    let gradient = |z: &[f64], value: f64, evaluations: &mut usize| -> Vec<f64> {
        use rayon::prelude::*;
        *evaluations += n;
        (0..n)
            .into_par_iter()
            .map(|i| {
                let mut moved = z.to_vec();
                // Backwards where a forward step would leave the box.
                let step = if z[i] + h <= 1.0 { h } else { -h };
                moved[i] += step;
                let v = f(&to_x(&moved));
                if v.is_finite() {
                    (v - value) / step
                } else {
                    0.0
                }
            })
            .collect()
    };
    let mut g = gradient(&z, value, &mut evaluations);
    let identity = |n: usize| {
        let mut m = vec![0.0; n * n];
        (0..n).for_each(|i| m[i * n + i] = 1.0);
        m
    };
    let mut inverse_hessian = identity(n);
    // Whether the curvature estimate is still the identity (the gradient's own scale).
    let mut fresh = true;
    let mut small_steps = 0;
    while evaluations + n + 1 < settings.max_evaluations {
        // Coordinates on a bound whose gradient pushes outwards stay there this iteration.
        let free: Vec<bool> = (0..n)
            .map(|i| !((z[i] <= 0.0 && g[i] > 0.0) || (z[i] >= 1.0 && g[i] < 0.0)))
            .collect();
        let projected_gradient = (0..n)
            .filter(|&i| free[i])
            .map(|i| g[i].abs())
            .fold(0.0, f64::max);
        if projected_gradient <= settings.gradient_tolerance {
            break;
        }
        let mut direction: Vec<f64> = (0..n)
            .map(|i| {
                if free[i] {
                    -(0..n)
                        .filter(|&j| free[j])
                        .map(|j| inverse_hessian[i * n + j] * g[j])
                        .sum::<f64>()
                } else {
                    0.0
                }
            })
            .collect();
        let mut slope: f64 = direction.iter().zip(&g).map(|(d, g)| d * g).sum();
        if slope >= 0.0 {
            // Not a descent direction: start the curvature estimate again.
            inverse_hessian = identity(n);
            fresh = true;
            direction = (0..n).map(|i| if free[i] { -g[i] } else { 0.0 }).collect();
            slope = direction.iter().zip(&g).map(|(d, g)| d * g).sum();
        }
        // Along the gradient alone (no curvature known yet), a first step no longer than a
        // tenth of the box; with the curvature, the quasi-Newton step itself.
        let longest = direction.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        let mut t = if fresh && longest > 0.1 {
            0.1 / longest
        } else {
            1.0
        };
        let mut accepted = None;
        for _ in 0..30 {
            if evaluations >= settings.max_evaluations {
                break;
            }
            let trial: Vec<f64> = z
                .iter()
                .zip(&direction)
                .map(|(z, d)| (z + t * d).clamp(0.0, 1.0))
                .collect();
            let trial_value = value_at(&trial, &mut evaluations);
            let moved: f64 = trial
                .iter()
                .zip(&z)
                .zip(&g)
                .map(|((a, b), g)| (a - b) * g)
                .sum();
            if trial_value <= value + 1e-4 * moved.min(t * slope) {
                accepted = Some((trial, trial_value));
                break;
            }
            t *= 0.5;
        }
        let Some((next, next_value)) = accepted else {
            break;
        };
        let next_g = gradient(&next, next_value, &mut evaluations);
        let s: Vec<f64> = next.iter().zip(&z).map(|(a, b)| a - b).collect();
        let y: Vec<f64> = next_g.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy: f64 = s.iter().zip(&y).map(|(s, y)| s * y).sum();
        let norms = s.iter().map(|v| v * v).sum::<f64>().sqrt()
            * y.iter().map(|v| v * v).sum::<f64>().sqrt();
        if sy > 1e-12 * norms {
            fresh = false;
            // H ← (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ, ρ = 1 / yᵀs.
            let rho = 1.0 / sy;
            let hy: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| inverse_hessian[i * n + j] * y[j]).sum())
                .collect();
            let yhy: f64 = y.iter().zip(&hy).map(|(y, hy)| y * hy).sum();
            for i in 0..n {
                for j in 0..n {
                    inverse_hessian[i * n + j] += -rho * (hy[i] * s[j] + s[i] * hy[j])
                        + (rho * rho * yhy + rho) * s[i] * s[j];
                }
            }
        }
        let decrease = value - next_value;
        small_steps = if decrease <= settings.value_tolerance * value.abs().max(1e-300) {
            small_steps + 1
        } else {
            0
        };
        z = next;
        value = next_value;
        g = next_g;
        if small_steps >= 2 {
            break;
        }
    }
    Outcome {
        best: to_x(&z),
        value,
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock's valley, its minimum (1, 1) inside the box and then on a bound: the
    /// analytic minima, from starts far off, to the accuracy forward differences allow (their
    /// error, ~h·f'' in scaled units, moves the point where the gradient vanishes).
    #[test]
    fn finds_rosenbrocks_minimum_inside_and_on_a_bound() {
        let rosenbrock = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
        let inside = minimize(
            rosenbrock,
            &[(-2.0, 2.0), (-1.0, 3.0)],
            &[-1.5, 2.5],
            &Settings::default(),
        );
        assert!(
            (inside.best[0] - 1.0).abs() < 3e-3 && (inside.best[1] - 1.0).abs() < 6e-3,
            "{inside:?}"
        );
        assert!(inside.value < 1e-5, "{inside:?}");
        // x₁ ≤ 0.5: the constrained minimum is on x₁ = 0.5, where ∂f/∂x₀ = 0 gives
        // x₀ ≈ 0.7071 (x₀² ≈ 0.5 plus the (1 − x₀) pull): solved by bisection below.
        let bounded = minimize(
            rosenbrock,
            &[(-2.0, 2.0), (-1.0, 0.5)],
            &[-1.5, -0.5],
            &Settings::default(),
        );
        let d0 = |x0: f64| -2.0 * (1.0 - x0) - 400.0 * x0 * (0.5 - x0 * x0);
        let (mut lo, mut hi) = (0.5, 1.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if d0(mid) > 0.0 {
                hi = mid
            } else {
                lo = mid
            }
        }
        assert!((bounded.best[1] - 0.5).abs() < 1e-12, "{bounded:?}");
        assert!(
            (bounded.best[0] - lo).abs() < 1e-4,
            "{bounded:?} against {lo}"
        );
    }

    /// A quadratic in 16 scaled dimensions (the calibration's size), badly conditioned: the
    /// minimum within a few hundred evaluations (each coordinate within the forward
    /// differences' offset, h/2 = 5e-7).
    #[test]
    fn converges_on_an_ill_conditioned_quadratic() {
        let n = 16;
        let f = |x: &[f64]| {
            (0..n)
                .map(|i| (1.0 + 100.0 * i as f64) * (x[i] - 0.3 - 0.02 * i as f64).powi(2))
                .sum::<f64>()
                + 50.0 * (x[0] - x[1] + 0.02).powi(2)
        };
        let bounds = vec![(0.0, 1.0); n];
        let out = minimize(f, &bounds, &vec![0.9; n], &Settings::default());
        for i in 0..n {
            assert!(
                (out.best[i] - 0.3 - 0.02 * i as f64).abs() < 2e-6,
                "{out:?}"
            );
        }
        assert!(out.value < 1e-8, "{out:?}");
        assert!(out.evaluations < 1000, "{}", out.evaluations);
    }
}
