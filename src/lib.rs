//! # myodyn — from lab recordings to muscle forces
//!
//! The root package: the pipeline as a library, and the thin `myodyn` command on top of it.
//! Each stage lives in a crate of its own: `myodyn-io` (files and configuration),
//! `myodyn-emg` (EMG conditioning), `myodyn-activation`, `myodyn-muscle`, `myodyn-model`,
//! `myodyn-optim`, `myodyn-report`.
//!
//! The modules form layers that only look down (docs/architecture.md):
//! `pipeline` (dispatch) → `plan` (a configuration validated against its data) → `modes`
//! (emg, EMG-driven, static optimisation, EMG-assisted, calibration) → `trial`, `output`,
//! `cycles`, `emg_stage`, `report` → the stage crates. Beside the pipeline: `simulate`, `stability`,
//! `paths` (fitted muscle paths), `curves`, and above it all `study` (many subjects and variants).

#![warn(missing_docs)]

pub mod curves;
pub mod cycles;
pub mod emg_stage;
pub mod error;
pub mod import;
pub mod modes;
pub mod output;
pub mod parameters;
pub mod paths;
pub mod pipeline;
pub mod plan;
pub mod report;
pub mod simulate;
pub mod stability;
pub mod study;
pub mod study_report;
pub mod trial;

pub use error::{Error, Result};
pub use modes::calibrate;
