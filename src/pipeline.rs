//! Dispatch: a configuration's plan to the mode that runs it.

use crate::error::Result;
use crate::plan::{Plan, Purpose};
use myodyn_io::config::{Config, Mode};

/// Run a configuration; returns the text summary that `myodyn run` prints.
pub fn run(config: &Config) -> Result<String> {
    run_plan(&Plan::build(config.clone(), Purpose::Run)?)
}

/// Run a plan built for [`Purpose::Run`].
pub fn run_plan(plan: &Plan) -> Result<String> {
    match plan.config.run.mode {
        Mode::Emg => crate::modes::emg::run(plan),
        Mode::EmgDriven => crate::modes::driven::run(plan),
        Mode::StaticOptimization => crate::modes::static_opt::run(plan),
        Mode::EmgAssisted => crate::modes::static_opt::run_assisted(plan),
    }
}

/// Calibrate a configuration (`myodyn calibrate`); returns the text summary it prints.
pub fn calibrate(config: &Config) -> Result<String> {
    crate::modes::calibrate::calibrate(&Plan::build(config.clone(), Purpose::Calibrate)?)
}

/// `myodyn check`: build the plan that `run` would build, and print it.
pub fn check(config: &Config) -> Result<String> {
    Ok(Plan::build(config.clone(), Purpose::Run)?.summary())
}
