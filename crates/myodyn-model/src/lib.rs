//! # myodyn-model — the subject
//!
//! Stage of the myodyn flow that knows a subject: its degrees of freedom, its muscles (each a
//! [`myodyn_muscle::MuscleTendonUnit`] with its [`myodyn_activation::Activation`]), the
//! excitation map from EMG channels to muscles, the per-trial geometry (muscle-tendon lengths,
//! velocities and moment arms) and the joint moments M_j = Σ_i r_ij · F_i. Subjects are read
//! from a TOML subject file ([`subject`]) or imported from an OpenSim model ([`osim`]).
//!
//! ```
//! use myodyn_model::{joint_moments, Subject};
//! let subject = Subject::parse(r#"
//! name = "knee"
//! dofs = ["knee_angle_r"]
//! [[muscle]]
//! name = "vas_lat_r"
//! family = "thelen2003"
//! max_isometric_force = 1870.0
//! optimal_fiber_length = 0.084
//! tendon_slack_length = 0.157
//! channels = ["VL"]
//! "#, "subject.toml")?;
//! assert_eq!(subject.muscle_names(), ["vas_lat_r"]);
//! // M = Σ r·F: a 4 cm moment arm and 1000 N give 40 N·m.
//! let moments = joint_moments(&[vec![vec![0.04]]], &[vec![1000.0]]);
//! assert!((moments[0][0] - 40.0).abs() < 1e-12);
//! # Ok::<(), myodyn_model::ModelError>(())
//! ```

#![warn(missing_docs)]
pub mod ceinms;
pub mod geometry;
pub mod osim;
pub mod path_fit;
pub mod stiffness;
pub mod subject;

pub use geometry::{gradient, MomentArmSlopes, PolynomialPath, TrialData};
pub use subject::{Subject, SubjectMuscle};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
/// A problem in a subject file or model.
pub enum ModelError {
    /// A problem in a subject file or model, with where it is ("muscle 'BIClong'", "key ...").
    #[error("{place}: {message}")]
    Invalid {
        /// Where: "muscle 'BIClong'", "key ...".
        place: String,
        /// What is wrong and what was expected.
        message: String,
    },
}

pub(crate) fn invalid(place: impl Into<String>, message: impl Into<String>) -> ModelError {
    ModelError::Invalid {
        place: place.into(),
        message: message.into(),
    }
}

/// Joint moments (N·m): M_j(t) = Σ_i r_ij(t) · F_i(t), for every degree of freedom j and frame t.
/// `moment_arms[j][i][t]` and `forces[i][t]`.
pub fn joint_moments(moment_arms: &[Vec<Vec<f64>>], forces: &[Vec<f64>]) -> Vec<Vec<f64>> {
    moment_arms
        .iter()
        .map(|per_muscle| {
            let frames = forces.first().map(Vec::len).unwrap_or(0);
            (0..frames)
                .map(|t| {
                    per_muscle
                        .iter()
                        .zip(forces)
                        .map(|(r, f)| r[t] * f[t])
                        .sum()
                })
                .collect()
        })
        .collect()
}

/// A string as a TOML basic string, quoted and escaped by the toml serializer (Rust's `{:?}`
/// escapes, such as `\u{1b}`, are not TOML's).
pub(crate) fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// A comment line of a written TOML file: a newline inside it would end the comment.
pub(crate) fn toml_comment(line: &str) -> String {
    format!("# {}", line.replace(['\r', '\n'], " "))
}
