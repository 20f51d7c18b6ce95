//! # myodyn-optim — calibration and optimisation
//!
//! Stage of the myodyn flow that tunes a subject so that its joint moments match inverse
//! dynamics. The pieces are generic over the model (the pipeline supplies the model):
//!
//! - [`lsq::bounded_least_squares`]: min ‖A x − b‖² subject to l ≤ x ≤ u, solved as a convex QP
//!   with clarabel and then polished on its active set, so the answer is exact to rounding. With
//!   a rigid tendon the moments are linear in the strength gains, so the best gains for fixed
//!   other parameters are this problem. [`lsq::bounded_least_squares_normal`] solves it from
//!   the normal equations alone by the exact active-set method of [`boxqp`] (calibration's
//!   path, with the former as its fallback).
//! - [`de::minimize`]: differential evolution (rand/1/bin) for the nonlinear parameters, each
//!   generation evaluated in parallel with rayon, deterministic for a seed whatever the number
//!   of threads.
//! - [`nelder_mead::minimize`]: a bounded Nelder–Mead simplex, in rounds of fresh simplices,
//!   that polishes differential evolution's best point.
//! - [`quasi_newton::minimize`]: projected BFGS in a box with forward-difference gradients,
//!   the calibration's polish where the simplex converges slowly.
//! - [`anneal::minimize`]: simulated annealing over all parameters at once, the CEINMS-style
//!   baseline of the benchmark.
//! - [`static_opt::solve_frame`]: static optimisation of one frame (Σ a² or min–max
//!   activation) under the moment constraint with penalised reserves.
//! - [`identify`]: what the data cannot tell apart — condition number, Gauss–Newton covariance,
//!   correlations and multiple correlations, AIC and BIC, and standard errors robust to
//!   residuals correlated in time (Newey–West) for the confidence intervals.
//!
//! ```
//! use myodyn_optim::lsq::bounded_least_squares;
//! use nalgebra::{DMatrix, DVector};
//! // min ‖A x − b‖² with 0 ≤ x ≤ 1: the unconstrained optimum (2, 0.5) is clipped to (1, 0.5).
//! let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]);
//! let b = DVector::from_vec(vec![2.0, 0.5]);
//! let s = bounded_least_squares(&a, &b, &[0.0, 0.0], &[1.0, 1.0])?;
//! assert!((s.x[0] - 1.0).abs() < 1e-9 && (s.x[1] - 0.5).abs() < 1e-9);
//! # Ok::<(), myodyn_optim::OptimError>(())
//! ```

// Numerical kernels index several arrays by one counter; iterators would hide that.
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

pub mod anneal;
pub mod boxqp;
pub mod de;
pub mod identify;
pub mod lsq;
pub mod nelder_mead;
pub mod quasi_newton;
pub mod static_opt;

/// What a minimiser of [`nelder_mead`] or [`anneal`] returns: the best point, its value and
/// the evaluations spent.
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    /// The best point.
    pub best: Vec<f64>,
    /// Its value.
    pub value: f64,
    /// Evaluations made.
    pub evaluations: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
/// Why a solver gave no answer.
pub enum OptimError {
    #[error("{0}")]
    /// The problem is malformed.
    Problem(String),
    #[error("the convex solver did not converge: {0}")]
    /// The solver failed or did not converge.
    Solver(String),
}

/// A small deterministic generator (xorshift64*) so results never depend on a crate version.
#[derive(Debug, Clone)]
pub struct Random(u64);

impl Random {
    /// A generator from a seed (the same seed, the same sequence).
    pub fn new(seed: u64) -> Random {
        Random(seed.wrapping_mul(0x9E3779B97F4A7C15) ^ 0xD1B54A32D192ED03 | 1)
    }
    /// Uniform in (0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// A uniform integer in [0, n).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}
