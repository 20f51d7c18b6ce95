//! Dispatch: a configuration's plan to the mode that runs it.

use crate::error::Result;
use crate::output::Outcome;
use crate::plan::{Plan, Purpose};
use myodyn_io::config::{Config, Mode};

/// Run a configuration; returns the text summary that `myodyn run` prints.
pub fn run(config: &Config) -> Result<String> {
    run_plan(&Plan::build(config.clone(), Purpose::Run)?)
}

/// Run a plan built for [`Purpose::Run`]: compute everything, then write the run folder.
pub fn run_plan(plan: &Plan) -> Result<String> {
    write(plan, &compute(plan)?)
}

/// Compute a plan built for [`Purpose::Run`] in its mode, writing nothing.
pub fn compute(plan: &Plan) -> Result<Outcome> {
    match plan.config.run.mode {
        Mode::Emg => crate::modes::emg::compute(plan),
        Mode::EmgDriven => crate::modes::driven::compute(plan),
        Mode::StaticOptimization => crate::modes::static_opt::compute(plan),
        Mode::EmgAssisted => crate::modes::static_opt::compute_assisted(plan),
    }
}

/// Write an outcome into the plan's output folder; returns the summary to print.
pub fn write(plan: &Plan, outcome: &Outcome) -> Result<String> {
    crate::output::write(&plan.config.output.dir, plan.config.output.format, outcome)
}

/// Calibrate a configuration (`myodyn calibrate`); returns the text summary it prints.
pub fn calibrate(config: &Config) -> Result<String> {
    let plan = Plan::build(config.clone(), Purpose::Calibrate)?;
    write(&plan, &crate::modes::calibrate::calibrate(&plan)?)
}

/// `myodyn check`: build the plan that `run` would build, and print it.
pub fn check(config: &Config) -> Result<String> {
    Ok(Plan::build(config.clone(), Purpose::Run)?.summary())
}
