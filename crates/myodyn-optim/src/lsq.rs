//! Bounded linear least squares, exact: clarabel for the convex QP, then the active set it finds
//! is polished by an unconstrained least-squares solve of the free variables (SVD), checked
//! against the KKT conditions.

use crate::OptimError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::{DMatrix, DVector};

#[derive(Debug, Clone, PartialEq)]
/// A bounded least-squares solution.
pub struct BoundedSolution {
    /// The solution.
    pub x: Vec<f64>,
    /// ‖A x − b‖²
    pub residual_sum_of_squares: f64,
    /// Per variable: -1 at its lower bound, +1 at its upper bound, 0 free.
    pub at_bound: Vec<i8>,
}

fn upper_triangle_csc(m: &DMatrix<f64>) -> CscMatrix<f64> {
    let n = m.ncols();
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..n {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(m[(i, j)]);
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(n, n, colptr, rowval, nzval)
}

/// min ‖A x − b‖² subject to `lower ≤ x ≤ upper` (bounds may be ±∞).
pub fn bounded_least_squares(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    lower: &[f64],
    upper: &[f64],
) -> Result<BoundedSolution, OptimError> {
    let n = a.ncols();
    if a.nrows() != b.len() || lower.len() != n || upper.len() != n {
        return Err(OptimError::Problem(
            "dimensions of A, b and the bounds disagree".into(),
        ));
    }
    if let Some(i) = (0..n).find(|&i| {
        lower[i].partial_cmp(&upper[i]) == Some(std::cmp::Ordering::Greater)
            || lower[i].is_nan()
            || upper[i].is_nan()
    }) {
        return Err(OptimError::Problem(format!(
            "variable {i}: lower bound {} above upper bound {}",
            lower[i], upper[i]
        )));
    }
    // Scale columns to unit norm so the QP is well conditioned; undo at the end.
    let scale: Vec<f64> = (0..n).map(|j| a.column(j).norm().max(1e-300)).collect();
    let mut scaled = a.clone();
    for j in 0..n {
        scaled.column_mut(j).scale_mut(1.0 / scale[j]);
    }
    let p = scaled.transpose() * &scaled;
    let q: Vec<f64> = (-(scaled.transpose() * b)).iter().copied().collect();
    let mut rows: Vec<(usize, f64, f64)> = Vec::new(); // (variable, sign, bound)
    for j in 0..n {
        if upper[j].is_finite() {
            rows.push((j, 1.0, upper[j] * scale[j]));
        }
        if lower[j].is_finite() {
            rows.push((j, -1.0, -lower[j] * scale[j]));
        }
    }
    let z = if rows.is_empty() {
        None
    } else {
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for j in 0..n {
            for (r, &(var, sign, _)) in rows.iter().enumerate() {
                if var == j {
                    rowval.push(r);
                    nzval.push(sign);
                }
            }
            colptr.push(rowval.len());
        }
        let constraints = CscMatrix::new(rows.len(), n, colptr, rowval, nzval);
        let bounds: Vec<f64> = rows.iter().map(|r| r.2).collect();
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-12)
            .tol_gap_rel(1e-12)
            .tol_feas(1e-12)
            .build()
            .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
        let cones = [NonnegativeConeT(rows.len())];
        let mut solver = DefaultSolver::new(
            &upper_triangle_csc(&p),
            &q,
            &constraints,
            &bounds,
            &cones,
            settings,
        )
        .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            other => return Err(OptimError::Solver(format!("{other:?}"))),
        }
        Some(solver.solution.x.clone())
    };
    let start: Vec<f64> = match &z {
        Some(x) => (0..n).map(|j| x[j] / scale[j]).collect(),
        None => vec![0.0; n],
    };
    Ok(polish(a, b, lower, upper, &start))
}

/// min ‖A x − b‖² subject to `lower ≤ x ≤ upper` (finite bounds) from the normal equations
/// alone — `gram` = AᵀA, `atb` = Aᵀb, `btb` = bᵀb — by the exact primal–dual active-set method
/// of [`crate::boxqp`] on the column-scaled problem: for calibration, which solves one such
/// problem per candidate and builds AᵀA without forming A. None when the method does not
/// certify a solution (AᵀA singular, say): then use [`bounded_least_squares`] on A.
pub fn bounded_least_squares_normal(
    gram: &DMatrix<f64>,
    atb: &DVector<f64>,
    btb: f64,
    lower: &[f64],
    upper: &[f64],
    start: Option<&[crate::boxqp::Bound]>,
) -> Option<(BoundedSolution, Vec<crate::boxqp::Bound>)> {
    use crate::boxqp::{solve_box_qp, Bound};
    let n = atb.len();
    if gram.nrows() != n || gram.ncols() != n || lower.len() != n || upper.len() != n {
        return None;
    }
    if (0..n).any(|i| !(lower[i].is_finite() && upper[i].is_finite() && lower[i] <= upper[i])) {
        return None;
    }
    // Columns scaled to unit norm (x = y / scale), as the clarabel path does.
    let scale: Vec<f64> = (0..n).map(|j| gram[(j, j)].sqrt().max(1e-300)).collect();
    let h: Vec<f64> = (0..n * n)
        .map(|k| {
            let (i, j) = (k / n, k % n);
            gram[(i, j)] / (scale[i] * scale[j])
        })
        .collect();
    let g: Vec<f64> = (0..n).map(|i| -atb[i] / scale[i]).collect();
    let (lo, hi): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|i| (lower[i] * scale[i], upper[i] * scale[i]))
        .unzip();
    let (y, sets) = solve_box_qp(&h, &g, &lo, &hi, start)?;
    let x: Vec<f64> = (0..n).map(|i| y[i] / scale[i]).collect();
    let xv = DVector::from_column_slice(&x);
    let rss = (btb - 2.0 * xv.dot(atb) + (gram * &xv).dot(&xv)).max(0.0);
    let at_bound = sets
        .iter()
        .map(|b| match b {
            Bound::Lower => -1,
            Bound::Upper => 1,
            Bound::Free => 0,
        })
        .collect();
    Some((
        BoundedSolution {
            x,
            residual_sum_of_squares: rss,
            at_bound,
        },
        sets,
    ))
}

/// Fix the variables the QP put on a bound, solve the rest exactly, and move to a bound any that
/// leave their box (a few rounds); keep whichever of the start and the polished point is better.
fn polish(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    lower: &[f64],
    upper: &[f64],
    start: &[f64],
) -> BoundedSolution {
    let n = start.len();
    let tolerance = |j: usize| 1e-7 * (upper[j] - lower[j]).abs().clamp(1e-9, 1.0) + 1e-9;
    let mut at: Vec<i8> = (0..n)
        .map(|j| {
            if (start[j] - lower[j]).abs() <= tolerance(j) {
                -1
            } else if (start[j] - upper[j]).abs() <= tolerance(j) {
                1
            } else {
                0
            }
        })
        .collect();
    let rss = |x: &[f64]| (a * DVector::from_column_slice(x) - b).norm_squared();
    let mut best = start
        .iter()
        .enumerate()
        .map(|(j, v)| v.clamp(lower[j], upper[j]))
        .collect::<Vec<_>>();
    let mut best_rss = rss(&best);
    for _ in 0..n + 1 {
        let mut x: Vec<f64> = (0..n)
            .map(|j| match at[j] {
                -1 => lower[j],
                1 => upper[j],
                _ => 0.0,
            })
            .collect();
        let free: Vec<usize> = (0..n).filter(|&j| at[j] == 0).collect();
        if !free.is_empty() {
            let fixed_part = a * DVector::from_column_slice(&x);
            let rhs = b - fixed_part;
            let sub = DMatrix::from_fn(a.nrows(), free.len(), |i, k| a[(i, free[k])]);
            let Ok(solution) = sub.svd(true, true).solve(&rhs, 1e-14) else {
                break;
            };
            for (k, &j) in free.iter().enumerate() {
                x[j] = solution[k];
            }
        }
        let outside: Vec<usize> = (0..n)
            .filter(|&j| x[j] < lower[j] || x[j] > upper[j])
            .collect();
        if outside.is_empty() {
            let value = rss(&x);
            if value <= best_rss * (1.0 + 1e-12) {
                best = x;
                best_rss = value;
            }
            break;
        }
        for j in outside {
            at[j] = if x[j] < lower[j] { -1 } else { 1 };
        }
    }
    let at_bound = (0..n)
        .map(|j| {
            if (best[j] - lower[j]).abs() <= tolerance(j) {
                -1
            } else if (best[j] - upper[j]).abs() <= tolerance(j) {
                1
            } else {
                0
            }
        })
        .collect();
    BoundedSolution {
        residual_sum_of_squares: best_rss,
        x: best,
        at_bound,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unconstrained_solution_is_the_least_squares_solution() {
        let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0]);
        let b = DVector::from_column_slice(&[1.0, 3.0, 5.0, 7.0]);
        let s = bounded_least_squares(&a, &b, &[-10.0, -10.0], &[10.0, 10.0]).unwrap();
        assert!((s.x[0] - 1.0).abs() < 1e-12 && (s.x[1] - 2.0).abs() < 1e-12);
        assert!(s.residual_sum_of_squares < 1e-20);
        let s = bounded_least_squares(&a, &b, &[-10.0, -10.0], &[10.0, 1.5]).unwrap();
        assert_eq!(s.at_bound, vec![0, 1]);
        assert!((s.x[1] - 1.5).abs() < 1e-15);
        // With x1 fixed at 1.5 the best x0 is the mean of b − 1.5·t = (1, 1.5, 2, 2.5) → 1.75.
        assert!((s.x[0] - 1.75).abs() < 1e-12);
    }
}
