//! What a burn model provides to the shared training loop ([`crate::train`]) and
//! to prediction: the counterpart of burn's `TrainStep` / `ValidStep`. Its config
//! is a [`ModelConfig`] ([`crate::config`]).

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use prep::Sample;
use serde::{Deserialize, Serialize};

use crate::config::ModelConfig;
use crate::error::ModelError;
use crate::forecast::Forecast;

/// The steps of the samples a model is trained on (all samples of a run share them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataShape {
    /// Observed steps.
    pub obs_steps: usize,
    /// Future steps to predict.
    pub pred_steps: usize,
}

impl DataShape {
    /// The shape shared by `samples` (those without a future are skipped).
    ///
    /// # Errors
    /// No sample with a future, or samples of different shapes.
    pub fn of(samples: &[Sample]) -> Result<Self, ModelError> {
        let mut shape: Option<(Self, &str)> = None;
        for s in samples.iter().filter(|s| s.focal_future.is_some()) {
            let this = Self {
                obs_steps: s.focal_history.len(),
                pred_steps: s.focal_future.as_ref().map_or(0, Vec::len),
            };
            match shape {
                None => shape = Some((this, &s.scenario_id)),
                Some((first, id)) if first != this => {
                    return Err(ModelError::Data(format!(
                        "sample {} has {} + {} steps, sample {id} {} + {}",
                        s.scenario_id,
                        this.obs_steps,
                        this.pred_steps,
                        first.obs_steps,
                        first.pred_steps
                    )));
                }
                Some(_) => {}
            }
        }
        shape
            .map(|(s, _)| s)
            .ok_or_else(|| ModelError::Data("no sample with a ground-truth future".into()))
    }
}

impl DataShape {
    /// [`DataShape::check_sample`] for every sample.
    ///
    /// # Errors
    /// The first sample with another number of observed steps.
    pub fn check_samples(&self, samples: &[&Sample]) -> Result<(), ModelError> {
        samples.iter().try_for_each(|s| self.check_sample(s))
    }

    /// Checks that `sample` has this shape's observed steps.
    ///
    /// # Errors
    /// Another number of observed steps; the message names the sample.
    pub fn check_sample(&self, sample: &Sample) -> Result<(), ModelError> {
        if sample.focal_history.len() != self.obs_steps {
            return Err(ModelError::Data(format!(
                "sample {} has {} observed steps, the model {}",
                sample.scenario_id,
                sample.focal_history.len(),
                self.obs_steps
            )));
        }
        Ok(())
    }
}

/// Per-sample scores of a validation pass in the sample frame (the loss and
/// the displacement errors).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ValidScore {
    /// The validation loss of the sample (the training loss's definition).
    pub loss: f64,
    /// Average displacement of the best (or only) mode, metres.
    pub ade_m: f64,
    /// Final displacement of that mode, metres.
    pub fde_m: f64,
}

/// Where a training step is in its run: models with a schedule over training
/// (WIMP's evolving winner-takes-k) or their own randomness (augmentation) read it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TrainStep {
    /// Epoch, from 0.
    pub epoch: usize,
    /// Epochs of the run.
    pub epochs: usize,
    /// Step within the epoch, from 0.
    pub step: usize,
    /// The run's seed.
    pub seed: u64,
}

impl TrainStep {
    /// A seed for this step's randomness: different for every step of a run,
    /// the same when the run is repeated or resumed.
    pub fn rng_seed(&self) -> u64 {
        let mut h = common::SplitMix64::new(self.seed ^ 0x5749_4d50).next_u64();
        for x in [self.epoch as u64, self.step as u64] {
            h = common::SplitMix64::new(h ^ x).next_u64();
        }
        h
    }
}

/// A burn network the shared loop can train, checkpoint and predict with.
pub trait Network: Module + 'static {
    /// Its config.
    type Config: ModelConfig;
    /// Training data on the host, built once from the samples.
    type Data: Send + Sync;

    /// A fresh network (the caller seeds the device first).
    fn init(config: &Self::Config, shape: DataShape, device: &Device) -> Self;

    /// A forward pass on a minimal input, so burn draws every lazily initialised
    /// weight now (inside the caller's seeding lock).
    fn touch(&self, device: &Device);

    /// Builds the training data from the samples that have a future (once per
    /// run: a model may cache per-sample inputs that depend on its config).
    ///
    /// # Errors
    /// Samples the model cannot use.
    fn prepare(
        config: &Self::Config,
        samples: &[Sample],
        shape: DataShape,
    ) -> Result<Self::Data, ModelError>;

    /// Training items in `data`.
    fn len(data: &Self::Data) -> usize;

    /// Mean training loss of the items `indices` (a scalar with a graph) at
    /// training step `step`.
    fn loss(
        &self,
        data: &Self::Data,
        indices: &[usize],
        step: TrainStep,
        device: &Device,
    ) -> Tensor<1>;

    /// Validation scores of the items `indices`, in order.
    fn validate(&self, data: &Self::Data, indices: &[usize], device: &Device) -> Vec<ValidScore>;

    /// Predicts up to `k` modes per sample.
    ///
    /// # Errors
    /// A sample the model cannot use.
    fn forecast(
        &self,
        samples: &[&Sample],
        k: usize,
        device: &Device,
    ) -> Result<Vec<Forecast>, ModelError>;
}
