//! The ways through the muscles: each mode takes a [`crate::plan::Plan`] (inputs read and
//! validated) and computes its results before anything is written.

pub mod calibrate;
pub mod driven;
pub mod emg;
pub mod static_opt;
