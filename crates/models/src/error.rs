//! The crate's errors: a rejected config value ([`ConfigError`]) and why training
//! or prediction failed ([`ModelError`]), with the helpers that name the file.

use std::path::{Path, PathBuf};

/// A config value a model or training cannot run with.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("config field `{field}`: {why}")]
pub struct ConfigError {
    /// The field, as spelled in the JSON (`model.hidden`).
    pub field: String,
    /// Why it is rejected.
    pub why: String,
}

impl ConfigError {
    /// An error for `field`.
    pub fn new(field: impl Into<String>, why: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            why: why.into(),
        }
    }

    /// The same error for a field nested in `section`.
    #[must_use]
    pub fn within(self, section: &str) -> Self {
        Self {
            field: format!("{section}.{}", self.field),
            why: self.why,
        }
    }

    /// Checks that a count is at least 1.
    ///
    /// # Errors
    /// `value` is 0.
    pub fn positive(field: &str, value: usize) -> Result<(), Self> {
        if value == 0 {
            Err(Self::new(field, "must be at least 1, got 0"))
        } else {
            Ok(())
        }
    }

    /// Checks that a number is finite and above 0.
    ///
    /// # Errors
    /// `value` is not finite or not above 0.
    pub fn finite_positive(field: &str, value: f64) -> Result<(), Self> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(Self::new(
                field,
                format!("must be a finite number above 0, got {value}"),
            ))
        }
    }
}

/// Why training or prediction failed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("{message} ({})", path.display())]
    Io {
        /// What went wrong.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A config that cannot be parsed or fails its check.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// No model of that name is registered.
    #[error("unknown model `{name}` (registered: {known})")]
    UnknownModel {
        /// The name asked for.
        name: String,
        /// The registered names, comma separated.
        known: String,
    },
    /// The data cannot be used (empty set, inconsistent shapes).
    #[error("{0}")]
    Data(String),
    /// Normalization or denormalization failed.
    #[error(transparent)]
    Prep(#[from] prep::PrepError),
}

/// An I/O error naming the file.
pub(crate) fn io_error(path: &Path, e: impl std::fmt::Display) -> ModelError {
    ModelError::Io {
        message: e.to_string(),
        path: path.to_path_buf(),
    }
}

/// Writes `bytes` to `path` atomically ([`common::write_atomic`]).
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ModelError> {
    common::write_atomic(path, bytes).map_err(|e| io_error(path, e))
}
