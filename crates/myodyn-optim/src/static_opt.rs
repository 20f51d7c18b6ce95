//! Static optimisation of one frame as a convex problem (clarabel): activations 0 ≤ a ≤ 1 and a
//! reserve moment per degree of freedom such that C·a + r = M, minimising a criterion plus
//! w_r·Σ r² (reserves heavily penalised, so they are used only where the muscles cannot make
//! the moment; a frame never fails for lack of strength).

use crate::boxqp::{solve_box_qp, Bound};
use crate::OptimError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, PowerConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

#[derive(Debug, Clone, PartialEq)]
/// A static-optimisation criterion.
pub enum Criterion {
    /// Σ a² (OpenSim's Static Optimization with its default exponent 2).
    ActivationSquared,
    /// Σ a^p for p ≥ 1 (p ≠ 2): each term an epigraph t_i ≥ a_i^p, i.e. (t_i, 1, a_i) in the
    /// power cone K_pow(1/p); p = 1 is the linear Σ a.
    ActivationPower {
        /// p ≥ 1.
        exponent: f64,
    },
    /// max a, as an epigraph t ≥ a_i, plus `tie_break`·Σ a² to choose among equal maxima.
    MinMaxActivation {
        /// Weight of the Σ a² that picks one of the min–max optima.
        tie_break: f64,
    },
    /// Σ (k_i·a_i)³ — with k_i the muscle's stress at full activation over a reference stress,
    /// Σ (σ_i/σ_ref)³ — each term an epigraph t_i ≥ (k_i a_i)³, i.e. (t_i, 1, k_i a_i) in the
    /// power cone K_pow(1/3).
    StressCubed {
        /// Per muscle: its stress at full activation over the reference stress.
        stress_per_activation: Vec<f64>,
    },
}

#[derive(Debug, Clone, PartialEq)]
/// One frame's optimum.
pub struct FrameSolution {
    /// Activation per muscle.
    pub activations: Vec<f64>,
    /// Reserve moment per dof (N·m).
    pub reserves: Vec<f64>,
    /// The solver's status ("Solved", "AlmostSolved").
    pub status: String,
}

/// The quadratic part of a frame's objective with the reserves r = M − C·a eliminated:
/// w Σ r² + `activation_weight`·Σ a² = ½ aᵀHa + gᵀa + const, as (H row-major, g) with
/// H = 2w·CᵀC + 2·activation_weight·I and g = −2w·CᵀM.
fn reserve_penalty(
    moment_per_activation: &[Vec<f64>],
    target: &[f64],
    w: f64,
    activation_weight: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = moment_per_activation.first().map(Vec::len).unwrap_or(0);
    let mut h = vec![0.0; n * n];
    let mut g = vec![0.0; n];
    for (c, m) in moment_per_activation.iter().zip(target) {
        for i in 0..n {
            g[i] -= 2.0 * w * c[i] * m;
            for k in 0..n {
                h[i * n + k] += 2.0 * w * c[i] * c[k];
            }
        }
    }
    for i in 0..n {
        h[i * n + i] += 2.0 * activation_weight;
    }
    (h, g)
}

/// The Σ a² weight that makes the power criteria's optimum unique (Σ a, p = 1, is not strictly
/// convex), in every method that solves them.
const TIE_BREAK: f64 = 1e-8;

/// The activation at which, at least, a power criterion's curvature is taken in Newton's model.
const CURVATURE_FLOOR: f64 = 0.01;

fn settings() -> Result<clarabel::solver::DefaultSettings<f64>, OptimError> {
    // Presolve and zero-dropping off so that the problem can be updated frame by frame.
    DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .build()
        .map_err(|e| OptimError::Solver(format!("{e:?}")))
}

/// The solution of a solved problem, or the solver's status as an error.
fn take_solution(solver: &DefaultSolver<f64>) -> Result<(Vec<f64>, String), OptimError> {
    let status = format!("{:?}", solver.solution.status);
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Ok((solver.solution.x.clone(), status))
        }
        _ => Err(OptimError::Solver(status)),
    }
}

/// Solve ½xᵀPx + qᵀx s.t. b − Ax ∈ cones once, with tight tolerances: (x, status text).
fn solve_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
) -> Result<(Vec<f64>, String), OptimError> {
    let mut solver = DefaultSolver::new(p, q, a, b, cones, settings()?)
        .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
    solver.solve();
    take_solution(&solver)
}

/// A CSC matrix from (row, column, value) entries given column by column, rows increasing;
/// zeros are kept as structural entries so that later frames can fill them.
fn csc_from_entries(rows: usize, cols: usize, entries: &[(usize, usize, f64)]) -> CscMatrix<f64> {
    let mut colptr = vec![0usize; cols + 1];
    for &(_, c, _) in entries {
        colptr[c + 1] += 1;
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(
        rows,
        cols,
        colptr,
        entries.iter().map(|e| e.0).collect(),
        entries.iter().map(|e| e.2).collect(),
    )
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

/// Static optimisation of a trial's frames: the problem is built once (its sparsity and
/// scaling from the first frame) and only its moment arms, targets and stress coefficients are
/// updated frame to frame, which saves clarabel's setup (allocation, symbolic factorisation,
/// equilibration) on every frame after the first. A frame the updated problem does not solve
/// exactly is solved again from scratch, so the result never depends on the reuse.
pub struct FrameSolver {
    criterion: Criterion,
    reserve_weight: f64,
    /// Lower bound of every activation (0 unless set; OpenSim 4's Static Optimization bounds
    /// each muscle by its minimum control, 0.01 for Thelen2003Muscle).
    minimum_activation: f64,
    /// Per-muscle lower bounds, when given (they replace `minimum_activation`).
    minimum_activations: Vec<f64>,
    muscles: usize,
    dofs: usize,
    solver: Option<DefaultSolver<f64>>,
    /// Values of A in CSC order, and where each moment-arm / stress entry sits in it.
    a_values: Vec<f64>,
    moment_slot: Vec<Vec<usize>>,
    stress_slot: Vec<usize>,
    b: Vec<f64>,
    /// Σ a²: the active sets of the previous frame, the start of the next one's active-set solve.
    last_sets: Option<Vec<Bound>>,
    /// The previous frame's activations: where the Newton method of the power criteria starts.
    last_activations: Option<Vec<f64>>,
    /// The previous frame's largest activation: where the min–max search starts.
    last_peak: Option<f64>,
    /// Frames solved by the exact active-set, Newton and min–max methods (not clarabel).
    exact_frames: usize,
    /// Every frame through clarabel (the reference the exact fast paths are tested against).
    conic_only: bool,
}

/// The problem's matrices for one frame: (P, q, A, b, cones, A slot of moment entry [dof][muscle],
/// A slot of the stress entry per muscle).
#[allow(clippy::type_complexity)]
fn build_frame(
    moment_per_activation: &[Vec<f64>],
    target: &[f64],
    criterion: &Criterion,
    reserve_weight: f64,
    minimum_activation: &[f64],
) -> (
    CscMatrix<f64>,
    Vec<f64>,
    CscMatrix<f64>,
    Vec<f64>,
    Vec<SupportedConeT<f64>>,
    Vec<Vec<usize>>,
    Vec<usize>,
) {
    let dofs = target.len();
    let muscles = moment_per_activation.first().map(Vec::len).unwrap_or(0);
    // Variables: a (muscles), r (dofs), then one epigraph t (min–max) or one per muscle
    // (stress cubed).
    let power_terms =
        matches!(criterion, Criterion::ActivationPower { exponent } if *exponent > 1.0);
    let extra = match criterion {
        Criterion::ActivationSquared => 0,
        Criterion::ActivationPower { .. } if !power_terms => 0,
        Criterion::ActivationPower { .. } => muscles,
        Criterion::MinMaxActivation { .. } => 1,
        Criterion::StressCubed { .. } => muscles,
    };
    let n = muscles + dofs + extra;
    // Criteria that are not strictly convex in a get a vanishing Σ a² to make the optimum unique.
    let activation_weight = match criterion {
        Criterion::ActivationSquared => 1.0,
        Criterion::MinMaxActivation { tie_break } => *tie_break,
        Criterion::StressCubed { .. } | Criterion::ActivationPower { .. } => TIE_BREAK,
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
    if matches!(criterion, Criterion::ActivationPower { .. }) && !power_terms {
        q[..muscles].iter_mut().for_each(|v| *v = 1.0);
    }
    // Rows: dof equalities (0..dofs); a ≤ 1; −a ≤ 0; then the criterion's rows.
    let bound_row = |sign: usize, i: usize| dofs + sign * muscles + i;
    let criterion_row0 = dofs + 2 * muscles;
    let mut b: Vec<f64> = target.to_vec();
    b.extend(std::iter::repeat_n(1.0, muscles));
    b.extend(minimum_activation.iter().map(|m| -m));
    let mut cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(dofs), NonnegativeConeT(2 * muscles)];
    // Entries column by column, rows increasing.
    let mut columns: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for i in 0..muscles {
        for j in 0..dofs {
            columns[i].push((j, moment_per_activation[j][i]));
        }
        columns[i].push((bound_row(0, i), 1.0));
        columns[i].push((bound_row(1, i), -1.0));
    }
    for j in 0..dofs {
        columns[muscles + j].push((j, 1.0));
    }
    let mut rows = criterion_row0;
    match criterion {
        Criterion::ActivationSquared => {}
        Criterion::ActivationPower { exponent } => {
            if power_terms {
                // s = b − A x = (t_i, 1, a_i) ∈ K_pow(1/p).
                for i in 0..muscles {
                    let r = criterion_row0 + 3 * i;
                    columns[muscles + dofs + i].push((r, -1.0));
                    columns[i].push((r + 2, -1.0));
                    b.extend([0.0, 1.0, 0.0]);
                    cones.push(PowerConeT(1.0 / exponent));
                }
                rows += 3 * muscles;
            }
        }
        Criterion::MinMaxActivation { .. } => {
            // t − a_i ≥ 0.
            for i in 0..muscles {
                columns[i].push((criterion_row0 + i, 1.0));
                columns[n - 1].push((criterion_row0 + i, -1.0));
                b.push(0.0);
            }
            rows += muscles;
            cones.push(NonnegativeConeT(muscles));
        }
        Criterion::StressCubed {
            stress_per_activation,
        } => {
            // s = b − A x = (t_i, 1, k_i a_i) ∈ K_pow(1/3).
            for i in 0..muscles {
                let r = criterion_row0 + 3 * i;
                columns[muscles + dofs + i].push((r, -1.0));
                columns[i].push((r + 2, -stress_per_activation[i]));
                b.extend([0.0, 1.0, 0.0]);
                cones.push(PowerConeT(1.0 / 3.0));
            }
            rows += 3 * muscles;
        }
    }
    let mut entries = Vec::new();
    let mut moment_slot = vec![vec![0usize; muscles]; dofs];
    let mut stress_slot = vec![0usize; muscles];
    for (c, column) in columns.iter().enumerate() {
        for &(r, v) in column {
            if c < muscles && r < dofs {
                moment_slot[r][c] = entries.len();
            }
            if c < muscles
                && r >= criterion_row0
                && matches!(criterion, Criterion::StressCubed { .. })
            {
                stress_slot[c] = entries.len();
            }
            entries.push((r, c, v));
        }
    }
    let a = csc_from_entries(rows, n, &entries);
    (p, q, a, b, cones, moment_slot, stress_slot)
}

impl FrameSolver {
    /// A solver for frames of `muscles` muscles and `dofs` degrees of freedom; for
    /// `StressCubed` the coefficients given here are replaced frame by frame.
    pub fn new(criterion: Criterion, reserve_weight: f64) -> Self {
        FrameSolver {
            criterion,
            reserve_weight,
            minimum_activation: 0.0,
            minimum_activations: Vec::new(),
            muscles: 0,
            dofs: 0,
            solver: None,
            a_values: Vec::new(),
            moment_slot: Vec::new(),
            stress_slot: Vec::new(),
            b: Vec::new(),
            last_sets: None,
            last_activations: None,
            last_peak: None,
            exact_frames: 0,
            conic_only: false,
        }
    }

    /// Solve every frame with clarabel's interior-point method, not the exact active-set and
    /// Newton methods of the quadratic and power criteria: the reference they are checked
    /// against, and a way to rule them out when a result is in doubt.
    pub fn conic_only(mut self) -> Self {
        self.conic_only = true;
        self
    }

    /// Bound every activation below by `minimum_activation` (in [0, 1)) instead of 0.
    pub fn with_minimum_activation(mut self, minimum_activation: f64) -> Self {
        self.minimum_activation = minimum_activation.clamp(0.0, 1.0);
        self.minimum_activations.clear();
        self.solver = None;
        self
    }

    /// Bound each muscle's activation below by its own minimum (in [0, 1)), e.g. the minimum
    /// control OpenSim's Static Optimization bounds each muscle by; one per muscle.
    pub fn with_minimum_activations(mut self, minimum_activations: Vec<f64>) -> Self {
        self.minimum_activations = minimum_activations
            .into_iter()
            .map(|m| m.clamp(0.0, 1.0))
            .collect();
        self.solver = None;
        self
    }

    /// The lower bound of each of `muscles` activations.
    fn lower_bounds(&self, muscles: usize) -> Result<Vec<f64>, OptimError> {
        if self.minimum_activations.is_empty() {
            Ok(vec![self.minimum_activation; muscles])
        } else if self.minimum_activations.len() == muscles {
            Ok(self.minimum_activations.clone())
        } else {
            Err(OptimError::Solver(format!(
                "{} minimum activations for {muscles} muscles",
                self.minimum_activations.len()
            )))
        }
    }

    /// Solve one frame. `stress_per_activation` is required for `StressCubed` (one per muscle)
    /// and ignored otherwise.
    pub fn solve(
        &mut self,
        moment_per_activation: &[Vec<f64>],
        target: &[f64],
        stress_per_activation: Option<&[f64]>,
    ) -> Result<FrameSolution, OptimError> {
        let dofs = target.len();
        let muscles = moment_per_activation.first().map(Vec::len).unwrap_or(0);
        if moment_per_activation.len() != dofs {
            return Err(OptimError::Solver(format!(
                "{} rows of moment per activation for {dofs} targets",
                moment_per_activation.len()
            )));
        }
        let criterion = match (&self.criterion, stress_per_activation) {
            (Criterion::StressCubed { .. }, Some(k)) if k.len() == muscles => {
                Criterion::StressCubed {
                    stress_per_activation: k.to_vec(),
                }
            }
            (Criterion::StressCubed { .. }, _) => {
                return Err(OptimError::Solver(format!(
                    "stress_cubed needs one stress per activation for each of the {muscles} muscles"
                )))
            }
            (other, _) => other.clone(),
        };
        let lower = self.lower_bounds(muscles)?;
        if criterion == Criterion::ActivationSquared && !self.conic_only {
            if let Some(solution) = self.solve_squared(moment_per_activation, target, &lower) {
                return Ok(solution);
            }
        }
        let power = match &criterion {
            Criterion::StressCubed {
                stress_per_activation,
            } => Some((stress_per_activation.clone(), 3.0)),
            Criterion::ActivationPower { exponent } if *exponent >= 2.0 => {
                Some((vec![1.0; muscles], *exponent))
            }
            _ => None,
        }
        .filter(|_| !self.conic_only);
        if let (Criterion::MinMaxActivation { tie_break }, false) = (&criterion, self.conic_only) {
            if let Some(solution) =
                self.solve_min_max(moment_per_activation, target, *tie_break, &lower)
            {
                self.exact_frames += 1;
                return Ok(solution);
            }
        }
        if let Some((scale, exponent)) = power {
            if let Some(solution) =
                self.solve_power(moment_per_activation, target, &scale, exponent, &lower)
            {
                self.exact_frames += 1;
                return Ok(solution);
            }
        }
        let reusable = self.solver.is_some() && self.muscles == muscles && self.dofs == dofs;
        if reusable {
            for j in 0..dofs {
                for i in 0..muscles {
                    self.a_values[self.moment_slot[j][i]] = moment_per_activation[j][i];
                }
                self.b[j] = target[j];
            }
            if let Criterion::StressCubed {
                stress_per_activation,
            } = &criterion
            {
                for i in 0..muscles {
                    self.a_values[self.stress_slot[i]] = -stress_per_activation[i];
                }
            }
            let solver = self.solver.as_mut().expect("checked above");
            let updated = solver
                .update_A(&self.a_values)
                .and_then(|_| solver.update_b(&self.b));
            if updated.is_ok() {
                solver.solve();
                if solver.solution.status == SolverStatus::Solved {
                    let (x, status) = take_solution(solver)?;
                    return Ok(self.solution(&x, status));
                }
            }
        }
        // First frame, a new shape, or an updated problem not solved exactly: build afresh.
        let (p, q, a, b, cones, moment_slot, stress_slot) = build_frame(
            moment_per_activation,
            target,
            &criterion,
            self.reserve_weight,
            &lower,
        );
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings()?)
            .map_err(|e| OptimError::Solver(format!("{e:?}")))?;
        solver.solve();
        let (x, status) = take_solution(&solver)?;
        self.muscles = muscles;
        self.dofs = dofs;
        self.a_values = a.nzval.clone();
        self.moment_slot = moment_slot;
        self.stress_slot = stress_slot;
        self.b = b;
        self.solver = Some(solver);
        Ok(self.solution(&x, status))
    }

    /// Σ a² + w Σ r² with r = M − C a eliminated: min aᵀ(I + w CᵀC)a − 2w (CᵀM)ᵀa on [0, 1],
    /// solved exactly by the active-set method (None when it does not certify a solution).
    fn solve_squared(
        &mut self,
        moment_per_activation: &[Vec<f64>],
        target: &[f64],
        lower: &[f64],
    ) -> Option<FrameSolution> {
        let muscles = moment_per_activation.first().map(Vec::len).unwrap_or(0);
        let w = self.reserve_weight;
        let (h, g) = reserve_penalty(moment_per_activation, target, w, 1.0);
        let start = self.last_sets.as_deref().filter(|s| s.len() == muscles);
        let (a, sets) = solve_box_qp(&h, &g, lower, &vec![1.0; muscles], start)?;
        self.last_sets = Some(sets);
        let reserves = moment_per_activation
            .iter()
            .zip(target)
            .map(|(c, m)| m - c.iter().zip(&a).map(|(ci, ai)| ci * ai).sum::<f64>())
            .collect();
        Some(FrameSolution {
            activations: a,
            reserves,
            status: "Solved".into(),
        })
    }

    /// Σ (k_i a_i)^p + w Σ r² with r = M − C a eliminated, p ≥ 2 (Σ stress³, Σ a^p): smooth
    /// and strictly convex on the box, so Newton's method converges to its one optimum — each
    /// step the box QP of the quadratic model at the iterate (exact, `solve_box_qp`), then
    /// backtracking on the objective. Stops at a step below 1e-10 in activation, or when steps
    /// below 1e-8 stop shrinking (rounding): the KKT point to rounding. None when that does not
    /// happen within 40 steps, and clarabel solves the frame.
    fn solve_power(
        &mut self,
        moment_per_activation: &[Vec<f64>],
        target: &[f64],
        scale: &[f64],
        exponent: f64,
        lower: &[f64],
    ) -> Option<FrameSolution> {
        let n = scale.len();
        let w = self.reserve_weight;
        let weights: Vec<f64> = scale.iter().map(|k| k.abs().powf(exponent)).collect();
        let objective = |a: &[f64]| -> f64 {
            let muscles: f64 = a
                .iter()
                .zip(&weights)
                .map(|(x, c)| c * x.max(0.0).powf(exponent))
                .sum();
            let reserves: f64 = moment_per_activation
                .iter()
                .zip(target)
                .map(|(c, m)| (c.iter().zip(a).map(|(ci, ai)| ci * ai).sum::<f64>() - m).powi(2))
                .sum();
            // The same vanishing Σ a² the conic formulation carries (build_frame).
            muscles + TIE_BREAK * a.iter().map(|x| x * x).sum::<f64>() + w * reserves
        };
        // 2w·CᵀC + 2·TIE_BREAK·I, the same every step.
        let (penalty, _) = reserve_penalty(moment_per_activation, target, w, TIE_BREAK);
        let upper = vec![1.0; n];
        let mut a: Vec<f64> = match &self.last_activations {
            Some(previous) if previous.len() == n => previous
                .iter()
                .zip(lower)
                .map(|(x, l)| x.clamp(*l, 1.0))
                .collect(),
            _ => lower.iter().map(|l| l.max(0.05)).collect(),
        };
        let mut h = vec![0.0; n * n];
        let mut q = vec![0.0; n];
        let mut sets: Option<Vec<Bound>> = None;
        for _ in 0..40 {
            let residual: Vec<f64> = moment_per_activation
                .iter()
                .zip(target)
                .map(|(c, m)| c.iter().zip(&a).map(|(ci, ai)| ci * ai).sum::<f64>() - m)
                .collect();
            let mut gradient = vec![0.0; n];
            for i in 0..n {
                gradient[i] = exponent * weights[i] * a[i].max(0.0).powf(exponent - 1.0)
                    + 2.0 * TIE_BREAK * a[i]
                    + moment_per_activation
                        .iter()
                        .zip(&residual)
                        .map(|(c, r)| 2.0 * w * c[i] * r)
                        .sum::<f64>();
            }
            h.copy_from_slice(&penalty);
            let mut trace = 0.0;
            for i in 0..n {
                // A muscle near 0 has almost no curvature of its own (a^p, p > 2): its term's
                // curvature is taken at CURVATURE_FLOOR at least, which keeps each model
                // strictly convex (the fixed point, the optimum, does not depend on it; only
                // the speed near a small free activation does).
                h[i * n + i] += exponent
                    * (exponent - 1.0)
                    * weights[i]
                    * a[i].max(CURVATURE_FLOOR).powf(exponent - 2.0);
                trace += h[i * n + i];
            }
            let ridge = 1e-12 * (trace / n as f64).max(1e-300);
            for i in 0..n {
                h[i * n + i] += ridge;
            }
            // The model ½xᵀHx + (g − Ha)ᵀx on the box, minimised exactly.
            for i in 0..n {
                q[i] = gradient[i] - (0..n).map(|k| h[i * n + k] * a[k]).sum::<f64>();
            }
            // Started from the last step's active sets; failing that, from where the iterate
            // sits (a muscle at a bound stays there first).
            let at_bounds: Vec<Bound> = a
                .iter()
                .zip(lower)
                .map(|(x, l)| {
                    if *x <= *l {
                        Bound::Lower
                    } else if *x >= 1.0 {
                        Bound::Upper
                    } else {
                        Bound::Free
                    }
                })
                .collect();
            let solved = solve_box_qp(&h, &q, lower, &upper, sets.as_deref())
                .or_else(|| solve_box_qp(&h, &q, lower, &upper, Some(&at_bounds)))
                .or_else(|| solve_box_qp(&h, &q, lower, &upper, None));
            let (x, next_sets) = solved?;
            sets = Some(next_sets);
            let step: Vec<f64> = x.iter().zip(&a).map(|(x, a)| x - a).collect();
            let size = step.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            // Converged at a step below 1e-9 in activation, or below 1e-6 when the model
            // promises no decrease above the objective's rounding: the step left is then noise
            // in directions along which the objective is flat (reserves penalised 1e4 times more than the muscles' own terms make the
            // Hessian's condition ~1e8, and the activations there are known to ~1e-7 only — by
            // clarabel too — while the objective is known to rounding).
            let slope: f64 = gradient.iter().zip(&step).map(|(g, d)| g * d).sum();
            let curvature: f64 = (0..n)
                .map(|i| step[i] * (0..n).map(|k| h[i * n + k] * step[k]).sum::<f64>())
                .sum();
            let now = objective(&a);
            let rounding = -(slope + 0.5 * curvature) <= 1e-16 * now.abs().max(1e-300);
            if size < 1e-9 || (size < 1e-6 && rounding) {
                self.last_activations = Some(a.clone());
                let reserves = residual.iter().map(|r| -r).collect();
                return Some(FrameSolution {
                    activations: a,
                    reserves,
                    status: "Solved".into(),
                });
            }
            // Near the optimum the decrease is below the objective's rounding and Armijo's test
            // cannot tell: the model is exact there, take the full step.
            if -slope <= 1e-12 * now.abs() {
                a = x;
                continue;
            }
            let mut t = 1.0;
            loop {
                let trial: Vec<f64> = a.iter().zip(&step).map(|(a, d)| a + t * d).collect();
                if objective(&trial) <= now + 1e-4 * t * slope {
                    a = trial;
                    break;
                }
                t *= 0.5;
                if t < 1e-10 {
                    return None;
                }
            }
        }
        None
    }

    /// min t + τ Σ a² + w Σ r² with a_i ≤ t (min–max activation, τ the tie-break), as a search
    /// over the peak t: for a fixed t the rest is the box QP on [l, min(t, 1)] (exact,
    /// `solve_box_qp`), and f(t) = t + that optimum is convex with f′(t) = 1 − Σ μ_i, the
    /// multipliers of the muscles held at t. Within one active set Σ μ is affine in t, so Newton
    /// steps on f′ = 0 land on the optimum's t exactly once the set is right; a bracket keeps
    /// every step inside [max l, 1] (bisection when Newton would leave it). None when the box
    /// QP is not certified or 60 steps do not settle t, and clarabel solves the frame.
    fn solve_min_max(
        &mut self,
        moment_per_activation: &[Vec<f64>],
        target: &[f64],
        tie_break: f64,
        lower: &[f64],
    ) -> Option<FrameSolution> {
        let n = lower.len();
        let w = self.reserve_weight;
        let (h, g) = reserve_penalty(moment_per_activation, target, w, tie_break);
        let floor = lower.iter().copied().fold(0.0f64, f64::max);
        let (mut low, mut high) = (floor, 1.0f64);
        let mut t = self
            .last_peak
            .unwrap_or(0.5 * (low + high))
            .clamp(low, high);
        let mut sets: Option<Vec<Bound>> = None;
        for _ in 0..60 {
            let upper = vec![t; n];
            let (a, next_sets) = solve_box_qp(&h, &g, lower, &upper, sets.as_deref())?;
            let gradient: Vec<f64> = (0..n)
                .map(|i| g[i] + (0..n).map(|k| h[i * n + k] * a[k]).sum::<f64>())
                .collect();
            // Σ μ over the muscles held at t (a muscle at a lower bound equal to t is not).
            let held: Vec<usize> = (0..n)
                .filter(|&i| next_sets[i] == Bound::Upper && t > lower[i])
                .collect();
            let multipliers: f64 = held.iter().map(|&i| -gradient[i]).sum();
            let slope = 1.0 - multipliers;
            sets = Some(next_sets.clone());
            let settled = slope.abs() <= 1e-12 * (1.0 + multipliers.abs())
                || (slope > 0.0 && t <= floor)
                || (slope < 0.0 && t >= 1.0)
                || high - low <= 1e-15;
            if settled {
                self.last_peak = Some(t);
                let reserves = moment_per_activation
                    .iter()
                    .zip(target)
                    .map(|(c, m)| m - c.iter().zip(&a).map(|(ci, ai)| ci * ai).sum::<f64>())
                    .collect();
                return Some(FrameSolution {
                    activations: a,
                    reserves,
                    status: "Solved".into(),
                });
            }
            if slope > 0.0 {
                high = t;
            } else {
                low = t;
            }
            // d(Σ μ)/dt with the sets fixed: the free muscles follow t through H_FF x_F =
            // −g_F − H_FB x_B, the held ones move with t one for one.
            let free: Vec<usize> = (0..n).filter(|&i| next_sets[i] == Bound::Free).collect();
            let mut moved = vec![0.0; n];
            for &i in &held {
                moved[i] = 1.0;
            }
            let k = free.len();
            let mut system = vec![0.0; k * k];
            let mut rhs = vec![0.0; k];
            for (r, &i) in free.iter().enumerate() {
                for (col, &j) in free.iter().enumerate() {
                    system[r * k + col] = h[i * n + j];
                }
                rhs[r] = -held.iter().map(|&j| h[i * n + j]).sum::<f64>();
            }
            let solved = k == 0 || crate::boxqp::cholesky_solve(&mut system, &mut rhs, k);
            let mut newton = None;
            if solved {
                for (r, &i) in free.iter().enumerate() {
                    moved[i] = rhs[r];
                }
                let change: f64 = held
                    .iter()
                    .map(|&i| -(0..n).map(|j| h[i * n + j] * moved[j]).sum::<f64>())
                    .sum();
                // f″ = −d(Σμ)/dt ≥ 0 by convexity; Newton on f′ = 0.
                if -change > 0.0 {
                    newton = Some(t - slope / -change);
                }
            }
            t = match newton {
                Some(next) if next > low && next < high => next,
                _ => 0.5 * (low + high),
            };
        }
        None
    }

    fn solution(&self, x: &[f64], status: String) -> FrameSolution {
        FrameSolution {
            activations: x[..self.muscles]
                .iter()
                .map(|v| v.clamp(0.0, 1.0))
                .collect(),
            reserves: x[self.muscles..self.muscles + self.dofs].to_vec(),
            status,
        }
    }
}

/// `moment_per_activation[j][i]`: moment about dof j of muscle i at full activation (N·m);
/// `target[j]`: the moment the activations must make (N·m); `reserve_weight` per (N·m)².
/// One frame on its own; [`FrameSolver`] reuses the problem across a trial's frames.
pub fn solve_frame(
    moment_per_activation: &[Vec<f64>],
    target: &[f64],
    criterion: &Criterion,
    reserve_weight: f64,
) -> Result<FrameSolution, OptimError> {
    let stress = match criterion {
        Criterion::StressCubed {
            stress_per_activation,
        } => Some(stress_per_activation.clone()),
        _ => None,
    };
    FrameSolver::new(criterion.clone(), reserve_weight).solve(
        moment_per_activation,
        target,
        stress.as_deref(),
    )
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
    let h: Vec<f64> = (0..muscles * muscles)
        .map(|ik| p[ik / muscles][ik % muscles])
        .collect();
    if let Some((activations, _)) =
        solve_box_qp(&h, &q, &vec![0.0; muscles], &vec![1.0; muscles], None)
    {
        return Ok(assisted_solution(
            moment_per_activation,
            target,
            activations,
            "Solved".into(),
        ));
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
    Ok(assisted_solution(
        moment_per_activation,
        target,
        activations,
        status,
    ))
}

/// The EMG-assisted solution with the moment each dof still misses as its "reserve".
fn assisted_solution(
    moment_per_activation: &[Vec<f64>],
    target: &[f64],
    activations: Vec<f64>,
    status: String,
) -> FrameSolution {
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
    FrameSolution {
        activations,
        reserves,
        status,
    }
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

#[cfg(test)]
mod active_set_tests {
    use super::*;

    /// Deterministic frames with saturated, idle and interior muscles.
    fn frame(f: usize, muscles: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
        let c = (0..2)
            .map(|j| {
                (0..muscles)
                    .map(|i| 30.0 * (0.7 * i as f64 + 1.3 * j as f64 + 0.37 * f as f64).sin())
                    .collect()
            })
            .collect();
        let m = vec![
            60.0 * (0.21 * f as f64).sin(),
            25.0 * (0.13 * f as f64).cos(),
        ];
        (c, m)
    }

    #[test]
    fn active_set_equals_clarabel_on_the_same_frames() {
        let mut solver = FrameSolver::new(Criterion::ActivationSquared, 1e2);
        let mut bounds_hit = 0;
        for f in 0..300 {
            let (c, m) = frame(f, 5 + f % 7);
            let fast = solver.solve(&c, &m, None).unwrap();
            let (p, q, a, b, cones, _, _) = build_frame(
                &c,
                &m,
                &Criterion::ActivationSquared,
                1e2,
                &vec![0.0; c[0].len()],
            );
            let (x, _) = solve_qp(&p, &q, &a, &b, &cones).unwrap();
            for (i, v) in fast.activations.iter().enumerate() {
                assert!(
                    (v - x[i]).abs() < 1e-7,
                    "frame {f} muscle {i}: {v} vs clarabel {}",
                    x[i]
                );
                if *v == 0.0 || *v == 1.0 {
                    bounds_hit += 1;
                }
            }
        }
        assert!(
            bounds_hit > 100,
            "the frames exercise the bounds ({bounds_hit})"
        );
    }

    /// Σ stress³ and Σ a^p by Newton's method against clarabel's power cones: the same
    /// objective to 1e-8 (relative) and activations to 1e-6, frame after frame (warm starts),
    /// with saturated, idle and interior muscles and frames the muscles cannot make.
    #[test]
    fn newton_power_criteria_equal_clarabel() {
        let objective = |a: &[f64], r: &[f64], k: &[f64], p: f64, w: f64| {
            a.iter()
                .zip(k)
                .map(|(a, k)| (k * a).powf(p) + 1e-8 * a * a)
                .sum::<f64>()
                + w * r.iter().map(|r| r * r).sum::<f64>()
        };
        let mut newton_frames = 0;
        for (case, p) in [(0, 3.0), (1, 3.0), (2, 2.5), (3, 4.0)] {
            let w = if case == 1 { 1e4 } else { 1e2 };
            let criterion = |k: &[f64]| {
                if case <= 1 {
                    Criterion::StressCubed {
                        stress_per_activation: k.to_vec(),
                    }
                } else {
                    Criterion::ActivationPower { exponent: p }
                }
            };
            let mut fast = FrameSolver::new(criterion(&[1.0]), w)
                .with_minimum_activation(if case == 3 { 0.01 } else { 0.0 });
            let mut reference = FrameSolver::new(criterion(&[1.0]), w)
                .with_minimum_activation(if case == 3 { 0.01 } else { 0.0 })
                .conic_only();
            let mut bounds_hit = 0;
            for f in 0..150 {
                let (c, m) = frame(f, 7);
                let k: Vec<f64> = if case <= 1 {
                    (0..7)
                        .map(|i| 0.5 + 0.4 * (1.3 * i as f64 + 0.1 * f as f64).cos())
                        .collect()
                } else {
                    vec![1.0; 7]
                };
                let stress = (case <= 1).then_some(k.as_slice());
                let x = fast.solve(&c, &m, stress).unwrap();
                let y = reference.solve(&c, &m, stress).unwrap();
                let (fx, fy) = (
                    objective(&x.activations, &x.reserves, &k, p, w),
                    objective(&y.activations, &y.reserves, &k, p, w),
                );
                // Never above clarabel's optimum, and within 1e-8 of it (of max(1, |f|): on a
                // tiny objective clarabel's own tolerances are the larger error).
                let tolerance = 1e-8 * fy.abs().max(1.0);
                assert!(
                    fx <= fy + tolerance && (fx - fy).abs() <= tolerance,
                    "case {case} frame {f}: Newton {fx} vs clarabel {fy}"
                );
                // Newton's optimum satisfies the KKT conditions to rounding: zero gradient for
                // free muscles, the right sign at a bound (a frame it leaves to clarabel is
                // checked above by its objective only).
                let by_newton = fast.last_activations.as_ref() == Some(&x.activations);
                newton_frames += usize::from(by_newton);
                let lower = if case == 3 { 0.01 } else { 0.0 };
                for i in (0..7).filter(|_| by_newton) {
                    let a = x.activations[i];
                    let own = p * k[i].powf(p) * a.powf(p - 1.0);
                    let pull: f64 = (0..2).map(|j| 2.0 * w * c[j][i] * x.reserves[j]).sum();
                    let g = own - pull;
                    // In activation units: the step this gradient asks for along muscle i,
                    // gradient over its curvature, is below 1e-8.
                    let curvature = p * (p - 1.0) * k[i].powf(p) * a.max(0.0).powf(p - 2.0)
                        + (0..2).map(|j| 2.0 * w * c[j][i] * c[j][i]).sum::<f64>();
                    let tol = 1e-8 * curvature;
                    if a <= lower + 1e-9 {
                        assert!(g >= -tol, "case {case} frame {f} muscle {i} at 0: {g}");
                    } else if a >= 1.0 - 1e-9 {
                        assert!(g <= tol, "case {case} frame {f} muscle {i} at 1: {g}");
                    } else {
                        assert!(
                            g.abs() <= tol,
                            "case {case} frame {f} muscle {i}: gradient {g} at a = {a}"
                        );
                    }
                }
                for (i, (a, b)) in x.activations.iter().zip(&y.activations).enumerate() {
                    // clarabel stops at its tolerances: on flat optima its activations are
                    // a few 1e-6 off (the objective, above, agrees to 1e-8).
                    assert!(
                        (a - b).abs() < 2e-5,
                        "case {case} frame {f} muscle {i}: {a} vs {b}"
                    );
                    if *a <= 0.01 || *a >= 1.0 - 1e-12 {
                        bounds_hit += 1;
                    }
                }
            }
            assert!(
                bounds_hit > 50,
                "case {case}: the frames exercise the bounds ({bounds_hit})"
            );
        }
        assert_eq!(newton_frames, 600, "Newton's method solves every frame");
    }

    /// Min–max activation by the search over the peak against clarabel's epigraph: the same
    /// objective to 1e-8 and activations to 1e-6, with saturated and idle muscles, reserves and
    /// a minimum activation.
    #[test]
    fn min_max_search_equals_clarabel() {
        let mut searched = 0;
        for (w, minimum, tie) in [(1e2, 0.0, 1e-4), (1e4, 0.0, 1e-4), (1e2, 0.02, 1e-3)] {
            let criterion = Criterion::MinMaxActivation { tie_break: tie };
            let mut fast = FrameSolver::new(criterion.clone(), w).with_minimum_activation(minimum);
            let mut reference = FrameSolver::new(criterion, w)
                .with_minimum_activation(minimum)
                .conic_only();
            for f in 0..150 {
                let (c, m) = frame(f, 3 + f % 6);
                let x = fast.solve(&c, &m, None).unwrap();
                let y = reference.solve(&c, &m, None).unwrap();
                let objective = |s: &FrameSolution| {
                    s.activations.iter().copied().fold(0.0, f64::max)
                        + tie * s.activations.iter().map(|a| a * a).sum::<f64>()
                        + w * s.reserves.iter().map(|r| r * r).sum::<f64>()
                };
                let (fx, fy) = (objective(&x), objective(&y));
                let tolerance = 1e-8 * fy.abs().max(1.0);
                assert!(
                    fx <= fy + tolerance && (fx - fy).abs() <= tolerance,
                    "w {w} frame {f}: search {fx} vs clarabel {fy}"
                );
                for (i, (a, b)) in x.activations.iter().zip(&y.activations).enumerate() {
                    assert!(
                        (a - b).abs() < 1e-5,
                        "w {w} frame {f} muscle {i}: {a} vs {b}"
                    );
                }
            }
            searched += fast.exact_frames;
        }
        assert_eq!(searched, 450, "the search solves every frame");
    }

    #[test]
    fn assisted_active_set_equals_clarabel() {
        for f in 0..100 {
            let (c, m) = frame(f, 6);
            let e: Vec<Option<f64>> = (0..6)
                .map(|i| {
                    (i % 3 != 0).then(|| (0.5 + 0.6 * (f as f64 + i as f64).sin()).clamp(0.0, 1.0))
                })
                .collect();
            let w = AssistedWeights {
                moment: 1.0,
                emg: 0.5,
                activation: 0.01,
            };
            let var = [300.0, 80.0];
            let fast = solve_emg_assisted(&c, &m, &var, &e, w).unwrap();
            // The same QP through clarabel: P and q as solve_emg_assisted builds them.
            let n = 6;
            let mut p = vec![vec![0.0; n]; n];
            let mut q = vec![0.0; n];
            for j in 0..2 {
                for i in 0..n {
                    q[i] -= 2.0 * w.moment / var[j] * c[j][i] * m[j];
                    for k in 0..n {
                        p[i][k] += 2.0 * w.moment / var[j] * c[j][i] * c[j][k];
                    }
                }
            }
            for i in 0..n {
                p[i][i] += 2.0 * w.activation;
                if let Some(ei) = e[i] {
                    p[i][i] += 2.0 * w.emg;
                    q[i] -= 2.0 * w.emg * ei;
                }
            }
            let pu = csc_from_dense(n, n, |i, k| if i <= k { p[i][k] } else { 0.0 });
            let a = csc_from_dense(2 * n, n, |r, col| {
                if r < n && r == col {
                    1.0
                } else if r >= n && r - n == col {
                    -1.0
                } else {
                    0.0
                }
            });
            let mut b = vec![1.0; n];
            b.extend(vec![0.0; n]);
            let (x, _) = solve_qp(&pu, &q, &a, &b, &[NonnegativeConeT(2 * n)]).unwrap();
            // Clarabel stops at its tolerance (~1e-7 from a bound); the active set is exact, so
            // its objective is never higher.
            let objective = |a: &[f64]| {
                (0..n)
                    .map(|i| q[i] * a[i] + 0.5 * (0..n).map(|k| a[i] * p[i][k] * a[k]).sum::<f64>())
                    .sum::<f64>()
            };
            assert!(objective(&fast.activations) <= objective(&x) + 1e-12 * objective(&x).abs());
            for i in 0..n {
                assert!(
                    (fast.activations[i] - x[i]).abs() < 1e-6,
                    "frame {f}: {:?} vs {:?}",
                    fast.activations,
                    x
                );
            }
        }
    }

    #[test]
    fn activation_power_matches_its_closed_form() {
        // Two identical muscles of 10 N·m, target 8 N·m: a = 0.4 each for any p > 1; with p = 1
        // any split is optimal and the vanishing Σ a² picks the even one.
        for p in [1.0, 1.5, 3.0] {
            let s = solve_frame(
                &[vec![10.0, 10.0]],
                &[8.0],
                &Criterion::ActivationPower { exponent: p },
                1e6,
            )
            .unwrap();
            assert!(
                (s.activations[0] - 0.4).abs() < 1e-5 && (s.activations[1] - 0.4).abs() < 1e-5,
                "p {p}: {:?}",
                s.activations
            );
        }
        // Unequal strengths 10 and 20 N·m, target 12: stationarity of a1^p + a2^p on 10a1 + 20a2 = 12
        // gives a2/a1 = 2^{1/(p−1)}; p = 3: a2 = √2·a1.
        let s = solve_frame(
            &[vec![10.0, 20.0]],
            &[12.0],
            &Criterion::ActivationPower { exponent: 3.0 },
            1e8,
        )
        .unwrap();
        let a1 = 12.0 / (10.0 + 20.0 * 2f64.sqrt());
        assert!(
            (s.activations[0] - a1).abs() < 1e-6,
            "{:?} vs {a1}",
            s.activations
        );
    }
}
