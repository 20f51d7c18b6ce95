//! Calibrate the seed's seven-muscle elbow from Rust, without the command line: make the
//! synthetic dataset with known truth, build the plan of `configs/vilimek_elbow.toml`,
//! calibrate, and read the typed estimates and warnings.
//!
//! ```sh
//! cargo run --release --example calibrate_elbow
//! ```

use myodyn::plan::{Plan, Purpose};
use myodyn_io::config::Config;
use std::path::Path;

fn main() -> Result<(), myodyn::Error> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = Config::load(&root.join("configs/vilimek_elbow.toml"))?;
    // The configuration's trials read runs/vilimek_sim: the dataset is made there.
    let dataset = root.join("runs/vilimek_sim");
    myodyn::simulate::simulate(&config, &dataset)?;
    let truth = config
        .simulation
        .as_ref()
        .map(|s| s.true_strength_gain.clone())
        .unwrap_or_default();

    // Every input read and checked once; then the calibration stage on typed trials.
    let plan = Plan::build(config, Purpose::Calibrate)?;
    let setup = myodyn::calibrate::setup(&plan)?;
    let calibration = myodyn_calibrate::calibrate(
        &setup.subject,
        &setup.variables,
        &setup.trials,
        &setup.settings,
        |_, _| {},
    )
    .map_err(|source| myodyn::Error::Calibration {
        config: plan.config.source.clone(),
        source,
    })?;

    println!(
        "{:<24} {:>10} {:>8} {:>10}  flags",
        "estimate", "calibrated", "truth", "95% CI ±"
    );
    for (k, estimate) in calibration.parameters.iter().enumerate() {
        // The first estimates are the strength gains, in subject order.
        let truth = setup
            .subject
            .muscles
            .get(k)
            .map(|m| format!("{:.3}", truth.get(m.name()).copied().unwrap_or(1.0)))
            .unwrap_or_else(|| "-".into());
        println!(
            "{:<24} {:>10.4} {:>8} {:>10.4}  {}",
            estimate.parameter,
            estimate.calibrated,
            truth,
            estimate.ci95_half_width,
            estimate.flags.join(", ")
        );
    }
    for warning in &calibration.warnings {
        println!("warning: {warning}");
    }
    println!(
        "objective {:.6} after {} evaluations ({:.3} s)",
        calibration.objective, calibration.evaluations, calibration.search_seconds
    );
    Ok(())
}
