//! Every model × frame pair → Table II, `results.json` and figures; and the demo:
//! synthetic benchmark → domain split → the experiment.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use eval::{Summary, TableRow};
use frenet::Point2;
use prep::Frame;
use scene::DatasetKind;
use scene::dataset::ReadOptions;
use shift::Subset;

use crate::diagnose::{ScenarioErrors, mean_scenario_errors};
use crate::run::{
    K, RunOptions, SplitMetrics, SplitPrediction, TrainSet, evaluate_split, predict_split,
    split_dir, train_run, write_split,
};
use crate::stamp::{self, Stamp};
use crate::{
    Benchmark, ExperimentError, Log, Result, create_dir, io_error, read_json, write_file,
    write_json,
};

/// What [`run_experiment`] trains and evaluates.
#[derive(Clone, Debug)]
pub struct ExperimentSpec {
    /// Shift benchmark folder.
    pub bench: PathBuf,
    /// Report folder: `table2.md`, `table2.csv`, `results.json`, `figures/`,
    /// `runs/`, `predictions/`.
    pub out: PathBuf,
    /// Registered model names, in table order.
    pub models: Vec<String>,
    /// Frames, in table order.
    pub frames: Vec<Frame>,
    /// Training config (JSON) for every model; absent fields default. A
    /// `"per_model": {"<model>": {...}}` section overrides fields for one model
    /// ([`model_config`]).
    pub config: serde_json::Value,
    /// Rebuild a pair whose folder was made by another config (else refuse).
    pub overwrite: bool,
    /// Models that also train an oracle (fold `a` of the unseen domains in its
    /// training set) in every frame, for the shift gap on fold `b`.
    pub oracle: Vec<String>,
    /// Training seeds: with two or more, every run is made once per seed (folders
    /// `<pair>-seed<s>`) and Table II shows the mean ± std; otherwise one run
    /// with the config's seed.
    pub seeds: Vec<u64>,
    /// "What was run" lines for `index.html` (command, seed, profile, …); the
    /// models, frames, machine and wall time are added.
    pub about: Vec<(String, String)>,
}

/// What [`run_experiment`] produced.
#[derive(Clone, Debug)]
pub struct ExperimentOutcome {
    /// Table II, one row per (model, frame).
    pub rows: Vec<TableRow>,
    /// The figures written.
    pub figures: Vec<PathBuf>,
    /// The report page, `out/index.html`.
    pub page: PathBuf,
    /// Fig. 6: the largest |Frenét error − Cartesian error| on its grid, metres.
    pub fig6_max_difference_m: f64,
}

/// The training config of `model` in an experiment config: the shared fields,
/// then the fields of `per_model.<model>` over them (a nested `model` section is
/// merged field by field).
///
/// # Errors
/// `per_model` or one of its entries is not a JSON object.
pub fn model_config(config: &serde_json::Value, model: &str) -> Result<serde_json::Value> {
    let mut shared = config.clone();
    let per_model = shared.as_object_mut().and_then(|o| o.remove("per_model"));
    let Some(per_model) = per_model else {
        return Ok(shared);
    };
    let bad = |what: &str| {
        ExperimentError::Usage(format!(
            "training config: `per_model{what}` must be a JSON object"
        ))
    };
    let per_model = per_model.as_object().ok_or_else(|| bad(""))?;
    let Some(own) = per_model.get(model) else {
        return Ok(shared);
    };
    let own = own.as_object().ok_or_else(|| bad(&format!(".{model}")))?;
    let out = shared
        .as_object_mut()
        .ok_or_else(|| ExperimentError::Usage("training config must be a JSON object".into()))?;
    for (key, value) in own {
        match (out.get_mut(key), value) {
            (Some(serde_json::Value::Object(a)), serde_json::Value::Object(b)) => {
                for (k, v) in b {
                    a.insert(k.clone(), v.clone());
                }
            }
            _ => {
                out.insert(key.clone(), value.clone());
            }
        }
    }
    Ok(shared)
}

/// The name of a (model, frame) pair: its run and prediction folders.
pub fn pair_name(model: &str, frame: Frame) -> String {
    format!("{model}-{}", frame.as_str())
}

fn row(
    model: &str,
    frame: Frame,
    seen: &SplitMetrics,
    seen_select: &SplitMetrics,
    unseen: &SplitMetrics,
) -> Result<TableRow> {
    let missing = || ExperimentError::Data(format!("{model}-{}: no metrics", frame.as_str()));
    let mut per_domain = seen
        .by_k
        .get(&K)
        .map(eval::Grouped::summaries)
        .unwrap_or_default();
    per_domain.extend(
        unseen
            .by_k
            .get(&K)
            .map(eval::Grouped::summaries)
            .unwrap_or_default(),
    );
    Ok(TableRow {
        model: model.to_string(),
        frame: frame.as_str().to_string(),
        k: K,
        seen: seen.all(K).ok_or_else(missing)?,
        seen_select: seen_select.all(K),
        unseen: unseen.all(K).ok_or_else(missing)?,
        seen_k1: seen.all(1).ok_or_else(missing)?,
        unseen_k1: unseen.all(1).ok_or_else(missing)?,
        per_domain,
        modes_produced: unseen.modes_produced.clone(),
        unseen_b: None,
        oracle_b: None,
        shift_gap_pct: None,
        shift_gap_ci: None,
        diff_ci: None,
        seeds: Vec::new(),
        std: None,
    })
}

/// Trains and evaluates one pair unless it finished before (resume): its seal
/// ([`stamp::SEAL_FILE`]) pins every file it wrote, its run folder and its
/// prediction folders, and a pair is reused only when each is as it was
/// written (otherwise refused, or rebuilt with `--overwrite`). Returns its row
/// with its unseen predictions and whether it ran now.
fn run_pair(
    bench: &Benchmark,
    spec: &ExperimentSpec,
    model: &str,
    frame: Frame,
    seed: Option<u64>,
    log: Log<'_>,
) -> Result<(TableRow, SplitPrediction, bool)> {
    let name = Job::Pair(model, frame, seed).name();
    let (dir, config) = prepare_job(bench, spec, "pair", &name, model, frame, seed)?;
    let predictions_root = spec.out.join("predictions");
    let mut outputs = vec![dir.clone()];
    outputs.extend(
        [Subset::Val, Subset::ValReport, Subset::Test]
            .map(|subset| split_dir(&predictions_root, &name, subset)),
    );
    let done = dir.join("result.json");
    if stamp::verify_seal(&dir, &spec.out, &outputs, &done, spec.overwrite, log)? {
        let row = read_json::<TableRow>(&done, "a Table II row")?;
        // The row and the predictions it was scored from must agree (the
        // shift gap reads the predictions, the table the row).
        let test = split_dir(&predictions_root, &name, Subset::Test).join("predictions.json");
        let predictions = read_json::<SplitPrediction>(&test, "predictions")?;
        let scored = evaluate_split(&predictions)?.all(K);
        if scored
            .as_ref()
            .is_some_and(|s| same_summary(s, &row.unseen))
        {
            log(&format!("{name}: already done (same config)"));
            return Ok((row, predictions, false));
        }
        let why = format!(
            "{}: does not score to the unseen row of {} (edited with its seal?)",
            test.display(),
            done.display()
        );
        if !spec.overwrite {
            return Err(ExperimentError::Usage(format!(
                "{why}; not reused: pass --overwrite to rebuild it"
            )));
        }
        log(&format!("{why}: --overwrite, rebuilding"));
        stamp::clear(&outputs)?;
    }
    let start = Instant::now();
    train_run(
        bench,
        model,
        frame,
        &config,
        &dir,
        RunOptions::quiet(TrainSet::Seen),
    )?;
    let evaluate = |subset| -> Result<(SplitPrediction, SplitMetrics)> {
        let p = predict_split(&dir, bench, subset)?;
        let m = evaluate_split(&p)?;
        write_split(&split_dir(&predictions_root, &name, subset), &p, &m)?;
        Ok((p, m))
    };
    let (_, seen_select) = evaluate(Subset::Val)?;
    let (_, seen) = evaluate(Subset::ValReport)?;
    let (unseen_predictions, unseen) = evaluate(Subset::Test)?;
    let row = row(model, frame, &seen, &seen_select, &unseen)?;
    write_json(&done, &row)?;
    stamp::seal(&dir, &spec.out, &outputs)?;
    log(&format!(
        "{name}: seen minFDE {:.3} m, unseen minFDE {:.3} m ({:.0} s)",
        row.seen.min_fde,
        row.unseen.min_fde,
        start.elapsed().as_secs_f64()
    ));
    Ok((row, unseen_predictions, true))
}

/// Pairs trained at once: one per core, at most [`MAX_PAIR_WORKERS`]. Every
/// model's training is single-threaded on the CPU backend (burn `flex` without
/// rayon), so a second core trains a second pair instead of idling.
pub fn pair_workers() -> usize {
    std::thread::available_parallelism()
        .map_or(1, std::num::NonZeroUsize::get)
        .clamp(1, MAX_PAIR_WORKERS)
}

/// Upper bound of [`pair_workers`] (each pair holds its samples in memory).
pub const MAX_PAIR_WORKERS: usize = 4;

/// The run folder name of a (model, frame) pair with one of several seeds
/// (`<model>-<frame>-seed<s>`), or of its only run (`<model>-<frame>`).
pub fn run_name(model: &str, frame: Frame, seed: Option<u64>) -> String {
    match seed {
        Some(s) => format!("{}-seed{s}", pair_name(model, frame)),
        None => pair_name(model, frame),
    }
}

/// The folder `runs/<name>` of a job of `step` ("pair", "oracle"), prepared for
/// it (reused only when made by the same model, frame, training config,
/// normalizer and benchmark), and the job's training config.
fn prepare_job(
    bench: &Benchmark,
    spec: &ExperimentSpec,
    step: &str,
    name: &str,
    model: &str,
    frame: Frame,
    seed: Option<u64>,
) -> Result<(PathBuf, serde_json::Value)> {
    let dir = spec.out.join("runs").join(name);
    let config = seeded_config(spec, model, seed)?;
    let resolved = (models::find(model)?.resolve)(&config)?;
    let normalizer = prep::NormalizerConfig {
        frame,
        ..prep::NormalizerConfig::default()
    };
    let stamp = Stamp::new(
        step,
        serde_json::json!({
            "model": model,
            "frame": frame.as_str(),
            "train_config": resolved,
            // The cache key holds the sample layout version: samples made by
            // other code (another candidate search) are another run.
            "sample_cache_key": prep::cache::config_key(&normalizer),
            "normalizer": normalizer,
            "bench_manifest_fnv64": bench.fingerprint,
        }),
    );
    stamp::prepare(&dir, &stamp, spec.overwrite)?;
    Ok((dir, config))
}

/// The training config of `model` with `seed` in place of the config's own.
fn seeded_config(
    spec: &ExperimentSpec,
    model: &str,
    seed: Option<u64>,
) -> Result<serde_json::Value> {
    let mut config = model_config(&spec.config, model)?;
    if let (Some(s), Some(o)) = (seed, config.as_object_mut()) {
        o.insert("seed".into(), s.into());
    }
    Ok(config)
}

/// The seeds an experiment runs: one run with the config's seed (`None`), or each
/// of [`ExperimentSpec::seeds`] when there are two or more.
fn seed_runs(spec: &ExperimentSpec) -> Vec<Option<u64>> {
    if spec.seeds.len() > 1 {
        spec.seeds.iter().copied().map(Some).collect()
    } else {
        vec![None]
    }
}

/// One unit of work of an experiment.
#[derive(Clone, Copy, Debug)]
enum Job<'a> {
    /// Train and evaluate a (model, frame) pair on the seen training set.
    Pair(&'a str, Frame, Option<u64>),
    /// Train its oracle and score it on fold `b`.
    Oracle(&'a str, Frame, Option<u64>),
}

impl Job<'_> {
    /// Its folder's name under `runs/`.
    fn name(&self) -> String {
        match *self {
            Job::Pair(m, f, seed) => run_name(m, f, seed),
            Job::Oracle(m, f, seed) => format!("{}-oracle", run_name(m, f, seed)),
        }
    }
}

/// What a [`Job`] produced.
enum JobOutcome {
    /// The pair's row, its unseen predictions, and whether it ran now.
    Pair(Box<TableRow>, SplitPrediction, bool),
    /// The oracle on fold `b`: its summary and per-scenario errors.
    Oracle(Summary, ScenarioErrors),
}

/// The predictions of `p` on the fold-`b` scenarios only.
fn on_fold_b(p: &SplitPrediction, ids: &std::collections::HashSet<&str>) -> SplitPrediction {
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

/// Trains the oracle of a (model, frame) pair (fold `a` in its training set,
/// [`TrainSet::Oracle`]) unless it finished before (its seal pins its folder, as
/// a pair's does), and scores it on fold `b` at K = 6: the summary
/// (`oracle_b.json`), and each scenario's errors (`oracle_b_errors.json`, for
/// the gap's interval).
fn run_oracle(
    bench: &Benchmark,
    spec: &ExperimentSpec,
    model: &str,
    frame: Frame,
    seed: Option<u64>,
    log: Log<'_>,
) -> Result<(Summary, ScenarioErrors)> {
    let name = Job::Oracle(model, frame, seed).name();
    let (dir, config) = prepare_job(bench, spec, "oracle", &name, model, frame, seed)?;
    let outputs = [dir.clone()];
    let done = dir.join("oracle_b.json");
    let errors_file = dir.join("oracle_b_errors.json");
    if stamp::verify_seal(&dir, &spec.out, &outputs, &done, spec.overwrite, log)? {
        let stored = read_json::<Summary>(&done, "an oracle result")?;
        let errors = read_json::<ScenarioErrors>(&errors_file, "oracle errors")?;
        log(&format!("{name}: already done (same config)"));
        return Ok((stored, errors));
    }
    let start = Instant::now();
    train_run(
        bench,
        model,
        frame,
        &config,
        &dir,
        RunOptions::quiet(TrainSet::Oracle),
    )?;
    let (summary, errors) = score_oracle(&dir, bench, &name)?;
    write_json(&errors_file, &errors)?;
    write_json(&done, &summary)?;
    stamp::seal(&dir, &spec.out, &outputs)?;
    log(&format!(
        "{name}: fold-b minFDE {:.3} m ({:.0} s)",
        summary.min_fde,
        start.elapsed().as_secs_f64()
    ));
    Ok((summary, errors))
}

/// An oracle run's fold-`b` summary at K = 6 and each scenario's errors.
fn score_oracle(dir: &Path, bench: &Benchmark, name: &str) -> Result<(Summary, ScenarioErrors)> {
    let p = on_fold_b(
        &predict_split(dir, bench, Subset::Test)?,
        &bench.manifest.fold_b_ids(),
    );
    let summary = evaluate_split(&p)?
        .all(K)
        .ok_or_else(|| ExperimentError::Data(format!("{name}: no scenario in fold b")))?;
    Ok((summary, mean_scenario_errors(std::slice::from_ref(&p), K)?))
}

/// Whether two summaries of the same scenarios agree (to 1e-9, relative).
fn same_summary(a: &Summary, b: &Summary) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0);
    a.count == b.count
        && close(a.min_ade, b.min_ade)
        && close(a.min_fde, b.min_fde)
        && close(a.mr, b.mr)
}

/// The training seed of an experiment config (1 when it has none).
fn seed_of(config: &serde_json::Value) -> u64 {
    config
        .get("seed")
        .and_then(serde_json::Value::as_u64)
        .unwrap_or(1)
}

/// `a` − `b` (`b` in frame `against`) per scenario present in both: each
/// scenario's (minADE, minFDE) at K = 6, averaged over its runs
/// ([`mean_scenario_errors`]); the mean differences with paired bootstrap 95%
/// intervals.
fn frame_diff(
    ma: &ScenarioErrors,
    mb: &ScenarioErrors,
    against: Frame,
    seed: u64,
) -> Option<eval::FrameDiff> {
    let pairs: Vec<((f64, f64), (f64, f64))> = ma
        .iter()
        .filter_map(|(id, x)| Some((*x, *mb.get(id)?)))
        .collect();
    let diffs = |f: fn((f64, f64)) -> f64| -> Vec<f64> {
        pairs.iter().map(|&(x, y)| f(x) - f(y)).collect()
    };
    let ci = |d: Vec<f64>| eval::bootstrap_mean_ci(&d, eval::BOOTSTRAP_RESAMPLES, seed);
    match (ci(diffs(|m| m.0)), ci(diffs(|m| m.1))) {
        (Some(min_ade), Some(min_fde)) => Some(eval::FrameDiff {
            against: against.as_str().to_string(),
            min_ade,
            min_fde,
        }),
        _ => None,
    }
}

/// Runs `jobs` on [`pair_workers`] threads, in order of the list, and returns
/// their outcomes in that order. After a failure no new job starts. Each job is
/// deterministic on its own (seeded initialisation under a lock, our own dropout
/// generator), so the results do not depend on the interleaving.
fn run_jobs(
    bench: &Benchmark,
    spec: &ExperimentSpec,
    jobs: &[Job<'_>],
    log: Log<'_>,
) -> Vec<Result<JobOutcome>> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let outcomes: Mutex<Vec<Option<Result<JobOutcome>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..pair_workers().min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= jobs.len() || failed.load(Ordering::SeqCst) {
                        break;
                    }
                    let outcome = match jobs[i] {
                        Job::Pair(m, f, seed) => run_pair(bench, spec, m, f, seed, log)
                            .map(|(r, p, now)| JobOutcome::Pair(Box::new(r), p, now)),
                        Job::Oracle(m, f, seed) => run_oracle(bench, spec, m, f, seed, log)
                            .map(|(s, e)| JobOutcome::Oracle(s, e)),
                    };
                    if outcome.is_err() {
                        failed.store(true, Ordering::SeqCst);
                    }
                    outcomes
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)[i] = Some(outcome);
                }
            });
        }
    });
    outcomes
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .into_iter()
        .map_while(|o| o)
        .collect()
}

fn points(v: &[[f64; 2]]) -> Vec<Point2> {
    v.iter().map(|p| Point2::new(p[0], p[1])).collect()
}

/// The unseen scenarios of Fig. 5: the first test scenario of each unseen
/// domain, read from its file (map and history) with one reader for all.
fn fig5_scenarios(bench: &Benchmark) -> Result<Vec<scene::Scenario>> {
    let entries: Vec<&shift::Entry> = bench
        .manifest
        .config
        .unseen
        .iter()
        .filter_map(|&d| {
            bench
                .manifest
                .scenarios
                .iter()
                .find(|e| e.domain == d && e.split == Subset::Test)
        })
        .collect();
    if entries.is_empty() {
        return Ok(Vec::new());
    }
    let (kind, read) = shift::bench::reader(&bench.manifest, &entries, "the unseen domains")?;
    let mut out = Vec::new();
    for entry in entries {
        let scenarios = scene::dataset::read_file(Path::new(&entry.file), kind, &read)?;
        out.extend(scenarios.into_iter().filter(|s| s.id == entry.id));
    }
    Ok(out)
}

/// Fig. 5 of one model on one scenario: every mode of its Cartesian and Frenét+
/// runs (from their unseen predictions), minFDE in the legend. `None` when either
/// run has no prediction for the scenario.
fn fig5(
    dir: &Path,
    model: &str,
    s: &scene::Scenario,
    cartesian: &SplitPrediction,
    frenet: &SplitPrediction,
) -> Result<Option<(PathBuf, usize)>> {
    let (Some(c), Some(f)) = (
        cartesian.scenarios.iter().find(|c| c.id == s.id),
        frenet.scenarios.iter().find(|f| f.id == s.id),
    ) else {
        return Ok(None);
    };
    let focal = s.focal_track();
    let history: Vec<Point2> = (0..s.obs_steps).filter_map(|t| focal.position(t)).collect();
    let truth: Vec<Point2> = (s.obs_steps..s.steps())
        .filter_map(|t| focal.position(t))
        .collect();
    let a: Vec<Vec<Point2>> = c.modes.iter().map(|m| points(m)).collect();
    let b: Vec<Vec<Point2>> = f.modes.iter().map(|m| points(m)).collect();
    let gt = points(&c.ground_truth);
    let min_fde = |modes: &[Vec<Point2>], probabilities: Option<&[f64]>| {
        eval::evaluate(
            &eval::Forecast {
                modes,
                probabilities,
            },
            &gt,
            K,
        )
        .map(|m| m.min_fde)
    };
    let modes = |n: usize| {
        if n == 1 {
            "1 mode".to_string()
        } else {
            format!("{n} modes")
        }
    };
    let name_a = format!(
        "Cartesian: {}, minFDE {:.2} m",
        modes(a.len()),
        min_fde(&a, c.probabilities.as_deref())?
    );
    let name_b = format!(
        "Frenét+: {}, minFDE {:.2} m",
        modes(b.len()),
        min_fde(&b, f.probabilities.as_deref())?
    );
    let title = format!("{model}, unseen domain {}, scenario {}", c.domain, c.id);
    let path = dir.join(format!("fig5_{model}_{}.png", c.id));
    report::plot_predictions(
        s.map.as_deref(),
        &history,
        &truth,
        [
            report::Variant {
                name: &name_a,
                modes: &a,
                probabilities: c.probabilities.as_deref(),
            },
            report::Variant {
                name: &name_b,
                modes: &b,
                probabilities: f.probabilities.as_deref(),
            },
        ],
        &title,
        &path,
    )?;
    Ok(Some((path, c.domain)))
}

/// Fig. 6 on a quarter circle of radius 20 m sampled every 3°; returns the largest
/// |Frenét error − Cartesian error| within ±8 m.
fn fig6(path_out: &Path) -> Result<f64> {
    let arc: Vec<Point2> = (0..=30)
        .map(|k| {
            let a = (3.0 * f64::from(k)).to_radians();
            Point2::new(20.0 * a.cos(), 20.0 * a.sin())
        })
        .collect();
    let path = frenet::ReferencePath::new(&arc)?;
    Ok(report::plot_error_contours(
        &path,
        path.length_m() / 2.0,
        8.0,
        path_out,
    )?)
}

/// How long an experiment took: this invocation, and the training epochs of
/// all its runs, those of earlier invocations included.
struct Timing {
    /// Wall time of this invocation, seconds.
    wall_s: f64,
    /// Pairs (model × frame × seed) trained in this invocation.
    trained_now: usize,
    /// Pairs in all.
    pairs: usize,
    /// Seconds of every recorded training epoch, summed over runs (pairs and
    /// oracles; each trains on one core).
    epochs_s: f64,
    /// Runs with recorded epochs (NN+map has none), and runs in all.
    timed_runs: (usize, usize),
}

impl Timing {
    /// The page's "wall time" line.
    fn line(&self) -> String {
        let Timing {
            wall_s,
            trained_now,
            pairs,
            epochs_s,
            timed_runs: (timed, runs),
        } = self;
        let mut line = format!(
            "{wall_s:.0} s for this invocation ({trained_now} of {pairs} pairs (model × frame × seed) trained now, the rest resumed)"
        );
        if *timed > 0 {
            line.push_str(&format!(
                "; training: {:.2} h summed over the epochs of {timed} of {runs} runs (pairs and oracles, one core each, all invocations)",
                epochs_s / 3600.0
            ));
        }
        line
    }
}

/// Writes `out/index.html`: what was run (the spec's lines, then models,
/// frames, config, machine and wall time), the tables and `figures`.
fn write_page(
    spec: &ExperimentSpec,
    bench: &Benchmark,
    rows: &[TableRow],
    figures: &[report::html::Figure],
    sections: &[report::html::Section],
    timing: &Timing,
) -> Result<PathBuf> {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let mut about = spec.about.clone();
    about.extend([
        ("benchmark".to_string(), spec.bench.display().to_string()),
        ("models".to_string(), spec.models.join(", ")),
        (
            "frames".to_string(),
            spec.frames
                .iter()
                .map(|f| f.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        ),
        ("training config".to_string(), spec.config.to_string()),
        (
            "machine".to_string(),
            format!(
                "{} {}, {cores} cores, frenetshift {}",
                std::env::consts::OS,
                std::env::consts::ARCH,
                env!("CARGO_PKG_VERSION")
            ),
        ),
        ("wall time".to_string(), timing.line()),
    ]);
    let files = [
        ("table2.md", "Table II, Markdown"),
        ("table2.csv", "Table II, CSV"),
        (
            "diagnostics.md",
            "reference-path diagnostics per domain and road family",
        ),
        (
            "results.json",
            "every row with per-domain and K = 1 figures",
        ),
    ]
    .map(|(p, w)| (p.to_string(), w.to_string()));
    let html = report::html::index_html(&report::html::Page {
        title: "frenetshift report: seen vs unseen road layouts",
        run: &about,
        manifest: Some(&bench.manifest),
        rows,
        figures,
        files: &files,
        sections,
    });
    let page = spec.out.join("index.html");
    write_file(&page, html.as_bytes())?;
    Ok(page)
}

/// Runs every (model, frame) pair (resuming finished ones), writes Table II
/// (`table2.md`, `table2.csv`), `results.json` and the figures.
///
/// # Errors
/// An unknown model (usage), or any step's failure.
pub fn run_experiment(spec: &ExperimentSpec, log: Log<'_>) -> Result<ExperimentOutcome> {
    for m in &spec.models {
        (models::find(m)?.resolve)(&model_config(&spec.config, m)?)?;
    }
    if spec.models.is_empty() || spec.frames.is_empty() {
        return Err(ExperimentError::Usage(
            "at least one model and one frame are needed".into(),
        ));
    }
    let started = Instant::now();
    let bench = Benchmark::open(&spec.bench)?;
    log(&format!(
        "inputs: {} scenario files ({:.1} MB) as the split pinned them (SHA-256, {:.2} s)",
        bench.inputs.files,
        bench.inputs.bytes as f64 / 1e6,
        bench.inputs_check_s
    ));
    create_dir(&spec.out)?;
    let pairs: Vec<(&str, Frame)> = spec
        .models
        .iter()
        .flat_map(|m| spec.frames.iter().map(move |&f| (m.as_str(), f)))
        .collect();
    let folds = bench.manifest.has_folds();
    let oracles: Vec<(&str, Frame)> = pairs
        .iter()
        .copied()
        .filter(|(m, _)| spec.oracle.iter().any(|o| o == m))
        .collect();
    if !oracles.is_empty() && !folds {
        log(&format!(
            "no oracle runs: {} has no folds of the unseen domains (made before folds existed); rebuild the split for the shift gap",
            spec.bench.display()
        ));
    }
    let seeds = seed_runs(spec);
    let mut jobs: Vec<Job<'_>> = Vec::new();
    for &seed in &seeds {
        jobs.extend(pairs.iter().map(|&(m, f)| Job::Pair(m, f, seed)));
    }
    if folds {
        for &seed in &seeds {
            jobs.extend(oracles.iter().map(|&(m, f)| Job::Oracle(m, f, seed)));
        }
    }
    type Key = (String, Frame, Option<u64>);
    let key = |m: &str, f: Frame, seed: Option<u64>| -> Key { (m.to_string(), f, seed) };
    let mut seed_rows: HashMap<Key, TableRow> = HashMap::new();
    let mut unseen: HashMap<Key, SplitPrediction> = HashMap::new();
    let mut oracle_b: HashMap<Key, Summary> = HashMap::new();
    let mut oracle_errors: HashMap<Key, ScenarioErrors> = HashMap::new();
    let mut trained_now = 0;
    for (job, outcome) in jobs.iter().zip(run_jobs(&bench, spec, &jobs, log)) {
        match (job, outcome?) {
            (Job::Pair(m, f, seed), JobOutcome::Pair(r, p, now)) => {
                seed_rows.insert(key(m, *f, *seed), *r);
                unseen.insert(key(m, *f, *seed), p);
                trained_now += usize::from(now);
            }
            (Job::Oracle(m, f, seed), JobOutcome::Oracle(summary, errors)) => {
                oracle_b.insert(key(m, *f, *seed), summary);
                oracle_errors.insert(key(m, *f, *seed), errors);
            }
            _ => {}
        }
    }
    if seed_rows.len() < pairs.len() * seeds.len() {
        return Err(ExperimentError::Data(
            "an experiment job did not finish".into(),
        ));
    }
    // Every pair's unseen predictions: made now, or read (and checked against
    // its row) when it was reused.
    let unseen_of = |unseen: &HashMap<Key, SplitPrediction>, model: &str, frame, seed| {
        unseen.get(&key(model, frame, seed)).cloned()
    };
    // The shift gap: the seen-only model and its oracle on the same fold-b
    // scenarios, per seed; then every pair's seeds averaged into its row.
    let ids = bench.manifest.fold_b_ids();
    let mut rows = Vec::with_capacity(pairs.len());
    let mut per_seed = serde_json::Map::new();
    for &(m, f) in &pairs {
        let mut runs = Vec::with_capacity(seeds.len());
        for &seed in &seeds {
            let Some(mut row) = seed_rows.remove(&key(m, f, seed)) else {
                continue;
            };
            if folds && let Some(p) = unseen.get(&key(m, f, seed)) {
                row.unseen_b = evaluate_split(&on_fold_b(p, &ids))?.all(K);
            }
            row.oracle_b = oracle_b.get(&key(m, f, seed)).cloned();
            row.shift_gap_pct = row
                .unseen_b
                .as_ref()
                .zip(row.oracle_b.as_ref())
                .map(|(a, b)| eval::shift_gap_percent(a, b));
            runs.push(row);
        }
        let named: Vec<u64> = seeds.iter().flatten().copied().collect();
        let row = eval::mean_row(&runs, &named)
            .ok_or_else(|| ExperimentError::Data(format!("{}: no run", pair_name(m, f))))?;
        if seeds.len() > 1 {
            per_seed.insert(
                pair_name(m, f),
                serde_json::to_value(&runs).unwrap_or_default(),
            );
        }
        rows.push(row);
    }
    // Each pair's per-scenario unseen errors, averaged over its seeds (runs
    // finished earlier are read from disk once, here).
    let mut errors: HashMap<(&str, Frame), ScenarioErrors> = HashMap::new();
    for &(m, f) in &pairs {
        let runs: Option<Vec<SplitPrediction>> = seeds
            .iter()
            .map(|&seed| unseen_of(&unseen, m, f, seed))
            .collect();
        if let Some(runs) = runs {
            errors.insert((m, f), mean_scenario_errors(&runs, K)?);
        }
    }
    // The shift gap's intervals: each fold-b scenario's seen-only errors
    // against its oracle's, both averaged over the seeds. Kept only when they
    // give the row's own gap on as many scenarios (every seed's oracle errors
    // known, the same fold b on both sides); otherwise said, and left out.
    for (row, &(m, f)) in rows.iter_mut().zip(&pairs) {
        let (Some(gap), Some(count)) = (row.shift_gap_pct, row.oracle_b.map(|o| o.count)) else {
            continue;
        };
        let oracle_runs: Vec<ScenarioErrors> = seeds
            .iter()
            .filter_map(|&seed| oracle_errors.remove(&key(m, f, seed)))
            .collect();
        let Some(seen_only) = errors.get(&(m, f)) else {
            continue;
        };
        let paired: Vec<((f64, f64), (f64, f64))> = crate::diagnose::mean_errors(&oracle_runs)
            .into_iter()
            .filter_map(|(id, o)| Some((*seen_only.get(&id)?, o)))
            .collect();
        let ci = |metric: fn((f64, f64)) -> f64, row_gap: f64| {
            let v: Vec<(f64, f64)> = paired
                .iter()
                .map(|&(a, o)| (metric(a), metric(o)))
                .collect();
            let ci = eval::bootstrap_gap_ci(&v, eval::BOOTSTRAP_RESAMPLES, seed_of(&spec.config))?;
            let agrees = (ci.gap_pct - row_gap).abs() <= 1e-6 * row_gap.abs().max(1.0);
            agrees.then_some(eval::GapCi {
                gap_pct: row_gap,
                ..ci
            })
        };
        let complete = oracle_runs.len() == seeds.len()
            && paired.len() == count
            && row.unseen_b.is_some_and(|b| b.count == count);
        match (complete, ci(|e| e.0, gap.min_ade), ci(|e| e.1, gap.min_fde)) {
            (true, Some(min_ade), Some(min_fde)) => {
                row.shift_gap_ci = Some(eval::ShiftGapCi { min_ade, min_fde });
            }
            _ => log(&format!(
                "{}: no interval for its shift gap: {} of {} seeds' oracle errors, {} paired fold-b scenarios of {count}",
                pair_name(m, f),
                oracle_runs.len(),
                seeds.len(),
                paired.len()
            )),
        }
    }
    // Frenét+ against each model's original frame on the same unseen scenarios.
    for (row, &(m, f)) in rows.iter_mut().zip(&pairs) {
        let original = models::find(m)?.original_frame;
        if f != Frame::Frenet || original == Frame::Frenet {
            continue;
        }
        if let (Some(a), Some(b)) = (errors.get(&(m, f)), errors.get(&(m, original))) {
            row.diff_ci = frame_diff(a, b, original, seed_of(&spec.config));
        }
    }
    // Why lane frames help or fail: the reference-path diagnostics of the
    // evaluated scenarios, and every pair's unseen errors split by whether the
    // future stays on the Frenét+ path.
    let (diagnostics, diagnoses) = crate::diagnose::diagnose_bench(&bench)?;
    let splits: Vec<crate::diagnose::SelectionSplit> = pairs
        .iter()
        .filter_map(|&(m, f)| {
            let e = errors.get(&(m, f))?;
            Some(crate::diagnose::split_by_selection(
                m,
                f.as_str(),
                e,
                &diagnoses,
            ))
        })
        .collect();
    write_file(
        &spec.out.join("diagnostics.md"),
        crate::diagnose::diagnostics_markdown(&diagnostics, &splits).as_bytes(),
    )?;
    let table = report::tables::table2_document(&rows);
    write_file(&spec.out.join("table2.md"), table.as_bytes())?;
    write_file(
        &spec.out.join("table2.csv"),
        report::tables::table2_csv(&rows).as_bytes(),
    )?;
    let mut results = serde_json::json!({
        "bench": spec.bench.display().to_string(),
        "train_config": spec.config,
        "normalizer": prep::NormalizerConfig::default(),
        "rows": rows,
        "diagnostics": diagnostics,
        "selection_split": splits,
    });
    if !per_seed.is_empty()
        && let Some(o) = results.as_object_mut()
    {
        o.insert("seeds".into(), serde_json::json!(spec.seeds));
        o.insert("per_seed".into(), serde_json::Value::Object(per_seed));
    }
    write_json(&spec.out.join("results.json"), &results)?;

    let dir = spec.out.join("figures");
    create_dir(&dir)?;
    let mut page_figures: Vec<report::html::Figure> = Vec::new();
    let mut figures = Vec::new();
    let mut add = |path: PathBuf, caption: String, wide: bool| {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        page_figures.push(report::html::Figure {
            path: format!("figures/{name}"),
            caption,
            wide,
        });
        figures.push(path);
    };
    let bars = dir.join("domain_bars.png");
    report::plot_domain_bars(&rows, &bench.manifest.config.unseen, &bars)?;
    add(
        bars,
        format!(
            "minFDE (K = {K}) per domain for every model and frame: seen domains (val_report) left, unseen (test) on grey."
        ),
        true,
    );
    // Fig. 5 for every model run in both frames; a pair finished in an earlier
    // run has its predictions on disk only.
    let scenarios = fig5_scenarios(&bench)?;
    for model in &spec.models {
        let (Some(c), Some(f)) = (
            unseen_of(&unseen, model, Frame::Cartesian, seeds[0]),
            unseen_of(&unseen, model, Frame::Frenet, seeds[0]),
        ) else {
            continue;
        };
        for s in &scenarios {
            if let Some((path, domain)) = fig5(&dir, model, s, &c, &f)? {
                add(
                    path,
                    format!(
                        "Fig. 5, {model} on unseen domain {domain}, scenario {}: history (blue dots), ground truth (green), every Cartesian (vermilion) and Frenét+ (purple) mode; minFDE in the legend.",
                        s.id
                    ),
                    false,
                );
            }
        }
    }
    for s in &scenarios {
        let path = dir.join(format!("fig3_selection_{}.png", s.id));
        let sel =
            report::plot_selection(s, &prep::NormalizerConfig::default(), &path, (1000, 1000));
        match sel {
            Ok(sel) => add(
                path,
                format!(
                    "Fig. 3, reference path selection on scenario {}: {} candidate path(s) ranked by S1 + S2 on the observed history only; the chosen one in red.",
                    s.id, sel.candidates
                ),
                false,
            ),
            Err(report::ReportError::NoCandidates(_)) => {}
            Err(e) => return Err(e.into()),
        }
    }
    let [domains, overlap] = crate::dataset::draw_domain_figures(&bench.manifest, &dir)?;
    add(
        domains,
        "The road-geometry domains: 21 features per scenario, PCA to 2-D, K-Means; numbers at the centres, squares unseen.".into(),
        false,
    );
    add(
        overlap,
        "Fig. 2: how each pair of domains overlaps in the PCA plane (row over column); * unseen."
            .into(),
        false,
    );
    let fig6_path = dir.join("fig6_error_contours.png");
    let fig6_max_difference_m = fig6(&fig6_path)?;
    add(
        fig6_path,
        format!(
            "Fig. 6: Frenét vs Cartesian error of a predicted point on a bend; largest difference within ±8 m: {fig6_max_difference_m:.3} m."
        ),
        true,
    );

    // The figures folder holds this run's figures only: one an earlier run drew
    // (another seed's scenarios, a model no longer run) is removed.
    for entry in std::fs::read_dir(&dir).map_err(|e| io_error(&dir, e))? {
        let path = entry.map_err(|e| io_error(&dir, e))?.path();
        if path.extension().is_some_and(|x| x == "png") && !figures.contains(&path) {
            std::fs::remove_file(&path)
                .map_err(|e| io_error(&path, format!("cannot remove: {e}")))?;
        }
    }

    let histories: Vec<Vec<models::train::EpochMetrics>> = jobs
        .iter()
        .map(|j| models::train::read_history(&spec.out.join("runs").join(j.name())))
        .collect();
    let timing = Timing {
        wall_s: started.elapsed().as_secs_f64(),
        trained_now,
        pairs: pairs.len() * seeds.len(),
        epochs_s: histories.iter().flatten().map(|e| e.seconds).sum(),
        timed_runs: (
            histories.iter().filter(|h| !h.is_empty()).count(),
            jobs.len(),
        ),
    };
    let sections = crate::diagnose::page_sections(&diagnostics, &splits);
    let page = write_page(spec, &bench, &rows, &page_figures, &sections, &timing)?;
    Ok(ExperimentOutcome {
        rows,
        figures,
        page,
        fig6_max_difference_m,
    })
}

/// Demo sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Profile {
    /// 400 scenarios, 2 epochs: seconds; for CI and smoke tests (numbers mean little).
    Tiny,
    /// 8,000 scenarios, 10 epochs: a few minutes on 2 cores.
    Quick,
    /// 40,000 scenarios, 30 epochs.
    Full,
}

impl Profile {
    /// Scenarios generated and epochs trained.
    pub fn size(self) -> (usize, usize) {
        match self {
            Profile::Tiny => (400, 2),
            Profile::Quick => (8_000, 10),
            Profile::Full => (40_000, 30),
        }
    }

    /// The models trained for fewer epochs than the others, with their epochs.
    /// Measured on the quick profile, two pairs at once on 2 cores: one LSTM ED
    /// epoch takes 1.8 s, one HiVT epoch 37 s at its batch of 8 (45 s at 16;
    /// its graph holds every agent even when it trains on the focal one),
    /// LaneGCN 57 s, WIMP 61 s (its autoregressive decoder and per-step encoder).
    pub fn own_epochs(self) -> [(&'static str, usize); 3] {
        match self {
            Profile::Tiny => [("hivt", 1), ("lanegcn", 1), ("wimp", 1)],
            Profile::Quick => [
                ("hivt", HIVT_QUICK_EPOCHS),
                ("lanegcn", LANEGCN_QUICK_EPOCHS),
                ("wimp", WIMP_QUICK_EPOCHS),
            ],
            Profile::Full => [("hivt", 12), ("lanegcn", 20), ("wimp", 12)],
        }
    }

    /// The models whose oracles the demo trains for the shift gap: the fast ones
    /// on the quick profile (HiVT's oracle would double its half of the
    /// 30-minute budget), every model on the full one.
    pub fn oracle_models(self) -> Vec<String> {
        let models: &[&str] = match self {
            Profile::Tiny => &["nn"],
            Profile::Quick => &["nn", "lstm-ed"],
            Profile::Full => &DEMO_MODELS,
        };
        models.iter().map(|m| (*m).to_string()).collect()
    }

    /// The demo's training config: the shared epochs and seed, the models' own epochs.
    pub fn train_config(self, seed: u64) -> serde_json::Value {
        serde_json::json!({
            "epochs": self.size().1,
            "seed": seed,
            "per_model": self
                .own_epochs()
                .iter()
                .map(|&(m, e)| (m.to_string(), serde_json::json!({"epochs": e})))
                .collect::<serde_json::Map<_, _>>(),
        })
    }
}

/// The models and frames of the demo.
pub const DEMO_MODELS: [&str; 5] = ["nn", "lstm-ed", "hivt", "lanegcn", "wimp"];

/// HiVT's epochs in the quick profile (at its batch of 8; with 6 its Frénet+
/// seen minFDE was 1.681 m on seed 1, with 8 1.654 m).
const HIVT_QUICK_EPOCHS: usize = 8;

/// LaneGCN's epochs in the quick profile.
const LANEGCN_QUICK_EPOCHS: usize = 6;

/// WIMP's epochs in the quick profile (one costs about 7 of LSTM ED's: 55 s
/// against 8 s on 2 cores).
const WIMP_QUICK_EPOCHS: usize = 4;

/// The whole pipeline on the built-in synthetic benchmark: generate it into
/// `out/synth`, split it into 10 domains in `out/bench`, train and evaluate
/// [`DEMO_MODELS`] in every frame into `out/report`. Each step is reused only
/// when its folder was made by the same config ([`crate::stamp`]); a different
/// one is refused, or rebuilt with `overwrite`. `clean` generates the benchmark
/// without its realism layer ([`synth::Realism::clean`]). `extra_oracles` names
/// models that also train an oracle for the shift gap, beside
/// [`Profile::oracle_models`].
///
/// # Errors
/// A folder made by another config (without `overwrite`), or any step's failure.
pub fn run_demo(
    out: &Path,
    profile: Profile,
    seed: u64,
    overwrite: bool,
    clean: bool,
    extra_oracles: &[String],
    log: Log<'_>,
) -> Result<ExperimentOutcome> {
    let (scenarios, epochs) = profile.size();
    let synth_dir = out.join("synth");
    let bench = out.join("bench");
    // A split whose scenario files changed since it pinned them is never reused:
    // refused, or (with `overwrite`) generated and split again.
    if bench.join("manifest.json").is_file()
        && let Err(e) = Benchmark::open(&bench)
    {
        if !overwrite {
            return Err(e);
        }
        log(&format!("{e}\n--overwrite: generating and splitting again"));
        for dir in [&synth_dir, &bench] {
            std::fs::remove_dir_all(dir)
                .map_err(|e| io_error(dir, format!("cannot remove: {e}")))?;
        }
    }
    let synth_config = synth::SynthConfig {
        scenarios,
        seed,
        realism: if clean {
            synth::Realism::clean()
        } else {
            synth::Realism::default()
        },
        ..synth::SynthConfig::default()
    };
    let synth_stamp = stamp::synth_stamp(&synth_config);
    stamp::prepare(&synth_dir, &synth_stamp, overwrite)?;
    if synth_dir.join("synth.json").is_file() {
        log(&format!(
            "[1/4] synthetic benchmark: {} exists (same config), reused",
            synth_dir.display()
        ));
    } else {
        log(&format!(
            "[1/4] generating {scenarios} synthetic scenarios -> {}",
            synth_dir.display()
        ));
        synth::write_dataset(&synth_dir, &synth_config, true)?;
    }
    let split_config = shift::SplitConfig {
        seed,
        ..shift::SplitConfig::default()
    };
    // `manifest: 3`: manifests with folds of the unseen domains (shift gap, 2)
    // and pinned scenario files (3).
    let split_stamp = Stamp::new(
        "split",
        serde_json::json!({"data": synth_stamp.config, "split": split_config, "manifest": 3}),
    );
    stamp::prepare(&bench, &split_stamp, overwrite)?;
    if bench.join("manifest.json").is_file() {
        log(&format!(
            "[2/4] domain split: {} exists (same config), reused",
            bench.display()
        ));
    } else {
        log(&format!(
            "[2/4] 21 road features -> PCA -> K-Means (10 domains) -> {}",
            bench.display()
        ));
        let data = synth_dir.join("data");
        let read = ReadOptions::for_dir(&data, DatasetKind::Av1, None)?;
        let (records, failures) = crate::dataset::collect_records(&data, DatasetKind::Av1, &read)?;
        if !failures.is_empty() {
            return Err(ExperimentError::Data(format!(
                "{} synthetic files failed to load, first: {} ({})",
                failures.len(),
                failures[0].0,
                failures[0].1
            )));
        }
        let (manifest, _) = crate::dataset::write_bench(
            records,
            &split_config,
            shift::ReadSpec::default(),
            &bench,
        )?;
        log(report::tables::table1_markdown(&manifest).trim_end());
    }
    log(&format!(
        "[3/4] training and evaluating {} in {} frames",
        DEMO_MODELS.join(", "),
        Frame::ALL.len()
    ));
    let spec = ExperimentSpec {
        bench,
        out: out.join("report"),
        models: DEMO_MODELS.iter().map(|m| (*m).to_string()).collect(),
        frames: Frame::ALL.to_vec(),
        config: profile.train_config(seed),
        overwrite,
        oracle: {
            let mut oracle = profile.oracle_models();
            for m in DEMO_MODELS {
                if extra_oracles.iter().any(|o| o == m) && !oracle.iter().any(|o| o == m) {
                    oracle.push(m.to_string());
                }
            }
            oracle
        },
        seeds: Vec::new(),
        about: vec![
            (
                "command".to_string(),
                std::env::args().collect::<Vec<_>>().join(" "),
            ),
            ("profile".to_string(), format!("{profile:?}").to_lowercase()),
            ("seed".to_string(), seed.to_string()),
            (
                "synthetic benchmark".to_string(),
                format!(
                    "{scenarios} scenarios, {epochs} epochs ({})",
                    profile
                        .own_epochs()
                        .iter()
                        .map(|(m, e)| format!("{m} {e}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ),
        ],
    };
    run_experiment(&spec, log)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_time_line_sums_the_runs_epochs() {
        let timing = Timing {
            wall_s: 3.2,
            trained_now: 0,
            pairs: 15,
            epochs_s: 9000.0,
            timed_runs: (12, 18),
        };
        assert_eq!(
            timing.line(),
            "3 s for this invocation (0 of 15 pairs (model × frame × seed) trained now, the rest resumed); training: 2.50 h summed over the epochs of 12 of 18 runs (pairs and oracles, one core each, all invocations)"
        );
        let untimed = Timing {
            timed_runs: (0, 3),
            epochs_s: 0.0,
            ..timing
        };
        assert!(!untimed.line().contains("training"), "{}", untimed.line());
    }

    #[test]
    fn per_model_fields_override_the_shared_ones() {
        let config = serde_json::json!({
            "epochs": 10,
            "seed": 3,
            "model": {"hidden": 16},
            "per_model": {"hivt": {"epochs": 4, "model": {"heads": 2}}},
        });
        let hivt = model_config(&config, "hivt").expect("hivt");
        assert_eq!(
            hivt,
            serde_json::json!({"epochs": 4, "seed": 3, "model": {"hidden": 16, "heads": 2}})
        );
        let nn = model_config(&config, "nn").expect("nn");
        assert_eq!(
            nn,
            serde_json::json!({"epochs": 10, "seed": 3, "model": {"hidden": 16}})
        );
        let bad = serde_json::json!({"per_model": {"hivt": 4}});
        let err = model_config(&bad, "hivt").expect_err("not an object");
        assert!(err.to_string().contains("per_model.hivt"), "{err}");
        // The demo's config resolves for every demo model.
        for profile in [Profile::Tiny, Profile::Quick, Profile::Full] {
            let config = profile.train_config(1);
            for m in DEMO_MODELS {
                let c = model_config(&config, m).expect("config");
                (models::find(m).expect("model").resolve)(&c).expect("resolves");
            }
        }
    }
}
