//! One error type for every reader, writer and the configuration: it always says which file,
//! where in it, and what was expected, so a user can fix their data without reading code.

use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq)]
/// An input problem: which file, where in it, and what was expected.
pub struct Error {
    /// The file the problem is in, when there is one.
    pub path: Option<PathBuf>,
    /// Where in the file: "line 12", "row 5, column 'soleus_r'", "key emg.band_hz", ...
    pub location: Option<String>,
    /// What is wrong and what was expected.
    pub message: String,
}

/// A result of myodyn-io.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An error with only a message.
    pub fn new(message: impl Into<String>) -> Self {
        Error {
            path: None,
            location: None,
            message: message.into(),
        }
    }

    /// An error in a file.
    pub fn in_file(path: &Path, message: impl Into<String>) -> Self {
        Error::new(message).with_path(path)
    }

    /// An error at a place in a file.
    pub fn at(path: &Path, location: impl Into<String>, message: impl Into<String>) -> Self {
        Error::new(message).with_path(path).with_location(location)
    }

    /// The file, if the error does not name one yet.
    pub fn with_path(mut self, path: &Path) -> Self {
        if self.path.is_none() {
            self.path = Some(path.to_path_buf());
        }
        self
    }

    /// Where in the file, if the error does not say yet.
    pub fn with_location(mut self, location: impl Into<String>) -> Self {
        if self.location.is_none() {
            self.location = Some(location.into());
        }
        self
    }

    /// A file that could not be read or written ("file does not exist" when missing).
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
