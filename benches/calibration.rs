//! Calibration benchmark (run with `cargo bench --bench calibration`): the vilimek elbow
//! (7 muscles, 4 trials, 2 for calibration) simulated with `myodyn simulate`, and the lower-limb
//! gait example (11 muscles, walk36 10 s + run81 20 s at 100 Hz; gains + delay + shape factor +
//! tendon-slack scale) with rigid and with elastic tendons, calibrated by myodyn's method and by
//! a CEINMS-style simulated annealing baseline on the same objective. Figures go in
//! docs/PERFORMANCE.md.
//!
//! Arguments (after `--`): words that a case's name must contain (e.g. `rigid`), and
//! `--no-baseline` to time myodyn's method alone (best of five, for quick checks).

use myodyn_io::config::Config;
use std::path::Path;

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
        ("elastic tendons", "", 1_000),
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
        let result = myodyn::calibrate::benchmark(&plan, cap, baselines).unwrap();
        let mut best_ours = result[0].seconds;
        for _ in 0..if baselines { 2 } else { 4 } {
            let again = myodyn::calibrate::benchmark(&plan, cap, false).unwrap();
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
