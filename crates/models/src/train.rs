//! The one training loop, for every [`Network`]: Adam (AdamW with weight decay),
//! exponential learning-rate decay per epoch, gradient-norm clipping, per-epoch
//! validation, the best checkpoint kept, atomic checkpoints, and resume.
//!
//! A run directory holds `config.json` (the resolved config, seed included),
//! `data.json` (the sample shape the network was built for), `metrics.jsonl` (one
//! object per finished epoch), `last.model` + `last.optim` + `state.json` (written
//! after every epoch) and `best.model` (lowest validation ADE). Re-running with
//! the same directory and config (the epoch count may grow) resumes after the
//! last finished epoch; training the same config twice gives the same metrics.

use std::path::Path;
use std::time::Instant;

use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::{AdamConfig, AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device, Tensor};
use common::SplitMix64;
use indicatif::{ProgressBar, ProgressStyle};
use prep::Sample;
use serde::{Deserialize, Serialize};

use crate::config::{TrainConfig, parse_config};
use crate::error::{ConfigError, ModelError, io_error, write_file};
use crate::forecast::{Forecast, Forecaster};
use crate::network::{DataShape, Network, TrainStep, ValidScore};

/// One finished epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch number, from 1.
    pub epoch: usize,
    /// Mean training loss (the model's, e.g. MSE in m²).
    pub train_loss: f64,
    /// Mean validation loss.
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

/// One line: the epoch's losses, validation errors, rate and speed.
impl std::fmt::Display for EpochMetrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "epoch {:>3}: train loss {:.4}, val ADE {:.3} m, FDE {:.3} m, lr {:.2e}, {:.0} samples/s",
            self.epoch,
            self.train_loss,
            self.val_ade_m,
            self.val_fde_m,
            self.learning_rate,
            self.samples_per_s
        )
    }
}

/// The finished epochs a run directory's `metrics.jsonl` records, in file
/// order (empty when it has none: a run not trained yet, or NN+map's index).
/// Lines that do not parse (a write cut short) are left out.
pub fn read_history(run: &Path) -> Vec<EpochMetrics> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .map(|text| {
            text.lines()
                .filter_map(|l| serde_json::from_str::<EpochMetrics>(l).ok())
                .collect()
        })
        .unwrap_or_default()
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct RunState {
    epochs_done: usize,
    best_val_ade_m: f64,
    best_epoch: usize,
    /// SHA-256 of each checkpoint file as written (`last.model`, `last.optim`,
    /// `best.model`): a resume or a load checks the file against it first.
    #[serde(default)]
    checkpoints: std::collections::BTreeMap<String, String>,
}

/// The name a checkpoint is written under before `state.json` commits it
/// (`last.model` → `last.model.next`).
pub fn pending_name(name: &str) -> String {
    format!("{name}.next")
}

impl RunState {
    /// The bytes of checkpoint `name` of `run`, checked against the hash this
    /// state recorded when it was written.
    ///
    /// A checkpoint is written as `<name>.next`, then `state.json` commits it,
    /// then it is renamed to `<name>`: a run killed between the two last steps
    /// left the committed checkpoint pending, and this finishes the rename.
    fn read_checkpoint(&self, run: &Path, name: &str) -> Result<Vec<u8>, ModelError> {
        let path = run.join(name);
        let want = self.checkpoints.get(name);
        let pending = run.join(pending_name(name));
        if let (Some(want), Ok(bytes)) = (want, std::fs::read(&pending))
            && &common::sha256_hex(&bytes) == want
        {
            std::fs::rename(&pending, &path).map_err(|e| io_error(&pending, e))?;
            return Ok(bytes);
        }
        let bytes = std::fs::read(&path).map_err(|e| io_error(&path, e))?;
        let Some(want) = want else {
            return Err(io_error(
                &path,
                "state.json records no hash of it (a run of an older frenetshift): train into a fresh folder",
            ));
        };
        let got = common::sha256_hex(&bytes);
        if &got != want {
            return Err(io_error(
                &path,
                format!(
                    "changed since training wrote it (sha256 {} now, {} in state.json): train into a fresh folder",
                    &got[..12],
                    &want[..want.len().min(12)]
                ),
            ));
        }
        Ok(bytes)
    }
}

/// burn's seed is global to the backend: hold this while seeding and drawing
/// initial weights, so concurrent runs (tests, experiment pairs) cannot
/// interleave their draws.
static INIT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Visits every parameter burn has not drawn yet (burn initialises a parameter
/// on its first use): counts them, and draws them when `draw` is set.
struct LazyParams {
    draw: bool,
    count: usize,
}

impl LazyParams {
    fn see<T: burn::module::ParameterValue>(&mut self, param: &burn::module::Param<T>) {
        if !param.is_initialized() {
            self.count += 1;
            if self.draw {
                let _ = param.val();
            }
        }
    }
}

impl burn::module::ModuleVisitor for LazyParams {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        self.see(param);
    }
    fn visit_int<const D: usize>(
        &mut self,
        param: &burn::module::Param<Tensor<D, burn::tensor::Int>>,
    ) {
        self.see(param);
    }
    fn visit_bool<const D: usize>(
        &mut self,
        param: &burn::module::Param<Tensor<D, burn::tensor::Bool>>,
    ) {
        self.see(param);
    }
}

/// Parameters of `module` that burn has not drawn yet: each would draw from
/// the backend's global generator on first use, racing any run beside it.
pub fn lazy_parameters<M: burn::module::Module>(module: &M) -> usize {
    let mut lazy = LazyParams {
        draw: false,
        count: 0,
    };
    module.visit(&mut lazy);
    lazy.count
}

/// Initialises a network reproducibly from `seed`.
///
/// burn initialises parameters lazily, on first use. Inside the lock,
/// [`Network::touch`] draws the weights its minimal forward pass uses (in the
/// order every earlier run drew them), then every parameter that pass did not
/// reach is drawn too (LaneGCN's attention and lane-fusion weights are skipped
/// by a scene without neighbours or lane links): no weight is left to be drawn
/// later, outside the lock, from a generator another run is using. After this
/// call the network holds no lazy parameter ([`lazy_parameters`] is 0), so
/// training never touches burn's global generator.
pub fn seeded_init<N: Network>(
    config: &N::Config,
    shape: DataShape,
    seed: u64,
    device: &Device,
) -> N {
    let _guard = INIT_LOCK
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    device.seed(seed);
    let model = N::init(config, shape, device);
    model.touch(device);
    model.visit(&mut LazyParams {
        draw: true,
        count: 0,
    });
    model
}

/// The CPU training device (autodiff on flex).
pub fn training_device() -> Device {
    Device::flex().autodiff()
}

/// The devices [`device_named`] knows, for messages.
pub const DEVICE_NAMES: &str = "cpu, wgpu, wgpu-cpu, cuda";

/// A training device by name (autodiff on it): `cpu` (burn's flex, what every
/// run uses), `wgpu` (the GPU wgpu picks: Vulkan, Metal or DX12), `wgpu-cpu`
/// (wgpu's CPU adapter: a software Vulkan driver such as Mesa's lavapipe),
/// `cuda` (the first NVIDIA GPU). The GPU devices need `models` built with the
/// `wgpu` or `cuda` feature.
///
/// # Errors
/// An unknown name, or a backend this build does not have (naming the feature).
pub fn device_named(name: &str) -> Result<Device, ModelError> {
    #[allow(unused_variables)]
    let missing = |feature: &str| {
        ModelError::Config(ConfigError::new(
            "device",
            format!(
                "`{name}` needs frenetshift built with `--features {feature}` (this build has no {feature} backend)"
            ),
        ))
    };
    match name {
        "cpu" => Ok(training_device()),
        #[cfg(feature = "wgpu")]
        "wgpu" => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice).autodiff()),
        #[cfg(feature = "wgpu")]
        "wgpu-cpu" => Ok(Device::wgpu(burn::tensor::DeviceKind::Cpu).autodiff()),
        #[cfg(not(feature = "wgpu"))]
        "wgpu" | "wgpu-cpu" => Err(missing("wgpu")),
        #[cfg(feature = "cuda")]
        "cuda" => Ok(Device::cuda(0).autodiff()),
        #[cfg(not(feature = "cuda"))]
        "cuda" => Err(missing("cuda")),
        other => Err(ModelError::Config(ConfigError::new(
            "device",
            format!("unknown device `{other}` (one of {DEVICE_NAMES})"),
        ))),
    }
}

/// The first value of a one-element tensor.
pub(crate) fn scalar(t: Tensor<1>) -> f64 {
    t.into_data()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .map_or(f64::NAN, f64::from)
}

/// The batches of one epoch over `n` items: indices shuffled by a generator seeded
/// from `(seed, epoch)`, so an epoch's order does not depend on earlier epochs
/// (resuming reproduces it). `batch_size` must be positive (checked configs are).
pub fn epoch_batches(n: usize, batch_size: usize, seed: u64, epoch: usize) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..n).collect();
    SplitMix64::new(seed ^ (epoch as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)).shuffle(&mut order);
    order
        .chunks(batch_size.max(1))
        .map(<[usize]>::to_vec)
        .collect()
}

/// Items per validation forward pass.
const VALID_CHUNK: usize = 256;

fn optimizer<C>(config: &TrainConfig<C>) -> ModuleOptimizer {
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

/// Saves a network's weights atomically; returns the SHA-256 of what it wrote.
///
/// # Errors
/// Encoding or writing fails.
pub fn save_model<N: Network>(model: &N, path: &Path) -> Result<String, ModelError> {
    let bytes = model
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| io_error(path, format!("cannot encode the weights: {e:?}")))?;
    write_file(path, &bytes)?;
    Ok(common::sha256_hex(&bytes))
}

/// Counts non-finite values over every float parameter of a module.
struct NonFinite(usize);

impl burn::module::ModuleVisitor for NonFinite {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        let values = param
            .val()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        self.0 += values.iter().filter(|v| !v.is_finite()).count();
    }
}

/// Loads weights saved by [`save_model`] into a network of the given config and shape.
///
/// # Errors
/// Reading or decoding fails, the weights do not fit the config, or some are
/// not finite.
pub fn load_model<N: Network>(
    config: &N::Config,
    shape: DataShape,
    path: &Path,
    device: &Device,
) -> Result<N, ModelError> {
    let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
    weights_from_bytes(config, shape, bytes, path, device)
}

/// [`load_model`] of weights already read from `path` (named in errors).
fn weights_from_bytes<N: Network>(
    config: &N::Config,
    shape: DataShape,
    bytes: Vec<u8>,
    path: &Path,
    device: &Device,
) -> Result<N, ModelError> {
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| io_error(path, format!("not a weights file: {e:?}")))?;
    // Initialising draws from burn's global generator too: go through the lock.
    let network = seeded_init::<N>(config, shape, 0, device)
        .try_load_record(record)
        .map_err(|e| io_error(path, format!("the weights do not fit the config: {e:?}")))?;
    // Loaded weights are trusted only when finite.
    let mut bad = NonFinite(0);
    network.visit(&mut bad);
    if bad.0 > 0 {
        return Err(io_error(path, format!("{} weights are not finite", bad.0)));
    }
    Ok(network)
}

/// Reads and parses a JSON file of the run directory.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_error(path, e))?;
    serde_json::from_str(&text).map_err(|e| io_error(path, e))
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), ModelError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| io_error(path, e))?;
    write_file(path, text.as_bytes())
}

/// A trained network loaded from its run directory, with the device it runs on.
pub struct Trained<N: Network> {
    /// The network (best checkpoint).
    pub network: N,
    /// Its training config.
    pub config: TrainConfig<N::Config>,
    /// The sample shape it was built for.
    pub shape: DataShape,
    /// The device it runs on.
    pub device: Device,
}

impl<N: Network> Trained<N> {
    /// Loads `best.model` of a finished run.
    ///
    /// # Errors
    /// Missing or unreadable run files.
    pub fn load(run: &Path) -> Result<Self, ModelError> {
        let config: TrainConfig<N::Config> = read_json(&run.join("config.json"))?;
        let shape: DataShape = read_json(&run.join("data.json"))?;
        let device = training_device();
        let state: RunState = read_json(&run.join("state.json"))?;
        let best = state.read_checkpoint(run, "best.model")?;
        let network =
            weights_from_bytes::<N>(&config.model, shape, best, &run.join("best.model"), &device)?;
        Ok(Self {
            network,
            config,
            shape,
            device,
        })
    }
}

impl<N: Network> Forecaster for Trained<N> {
    fn predict(&self, samples: &[&Sample], k: usize) -> Result<Vec<Forecast>, ModelError> {
        self.network.forecast(samples, k, &self.device)
    }
}

/// Trains (or resumes training) network `N` in `run` on the samples with a future.
///
/// # Errors
/// A config that fails its check, empty data, a run directory holding another
/// config, or a file that cannot be read or written.
pub fn train<N: Network>(
    run: &Path,
    config: &TrainConfig<N::Config>,
    train: &[Sample],
    val: &[Sample],
    progress: bool,
) -> Result<Vec<EpochMetrics>, ModelError> {
    config.check()?;
    let shape = DataShape::of(train)?;
    let val_shape = DataShape::of(val)?;
    if val_shape != shape {
        return Err(ModelError::Data(format!(
            "validation samples have {} + {} steps, training samples {} + {}",
            val_shape.obs_steps, val_shape.pred_steps, shape.obs_steps, shape.pred_steps
        )));
    }
    let train_data = N::prepare(&config.model, train, shape)?;
    let val_data = N::prepare(&config.model, val, shape)?;
    let (n_train, n_val) = (N::len(&train_data), N::len(&val_data));
    if n_train == 0 || n_val == 0 {
        return Err(ModelError::Data(
            "training and validation sets must not be empty".into(),
        ));
    }
    std::fs::create_dir_all(run).map_err(|e| io_error(run, e))?;
    let config_path = run.join("config.json");
    let state_path = run.join("state.json");
    let shape_path = run.join("data.json");
    let device = training_device();
    let mut model = seeded_init::<N>(&config.model, shape, config.seed, &device);
    let mut optim = optimizer(config);
    let mut state = RunState {
        epochs_done: 0,
        best_val_ade_m: f64::INFINITY,
        best_epoch: 0,
        checkpoints: std::collections::BTreeMap::new(),
    };
    let mut history: Vec<EpochMetrics> = Vec::new();
    if state_path.exists() {
        // A run is identified by its config except the epoch count, and by its
        // data shape: asking for more epochs continues it.
        let identity = |c: &TrainConfig<N::Config>| TrainConfig {
            epochs: 0,
            ..c.clone()
        };
        let same = read_json::<TrainConfig<N::Config>>(&config_path)
            .is_ok_and(|old| identity(&old) == identity(config))
            && read_json::<DataShape>(&shape_path).is_ok_and(|old| old == shape);
        if !same {
            return Err(io_error(
                &config_path,
                "the run directory holds a different config or data shape; use another --out",
            ));
        }
        write_json(&config_path, config)?;
        state = read_json(&state_path)?;
        let last = state.read_checkpoint(run, "last.model")?;
        model =
            weights_from_bytes::<N>(&config.model, shape, last, &run.join("last.model"), &device)?;
        // The best checkpoint too: a finished run asked again trains nothing,
        // and must not report success over a changed `best.model`.
        state.read_checkpoint(run, "best.model")?;
        let optim_path = run.join("last.optim");
        let bytes = state.read_checkpoint(run, "last.optim")?;
        optim = optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| io_error(&optim_path, format!("not an optimizer state: {e:?}")))?;
        history = read_history(run)
            .into_iter()
            .filter(|m| m.epoch <= state.epochs_done)
            .collect();
    } else {
        write_json(&config_path, config)?;
        write_json(&shape_path, &shape)?;
    }

    let bar = if progress {
        ProgressBar::new((config.epochs * n_train) as u64)
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) = ProgressStyle::with_template(
        "train [{bar:40}] {pos}/{len} samples, epoch {msg} ({per_sec}, eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_position((state.epochs_done * n_train) as u64);
    let val_indices: Vec<usize> = (0..n_val).collect();
    for epoch in state.epochs_done..config.epochs {
        let start = Instant::now();
        let lr = config.learning_rate_at(epoch);
        bar.set_message(format!("{}", epoch + 1));
        let (mut loss_sum, mut count) = (0.0, 0usize);
        for (step, indices) in epoch_batches(n_train, config.batch_size, config.seed, epoch)
            .into_iter()
            .enumerate()
        {
            let at = TrainStep {
                epoch,
                epochs: config.epochs,
                step,
                seed: config.seed,
            };
            let loss = model.loss(&train_data, &indices, at, &device);
            let value = scalar(loss.clone());
            if !value.is_finite() {
                return Err(ModelError::Data(format!(
                    "epoch {}, step {}: the training loss is {value}; lower learning_rate or check the data",
                    epoch + 1,
                    step + 1
                )));
            }
            loss_sum += value * indices.len() as f64;
            count += indices.len();
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(lr, model, grads);
            bar.inc(indices.len() as u64);
        }
        let train_seconds = start.elapsed().as_secs_f64();
        let errors: Vec<_> = val_indices
            .chunks(VALID_CHUNK)
            .flat_map(|chunk| model.validate(&val_data, chunk, &device))
            .collect();
        let mean = |f: fn(&ValidScore) -> f64| {
            errors.iter().map(f).sum::<f64>() / errors.len().max(1) as f64
        };
        let (val_ade, val_fde, val_loss) = (mean(|e| e.ade_m), mean(|e| e.fde_m), mean(|e| e.loss));
        // Finite training losses can still leave weights that predict NaN:
        // fail before this epoch is checkpointed, as for a NaN training loss.
        if !(val_ade.is_finite() && val_fde.is_finite() && val_loss.is_finite()) {
            return Err(ModelError::Data(format!(
                "epoch {}: the validation error is not finite (ADE {val_ade}, FDE {val_fde}, loss {val_loss}): the weights diverged; lower learning_rate or check the data",
                epoch + 1
            )));
        }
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
        // Each file goes to `<name>.next` first; `state.json` commits them with
        // their hashes; then they take their names (see `read_checkpoint`).
        let mut written = vec!["last.model", "last.optim"];
        let last = save_model(&model, &run.join(pending_name("last.model")))?;
        state.checkpoints.insert("last.model".into(), last);
        let optim_path = run.join(pending_name("last.optim"));
        let optim_bytes = optim
            .into_bytes()
            .map_err(|e| io_error(&optim_path, format!("cannot encode: {e:?}")))?;
        write_file(&optim_path, &optim_bytes)?;
        state
            .checkpoints
            .insert("last.optim".into(), common::sha256_hex(&optim_bytes));
        if val_ade < state.best_val_ade_m {
            state.best_val_ade_m = val_ade;
            state.best_epoch = epoch + 1;
            let best = save_model(&model, &run.join(pending_name("best.model")))?;
            state.checkpoints.insert("best.model".into(), best);
            written.push("best.model");
        }
        history.push(metrics);
        let lines: String = history
            .iter()
            .filter_map(|m| serde_json::to_string(m).ok())
            .map(|l| l + "\n")
            .collect();
        write_file(&run.join("metrics.jsonl"), lines.as_bytes())?;
        state.epochs_done = epoch + 1;
        write_json(&state_path, &state)?;
        for name in written {
            let pending = run.join(pending_name(name));
            std::fs::rename(&pending, run.join(name)).map_err(|e| io_error(&pending, e))?;
        }
    }
    bar.finish_and_clear();
    Ok(history)
}

/// The timing of training steps of one model on one batch size.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepTiming {
    /// Trainable parameters.
    pub parameters: usize,
    /// Training items (samples with a future).
    pub items: usize,
    /// Samples per step.
    pub batch_size: usize,
    /// Steps timed (after one untimed warm-up step).
    pub steps: usize,
    /// Wall time per step (forward, backward, optimizer), seconds.
    pub seconds_per_step: f64,
    /// Training samples per second.
    pub samples_per_s: f64,
    /// Loss of the first and of the last timed step.
    pub loss_first_last: (f64, f64),
    /// Samples per second through the model's data preparation
    /// ([`Network::prepare`]: LaneGCN's lane graphs, LSTM ED's trajectories),
    /// on the threads rayon has.
    pub prepare_samples_per_s: f64,
}

/// Times `steps` training steps of network `N` at `batch_size` on `samples`
/// (shuffled batches, cycled), after one untimed warm-up step.
///
/// # Errors
/// A config that fails its check, or samples the model cannot use.
pub fn time_steps<N: Network>(
    config: &serde_json::Value,
    samples: &[Sample],
    batch_size: usize,
    steps: usize,
    device: &Device,
) -> Result<StepTiming, ModelError> {
    let config = parse_config::<N::Config>(config)?;
    ConfigError::positive("batch_size", batch_size)?;
    let shape = DataShape::of(samples)?;
    let prepare_started = Instant::now();
    let data = N::prepare(&config.model, samples, shape)?;
    let prepare_s = prepare_started.elapsed().as_secs_f64();
    let items = N::len(&data);
    if items == 0 {
        return Err(ModelError::Data("no training sample".into()));
    }
    // Weights are drawn on the CPU and moved: every device starts from the
    // same ones (each backend has its own generator), so losses compare.
    let mut model =
        seeded_init::<N>(&config.model, shape, config.seed, &training_device()).fork(device);
    let parameters = model.num_params();
    let mut optim = optimizer(&config);
    let batches: Vec<Vec<usize>> = (0..)
        .flat_map(|epoch| epoch_batches(items, batch_size, config.seed, epoch))
        .filter(|b| b.len() == batch_size.min(items))
        .take(steps.max(1) + 1)
        .collect();
    let mut losses = Vec::with_capacity(batches.len());
    let mut started = Instant::now();
    for (i, indices) in batches.iter().enumerate() {
        if i == 1 {
            started = Instant::now();
        }
        let at = TrainStep {
            epoch: 0,
            epochs: 1,
            step: i,
            seed: config.seed,
        };
        let loss = model.loss(&data, indices, at, device);
        losses.push(scalar(loss.clone()));
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(config.learning_rate, model, grads);
    }
    let timed = batches.len() - 1;
    let seconds = started.elapsed().as_secs_f64();
    let per_step = seconds / timed.max(1) as f64;
    Ok(StepTiming {
        parameters,
        items,
        batch_size: batch_size.min(items),
        steps: timed,
        seconds_per_step: per_step,
        samples_per_s: batch_size.min(items) as f64 / per_step.max(1e-12),
        loss_first_last: (
            losses.get(1).copied().unwrap_or(f64::NAN),
            losses.last().copied().unwrap_or(f64::NAN),
        ),
        prepare_samples_per_s: samples.len() as f64 / prepare_s.max(1e-12),
    })
}
