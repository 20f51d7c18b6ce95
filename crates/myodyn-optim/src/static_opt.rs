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

/// Solve ½xᵀPx + qᵀx s.t. b − Ax ∈ cones with tight tolerances: (x, status text).
fn solve_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<(Vec<f64>, String), OptimError> {
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
    let mut solver = DefaultSolver::new(p, q, a, b, cones, settings)
        .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
    solver.solve();
    let status = format!("{:?}", solver.solution.status);
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Ok((solver.solution.x.clone(), status))
        }
        _ => Err(OptimError::Solver(status)),
    }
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
    let (x, status) = solve_qp(&p, &q, &a, &b, &cones)?;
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

/// Weights of the EMG-assisted objective.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssistedWeights {
    /// w_M on Σ_j (M_j − M_ID,j)²/var(M_ID,j).
    pub moment: f64,
    /// w_E on Σ (a − a_EMG)² over muscles with EMG.
    pub emg: f64,
    /// w_A on Σ a².
    pub activation: f64,
}

/// EMG-assisted optimisation of one frame (CEINMS's hybrid mode made convex):
/// min w_M·Σ_j (C_j·a − T_j)²/var_j + w_E·Σ_{i with EMG} (a_i − e_i)² + w_A·Σ a², 0 ≤ a ≤ 1.
/// `emg_activation[i]` is None for a muscle without EMG (no tracking term).
pub fn solve_emg_assisted(
    moment_per_activation: &[Vec<f64>],
    target: &[f64],
    variances: &[f64],
    emg_activation: &[Option<f64>],
    weights: AssistedWeights,
) -> Result<FrameSolution, OptimError> {
    let muscles = emg_activation.len();
    let mut p = vec![vec![0.0; muscles]; muscles];
    let mut q = vec![0.0; muscles];
    for (j, c) in moment_per_activation.iter().enumerate() {
        let w = weights.moment / variances[j];
        for i in 0..muscles {
            q[i] -= 2.0 * w * c[i] * target[j];
            for k in 0..muscles {
                p[i][k] += 2.0 * w * c[i] * c[k];
            }
        }
    }
    for i in 0..muscles {
        p[i][i] += 2.0 * weights.activation;
        if let Some(e) = emg_activation[i] {
            p[i][i] += 2.0 * weights.emg;
            q[i] -= 2.0 * weights.emg * e;
        }
    }
    let p_upper = {
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for k in 0..muscles {
            for i in 0..=k {
                rowval.push(i);
                nzval.push(p[i][k]);
            }
            colptr.push(rowval.len());
        }
        CscMatrix::new(muscles, muscles, colptr, rowval, nzval)
    };
    let a = csc_from_dense(2 * muscles, muscles, |r, c| {
        if r < muscles {
            if c == r {
                1.0
            } else {
                0.0
            }
        } else if c == r - muscles {
            -1.0
        } else {
            0.0
        }
    });
    let mut b = vec![1.0; muscles];
    b.extend(std::iter::repeat_n(0.0, muscles));
    let cones = [NonnegativeConeT(2 * muscles)];
    let (x, status) = solve_qp(&p_upper, &q, &a, &b, &cones)?;
    let activations: Vec<f64> = x.iter().map(|v| v.clamp(0.0, 1.0)).collect();
    let reserves = moment_per_activation
        .iter()
        .zip(target)
        .map(|(c, t)| {
            t - c
                .iter()
                .zip(&activations)
                .map(|(ci, ai)| ci * ai)
                .sum::<f64>()
        })
        .collect();
    Ok(FrameSolution {
        activations,
        reserves,
        status,
    })
}

#[cfg(test)]
mod assisted_tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    #[test]
    fn interior_solution_is_the_normal_equations_solution() {
        // Two dofs, three muscles (one without EMG); weights chosen so no bound is active.
        let c = vec![vec![10.0, 4.0, -3.0], vec![2.0, 6.0, 5.0]];
        let t = [5.0, 4.0];
        let var = [2.0, 3.0];
        let e = [Some(0.3), None, Some(0.4)];
        let w = AssistedWeights {
            moment: 1.0,
            emg: 2.0,
            activation: 0.1,
        };
        let s = solve_emg_assisted(&c, &t, &var, &e, w).unwrap();
        // Independent: the gradient vanishes, (Σ w_M/var CᵀC + w_E D + w_A I) a = Σ w_M/var Cᵀ T + w_E e.
        let mut h = DMatrix::<f64>::zeros(3, 3);
        let mut g = DVector::<f64>::zeros(3);
        for j in 0..2 {
            let cj = DVector::from_column_slice(&c[j]);
            h += (&cj * cj.transpose()) * (w.moment / var[j]);
            g += &cj * (w.moment * t[j] / var[j]);
        }
        for i in 0..3 {
            h[(i, i)] += w.activation;
            if let Some(ei) = e[i] {
                h[(i, i)] += w.emg;
                g[i] += w.emg * ei;
            }
        }
        let exact = h.lu().solve(&g).unwrap();
        for i in 0..3 {
            assert!(exact[i] > 0.0 && exact[i] < 1.0);
            assert!(
                (s.activations[i] - exact[i]).abs() < 1e-7,
                "{} vs {}",
                s.activations[i],
                exact[i]
            );
        }
    }
}
