//! LSTM ED+map (argoverse-forecasting's `lstm_train_test.py` baseline): embedding
//! 2 → 8 with ReLU, LSTM encoder 8 → 16 over the observed steps; the decoder
//! embeds its last position (2 → 8, ReLU), advances an LSTM 8 → 16 seeded with the
//! encoder state, and a linear head (16 → 2) predicts the next position as a
//! displacement from the last one. Inputs are divided by [`POSITION_SCALE_M`].
//! Trained with MSE on the focal future.
//!
//! Deterministic, one trajectory per reference path: at prediction the history is
//! re-normalized along each of the sample's top-K paths (Frenét frames) and each
//! mode is predicted, and tagged, in its own path's frame.

use burn::module::Module;
use burn::nn::{Linear, LinearConfig, Lstm, LstmConfig};
use burn::tensor::{Device, Tensor, TensorData, activation};
use frenet::Point2;
use prep::{Sample, SampleTransform};
use serde::{Deserialize, Serialize};

use crate::config::ModelConfig;
use crate::data::TrajectorySet;
use crate::error::{ConfigError, ModelError};
use crate::forecast::{Forecast, Mode};
use crate::network::{DataShape, Network, TrainStep, ValidScore};

/// Positions are divided by this before entering the network, metres.
pub const POSITION_SCALE_M: f32 = 10.0;

/// Histories per forward pass at prediction and validation.
const PREDICT_CHUNK: usize = 256;

/// Sizes of the network (defaults: the Argoverse baseline).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LstmEdConfig {
    /// Embedding size.
    pub embedding: usize,
    /// LSTM hidden size.
    pub hidden: usize,
}

impl Default for LstmEdConfig {
    fn default() -> Self {
        Self {
            embedding: 8,
            hidden: 16,
        }
    }
}

impl ModelConfig for LstmEdConfig {
    fn check(&self) -> Result<(), ConfigError> {
        ConfigError::positive("embedding", self.embedding)?;
        ConfigError::positive("hidden", self.hidden)
    }

    fn presets() -> Vec<(&'static str, &'static str, Self)> {
        vec![(
            "argoverse",
            "the Argoverse baseline: embedding 8, hidden 16",
            Self::default(),
        )]
    }
}

/// The network.
#[derive(Module, Debug)]
pub struct LstmEd {
    encoder_embedding: Linear,
    encoder: Lstm,
    decoder_embedding: Linear,
    decoder: Lstm,
    head: Linear,
    pred_steps: usize,
}

impl LstmEd {
    /// Predicts the future from the history.
    ///
    /// `history`: `[batch, obs, 2]` in the sample frame, metres. Returns
    /// `[batch, pred_steps, 2]`, metres.
    pub fn forward(&self, history: Tensor<3>) -> Tensor<3> {
        let [batch, obs, _] = history.dims();
        let x = history / POSITION_SCALE_M;
        let embedded = activation::relu(self.encoder_embedding.forward(x.clone()));
        let (_, mut state) = self.encoder.forward(embedded, None);
        let mut last = x.slice([0..batch, obs - 1..obs, 0..2]);
        let mut steps = Vec::with_capacity(self.pred_steps);
        for _ in 0..self.pred_steps {
            let e = activation::relu(self.decoder_embedding.forward(last.clone()));
            let (out, next) = self.decoder.forward(e, Some(state));
            state = next;
            last = last + self.head.forward(out);
            steps.push(last.clone());
        }
        Tensor::cat(steps, 1) * POSITION_SCALE_M
    }

    /// Predicts the futures of `histories` (`[n, obs, 2]` row-major), returning
    /// `[n, pred, 2]`, in forward passes of [`PREDICT_CHUNK`] histories.
    pub fn predict_flat(&self, histories: &[f32], obs: usize, device: &Device) -> Vec<f32> {
        let n = histories.len() / (obs * 2).max(1);
        let mut out = Vec::with_capacity(n * self.pred_steps * 2);
        let all: Vec<usize> = (0..n).collect();
        for chunk in all.chunks(PREDICT_CHUNK) {
            let x = rows(histories, obs, chunk, device);
            out.extend(
                self.forward(x)
                    .into_data()
                    .try_to_vec::<f32>()
                    .unwrap_or_default(),
            );
        }
        out
    }
}

/// Rows `indices` of `data` (`[n, steps, 2]` row-major) as a `[len, steps, 2]` tensor.
fn rows(data: &[f32], steps: usize, indices: &[usize], device: &Device) -> Tensor<3> {
    let row = steps * 2;
    let mut v = Vec::with_capacity(indices.len() * row);
    for &i in indices {
        v.extend_from_slice(&data[i * row..(i + 1) * row]);
    }
    Tensor::from_data(TensorData::new(v, [indices.len(), steps, 2]), device)
}

impl Network for LstmEd {
    type Config = LstmEdConfig;
    type Data = TrajectorySet;

    fn init(config: &LstmEdConfig, shape: DataShape, device: &Device) -> Self {
        LstmEd {
            encoder_embedding: LinearConfig::new(2, config.embedding).init(device),
            encoder: LstmConfig::new(config.embedding, config.hidden, true).init(device),
            decoder_embedding: LinearConfig::new(2, config.embedding).init(device),
            decoder: LstmConfig::new(config.embedding, config.hidden, true).init(device),
            head: LinearConfig::new(config.hidden, 2).init(device),
            pred_steps: shape.pred_steps,
        }
    }

    fn touch(&self, device: &Device) {
        let dummy = Tensor::<3>::from_data(TensorData::new(vec![0.0f32; 2], [1, 1, 2]), device);
        let _ = self.forward(dummy).into_data();
    }

    fn prepare(
        _config: &LstmEdConfig,
        samples: &[Sample],
        _shape: DataShape,
    ) -> Result<TrajectorySet, ModelError> {
        TrajectorySet::from_samples(samples)
    }

    fn len(data: &TrajectorySet) -> usize {
        data.len()
    }

    fn loss(
        &self,
        data: &TrajectorySet,
        indices: &[usize],
        _step: TrainStep,
        device: &Device,
    ) -> Tensor<1> {
        let x = rows(&data.histories, data.obs, indices, device);
        let y = rows(&data.futures, data.pred, indices, device);
        (self.forward(x) - y).powi_scalar(2).mean()
    }

    fn validate(
        &self,
        data: &TrajectorySet,
        indices: &[usize],
        device: &Device,
    ) -> Vec<ValidScore> {
        let x = rows(&data.histories, data.obs, indices, device);
        let pred = self
            .forward(x)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        let row = data.pred * 2;
        indices
            .iter()
            .enumerate()
            .map(|(j, &i)| {
                let (p, g) = (&pred[j * row..(j + 1) * row], data.future(i));
                let d: Vec<f64> = (0..data.pred)
                    .map(|t| f64::from((p[2 * t] - g[2 * t]).hypot(p[2 * t + 1] - g[2 * t + 1])))
                    .collect();
                let sq: f64 = p
                    .iter()
                    .zip(g)
                    .map(|(a, b)| f64::from((a - b) * (a - b)))
                    .sum();
                ValidScore {
                    loss: sq / row as f64,
                    ade_m: d.iter().sum::<f64>() / data.pred as f64,
                    fde_m: d[data.pred - 1],
                }
            })
            .collect()
    }

    fn forecast(
        &self,
        samples: &[&Sample],
        k: usize,
        device: &Device,
    ) -> Result<Vec<Forecast>, ModelError> {
        // One trajectory per (sample, reference path), predicted in one batched
        // pass: the history along path j, in the frame of path j, for every pair.
        let mut pairs: Vec<(usize, usize)> = Vec::new();
        let mut histories: Vec<f32> = Vec::new();
        let obs = samples.first().map_or(0, |s| s.focal_history.len());
        for (i, sample) in samples.iter().enumerate() {
            if sample.focal_history.len() != obs {
                return Err(ModelError::Data(format!(
                    "sample {} has {} observed steps, the first sample {obs}",
                    sample.scenario_id,
                    sample.focal_history.len()
                )));
            }
            let frame0 = sample.transform.frame_map(0)?;
            let paths = match &sample.transform {
                SampleTransform::Frenet { paths, .. } => paths.len().min(k),
                SampleTransform::Cartesian { .. } => 1.min(k),
            };
            let city_history: Vec<Point2> = sample
                .focal_history
                .iter()
                .map(|q| frame0.to_city([f64::from(q[0]), f64::from(q[1])]))
                .collect::<Result<_, _>>()?;
            for path in 0..paths {
                let frame = sample.transform.frame_map(path)?;
                for q in frame.to_sample_many(&city_history)? {
                    histories.extend([q[0] as f32, q[1] as f32]);
                }
                pairs.push((i, path));
            }
        }
        let flat = self.predict_flat(&histories, obs, device);
        let row = self.pred_steps * 2;
        let mut out = vec![Forecast::default(); samples.len()];
        for (j, &(i, path)) in pairs.iter().enumerate() {
            out[i].modes.push(Mode {
                path,
                points_sample: flat[j * row..(j + 1) * row]
                    .chunks(2)
                    .map(|q| [q[0], q[1]])
                    .collect(),
            });
        }
        Ok(out)
    }
}
