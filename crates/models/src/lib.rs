//! Baseline predictors, their one training loop and the registry — the only crate
//! that knows burn.
//!
//! The seam: every predictor is a [`Forecaster`] (a batch of `prep::Sample`s in,
//! K modes per sample out, each tagged with the reference path it is expressed
//! in). burn models implement [`Network`] (init, loss, validation, forecast) and
//! get training, checkpoints, resume and loading from [`train`]. [`config`] holds
//! what a run is configured with (the [`ModelConfig`] trait, [`TrainConfig`] and
//! its parsing); [`registry`] names every model with its config type, presets and
//! parameter counts; adding a model is one folder and one registry line.
//!
//! Modules depend downwards only: [`error`], [`forecast`], [`data`], [`batch`]
//! and [`tensor`] at the bottom, then [`config`], [`network`], [`train`], the
//! models, and [`registry`] on top; this file only re-exports.
//!
//! * [`nearest::NearestNeighbours`]: NN+map. No training: an exact, vectorised search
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
//!   edge lists of one disjoint batch graph); [`tensor`]: the host ↔ tensor and
//!   layer helpers they share (seeded dropout, segment softmax).
//! * [`routes::RouteForecaster`]: any of them over the routes of a
//!   `frenet-routes` sample, trained on each scene along its labelled route,
//!   modes shared over routes by a learned route classifier.
//!
//! Backend: burn's `flex` CPU backend by default; `wgpu` and `cuda` are opt-in
//! cargo features (CI builds `wgpu` and runs it on Mesa's lavapipe; see docs/gpu.md).

pub mod batch;
pub mod config;
pub mod data;
pub mod error;
pub mod forecast;
pub mod hivt;
pub mod lanegcn;
pub mod lstm_ed;
pub mod nearest;
pub mod network;
pub mod registry;
pub mod routes;
pub mod tensor;
pub mod train;
pub mod wimp;

pub use config::{DEFAULT_SEED, LrSchedule, ModelConfig, TrainConfig, TrainJob, parse_config};
pub use error::{ConfigError, ModelError};
pub use forecast::{Forecast, Forecaster, Mode};
pub use network::{DataShape, Network, TrainStep, ValidScore};
pub use registry::{ModelEntry, Preset, find, registry};
pub use routes::RouteForecaster;
