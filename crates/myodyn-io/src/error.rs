//! One error type for every reader, writer and the configuration: it always says which file,
//! where in it, and what was expected, so a user can fix their data without reading code.

use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    /// The file the problem is in, when there is one.
    pub path: Option<PathBuf>,
    /// Where in the file: "line 12", "row 5, column 'soleus_r'", "key emg.band_hz", ...
    pub location: Option<String>,
    pub message: String,
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn new(message: impl Into<String>) -> Self {
        Error {
            path: None,
            location: None,
            message: message.into(),
        }
    }

    pub fn in_file(path: &Path, message: impl Into<String>) -> Self {
        Error::new(message).with_path(path)
    }

    pub fn at(path: &Path, location: impl Into<String>, message: impl Into<String>) -> Self {
        Error::new(message).with_path(path).with_location(location)
    }

    pub fn with_path(mut self, path: &Path) -> Self {
        if self.path.is_none() {
            self.path = Some(path.to_path_buf());
        }
        self
    }

    pub fn with_location(mut self, location: impl Into<String>) -> Self {
        if self.location.is_none() {
            self.location = Some(location.into());
        }
        self
    }

    pub fn io(path: &Path, err: &std::io::Error) -> Self {
        let message = match err.kind() {
            std::io::ErrorKind::NotFound => "file does not exist".to_string(),
            _ => err.to_string(),
        };
        Error::in_file(path, message)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(path) = &self.path {
            write!(f, "{}: ", path.display())?;
        }
        if let Some(location) = &self.location {
            write!(f, "{location}: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for Error {}
