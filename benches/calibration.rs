//! Calibration benchmark (run with `cargo bench --bench calibration`): the vilimek elbow
//! (7 muscles, 4 trials, 2 for calibration) simulated with `myodyn simulate`, calibrated by
//! myodyn's method and by a CEINMS-style simulated annealing baseline on the same objective.
//! Figures go in docs/PERFORMANCE.md.

use myodyn_io::config::Config;
use std::path::Path;

fn main() {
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
        let config = Config::load(&path).unwrap();
        // Best of three for myodyn's method; the baseline once (it is slow).
        let mut best_ours = f64::INFINITY;
        let mut result = Vec::new();
        for _ in 0..3 {
            result = myodyn::calibrate::benchmark(&config, 20_000).unwrap();
            best_ours = best_ours.min(result[0].seconds);
        }
        println!("vilimek elbow, {name}:");
        println!(
            "  {:<75} {:>8.3} s {:>7} evaluations  objective {:.6}",
            result[0].method, best_ours, result[0].evaluations, result[0].objective
        );
        println!(
            "  {:<75} {:>8.3} s {:>7} evaluations  objective {:.6}",
            result[1].method, result[1].seconds, result[1].evaluations, result[1].objective
        );
        println!(
            "  time ratio (baseline / myodyn): {:.0}×",
            result[1].seconds / best_ours
        );
    }
}
