//! Baseline predictors, their one training loop and the registry — the only crate
//! that knows burn.
//!
//! The seam: every predictor is a [`Forecaster`] (a batch of `prep::Sample`s in,
//! K modes per sample out, each tagged with the reference path it is expressed
//! in). burn models implement [`Network`] (init, loss, validation, forecast) and
//! get training, checkpoints, resume and loading from [`train`]. [`registry`]
//! names every model with its config type, presets and parameter counts; adding
//! a model is one folder and one registry line.
//!
//! * [`nn::NearestNeighbours`]: NN+map. No training: an exact, vectorised search
//!   over the training set's focal histories in the sample frame; the prediction is
//!   the futures of the nearest training samples.
//! * [`lstm_ed::LstmEd`]: LSTM ED+map, the Argoverse baseline, one trajectory per
//!   reference path.
//! * [`hivt::Hivt`]: HiVT (local agent–agent and lane → actor graph attention,
//!   temporal transformer, global interactor, 6 Laplace modes with scores),
//!   supervised on every agent; `hivt-64` is the paper's size, the default a
//!   CPU-sized one.
//! * [`lanegcn::LaneGcn`]: LaneGCN (1-D CNN actors with a feature pyramid,
//!   dilated lane-graph convolutions over the map's topology, A2M / M2M / M2A /
//!   A2A fusion, 6 modes with AttDest scores), supervised on every actor;
//!   `lanegcn` is the paper's size (3.70M parameters), the default CPU-sized.
//! * [`wimp::Wimp`]: WIMP (per-agent conv + LSTM encoders with attention over
//!   each agent's heuristic centerline, graph attention over the agents, an
//!   autoregressive decoder of 6 mixtures with centerline attention), trained
//!   with evolving winner-takes-k on the focal agent; `wimp` is the README's
//!   size (57.8M parameters), the default CPU-sized.
//! * [`batch`]: the batch builders the graph models share (agents, futures, lanes,
//!   edge lists of one disjoint batch graph).
//!
//! Backend: burn's `flex` CPU backend by default; `wgpu` and `cuda` are opt-in
//! cargo features that CI does not build.

pub mod batch;
pub mod data;
pub mod forecast;
pub mod hivt;
pub mod lanegcn;
pub mod lstm_ed;
pub mod network;
pub mod nn;
pub mod registry;
pub mod train;
pub mod wimp;

pub use forecast::{Forecast, Forecaster, Mode};
pub use network::{DataShape, ModelConfig, Network, TrainStep, ValidError};
pub use registry::{ModelEntry, Preset, TrainJob, find, registry};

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
