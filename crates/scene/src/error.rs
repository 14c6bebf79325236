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

/// `text` without a leading UTF-8 byte-order mark (some editors and Windows
/// exports write one; every reader accepts it the same way).
pub(crate) fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Refuses what is not a regular file of at most `cap` bytes, naming the file:
/// a device such as `/dev/zero` (or a link to one), a FIFO, a socket, a folder.
/// Checked by path before opening, since opening a FIFO would wait for a writer.
///
/// # Errors
/// Missing, not a regular file, or larger than `cap`.
pub(crate) fn check_input(path: &Path, cap: u64, what: &str) -> Result<()> {
    let meta = std::fs::metadata(path).map_err(|e| SceneError::io(path, &e))?;
    check_meta(path, &meta, cap, what)
}

fn check_meta(path: &Path, meta: &std::fs::Metadata, cap: u64, what: &str) -> Result<()> {
    if !meta.is_file() {
        use std::os::unix::fs::FileTypeExt;
        let ft = meta.file_type();
        let kind = if ft.is_fifo() {
            "a FIFO"
        } else if ft.is_char_device() || ft.is_block_device() {
            "a device"
        } else if ft.is_socket() {
            "a socket"
        } else if ft.is_dir() {
            "a folder"
        } else {
            "neither file nor folder"
        };
        return Err(SceneError::in_file(
            path,
            ErrorKind::Io(format!("not a regular file ({kind}), refused for {what}")),
        ));
    }
    if meta.len() > cap {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Io(format!(
                "{} bytes, more than the limit of {cap} for {what}",
                meta.len()
            )),
        ));
    }
    Ok(())
}

/// Opens `path` for reading after [`check_input`], and checks the opened file
/// again (it may have been replaced in between).
///
/// # Errors
/// As [`check_input`], or the file cannot be opened.
pub(crate) fn open_input(path: &Path, cap: u64, what: &str) -> Result<std::fs::File> {
    check_input(path, cap, what)?;
    let file = std::fs::File::open(path).map_err(|e| SceneError::io(path, &e))?;
    let meta = file.metadata().map_err(|e| SceneError::io(path, &e))?;
    check_meta(path, &meta, cap, what)?;
    Ok(file)
}

/// Reads all of `path`, a regular file of at most `cap` bytes ([`open_input`]);
/// never more than `cap` bytes, even from a file that grows while read.
///
/// # Errors
/// As [`open_input`], a read error, or a file that grew past `cap`.
pub(crate) fn read_bytes(path: &Path, cap: u64, what: &str) -> Result<Vec<u8>> {
    use std::io::Read as _;
    let file = open_input(path, cap, what)?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut bytes = Vec::with_capacity(usize::try_from(len.min(cap)).unwrap_or(0));
    file.take(cap.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| SceneError::io(path, &e))?;
    if bytes.len() as u64 > cap {
        return Err(SceneError::in_file(
            path,
            ErrorKind::Io(format!(
                "grew past the limit of {cap} bytes for {what} while being read"
            )),
        ));
    }
    Ok(bytes)
}

/// Reads `path` (a regular file of at most `cap` bytes) as UTF-8 text without
/// its byte-order mark, if any.
///
/// # Errors
/// As [`read_bytes`], or the file is not UTF-8 (naming the file).
pub(crate) fn read_text_at_most(path: &Path, cap: u64, what: &str) -> Result<String> {
    let bytes = read_bytes(path, cap, what)?;
    let mut text = String::from_utf8(bytes).map_err(|e| {
        SceneError::in_file(
            path,
            ErrorKind::Io(format!("stream did not contain valid UTF-8: {e}")),
        )
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// Reads `path` as UTF-8 text without its byte-order mark, if any: a regular
/// file of at most [`crate::dataset::MAX_FILE_BYTES`].
///
/// # Errors
/// As [`read_text_at_most`].
pub(crate) fn read_text(path: &Path) -> Result<String> {
    read_text_at_most(path, crate::dataset::MAX_FILE_BYTES, "an input file")
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, SceneError>;
