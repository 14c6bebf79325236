//! What a run is configured with: a model's own config ([`ModelConfig`]), the
//! training config around it ([`TrainConfig`], [`LrSchedule`]) and its parsing
//! ([`parse_config`]), and what training a registered model needs ([`TrainJob`]).

use std::path::Path;

use prep::Sample;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, ModelError};

/// A model's own config: serde with defaults, checked before use, never clamped.
pub trait ModelConfig:
    Clone + std::fmt::Debug + PartialEq + Default + Serialize + DeserializeOwned + Send + Sync + 'static
{
    /// Rejects values the model cannot run with; the error names the field and why.
    ///
    /// # Errors
    /// The first bad field.
    fn check(&self) -> Result<(), ConfigError>;

    /// Named configs (`frenetshift models` lists them): name, what it is for, config.
    fn presets() -> Vec<(&'static str, &'static str, Self)>;

    /// Sets this model's training defaults (learning rate, schedule, batch size)
    /// where they differ from the shared ones; a training config's fields override them.
    fn training_defaults(_train: &mut TrainConfig<Self>) {}
}

/// The training seed of a config that names none.
pub const DEFAULT_SEED: u64 = 1;

/// Everything that determines a training run: the model's config and the optimisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, bound = "C: ModelConfig")]
pub struct TrainConfig<C> {
    /// The model's own config.
    pub model: C,
    /// Epochs.
    pub epochs: usize,
    /// Samples per batch.
    pub batch_size: usize,
    /// Initial learning rate.
    pub learning_rate: f64,
    /// Learning rate multiplier per epoch ([`LrSchedule::Exponential`]).
    pub lr_decay: f64,
    /// How the learning rate changes over the epochs.
    pub lr_schedule: LrSchedule,
    /// Decoupled weight decay (AdamW) when above 0, else Adam.
    pub weight_decay: f64,
    /// Gradients are clipped to this global norm.
    pub grad_clip_norm: f64,
    /// Seed of weight initialisation and batch order ([`DEFAULT_SEED`] when absent).
    pub seed: u64,
}

/// The learning rate of each epoch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LrSchedule {
    /// `learning_rate · lr_decay^epoch`.
    #[default]
    Exponential,
    /// Cosine annealing from `learning_rate` to 0 over `epochs` (PyTorch's
    /// `CosineAnnealingLR` with `T_max = epochs`, stepped per epoch).
    Cosine,
    /// `learning_rate`, then a tenth of it for the last ninth of the epochs
    /// (from epoch `round(epochs · 8 / 9)`): LaneGCN's 1e-3, then 1e-4 from
    /// epoch 32 of 36.
    StepDrop,
}

impl<C> TrainConfig<C> {
    /// The learning rate of epoch `epoch` (from 0).
    pub fn learning_rate_at(&self, epoch: usize) -> f64 {
        match self.lr_schedule {
            LrSchedule::Exponential => self.learning_rate * self.lr_decay.powi(epoch as i32),
            LrSchedule::Cosine => {
                let x = epoch as f64 / self.epochs.max(1) as f64;
                0.5 * self.learning_rate * (1.0 + (std::f64::consts::PI * x).cos())
            }
            LrSchedule::StepDrop => {
                let drop_at = (self.epochs as f64 * 8.0 / 9.0).round() as usize;
                if epoch >= drop_at {
                    0.1 * self.learning_rate
                } else {
                    self.learning_rate
                }
            }
        }
    }
}

impl<C: ModelConfig> Default for TrainConfig<C> {
    /// The shared defaults, then the model's own ([`ModelConfig::training_defaults`]).
    fn default() -> Self {
        let mut config = Self {
            model: C::default(),
            epochs: 20,
            batch_size: 64,
            learning_rate: 1e-3,
            lr_decay: 0.95,
            lr_schedule: LrSchedule::Exponential,
            weight_decay: 0.0,
            grad_clip_norm: 1.0,
            seed: DEFAULT_SEED,
        };
        C::training_defaults(&mut config);
        config
    }
}

impl<C: ModelConfig> TrainConfig<C> {
    /// Rejects values training cannot run with (the model's fields included).
    ///
    /// # Errors
    /// The first bad field, named as in the JSON (`model.hidden`, `batch_size`).
    pub fn check(&self) -> Result<(), ConfigError> {
        self.model.check().map_err(|e| e.within("model"))?;
        // A run that exits 0 leaves a usable model: at least one epoch.
        ConfigError::positive("epochs", self.epochs)?;
        ConfigError::positive("batch_size", self.batch_size)?;
        ConfigError::finite_positive("learning_rate", self.learning_rate)?;
        if self.learning_rate > 1.0 {
            return Err(ConfigError::new(
                "learning_rate",
                format!(
                    "{} is above 1: Adam/AdamW steps that large diverge",
                    self.learning_rate
                ),
            ));
        }
        if !(self.lr_decay.is_finite() && self.lr_decay > 0.0 && self.lr_decay <= 1.0) {
            return Err(ConfigError::new(
                "lr_decay",
                format!("{} must be in (0, 1]", self.lr_decay),
            ));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return Err(ConfigError::new(
                "weight_decay",
                format!("{} must be a finite number ≥ 0", self.weight_decay),
            ));
        }
        ConfigError::finite_positive("grad_clip_norm", self.grad_clip_norm)
    }
}

/// What training a model needs.
pub struct TrainJob<'a> {
    /// The run directory (created; holds config, checkpoints, metrics).
    pub run: &'a Path,
    /// The training config as JSON (`{"model": {...}, "epochs": 10, ...}`);
    /// absent fields take their defaults, unknown ones are rejected.
    pub config: &'a serde_json::Value,
    /// Training samples (those with a future are used).
    pub train: &'a [Sample],
    /// Validation samples (model selection).
    pub val: &'a [Sample],
    /// Show a progress bar.
    pub progress: bool,
}

/// Parses a training config of model config `C` (absent fields default) and checks it.
///
/// # Errors
/// Unknown fields, wrong types, or a value the check rejects.
pub fn parse_config<C: ModelConfig>(
    value: &serde_json::Value,
) -> Result<TrainConfig<C>, ModelError> {
    let config: TrainConfig<C> = serde_path_to_error::deserialize(value.clone()).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." {
            "(training config)".to_string()
        } else {
            path
        };
        ConfigError::new(field, e.into_inner().to_string())
    })?;
    config.check()?;
    Ok(config)
}
