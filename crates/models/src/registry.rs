//! Model name → config type, presets, parameter counts, training and loading.
//!
//! Adding a model: a folder `src/<name>/` with a [`Network`] (or, like NN+map, a
//! pair of train / load functions), and one line in [`registry`].

use std::path::Path;

use prep::Sample;
use serde::Serialize;

use crate::config::{ModelConfig, TrainJob, parse_config};
use crate::error::ModelError;
use crate::forecast::Forecaster;
use crate::network::{DataShape, Network};
use crate::train::{EpochMetrics, StepTiming, Trained, seeded_init, training_device};

/// A named config of a model.
#[derive(Clone, Debug, Serialize)]
pub struct Preset {
    /// Its name.
    pub name: &'static str,
    /// What it is for.
    pub about: &'static str,
    /// The model section of a training config.
    pub config: serde_json::Value,
    /// Trainable parameters (Argoverse 1 shape: 20 + 30 steps).
    pub parameters: usize,
}

/// One registered model.
pub struct ModelEntry {
    /// Its name on the command line and in run directories.
    pub name: &'static str,
    /// One line about it.
    pub about: &'static str,
    /// Its named configs.
    pub presets: fn() -> Vec<Preset>,
    /// Parses and checks a training config; returns it with every default filled in.
    pub resolve: fn(&serde_json::Value) -> Result<serde_json::Value, ModelError>,
    /// Trains into a run directory; returns the finished epochs (none for models
    /// without training).
    pub train: fn(&TrainJob<'_>) -> Result<Vec<EpochMetrics>, ModelError>,
    /// Loads a trained run for prediction.
    pub load: fn(&Path) -> Result<Box<dyn Forecaster>, ModelError>,
    /// Times training steps (`config`, samples, batch size, steps); `None` for
    /// models without training.
    pub time_steps: Option<TimeSteps>,
    /// The frame of the model's own paper, which Frenét+ is compared against:
    /// the Argoverse "+map" (t, n) frame for the map baselines, agent-centric
    /// Cartesian for the rest.
    pub original_frame: prep::Frame,
}

/// The model's line (`name: about`), then one line per preset with its
/// parameter count and config.
impl std::fmt::Display for ModelEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}: {}", self.name, self.about)?;
        for p in (self.presets)() {
            writeln!(
                f,
                "  preset {:<12} {:>10} parameters  {}  {}",
                p.name, p.parameters, p.about, p.config
            )?;
        }
        Ok(())
    }
}

/// [`crate::train::time_steps`] of one network.
pub type TimeSteps = fn(
    &serde_json::Value,
    &[Sample],
    usize,
    usize,
    &burn::tensor::Device,
) -> Result<StepTiming, ModelError>;

/// Every registered model, in table order.
pub fn registry() -> &'static [ModelEntry] {
    static MODELS: &[ModelEntry] = &[
        ModelEntry {
            name: "nn",
            about: "NN+map: exact nearest neighbours over the training histories in the sample frame",
            presets: presets_of::<crate::nearest::NnConfig>,
            resolve: resolve::<crate::nearest::NnConfig>,
            train: crate::nearest::train,
            load: crate::nearest::load,
            time_steps: None,
            original_frame: prep::Frame::ArgoNt,
        },
        neural::<crate::lstm_ed::LstmEd>(
            "lstm-ed",
            "LSTM ED+map: the Argoverse LSTM encoder-decoder, one mode per reference path",
            prep::Frame::ArgoNt,
        ),
        neural::<crate::hivt::Hivt>(
            "hivt",
            "HiVT: local agent-agent and lane-actor attention, temporal transformer, global interactor, 6 Laplace modes",
            prep::Frame::Cartesian,
        ),
        neural::<crate::lanegcn::LaneGcn>(
            "lanegcn",
            "LaneGCN: 1-D CNN actors, dilated lane-graph convolutions, actor-map fusion (A2M, M2M, M2A, A2A), 6 modes with scores",
            prep::Frame::Cartesian,
        ),
        neural::<crate::wimp::Wimp>(
            "wimp",
            "WIMP: conv + LSTM encoders with centerline attention, graph attention over agents, an autoregressive 6-mixture decoder, EWTA",
            prep::Frame::Cartesian,
        ),
    ];
    MODELS
}

/// The entry of a burn [`Network`]: training, resume and loading come from [`crate::train`].
pub const fn neural<N: Network>(
    name: &'static str,
    about: &'static str,
    original_frame: prep::Frame,
) -> ModelEntry {
    ModelEntry {
        name,
        about,
        presets: neural_presets::<N>,
        resolve: resolve::<N::Config>,
        train: train_neural::<N>,
        load: load_neural::<N>,
        time_steps: Some(crate::train::time_steps::<N>),
        original_frame,
    }
}

/// The registered model called `name`.
///
/// # Errors
/// No such model; the message lists the registered ones.
pub fn find(name: &str) -> Result<&'static ModelEntry, ModelError> {
    registry()
        .iter()
        .find(|m| m.name == name)
        .ok_or_else(|| ModelError::UnknownModel {
            name: name.to_string(),
            known: registry()
                .iter()
                .map(|m| m.name)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

fn resolve<C: ModelConfig>(value: &serde_json::Value) -> Result<serde_json::Value, ModelError> {
    let config = parse_config::<C>(value)?;
    serde_json::to_value(&config).map_err(|e| ModelError::Data(e.to_string()))
}

fn to_json<T: Serialize>(value: &T) -> serde_json::Value {
    serde_json::to_value(value).unwrap_or(serde_json::Value::Null)
}

fn presets_of<C: ModelConfig>() -> Vec<Preset> {
    C::presets()
        .into_iter()
        .map(|(name, about, config)| Preset {
            name,
            about,
            config: to_json(&config),
            parameters: 0,
        })
        .collect()
}

/// The shape parameter counts are quoted for (Argoverse 1).
const COUNT_SHAPE: DataShape = DataShape {
    obs_steps: 20,
    pred_steps: 30,
};

fn neural_presets<N: Network>() -> Vec<Preset> {
    let device = training_device();
    N::Config::presets()
        .into_iter()
        .map(|(name, about, config)| Preset {
            name,
            about,
            parameters: seeded_init::<N>(&config, COUNT_SHAPE, 0, &device).num_params(),
            config: to_json(&config),
        })
        .collect()
}

fn train_neural<N: Network>(job: &TrainJob<'_>) -> Result<Vec<EpochMetrics>, ModelError> {
    let config = parse_config::<N::Config>(job.config)?;
    crate::train::train::<N>(job.run, &config, job.train, job.val, job.progress)
}

fn load_neural<N: Network>(run: &Path) -> Result<Box<dyn Forecaster>, ModelError> {
    Ok(Box::new(Trained::<N>::load(run)?))
}
