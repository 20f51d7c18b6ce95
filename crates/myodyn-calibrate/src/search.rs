//! The search over the nonlinear parameters: differential evolution, then a polish by projected
//! BFGS and a bounded Nelder–Mead simplex.

use crate::problem::Problem;
use crate::CalibrationSettings;
use myodyn_optim::{de, nelder_mead, quasi_newton};

/// The nonlinear parameters by differential evolution (the subject's values first), each
/// candidate with its exact best gains: (best, best objective per generation, evaluations).
/// `progress(step, best)` after each generation (steps 1..=generations) and after the polish
/// (step generations + 1).
pub fn search(
    problem: &Problem,
    settings: &CalibrationSettings,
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
    let de_settings = de::Settings {
        population: settings.population,
        generations: settings.generations,
        seed: settings.seed,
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
        &de_settings,
        Some(initial_theta),
        &mut progress,
    );
    let mut history = outcome.history;
    if !settings.polish {
        return (outcome.best, history, outcome.evaluations);
    }
    // Differential evolution's best, polished (as scipy polishes its differential evolution):
    // first by projected BFGS with forward-difference gradients, which follows the long curved
    // valleys of these objectives (on the lower-limb example the activation time constant
    // traded against the delay: a simplex of 480 evaluations stopped at objectives 0.523–0.564
    // depending on the seed, BFGS reaches 0.5071–0.5072 from every seed in 1000–1300), then by
    // a bounded simplex search from its point, which does not need the objective to be smooth
    // (elastic tendons, a kink where an activation crosses its minimum): three rounds of fresh
    // simplices (steps 5 %, 1 %, 0.2 % of the box; a simplex projected onto a bound crawls),
    // 10 evaluations per parameter in all — after BFGS it only has to step over a kink. Each
    // is kept only if better.
    let quasi_newton = quasi_newton::minimize(
        objective,
        &bounds,
        &outcome.best,
        &quasi_newton::Settings {
            max_evaluations: 150 * bounds.len(),
            ..quasi_newton::Settings::default()
        },
    );
    let start = if quasi_newton.value < outcome.value {
        &quasi_newton.best
    } else {
        &outcome.best
    };
    let simplex = nelder_mead::minimize(
        objective,
        &bounds,
        start,
        &nelder_mead::Settings {
            max_evaluations: 10 * bounds.len(),
            rounds: 3,
            ..nelder_mead::Settings::default()
        },
    );
    let evaluations = outcome.evaluations + quasi_newton.evaluations + simplex.evaluations;
    let polished = if simplex.value < quasi_newton.value {
        simplex
    } else {
        quasi_newton
    };
    progress(settings.generations + 1, polished.value.min(outcome.value));
    if polished.value < outcome.value {
        history.push(polished.value);
        (polished.best, history, evaluations)
    } else {
        history.push(outcome.value);
        (outcome.best, history, evaluations)
    }
}
