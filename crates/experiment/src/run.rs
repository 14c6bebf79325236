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
pub const RUN_ENTRIES: [&str; 13] = [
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
    // The route classifier of a `frenet-routes` run.
    ROUTES_FILE,
];

/// The route classifier of a [`Frame::FrenetRoutes`] run, in its folder.
pub const ROUTES_FILE: &str = "routes.json";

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
    let mut train: Vec<Sample> = bench
        .samples_of(&normalizer, &train_entries, "the training set")?
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    let mut val: Vec<Sample> = bench
        .samples(&normalizer, &[Subset::Val])?
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    if frame == Frame::FrenetRoutes {
        // The route classifier learns from the training scenes' labels; the
        // model learns each scene along its labelled route.
        let classifier = models::routes::fit_classifier(&train)?;
        write_json(&out.join(ROUTES_FILE), &classifier)?;
        train = models::routes::label_views(&train)?;
        val = models::routes::label_views(&val)?;
    }
    let job = models::TrainJob {
        run: out,
        config,
        train: &train,
        val: &val,
        progress,
    };
    Ok((entry.train)(&job)?)
}

/// Seen → unseen change in percent (re-exported for the scorecard's users).
pub use eval::degradation_percent;
pub use eval::split::{
    Normalised, ScenarioPrediction, SplitMetrics, SplitPrediction, evaluate_split,
    normalised_summary, parse_predictions,
};
/// The leaderboard submission writers (re-exported for the command line).
pub use eval::submit;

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
    let mut forecaster = (entry.load)(run)?;
    if info.frame == Frame::FrenetRoutes {
        forecaster = Box::new(models::RouteForecaster {
            inner: forecaster,
            classifier: read_json(&run.join(ROUTES_FILE), "a route classifier")?,
        });
    }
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

/// How well a `frenet-routes` run's route classifier picks the route the
/// future follows ([`prep::routes::oracle_route`], which reads the future: this
/// is an evaluation, never an input), on the scenes with two or more routes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RouteChoice {
    /// Scenes with a label and two or more routes.
    pub scenes: usize,
    /// Mean routes per such scene (lane candidates and the Cartesian one).
    pub routes_mean: f64,
    /// The classifier's most probable route is the label.
    pub top1: f64,
    /// The label is among its two most probable routes.
    pub top2: f64,
    /// The S1 + S2 order's first route (Frenét+'s choice) is the label.
    pub s1s2_top1: f64,
    /// Labels that are the Cartesian candidate (no kept lane explains the future).
    pub cartesian_labels: f64,
    /// Scenes with no usable lane (one route: the straight path), left out above.
    pub fallbacks: usize,
}

/// [`RouteChoice`] of the run in `run` (a `frenet-routes` run) on `subset`.
///
/// # Errors
/// Not a routes run, an unreadable run or benchmark, or a sample the route
/// features cannot take.
pub fn route_choice(run: &Path, bench: &Benchmark, subset: Subset) -> Result<RouteChoice> {
    let info = RunInfo::load(run)?;
    if info.frame != Frame::FrenetRoutes {
        return Err(ExperimentError::Usage(format!(
            "{}: a run in frame {}, route choice needs {}",
            run.display(),
            info.frame.as_str(),
            Frame::FrenetRoutes.as_str()
        )));
    }
    let classifier: prep::routes::RouteClassifier =
        read_json(&run.join(ROUTES_FILE), "a route classifier")?;
    let samples = bench.samples(&info.normalizer, &[subset])?;
    let mut out = RouteChoice::default();
    let (mut top1, mut top2, mut s1s2, mut cartesian, mut routes) = (0, 0, 0, 0, 0);
    let data = |e: prep::PrepError| ExperimentError::Data(e.to_string());
    for (s, _) in &samples {
        let set = prep::routes::route_set(s).map_err(data)?;
        let Some(label) = prep::routes::oracle_route(s).map_err(data)? else {
            continue;
        };
        if set.count < 2 {
            out.fallbacks += usize::from(set.lanes == 0);
            continue;
        }
        let p = classifier.probabilities(&prep::routes::features(s).map_err(data)?);
        let mut order: Vec<usize> = (0..p.len()).collect();
        order.sort_by(|&a, &b| p[b].total_cmp(&p[a]).then(a.cmp(&b)));
        out.scenes += 1;
        routes += set.count;
        top1 += usize::from(order[0] == label);
        top2 += usize::from(order.iter().take(2).any(|&r| r == label));
        s1s2 += usize::from(label == 0);
        cartesian += usize::from(Some(label) == set.cartesian);
    }
    let share = |n: usize| n as f64 / out.scenes.max(1) as f64;
    out.routes_mean = share(routes);
    out.top1 = share(top1);
    out.top2 = share(top2);
    out.s1s2_top1 = share(s1s2);
    out.cartesian_labels = share(cartesian);
    Ok(out)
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
/// format: city frame, K modes per scenario, optional probabilities; or an
/// Argoverse 2 submission parquet, [`read_predictions`]; its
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
    let (predictions, normalised) = read_predictions(bench, file)?;
    let (predictions, metrics) = score_file(bench, subset, file, predictions)?;
    write_split(out, &predictions, &metrics)?;
    Ok(EvaluatedFile {
        predictions,
        metrics,
        normalised,
    })
}

/// [`shift::bench::score_predictions`], a scenario that cannot be scored
/// named as an error in `file`.
fn score_file(
    bench: &Benchmark,
    subset: Subset,
    file: &Path,
    predictions: SplitPrediction,
) -> Result<(SplitPrediction, SplitMetrics)> {
    shift::bench::score_predictions(&bench.manifest, subset, predictions).map_err(|e| match e {
        shift::bench::BenchError::Eval(e) => crate::io_error(file, e),
        shift::bench::BenchError::Data(m) => {
            ExperimentError::Data(format!("{}: {m}", file.display()))
        }
        other => other.into(),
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

// ---------------------------------------------------------------------------
// Leaderboard submissions and the per-domain scorecard.

use eval::submit::{Challenge, ChallengeIds, Target};
use scene::DatasetKind;
use std::collections::{HashMap, HashSet};

fn submit_error(e: eval::submit::SubmitError) -> ExperimentError {
    ExperimentError::Data(e.to_string())
}

/// The challenge's ids of one scenario read from `file` (see
/// [`submission_targets`]).
fn target_of(challenge: Challenge, s: &scene::Scenario) -> Result<Target> {
    let file = s.source_file.display().to_string();
    let bad =
        |problem: String| ExperimentError::Data(format!("{file}: scenario {}: {problem}", s.id));
    if s.pred_steps != challenge.horizon_steps() {
        return Err(bad(format!(
            "{} steps to predict, the {} challenge predicts {}: not the challenge's data",
            s.pred_steps,
            challenge.as_str(),
            challenge.horizon_steps()
        )));
    }
    let track = s.focal_track().id.clone();
    // Multi-target formats name a scenario `<scenario id>_<track id>`
    // (`Targets::All`), or by the scenario id alone (`Targets::First`).
    let challenge_scenario =
        s.id.strip_suffix(&format!("_{track}"))
            .filter(|rest| !rest.is_empty())
            .unwrap_or(&s.id)
            .to_string();
    let ids = match challenge {
        Challenge::Av2 => ChallengeIds::Av2 {
            scenario_id: s.id.clone(),
            track_id: track,
        },
        Challenge::Womd => ChallengeIds::Womd {
            scenario_id: challenge_scenario,
            object_id: track.parse().map_err(|_| {
                bad(format!(
                    "its track id {track:?} is not an integer object id (int32)"
                ))
            })?,
        },
        Challenge::Interaction => {
            let Some((location, split)) = scene::interaction::case_file_parts(&s.source_file)
            else {
                return Err(bad(
                    "not from a prediction-challenge file (<LOCATION>_train.csv, _val.csv): \
                     recorded track files have no challenge cases"
                        .into(),
                ));
            };
            // `<LOCATION>_<split>_c<case>_t0_<track id>` (scene::interaction).
            let case_id =
                s.id.strip_prefix(&format!("{location}_{split}_c"))
                    .and_then(|rest| rest.split_once("_t0_"))
                    .filter(|(_, t)| *t == track)
                    .and_then(|(case, _)| case.parse::<i64>().ok())
                    .ok_or_else(|| {
                        bad(format!(
                            "its id is not {location}_{split}_c<case>_t0_{track}: no case id"
                        ))
                    })?;
            let track_id = track
                .parse::<i64>()
                .map_err(|_| bad(format!("its track id {track:?} is not an integer")))?;
            // Each future frame's recorded timestamp; past the file's last
            // (a test-format case), the last observed one plus 100 ms a frame.
            // frame_id = timestamp_ms / 100, as in the release (frame 1 at 100 ms).
            let last_ms = |t: usize| (s.timestamps_s[t] * 1e3).round() as i64;
            let last_obs = s
                .obs_steps
                .checked_sub(1)
                .ok_or_else(|| bad("no observed step".into()))?;
            let frames = (s.obs_steps..s.obs_steps + s.pred_steps)
                .map(|t| {
                    let ms = if t < s.timestamps_s.len() {
                        last_ms(t)
                    } else {
                        last_ms(last_obs) + 100 * (t - last_obs) as i64
                    };
                    ((ms as f64 / 100.0).round() as i64, ms)
                })
                .collect();
            ChallengeIds::Interaction {
                location,
                case_id,
                track_id,
                frames,
            }
        }
    };
    Ok(Target {
        id: s.id.clone(),
        file,
        ids,
    })
}

/// Every scenario of the dataset folder `data` (format `kind`, maps from
/// `maps` or found beside the data) as the `challenge` names it, sorted by our
/// id: Argoverse 2 its `scenario_id` and focal `track_id`; Waymo Open Motion
/// (or ScenarioNet conversions of it) the scenario id without the
/// `_<track id>` suffix of multi-target ids and the track id as `object_id`;
/// INTERACTION the location, case and track of prediction-challenge files and
/// the frames of the 3 s to predict. Scenarios without a future (test
/// files) are included: a submission predicts them too.
///
/// # Errors
/// A format the challenge does not use (usage), an unreadable folder or file
/// (all failures listed), or a scenario the challenge cannot name (naming the
/// file and scenario).
pub fn submission_targets(
    data: &Path,
    kind: DatasetKind,
    challenge: Challenge,
    maps: Option<&Path>,
) -> Result<Vec<Target>> {
    let fits = match challenge {
        Challenge::Av2 => kind == DatasetKind::Av2,
        Challenge::Womd => matches!(kind, DatasetKind::Womd | DatasetKind::ScenarioNet),
        Challenge::Interaction => kind == DatasetKind::Interaction,
    };
    if !fits {
        return Err(ExperimentError::Usage(format!(
            "{}: {} data, a {} submission needs {} data",
            data.display(),
            kind.as_str(),
            challenge.as_str(),
            match challenge {
                Challenge::Av2 => "Argoverse 2",
                Challenge::Womd => "Waymo Open Motion (or ScenarioNet)",
                Challenge::Interaction => "INTERACTION prediction-challenge",
            }
        )));
    }
    let files = scene::dataset::list_files(data, kind)?;
    if files.is_empty() {
        return Err(ExperimentError::Data(format!(
            "{}: no {} data files",
            data.display(),
            kind.as_str()
        )));
    }
    let options = scene::dataset::ReadOptions::for_dir(data, kind, maps)?;
    let found: std::sync::Mutex<Vec<Result<Target>>> = std::sync::Mutex::new(Vec::new());
    let failures = scene::dataset::for_each_file(&files, kind, &options, false, |_, scenarios| {
        let targets: Vec<Result<Target>> =
            scenarios.iter().map(|s| target_of(challenge, s)).collect();
        if let Ok(mut f) = found.lock() {
            f.extend(targets);
        }
    });
    if !failures.is_empty() {
        return Err(ExperimentError::Data(scene::dataset::failures_message(
            &failures,
            "the challenge's scenarios",
        )));
    }
    let mut targets = found
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .collect::<Result<Vec<Target>>>()?;
    targets.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(targets)
}

/// Reads a predictions file for `evaluate`: our `predictions.json`
/// ([`eval::split::parse_predictions`]), or, by its `.parquet` extension, an
/// Argoverse 2 challenge submission ([`eval::submit::av2`]), whose scenario
/// ids are ours and whose `track_id` must be the focal track of the
/// benchmark's scenario of that id. Returns the predictions and the scenarios
/// whose probabilities were normalised.
///
/// # Errors
/// An unreadable or malformed file, or a track that is not the scenario's
/// focal one, naming the file and the scenario.
pub fn read_predictions(
    bench: &Benchmark,
    file: &Path,
) -> Result<(SplitPrediction, Vec<eval::split::Normalised>)> {
    scene::dataset::check_input_file(file)?;
    let is_parquet = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"));
    if !is_parquet {
        let text = std::fs::read_to_string(file).map_err(|e| crate::io_error(file, e))?;
        let parsed = eval::split::parse_predictions(&text).map_err(|e| crate::io_error(file, e))?;
        return Ok((parsed.predictions, parsed.normalised));
    }
    let name = file.display().to_string();
    let bytes = std::fs::read(file).map_err(|e| crate::io_error(file, e))?;
    let rows = eval::submit::av2::decode(bytes.into(), &name).map_err(submit_error)?;
    let (mut predictions, tracks) =
        eval::submit::av2::to_predictions(rows, &name).map_err(submit_error)?;
    let focal = focal_tracks(bench)?;
    for (p, track) in predictions.scenarios.iter().zip(&tracks) {
        if let Some(f) = focal.get(&p.id)
            && f != track
        {
            return Err(ExperimentError::Data(format!(
                "{name}: scenario {}: track_id {track} is not its focal track ({f})",
                p.id
            )));
        }
    }
    let normalised = eval::split::normalise_probabilities(&mut predictions)
        .map_err(|e| crate::io_error(file, e))?;
    Ok((predictions, normalised))
}

/// The focal track id of every scenario of the benchmark, read from its files.
fn focal_tracks(bench: &Benchmark) -> Result<HashMap<String, String>> {
    let entries = shift::bench::entries(&bench.manifest, &Subset::ALL);
    let (kind, read) = shift::bench::reader(&bench.manifest, &entries, "the benchmark")?;
    let wanted: HashSet<&str> = entries.iter().map(|e| e.id.as_str()).collect();
    let mut files: Vec<PathBuf> = entries.iter().map(|e| PathBuf::from(&e.file)).collect();
    files.sort();
    files.dedup();
    let found = std::sync::Mutex::new(HashMap::new());
    let failures = scene::dataset::for_each_file(&files, kind, &read, false, |_, scenarios| {
        let ids: Vec<(String, String)> = scenarios
            .iter()
            .filter(|s| wanted.contains(s.id.as_str()))
            .map(|s| (s.id.clone(), s.focal_track().id.clone()))
            .collect();
        if let Ok(mut f) = found.lock() {
            f.extend(ids);
        }
    });
    if !failures.is_empty() {
        return Err(ExperimentError::Data(scene::dataset::failures_message(
            &failures,
            "the focal tracks",
        )));
    }
    Ok(found.into_inner().unwrap_or_default())
}

/// One domain's line of a [`Scorecard`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DomainScore {
    /// Domain index.
    pub domain: usize,
    /// Its name in a place split (city or location), else empty.
    pub name: String,
    /// Whether it is a seen domain (else unseen).
    pub seen: bool,
    /// Its metrics at K.
    pub summary: eval::Summary,
}

/// The shift gap of a scorecard: the predictions and an oracle's (trained with
/// fold `a` of the unseen domains) on the same fold-`b` scenarios.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScorecardGap {
    /// The oracle's predictions file.
    pub oracle: String,
    /// The predictions on fold `b`, K.
    pub fold_b: eval::Summary,
    /// The oracle on fold `b`, K.
    pub oracle_b: eval::Summary,
    /// `100 · (error / oracle error − 1)` per metric ([`eval::shift_gap_percent`]).
    pub shift_gap_pct: eval::ShiftGap,
}

/// Percent change from seen to unseen ([`eval::degradation_percent`]); `None`
/// where the seen figure is 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Degradation {
    /// minADE.
    pub min_ade: Option<f64>,
    /// minFDE.
    pub min_fde: Option<f64>,
    /// Miss rate.
    pub mr: Option<f64>,
}

/// The per-domain scorecard of one predictions file (`scorecard.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scorecard {
    /// The predictions file.
    pub predictions: String,
    /// The benchmark folder.
    pub bench: String,
    /// K of every figure.
    pub k: usize,
    /// The split whose scenarios are the seen figure (`val_report`, or `val`
    /// in a benchmark without it).
    pub seen_split: String,
    /// Seen domains.
    pub seen: eval::Summary,
    /// Unseen domains (the test split).
    pub unseen: eval::Summary,
    /// Seen → unseen, percent (different scenarios: their difficulty differs too).
    pub degradation_pct: Degradation,
    /// Every domain of the two splits, by index.
    pub per_domain: Vec<DomainScore>,
    /// Predictions of other splits' scenarios (train, val), left out.
    pub left_out: usize,
    /// The shift gap, with oracle predictions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap: Option<ScorecardGap>,
}

impl Scorecard {
    /// The Markdown of `scorecard.md` (also what `evaluate --scorecard` prints).
    pub fn markdown(&self) -> String {
        let f = |v: f64| format!("{v:.3}");
        let pct = |v: Option<f64>| v.map_or_else(|| "–".to_string(), |v| format!("{v:+.1}%"));
        let row = |label: &str, s: &eval::Summary| {
            format!(
                "| {label} | {} | {} | {} | {} | {} |",
                s.count,
                f(s.min_ade),
                f(s.min_fde),
                f(s.mr),
                s.brier_min_fde.map_or_else(|| "–".to_string(), f)
            )
        };
        let mut lines = vec![
            format!("# Scorecard: {}", self.predictions),
            String::new(),
            format!(
                "Benchmark {}, K = {}; seen = the {} split, unseen = the test split.",
                self.bench, self.k, self.seen_split
            ),
            String::new(),
            "| domain | scenarios | minADE (m) | minFDE (m) | MR | brier-minFDE |".into(),
            "|---|---|---|---|---|---|".into(),
        ];
        for d in &self.per_domain {
            let name = if d.name.is_empty() {
                String::new()
            } else {
                format!(" {}", d.name)
            };
            let label = format!(
                "{}{name} ({})",
                d.domain,
                if d.seen { "seen" } else { "unseen" }
            );
            lines.push(row(&label, &d.summary));
        }
        lines.push(row("**seen**", &self.seen));
        lines.push(row("**unseen**", &self.unseen));
        lines.push(String::new());
        lines.push(format!(
            "Seen → unseen: minADE {}, minFDE {}, MR {} (different scenarios).",
            pct(self.degradation_pct.min_ade),
            pct(self.degradation_pct.min_fde),
            pct(self.degradation_pct.mr)
        ));
        if let Some(g) = &self.gap {
            lines.push(String::new());
            lines.push(format!(
                "Shift gap against the oracle {} on the {} fold-b scenarios: minADE {}, minFDE {}, MR {}.",
                g.oracle,
                g.fold_b.count,
                pct(Some(g.shift_gap_pct.min_ade)),
                pct(Some(g.shift_gap_pct.min_fde)),
                pct(g.shift_gap_pct.mr)
            ));
            lines.push(String::new());
            lines.push(
                "| fold b | scenarios | minADE (m) | minFDE (m) | MR | brier-minFDE |".into(),
            );
            lines.push("|---|---|---|---|---|---|".into());
            lines.push(row("predictions", &g.fold_b));
            lines.push(row("oracle", &g.oracle_b));
        }
        if self.left_out > 0 {
            lines.push(String::new());
            lines.push(format!(
                "{} prediction(s) of train or val scenarios were left out.",
                self.left_out
            ));
        }
        lines.join("\n") + "\n"
    }
}

/// What [`scorecard`] made.
#[derive(Clone, Debug)]
pub struct ScoredCard {
    /// The scorecard (also written to `out/scorecard.json` and `.md`).
    pub scorecard: Scorecard,
    /// The predictions' scenarios whose probabilities were normalised.
    pub normalised: Vec<eval::split::Normalised>,
    /// The oracle's.
    pub oracle_normalised: Vec<eval::split::Normalised>,
}

/// The predictions `p` of the scenarios in `ids` only.
fn only(p: &SplitPrediction, ids: &HashSet<&str>) -> SplitPrediction {
    SplitPrediction {
        scenarios: p
            .scenarios
            .iter()
            .filter(|s| ids.contains(s.id.as_str()))
            .cloned()
            .collect(),
        ..p.clone()
    }
}

/// Scores one predictions file (any model: `predictions.json` or an Argoverse
/// 2 submission parquet, [`read_predictions`]) per road-geometry domain of the
/// benchmark, seen (`val_report`) against unseen (`test`), and, with an
/// oracle's predictions (a model trained with fold `a` of the unseen domains:
/// `train --oracle`), the shift gap on fold `b` as `experiment` computes it
/// ([`eval::shift_gap_percent`]). The file must predict every scenario of the
/// two splits (others of the benchmark, train and val, are left out and
/// counted), the oracle every fold-`b` scenario. Every missing, unknown or
/// repeated scenario of either file is listed **before anything is scored or
/// written**. Writes `out/scorecard.json` and `out/scorecard.md`.
///
/// # Errors
/// Unreadable files, coverage problems (listed), a prediction the metrics
/// reject (naming the file and scenario), a manifest without folds for an
/// oracle (usage), or a file that cannot be written.
pub fn scorecard(
    bench: &Benchmark,
    file: &Path,
    oracle: Option<&Path>,
    out: &Path,
) -> Result<ScoredCard> {
    let manifest = &bench.manifest;
    let (predictions, normalised) = read_predictions(bench, file)?;
    let oracle_read = match oracle {
        Some(o) => Some((o, read_predictions(bench, o)?)),
        None => None,
    };
    let seen_subset = if shift::bench::entries(manifest, &[Subset::ValReport]).is_empty() {
        Subset::Val
    } else {
        Subset::ValReport
    };
    let subset_of: HashMap<&str, Subset> = manifest
        .scenarios
        .iter()
        .map(|e| (e.id.as_str(), e.split))
        .collect();
    let fold_b = manifest.fold_b_ids();
    if oracle.is_some() && fold_b.is_empty() {
        return Err(ExperimentError::Usage(format!(
            "{}: the manifest has no fold-b scenarios (made before folds existed): rebuild the split for a shift gap",
            bench.dir.display()
        )));
    }
    // Coverage of both files, listed together, before anything is scored.
    let mut problems = Vec::new();
    let mut check = |what: &Path, p: &SplitPrediction, wanted: &dyn Fn(&str) -> bool, of: &str| {
        let mut seen: HashSet<&str> = HashSet::new();
        let (mut unknown, mut repeated) = (Vec::new(), Vec::new());
        for s in &p.scenarios {
            if !subset_of.contains_key(s.id.as_str()) {
                unknown.push(s.id.as_str());
            } else if !seen.insert(s.id.as_str()) {
                repeated.push(s.id.as_str());
            }
        }
        let missing: Vec<&str> = manifest
            .scenarios
            .iter()
            .map(|e| e.id.as_str())
            .filter(|id| wanted(id) && !seen.contains(id))
            .collect();
        for (n, list, why) in [
            (
                missing.len(),
                &missing,
                format!("scenario(s) of {of} have no prediction"),
            ),
            (
                unknown.len(),
                &unknown,
                "prediction(s) are not scenarios of the benchmark".to_string(),
            ),
            (
                repeated.len(),
                &repeated,
                "prediction(s) appear more than once".to_string(),
            ),
        ] {
            if n > 0 {
                problems.push(format!(
                    "{}: {n} {why}: {}",
                    what.display(),
                    eval::submit::listed(list)
                ));
            }
        }
    };
    let scored_split =
        |id: &str| matches!(subset_of.get(id), Some(s) if *s == seen_subset || *s == Subset::Test);
    check(
        file,
        &predictions,
        &scored_split,
        &format!("{} and test", seen_subset.as_str()),
    );
    if let Some((o, (p, _))) = &oracle_read {
        check(o, p, &|id: &str| fold_b.contains(id), "fold b of test");
    }
    if !problems.is_empty() {
        return Err(ExperimentError::Data(problems.join("\n")));
    }
    let ids_of = |subset: Subset| -> HashSet<&str> {
        shift::bench::entries(manifest, &[subset])
            .into_iter()
            .map(|e| e.id.as_str())
            .collect()
    };
    let (seen_ids, test_ids) = (ids_of(seen_subset), ids_of(Subset::Test));
    let left_out = predictions
        .scenarios
        .iter()
        .filter(|s| !scored_split(&s.id))
        .count();
    let (_, seen) = score_file(bench, seen_subset, file, only(&predictions, &seen_ids))?;
    let (unseen_scored, unseen) =
        score_file(bench, Subset::Test, file, only(&predictions, &test_ids))?;
    let k = predictions.k;
    let at_k = |m: &SplitMetrics| {
        m.all(k)
            .unwrap_or_else(|| eval::Accumulator::default().summary())
    };
    let (seen_all, unseen_all) = (at_k(&seen), at_k(&unseen));
    let unseen_domains: HashSet<usize> = manifest.config.unseen.iter().copied().collect();
    let mut per_domain: Vec<DomainScore> = Vec::new();
    for m in [&seen, &unseen] {
        if let Some(g) = m.by_k.get(&k) {
            for (d, s) in g.summaries() {
                per_domain.push(DomainScore {
                    domain: d,
                    name: manifest.domain_names.get(d).cloned().unwrap_or_default(),
                    seen: !unseen_domains.contains(&d),
                    summary: s,
                });
            }
        }
    }
    per_domain.sort_by_key(|d| d.domain);
    let gap = match &oracle_read {
        None => None,
        Some((o, (p, _))) => {
            let model_b = evaluate_split(&only(&unseen_scored, &fold_b))
                .map_err(|e| crate::io_error(file, e))?;
            // The oracle's fold-b predictions, with the ground truth and
            // domains of the same scenarios as scored above.
            let truth: HashMap<&str, &ScenarioPrediction> = unseen_scored
                .scenarios
                .iter()
                .map(|s| (s.id.as_str(), s))
                .collect();
            let mut oracle_b = only(p, &fold_b);
            for s in &mut oracle_b.scenarios {
                if let Some(t) = truth.get(s.id.as_str()) {
                    s.ground_truth.clone_from(&t.ground_truth);
                    s.domain = t.domain;
                }
            }
            oracle_b.k = k;
            let oracle_m = evaluate_split(&oracle_b).map_err(|e| crate::io_error(o, e))?;
            let (fold_b_s, oracle_s) = (at_k(&model_b), at_k(&oracle_m));
            Some(ScorecardGap {
                oracle: o.display().to_string(),
                shift_gap_pct: eval::shift_gap_percent(&fold_b_s, &oracle_s),
                fold_b: fold_b_s,
                oracle_b: oracle_s,
            })
        }
    };
    let card = Scorecard {
        predictions: file.display().to_string(),
        bench: bench.dir.display().to_string(),
        k,
        seen_split: seen_subset.as_str().to_string(),
        degradation_pct: Degradation {
            min_ade: eval::degradation_percent(seen_all.min_ade, unseen_all.min_ade),
            min_fde: eval::degradation_percent(seen_all.min_fde, unseen_all.min_fde),
            mr: eval::degradation_percent(seen_all.mr, unseen_all.mr),
        },
        seen: seen_all,
        unseen: unseen_all,
        per_domain,
        left_out,
        gap,
    };
    create_dir(out)?;
    write_json(&out.join("scorecard.json"), &card)?;
    crate::write_file(&out.join("scorecard.md"), card.markdown().as_bytes())?;
    Ok(ScoredCard {
        scorecard: card,
        normalised,
        oracle_normalised: oracle_read.map(|(_, (_, n))| n).unwrap_or_default(),
    })
}
