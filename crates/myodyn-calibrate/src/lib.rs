//! # myodyn-calibrate — the calibration stage
//!
//! Tunes a subject so that its EMG-driven joint moments match inverse dynamics over the
//! calibration trials: every muscle's strength gain, solved exactly (bounded least squares) for
//! each candidate of the nonlinear parameters (activation shape, delay, time constants, fibre
//! and tendon length scales, maximum contraction velocity), which differential evolution and a
//! Nelder–Mead polish search. Then reports what the data determine: standard errors robust to
//! residuals correlated in time (Newey–West), correlations and multiple correlations between
//! the estimates, and a flag per estimate that should not be read as the truth.
//!
//! It knows nothing of files: trials come in as [`CalibrationTrial`]s (geometry, inverse
//! dynamics and excitations already prepared), the outcome is a typed [`Calibration`].
//! Method and results: docs/calibration.md.
//!
//! ```
//! use myodyn_calibrate::CalibrationSettings;
//! let settings = CalibrationSettings::default();
//! assert_eq!(settings.strength_gain_bounds, [0.5, 2.5]);
//! assert_eq!(settings.generations, 30);
//! ```
#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

pub mod crossval;
pub mod parameters;
pub mod problem;
pub mod reuse;
pub mod search;

pub use crossval::{cross_validate, CrossValidation, HeldOutFit};
pub use parameters::{GainLayout, Kind, Variable};
pub use problem::{CalibrationTrial, Problem};

use myodyn_activation::ActivationError;
use myodyn_model::{Subject, TrialData};
use myodyn_muscle::MuscleError;
use myodyn_optim::identify::{autocorrelation_robust, identifiability};
use myodyn_optim::OptimError;
use nalgebra::{DMatrix, DVector};
use problem::{interpolation_weights, unbroken_runs};
use std::time::Instant;

/// Why a calibration could not be done.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    /// A candidate's activation parameters are invalid for a muscle.
    #[error("muscle '{muscle}': {source}")]
    Activation {
        /// The muscle.
        muscle: String,
        /// What the activation model said.
        #[source]
        source: ActivationError,
    },
    /// A candidate's muscle parameters are invalid.
    #[error("{source}")]
    Muscle {
        /// The muscle.
        muscle: String,
        /// What the muscle model said.
        #[source]
        source: MuscleError,
    },
    /// A parameter was set on a muscle whose model does not have it.
    #[error("{parameter} does not apply to muscle '{muscle}'")]
    NotApplicable {
        /// The parameter's label.
        parameter: String,
        /// The muscle.
        muscle: String,
    },
    /// A muscle's strength gain is tied by two `strength_gain` variables.
    #[error("muscle '{muscle}' is in two strength-gain ties: {first} and {second}")]
    TiedTwice {
        /// The muscle.
        muscle: String,
        /// The first tie's label.
        first: String,
        /// The second tie's label.
        second: String,
    },
    /// The gains' least-squares solver failed.
    #[error("the strength-gain solver failed: {0}")]
    Solver(#[source] OptimError),
    /// A calibration trial cannot be fitted.
    #[error("trial '{trial}': {message}")]
    Trial {
        /// The trial.
        trial: String,
        /// What is wrong with it.
        message: String,
    },
}

/// How a calibration searches and what it reports: `[calibration]` in a run configuration
/// (docs/calibration.md). Each field's default is the value [`Default`] gives.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationSettings {
    /// Absolute bounds of every strength gain (default [0.5, 2.5]).
    pub strength_gain_bounds: [f64; 2],
    /// Normalised fibre lengths outside this range are penalised (default [0.5, 1.5]).
    pub fiber_length_range: [f64; 2],
    /// Weight of the fibre-length penalty, the mean squared excess per muscle and trial
    /// (default 100).
    pub fiber_length_penalty: f64,
    /// Weight of the prior pulling every parameter to its initial value (default 0: none).
    pub prior_weight: f64,
    /// Seed of differential evolution (default 1).
    pub seed: u64,
    /// Differential-evolution population (default None: 15 per nonlinear parameter, at least
    /// 10).
    pub population: Option<usize>,
    /// Differential-evolution generations (default 30).
    pub generations: usize,
    /// Estimates correlated beyond this are reported as not identifiable apart (default 0.95).
    pub correlation_threshold: f64,
    /// An estimate whose 95 % confidence half-width exceeds this fraction of its value is
    /// reported as poorly determined (default 0.1).
    pub relative_ci_threshold: f64,
    /// Polish differential evolution's best point with a bounded Nelder–Mead search (default
    /// true).
    pub polish: bool,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            strength_gain_bounds: [0.5, 2.5],
            fiber_length_range: [0.5, 1.5],
            fiber_length_penalty: 100.0,
            prior_weight: 0.0,
            seed: 1,
            population: None,
            generations: 30,
            correlation_threshold: 0.95,
            relative_ci_threshold: 0.1,
            polish: true,
        }
    }
}

/// 1/√(N·var(M)) of a dof's inverse-dynamics moments `m` over the frames kept: the weight that
/// makes its squared errors a mean over the variance; None for a constant moment.
pub(crate) fn moment_weight(m: &[f64]) -> Option<f64> {
    let mean = m.iter().sum::<f64>() / m.len() as f64;
    let variance = m.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m.len() as f64;
    (variance > 0.0).then(|| 1.0 / (m.len() as f64 * variance).sqrt())
}

impl CalibrationTrial {
    /// A calibration trial from its data on the kinematics clock and every muscle's
    /// excitation on the EMG clock (`emg_time`, `rate` Hz; subject order). `keep` marks the
    /// frames the objective uses (false inside cycles flagged as implausible); `cycles` is
    /// (cycles, flagged) for the report.
    ///
    /// Each dof of each trial weighs its mean squared error over the variance of its
    /// inverse-dynamics moment, so a trial's length and a dof's scale do not decide its say.
    pub fn new(
        name: &str,
        data: TrialData,
        excitation: Vec<Vec<f64>>,
        emg_time: &[f64],
        rate: f64,
        keep: &[bool],
        cycles: Option<(usize, usize)>,
    ) -> Result<CalibrationTrial, CalibrateError> {
        let trial_error = |message: String| CalibrateError::Trial {
            trial: name.to_string(),
            message,
        };
        let kept_frames: Vec<usize> = (0..keep.len()).filter(|&f| keep[f]).collect();
        if kept_frames.is_empty() {
            return Err(trial_error(
                "every frame lies in a flagged cycle; nothing is left to calibrate on".into(),
            ));
        }
        let weights: Vec<f64> = data
            .inverse_dynamics
            .iter()
            .zip(&data.dofs)
            .map(|(m, dof)| {
                let m: Vec<f64> = kept_frames.iter().map(|&f| m[f]).collect();
                moment_weight(&m).ok_or_else(|| {
                    trial_error(format!(
                        "the inverse-dynamics moment of {dof} is constant; it cannot be fitted"
                    ))
                })
            })
            .collect::<Result<_, _>>()?;
        let weighted_arms = weights
            .iter()
            .enumerate()
            .map(|(j, w)| {
                data.moment_arms[j]
                    .iter()
                    .map(|arm| kept_frames.iter().map(|&f| w * arm[f]).collect())
                    .collect()
            })
            .collect();
        let weighted_moments = weights
            .iter()
            .enumerate()
            .map(|(j, w)| {
                kept_frames
                    .iter()
                    .map(|&f| w * data.inverse_dynamics[j][f])
                    .collect()
            })
            .collect();
        Ok(CalibrationTrial {
            name: name.to_string(),
            emg_to_frames: interpolation_weights(emg_time, &data.times),
            inputs: data,
            excitation,
            rate,
            weights,
            kept_frames,
            weighted_arms,
            weighted_moments,
            cycles,
        })
    }
}

/// One calibrated number: a muscle's strength gain or a nonlinear parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// "strength_gain MUSCLE", or the parameter's label.
    pub parameter: String,
    /// Its value in the subject as given (clamped into its bounds).
    pub initial: f64,
    /// Its calibrated value.
    pub calibrated: f64,
    /// Its lower bound.
    pub lower: f64,
    /// Its upper bound.
    pub upper: f64,
    /// It ended on a bound.
    pub at_bound: bool,
    /// Standard error robust to residuals correlated in time (Newey–West).
    pub standard_error: f64,
    /// The standard error if the residuals were independent, s²(JᵀJ)⁻¹.
    pub standard_error_if_independent: f64,
    /// How well the other estimates together stand in for it (0: not at all, 1: exactly).
    pub multiple_correlation: f64,
    /// Its 95 % confidence interval is wider than `relative_ci_threshold` of its value.
    pub poorly_determined: bool,
    /// Why it should not be read as the truth: "at bound", "not identifiable",
    /// "poorly determined".
    pub flags: Vec<&'static str>,
    /// 1.96 × the robust standard error.
    pub ci95_half_width: f64,
}

/// Something about a calibration's estimates that a user should know before reading them.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// Two estimates cannot be told apart by these data.
    CorrelatedPair {
        /// One estimate.
        a: String,
        /// The other.
        b: String,
        /// Their correlation.
        correlation: f64,
    },
    /// An estimate in no correlated pair is determined only together with several others.
    SharesTheWork {
        /// The estimate.
        parameter: String,
        /// Its multiple correlation.
        multiple_correlation: f64,
        /// The three it correlates with most, with their correlations.
        partners: Vec<(String, f64)>,
    },
    /// An estimate's 95 % confidence interval is wide.
    PoorlyDetermined {
        /// The estimate.
        parameter: String,
        /// 1.96 × its robust standard error.
        ci95_half_width: f64,
        /// Its value.
        value: f64,
    },
    /// An estimate ended on a bound.
    AtBound {
        /// The estimate.
        parameter: String,
        /// Its value.
        value: f64,
        /// Its bounds.
        bounds: (f64, f64),
    },
    /// JᵀJ is ill-conditioned.
    IllConditioned {
        /// Its condition number.
        condition_number: f64,
    },
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::CorrelatedPair { a, b, correlation } => write!(
                f,
                "{a} and {b} cannot be told apart by these data (correlation {correlation:.3})"
            ),
            Warning::SharesTheWork {
                parameter,
                multiple_correlation,
                partners,
            } => write!(
                f,
                "{parameter} is determined only together with the others (multiple correlation {multiple_correlation:.3}; most with {})",
                partners
                    .iter()
                    .map(|(o, r)| format!("{o} r = {r:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            Warning::PoorlyDetermined {
                parameter,
                ci95_half_width,
                value,
            } => write!(
                f,
                "{parameter} is poorly determined by these data (95 % CI ±{ci95_half_width:.4}, {:.0} % of its value)",
                100.0 * ci95_half_width / value.abs()
            ),
            Warning::AtBound {
                parameter,
                value,
                bounds,
            } => write!(
                f,
                "{parameter} ended at a bound ({value:.4}; bounds [{}, {}])",
                bounds.0, bounds.1
            ),
            Warning::IllConditioned { condition_number } => write!(
                f,
                "the problem is ill-conditioned (condition number {condition_number:.3e})"
            ),
        }
    }
}

/// How the standard errors were computed.
#[derive(Debug, Clone, PartialEq)]
pub struct StandardErrors {
    /// The estimator.
    pub method: &'static str,
    /// Newey–West lags used.
    pub lags: usize,
    /// The residuals' estimated lag-1 autocorrelation.
    pub lag1_autocorrelation: f64,
}

/// Two estimates that the data cannot tell apart.
#[derive(Debug, Clone, PartialEq)]
pub struct CorrelatedPair {
    /// One estimate.
    pub a: String,
    /// The other.
    pub b: String,
    /// Their correlation.
    pub correlation: f64,
}

/// The outcome of a calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The calibrated subject.
    pub subject: Subject,
    /// Every estimate: the strength gains in subject order, then the nonlinear parameters.
    pub parameters: Vec<Estimate>,
    /// What a user should know before reading the estimates.
    pub warnings: Vec<Warning>,
    /// The best objective: moment term + fibre-length penalty + prior.
    pub objective: f64,
    /// The moment term of the subject as given (its own gains and parameters).
    pub objective_initial: f64,
    /// The objective at the initial nonlinear parameters with their best gains.
    pub objective_initial_with_best_gains: f64,
    /// The moment term at the optimum.
    pub moment_term: f64,
    /// The fibre-length penalty at the optimum.
    pub fiber_length_penalty: f64,
    /// The prior at the optimum.
    pub prior: f64,
    /// Candidates evaluated.
    pub evaluations: usize,
    /// Muscle runs computed over the search.
    pub muscle_runs_computed: usize,
    /// Muscle runs reused (their parameters unchanged).
    pub muscle_runs_reused: usize,
    /// The best objective after each generation (and after the polish).
    pub objective_history: Vec<f64>,
    /// Seconds spent in the search.
    pub search_seconds: f64,
    /// How the standard errors were computed.
    pub standard_errors: StandardErrors,
    /// Condition number of JᵀJ.
    pub condition_number: f64,
    /// Estimates the data cannot tell apart.
    pub correlated_pairs: Vec<CorrelatedPair>,
    /// Residuals in the objective (dofs × kept frames of every calibration trial).
    pub residuals: f64,
    /// Akaike's information criterion of the fit.
    pub aic: f64,
    /// Schwarz's Bayesian information criterion of the fit.
    pub bic: f64,
    /// Pairwise correlations of the estimates, in the order of `parameters`.
    pub correlations: Vec<Vec<f64>>,
    /// Per muscle (subject order): the index in `parameters` of its strength gain (muscles
    /// tied by a `strength_gain` variable share one).
    pub gain_of_muscle: Vec<usize>,
}

impl Calibration {
    /// Labels of the estimates correlated with estimate `k`, with their correlations.
    pub fn correlated_with(&self, k: usize) -> Vec<(&str, f64)> {
        let label = &self.parameters[k].parameter;
        self.correlated_pairs
            .iter()
            .filter_map(|p| {
                if &p.a == label {
                    Some((p.b.as_str(), p.correlation))
                } else if &p.b == label {
                    Some((p.a.as_str(), p.correlation))
                } else {
                    None
                }
            })
            .collect()
    }
}

/// Calibrate `subject` on `trials`: the nonlinear parameters `variables` by differential
/// evolution and a polish, every strength gain exactly for each candidate; then what the data
/// determine. `progress(step, best)` is called after each generation (1..=generations) and
/// after the polish (generations + 1).
pub fn calibrate(
    subject: &Subject,
    variables: &[Variable],
    trials: &[CalibrationTrial],
    settings: &CalibrationSettings,
    progress: impl FnMut(usize, f64),
) -> Result<Calibration, CalibrateError> {
    // `strength_gain` variables are not searched: they tie gains (solved exactly with the rest).
    let (ties, searched): (Vec<Variable>, Vec<Variable>) = variables
        .iter()
        .cloned()
        .partition(|v| v.kind == Kind::StrengthGain);
    let variables = &searched[..];
    let layout = GainLayout::new(subject, &ties, settings.strength_gain_bounds)?;
    let problem = Problem::with_gains(subject, variables, layout, trials, settings);
    let layout = &problem.gains;
    let initial_theta: Vec<f64> = variables.iter().map(|v| v.initial).collect();
    let initial = problem.evaluate(&initial_theta)?;
    // The subject as given (its own gains): where calibration starts from.
    let as_given = problem
        .residuals(&initial_theta, &problem.initial_gains())?
        .norm_squared();
    let search_started = Instant::now();
    let (theta, history, evaluations) = search::search(
        &problem,
        settings,
        &initial_theta,
        initial.objective,
        progress,
    );
    let best = problem.evaluate(&theta)?;
    let search_seconds = search_started.elapsed().as_secs_f64();

    // Identifiability from the Jacobian of the weighted residuals in all parameters (a tied
    // gain moves all its muscles).
    let residual = problem.residuals(&theta, &best.gains)?;
    let mut columns: Vec<DVector<f64>> = Vec::new();
    for g in 0..layout.len() {
        let h = 1e-6 * best.solved_gains[g].max(1e-3);
        let mut up = best.solved_gains.clone();
        up[g] += h;
        let mut down = best.solved_gains.clone();
        down[g] -= h;
        let r_up = problem.residuals(&theta, &layout.per_muscle(&up))?;
        let r_down = problem.residuals(&theta, &layout.per_muscle(&down))?;
        columns.push((r_up - r_down) / (2.0 * h));
    }
    for (k, v) in variables.iter().enumerate() {
        let h = 1e-4 * (v.upper - v.lower);
        let mut up = theta.clone();
        up[k] = (theta[k] + h).min(v.upper);
        let mut down = theta.clone();
        down[k] = (theta[k] - h).max(v.lower);
        let r_up = problem.residuals(&up, &best.gains)?;
        let r_down = problem.residuals(&down, &best.gains)?;
        columns.push((r_up - r_down) / (up[k] - down[k]));
    }
    let jacobian = DMatrix::from_columns(&columns);
    let ident = identifiability(
        &jacobian,
        residual.norm_squared(),
        settings.correlation_threshold,
    );
    // Confidence intervals allow for the residuals' correlation in time, within each unbroken
    // run of kept frames of one trial and dof (the residuals' order, see `gain_rows`).
    let series: Vec<usize> = trials
        .iter()
        .flat_map(|t| {
            let runs = unbroken_runs(&t.kept_frames);
            t.weighted_arms.iter().flat_map(move |_| runs.clone())
        })
        .collect();
    let robust = autocorrelation_robust(&jacobian, &residual, &series, None);
    let standard_errors = &robust.standard_errors;

    let gains = layout.len();
    let mut labels: Vec<String> = layout.labels.clone();
    labels.extend(variables.iter().map(|v| v.label.clone()));
    let mut values = best.solved_gains.clone();
    values.extend(theta.iter().copied());
    let mut initials = layout.initial.clone();
    initials.extend(variables.iter().map(|v| v.initial));
    let mut bounds: Vec<(f64, f64)> = layout
        .lower
        .iter()
        .zip(&layout.upper)
        .map(|(&l, &u)| (l, u))
        .collect();
    bounds.extend(variables.iter().map(|v| (v.lower, v.upper)));
    let at_bound: Vec<bool> = (0..values.len())
        .map(|k| {
            if k < gains {
                best.gains_at_bound[k] != 0
            } else {
                let (lo, hi) = bounds[k];
                (values[k] - lo).abs() <= 1e-3 * (hi - lo)
                    || (hi - values[k]).abs() <= 1e-3 * (hi - lo)
            }
        })
        .collect();
    let mut warnings = Vec::new();
    for (i, j, r) in &ident.correlated_pairs {
        warnings.push(Warning::CorrelatedPair {
            a: labels[*i].clone(),
            b: labels[*j].clone(),
            correlation: *r,
        });
    }
    // A parameter in no flagged pair can still be a near-combination of several others.
    let in_pair = |k: usize| {
        ident
            .correlated_pairs
            .iter()
            .any(|(i, j, _)| *i == k || *j == k)
    };
    let shares_the_work: Vec<bool> = (0..values.len())
        .map(|k| !in_pair(k) && ident.multiple_correlations[k] > settings.correlation_threshold)
        .collect();
    for k in (0..values.len()).filter(|&k| shares_the_work[k]) {
        let mut partners: Vec<(usize, f64)> = (0..values.len())
            .filter(|&o| o != k)
            .map(|o| (o, ident.correlations[k][o]))
            .collect();
        partners.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        warnings.push(Warning::SharesTheWork {
            parameter: labels[k].clone(),
            multiple_correlation: ident.multiple_correlations[k],
            partners: partners
                .iter()
                .take(3)
                .map(|(o, r)| (labels[*o].clone(), *r))
                .collect(),
        });
    }
    let poorly_determined: Vec<bool> = (0..values.len())
        .map(|k| {
            let half_width = 1.96 * standard_errors[k];
            !at_bound[k]
                && (half_width.is_nan()
                    || half_width > settings.relative_ci_threshold * values[k].abs())
        })
        .collect();
    for k in (0..values.len()).filter(|&k| poorly_determined[k]) {
        warnings.push(Warning::PoorlyDetermined {
            parameter: labels[k].clone(),
            ci95_half_width: 1.96 * standard_errors[k],
            value: values[k],
        });
    }
    for (k, &b) in at_bound.iter().enumerate() {
        if b {
            warnings.push(Warning::AtBound {
                parameter: labels[k].clone(),
                value: values[k],
                bounds: bounds[k],
            });
        }
    }
    if ident.condition_number > 1e6 {
        warnings.push(Warning::IllConditioned {
            condition_number: ident.condition_number,
        });
    }
    let parameters = (0..values.len())
        .map(|k| {
            let mut flags = Vec::new();
            if at_bound[k] {
                flags.push("at bound");
            }
            if in_pair(k) || shares_the_work[k] {
                flags.push("not identifiable");
            }
            if poorly_determined[k] {
                flags.push("poorly determined");
            }
            Estimate {
                parameter: labels[k].clone(),
                initial: initials[k],
                calibrated: values[k],
                lower: bounds[k].0,
                upper: bounds[k].1,
                at_bound: at_bound[k],
                standard_error: standard_errors[k],
                standard_error_if_independent: ident.standard_errors[k],
                multiple_correlation: ident.multiple_correlations[k],
                poorly_determined: poorly_determined[k],
                flags,
                ci95_half_width: 1.96 * standard_errors[k],
            }
        })
        .collect();
    let calibrated = parameters::apply(subject, variables, &theta, Some(&best.gains))?;
    Ok(Calibration {
        subject: calibrated,
        parameters,
        warnings,
        objective: best.objective,
        objective_initial: as_given,
        objective_initial_with_best_gains: initial.objective,
        moment_term: best.residual_sum_of_squares,
        fiber_length_penalty: best.fiber_penalty,
        prior: best.prior,
        evaluations,
        muscle_runs_computed: problem
            .reuse
            .computed
            .load(std::sync::atomic::Ordering::Relaxed),
        muscle_runs_reused: problem
            .reuse
            .reused
            .load(std::sync::atomic::Ordering::Relaxed),
        objective_history: history,
        search_seconds,
        standard_errors: StandardErrors {
            method: "Newey–West (Bartlett window), residual series per trial and dof",
            lags: robust.lags,
            lag1_autocorrelation: robust.lag1_autocorrelation,
        },
        condition_number: ident.condition_number,
        correlated_pairs: ident
            .correlated_pairs
            .iter()
            .map(|(i, j, r)| CorrelatedPair {
                a: labels[*i].clone(),
                b: labels[*j].clone(),
                correlation: *r,
            })
            .collect(),
        residuals: residual.len() as f64,
        aic: ident.aic,
        bic: ident.bic,
        correlations: ident.correlations.clone(),
        gain_of_muscle: layout.of_muscle.clone(),
    })
}
