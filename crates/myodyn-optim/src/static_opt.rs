//! Static optimisation of one frame as a convex problem (clarabel): activations 0 ≤ a ≤ 1 and a
//! reserve moment per degree of freedom such that C·a + r = M, minimising a criterion plus
//! w_r·Σ r² (reserves heavily penalised, so they are used only where the muscles cannot make
//! the moment; a frame never fails for lack of strength).

use crate::OptimError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Criterion {
    /// Σ a² (OpenSim's Static Optimization with its default exponent 2).
    ActivationSquared,
    /// max a, as an epigraph t ≥ a_i, plus `tie_break`·Σ a² to choose among equal maxima.
    MinMaxActivation { tie_break: f64 },
}

#[derive(Debug, Clone, PartialEq)]
pub struct FrameSolution {
    pub activations: Vec<f64>,
    /// Reserve moment per dof (N·m).
    pub reserves: Vec<f64>,
    pub status: String,
}

fn csc_from_dense(rows: usize, cols: usize, at: impl Fn(usize, usize) -> f64) -> CscMatrix<f64> {
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..cols {
        for i in 0..rows {
            let v = at(i, j);
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// `moment_per_activation[j][i]`: moment about dof j of muscle i at full activation (N·m);
/// `target[j]`: the moment the activations must make (N·m); `reserve_weight` per (N·m)².
pub fn solve_frame(
    moment_per_activation: &[Vec<f64>],
    target: &[f64],
    criterion: Criterion,
    reserve_weight: f64,
) -> Result<FrameSolution, OptimError> {
    let dofs = target.len();
    let muscles = moment_per_activation.first().map(Vec::len).unwrap_or(0);
    let epigraph = matches!(criterion, Criterion::MinMaxActivation { .. });
    let n = muscles + dofs + usize::from(epigraph);
    let activation_weight = match criterion {
        Criterion::ActivationSquared => 1.0,
        Criterion::MinMaxActivation { tie_break } => tie_break,
    };
    // ½ xᵀ P x + qᵀ x with P diagonal.
    let p = csc_from_dense(n, n, |i, j| {
        if i != j {
            0.0
        } else if i < muscles {
            2.0 * activation_weight
        } else if i < muscles + dofs {
            2.0 * reserve_weight
        } else {
            0.0
        }
    });
    let mut q = vec![0.0; n];
    if epigraph {
        q[n - 1] = 1.0;
    }
    // Rows: dofs equalities, then a ≤ 1, −a ≤ 0, then a − t ≤ 0 for the epigraph.
    let rows = dofs + 2 * muscles + if epigraph { muscles } else { 0 };
    let a = csc_from_dense(rows, n, |r, c| {
        if r < dofs {
            if c < muscles {
                moment_per_activation[r][c]
            } else if c == muscles + r {
                1.0
            } else {
                0.0
            }
        } else if r < dofs + muscles {
            if c == r - dofs {
                1.0
            } else {
                0.0
            }
        } else if r < dofs + 2 * muscles {
            if c == r - dofs - muscles {
                -1.0
            } else {
                0.0
            }
        } else {
            let i = r - dofs - 2 * muscles;
            if c == i {
                1.0
            } else if c == n - 1 {
                -1.0
            } else {
                0.0
            }
        }
    });
    let mut b = Vec::with_capacity(rows);
    b.extend_from_slice(target);
    b.extend(std::iter::repeat_n(1.0, muscles));
    b.extend(std::iter::repeat_n(0.0, muscles));
    if epigraph {
        b.extend(std::iter::repeat_n(0.0, muscles));
    }
    let cones = [ZeroConeT(dofs), NonnegativeConeT(rows - dofs)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings)
        .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
    solver.solve();
    let status = format!("{:?}", solver.solution.status);
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        _ => return Err(OptimError::Solver(status)),
    }
    let x = &solver.solution.x;
    Ok(FrameSolution {
        activations: x[..muscles].iter().map(|v| v.clamp(0.0, 1.0)).collect(),
        reserves: x[muscles..muscles + dofs].to_vec(),
        status,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_equal_muscles_share_the_moment_and_reserves_cover_the_rest() {
        // Two muscles of 10 N·m each at full activation: 8 N·m is 0.4 + 0.4.
        let s = solve_frame(
            &[vec![10.0, 10.0]],
            &[8.0],
            Criterion::ActivationSquared,
            1e6,
        )
        .unwrap();
        assert!((s.activations[0] - 0.4).abs() < 1e-6 && (s.activations[1] - 0.4).abs() < 1e-6);
        assert!(s.reserves[0].abs() < 1e-5);
        // 30 N·m is beyond both: they saturate and the reserve makes up 10 N·m.
        let s = solve_frame(
            &[vec![10.0, 10.0]],
            &[30.0],
            Criterion::ActivationSquared,
            1e3,
        )
        .unwrap();
        assert!((s.activations[0] - 1.0).abs() < 1e-6);
        assert!((s.reserves[0] - 10.0).abs() < 1e-3);
        // Min-max: a strong and a weak muscle end at the same activation.
        let s = solve_frame(
            &[vec![20.0, 5.0]],
            &[10.0],
            Criterion::MinMaxActivation { tie_break: 1e-6 },
            1e6,
        )
        .unwrap();
        assert!(
            (s.activations[0] - 0.4).abs() < 1e-4 && (s.activations[1] - 0.4).abs() < 1e-4,
            "{:?}",
            s.activations
        );
    }
}
