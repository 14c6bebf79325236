//! `bench train`: training steps of a model on synthetic scenes, against LSTM
//! ED+map's on the same samples in the same run, with the peak memory.

use prep::{Frame, NormalizerConfig, Sample, normalize};
use rayon::prelude::*;
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use serde::Serialize;

use crate::{ExperimentError, Result};

/// The figures of one `bench train` run.
#[derive(Clone, Debug, Serialize)]
pub struct TrainBenchReport {
    /// The model timed.
    pub model: String,
    /// The sample frame.
    pub frame: String,
    /// The training device (`cpu`, `wgpu`, `wgpu-cpu`, `cuda`).
    pub device: String,
    /// Synthetic scenarios generated (all of them are training samples here).
    pub scenarios: usize,
    /// The model's steps.
    pub timing: models::train::StepTiming,
    /// The baseline's (LSTM ED+map) steps on the same samples and batch size.
    pub baseline: models::train::StepTiming,
    /// One epoch over 10,000 scenes at the measured rate, minutes.
    pub epoch_10k_minutes: f64,
    /// Peak resident memory of the process (generation, samples and both models), MiB.
    pub peak_rss_mib: Option<f64>,
}

/// The process's peak resident set (`VmHWM`), MiB, where the OS reports it.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Generates `scenarios` synthetic scenes (seed `seed`), normalizes them into
/// `frame`, and times `steps` training steps of `model` (its default config
/// under `config`'s fields; the seed is `seed` unless `config` sets one) at
/// `batch_size`, then LSTM ED+map's on the same samples, both on `device`
/// ([`models::train::device_named`]).
///
/// # Errors
/// An unknown or untrainable model, a bad config, a device this build lacks,
/// generation, reading or normalization failing (every failure is listed).
#[allow(clippy::too_many_arguments)]
pub fn bench_train(
    model: &str,
    frame: Frame,
    config: &serde_json::Value,
    scenarios: usize,
    batch_size: usize,
    steps: usize,
    seed: u64,
    device: &str,
) -> Result<TrainBenchReport> {
    let device_name = device;
    let device = models::train::device_named(device)?;
    let entry = models::find(model)?;
    let time = entry.time_steps.ok_or_else(|| {
        ExperimentError::Usage(format!("`{model}` has no training steps to time"))
    })?;
    let baseline_entry = models::find("lstm-ed")?;
    let baseline_time = baseline_entry
        .time_steps
        .ok_or_else(|| ExperimentError::Usage("lstm-ed has no training steps".into()))?;
    let mut config = config.clone();
    if let Some(o) = config.as_object_mut() {
        o.entry("seed").or_insert(seed.into());
    }
    let samples = super::in_temp_dir("train", |dir| {
        let synth_config = synth::SynthConfig {
            scenarios,
            seed,
            ..synth::SynthConfig::default()
        };
        synth::write_dataset(dir, &synth_config, false)?;
        let data = dir.join("data");
        let read = ReadOptions::for_dir(&data, DatasetKind::Av1, None)?;
        let files = dataset::list_files(&data, DatasetKind::Av1)?;
        let normalizer = NormalizerConfig {
            frame,
            ..NormalizerConfig::default()
        };
        let results: Vec<std::result::Result<Vec<Sample>, String>> = files
            .par_iter()
            .map(|f| {
                let loaded = dataset::read_file(f, DatasetKind::Av1, &read)
                    .map_err(|e| format!("{}: {e}", f.display()))?;
                loaded
                    .iter()
                    .map(|s| normalize(s, &normalizer).map_err(|e| format!("{}: {e}", s.id)))
                    .collect()
            })
            .collect();
        let mut samples = Vec::new();
        let mut failed = Vec::new();
        for r in results {
            match r {
                Ok(s) => samples.extend(s),
                Err(e) => failed.push(e),
            }
        }
        if !failed.is_empty() {
            return Err(ExperimentError::Data(format!(
                "{} synthetic scenario(s) failed, first: {}",
                failed.len(),
                failed[0]
            )));
        }
        Ok(samples)
    })?;
    let timing = time(&config, &samples, batch_size, steps, &device)?;
    let baseline = baseline_time(&serde_json::json!({}), &samples, batch_size, steps, &device)?;
    Ok(TrainBenchReport {
        model: model.to_string(),
        device: device_name.to_string(),
        frame: frame.as_str().to_string(),
        scenarios: samples.len(),
        epoch_10k_minutes: 10_000.0 / timing.samples_per_s.max(1e-12) / 60.0,
        timing,
        baseline,
        peak_rss_mib: peak_rss_mib(),
    })
}

/// The report as `frenetshift bench` prints it.
impl std::fmt::Display for TrainBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "training steps: {} ({} parameters), {} frame, {} synthetic scenes, batch {}, {} steps after a warm-up step, device {}",
            r.model,
            r.timing.parameters,
            r.frame,
            r.scenarios,
            r.timing.batch_size,
            r.timing.steps,
            r.device
        )?;
        writeln!(
            f,
            "  {:<10} {:>9.1} ms/step {:>8.1} samples/s   loss {:.3} -> {:.3}",
            r.model,
            1e3 * r.timing.seconds_per_step,
            r.timing.samples_per_s,
            r.timing.loss_first_last.0,
            r.timing.loss_first_last.1
        )?;
        writeln!(
            f,
            "  baseline: lstm-ed ({} parameters) {:>9.1} ms/step {:>8.1} samples/s",
            r.baseline.parameters,
            1e3 * r.baseline.seconds_per_step,
            r.baseline.samples_per_s
        )?;
        writeln!(
            f,
            "  one epoch over 10,000 scenes: {:.1} min   target <= 5",
            r.epoch_10k_minutes
        )?;
        writeln!(
            f,
            "  data preparation ({} inputs): {:.0} samples/s on {} thread(s)",
            r.model,
            r.timing.prepare_samples_per_s,
            rayon::current_num_threads()
        )?;
        match r.peak_rss_mib {
            Some(m) => writeln!(f, "  peak memory (whole process): {m:.0} MiB"),
            None => writeln!(f, "  peak memory: not reported by this OS"),
        }
    }
}
