//! `frenetshift train` and `frenetshift predict`: baselines on a shift benchmark.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use frenet::Point2;
use models::data::TrajectorySet;
use models::nn::NearestNeighbours;
use models::train::{TrainConfig, load_model, predict as lstm_predict, training_device};
use prep::cache::{Cache, preprocess};
use prep::{NormalizerConfig, Sample};
use scene::DatasetKind;
use serde::{Deserialize, Serialize};
use shift::{Manifest, Subset};

use crate::io::write_atomic;
use crate::prep_cmd::FrameArg;
use crate::scan::read_options;

/// The baseline models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelArg {
    /// Nearest neighbours (no training: the index is saved).
    Nn,
    /// LSTM encoder-decoder.
    LstmEd,
}

/// Modes predicted per scenario.
pub const K: usize = 6;

/// What a run directory records about itself (`run.json`).
#[derive(Debug, Serialize, Deserialize)]
struct RunInfo {
    model: ModelArg,
    frame: prep::Frame,
    normalizer: NormalizerConfig,
    bench: String,
}

/// Arguments of `frenetshift train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Shift benchmark folder (holds `manifest.json`).
    #[arg(long)]
    bench: PathBuf,
    /// Model.
    #[arg(long, value_enum)]
    model: ModelArg,
    /// Sample frame.
    #[arg(long, value_enum, default_value_t = FrameArg::Frenet)]
    frame: FrameArg,
    /// Training config (JSON, `models::train::TrainConfig`; fields default when absent).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override the number of epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// Run directory (resumes when it holds a run of the same config).
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `frenetshift predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Run directory written by `frenetshift train`.
    #[arg(long)]
    run: PathBuf,
    /// Shift benchmark folder.
    #[arg(long)]
    bench: PathBuf,
    /// Split to predict.
    #[arg(long, value_enum, default_value_t = SplitArg::Test)]
    split: SplitArg,
    /// Output folder: `predictions.json` and `metrics.json`.
    #[arg(long)]
    out: PathBuf,
}

/// Splits on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SplitArg {
    /// Seen domains, validation.
    Val,
    /// Unseen domains.
    Test,
}

fn load_manifest(bench: &Path) -> Result<Manifest> {
    let path = bench.join("manifest.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a shift manifest", path.display()))
}

/// Normalizes (through the cache in `BENCH/cache`) and loads the samples of the
/// manifest entries in `subsets`, in manifest order, with their domains.
fn samples(
    bench: &Path,
    manifest: &Manifest,
    normalizer: &NormalizerConfig,
    subsets: &[Subset],
) -> Result<Vec<(Sample, usize)>> {
    let entries: Vec<&shift::Entry> = manifest
        .scenarios
        .iter()
        .filter(|e| subsets.contains(&e.split))
        .collect();
    let Some(first) = entries.first() else {
        bail!("the manifest has no scenario in {subsets:?}");
    };
    let kind = match Path::new(&first.file).extension().and_then(|e| e.to_str()) {
        Some("csv") => DatasetKind::Av1,
        Some("parquet") => DatasetKind::Av2,
        Some("xml") => DatasetKind::CommonRoad,
        _ => bail!("{}: unknown scenario file type", first.file),
    };
    let data_dir = Path::new(&first.file).parent().unwrap_or(Path::new("."));
    let read = read_options(data_dir, kind, None)?;
    let cache = Cache::open(&bench.join("cache"), normalizer)?;
    let mut files: Vec<PathBuf> = entries.iter().map(|e| PathBuf::from(&e.file)).collect();
    files.sort();
    files.dedup();
    let report = preprocess(&files, kind, &read, normalizer, &cache, true);
    if !report.failures.is_empty() {
        for (f, why) in &report.failures {
            eprintln!("  {}: {why}", f.display());
        }
        bail!("{} file(s) could not be normalized", report.failures.len());
    }
    entries
        .iter()
        .map(|e| Ok((cache.read(&e.id)?, e.domain)))
        .collect()
}

/// Reads a training config (JSON; absent fields take their defaults), if a path is given.
///
/// # Errors
/// The file cannot be read or is not a training config.
pub fn load_train_config(path: Option<&PathBuf>) -> Result<Option<TrainConfig>> {
    path.map(|p| {
        let text =
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a training config", p.display()))
    })
    .transpose()
}

/// Runs `train`.
pub fn run_train(args: &TrainArgs) -> Result<()> {
    let config = load_train_config(args.config.as_ref())?;
    train_run(
        &args.bench,
        args.model,
        args.frame.into(),
        config,
        args.epochs,
        &args.out,
        true,
    )
}

/// Trains `model` in `frame` on the benchmark's train split into run directory `out`
/// (NN+map: builds and saves the index). Resumes an unfinished LSTM run.
///
/// # Errors
/// Unreadable benchmark, normalization failures, or training errors.
pub fn train_run(
    bench: &Path,
    model: ModelArg,
    frame: prep::Frame,
    config: Option<TrainConfig>,
    epochs: Option<usize>,
    out: &Path,
    verbose: bool,
) -> Result<()> {
    let manifest = load_manifest(bench)?;
    let normalizer = NormalizerConfig {
        frame,
        ..NormalizerConfig::default()
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let info = RunInfo {
        model,
        frame,
        normalizer: normalizer.clone(),
        bench: bench.display().to_string(),
    };
    write_atomic(
        &out.join("run.json"),
        serde_json::to_string_pretty(&info)?.as_bytes(),
    )?;
    let train_samples = samples(bench, &manifest, &normalizer, &[Subset::Train])?;
    let train_set = TrajectorySet::from_samples(train_samples.iter().map(|(s, _)| s))?;
    match model {
        ModelArg::Nn => {
            let bytes = postcard::to_stdvec(&train_set).context("encoding the NN index")?;
            write_atomic(&out.join("nn.index"), &bytes)?;
            if verbose {
                println!(
                    "NN+map index of {} training samples -> {}",
                    train_set.len(),
                    out.display()
                );
            }
        }
        ModelArg::LstmEd => {
            let mut config = config.unwrap_or_default();
            if let Some(e) = epochs {
                config.epochs = e;
            }
            config.model.pred_steps = train_set.pred;
            let val_samples = samples(bench, &manifest, &normalizer, &[Subset::Val])?;
            let val_set = TrajectorySet::from_samples(val_samples.iter().map(|(s, _)| s))?;
            let history = models::train::train(out, &config, &train_set, &val_set, true)?;
            if verbose {
                for m in &history {
                    println!(
                        "epoch {:>3}: train MSE {:.4} m², val ADE {:.3} m, FDE {:.3} m, lr {:.2e}, {:.0} samples/s",
                        m.epoch,
                        m.train_loss,
                        m.val_ade_m,
                        m.val_fde_m,
                        m.learning_rate,
                        m.samples_per_s
                    );
                }
            }
        }
    }
    Ok(())
}

/// One scenario's prediction, city frame.
#[derive(Debug, Serialize)]
struct Prediction {
    id: String,
    domain: usize,
    /// `[K][pred][2]`, city frame, metres.
    modes: Vec<Vec<[f64; 2]>>,
    /// One per mode, or null (deterministic models: the mode order is the ranking).
    probabilities: Option<Vec<f64>>,
    /// `[pred][2]`, city frame (from the sample, exact to 1e-5 m).
    ground_truth: Vec<[f64; 2]>,
}

fn to_city(map: &prep::FrameMap, flat: &[f32]) -> Vec<[f64; 2]> {
    flat.chunks(2)
        .map(|q| {
            let p = map.to_city([f64::from(q[0]), f64::from(q[1])]);
            [p.x, p.y]
        })
        .collect()
}

/// Runs `predict`: K = 6 city-frame trajectories per scenario, and their metrics.
pub fn run_predict(args: &PredictArgs) -> Result<()> {
    let subset = match args.split {
        SplitArg::Val => Subset::Val,
        SplitArg::Test => Subset::Test,
    };
    let outcome = predict_run(&args.run, &args.bench, subset, &args.out)?;
    println!(
        "modes produced per scenario (count: scenarios): {:?}",
        outcome.modes_produced
    );
    for (k, g) in &outcome.by_k {
        let all = g.combined(|_| true);
        println!(
            "K={k}: minADE {:.3} m, minFDE {:.3} m, MR {:.3} over {} scenarios",
            all.min_ade, all.min_fde, all.mr, all.count
        );
    }
    Ok(())
}

/// What [`predict_run`] measured.
pub struct PredictOutcome {
    /// Metrics per K (1 and 6), grouped by domain.
    pub by_k: BTreeMap<usize, eval::Grouped<usize>>,
    /// Number of modes produced → number of scenarios.
    pub modes_produced: BTreeMap<usize, usize>,
}

/// Predicts every scenario of `subset` with the run in `run`, writing
/// `out/predictions.json` and `out/metrics.json`.
///
/// # Errors
/// An unreadable run or benchmark, or a sample that cannot be denormalized.
pub fn predict_run(
    run: &Path,
    bench: &Path,
    subset: Subset,
    out_dir: &Path,
) -> Result<PredictOutcome> {
    let info_path = run.join("run.json");

    let info: RunInfo = serde_json::from_str(
        &std::fs::read_to_string(&info_path)
            .with_context(|| format!("reading {}", info_path.display()))?,
    )
    .with_context(|| format!("{}: not a run", info_path.display()))?;
    let manifest = load_manifest(bench)?;
    let samples = samples(bench, &manifest, &info.normalizer, &[subset])?;
    let nn = match info.model {
        ModelArg::Nn => {
            let path = run.join("nn.index");
            let bytes =
                std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            Some(NearestNeighbours::new(
                postcard::from_bytes(&bytes)
                    .with_context(|| format!("{}: bad index", path.display()))?,
            ))
        }
        ModelArg::LstmEd => None,
    };
    let device = training_device();
    let lstm = match info.model {
        ModelArg::LstmEd => {
            let config: TrainConfig =
                serde_json::from_str(&std::fs::read_to_string(run.join("config.json"))?)?;
            Some((
                load_model(&config.model, &run.join("best.model"), &device)?,
                config,
            ))
        }
        ModelArg::Nn => None,
    };
    let mut out = Vec::with_capacity(samples.len());
    let mut modes_produced: BTreeMap<usize, usize> = BTreeMap::new();
    let mut by_k: BTreeMap<usize, eval::Grouped<usize>> = BTreeMap::new();
    // LSTM ED: one trajectory per (scenario, reference path), predicted in one
    // batched pass: (history along path k, frame of path k) for every pair.
    let mut lstm_modes: Vec<Vec<Vec<[f64; 2]>>> = vec![Vec::new(); samples.len()];
    if let Some((model, config)) = &lstm {
        let mut pairs: Vec<(usize, prep::FrameMap)> = Vec::new();
        let mut histories: Vec<f32> = Vec::new();
        for (i, (sample, _)) in samples.iter().enumerate() {
            let frame0 = sample.transform.frame_map(0)?;
            let paths = match &sample.transform {
                prep::SampleTransform::Frenet { paths, .. } => paths.len().min(K),
                prep::SampleTransform::Cartesian { .. } => 1,
            };
            let city_history: Vec<Point2> = sample
                .focal_history
                .iter()
                .map(|q| frame0.to_city([f64::from(q[0]), f64::from(q[1])]))
                .collect();
            for k in 0..paths {
                let frame = sample.transform.frame_map(k)?;
                histories.extend(
                    frame
                        .to_sample_many(&city_history)
                        .iter()
                        .flat_map(|q| [q[0] as f32, q[1] as f32]),
                );
                pairs.push((i, frame));
            }
        }
        let obs = samples.first().map_or(0, |(s, _)| s.obs_steps);
        let pred = config.model.pred_steps;
        let flat = lstm_predict(model, &histories, obs, pred, &device);
        for (j, (i, frame)) in pairs.iter().enumerate() {
            lstm_modes[*i].push(to_city(frame, &flat[j * pred * 2..(j + 1) * pred * 2]));
        }
    }
    for (index, (sample, domain)) in samples.iter().enumerate() {
        let Some(future) = &sample.focal_future else {
            continue;
        };
        let frame0 = sample.transform.frame_map(0)?;
        let flat_future: Vec<f32> = future.iter().flatten().copied().collect();
        let ground_truth = to_city(&frame0, &flat_future);
        let history: Vec<f32> = sample.focal_history.iter().flatten().copied().collect();
        let modes: Vec<Vec<[f64; 2]>> = if let Some(nn) = &nn {
            nn.predict(&history, K)
                .iter()
                .map(|f| to_city(&frame0, f))
                .collect()
        } else if lstm.is_some() {
            std::mem::take(&mut lstm_modes[index])
        } else {
            Vec::new()
        };
        *modes_produced.entry(modes.len()).or_insert(0) += 1;
        let gt: Vec<Point2> = ground_truth
            .iter()
            .map(|p| Point2::new(p[0], p[1]))
            .collect();
        let mode_points: Vec<Vec<Point2>> = modes
            .iter()
            .map(|m| m.iter().map(|p| Point2::new(p[0], p[1])).collect())
            .collect();
        for k in [1, K] {
            let m = eval::evaluate(
                &eval::Forecast {
                    modes: &mode_points,
                    probabilities: None,
                },
                &gt,
                k,
            )?;
            by_k.entry(k).or_default().add(*domain, &m);
        }
        out.push(Prediction {
            id: sample.scenario_id.clone(),
            domain: *domain,
            modes,
            probabilities: None,
            ground_truth,
        });
    }
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let doc = serde_json::json!({"run": run.display().to_string(), "split": subset.as_str(), "k": K, "scenarios": out});
    write_atomic(
        &out_dir.join("predictions.json"),
        serde_json::to_string(&doc)?.as_bytes(),
    )?;
    let mut metrics = serde_json::Map::new();
    metrics.insert("modes_produced".into(), serde_json::json!(modes_produced));
    for (k, g) in &by_k {
        let all = g.combined(|_| true);
        metrics.insert(
            format!("k{k}"),
            serde_json::json!({"all": all, "per_domain": g.summaries()}),
        );
    }
    write_atomic(
        &out_dir.join("metrics.json"),
        serde_json::to_string_pretty(&metrics)?.as_bytes(),
    )?;
    Ok(PredictOutcome {
        by_k,
        modes_produced,
    })
}
