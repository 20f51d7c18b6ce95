//! The ways through the muscles: each mode takes a [`crate::plan::Plan`] (inputs read and
//! validated) and computes its results before anything is written.

pub mod calibrate;
pub mod driven;
pub mod emg;
pub mod static_opt;

/// The muscles' joint stiffness of a trial (docs/models.md, "Joint stiffness"): `forces[i][t]`
/// (N) and `unit_stiffness[i][t]` = dF/dl_MT (N/m) of the subject's muscles on the trial's frames.
pub fn joint_stiffness_of(
    inputs: &myodyn_model::TrialData,
    subject: &myodyn_model::Subject,
    forces: &[Vec<f64>],
    unit_stiffness: &[Vec<f64>],
) -> Vec<myodyn_model::stiffness::DofStiffness> {
    let max_forces: Vec<f64> = subject
        .muscles
        .iter()
        .map(|m| m.unit.parameters.strength_gain * m.unit.parameters.max_isometric_force)
        .collect();
    myodyn_model::stiffness::joint_stiffness(
        &inputs.moment_arms,
        inputs.moment_arm_slopes.values(),
        forces,
        unit_stiffness,
        &max_forces,
    )
}
