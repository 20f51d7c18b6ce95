//! The calibration problem: the weighted moment residuals of the calibration trials as a
//! function of the nonlinear parameters, with the strength gains solved exactly for each
//! candidate (bounded least squares on the normal equations).

use crate::parameters::{apply, GainLayout, Variable};
use crate::reuse::{MuscleRun, Reuse};
use crate::{CalibrateError, CalibrationSettings};
use myodyn_model::{Subject, TrialData};
use myodyn_optim::lsq::{bounded_least_squares, bounded_least_squares_normal};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::sync::Arc;

/// One calibration trial, prepared once: inputs on the kinematics clock and excitations on the
/// EMG clock.
pub struct CalibrationTrial {
    /// The trial's name.
    pub name: String,
    /// Geometry and inverse dynamics on the kinematics clock.
    pub inputs: TrialData,
    /// Every muscle's excitation on the EMG clock (subject order).
    pub excitation: Vec<Vec<f64>>,
    /// Each kinematics frame's place on the EMG clock.
    pub emg_to_frames: Vec<(usize, f64)>,
    /// The EMG clock's rate (Hz).
    pub rate: f64,
    /// Per dof: 1/√(N·var(M_ID)), so each trial and dof weighs its mean squared error over the
    /// variance of its inverse-dynamics moment (both over the frames kept).
    pub weights: Vec<f64>,
    /// The frames kept, in order (those outside cycles flagged by `[cycles]`, which are left
    /// out of the objective).
    pub kept_frames: Vec<usize>,
    /// Per dof, per muscle, per kept frame: weight × moment arm (m), fixed during a calibration.
    pub weighted_arms: Vec<Vec<Vec<f64>>>,
    /// Per dof, per kept frame: weight × inverse-dynamics moment.
    pub weighted_moments: Vec<Vec<f64>>,
    /// (cycles, flagged) when `[cycles]` is set.
    pub cycles: Option<(usize, usize)>,
}

/// Where each of the times `at` falls on the clock `time`: (sample before, weight of the next),
/// clamped to the ends — computed once per trial, used for every muscle and candidate.
pub fn interpolation_weights(time: &[f64], at: &[f64]) -> Vec<(usize, f64)> {
    let n = time.len();
    at.iter()
        .map(|&t| {
            let upper = time.partition_point(|&x| x <= t).clamp(1, n - 1);
            let i = upper - 1;
            (i, ((t - time[i]) / (time[i + 1] - time[i])).clamp(0.0, 1.0))
        })
        .collect()
}

/// `values` at the places `weights` (from [`interpolation_weights`]).
pub fn interpolate(values: &[f64], weights: &[(usize, f64)]) -> Vec<f64> {
    weights
        .iter()
        .map(|&(i, w)| values[i] + w * (values[i + 1] - values[i]))
        .collect()
}

/// Per muscle: its outputs on every calibration trial.
pub type MuscleOutputs = Vec<Arc<MuscleRun>>;

/// Forces (N) at unit gain and normalised fibre lengths of every muscle on every calibration
/// trial, for `variant` (the subject with `theta` applied and unit gains): what `reuse` keeps
/// is not recomputed.
pub fn muscle_outputs(
    variant: &Subject,
    trials: &[CalibrationTrial],
    reuse: &Reuse,
    theta: &[f64],
) -> Result<MuscleOutputs, CalibrateError> {
    let fresh = fresh_responses(variant, trials, reuse, theta)?;
    variant
        .muscles
        .par_iter()
        .enumerate()
        .map(|(i, m)| {
            reuse.outputs(i, theta, || {
                let responses =
                    reuse.responses(i, theta, || match &fresh[reuse.response_group(i)] {
                        Some(r) => Ok(r.clone()),
                        // Kept when this candidate began, dropped since by another's: again.
                        None => trials
                            .iter()
                            .map(|t| respond(m, &t.excitation[i], t.rate))
                            .collect::<Result<Vec<_>, _>>()
                            .map(Arc::new),
                    })?;
                Ok(trials
                    .iter()
                    .zip(responses.iter())
                    .map(|(t, response)| {
                        let a = m.activation.read(response);
                        let a = interpolate(&a, &t.emg_to_frames);
                        m.unit.force_series(
                            &t.inputs.times,
                            &a,
                            &t.inputs.lengths[i],
                            &t.inputs.velocities[i],
                        )
                    })
                    .collect())
            })
        })
        .collect()
}

/// The calibration's error for an activation error of muscle `m`.
fn activation_error(
    m: &myodyn_model::SubjectMuscle,
) -> impl FnOnce(myodyn_activation::ActivationError) -> CalibrateError + '_ {
    move |source| CalibrateError::Activation {
        muscle: m.name().to_string(),
        source,
    }
}

fn respond(
    m: &myodyn_model::SubjectMuscle,
    excitation: &[f64],
    rate: f64,
) -> Result<myodyn_activation::DynamicsResponse, CalibrateError> {
    m.activation
        .respond(excitation, rate)
        .map_err(activation_error(m))
}

/// Per muscle that leads a response group: the responses (one per trial) that `theta` needs
/// and `reuse` does not keep, a trial's muscles integrated side by side
/// ([`myodyn_activation::respond_together`]: each the same as alone, faster); None
/// for the others.
fn fresh_responses(
    variant: &Subject,
    trials: &[CalibrationTrial],
    reuse: &Reuse,
    theta: &[f64],
) -> Result<Vec<Option<Arc<Vec<myodyn_activation::DynamicsResponse>>>>, CalibrateError> {
    let muscles = &variant.muscles;
    let mut leaders: Vec<usize> = (0..muscles.len())
        .filter(|&i| !reuse.has_outputs(i, theta))
        .map(|i| reuse.response_group(i))
        .collect();
    leaders.sort_unstable();
    leaders.dedup();
    leaders.retain(|&i| !reuse.has_responses(i, theta));
    // One task per trial: its muscles share the trial's length.
    let per_trial: Vec<Vec<_>> = trials
        .par_iter()
        .map(|t| {
            let lanes: Vec<(&myodyn_activation::Activation, &[f64])> = leaders
                .iter()
                .map(|&i| (&muscles[i].activation, t.excitation[i].as_slice()))
                .collect();
            myodyn_activation::respond_together(&lanes, t.rate)
        })
        .collect();
    let mut per_muscle: Vec<Vec<myodyn_activation::DynamicsResponse>> =
        (0..muscles.len()).map(|_| Vec::new()).collect();
    // Trial by trial, so each muscle's responses are in trial order (and the first error is
    // the first trial's).
    for responses in per_trial {
        for (&i, response) in leaders.iter().zip(responses) {
            per_muscle[i].push(response.map_err(activation_error(&muscles[i]))?);
        }
    }
    let mut fresh = vec![None; muscles.len()];
    for &i in &leaders {
        fresh[i] = Some(Arc::new(std::mem::take(&mut per_muscle[i])));
    }
    Ok(fresh)
}

/// Lengths of the runs of consecutive frame indices in `frames` (a flagged cycle left out
/// breaks a run).
pub fn unbroken_runs(frames: &[usize]) -> Vec<usize> {
    let mut runs = Vec::new();
    let mut length = 0;
    for (q, &f) in frames.iter().enumerate() {
        if q > 0 && f != frames[q - 1] + 1 {
            runs.push(length);
            length = 0;
        }
        length += 1;
    }
    if length > 0 {
        runs.push(length);
    }
    runs
}

/// Rows of the weighted linear problem: every calibration trial's dofs × kept frames.
pub fn gain_rows(trials: &[CalibrationTrial]) -> usize {
    trials
        .iter()
        .map(|t| t.weights.len() * t.kept_frames.len())
        .sum()
}

/// Fill `column` (one per row) with muscle i's weighted moments at unit gain.
pub fn fill_gain_column(
    column: &mut [f64],
    trials: &[CalibrationTrial],
    outputs: &MuscleOutputs,
    i: usize,
) {
    let mut row = 0;
    for (k, t) in trials.iter().enumerate() {
        let force = &outputs[i][k].0;
        for arms in &t.weighted_arms {
            for (q, &f) in t.kept_frames.iter().enumerate() {
                column[row] = arms[i][q] * force[f];
                row += 1;
            }
        }
    }
}

/// The weighted moment matrix A of the gain problem A g ≈ b, from forces at unit gain.
pub fn gain_matrix(trials: &[CalibrationTrial], outputs: &MuscleOutputs) -> DMatrix<f64> {
    let rows = gain_rows(trials);
    let muscles = outputs.len();
    let mut a = DMatrix::zeros(rows, muscles);
    for i in 0..muscles {
        fill_gain_column(a.column_mut(i).as_mut_slice(), trials, outputs, i);
    }
    a
}

/// The target b of the gain problem: the weighted inverse-dynamics moments (fixed during a
/// calibration).
pub fn gain_target(trials: &[CalibrationTrial]) -> DVector<f64> {
    DVector::from_iterator(
        gain_rows(trials),
        trials
            .iter()
            .flat_map(|t| t.weighted_moments.iter().flatten().copied()),
    )
}

thread_local! {
    /// A's storage for the normal equations, kept per thread between candidates (A is large:
    /// rows × muscles; allocating it per candidate cost page faults).
    static GAIN_COLUMNS: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The normal equations AᵀA and Aᵀb of the gain problem, for its target `b`.
pub fn gain_normal_equations(
    trials: &[CalibrationTrial],
    outputs: &MuscleOutputs,
    b: &DVector<f64>,
) -> (DMatrix<f64>, DVector<f64>) {
    let rows = b.len();
    let muscles = outputs.len();
    GAIN_COLUMNS.with(|buffer| {
        let mut buffer = buffer.borrow_mut();
        buffer.resize(rows * muscles, 0.0);
        for i in 0..muscles {
            fill_gain_column(&mut buffer[i * rows..(i + 1) * rows], trials, outputs, i);
        }
        let column = |i: usize| &buffer[i * rows..(i + 1) * rows];
        // AᵀA is symmetric: its lower half is summed and mirrored.
        let mut gram = DMatrix::zeros(muscles, muscles);
        for i in 0..muscles {
            for j in 0..=i {
                let g = dot(column(i), column(j));
                gram[(i, j)] = g;
                gram[(j, i)] = g;
            }
        }
        let atb =
            DVector::from_iterator(muscles, (0..muscles).map(|i| dot(column(i), b.as_slice())));
        (gram, atb)
    })
}

/// Σ xᵢyᵢ in eight interleaved partial sums, which the compiler keeps in vector registers (one
/// running sum cannot be: floating-point addition is not reassociated for it).
fn dot(x: &[f64], y: &[f64]) -> f64 {
    let mut partial = [0.0; 8];
    let (x_chunks, y_chunks) = (x.chunks_exact(8), y.chunks_exact(8));
    let tail: f64 = x_chunks
        .remainder()
        .iter()
        .zip(y_chunks.remainder())
        .map(|(a, b)| a * b)
        .sum();
    for (a, b) in x_chunks.zip(y_chunks) {
        for k in 0..8 {
            partial[k] += a[k] * b[k];
        }
    }
    partial.iter().sum::<f64>() + tail
}

/// `fiber_length_penalty` × the mean squared excess of each normalised-fibre-length series
/// outside `fiber_length_range`, summed over muscles and trials.
pub fn fiber_penalty(outputs: &MuscleOutputs, settings: &CalibrationSettings) -> f64 {
    let [low, high] = settings.fiber_length_range;
    outputs
        .iter()
        .flat_map(|run| run.iter().map(|(_, l)| l))
        .map(|l| {
            let excess: f64 = l
                .iter()
                .map(|&x| (low - x).max(0.0).powi(2) + (x - high).max(0.0).powi(2))
                .sum();
            settings.fiber_length_penalty * excess / l.len() as f64
        })
        .sum()
}

/// One candidate of the nonlinear parameters, with its best gains.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// Moment term + fibre-length penalty + prior.
    pub objective: f64,
    /// The moment term: Σ weighted squared moment residuals.
    pub residual_sum_of_squares: f64,
    /// The fibre-length penalty.
    pub fiber_penalty: f64,
    /// The prior on the nonlinear parameters.
    pub prior: f64,
    /// The best strength gains, one per muscle (subject order).
    pub gains: Vec<f64>,
    /// The solved gains (one per gain of the layout; tied muscles share one).
    pub solved_gains: Vec<f64>,
    /// Per solved gain: −1 at its lower bound, 1 at its upper, 0 inside.
    pub gains_at_bound: Vec<i8>,
}

/// The calibration objective over the nonlinear parameters θ, with what candidates share.
pub struct Problem<'a> {
    /// The subject as given.
    pub subject: &'a Subject,
    /// The nonlinear parameters, in the order of θ.
    pub variables: &'a [Variable],
    /// Which gain each muscle takes, and each gain's bounds.
    pub gains: GainLayout,
    /// The calibration trials.
    pub trials: &'a [CalibrationTrial],
    /// Bounds, penalties and the search's settings.
    pub settings: &'a CalibrationSettings,
    /// What candidates share.
    pub reuse: Reuse,
    /// The gain problem's target b (weighted inverse-dynamics moments).
    pub target: DVector<f64>,
    /// bᵀb.
    pub target_squared: f64,
}

impl<'a> Problem<'a> {
    /// The problem of calibrating `subject` on `trials`, one gain per muscle within the
    /// settings' `strength_gain_bounds`.
    pub fn new(
        subject: &'a Subject,
        variables: &'a [Variable],
        trials: &'a [CalibrationTrial],
        settings: &'a CalibrationSettings,
    ) -> Problem<'a> {
        let gains = GainLayout::new(subject, &[], settings.strength_gain_bounds)
            .expect("no ties, no muscle tied twice");
        Problem::with_gains(subject, variables, gains, trials, settings)
    }

    /// The problem of calibrating `subject` on `trials`, its gains laid out by `gains`.
    pub fn with_gains(
        subject: &'a Subject,
        variables: &'a [Variable],
        gains: GainLayout,
        trials: &'a [CalibrationTrial],
        settings: &'a CalibrationSettings,
    ) -> Problem<'a> {
        let n = subject.muscles.len();
        let applying = |i: usize, dynamics_only: bool| -> Vec<usize> {
            variables
                .iter()
                .enumerate()
                .filter(|(_, v)| {
                    v.muscles.contains(&i) && (!dynamics_only || v.kind.changes_dynamics())
                })
                .map(|(k, _)| k)
                .collect()
        };
        let same_response = |i: usize, j: usize| {
            let (a, b) = (
                &subject.muscles[i].activation,
                &subject.muscles[j].activation,
            );
            a.dynamics == b.dynamics
                && a.max_step_s == b.max_step_s
                && trials.iter().all(|t| t.excitation[i] == t.excitation[j])
        };
        let frames = trials.iter().map(|t| t.inputs.times.len()).sum();
        let population = settings
            .population
            .unwrap_or((15 * variables.len()).max(10));
        let reuse = Reuse::new(
            (0..n).map(|i| applying(i, false)).collect(),
            (0..n).map(|i| applying(i, true)).collect(),
            same_response,
            population,
            frames,
        );
        let target = gain_target(trials);
        Problem {
            subject,
            variables,
            gains,
            trials,
            settings,
            reuse,
            target_squared: target.norm_squared(),
            target,
        }
    }

    /// The subject's own strength gains.
    pub fn initial_gains(&self) -> Vec<f64> {
        self.subject
            .muscles
            .iter()
            .map(|m| m.unit.parameters.strength_gain)
            .collect()
    }

    /// Best gains for the nonlinear parameters `theta`, and the objective there.
    pub fn evaluate(&self, theta: &[f64]) -> Result<Evaluation, CalibrateError> {
        let layout = &self.gains;
        let k = layout.len();
        // Forces are proportional to the gains, rigid or elastic: the gain scales the tendon's
        // force as it scales the fibre's (F_max multiplies both sides of the equilibrium), so
        // the fibre length does not depend on it. One exact solve at unit gains.
        let outputs = self.unit_outputs(theta)?;
        let (muscle_gram, muscle_atb) = gain_normal_equations(self.trials, &outputs, &self.target);
        // Tied muscles act as one column, the sum of theirs: with T (muscles × gains, a 1 where
        // a muscle takes a gain) the normal equations become TᵀAᵀAT and TᵀAᵀb.
        let mut gram = DMatrix::zeros(k, k);
        let mut atb = DVector::zeros(k);
        for (i, &gi) in layout.of_muscle.iter().enumerate() {
            atb[gi] += muscle_atb[i];
            for (j, &gj) in layout.of_muscle.iter().enumerate() {
                gram[(gi, gj)] += muscle_gram[(i, j)];
            }
        }
        let mut btb = self.target_squared;
        let prior = self.settings.prior_weight;
        if prior > 0.0 {
            for g in 0..k {
                gram[(g, g)] += prior;
                atb[g] += prior * layout.initial[g];
                btb += prior * layout.initial[g] * layout.initial[g];
            }
        }
        let s = match bounded_least_squares_normal(
            &gram,
            &atb,
            btb,
            &layout.lower,
            &layout.upper,
            None,
        ) {
            Some((s, _)) => s,
            // Not certified (e.g. a muscle with no force in any frame): clarabel on A itself.
            None => {
                let muscle_columns = gain_matrix(self.trials, &outputs);
                let rows = muscle_columns.nrows();
                let extra = if prior > 0.0 { k } else { 0 };
                let mut a = DMatrix::zeros(rows + extra, k);
                for (i, &gi) in layout.of_muscle.iter().enumerate() {
                    let mut column = a.column_mut(gi);
                    for r in 0..rows {
                        column[r] += muscle_columns[(r, i)];
                    }
                }
                let mut b = self.target.clone().resize_vertically(rows + extra, 0.0);
                if prior > 0.0 {
                    let w = prior.sqrt();
                    for g in 0..k {
                        a[(rows + g, g)] = w;
                        b[rows + g] = w * layout.initial[g];
                    }
                }
                bounded_least_squares(&a, &b, &layout.lower, &layout.upper)
                    .map_err(CalibrateError::Solver)?
            }
        };
        let solved_gains = s.x.clone();
        let penalty = fiber_penalty(&outputs, self.settings);
        let prior_term: f64 = self
            .variables
            .iter()
            .zip(theta)
            .map(|(v, x)| {
                self.settings.prior_weight * ((x - v.initial) / (v.upper - v.lower)).powi(2)
            })
            .sum();
        let rss = if prior > 0.0 {
            s.residual_sum_of_squares
                - prior
                    * solved_gains
                        .iter()
                        .zip(&layout.initial)
                        .map(|(g, g0)| (g - g0).powi(2))
                        .sum::<f64>()
        } else {
            s.residual_sum_of_squares
        };
        Ok(Evaluation {
            objective: s.residual_sum_of_squares + penalty + prior_term,
            residual_sum_of_squares: rss,
            fiber_penalty: penalty,
            prior: prior_term,
            gains_at_bound: s.at_bound,
            gains: layout.per_muscle(&solved_gains),
            solved_gains,
        })
    }

    /// Every muscle's outputs at unit gain for the nonlinear parameters `theta`.
    pub fn unit_outputs(&self, theta: &[f64]) -> Result<MuscleOutputs, CalibrateError> {
        let unit_gains = vec![1.0; self.subject.muscles.len()];
        let variant = apply(self.subject, self.variables, theta, Some(&unit_gains))?;
        muscle_outputs(&variant, self.trials, &self.reuse, theta)
    }

    /// Weighted residuals of the calibration trials at (theta, gains).
    pub fn residuals(&self, theta: &[f64], gains: &[f64]) -> Result<DVector<f64>, CalibrateError> {
        let a = gain_matrix(self.trials, &self.unit_outputs(theta)?);
        Ok(a * DVector::from_column_slice(gains) - &self.target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_of_kept_frames_break_where_a_cycle_was_left_out() {
        assert_eq!(unbroken_runs(&[0, 1, 2, 5, 6, 9]), vec![3, 2, 1]);
        assert_eq!(unbroken_runs(&[4, 5, 6]), vec![3]);
        assert!(unbroken_runs(&[]).is_empty());
    }

    #[test]
    fn the_eight_sum_dot_product_is_the_dot_product() {
        for n in [0, 3, 8, 19, 1000] {
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos() - 0.2).collect();
            let plain: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
            assert!(
                (dot(&x, &y) - plain).abs() <= 1e-12 * (n as f64).max(1.0),
                "{n}"
            );
        }
    }
}
