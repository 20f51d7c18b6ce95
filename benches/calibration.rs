//! Calibration benchmark (run with `cargo bench --bench calibration`): the vilimek elbow
//! (7 muscles, 4 trials, 2 for calibration) simulated with `myodyn simulate`, and the lower-limb
//! gait example (11 muscles, walk36 10 s + run81 20 s at 100 Hz; gains + delay + shape factor +
//! tendon-slack scale) with rigid, quasi-static elastic and dynamic elastic tendons (fibre
//! dynamics), calibrated by myodyn's method and by
//! a CEINMS-style simulated annealing baseline on the same objective. Figures go in
//! docs/PERFORMANCE.md.
//!
//! Arguments (after `--`): words that a case's name must contain (e.g. `rigid`), and
//! `--no-baseline` to time myodyn's method alone (best of five, for quick checks).

use myodyn::plan::Plan;
use myodyn_calibrate::problem::{fiber_penalty, gain_matrix};
use myodyn_calibrate::search::search;
use myodyn_calibrate::Problem;
use myodyn_io::config::Config;
use nalgebra::DVector;
use std::path::Path;
use std::time::Instant;

/// One method's time to its objective.
struct MethodTiming {
    method: &'static str,
    seconds: f64,
    evaluations: usize,
    objective: f64,
}

fn benchmark(plan: &Plan, max_evaluations: usize, baselines: bool) -> Vec<MethodTiming> {
    let setup = myodyn::calibrate::setup(plan).unwrap();
    let section = &setup.settings;
    let problem = Problem::new(&setup.subject, &setup.variables, &setup.trials, section);
    let initial_theta: Vec<f64> = setup.variables.iter().map(|v| v.initial).collect();
    let started = Instant::now();
    let (theta, _, evaluations) = search(&problem, section, &initial_theta, f64::NAN, |_, _| {});
    let best = problem.evaluate(&theta).unwrap();
    let ours = MethodTiming {
        method: "myodyn: exact bounded least squares for gains + differential evolution",
        seconds: started.elapsed().as_secs_f64(),
        evaluations,
        objective: best.objective,
    };
    if !baselines {
        return vec![ours];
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
    vec![ours, baseline, with_reuse]
}

fn main() {
    let arguments: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let baselines = !arguments.iter().any(|a| a == "--no-baseline");
    let words: Vec<&String> = arguments.iter().filter(|a| !a.starts_with("--")).collect();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join("myodyn-calibration-bench");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let cases: [(&str, &str); 2] = [
        ("gains only", ""),
        (
            "gains + fall time constant",
            "\n[[calibration.parameter]]\nname = \"fall_time_constant_s\"\nbounds = [0.03, 0.12]\n",
        ),
    ];
    let text = std::fs::read_to_string(root.join("configs/vilimek_elbow.toml"))
        .unwrap()
        .replace(
            "\"../runs/vilimek_sim/",
            &format!("\"{}/sim/", dir.display()),
        )
        .replace(
            "\"../runs/vilimek_elbow\"",
            &format!("\"{}/out\"", dir.display()),
        )
        .replace(
            "\"subjects/",
            &format!("\"{}/configs/subjects/", root.display()),
        );
    let base = dir.join("base.toml");
    std::fs::write(&base, &text).unwrap();
    let config = Config::load(&base).unwrap();
    myodyn::simulate::simulate(&config, &dir.join("sim")).unwrap();
    let mut runs: Vec<(String, Config, usize)> = Vec::new();
    for (name, extra) in cases {
        let path = dir.join("case.toml");
        std::fs::write(
            &path,
            text.replace(
                "strength_gain_bounds = [0.3, 3.0]\n",
                &format!("strength_gain_bounds = [0.3, 3.0]\ngenerations = 20\n{extra}"),
            ),
        )
        .unwrap();
        runs.push((
            format!("vilimek elbow, {name}"),
            Config::load(&path).unwrap(),
            20_000,
        ));
    }
    let gait = std::fs::read_to_string(root.join("configs/gait_lowerlimb.toml")).unwrap();
    for (name, tendon, cap) in [
        ("rigid tendons", "tendon = \"rigid\"", 20_000),
        (
            "quasi-static elastic tendons",
            "tendon = \"quasi_static\"",
            1_000,
        ),
        ("dynamic elastic tendons", "tendon = \"elastic\"", 1_000),
    ] {
        let text = gait
            .replace("tendon = \"rigid\"", tendon)
            .replace("\"../", &format!("\"{}/", root.display()))
            .replace(
                "\"subjects/",
                &format!("\"{}/configs/subjects/", root.display()),
            );
        let path = dir.join(format!("gait_{}.toml", runs.len()));
        std::fs::write(&path, text).unwrap();
        runs.push((
            format!("lower limb, {name}"),
            Config::load(&path).unwrap(),
            cap,
        ));
    }
    for (name, config, cap) in runs {
        if !words.iter().all(|w| name.contains(w.as_str())) {
            continue;
        }
        // Best of three for myodyn's method (five without the baselines); the baseline once
        // (it is slow).
        let plan =
            myodyn::plan::Plan::build(config.clone(), myodyn::plan::Purpose::Calibrate).unwrap();
        let result = benchmark(&plan, cap, baselines);
        let mut best_ours = result[0].seconds;
        for _ in 0..if baselines { 2 } else { 4 } {
            let again = benchmark(&plan, cap, false);
            best_ours = best_ours.min(again[0].seconds);
        }
        println!("{name}:");
        println!(
            "  {:<75} {:>8.3} s {:>7} evaluations  objective {:.6}",
            result[0].method, best_ours, result[0].evaluations, result[0].objective
        );
        for r in &result[1..] {
            println!(
                "  {:<75} {:>8.3} s {:>7} evaluations  objective {:.6}",
                r.method, r.seconds, r.evaluations, r.objective
            );
        }
        if baselines {
            println!(
                "  time ratio (baseline / myodyn): {:.0}×",
                result[1].seconds / best_ours
            );
        }
    }
}
