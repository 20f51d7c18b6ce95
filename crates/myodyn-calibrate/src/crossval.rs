//! Blocked cross-validation over the calibration trials: which model variant predicts frames it
//! was not fitted on. AIC counts every frame as independent evidence, but the moment residuals
//! of gait are strongly correlated in time (lag-1 autocorrelation ≈ 0.9), so AIC rewards extra
//! parameters that only fit noise; leaving out whole blocks of frames does not.
//!
//! Each trial's kept frames are cut into 2 × folds contiguous blocks of equal length, and block
//! b belongs to fold b mod folds — every fold holds out one early and one late stretch of every
//! trial. Each fold is calibrated (search and exact gains) on the other folds' frames, each trial
//! and dof weighted as in a full calibration (its mean squared error over the variance of its
//! inverse-dynamics moment), and predicts its own frames.

use crate::parameters::{GainLayout, Kind, Variable};
use crate::problem::{CalibrationTrial, Problem};
use crate::{search, CalibrateError, CalibrationSettings};
use myodyn_model::Subject;
use std::time::Instant;

/// How well one trial and dof is predicted on the frames held out, pooled over the folds.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOutFit {
    /// The calibration trial.
    pub trial: String,
    /// The degree of freedom.
    pub dof: String,
    /// Frames predicted (every kept frame, once).
    pub frames: usize,
    /// Root mean squared error of the held-out predictions (N·m).
    pub rmse: f64,
    /// 1 − SS_res/SS_tot of the held-out predictions (SS_tot about the trial's mean moment).
    pub r_squared: f64,
}

/// The outcome of a cross-validation.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossValidation {
    /// How many folds.
    pub folds: usize,
    /// The held-out moment term: Σ over trials and dofs of the held-out squared errors over
    /// N·var(M_ID) — the calibration's moment term, for frames each fit did not see (1 means as
    /// good as predicting each trial's mean moment).
    pub moment_term: f64,
    /// Per calibration trial and dof.
    pub fits: Vec<HeldOutFit>,
    /// Per fold: the objective its calibration reached on its own frames.
    pub fold_objectives: Vec<f64>,
    /// Seconds for all folds.
    pub seconds: f64,
}

/// The trial restricted to its kept frames in positions `positions` (indices into
/// `kept_frames`), weighted as a calibration on those frames alone would weigh it (each dof's
/// squared errors over the count and the variance of its moment there) when `reweight`, else
/// with the whole trial's weights.
fn subset(trial: &CalibrationTrial, positions: &[usize], reweight: bool) -> CalibrationTrial {
    let dofs = trial.weights.len();
    let weights: Vec<f64> = (0..dofs)
        .map(|j| {
            if !reweight {
                return trial.weights[j];
            }
            let m: Vec<f64> = positions
                .iter()
                .map(|&q| trial.inputs.inverse_dynamics[j][trial.kept_frames[q]])
                .collect();
            crate::moment_weight(&m).unwrap_or(trial.weights[j])
        })
        .collect();
    let kept_frames: Vec<usize> = positions.iter().map(|&q| trial.kept_frames[q]).collect();
    let weighted_arms = (0..dofs)
        .map(|j| {
            let scale = weights[j] / trial.weights[j];
            trial.weighted_arms[j]
                .iter()
                .map(|arm| positions.iter().map(|&q| scale * arm[q]).collect())
                .collect()
        })
        .collect();
    let weighted_moments = (0..dofs)
        .map(|j| {
            let scale = weights[j] / trial.weights[j];
            positions
                .iter()
                .map(|&q| scale * trial.weighted_moments[j][q])
                .collect()
        })
        .collect();
    CalibrationTrial {
        name: trial.name.clone(),
        inputs: trial.inputs.clone(),
        excitation: trial.excitation.clone(),
        emg_to_frames: trial.emg_to_frames.clone(),
        rate: trial.rate,
        weights,
        kept_frames,
        weighted_arms,
        weighted_moments,
        cycles: trial.cycles,
    }
}

/// The fold of each kept frame of a trial with `kept` kept frames.
fn fold_of_position(kept: usize, folds: usize) -> Vec<usize> {
    let blocks = 2 * folds;
    (0..kept).map(|q| (q * blocks / kept) % folds).collect()
}

/// Cross-validate the calibration of `subject` on `trials` (the same variables and settings as
/// [`crate::calibrate`]) over `folds` ≥ 2 folds of contiguous blocks.
pub fn cross_validate(
    subject: &Subject,
    variables: &[Variable],
    trials: &[CalibrationTrial],
    settings: &CalibrationSettings,
    folds: usize,
) -> Result<CrossValidation, CalibrateError> {
    let started = Instant::now();
    let folds = folds.max(2);
    for t in trials {
        if t.kept_frames.len() < 2 * folds {
            return Err(CalibrateError::Trial {
                trial: t.name.clone(),
                message: format!(
                    "{} kept frames cannot be cut into {} blocks for {folds}-fold cross-validation",
                    t.kept_frames.len(),
                    2 * folds
                ),
            });
        }
    }
    let (ties, searched): (Vec<Variable>, Vec<Variable>) = variables
        .iter()
        .cloned()
        .partition(|v| v.kind == Kind::StrengthGain);
    let layout = GainLayout::new(subject, &ties, settings.strength_gain_bounds)?;
    let assignment: Vec<Vec<usize>> = trials
        .iter()
        .map(|t| fold_of_position(t.kept_frames.len(), folds))
        .collect();
    // Per trial, per dof: (Σ residual², Σ (M − mean)², frames), pooled over folds.
    let mut pooled: Vec<Vec<(f64, f64, usize)>> = trials
        .iter()
        .map(|t| vec![(0.0, 0.0, 0); t.weights.len()])
        .collect();
    let mut moment_term = 0.0;
    let mut fold_objectives = Vec::with_capacity(folds);
    for fold in 0..folds {
        let positions = |k: usize, held_out: bool| -> Vec<usize> {
            (0..trials[k].kept_frames.len())
                .filter(|&q| (assignment[k][q] == fold) == held_out)
                .collect()
        };
        let training: Vec<CalibrationTrial> = (0..trials.len())
            .map(|k| subset(&trials[k], &positions(k, false), true))
            .collect();
        let testing: Vec<CalibrationTrial> = (0..trials.len())
            .map(|k| subset(&trials[k], &positions(k, true), false))
            .collect();
        let problem = Problem::with_gains(subject, &searched, layout.clone(), &training, settings);
        let initial_theta: Vec<f64> = searched.iter().map(|v| v.initial).collect();
        let initial = problem.evaluate(&initial_theta)?;
        let (theta, _, _) = search::search(
            &problem,
            settings,
            &initial_theta,
            initial.objective,
            |_, _| {},
        );
        let best = problem.evaluate(&theta)?;
        fold_objectives.push(best.objective);
        let predicting =
            Problem::with_gains(subject, &searched, layout.clone(), &testing, settings);
        let residuals = predicting.residuals(&theta, &best.gains)?;
        // Residuals come trial by trial, dof by dof, frame by frame (`gain_rows`).
        let mut row = 0;
        for (k, t) in testing.iter().enumerate() {
            for j in 0..t.weights.len() {
                let moments = &trials[k].inputs.inverse_dynamics[j];
                let kept: Vec<f64> = trials[k].kept_frames.iter().map(|&f| moments[f]).collect();
                let mean = kept.iter().sum::<f64>() / kept.len() as f64;
                for &f in &t.kept_frames {
                    let weighted = residuals[row];
                    moment_term += weighted * weighted;
                    let error = weighted / t.weights[j];
                    let entry = &mut pooled[k][j];
                    entry.0 += error * error;
                    entry.1 += (moments[f] - mean).powi(2);
                    entry.2 += 1;
                    row += 1;
                }
            }
        }
    }
    let fits = trials
        .iter()
        .enumerate()
        .flat_map(|(k, t)| {
            let pooled = &pooled[k];
            t.inputs.dofs.iter().enumerate().map(move |(j, dof)| {
                let (ss_res, ss_tot, frames) = pooled[j];
                HeldOutFit {
                    trial: t.name.clone(),
                    dof: dof.clone(),
                    frames,
                    rmse: (ss_res / frames as f64).sqrt(),
                    r_squared: 1.0 - ss_res / ss_tot,
                }
            })
        })
        .collect();
    Ok(CrossValidation {
        folds,
        moment_term,
        fits,
        fold_objectives,
        seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_fold_holds_out_an_early_and_a_late_block() {
        let folds = fold_of_position(80, 4);
        // Blocks of 10 frames: 0 1 2 3 0 1 2 3.
        for (q, &f) in folds.iter().enumerate() {
            assert_eq!(f, (q / 10) % 4, "{q}");
        }
        for fold in 0..4 {
            let count = folds.iter().filter(|&&f| f == fold).count();
            assert_eq!(count, 20);
        }
        // Uneven lengths still give every fold frames.
        let uneven = fold_of_position(83, 5);
        for fold in 0..5 {
            assert!(uneven.contains(&fold));
        }
    }
}
