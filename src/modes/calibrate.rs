//! `myodyn calibrate`: tune per-muscle strength gains (and, optionally, nonlinear parameters) so
//! that the EMG-driven model's joint moments match inverse dynamics over the calibration trials;
//! write the calibrated subject, report what the data cannot identify, and run calibration and
//! validation trials with the calibrated model. Method: docs/calibration.md.
#![allow(clippy::needless_range_loop)]

use super::driven::{drive, write_driven};
use super::reuse::{MuscleRun, Reuse};
use crate::parameters::{Kind, Variable};
use crate::plan::Plan;
use crate::trial::excitations;
use myodyn_activation::{Dynamics, Shape};
use myodyn_io::config::CalibrationSection;
use myodyn_io::{write_atomic, Error, Result};
use myodyn_model::subject::subject_to_toml;
use myodyn_model::Subject;
use myodyn_model::TrialData;
use myodyn_muscle::{MuscleTendonUnit, Tendon};
use myodyn_optim::identify::{autocorrelation_robust, identifiability};
use myodyn_optim::lsq::{bounded_least_squares, bounded_least_squares_normal};
use myodyn_optim::{de, nelder_mead, OptimError};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// Seconds of EMG before a calibration window that activation is simulated over.
const LEAD_IN_S: f64 = 1.0;

/// One calibration trial, prepared once: inputs on the kinematics clock and excitations on the
/// EMG clock.
struct Prepared {
    name: String,
    inputs: TrialData,
    excitation: Vec<Vec<f64>>,
    /// Each kinematics frame's place on the EMG clock.
    emg_to_frames: Vec<(usize, f64)>,
    rate: f64,
    /// Per dof: 1/√(N·var(M_ID)), so each trial and dof weighs its mean squared error over the
    /// variance of its inverse-dynamics moment (both over the frames kept).
    weights: Vec<f64>,
    /// The frames kept, in order (those outside cycles flagged by `[cycles]`, which are left
    /// out of the objective).
    kept_frames: Vec<usize>,
    /// Per dof, per muscle, per kept frame: weight × moment arm (m), fixed during a calibration.
    weighted_arms: Vec<Vec<Vec<f64>>>,
    /// Per dof, per kept frame: weight × inverse-dynamics moment.
    weighted_moments: Vec<Vec<f64>>,
    /// (cycles, flagged) when `[cycles]` is set.
    cycles: Option<(usize, usize)>,
}

/// The subject with the nonlinear parameters `theta` applied and every strength gain set to
/// `gains` (None: kept). Fails if a value makes a muscle invalid.
fn apply(
    subject: &Subject,
    variables: &[Variable],
    theta: &[f64],
    gains: Option<&[f64]>,
) -> std::result::Result<Subject, String> {
    let mut s = subject.clone();
    for (v, &x) in variables.iter().zip(theta) {
        for &i in &v.muscles {
            let m = &mut s.muscles[i];
            let a = &mut m.activation;
            match (v.kind, &mut a.dynamics) {
                (Kind::ShapeFactor, _) => a.shape = Shape::Exponential { shape_factor: x },
                (Kind::Delay, _) => a.delay_s = x,
                (
                    Kind::ActivationTimeConstant,
                    Dynamics::FirstOrder {
                        activation_time_constant_s,
                        ..
                    },
                )
                | (
                    Kind::ActivationTimeConstant,
                    Dynamics::DeGroote2016 {
                        activation_time_constant_s,
                        ..
                    },
                ) => *activation_time_constant_s = x,
                (
                    Kind::DeactivationTimeConstant,
                    Dynamics::FirstOrder {
                        deactivation_time_constant_s,
                        ..
                    },
                )
                | (
                    Kind::DeactivationTimeConstant,
                    Dynamics::DeGroote2016 {
                        deactivation_time_constant_s,
                        ..
                    },
                ) => *deactivation_time_constant_s = x,
                (
                    Kind::RiseTimeConstant,
                    Dynamics::Vilimek {
                        rise_time_constant_s,
                        ..
                    },
                ) => *rise_time_constant_s = x,
                (
                    Kind::FallTimeConstant,
                    Dynamics::Vilimek {
                        fall_time_constant_s,
                        ..
                    },
                ) => *fall_time_constant_s = x,
                (Kind::C1, Dynamics::Recursive { c1, .. }) => *c1 = x,
                (Kind::C2, Dynamics::Recursive { c2, .. }) => *c2 = x,
                (Kind::OptimalFiberLengthScale, _)
                | (Kind::TendonSlackLengthScale, _)
                | (Kind::MaxContractionVelocity, _) => {}
                _ => {
                    return Err(format!(
                        "{} does not apply to muscle '{}'",
                        v.label,
                        m.name()
                    ))
                }
            }
            a.validate().map_err(|e| e.to_string())?;
        }
    }
    for (i, m) in s.muscles.iter_mut().enumerate() {
        let mut p = subject.muscles[i].unit.parameters.clone();
        for (v, &x) in variables.iter().zip(theta) {
            if v.muscles.contains(&i) {
                match v.kind {
                    Kind::OptimalFiberLengthScale => p.optimal_fiber_length *= x,
                    Kind::TendonSlackLengthScale => p.tendon_slack_length *= x,
                    Kind::MaxContractionVelocity => p.max_contraction_velocity = x,
                    _ => {}
                }
            }
        }
        if let Some(g) = gains {
            p.strength_gain = g[i];
        }
        m.unit = MuscleTendonUnit::new(p).map_err(|e| e.to_string())?;
    }
    Ok(s)
}

/// Where each of the times `at` falls on the clock `time`: (sample before, weight of the next),
/// clamped to the ends — computed once per trial, used for every muscle and candidate.
fn interpolation_weights(time: &[f64], at: &[f64]) -> Vec<(usize, f64)> {
    let n = time.len();
    at.iter()
        .map(|&t| {
            let upper = time.partition_point(|&x| x <= t).clamp(1, n - 1);
            let i = upper - 1;
            (i, ((t - time[i]) / (time[i + 1] - time[i])).clamp(0.0, 1.0))
        })
        .collect()
}

fn interpolate(values: &[f64], weights: &[(usize, f64)]) -> Vec<f64> {
    weights
        .iter()
        .map(|&(i, w)| values[i] + w * (values[i + 1] - values[i]))
        .collect()
}

/// Per muscle: its outputs on every calibration trial.
type MuscleOutputs = Vec<Arc<MuscleRun>>;

/// Forces (N) at unit gain and normalised fibre lengths of every muscle on every calibration
/// trial, for `variant` (the subject with `theta` applied and unit gains): what `reuse` keeps
/// is not recomputed.
fn muscle_outputs(
    variant: &Subject,
    trials: &[Prepared],
    reuse: &Reuse,
    theta: &[f64],
) -> std::result::Result<MuscleOutputs, String> {
    variant
        .muscles
        .par_iter()
        .enumerate()
        .map(|(i, m)| {
            reuse.outputs(i, theta, || {
                let responses = reuse.responses(i, theta, || {
                    trials
                        .iter()
                        .map(|t| {
                            m.activation
                                .respond(&t.excitation[i], t.rate)
                                .map_err(|e| e.to_string())
                        })
                        .collect()
                })?;
                Ok(trials
                    .iter()
                    .zip(responses.iter())
                    .map(|(t, response)| {
                        let a = m.activation.read(response);
                        let a = interpolate(&a, &t.emg_to_frames);
                        m.unit
                            .force_series(&a, &t.inputs.lengths[i], &t.inputs.velocities[i])
                    })
                    .collect())
            })
        })
        .collect()
}

/// Lengths of the runs of consecutive frame indices in `frames` (a flagged cycle left out
/// breaks a run).
fn unbroken_runs(frames: &[usize]) -> Vec<usize> {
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
fn gain_rows(trials: &[Prepared]) -> usize {
    trials
        .iter()
        .map(|t| t.weights.len() * t.kept_frames.len())
        .sum()
}

/// Fill `column` (one per row) with muscle i's weighted moments at unit gain.
fn fill_gain_column(column: &mut [f64], trials: &[Prepared], outputs: &MuscleOutputs, i: usize) {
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
fn gain_matrix(trials: &[Prepared], outputs: &MuscleOutputs) -> DMatrix<f64> {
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
fn gain_target(trials: &[Prepared]) -> DVector<f64> {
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
fn gain_normal_equations(
    trials: &[Prepared],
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
fn fiber_penalty(outputs: &MuscleOutputs, section: &CalibrationSection) -> f64 {
    let [low, high] = section.fiber_length_range;
    outputs
        .iter()
        .flat_map(|run| run.iter().map(|(_, l)| l))
        .map(|l| {
            let excess: f64 = l
                .iter()
                .map(|&x| (low - x).max(0.0).powi(2) + (x - high).max(0.0).powi(2))
                .sum();
            section.fiber_length_penalty * excess / l.len() as f64
        })
        .sum()
}

#[derive(Debug, Clone)]
struct Evaluation {
    objective: f64,
    residual_sum_of_squares: f64,
    fiber_penalty: f64,
    prior: f64,
    gains: Vec<f64>,
    gains_at_bound: Vec<i8>,
}

struct Problem<'a> {
    subject: &'a Subject,
    variables: &'a [Variable],
    trials: &'a [Prepared],
    section: &'a CalibrationSection,
    reuse: Reuse,
    /// The gain problem's target b (weighted inverse-dynamics moments) and bᵀb.
    target: DVector<f64>,
    target_squared: f64,
}

impl<'a> Problem<'a> {
    fn new(
        subject: &'a Subject,
        variables: &'a [Variable],
        trials: &'a [Prepared],
        section: &'a CalibrationSection,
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
        let population = section.population.unwrap_or((15 * variables.len()).max(10));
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
            trials,
            section,
            reuse,
            target_squared: target.norm_squared(),
            target,
        }
    }

    fn initial_gains(&self) -> Vec<f64> {
        self.subject
            .muscles
            .iter()
            .map(|m| m.unit.parameters.strength_gain)
            .collect()
    }

    /// Best gains for the nonlinear parameters `theta`, and the objective there.
    fn evaluate(&self, theta: &[f64]) -> std::result::Result<Evaluation, String> {
        let n = self.subject.muscles.len();
        let initial_gains = self.initial_gains();
        let [low, high] = self.section.strength_gain_bounds;
        // Forces are proportional to the gains, rigid or elastic: the gain scales the tendon's
        // force as it scales the fibre's (F_max multiplies both sides of the equilibrium), so
        // the fibre length does not depend on it. One exact solve at unit gains.
        let outputs = self.unit_outputs(theta)?;
        let (mut gram, mut atb) = gain_normal_equations(self.trials, &outputs, &self.target);
        let mut btb = self.target_squared;
        let prior = self.section.prior_weight;
        if prior > 0.0 {
            for i in 0..n {
                gram[(i, i)] += prior;
                atb[i] += prior * initial_gains[i];
                btb += prior * initial_gains[i] * initial_gains[i];
            }
        }
        let (lower, upper) = (vec![low; n], vec![high; n]);
        let s = match bounded_least_squares_normal(&gram, &atb, btb, &lower, &upper, None) {
            Some((s, _)) => s,
            // Not certified (e.g. a muscle with no force in any frame): clarabel on A itself.
            None => {
                let mut a = gain_matrix(self.trials, &outputs);
                let mut b = self.target.clone();
                if prior > 0.0 {
                    let rows = a.nrows();
                    let w = prior.sqrt();
                    a = a.resize_vertically(rows + n, 0.0);
                    b = b.resize_vertically(rows + n, 0.0);
                    for i in 0..n {
                        a[(rows + i, i)] = w;
                        b[rows + i] = w * initial_gains[i];
                    }
                }
                bounded_least_squares(&a, &b, &lower, &upper)
                    .map_err(|e: OptimError| e.to_string())?
            }
        };
        let gains = s.x.clone();
        let penalty = fiber_penalty(&outputs, self.section);
        let prior: f64 = self
            .variables
            .iter()
            .zip(theta)
            .map(|(v, x)| {
                self.section.prior_weight * ((x - v.initial) / (v.upper - v.lower)).powi(2)
            })
            .sum();
        let rss = if self.section.prior_weight > 0.0 {
            s.residual_sum_of_squares
                - self.section.prior_weight
                    * gains
                        .iter()
                        .zip(&initial_gains)
                        .map(|(g, g0)| (g - g0).powi(2))
                        .sum::<f64>()
        } else {
            s.residual_sum_of_squares
        };
        Ok(Evaluation {
            objective: s.residual_sum_of_squares + penalty + prior,
            residual_sum_of_squares: rss,
            fiber_penalty: penalty,
            prior,
            gains_at_bound: s.at_bound,
            gains,
        })
    }

    /// Every muscle's outputs at unit gain for the nonlinear parameters `theta`.
    fn unit_outputs(&self, theta: &[f64]) -> std::result::Result<MuscleOutputs, String> {
        let unit_gains = vec![1.0; self.subject.muscles.len()];
        let variant = apply(self.subject, self.variables, theta, Some(&unit_gains))?;
        muscle_outputs(&variant, self.trials, &self.reuse, theta)
    }

    /// Weighted residuals of the calibration trials at (theta, gains).
    fn residuals(&self, theta: &[f64], gains: &[f64]) -> std::result::Result<DVector<f64>, String> {
        let a = gain_matrix(self.trials, &self.unit_outputs(theta)?);
        Ok(a * DVector::from_column_slice(gains) - &self.target)
    }
}

/// The nonlinear parameters by differential evolution (the subject's values first), each
/// candidate with its exact best gains: (best, best objective per generation, evaluations).
/// `progress(step, best)` after each generation (steps 1..=generations) and after the polish
/// (step generations + 1).
fn search(
    problem: &Problem,
    section: &CalibrationSection,
    initial_theta: &[f64],
    initial_objective: f64,
    mut progress: impl FnMut(usize, f64),
) -> (Vec<f64>, Vec<f64>, usize) {
    if problem.variables.is_empty() {
        return (Vec::new(), vec![initial_objective], 1);
    }
    let bounds: Vec<(f64, f64)> = problem
        .variables
        .iter()
        .map(|v| (v.lower, v.upper))
        .collect();
    let settings = de::Settings {
        population: section.population,
        generations: section.generations,
        seed: section.seed,
        ..de::Settings::default()
    };
    let objective = |x: &[f64]| {
        problem
            .evaluate(x)
            .map(|e| e.objective)
            .unwrap_or(f64::INFINITY)
    };
    let outcome = de::minimize(
        objective,
        &bounds,
        &settings,
        Some(initial_theta),
        &mut progress,
    );
    let mut history = outcome.history;
    if !section.polish {
        return (outcome.best, history, outcome.evaluations);
    }
    // Differential evolution's best, polished by a bounded simplex search (as scipy polishes
    // its differential evolution): kept only if better. Three rounds of fresh simplices
    // (steps 5 %, 1 %, 0.2 % of the box): on the lower-limb example the shape factor's optimum
    // is on its bound, where one simplex crawled (objective 2.212679 after 113 evaluations;
    // three rounds: after 89).
    let polished = nelder_mead::minimize(
        objective,
        &bounds,
        &outcome.best,
        &nelder_mead::Settings {
            max_evaluations: 30 * bounds.len(),
            rounds: 3,
            ..nelder_mead::Settings::default()
        },
    );
    let evaluations = outcome.evaluations + polished.evaluations;
    progress(section.generations + 1, polished.value.min(outcome.value));
    if polished.value < outcome.value {
        history.push(polished.value);
        (polished.best, history, evaluations)
    } else {
        history.push(outcome.value);
        (outcome.best, history, evaluations)
    }
}

/// Progress on stderr for `generations` generations and then the polish (step
/// generations + 1): a bar on a terminal, plain lines otherwise.
fn progress_reporter(generations: usize, polish: bool) -> Box<dyn FnMut(usize, f64)> {
    use std::io::IsTerminal;
    let total = generations + polish as usize;
    let step_name = move |step: usize| {
        if step > generations {
            "polish".to_string()
        } else {
            format!("generation {step}/{generations}")
        }
    };
    if std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("calibrating {bar:30} {msg}")
                .expect("valid template"),
        );
        Box::new(move |step, best| {
            bar.set_position(step as u64);
            let next = if step < generations {
                step_name(step + 1)
            } else {
                step_name(generations + 1)
            };
            bar.set_message(format!("{next}, best objective so far {best:.6}"));
            if step >= total {
                bar.finish_and_clear();
            }
        })
    } else {
        Box::new(move |step, best| {
            eprintln!("calibration {}: best objective {best:.6}", step_name(step))
        })
    }
}

/// Everything a calibration needs, read and prepared once.
struct Setup {
    subject: Subject,
    variables: Vec<Variable>,
    trials: Vec<Prepared>,
}

fn prepare(plan: &Plan, section: &CalibrationSection) -> Result<Setup> {
    let config = &plan.config;
    let subject = plan.subject()?.clone();
    let variables = plan
        .calibration
        .as_ref()
        .expect("a calibration plan has [calibration]")
        .variables
        .clone();
    let mut trials = Vec::new();
    for (k, trial) in config.trials.iter().enumerate() {
        if !section.trials.contains(&trial.name) {
            continue;
        }
        let emg = plan.emg(k);
        let inputs = plan.inputs(k).clone();
        let (mut excitation, _) = excitations(&subject, &emg.envelopes)?;
        // Activation needs only a lead-in before the window (time constants ≤ 0.1 s, delays
        // ≤ 0.2 s): simulating from 1 s before it gives the same activation in the window as
        // the whole file, at a fraction of the cost per candidate.
        let lead_in_start = inputs.times[0] - LEAD_IN_S;
        let first = emg.envelopes.time().partition_point(|&t| t < lead_in_start);
        let last = emg
            .envelopes
            .time()
            .partition_point(|&t| t <= inputs.times[inputs.times.len() - 1])
            .min(emg.envelopes.n_rows() - 1);
        let emg_time = emg.envelopes.time()[first..=last].to_vec();
        for e in excitation.iter_mut() {
            *e = e[first..=last].to_vec();
        }
        let cycles = match &config.cycles {
            Some(c) if c.exclude_from_calibration => plan.trials[k].cycles.clone(),
            _ => None,
        };
        let keep = crate::cycles::keep(inputs.times.len(), cycles.as_deref());
        let kept = keep.iter().filter(|k| **k).count();
        if kept == 0 {
            return Err(Error::new(format!(
                "trial '{}': every frame lies in a flagged cycle; nothing is left to calibrate on",
                trial.name
            )));
        }
        let weights: Vec<f64> = inputs
            .inverse_dynamics
            .iter()
            .zip(&inputs.dofs)
            .map(|(m, dof)| {
                let m: Vec<f64> = m.iter().zip(&keep).filter(|(_, k)| **k).map(|(v, _)| *v).collect();
                let mean = m.iter().sum::<f64>() / m.len() as f64;
                let variance = m.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m.len() as f64;
                if variance > 0.0 {
                    Ok(1.0 / (m.len() as f64 * variance).sqrt())
                } else {
                    Err(Error::new(format!("trial '{}': the inverse-dynamics moment of {dof} is constant; it cannot be fitted", trial.name)))
                }
            })
            .collect::<Result<_>>()?;
        let cycles = cycles.map(|c| (c.len(), c.iter().filter(|c| c.flag.is_some()).count()));
        let emg_to_frames = interpolation_weights(&emg_time, &inputs.times);
        let kept_frames: Vec<usize> = (0..keep.len()).filter(|&f| keep[f]).collect();
        let weighted_arms = weights
            .iter()
            .enumerate()
            .map(|(j, w)| {
                inputs.moment_arms[j]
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
                    .map(|&f| w * inputs.inverse_dynamics[j][f])
                    .collect()
            })
            .collect();
        trials.push(Prepared {
            name: trial.name.clone(),
            inputs,
            excitation,
            emg_to_frames,
            kept_frames,
            weighted_arms,
            weighted_moments,
            rate: emg.sampling_rate,
            weights,
            cycles,
        });
    }
    Ok(Setup {
        subject,
        variables,
        trials,
    })
}

/// Calibrate a plan built for [`crate::plan::Purpose::Calibrate`]; returns the summary
/// `myodyn calibrate` prints.
pub fn calibrate(plan: &Plan) -> Result<String> {
    let started = Instant::now();
    let config = &plan.config;
    let section = config
        .calibration
        .as_ref()
        .expect("a calibration plan has [calibration]");
    let (low, high) = plan
        .calibration
        .as_ref()
        .expect("a calibration plan has [calibration]")
        .strength_gain_bounds;
    let Setup {
        subject,
        variables,
        trials,
    } = prepare(plan, section)?;
    let elastic = subject
        .muscles
        .iter()
        .any(|m| m.unit.parameters.tendon == Tendon::Elastic);
    let problem = Problem::new(&subject, &variables, &trials, section);
    let initial_theta: Vec<f64> = variables.iter().map(|v| v.initial).collect();
    let initial = problem.evaluate(&initial_theta).map_err(Error::new)?;
    // The subject as given (its own gains): where calibration starts from.
    let as_given = problem
        .residuals(&initial_theta, &problem.initial_gains())
        .map_err(Error::new)?
        .norm_squared();
    let search_started = Instant::now();
    let (theta, history, evaluations) = search(
        &problem,
        section,
        &initial_theta,
        initial.objective,
        progress_reporter(section.generations, section.polish),
    );
    let best = problem.evaluate(&theta).map_err(Error::new)?;
    let search_seconds = search_started.elapsed().as_secs_f64();

    // Identifiability from the Jacobian of the weighted residuals in all parameters.
    let residual = problem.residuals(&theta, &best.gains).map_err(Error::new)?;
    let mut columns: Vec<DVector<f64>> = Vec::new();
    for i in 0..best.gains.len() {
        let h = 1e-6 * best.gains[i].max(1e-3);
        let mut up = best.gains.clone();
        up[i] += h;
        let mut down = best.gains.clone();
        down[i] -= h;
        let r_up = problem.residuals(&theta, &up).map_err(Error::new)?;
        let r_down = problem.residuals(&theta, &down).map_err(Error::new)?;
        columns.push((r_up - r_down) / (2.0 * h));
    }
    for (k, v) in variables.iter().enumerate() {
        let h = 1e-4 * (v.upper - v.lower);
        let mut up = theta.clone();
        up[k] = (theta[k] + h).min(v.upper);
        let mut down = theta.clone();
        down[k] = (theta[k] - h).max(v.lower);
        let r_up = problem.residuals(&up, &best.gains).map_err(Error::new)?;
        let r_down = problem.residuals(&down, &best.gains).map_err(Error::new)?;
        columns.push((r_up - r_down) / (up[k] - down[k]));
    }
    let jacobian = DMatrix::from_columns(&columns);
    let ident = identifiability(
        &jacobian,
        residual.norm_squared(),
        section.correlation_threshold,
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

    let names = subject.muscle_names();
    let mut labels: Vec<String> = names.iter().map(|n| format!("strength_gain {n}")).collect();
    labels.extend(variables.iter().map(|v| v.label.clone()));
    let mut values = best.gains.clone();
    values.extend(theta.iter().copied());
    let mut initials = problem.initial_gains();
    initials.extend(variables.iter().map(|v| v.initial));
    let mut bounds: Vec<(f64, f64)> = vec![(low, high); names.len()];
    bounds.extend(variables.iter().map(|v| (v.lower, v.upper)));
    let at_bound: Vec<bool> = (0..values.len())
        .map(|k| {
            if k < names.len() {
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
        warnings.push(format!(
            "{} and {} cannot be told apart by these data (correlation {r:.3})",
            labels[*i], labels[*j]
        ));
    }
    // A parameter in no flagged pair can still be a near-combination of several others.
    let in_pair = |k: usize| {
        ident
            .correlated_pairs
            .iter()
            .any(|(i, j, _)| *i == k || *j == k)
    };
    let shares_the_work: Vec<bool> = (0..values.len())
        .map(|k| !in_pair(k) && ident.multiple_correlations[k] > section.correlation_threshold)
        .collect();
    for k in (0..values.len()).filter(|&k| shares_the_work[k]) {
        let mut partners: Vec<(usize, f64)> = (0..values.len())
            .filter(|&o| o != k)
            .map(|o| (o, ident.correlations[k][o]))
            .collect();
        partners.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
        warnings.push(format!(
            "{} is determined only together with the others (multiple correlation {:.3}; most with {})",
            labels[k],
            ident.multiple_correlations[k],
            partners
                .iter()
                .take(3)
                .map(|(o, r)| format!("{} r = {r:.3}", labels[*o]))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let poorly_determined: Vec<bool> = (0..values.len())
        .map(|k| {
            let half_width = 1.96 * standard_errors[k];
            !at_bound[k]
                && (half_width.is_nan()
                    || half_width > section.relative_ci_threshold * values[k].abs())
        })
        .collect();
    // Why a value should not be read as the truth (details in the warnings).
    let flags: Vec<Vec<&str>> = (0..values.len())
        .map(|k| {
            let mut f = Vec::new();
            if at_bound[k] {
                f.push("at bound");
            }
            if in_pair(k) || shares_the_work[k] {
                f.push("not identifiable");
            }
            if poorly_determined[k] {
                f.push("poorly determined");
            }
            f
        })
        .collect();
    for k in (0..values.len()).filter(|&k| poorly_determined[k]) {
        warnings.push(format!(
            "{} is poorly determined by these data (95 % CI ±{:.4}, {:.0} % of its value)",
            labels[k],
            1.96 * standard_errors[k],
            100.0 * 1.96 * standard_errors[k] / values[k].abs()
        ));
    }
    for (k, &b) in at_bound.iter().enumerate() {
        if b {
            warnings.push(format!(
                "{} ended at a bound ({:.4}; bounds [{}, {}])",
                labels[k], values[k], bounds[k].0, bounds[k].1
            ));
        }
    }
    if ident.condition_number > 1e6 {
        warnings.push(format!(
            "the problem is ill-conditioned (condition number {:.3e})",
            ident.condition_number
        ));
    }

    // The calibrated subject, with what calibration found written beside each value.
    let calibrated = apply(&subject, &variables, &theta, Some(&best.gains)).map_err(Error::new)?;
    let mut comments: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let correlated_with = |k: usize| -> Vec<String> {
        ident
            .correlated_pairs
            .iter()
            .filter(|(i, j, _)| *i == k || *j == k)
            .map(|(i, j, r)| format!("{} (r = {r:.3})", labels[if *i == k { *j } else { *i }]))
            .collect()
    };
    for (i, n) in names.iter().enumerate() {
        let mut line =
            format!(
            "calibrated strength_gain {:.6} (initial {}, bounds [{low}, {high}], 95 % CI ±{:.4})",
            values[i], initials[i], 1.96 * standard_errors[i]
        );
        if at_bound[i] {
            line.push_str(", AT BOUND");
        }
        let with = correlated_with(i);
        if !with.is_empty() {
            line.push_str(&format!(
                ", NOT IDENTIFIABLE apart from {}",
                with.join(", ")
            ));
        }
        if shares_the_work[i] {
            line.push_str(&format!(
                ", NOT IDENTIFIABLE on its own (multiple correlation {:.3})",
                ident.multiple_correlations[i]
            ));
        }
        if poorly_determined[i] {
            line.push_str(", POORLY DETERMINED");
        }
        comments.entry(n.clone()).or_default().push(line);
    }
    let mut header = vec![
        format!("Calibrated by `myodyn calibrate {}` on trials {}.", config.source.display(), section.trials.join(", ")),
        format!("Objective {:.6} (moments {:.6}, fibre-length penalty {:.6}, prior {:.6}); the subject as given: moments {:.6}.", best.objective, best.residual_sum_of_squares, best.fiber_penalty, best.prior, as_given),
    ];
    for (k, v) in variables.iter().enumerate() {
        let index = names.len() + k;
        header.push(format!(
            "{}: {:.6} (initial {}, bounds [{}, {}], 95 % CI ±{:.4}){}",
            v.label,
            theta[k],
            v.initial,
            v.lower,
            v.upper,
            1.96 * standard_errors[index],
            if at_bound[index] { ", AT BOUND" } else { "" }
        ));
    }
    for w in &warnings {
        header.push(format!("warning: {w}"));
    }
    let toml = subject_to_toml(&calibrated, &header, &comments);
    let dir = &config.output.dir;
    // The calibrated model on every trial, before anything is written: a failing validation
    // run leaves the folder as it was.
    let driven = drive(plan, &calibrated)?;
    let parameters_json: Vec<serde_json::Value> = (0..values.len())
        .map(|k| {
            serde_json::json!({
                "parameter": labels[k],
                "initial": initials[k],
                "calibrated": values[k],
                "lower": bounds[k].0,
                "upper": bounds[k].1,
                "at_bound": at_bound[k],
                "standard_error": standard_errors[k],
                "standard_error_if_independent": ident.standard_errors[k],
                "multiple_correlation": ident.multiple_correlations[k],
                "poorly_determined": poorly_determined[k],
                "flags": flags[k],
                "ci95_half_width": 1.96 * standard_errors[k],
            })
        })
        .collect();
    let residuals = residual.len() as f64;
    let summary_json = serde_json::json!({
        "config": config.source,
        "standard_errors": {
            "method": "Newey–West (Bartlett window), residual series per trial and dof",
            "lags": robust.lags,
            "lag1_autocorrelation": robust.lag1_autocorrelation,
        },
        "calibration_trials": section.trials,
        "objective": best.objective,
        "objective_initial": as_given,
        "objective_initial_with_best_gains": initial.objective,
        "moment_term": best.residual_sum_of_squares,
        "fiber_length_penalty": best.fiber_penalty,
        "prior": best.prior,
        "evaluations": evaluations,
        "muscle_runs_computed": problem.reuse.computed.load(std::sync::atomic::Ordering::Relaxed),
        "muscle_runs_reused": problem.reuse.reused.load(std::sync::atomic::Ordering::Relaxed),
        "objective_history": history,
        "seconds": started.elapsed().as_secs_f64(),
        "search_seconds": search_seconds,
        "tendon": if elastic { "elastic: forces are exactly proportional to the gains (the gain scales tendon and fibre force alike), one exact bounded least squares per candidate" } else { "rigid: gains by one exact bounded least squares per candidate" },
        "parameters": parameters_json,
        "condition_number": ident.condition_number,
        "correlated_pairs": ident.correlated_pairs.iter().map(|(i, j, r)| serde_json::json!({"a": labels[*i], "b": labels[*j], "correlation": r})).collect::<Vec<_>>(),
        "residuals": residuals,
        "aic": ident.aic,
        "bic": ident.bic,
        "warnings": warnings,
        "flagged_cycles_excluded": trials.iter().filter_map(|t| t.cycles.map(|(count, flagged)| serde_json::json!({"trial": t.name, "cycles": count, "flagged_and_excluded": flagged}))).collect::<Vec<_>>(),
    });
    let text =
        serde_json::to_string_pretty(&summary_json).map_err(|e| Error::new(e.to_string()))?;
    let calibration_seconds = started.elapsed().as_secs_f64();

    let mut out = format!(
        "myodyn calibrate '{}': {} parameter(s) on {} trial(s), {evaluations} evaluations, {calibration_seconds:.2} s ({search_seconds:.2} s in the search)\n\n{:<40} {:>10} {:>10} {:>18} {:>10}\n",
        config.run_name(),
        values.len(),
        trials.len(),
        "parameter",
        "initial",
        "calibrated",
        "bounds",
        "95% CI ±"
    );
    for k in 0..values.len() {
        out.push_str(&format!(
            "{:<40} {:>10.4} {:>10.4} {:>18} {:>10.4}{}\n",
            labels[k],
            initials[k],
            values[k],
            format!("[{:.3}, {:.3}]", bounds[k].0, bounds[k].1),
            1.96 * standard_errors[k],
            if flags[k].is_empty() {
                String::new()
            } else {
                format!("  {}", flags[k].join(", "))
            }
        ));
    }
    out.push_str(&format!(
        "\nobjective {:.6} = moments {:.6} + fibre-length penalty {:.6} + prior {:.6} (the subject as given: moments {:.6}); condition number {:.3e}; AIC {:.1}; BIC {:.1}\n",
        best.objective, best.residual_sum_of_squares, best.fiber_penalty, best.prior, as_given, ident.condition_number, ident.aic, ident.bic
    ));
    for w in &warnings {
        out.push_str(&format!("warning: {w}\n"));
    }
    for t in trials.iter() {
        if let Some((count, flagged)) = t.cycles {
            out.push_str(&format!(
                "{}: {flagged} of {count} cycles flagged by [cycles] and left out of the objective\n",
                t.name
            ));
        }
    }
    out.push_str(&format!(
        "wrote {} and {}\n\n",
        dir.join("calibrated_subject.toml").display(),
        dir.join("calibration.json").display()
    ));
    let roles: BTreeMap<String, String> = config
        .trials
        .iter()
        .map(|t| {
            (
                t.name.clone(),
                if section.trials.contains(&t.name) {
                    "calibration".to_string()
                } else {
                    "validation".to_string()
                },
            )
        })
        .collect();
    write_atomic(&dir.join("calibrated_subject.toml"), toml.as_bytes())?;
    write_atomic(&dir.join("calibration.json"), text.as_bytes())?;
    out.push_str(&write_driven(plan, &driven, Some(&roles))?);
    Ok(out)
}

/// Timing of one calibration method.
#[derive(Debug, Clone)]
pub struct MethodTiming {
    pub method: &'static str,
    pub seconds: f64,
    pub evaluations: usize,
    pub objective: f64,
}

/// The benchmark of docs/PERFORMANCE.md: myodyn's calibration (exact gains inside,
/// differential evolution outside) against a CEINMS-style simulated annealing over every
/// parameter at once, stopped when it reaches myodyn's objective (+0.1 %) or `max_evaluations`.
/// With `baselines` false, only myodyn's method is timed.
pub fn benchmark(
    plan: &Plan,
    max_evaluations: usize,
    baselines: bool,
) -> Result<Vec<MethodTiming>> {
    let section = plan
        .config
        .calibration
        .as_ref()
        .ok_or_else(|| Error::in_file(&plan.config.source, "no [calibration] table"))?;
    let setup = prepare(plan, section)?;
    let problem = Problem::new(&setup.subject, &setup.variables, &setup.trials, section);
    let initial_theta: Vec<f64> = setup.variables.iter().map(|v| v.initial).collect();
    let started = Instant::now();
    let (theta, _, evaluations) = search(&problem, section, &initial_theta, f64::NAN, |_, _| {});
    let best = problem.evaluate(&theta).map_err(Error::new)?;
    let ours = MethodTiming {
        method: "myodyn: exact bounded least squares for gains + differential evolution",
        seconds: started.elapsed().as_secs_f64(),
        evaluations,
        objective: best.objective,
    };
    if !baselines {
        return Ok(vec![ours]);
    }
    // Simulated annealing over gains and nonlinear parameters jointly, on the same objective
    // (moment term + fibre-length penalty; no prior).
    let n = setup.subject.muscles.len();
    let [low, high] = section.strength_gain_bounds;
    let mut bounds: Vec<(f64, f64)> = vec![(low, high); n];
    bounds.extend(setup.variables.iter().map(|v| (v.lower, v.upper)));
    let mut start = problem.initial_gains();
    start.extend(initial_theta.iter().copied());
    let anneal = |problem: &Problem, method: &'static str| -> MethodTiming {
        let objective = |x: &[f64]| -> f64 {
            let (gains, theta) = x.split_at(n);
            let Ok(outputs) = problem.unit_outputs(theta) else {
                return f64::INFINITY;
            };
            let a = gain_matrix(problem.trials, &outputs);
            let moments = a * DVector::from_column_slice(gains) - &problem.target;
            let penalty = fiber_penalty(&outputs, section);
            moments.norm_squared() + penalty
        };
        let started = Instant::now();
        let settings = myodyn_optim::anneal::Settings {
            initial_temperature: objective(&start).max(1e-6),
            cooling: 0.85,
            sweeps_per_stage: 5,
            max_evaluations,
            target: best.objective * 1.001,
            seed: section.seed,
        };
        let annealed = myodyn_optim::anneal::minimize(objective, &bounds, &start, &settings);
        MethodTiming {
            method,
            seconds: started.elapsed().as_secs_f64(),
            evaluations: annealed.evaluations,
            objective: annealed.value,
        }
    };
    // CEINMS evaluates every muscle at every step; the second run lets the annealing reuse
    // unchanged muscles as myodyn does (a move of one gain then recomputes nothing).
    let mut ceinms = Problem::new(&setup.subject, &setup.variables, &setup.trials, section);
    ceinms.reuse = ceinms.reuse.disabled();
    let baseline = anneal(
        &ceinms,
        "CEINMS-style simulated annealing over all parameters",
    );
    let fresh = Problem::new(&setup.subject, &setup.variables, &setup.trials, section);
    let with_reuse = anneal(&fresh, "the same annealing, reusing unchanged muscles");
    Ok(vec![ours, baseline, with_reuse])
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
