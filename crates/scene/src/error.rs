//! The crate's error type: what went wrong, where in the file, and which file.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file an error was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// The file as a whole.
    File,
    /// A 1-based line number.
    Line(usize),
    /// An element or record, described (e.g. `way lane_id=7 (line 12)`).
    Record(String),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File => Ok(()),
            Location::Line(n) => write!(f, "line {n} of "),
            Location::Record(r) => write!(f, "{r} in "),
        }
    }
}

/// What went wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(String),
    /// The file holds no data.
    #[error("empty file")]
    Empty,
    /// The file ends in the middle of a record, or holds fewer steps than a full scenario.
    #[error("truncated: {0}")]
    Truncated(String),
    /// A required column (CSV, parquet) or field (JSON, XML) is absent.
    #[error("missing column or field '{0}'")]
    MissingColumn(String),
    /// A value could not be parsed as a number.
    #[error("column or field '{column}': '{value}' is not a number")]
    BadNumber {
        /// The column or field.
        column: String,
        /// The text found.
        value: String,
    },
    /// A number is NaN or infinite, or a coordinate or step beyond ±1e9.
    #[error("column or field '{column}': {value} is not finite or is beyond ±1e9")]
    NonFinite {
        /// The column or field.
        column: String,
        /// The value found.
        value: f64,
    },
    /// Argoverse 1: not exactly one `AGENT` track.
    #[error("expected exactly one AGENT track, found {0}")]
    AgentCount(usize),
    /// The focal track is missing at some of the scenario's steps.
    #[error("focal track {track} is missing at {missing} of {steps} steps")]
    FocalIncomplete {
        /// The focal track's id.
        track: String,
        /// How many steps lack a position.
        missing: usize,
        /// Steps in the scenario.
        steps: usize,
    },
    /// The scenario's city has no map.
    #[error("unknown city '{city}': no map for it ({})", if known.is_empty() { "no map loaded: none in the map folder, or each failed to load".to_string() } else { format!("maps loaded: {known}") })]
    UnknownCity {
        /// The city named by the scenario.
        city: String,
        /// The cities that do have a map, comma separated.
        known: String,
    },
    /// A track file's location has no map.
    #[error("no map for location '{location}': expected {}{}", expected.display(), if *present { " (the file is there but did not load: see its own error)" } else { "" })]
    NoMap {
        /// The location (the track file's folder name).
        location: String,
        /// Where its map should be.
        expected: PathBuf,
        /// Whether that file exists (then it failed to load), when the error was made.
        present: bool,
    },
    /// A track file's location has a map file, but that map failed to load.
    #[error("no map for location '{location}': its map failed to load: {reason}")]
    MapFailed {
        /// The location (the track file's folder name, or the name before `_train`).
        location: String,
        /// The map file.
        map: Box<Path>,
        /// The map's own error (naming the map file and where in it).
        reason: Box<str>,
    },
    /// A number outside the range its field allows (e.g. a latitude).
    #[error("column or field '{column}': {value} is outside {range}")]
    OutOfRange {
        /// The column or field.
        column: String,
        /// The value found.
        value: f64,
        /// The allowed range, as text (`-80..=84`).
        range: String,
    },
    /// An element or value the format does not define.
    #[error("unknown {what} '{name}'")]
    Unknown {
        /// What kind of thing (element, tag key, object type, ...).
        what: &'static str,
        /// Its name.
        name: String,
    },
    /// Two records share an id that must be unique.
    #[error("duplicate {what} id '{id}'")]
    DuplicateId {
        /// What kind of record.
        what: &'static str,
        /// The repeated id.
        id: String,
    },
    /// A reference to a record that does not exist (e.g. a way's `nd ref`).
    #[error("{what} refers to missing id '{id}'")]
    Dangling {
        /// What refers.
        what: &'static str,
        /// The missing id.
        id: String,
    },
    /// Any other violation of the format, described.
    #[error("{0}")]
    Invalid(String),
}

/// A reader error: the kind, where in the file, and the file (named last).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// The file the error is in.
    pub file: PathBuf,
    /// Where in the file.
    pub location: Location,
    /// What went wrong.
    pub kind: ErrorKind,
}

impl SceneError {
    /// An error for `file` at `location`.
    pub fn new(file: &Path, location: Location, kind: ErrorKind) -> Self {
        Self {
            file: file.to_path_buf(),
            location,
            kind,
        }
    }

    /// An error at a 1-based line of `file`.
    pub fn at_line(file: &Path, line: usize, kind: ErrorKind) -> Self {
        Self::new(file, Location::Line(line), kind)
    }

    /// An error about `file` as a whole.
    pub fn in_file(file: &Path, kind: ErrorKind) -> Self {
        Self::new(file, Location::File, kind)
    }

    /// An error at a described record of `file`.
    pub fn at_record(file: &Path, record: impl Into<String>, kind: ErrorKind) -> Self {
        Self::new(file, Location::Record(record.into()), kind)
    }

    /// An I/O error reading `file`.
    pub fn io(file: &Path, err: &std::io::Error) -> Self {
        Self::in_file(file, ErrorKind::Io(err.to_string()))
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}{})",
            self.kind,
            self.location,
            self.file.display()
        )
    }
}

impl std::error::Error for SceneError {}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, SceneError>;
