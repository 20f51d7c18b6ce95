//! # myodyn-muscle — one Hill-type muscle-tendon unit
//!
//! Stage of the myodyn flow from activation to force: given activation, muscle-tendon length
//! and lengthening speed, [`MuscleTendonUnit::evaluate`] returns the whole state — fibre length
//! and velocity, pennation, active, passive and total fibre force, tendon force and the unit's
//! stiffness dF/dl_MT — with flags for what went wrong (no equilibrium, a fibre length outside
//! the curves' range, a negative-stiffness region), never a silent zero.
//!
//! F_MT = gain · F_max · [a · f_L(l̃) · f_V(ṽ) + f_P(l̃) + β·ṽ] · cos φ   (Zajac 1989; Vilimek eq. 5)
//!
//! Curve families in [`curves`] (REFERENCES §3); every parameter can be overridden per muscle.
//! For optimisation loops, [`MuscleTendonUnit::force_near`] gives only the tendon force and
//! fibre state, and [`MuscleTendonUnit::force_series`] the same over a whole frame series (a
//! rigid tendon's frames a stage at a time), bit for bit.
//!
//! ```
//! use myodyn_muscle::{Curves, MuscleParameters, MuscleTendonUnit};
//! let mut parameters = MuscleParameters::new("soleus", Curves::by_name("thelen2003").unwrap());
//! parameters.max_isometric_force = 3000.0;
//! parameters.optimal_fiber_length = 0.05;
//! parameters.tendon_slack_length = 0.25;
//! parameters.pennation_angle_at_optimal = 0.0;
//! let unit = MuscleTendonUnit::new(parameters)?;
//! // Fully active, isometric, fibres at their optimal length: F_max (no passive force there).
//! let state = unit.evaluate(1.0, 0.30, 0.0);
//! assert!((state.tendon_force - 3000.0).abs() < 1.0);
//! # Ok::<(), myodyn_muscle::MuscleError>(())
//! ```

#![warn(missing_docs)]
pub mod bezier;
pub mod curves;
mod unit;

pub use curves::{
    Curves, DeGrooteCurves, MillardCurves, MillardShape, PointCurve, PointCurves, ThelenCurves,
    VilimekCurves,
};
pub use unit::{
    max_isometric_force_from_pcsa, Equilibrium, MuscleError, MuscleFlags, MuscleParameters,
    MuscleState, MuscleTendonUnit, Pennation, Tendon, DEFAULT_SPECIFIC_TENSION_N_PER_CM2,
    FIBER_STEP_S,
};
