//! # myodyn — from lab recordings to muscle forces
//!
//! The root package: the `myodyn` command and the pipeline that wires the stage crates
//! together from a configuration file. Each stage lives in a crate of its own:
//! `myodyn-io` (files and configuration), `myodyn-emg` (EMG conditioning),
//! `myodyn-activation`, `myodyn-muscle`, `myodyn-model`, `myodyn-optim`, `myodyn-report`.

pub mod calibrate;
pub mod curves;
pub mod cycles;
pub mod driven;
pub mod emg_stage;
pub mod pipeline;
pub mod report;
pub mod reuse;
pub mod simulate;
pub mod static_opt;
