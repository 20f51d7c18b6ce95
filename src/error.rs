//! The root package's one error type: a case per stage crate's error, each with the input it
//! came from (file, key, trial, muscle), so a message always names what to fix. Errors keep
//! their source; nothing is turned into a string on the way.

use std::path::{Path, PathBuf};

/// Why a plan could not be built, a run not done or an output not written.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An input file, a configuration key or a table: which file, where in it, what was
    /// expected (myodyn-io).
    #[error(transparent)]
    Input(#[from] myodyn_io::Error),
    /// EMG conditioning failed on a file's signal (myodyn-emg).
    #[error("{}{source}", path_prefix(path.as_deref()))]
    Emg {
        /// The EMG file, when there is one.
        path: Option<PathBuf>,
        /// What the EMG chain said.
        #[source]
        source: myodyn_emg::EmgError,
    },
    /// A subject file or OpenSim model is invalid (myodyn-model).
    #[error("{}{source}", path_prefix(path.as_deref()))]
    Model {
        /// The subject file or model, when there is one.
        path: Option<PathBuf>,
        /// What the model crate said.
        #[source]
        source: myodyn_model::ModelError,
    },
    /// A muscle's parameters are invalid (myodyn-muscle).
    #[error("{context}: {source}")]
    Muscle {
        /// Where: the configuration key or the muscle.
        context: String,
        /// What the muscle crate said.
        #[source]
        source: myodyn_muscle::MuscleError,
    },
    /// Activation dynamics failed for a muscle (myodyn-activation).
    #[error("muscle '{muscle}': {source}")]
    Activation {
        /// The muscle.
        muscle: String,
        /// What the activation crate said.
        #[source]
        source: myodyn_activation::ActivationError,
    },
    /// A calibration could not be done (myodyn-calibrate).
    #[error("{}: {source}", config.display())]
    Calibration {
        /// The configuration.
        config: PathBuf,
        /// What the calibration crate said.
        #[source]
        source: myodyn_calibrate::CalibrateError,
    },
    /// An optimisation frame could not be solved (myodyn-optim).
    #[error("trial '{trial}' at t = {time_s} s: {source}")]
    Frame {
        /// The trial.
        trial: String,
        /// The frame's time (s).
        time_s: f64,
        /// What the solver said.
        #[source]
        source: myodyn_optim::OptimError,
    },
    /// An output could not be serialised.
    #[error("{what}: {source}")]
    Json {
        /// The output.
        what: String,
        /// What serde_json said.
        #[source]
        source: serde_json::Error,
    },
}

/// A result of the root package.
pub type Result<T> = std::result::Result<T, Error>;

fn path_prefix(path: Option<&Path>) -> String {
    path.map(|p| format!("{}: ", p.display()))
        .unwrap_or_default()
}

impl Error {
    /// An input error with only a message.
    pub fn new(message: impl Into<String>) -> Error {
        Error::Input(myodyn_io::Error::new(message))
    }

    /// An input error in a file.
    pub fn in_file(path: &Path, message: impl Into<String>) -> Error {
        Error::Input(myodyn_io::Error::in_file(path, message))
    }

    /// An input error at a place in a file ("line 12", "key emg.band_hz").
    pub fn at(path: &Path, location: impl Into<String>, message: impl Into<String>) -> Error {
        Error::Input(myodyn_io::Error::at(path, location, message))
    }

    /// Where in its input the error is, if it does not say yet.
    pub fn with_location(self, location: impl Into<String>) -> Error {
        match self {
            Error::Input(e) => Error::Input(e.with_location(location)),
            other => other,
        }
    }

    /// The input file the error is in, if it does not say yet.
    pub fn with_path(self, path: &Path) -> Error {
        match self {
            Error::Input(e) => Error::Input(e.with_path(path)),
            Error::Emg { path: None, source } => Error::Emg {
                path: Some(path.to_path_buf()),
                source,
            },
            Error::Model { path: None, source } => Error::Model {
                path: Some(path.to_path_buf()),
                source,
            },
            other => other,
        }
    }

    /// A file that could not be read or written.
    pub fn io(path: &Path, err: &std::io::Error) -> Error {
        Error::Input(myodyn_io::Error::io(path, err))
    }

    /// An output that could not be serialised.
    pub fn json(what: &str, source: serde_json::Error) -> Error {
        Error::Json {
            what: what.to_string(),
            source,
        }
    }
}
