//! Run directories: train a registered model in a frame on a benchmark's train
//! split, predict a split into memory (city frame), evaluate it.
//!
//! A run directory holds `run.json` ([`RunInfo`]) and whatever the model writes
//! (`config.json`, checkpoints, `metrics.jsonl`; see `models::train`).

use std::path::{Path, PathBuf};

use frenet::Point2;
use models::train::EpochMetrics;
use prep::{Frame, NormalizerConfig, Sample};
use serde::{Deserialize, Serialize};
use shift::Subset;

use crate::stamp::{self, Stamp};
use crate::{Benchmark, ExperimentError, Result, create_dir, read_json, write_json};

/// Modes predicted per scenario (the paper's K = 6).
pub const K: usize = 6;

/// What a run directory records about itself (`run.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Registered model name (`models::registry`).
    pub model: String,
    /// Sample frame.
    pub frame: Frame,
    /// The normalizer of its samples.
    pub normalizer: NormalizerConfig,
    /// The benchmark folder it was trained on.
    pub bench: String,
    /// That benchmark's manifest fingerprint (FNV-1a 64, hex) when it was
    /// trained (absent in runs made before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bench_fnv64: Option<String>,
    /// `"oracle"` for a run trained with fold `a` of the unseen domains
    /// ([`TrainSet::Oracle`]); absent for seen-only runs (and in runs made
    /// before it was recorded, whose stamp says it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_set: Option<String>,
}

impl RunInfo {
    /// Reads `run/run.json`.
    ///
    /// # Errors
    /// A missing or unreadable file.
    pub fn load(run: &Path) -> Result<Self> {
        read_json(&run.join("run.json"), "a run (run.json)")
    }
}

/// Reads a training config (a JSON object; absent fields default), with `epochs`
/// overridden when given; no file gives `{}`.
///
/// # Errors
/// The file cannot be read or is not a JSON object (usage errors).
pub fn load_train_config(path: Option<&Path>, epochs: Option<usize>) -> Result<serde_json::Value> {
    let usage = ExperimentError::Usage;
    let mut value = match path {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| usage(format!("reading {}: {e}", p.display())))?;
            serde_json::from_str(&text)
                .map_err(|e| usage(format!("{}: not JSON: {e}", p.display())))?
        }
        None => serde_json::json!({}),
    };
    let object = value
        .as_object_mut()
        .ok_or_else(|| usage("a training config must be a JSON object".into()))?;
    if let Some(e) = epochs {
        object.insert("epochs".into(), e.into());
    }
    Ok(value)
}

/// The normalizer config of `path` (JSON, absent fields default; none: the
/// default) in `frame`, checked once. A file naming another frame than `frame`
/// is refused rather than overridden without a word.
///
/// # Errors
/// The file cannot be read (data), is not a normalizer config, names another
/// frame, or fails its check (usage).
pub fn load_normalizer_config(path: Option<&Path>, frame: Frame) -> Result<NormalizerConfig> {
    let mut config: NormalizerConfig = match path {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| ExperimentError::Data(format!("reading {}: {e}", p.display())))?;
            let value: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| ExperimentError::Data(format!("{}: not JSON: {e}", p.display())))?;
            if let Some(named) = value.get("frame").and_then(serde_json::Value::as_str)
                && named != frame.as_str()
            {
                return Err(ExperimentError::Usage(format!(
                    "{}: its \"frame\" is {named}, --frame is {}: give the frame with --frame only",
                    p.display(),
                    frame.as_str()
                )));
            }
            serde_json::from_value(value).map_err(|e| {
                ExperimentError::Data(format!("{}: not a normalizer config: {e}", p.display()))
            })?
        }
        None => NormalizerConfig::default(),
    };
    config.frame = frame;
    if let Err(e) = config.check() {
        let file = path.map_or_else(
            || "the normalizer config".into(),
            |p| p.display().to_string(),
        );
        return Err(ExperimentError::Usage(format!("{file}: {e}")));
    }
    Ok(config)
}

/// What a run directory holds besides its stamp (removed by an overwrite).
pub const RUN_ENTRIES: [&str; 12] = [
    "run.json",
    "config.json",
    "data.json",
    "state.json",
    "metrics.jsonl",
    "last.model",
    "last.optim",
    "best.model",
    // Checkpoints written but not yet committed by `state.json`.
    "last.model.next",
    "last.optim.next",
    "best.model.next",
    "nn.index",
];

/// Which training set a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrainSet {
    /// The benchmark's train split (seen domains only).
    Seen,
    /// The oracle set ([`shift::Manifest::oracle_train`]): fold `a` of the unseen
    /// domains in place of as many seen training scenarios.
    Oracle,
}

/// How [`train_run`] runs.
#[derive(Clone, Copy, Debug)]
pub struct RunOptions {
    /// The training set.
    pub set: TrainSet,
    /// Show progress bars.
    pub progress: bool,
    /// Replace a run of another setup in the folder (else refuse).
    pub overwrite: bool,
}

impl RunOptions {
    /// Quiet, refusing, on `set`.
    pub fn quiet(set: TrainSet) -> Self {
        Self {
            set,
            progress: false,
            overwrite: false,
        }
    }
}

/// Trains `model` (a registered name) in `frame` on the benchmark's train split
/// (or the oracle set, `options.set`; validation: the val split) into `out`,
/// resuming an unfinished run. `config` is
/// a training config as JSON (absent fields default; see the model's config).
/// A folder holding a run of another setup is refused, or with `overwrite` its
/// run files are replaced.
///
/// # Errors
/// An unknown model or bad config (usage errors), an unreadable benchmark,
/// normalization failures, or training errors.
pub fn train_run(
    bench: &Benchmark,
    model: &str,
    frame: Frame,
    config: &serde_json::Value,
    out: &Path,
    options: RunOptions,
) -> Result<Vec<EpochMetrics>> {
    let RunOptions {
        set,
        progress,
        overwrite,
    } = options;
    let entry = models::find(model)?;
    let normalizer = NormalizerConfig {
        frame,
        ..NormalizerConfig::default()
    };
    create_dir(out)?;
    let info = RunInfo {
        model: entry.name.to_string(),
        frame,
        normalizer: normalizer.clone(),
        bench: bench.dir.display().to_string(),
        bench_fnv64: Some(bench.fingerprint.clone()),
        train_set: matches!(set, TrainSet::Oracle).then(|| "oracle".to_string()),
    };
    // Resume only a run of the same model, frame, normalizer, benchmark and
    // training config (the epoch count may grow: asking for more continues it).
    let mut resolved = (entry.resolve)(config)?;
    if let Some(o) = resolved.as_object_mut() {
        o.remove("epochs");
    }
    let mut identity = serde_json::json!({
        "model": info.model,
        "frame": frame.as_str(),
        "normalizer": info.normalizer,
        "bench": info.bench,
        "train_config_except_epochs": resolved,
    });
    // Only oracle runs name their set: runs made before oracles existed resume.
    if let (TrainSet::Oracle, Some(o)) = (set, identity.as_object_mut()) {
        o.insert("train_set".into(), "oracle".into());
    }
    let run_stamp = Stamp::new("run", identity);
    stamp::prepare_entries(out, &run_stamp, overwrite, Some(&RUN_ENTRIES))?;
    write_json(&out.join("run.json"), &info)?;
    let train_entries = match set {
        TrainSet::Seen => bench.entries(&[Subset::Train]),
        TrainSet::Oracle => bench.manifest.oracle_train().ok_or_else(|| {
            ExperimentError::Data(format!(
                "{}: the manifest has no folds of the unseen domains (made before \
                 folds existed): rebuild the split for oracle runs",
                bench.dir.display()
            ))
        })?,
    };
    let train: Vec<Sample> = bench
        .samples_of(&normalizer, &train_entries, "the training set")?
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    let val: Vec<Sample> = bench
        .samples(&normalizer, &[Subset::Val])?
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    let job = models::TrainJob {
        run: out,
        config,
        train: &train,
        val: &val,
        progress,
    };
    Ok((entry.train)(&job)?)
}

pub use eval::split::{
    ScenarioPrediction, SplitMetrics, SplitPrediction, evaluate_split, normalised_summary,
};

fn xy(points: &[Point2]) -> Vec<[f64; 2]> {
    points.iter().map(|p| [p.x, p.y]).collect()
}

/// Refuses to score `subset` of `bench` with a run trained on another
/// benchmark whose training or validation scenarios (same file, same id) are
/// in it, or on this folder before its split was rebuilt: the scores would not
/// be held out. A run of the same benchmark, or of one that cannot be opened
/// any more, passes.
fn held_out(run: &Path, info: &RunInfo, bench: &Benchmark, subset: Subset) -> Result<()> {
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    };
    let trained_on = Path::new(&info.bench);
    if same(trained_on, &bench.dir) {
        // The same folder, split again since (e.g. other unseen domains): what
        // the run trained on is not known any more.
        return match &info.bench_fnv64 {
            Some(f) if *f != bench.fingerprint => Err(ExperimentError::Data(format!(
                "{}: its manifest changed since {} was trained on it (fingerprint {f}, now {}): its {} scenarios may be ones the run trained on; retrain",
                bench.dir.display(),
                run.display(),
                bench.fingerprint,
                subset.as_str()
            ))),
            _ => Ok(()),
        };
    }
    let Ok(other) = Benchmark::open(trained_on) else {
        return Ok(());
    };
    let seen: std::collections::HashSet<(&str, &str)> = other
        .entries(&[Subset::Train, Subset::Val])
        .into_iter()
        .map(|e| (e.file.as_str(), e.id.as_str()))
        .collect();
    let leaked = bench
        .entries(&[subset])
        .into_iter()
        .filter(|e| seen.contains(&(e.file.as_str(), e.id.as_str())))
        .count();
    if leaked == 0 {
        return Ok(());
    }
    Err(ExperimentError::Data(format!(
        "{leaked} of the {} scenarios of {} are in the training or validation set of {} (trained on {}): its scores there would not be held out",
        subset.as_str(),
        bench.dir.display(),
        run.display(),
        info.bench
    )))
}

/// The `split` of an oracle run's test predictions: fold `b` only.
pub const ORACLE_TEST_SPLIT: &str = "test-fold-b";

/// Whether the run in `run` trained on the oracle set (fold `a` of the unseen
/// domains, [`TrainSet::Oracle`]): from `run.json`, or for runs made before it
/// recorded this, from the run stamp.
///
/// # Errors
/// `run.json` or the stamp exists but cannot be read.
pub fn trained_on_fold_a(run: &Path) -> Result<bool> {
    if RunInfo::load(run)?.train_set.as_deref() == Some("oracle") {
        return Ok(true);
    }
    let path = run.join(stamp::stamp_file("run"));
    if !path.is_file() {
        return Ok(false);
    }
    let stamp: serde_json::Value = read_json(&path, "a run stamp")?;
    Ok(stamp["config"]["train_set"] == "oracle")
}

/// Predicts K = [`K`] city-frame trajectories for every scenario of `subset` with
/// the run in `run` (scenarios without a ground-truth future are left out of
/// the result, as they cannot be scored). An oracle run is scored on fold `b`
/// of the test set only (its `split` is [`ORACLE_TEST_SPLIT`]): fold `a` is in
/// its training set.
///
/// # Errors
/// An unreadable run or benchmark, a model that cannot load, or a sample that
/// cannot be denormalized.
pub fn predict_split(run: &Path, bench: &Benchmark, subset: Subset) -> Result<SplitPrediction> {
    let info = RunInfo::load(run)?;
    held_out(run, &info, bench, subset)?;
    let entry = models::find(&info.model)?;
    let mut samples = bench.samples(&info.normalizer, &[subset])?;
    // An oracle trained on fold `a` of the test set: only fold `b` is held out.
    let split = if subset == Subset::Test && trained_on_fold_a(run)? {
        let fold_b = bench.manifest.fold_b_ids();
        samples.retain(|(s, _)| fold_b.contains(s.scenario_id.as_str()));
        if samples.is_empty() {
            return Err(ExperimentError::Data(format!(
                "{}: an oracle run (fold a of the unseen domains in its training set) and {} has no fold-b scenario to score it on",
                run.display(),
                bench.dir.display()
            )));
        }
        ORACLE_TEST_SPLIT.to_string()
    } else {
        subset.as_str().to_string()
    };
    let forecaster = (entry.load)(run)?;
    let refs: Vec<&Sample> = samples.iter().map(|(s, _)| s).collect();
    let forecasts = forecaster.predict(&refs, K)?;
    if forecasts.len() != refs.len() {
        return Err(ExperimentError::Data(format!(
            "{}: {} forecasts for {} samples",
            info.model,
            forecasts.len(),
            refs.len()
        )));
    }
    let truth = bench.ground_truth(&[subset])?;
    let mut scenarios = Vec::with_capacity(samples.len());
    for ((sample, domain), forecast) in samples.iter().zip(&forecasts) {
        let Some(ground_truth) = truth.get(&sample.scenario_id) else {
            if sample.focal_future.is_some() {
                return Err(ExperimentError::Data(format!(
                    "scenario {}: its sample has a future but its file does not",
                    sample.scenario_id
                )));
            }
            continue;
        };
        let modes = forecast.modes_city(sample)?;
        scenarios.push(ScenarioPrediction {
            id: sample.scenario_id.clone(),
            domain: *domain,
            modes: modes.iter().map(|m| xy(m)).collect(),
            probabilities: forecast.probabilities.clone(),
            ground_truth: xy(ground_truth),
        });
    }
    Ok(SplitPrediction {
        run: run.display().to_string(),
        split,
        k: K,
        scenarios,
    })
}

/// Writes `out/predictions.json` and `out/metrics.json` (atomically).
///
/// # Errors
/// A file cannot be written.
pub fn write_split(
    out: &Path,
    predictions: &SplitPrediction,
    metrics: &SplitMetrics,
) -> Result<()> {
    create_dir(out)?;
    let path = out.join("predictions.json");
    let text = serde_json::to_string(predictions).map_err(|e| crate::io_error(&path, e))?;
    crate::write_file(&path, text.as_bytes())?;
    write_json(&out.join("metrics.json"), &metrics.document())
}

/// The folder of a run's outputs on one split: `root/<name>-<split>`.
pub fn split_dir(root: &Path, name: &str, subset: Subset) -> PathBuf {
    root.join(format!("{name}-{}", subset.as_str()))
}

/// What [`evaluate_file`] scored.
#[derive(Clone, Debug)]
pub struct EvaluatedFile {
    /// The predictions as scored (manifest order, with the ground truth and
    /// domains, probabilities normalised).
    pub predictions: SplitPrediction,
    /// Their metrics.
    pub metrics: SplitMetrics,
    /// The scenarios whose probabilities did not sum to 1 within 1e-6 and were
    /// normalised (for the caller to warn about), in file order.
    pub normalised: Vec<eval::split::Normalised>,
}

/// Scores a `predictions.json` made by any model (the [`SplitPrediction`]
/// format: city frame, K modes per scenario, optional probabilities; its
/// `ground_truth` and `domain` fields may be left out) on `subset`, exactly as
/// `experiment` scores its own, and writes `out/predictions.json` (with the
/// ground truth) and `out/metrics.json`. The file is read strictly
/// ([`eval::split::parse_predictions`]): unknown keys and trailing data are
/// errors, probabilities must be finite and non-negative, and those that do
/// not sum to 1 within 1e-6 are normalised (listed in
/// [`EvaluatedFile::normalised`]).
///
/// # Errors
/// An unreadable or malformed file (naming the key path), scenarios of the
/// split missing from it or unknown to it (listed), probabilities or a
/// prediction the metrics reject (naming the scenario), all naming the file;
/// or an `out` whose `predictions.json` is `file` itself (a usage error).
pub fn evaluate_file(
    bench: &Benchmark,
    subset: Subset,
    file: &Path,
    out: &Path,
) -> Result<EvaluatedFile> {
    scene::dataset::check_input_file(file)?;
    if same_file(file, &out.join("predictions.json")) {
        return Err(ExperimentError::Usage(format!(
            "{}: --out would overwrite the predictions being scored; choose another folder",
            file.display()
        )));
    }
    let text = std::fs::read_to_string(file).map_err(|e| crate::io_error(file, e))?;
    let parsed = eval::split::parse_predictions(&text).map_err(|e| crate::io_error(file, e))?;
    // A scenario that cannot be scored is an error in this file: name it.
    let (predictions, metrics) =
        shift::bench::score_predictions(&bench.manifest, subset, parsed.predictions).map_err(
            |e| match e {
                shift::bench::BenchError::Eval(e) => crate::io_error(file, e),
                other => other.into(),
            },
        )?;
    write_split(out, &predictions, &metrics)?;
    Ok(EvaluatedFile {
        predictions,
        metrics,
        normalised: parsed.normalised,
    })
}

/// Whether two paths name one existing file: the same device and inode on
/// Unix (also through links, bind mounts or case-insensitive names), the same
/// canonical path elsewhere.
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return (x.dev(), x.ino()) == (y.dev(), y.ino());
        }
        false
    }
    #[cfg(not(unix))]
    {
        matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
    }
}

/// The lines `predict` and `evaluate` print: modes produced, then per K the
/// summary over all domains and each domain's minFDE.
pub fn summary_lines(metrics: &SplitMetrics) -> Vec<String> {
    let mut lines = vec![format!(
        "modes produced per scenario (count: scenarios): {:?}",
        metrics.modes_produced
    )];
    for (k, g) in &metrics.by_k {
        let all = g.combined(|_| true);
        lines.push(format!(
            "K={k}: minADE {:.3} m, minFDE {:.3} m, MR {:.3} over {} scenarios",
            all.min_ade, all.min_fde, all.mr, all.count
        ));
        let per: Vec<String> = g
            .summaries()
            .iter()
            .map(|(d, s)| format!("{d}: {:.3}", s.min_fde))
            .collect();
        lines.push(format!("  minFDE per domain (m): {}", per.join(", ")));
    }
    lines
}
