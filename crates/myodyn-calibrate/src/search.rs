//! The search over the nonlinear parameters: differential evolution, then a bounded
//! Nelder–Mead polish.

use crate::problem::Problem;
use crate::CalibrationSettings;
use myodyn_optim::{de, nelder_mead};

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
    progress(settings.generations + 1, polished.value.min(outcome.value));
    if polished.value < outcome.value {
        history.push(polished.value);
        (polished.best, history, evaluations)
    } else {
        history.push(outcome.value);
        (outcome.best, history, evaluations)
    }
}
