//! Exact solution of a small strictly convex QP with box bounds,
//! min ½xᵀHx + gᵀx subject to l ≤ x ≤ u, by the primal–dual active-set method
//! (Hintermüller, Ito & Kunisch 2002, SIAM J. Optim. 13:865). Each step solves the free
//! variables' linear system exactly (Cholesky); the method stops when the guessed active sets
//! reproduce themselves, which is the KKT certificate: every free variable strictly within its
//! bounds with zero gradient, every variable at a bound with a multiplier of the right sign.
//! Started from the previous frame's active sets it usually needs one or two steps, which is
//! why static optimisation and EMG-assisted optimisation use it for their quadratic criteria;
//! when it does not certify a solution (H not positive definite, or no convergence within the
//! step cap) the caller falls back to clarabel's interior-point method.

/// Where a variable sits at the solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// Inside its bounds.
    Free,
    /// At its lower bound.
    Lower,
    /// At its upper bound.
    Upper,
}

/// Solve with `h` row-major n×n (symmetric), starting from the active sets `start` (all free
/// when None). Returns the solution and its active sets, or None when not certified.
pub fn solve_box_qp(
    h: &[f64],
    g: &[f64],
    lower: &[f64],
    upper: &[f64],
    start: Option<&[Bound]>,
) -> Option<(Vec<f64>, Vec<Bound>)> {
    primal_dual(h, g, lower, upper, start).or_else(|| primal(h, g, lower, upper, start))
}

/// The primal–dual active-set iteration; None when the sets cycle or H is not definite.
fn primal_dual(
    h: &[f64],
    g: &[f64],
    lower: &[f64],
    upper: &[f64],
    start: Option<&[Bound]>,
) -> Option<(Vec<f64>, Vec<Bound>)> {
    let n = g.len();
    if h.len() != n * n || lower.len() != n || upper.len() != n {
        return None;
    }
    let scale = h
        .iter()
        .chain(g)
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    // Tolerances that stop the sets from flickering on rounding noise.
    let x_tol = 1e-12
        * upper
            .iter()
            .zip(lower)
            .fold(1.0_f64, |m, (u, l)| m.max(u - l));
    let grad_tol = 1e-12 * scale;
    let mut sets: Vec<Bound> = match start {
        Some(s) if s.len() == n => s.to_vec(),
        _ => vec![Bound::Free; n],
    };
    let mut x = vec![0.0; n];
    let mut free = Vec::with_capacity(n);
    let mut system = Vec::with_capacity(n * n);
    let mut rhs = Vec::with_capacity(n);
    for _ in 0..(3 * n + 10) {
        for i in 0..n {
            match sets[i] {
                Bound::Lower => x[i] = lower[i],
                Bound::Upper => x[i] = upper[i],
                Bound::Free => {}
            }
        }
        if !minimise_free(h, g, &sets, &x, &mut free, &mut system, &mut rhs) {
            return None;
        }
        for (slot, &i) in free.iter().enumerate() {
            x[i] = rhs[slot];
        }
        // New sets from the primal values (free variables) and the multipliers (the gradient of
        // the variables held at a bound).
        let mut changed = false;
        for i in 0..n {
            let next = match sets[i] {
                Bound::Free if x[i] < lower[i] - x_tol => Bound::Lower,
                Bound::Free if x[i] > upper[i] + x_tol => Bound::Upper,
                Bound::Free => Bound::Free,
                bound => {
                    let gradient = g[i] + (0..n).map(|j| h[i * n + j] * x[j]).sum::<f64>();
                    match bound {
                        Bound::Lower if gradient < -grad_tol => Bound::Free,
                        Bound::Upper if gradient > grad_tol => Bound::Free,
                        b => b,
                    }
                }
            };
            if next != sets[i] {
                sets[i] = next;
                changed = true;
            }
        }
        if !changed {
            for i in 0..n {
                x[i] = x[i].clamp(lower[i], upper[i]);
            }
            return Some((x, sets));
        }
    }
    None
}

/// The primal active-set method (Nocedal & Wright, Algorithm 16.3, for bounds): from a
/// feasible point, each step minimises over the free variables, stops at the first bound in the
/// way (which joins the working set) or, at a minimiser of the working set, frees the bound
/// variable with the most wrongly signed multiplier. It cannot cycle on a strictly convex
/// problem (the objective falls at every step that moves), so it certifies what the primal–dual
/// iteration cycled on, in at most a few dozen steps for the sizes here.
fn primal(
    h: &[f64],
    g: &[f64],
    lower: &[f64],
    upper: &[f64],
    start: Option<&[Bound]>,
) -> Option<(Vec<f64>, Vec<Bound>)> {
    let n = g.len();
    if h.len() != n * n || lower.len() != n || upper.len() != n {
        return None;
    }
    let scale = h
        .iter()
        .chain(g)
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(f64::MIN_POSITIVE);
    let grad_tol = 1e-12 * scale;
    // Strict convexity, which the method's termination rests on.
    let mut whole = h.to_vec();
    if !cholesky_solve(&mut whole, &mut vec![0.0; n], n) {
        return None;
    }
    let mut sets: Vec<Bound> = match start {
        Some(s) if s.len() == n => s.to_vec(),
        _ => vec![Bound::Lower; n],
    };
    let mut x: Vec<f64> = (0..n)
        .map(|i| match sets[i] {
            Bound::Upper => upper[i],
            _ => lower[i],
        })
        .collect();
    // Every starting variable sits at a bound: the working set is the start's bounds.
    for i in 0..n {
        if sets[i] == Bound::Free {
            sets[i] = Bound::Lower;
        }
    }
    let mut free = Vec::with_capacity(n);
    let mut system = Vec::with_capacity(n * n);
    let mut rhs = Vec::with_capacity(n);
    for _ in 0..(10 * n + 20) {
        if !minimise_free(h, g, &sets, &x, &mut free, &mut system, &mut rhs) {
            return None;
        }
        // Step from x towards the working set's minimiser, as far as the bounds allow.
        let mut step = 1.0;
        let mut blocking = None;
        for (slot, &i) in free.iter().enumerate() {
            let target = rhs[slot];
            let d = target - x[i];
            if d < 0.0 && target < lower[i] {
                let t = (lower[i] - x[i]) / d;
                if t < step {
                    step = t;
                    blocking = Some((i, Bound::Lower));
                }
            } else if d > 0.0 && target > upper[i] {
                let t = (upper[i] - x[i]) / d;
                if t < step {
                    step = t;
                    blocking = Some((i, Bound::Upper));
                }
            }
        }
        for (slot, &i) in free.iter().enumerate() {
            x[i] += step.max(0.0) * (rhs[slot] - x[i]);
        }
        if let Some((i, bound)) = blocking {
            x[i] = if bound == Bound::Lower {
                lower[i]
            } else {
                upper[i]
            };
            sets[i] = bound;
            continue;
        }
        // At the working set's minimiser: free the most wrongly held bound, if any.
        let mut worst = (grad_tol, None);
        for i in 0..n {
            let gradient = g[i] + (0..n).map(|j| h[i * n + j] * x[j]).sum::<f64>();
            let wrong = match sets[i] {
                Bound::Lower => -gradient,
                Bound::Upper => gradient,
                Bound::Free => continue,
            };
            if wrong > worst.0 {
                worst = (wrong, Some(i));
            }
        }
        match worst.1 {
            Some(i) => sets[i] = Bound::Free,
            None => {
                for i in 0..n {
                    x[i] = x[i].clamp(lower[i], upper[i]);
                }
                return Some((x, sets));
            }
        }
    }
    None
}

/// The minimiser over the free variables with the others held where `x` has them: `free`
/// receives their indices and `rhs` their values (H_FF x_F = −g_F − H_FB x_B, by Cholesky).
/// False when H_FF is not numerically positive definite.
fn minimise_free(
    h: &[f64],
    g: &[f64],
    sets: &[Bound],
    x: &[f64],
    free: &mut Vec<usize>,
    system: &mut Vec<f64>,
    rhs: &mut Vec<f64>,
) -> bool {
    let n = g.len();
    free.clear();
    free.extend((0..n).filter(|&i| sets[i] == Bound::Free));
    system.clear();
    rhs.clear();
    for &i in free.iter() {
        let mut b = -g[i];
        for j in 0..n {
            if sets[j] != Bound::Free {
                b -= h[i * n + j] * x[j];
            }
        }
        rhs.push(b);
        system.extend(free.iter().map(|&j| h[i * n + j]));
    }
    cholesky_solve(system, rhs, free.len())
}

/// Solve S y = b in place (S k×k symmetric positive definite, row-major; b becomes y).
/// False when S is not numerically positive definite.
pub(crate) fn cholesky_solve(s: &mut [f64], b: &mut [f64], k: usize) -> bool {
    let largest = (0..k).map(|i| s[i * k + i]).fold(0.0_f64, f64::max);
    for j in 0..k {
        let mut d = s[j * k + j];
        for p in 0..j {
            d -= s[j * k + p] * s[j * k + p];
        }
        // NaN fails this test too.
        if d.is_nan() || d <= 1e-14 * largest {
            return false;
        }
        let d = d.sqrt();
        s[j * k + j] = d;
        for i in j + 1..k {
            let mut v = s[i * k + j];
            for p in 0..j {
                v -= s[i * k + p] * s[j * k + p];
            }
            s[i * k + j] = v / d;
        }
    }
    for i in 0..k {
        let mut v = b[i];
        for p in 0..i {
            v -= s[i * k + p] * b[p];
        }
        b[i] = v / s[i * k + i];
    }
    for i in (0..k).rev() {
        let mut v = b[i];
        for p in i + 1..k {
            v -= s[p * k + i] * b[p];
        }
        b[i] = v / s[i * k + i];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_dimensional_cases_clip_at_the_bounds() {
        // min ½·2x² − 2·3x on [0, 1] → unconstrained 3, clipped to 1.
        let (x, s) = solve_box_qp(&[2.0], &[-6.0], &[0.0], &[1.0], None).unwrap();
        assert_eq!((x[0], s[0]), (1.0, Bound::Upper));
        let (x, s) = solve_box_qp(&[2.0], &[1.0], &[0.0], &[1.0], None).unwrap();
        assert_eq!((x[0], s[0]), (0.0, Bound::Lower));
        let (x, _) = solve_box_qp(&[2.0], &[-1.0], &[0.0], &[1.0], None).unwrap();
        assert!((x[0] - 0.5).abs() < 1e-15);
    }

    /// The primal method alone gives the primal–dual method's certified solutions.
    #[test]
    fn the_primal_method_agrees_with_the_primal_dual_method() {
        let mut both = 0;
        for f in 0..200 {
            let n = 3 + f % 5;
            let c: Vec<Vec<f64>> = (0..2)
                .map(|j| {
                    (0..n)
                        .map(|i| 30.0 * (0.7 * i as f64 + 1.3 * j as f64 + 0.37 * f as f64).sin())
                        .collect()
                })
                .collect();
            let m = [
                60.0 * (0.21 * f as f64).sin(),
                25.0 * (0.13 * f as f64).cos(),
            ];
            let mut h = vec![0.0; n * n];
            let mut g = vec![0.0; n];
            for (row, target) in c.iter().zip(m) {
                for i in 0..n {
                    g[i] -= 200.0 * row[i] * target;
                    for k in 0..n {
                        h[i * n + k] += 200.0 * row[i] * row[k];
                    }
                }
            }
            for i in 0..n {
                h[i * n + i] += 2.0;
            }
            let (lo, hi) = (vec![0.0; n], vec![1.0; n]);
            let b = primal(&h, &g, &lo, &hi, None).unwrap().0;
            // Where the primal–dual sets cycle, the primal method certified the frame alone.
            if let Some((a, _)) = primal_dual(&h, &g, &lo, &hi, None) {
                both += 1;
                for (x, y) in a.iter().zip(&b) {
                    assert!((x - y).abs() < 1e-9, "frame {f}: {a:?} vs {b:?}");
                }
            }
        }
        assert!(both > 150, "{both} frames certified by both");
    }

    #[test]
    fn indefinite_is_not_certified() {
        assert!(solve_box_qp(
            &[1.0, 2.0, 2.0, 1.0],
            &[0.0, -1.0],
            &[0.0; 2],
            &[1.0; 2],
            None
        )
        .is_none());
    }
}
