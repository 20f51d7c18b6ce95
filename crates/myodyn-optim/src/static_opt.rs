//! Static optimisation of one frame as a convex problem (clarabel): activations 0 ≤ a ≤ 1 and a
//! reserve moment per degree of freedom such that C·a + r = M, minimising a criterion plus
//! w_r·Σ r² (reserves heavily penalised, so they are used only where the muscles cannot make
//! the moment; a frame never fails for lack of strength).

use crate::OptimError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, PowerConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

#[derive(Debug, Clone, PartialEq)]
pub enum Criterion {
    /// Σ a² (OpenSim's Static Optimization with its default exponent 2).
    ActivationSquared,
    /// max a, as an epigraph t ≥ a_i, plus `tie_break`·Σ a² to choose among equal maxima.
    MinMaxActivation { tie_break: f64 },
    /// Σ (k_i·a_i)³ — with k_i the muscle's stress at full activation over a reference stress,
    /// Σ (σ_i/σ_ref)³ — each term an epigraph t_i ≥ (k_i a_i)³, i.e. (t_i, 1, k_i a_i) in the
    /// power cone K_pow(1/3).
    StressCubed { stress_per_activation: Vec<f64> },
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
    criterion: &Criterion,
    reserve_weight: f64,
) -> Result<FrameSolution, OptimError> {
    let dofs = target.len();
    let muscles = moment_per_activation.first().map(Vec::len).unwrap_or(0);
    // Extra variables after a (muscles) and r (dofs): one epigraph t (min–max) or one per muscle
    // (stress cubed).
    let extra = match criterion {
        Criterion::ActivationSquared => 0,
        Criterion::MinMaxActivation { .. } => 1,
        Criterion::StressCubed { .. } => muscles,
    };
    let n = muscles + dofs + extra;
    let activation_weight = match criterion {
        Criterion::ActivationSquared => 1.0,
        Criterion::MinMaxActivation { tie_break } => *tie_break,
        Criterion::StressCubed { .. } => 1e-8,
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
    q[muscles + dofs..].iter_mut().for_each(|v| *v = 1.0);
    // Rows: dof equalities; a ≤ 1; −a ≤ 0; then the criterion's own rows.
    let mut dense: Vec<Vec<f64>> = Vec::new();
    let mut b: Vec<f64> = Vec::new();
    for j in 0..dofs {
        let mut row = vec![0.0; n];
        row[..muscles].copy_from_slice(&moment_per_activation[j]);
        row[muscles + j] = 1.0;
        dense.push(row);
        b.push(target[j]);
    }
    for (sign, bound) in [(1.0, 1.0), (-1.0, 0.0)] {
        for i in 0..muscles {
            let mut row = vec![0.0; n];
            row[i] = sign;
            dense.push(row);
            b.push(bound);
        }
    }
    let mut cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(dofs), NonnegativeConeT(2 * muscles)];
    match criterion {
        Criterion::ActivationSquared => {}
        Criterion::MinMaxActivation { .. } => {
            for i in 0..muscles {
                let mut row = vec![0.0; n];
                row[i] = 1.0;
                row[n - 1] = -1.0;
                dense.push(row);
                b.push(0.0);
            }
            cones.push(NonnegativeConeT(muscles));
        }
        Criterion::StressCubed {
            stress_per_activation,
        } => {
            // s = b − A x = (t_i, 1, k_i a_i) ∈ K_pow(1/3).
            for i in 0..muscles {
                let t = muscles + dofs + i;
                let mut row = vec![0.0; n];
                row[t] = -1.0;
                dense.push(row);
                b.push(0.0);
                dense.push(vec![0.0; n]);
                b.push(1.0);
                let mut row = vec![0.0; n];
                row[i] = -stress_per_activation[i];
                dense.push(row);
                b.push(0.0);
                cones.push(PowerConeT(1.0 / 3.0));
            }
        }
    }
    let a = csc_from_dense(dense.len(), n, |r, c| dense[r][c]);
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
            &Criterion::ActivationSquared,
            1e6,
        )
        .unwrap();
        assert!((s.activations[0] - 0.4).abs() < 1e-6 && (s.activations[1] - 0.4).abs() < 1e-6);
        assert!(s.reserves[0].abs() < 1e-5);
        // 30 N·m is beyond both: they saturate and the reserve makes up 10 N·m.
        let s = solve_frame(
            &[vec![10.0, 10.0]],
            &[30.0],
            &Criterion::ActivationSquared,
            1e3,
        )
        .unwrap();
        assert!((s.activations[0] - 1.0).abs() < 1e-6);
        assert!((s.reserves[0] - 10.0).abs() < 1e-3);
        // Min-max: a strong and a weak muscle end at the same activation.
        let s = solve_frame(
            &[vec![20.0, 5.0]],
            &[10.0],
            &Criterion::MinMaxActivation { tie_break: 1e-6 },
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
