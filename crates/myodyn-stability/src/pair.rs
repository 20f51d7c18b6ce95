//! Two muscles in series with a point mass between them (the seed's Figure 4 inset): muscle 1
//! spans from a wall to the mass (length l₁), muscle 2 from the mass to the other wall
//! (l₂ = L − l₁). The mass is in equilibrium where the isometric forces are equal,
//! g(l₁) = F₁(l₁) − F₂(L − l₁) = 0, and the equilibrium is stable when moving the mass raises the
//! force that pushes it back: K = dg/dl₁ = F₁′(l₁) + F₂′(l₂) > 0. K < 0 is unstable; K = 0 (both
//! muscles slack over an interval, a continuum of equilibria) is neutral, not counted unstable.
//!
//! Equilibria are found by scanning g on l₁ = k·L/n (n = round(L/scan_step)) for sign changes
//! and refining each by bisection on the exact curves. A down-crossing of g is an unstable
//! equilibrium, an up-crossing a stable one; equilibria closer together than the scan step (at a
//! fold, where a stable and an unstable one are born together) can be missed, so a grid study
//! states its scan step and the tests check that halving it changes nothing that matters.

use crate::isometric_force_with_slope;
use myodyn_muscle::Curves;
use rayon::prelude::*;

/// One static equilibrium of the pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairEquilibrium {
    /// l₁ (L⁰).
    pub length_1: f64,
    /// l₂ = L − l₁ (L⁰).
    pub length_2: f64,
    /// The common force (F_max).
    pub force: f64,
    /// K = F₁′(l₁) + F₂′(l₂) (F_max/L⁰).
    pub stiffness: f64,
}

impl PairEquilibrium {
    /// Negative effective stiffness: a perturbation grows.
    pub fn is_unstable(&self) -> bool {
        self.stiffness < 0.0
    }
}

fn imbalance(curves: &Curves, a1: f64, a2: f64, total: f64, l1: f64) -> f64 {
    isometric_force_with_slope(curves, a1, l1).0
        - isometric_force_with_slope(curves, a2, total - l1).0
}

/// Every equilibrium of the pair with activations `a1`, `a2` (0–1) and total length
/// `total_length` (L⁰), from a scan with step about `scan_step` (L⁰), in order of l₁.
pub fn pair_equilibria(
    curves: &Curves,
    a1: f64,
    a2: f64,
    total_length: f64,
    scan_step: f64,
) -> Vec<PairEquilibrium> {
    let n = (total_length / scan_step).round().max(2.0) as usize;
    let h = total_length / n as f64;
    let g = |l1: f64| imbalance(curves, a1, a2, total_length, l1);
    let mut found = Vec::new();
    let mut previous = (h, g(h));
    for k in 2..n {
        let x = k as f64 * h;
        let value = g(x);
        if (previous.1 >= 0.0) != (value >= 0.0) {
            // Bisection keeps the bracket: the sign test is the same as the scan's.
            let (mut low, mut high) = (previous.0, x);
            let low_sign = previous.1 >= 0.0;
            for _ in 0..200 {
                let mid = 0.5 * (low + high);
                if mid <= low || mid >= high {
                    break;
                }
                if (g(mid) >= 0.0) == low_sign {
                    low = mid;
                } else {
                    high = mid;
                }
            }
            let l1 = 0.5 * (low + high);
            let (force, slope_1) = isometric_force_with_slope(curves, a1, l1);
            let (_, slope_2) = isometric_force_with_slope(curves, a2, total_length - l1);
            found.push(PairEquilibrium {
                length_1: l1,
                length_2: total_length - l1,
                force,
                stiffness: slope_1 + slope_2,
            });
        }
        previous = (x, value);
    }
    found
}

/// The grid of the seed's Figure 4.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSettings {
    /// Smallest total length (L⁰). Default 1.8.
    pub total_length_min: f64,
    /// Largest total length (L⁰). Default 2.8 (the seed's Figure 4 caption; its text says 2.7).
    pub total_length_max: f64,
    /// Total lengths, evenly spaced. Default 101.
    pub total_lengths: usize,
    /// Activation levels of each muscle, evenly spaced over [0, 1]. Default 101 (0, 1, …, 100 %).
    pub activations: usize,
    /// Scan step for the equilibria (L⁰). Default 1e-3.
    pub scan_step: f64,
}

impl Default for GridSettings {
    fn default() -> Self {
        GridSettings {
            total_length_min: 1.8,
            total_length_max: 2.8,
            total_lengths: 101,
            activations: 101,
            scan_step: 1e-3,
        }
    }
}

impl GridSettings {
    /// The i-th total length (L⁰).
    pub fn total_length(&self, i: usize) -> f64 {
        if self.total_lengths < 2 {
            return self.total_length_min;
        }
        self.total_length_min
            + (self.total_length_max - self.total_length_min) * i as f64
                / (self.total_lengths - 1) as f64
    }

    /// The j-th activation level (0–1).
    pub fn activation(&self, j: usize) -> f64 {
        if self.activations < 2 {
            return 1.0;
        }
        j as f64 / (self.activations - 1) as f64
    }

    /// Settings that cannot describe a grid, in words.
    pub fn problem(&self) -> Option<String> {
        let finite = [self.total_length_min, self.total_length_max, self.scan_step]
            .iter()
            .all(|v| v.is_finite());
        if !finite {
            return Some("grid lengths and scan step must be finite".into());
        }
        if !(self.total_length_min > 0.0 && self.total_length_max >= self.total_length_min) {
            return Some(format!(
                "total lengths must satisfy 0 < min ({}) ≤ max ({})",
                self.total_length_min, self.total_length_max
            ));
        }
        if self.total_lengths == 0 || self.activations == 0 {
            return Some("the grid needs at least one total length and one activation".into());
        }
        if !(self.scan_step > 0.0 && self.scan_step <= 0.05 * self.total_length_min) {
            return Some(format!(
                "scan step {} must lie in (0, {}] (a twentieth of the shortest total length)",
                self.scan_step,
                0.05 * self.total_length_min
            ));
        }
        let scans = self.total_length_max / self.scan_step;
        let points = self.total_lengths as f64 * (self.activations as f64).powi(2);
        if points > 1e9 || scans > 1e6 {
            return Some(format!(
                "{points:.0} points with {scans:.0} scan steps each is beyond what this study is for"
            ));
        }
        None
    }
}

/// What the grid search found.
#[derive(Debug, Clone, PartialEq)]
pub struct GridOutcome {
    /// The grid searched.
    pub settings: GridSettings,
    /// Points searched (total lengths × activations²).
    pub points: usize,
    /// Points with at least one unstable equilibrium.
    pub points_with_unstable: usize,
    /// Equilibria found over all points.
    pub equilibria: usize,
    /// Unstable equilibria over all points.
    pub unstable_equilibria: usize,
    /// Whether point (i, j₁, j₂) has an unstable equilibrium, at
    /// `(i·activations + j₁)·activations + j₂` (i: total length, j₁, j₂: activations of muscles 1, 2).
    pub unstable: Vec<bool>,
}

impl GridOutcome {
    /// Fraction of the points with an unstable equilibrium.
    pub fn unstable_fraction(&self) -> f64 {
        self.points_with_unstable as f64 / self.points as f64
    }

    /// Points and points with an unstable equilibrium among the total lengths in [low, high]
    /// (L⁰, inclusive to 1e-9).
    pub fn count_between(&self, low: f64, high: f64) -> (usize, usize) {
        let per_length = self.settings.activations * self.settings.activations;
        let (mut points, mut unstable) = (0, 0);
        for i in 0..self.settings.total_lengths {
            let total = self.settings.total_length(i);
            if total >= low - 1e-9 && total <= high + 1e-9 {
                points += per_length;
                unstable += self.unstable[i * per_length..(i + 1) * per_length]
                    .iter()
                    .filter(|u| **u)
                    .count();
            }
        }
        (points, unstable)
    }

    /// Fraction of the points with an unstable equilibrium among total lengths in [low, high].
    pub fn unstable_fraction_between(&self, low: f64, high: f64) -> f64 {
        let (points, unstable) = self.count_between(low, high);
        unstable as f64 / points.max(1) as f64
    }

    /// Whether point (i, j₁, j₂) has an unstable equilibrium.
    pub fn is_unstable(&self, length: usize, activation_1: usize, activation_2: usize) -> bool {
        let n = self.settings.activations;
        self.unstable[(length * n + activation_1) * n + activation_2]
    }
}

/// Search every point of the grid for its equilibria (parallel over total lengths).
///
/// The curves are evaluated exactly once per total length and scan node; each point's scan is
/// then a multiply-add per node, which is what makes 10⁶ points take about a second. Panics
/// only on settings that [`GridSettings::problem`] rejects.
pub fn grid_study(curves: &Curves, settings: &GridSettings) -> GridOutcome {
    assert!(settings.problem().is_none(), "{:?}", settings.problem());
    let activations: Vec<f64> = (0..settings.activations)
        .map(|j| settings.activation(j))
        .collect();
    let per_length: Vec<(Vec<bool>, usize, usize)> = (0..settings.total_lengths)
        .into_par_iter()
        .map(|i| {
            let total = settings.total_length(i);
            let n = (total / settings.scan_step).round().max(2.0) as usize;
            let h = total / n as f64;
            let active: Vec<f64> = (0..=n)
                .map(|k| curves.active_force_length(k as f64 * h))
                .collect();
            let passive: Vec<f64> = (0..=n)
                .map(|k| curves.passive_force_length(k as f64 * h))
                .collect();
            // Scan nodes k = 1..n−1 (both lengths positive); muscle 2's length is (n − k)·h.
            let nodes = n - 1;
            let active_2: Vec<f64> = (1..n).map(|k| active[n - k]).collect();
            let mut unstable = Vec::with_capacity(activations.len().pow(2));
            let (mut equilibria, mut unstable_equilibria) = (0usize, 0usize);
            let mut constant = vec![0.0; nodes];
            for &a1 in &activations {
                for (k, c) in constant.iter_mut().enumerate() {
                    let node = k + 1;
                    *c = a1 * active[node] + passive[node] - passive[n - node];
                }
                for &a2 in &activations {
                    let down = down_crossings(&constant, &active_2, a2);
                    let first = constant[0] - a2 * active_2[0] >= 0.0;
                    let last = constant[nodes - 1] - a2 * active_2[nodes - 1] >= 0.0;
                    // Crossings alternate, so the up-crossings follow from the ends' signs.
                    let up = (down as isize + last as isize - first as isize) as usize;
                    equilibria += down + up;
                    unstable_equilibria += down;
                    unstable.push(down > 0);
                }
            }
            (unstable, equilibria, unstable_equilibria)
        })
        .collect();
    let mut outcome = GridOutcome {
        settings: settings.clone(),
        points: 0,
        points_with_unstable: 0,
        equilibria: 0,
        unstable_equilibria: 0,
        unstable: Vec::with_capacity(settings.total_lengths * activations.len().pow(2)),
    };
    for (unstable, equilibria, unstable_equilibria) in per_length {
        outcome.points += unstable.len();
        outcome.points_with_unstable += unstable.iter().filter(|u| **u).count();
        outcome.equilibria += equilibria;
        outcome.unstable_equilibria += unstable_equilibria;
        outcome.unstable.extend(unstable);
    }
    outcome
}

/// Sign changes from g ≥ 0 to g < 0 of g_k = c_k − a₂·b_k; written over pairs of nodes so that
/// the loop has no carried state and vectorises.
fn down_crossings(constant: &[f64], active_2: &[f64], a2: f64) -> usize {
    let g = |k: usize| constant[k] - a2 * active_2[k];
    let mut count = 0u32;
    for k in 0..constant.len() - 1 {
        count += ((g(k) >= 0.0) & (g(k + 1) < 0.0)) as u32;
    }
    count as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equilibria_balance_the_forces_and_alternate_in_stability() {
        let curves = Curves::by_name("millard2012").unwrap();
        let found = pair_equilibria(&curves, 0.98, 0.91, 2.1, 1e-3);
        assert_eq!(found.len(), 3);
        for e in &found {
            let f2 = isometric_force_with_slope(&curves, 0.91, e.length_2).0;
            assert!((e.force - f2).abs() < 1e-12, "{e:?}");
        }
        let signs: Vec<bool> = found.iter().map(|e| e.is_unstable()).collect();
        assert_eq!(signs, [false, true, false]);
    }

    #[test]
    fn the_grid_counts_what_the_exact_search_finds() {
        let curves = Curves::by_name("millard2012").unwrap();
        let settings = GridSettings {
            total_lengths: 7,
            activations: 11,
            ..GridSettings::default()
        };
        let outcome = grid_study(&curves, &settings);
        let mut equilibria = 0;
        for i in 0..settings.total_lengths {
            for j1 in 0..settings.activations {
                for j2 in 0..settings.activations {
                    let found = pair_equilibria(
                        &curves,
                        settings.activation(j1),
                        settings.activation(j2),
                        settings.total_length(i),
                        settings.scan_step,
                    );
                    equilibria += found.len();
                    assert_eq!(
                        outcome.is_unstable(i, j1, j2),
                        found.iter().any(|e| e.is_unstable()),
                        "point {i} {j1} {j2}"
                    );
                }
            }
        }
        assert_eq!(outcome.equilibria, equilibria);
    }
}
