//! The frenetshift pipeline as a library, so that the CLI, tests and bindings call
//! the same code:
//!
//! * [`dataset`]: read a dataset folder into shift records, build and write a
//!   shift benchmark (manifest, Table I, domain figures);
//! * [`Benchmark`]: a shift benchmark folder (manifest + sample cache), and the
//!   normalized samples of its splits;
//! * [`run`]: run directories (`run.json`, the model's config, checkpoints),
//!   [`run::train_run`], [`run::predict_split`] (predictions in memory, city
//!   frame) and [`run::evaluate_split`] (metrics per K and domain);
//! * [`pipeline`]: every model × frame pair → the rows of Table II, results,
//!   figures and the report page, in one-way stages;
//! * [`demo`]: the synthetic benchmark → the domain split → the pipeline.
//!
//! Rendering (tables, figures) lives in `report`; models in `models`.

pub mod dataset;
pub mod demo;
pub mod diagnose;
pub mod perf;
pub mod pipeline;
pub mod run;
pub mod stamp;

mod benchmark;

pub use benchmark::Benchmark;

use std::path::{Path, PathBuf};

/// Why a pipeline step failed.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A file or folder could not be read or written.
    #[error("{message} ({})", path.display())]
    Io {
        /// What went wrong.
        message: String,
        /// The file or folder.
        path: PathBuf,
    },
    /// An argument or config value that cannot be used (a usage error).
    #[error("{0}")]
    Usage(String),
    /// Some inputs could not be used; the message says how many and which.
    #[error("{0}")]
    Data(String),
    /// Reading a dataset failed.
    #[error(transparent)]
    Scene(#[from] scene::SceneError),
    /// Normalization failed.
    #[error(transparent)]
    Prep(#[from] prep::PrepError),
    /// Building the shift split failed.
    #[error(transparent)]
    Split(#[from] shift::SplitError),
    /// Training or prediction failed.
    #[error(transparent)]
    Model(#[from] models::ModelError),
    /// A metric could not be computed.
    #[error(transparent)]
    Eval(#[from] eval::EvalError),
    /// A prediction of a split could not be scored.
    #[error(transparent)]
    SplitEval(#[from] eval::split::SplitEvalError),
    /// A benchmark folder or predictions file could not be used.
    #[error(transparent)]
    Bench(#[from] shift::bench::BenchError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Report(#[from] report::ReportError),
    /// The synthetic benchmark could not be generated.
    #[error(transparent)]
    Synth(#[from] synth::SynthError),
    /// A transform failed.
    #[error(transparent)]
    Frenet(#[from] frenet::FrenetError),
}

impl ExperimentError {
    /// Whether the error is the caller's (bad arguments or config: exit status 2)
    /// rather than the data's or the run's (exit status 1).
    pub fn is_usage(&self) -> bool {
        match self {
            ExperimentError::Usage(_) => true,
            ExperimentError::Model(e) => is_usage_error(e),
            ExperimentError::Prep(e) => is_usage_error(e),
            _ => false,
        }
    }
}

/// Whether an error (of any crate of the pipeline) is a usage error: an
/// unknown model, or a config value that fails its check.
pub fn is_usage_error(e: &(dyn std::error::Error + 'static)) -> bool {
    if let Some(e) = e.downcast_ref::<ExperimentError>() {
        return e.is_usage();
    }
    matches!(
        e.downcast_ref::<models::ModelError>(),
        Some(models::ModelError::Config(_) | models::ModelError::UnknownModel { .. })
    ) || matches!(
        e.downcast_ref::<prep::PrepError>(),
        Some(prep::PrepError::Config { .. })
    ) || e.is::<models::ConfigError>()
}

/// Shorthand for results of this crate.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;

pub(crate) fn io_error(path: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Io {
        message: e.to_string(),
        path: path.to_path_buf(),
    }
}

/// Writes `bytes` atomically ([`common::write_atomic`]).
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    common::write_atomic(path, bytes)
        .map_err(|e| io_error(&e.path, format!("{} failed: {}", e.action, e.source)))
}

/// Writes `value` as pretty JSON, atomically.
pub(crate) fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| io_error(path, e))?;
    write_file(path, text.as_bytes())
}

/// Reads a JSON file.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
    serde_json::from_str(&text).map_err(|e| io_error(path, format!("not {what}: {e}")))
}

pub(crate) fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| io_error(dir, format!("cannot create: {e}")))
}

/// Progress lines of long steps, for the caller to print (or not).
pub type Log<'a> = &'a (dyn Fn(&str) + Sync);
