//! The error type for unreadable or inconsistent inputs (files, calibration, sizes).

use std::fmt;
use std::path::{Path, PathBuf};

/// An input that cannot be used: the message always names the file and, for YAML, the line.
#[derive(Debug)]
pub struct InputError {
    /// The file the problem was found in (or a logical name such as `depth` for in-memory data).
    pub path: PathBuf,
    /// 1-based line (and column) inside the file, where known.
    pub location: Option<(usize, usize)>,
    /// What is wrong, in one line.
    pub message: String,
    /// The underlying error (an I/O error, say), kept for the report's chain.
    pub source: Option<Box<dyn std::error::Error + Send + Sync + 'static>>,
}

impl InputError {
    /// A problem with the file as a whole.
    pub fn new(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Self { path: path.as_ref().to_path_buf(), location: None, message: one_line(message.into()), source: None }
    }

    /// A problem with the file as a whole caused by `source` (its text follows the message).
    pub fn io(path: impl AsRef<Path>, what: &str, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        let message = format!("{what}: {source}");
        Self { source: Some(Box::new(source)), ..Self::new(&path, message) }
    }

    /// A problem at a 1-based line and column of the file.
    pub fn at(path: impl AsRef<Path>, line: usize, column: usize, message: impl Into<String>) -> Self {
        Self { location: Some((line, column)), ..Self::new(path, message) }
    }
}

/// Error messages are printed as one stderr line, so embedded newlines are folded.
fn one_line(message: String) -> String {
    if message.contains('\n') {
        message.split('\n').map(str::trim).filter(|s| !s.is_empty()).collect::<Vec<_>>().join("; ")
    } else {
        message
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.location {
            Some((line, column)) => {
                write!(f, "{}:{}:{}: {}", self.path.display(), line, column, self.message)
            }
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for InputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source.as_deref().map(|e| e as &(dyn std::error::Error + 'static))
    }
}

/// The 1-based line on which `key:` first appears in YAML `text`, for errors found after parsing
/// (a value out of range); 1 when the key is absent.
pub fn yaml_line_of(text: &str, key: &str) -> usize {
    let pattern = format!("{key}:");
    text.lines().position(|l| l.trim_start().starts_with(&pattern)).map_or(1, |i| i + 1)
}
