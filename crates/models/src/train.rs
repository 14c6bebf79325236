//! The training loop for LSTM ED: Adam (AdamW with weight decay), exponential
//! learning-rate decay per epoch, gradient-norm clipping, per-epoch validation,
//! the best checkpoint kept, atomic checkpoints, and resume.
//!
//! A run directory holds `config.json` (the resolved config, seed included),
//! `metrics.jsonl` (one object per finished epoch), `last.model` + `last.optim` +
//! `state.json` (written after every epoch) and `best.model` (lowest validation
//! ADE). Re-running with the same directory and config (the epoch count may
//! grow) resumes after the last finished epoch; training the same config twice
//! gives the same metrics.

use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device, Tensor, TensorData};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::data::TrajectorySet;
use crate::lstm_ed::{LstmEd, LstmEdConfig};
use crate::{ModelError, write_atomic};

/// Everything that determines a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Network sizes.
    pub model: LstmEdConfig,
    /// Epochs.
    pub epochs: usize,
    /// Samples per batch.
    pub batch_size: usize,
    /// Initial learning rate.
    pub learning_rate: f64,
    /// Learning rate multiplier per epoch.
    pub lr_decay: f64,
    /// Decoupled weight decay (AdamW) when above 0, else Adam.
    pub weight_decay: f64,
    /// Gradients are clipped to this global norm.
    pub grad_clip_norm: f64,
    /// Seed of weight initialisation and batch order.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            model: LstmEdConfig::default(),
            epochs: 20,
            batch_size: 64,
            learning_rate: 1e-3,
            lr_decay: 0.95,
            weight_decay: 0.0,
            grad_clip_norm: 1.0,
            seed: 1,
        }
    }
}

/// One finished epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Mean training MSE, m².
    pub train_loss: f64,
    /// Validation MSE, m².
    pub val_loss: f64,
    /// Validation ADE in the sample frame, metres.
    pub val_ade_m: f64,
    /// Validation FDE in the sample frame, metres.
    pub val_fde_m: f64,
    /// Learning rate used.
    pub learning_rate: f64,
    /// Wall time of the epoch, seconds.
    pub seconds: f64,
    /// Training samples per second.
    pub samples_per_s: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct RunState {
    epochs_done: usize,
    best_val_ade_m: f64,
    best_epoch: usize,
}

fn io(path: &Path, e: impl std::fmt::Display) -> ModelError {
    ModelError::Io {
        message: e.to_string(),
        path: path.to_path_buf(),
    }
}

/// burn's seed may be global to the backend: hold this while seeding and
/// drawing initial weights, so concurrent runs (tests, experiment pairs) cannot
/// interleave their draws.
static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Initialises a network reproducibly from `seed`.
///
/// burn initialises parameters lazily, on first use: a forward pass on a dummy
/// input inside the lock draws every initial weight before another run can touch
/// the generator.
pub fn seeded_init(config: &LstmEdConfig, seed: u64, device: &Device) -> LstmEd {
    let _guard = INIT_LOCK
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    device.seed(seed);
    let model = LstmEdConfig {
        pred_steps: config.pred_steps.max(1),
        ..config.clone()
    }
    .init(device);
    let dummy = Tensor::<3>::from_data(TensorData::new(vec![0.0f32; 2], [1, 1, 2]), device);
    let _ = model.forward(dummy).into_data();
    model.with_pred_steps(config.pred_steps)
}

/// The CPU training device (autodiff on flex).
pub fn training_device() -> Device {
    Device::flex().autodiff()
}

/// A batch of rows (`[len]` each) from `data` as a `[batch, steps, 2]` tensor.
fn batch(data: &[f32], row: usize, steps: usize, indices: &[usize], device: &Device) -> Tensor<3> {
    let mut v = Vec::with_capacity(indices.len() * row);
    for &i in indices {
        v.extend_from_slice(&data[i * row..(i + 1) * row]);
    }
    Tensor::from_data(TensorData::new(v, [indices.len(), steps, 2]), device)
}

fn scalar(t: Tensor<1>) -> f64 {
    t.into_data()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .map_or(f64::NAN, f64::from)
}

/// Predicts the futures of `histories` (`[n, obs, 2]`), returning `[n, pred, 2]`.
pub fn predict(
    model: &LstmEd,
    histories: &[f32],
    obs: usize,
    pred: usize,
    device: &Device,
) -> Vec<f32> {
    let n = histories.len() / (obs * 2).max(1);
    let mut out = Vec::with_capacity(n * pred * 2);
    let all: Vec<usize> = (0..n).collect();
    for chunk in all.chunks(256) {
        let x = batch(histories, obs * 2, obs, chunk, device);
        let y = model
            .forward(x)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        out.extend(y);
    }
    out
}

/// Mean ADE and FDE (metres) of predictions against a set's futures.
pub fn displacement_errors(pred: &[f32], set: &TrajectorySet) -> (f64, f64) {
    let (mut ade, mut fde) = (0.0, 0.0);
    for i in 0..set.len() {
        let (p, g) = (
            &pred[i * set.pred * 2..(i + 1) * set.pred * 2],
            set.future(i),
        );
        let d: Vec<f64> = (0..set.pred)
            .map(|t| f64::from((p[2 * t] - g[2 * t]).hypot(p[2 * t + 1] - g[2 * t + 1])))
            .collect();
        ade += d.iter().sum::<f64>() / set.pred as f64;
        fde += d[set.pred - 1];
    }
    let n = set.len().max(1) as f64;
    (ade / n, fde / n)
}

fn optimizer(config: &TrainConfig) -> ModuleOptimizer {
    let clip = Some(GradientClippingConfig::Norm(config.grad_clip_norm as f32));
    if config.weight_decay > 0.0 {
        AdamWConfig::new()
            .with_weight_decay(config.weight_decay as f32)
            .with_grad_clipping(clip)
            .init()
    } else {
        AdamConfig::new().with_grad_clipping(clip).init()
    }
}

/// Saves a model's weights atomically.
///
/// # Errors
/// Encoding or writing fails.
pub fn save_model(model: &LstmEd, path: &Path) -> Result<(), ModelError> {
    let bytes = model
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| io(path, format!("{e:?}")))?;
    write_atomic(path, &bytes)
}

/// Loads weights saved by [`save_model`] into a network of the given config.
///
/// # Errors
/// Reading or decoding fails, or the weights do not fit the config.
pub fn load_model(
    config: &LstmEdConfig,
    path: &Path,
    device: &Device,
) -> Result<LstmEd, ModelError> {
    let bytes = std::fs::read(path).map_err(|e| io(path, e))?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| io(path, format!("{e:?}")))?;
    // Initialising draws from burn's global generator too: go through the lock.
    seeded_init(config, 0, device)
        .try_load_record(record)
        .map_err(|e| io(path, format!("{e:?}")))
}

/// Trains (or resumes training) LSTM ED in `run`.
///
/// # Errors
/// Empty data, a run directory holding another config, or a file that cannot be
/// read or written.
pub fn train(
    run: &Path,
    config: &TrainConfig,
    train: &TrajectorySet,
    val: &TrajectorySet,
    progress: bool,
) -> Result<Vec<EpochMetrics>, ModelError> {
    if train.is_empty() || val.is_empty() {
        return Err(ModelError::Data(
            "training and validation sets must not be empty".into(),
        ));
    }
    std::fs::create_dir_all(run).map_err(|e| io(run, e))?;
    let config_path = run.join("config.json");
    let config_json = serde_json::to_string_pretty(config).map_err(|e| io(&config_path, e))?;
    let state_path = run.join("state.json");
    let device = training_device();
    let mut model = seeded_init(&config.model, config.seed, &device);
    let mut optim = optimizer(config);
    let mut state = RunState {
        epochs_done: 0,
        best_val_ade_m: f64::INFINITY,
        best_epoch: 0,
    };
    let mut history: Vec<EpochMetrics> = Vec::new();
    if state_path.exists() {
        // A run is identified by its config except the epoch count: asking for
        // more epochs continues it.
        let existing = std::fs::read_to_string(&config_path).map_err(|e| io(&config_path, e))?;
        let identity = |c: &TrainConfig| {
            serde_json::to_string(&TrainConfig {
                epochs: 0,
                ..c.clone()
            })
            .unwrap_or_default()
        };
        let same = serde_json::from_str::<TrainConfig>(&existing)
            .is_ok_and(|old| identity(&old) == identity(config));
        if !same {
            return Err(io(
                &config_path,
                "the run directory holds a different config; use another --out",
            ));
        }
        write_atomic(&config_path, config_json.as_bytes())?;
        let text = std::fs::read_to_string(&state_path).map_err(|e| io(&state_path, e))?;
        state = serde_json::from_str(&text).map_err(|e| io(&state_path, e))?;
        model = load_model(&config.model, &run.join("last.model"), &device)?;
        let optim_path = run.join("last.optim");
        let bytes = std::fs::read(&optim_path).map_err(|e| io(&optim_path, e))?;
        optim = optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| io(&optim_path, format!("{e:?}")))?;
        let metrics_path = run.join("metrics.jsonl");
        if let Ok(text) = std::fs::read_to_string(&metrics_path) {
            history = text
                .lines()
                .filter_map(|l| serde_json::from_str::<EpochMetrics>(l).ok())
                .filter(|m| m.epoch <= state.epochs_done)
                .collect();
        }
    } else {
        write_atomic(&config_path, config_json.as_bytes())?;
    }

    let bar = if progress {
        ProgressBar::new((config.epochs * train.len()) as u64)
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) = ProgressStyle::with_template(
        "train [{bar:40}] {pos}/{len} samples, epoch {msg} ({per_sec}, eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_position((state.epochs_done * train.len()) as u64);
    for epoch in state.epochs_done..config.epochs {
        let start = Instant::now();
        let lr = config.learning_rate * config.lr_decay.powi(epoch as i32);
        bar.set_message(format!("{}", epoch + 1));
        let (mut loss_sum, mut count) = (0.0, 0usize);
        for indices in train.epoch_batches(config.batch_size, config.seed, epoch) {
            let x = batch(
                &train.histories,
                train.obs * 2,
                train.obs,
                &indices,
                &device,
            );
            let y = batch(
                &train.futures,
                train.pred * 2,
                train.pred,
                &indices,
                &device,
            );
            let loss = (model.forward(x) - y).powi_scalar(2).mean();
            loss_sum += scalar(loss.clone()) * indices.len() as f64;
            count += indices.len();
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(lr, model, grads);
            bar.inc(indices.len() as u64);
        }
        let train_seconds = start.elapsed().as_secs_f64();
        let val_pred = predict(&model, &val.histories, val.obs, val.pred, &device);
        let (val_ade, val_fde) = displacement_errors(&val_pred, val);
        let val_loss = val_pred
            .iter()
            .zip(&val.futures)
            .map(|(p, g)| f64::from((p - g) * (p - g)))
            .sum::<f64>()
            / val_pred.len().max(1) as f64;
        let metrics = EpochMetrics {
            epoch: epoch + 1,
            train_loss: loss_sum / count.max(1) as f64,
            val_loss,
            val_ade_m: val_ade,
            val_fde_m: val_fde,
            learning_rate: lr,
            seconds: start.elapsed().as_secs_f64(),
            samples_per_s: count as f64 / train_seconds.max(1e-9),
        };
        // Checkpoint: weights and optimizer first, then the state that points at them.
        save_model(&model, &run.join("last.model"))?;
        let optim_bytes = optim
            .into_bytes()
            .map_err(|e| io(&run.join("last.optim"), format!("{e:?}")))?;
        write_atomic(&run.join("last.optim"), &optim_bytes)?;
        if val_ade < state.best_val_ade_m {
            state.best_val_ade_m = val_ade;
            state.best_epoch = epoch + 1;
            save_model(&model, &run.join("best.model"))?;
        }
        history.push(metrics);
        let lines: String = history
            .iter()
            .filter_map(|m| serde_json::to_string(m).ok())
            .map(|l| l + "\n")
            .collect();
        write_atomic(&run.join("metrics.jsonl"), lines.as_bytes())?;
        state.epochs_done = epoch + 1;
        let state_json = serde_json::to_string_pretty(&state).map_err(|e| io(&state_path, e))?;
        write_atomic(&state_path, state_json.as_bytes())?;
    }
    bar.finish_and_clear();
    Ok(history)
}
