//! Stage 2: the jobs of a [`Plan`], run on [`pair_workers`] threads. A job that
//! finished before is reused when its seal ([`stamp::SEAL_FILE`]) pins every file
//! it wrote as it was written; otherwise it is refused, or rebuilt with
//! `--overwrite`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use eval::{Summary, TableRow};
use shift::Subset;

use super::rows::{on_fold_b, same_summary, table_row};
use super::spec::{Job, JobKind, Plan, RunKey};
use crate::diagnose::{ScenarioErrors, mean_scenario_errors};
use crate::run::{
    K, RunOptions, SplitMetrics, SplitPrediction, TrainSet, evaluate_split, predict_split,
    split_dir, train_run, write_split,
};
use crate::stamp::{self, Stamp};
use crate::{Benchmark, ExperimentError, Log, Result, read_json, write_json};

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

/// What a pair job produced.
pub(crate) struct PairResult {
    /// Its Table II row (one seed, no shift gap yet).
    pub row: TableRow,
    /// Its unseen (test) predictions: made now, or read and checked against
    /// its row when the job was reused.
    pub unseen: SplitPrediction,
    /// Whether it trained in this invocation.
    pub ran_now: bool,
}

/// What an oracle job produced: its fold-`b` summary at K = 6 and each
/// scenario's errors (for the gap's interval).
pub(crate) struct OracleResult {
    /// Fold-`b` summary.
    pub summary: Summary,
    /// Fold-`b` errors per scenario.
    pub errors: ScenarioErrors,
}

/// Every job's result, by run.
pub(crate) struct JobResults<'a> {
    /// The pair jobs.
    pub pairs: HashMap<RunKey<'a>, PairResult>,
    /// The oracle jobs.
    pub oracles: HashMap<RunKey<'a>, OracleResult>,
}

impl JobResults<'_> {
    /// Pair runs trained in this invocation (the others were reused).
    pub fn trained_now(&self) -> usize {
        self.pairs.values().filter(|p| p.ran_now).count()
    }
}

/// Runs every job of `plan`.
///
/// # Errors
/// The first job's failure (no new job starts after one), or a job that did
/// not finish.
pub(crate) fn run<'a>(bench: &Benchmark, plan: &Plan<'a>, log: Log<'_>) -> Result<JobResults<'a>> {
    let mut results = JobResults {
        pairs: HashMap::new(),
        oracles: HashMap::new(),
    };
    for (job, outcome) in plan.jobs.iter().zip(run_on_workers(bench, plan, log)) {
        match (job.kind, outcome?) {
            (JobKind::Pair, Outcome::Pair(p)) => {
                results.pairs.insert(job.run, *p);
            }
            (JobKind::Oracle, Outcome::Oracle(o)) => {
                results.oracles.insert(job.run, o);
            }
            _ => {}
        }
    }
    if results.pairs.len() < plan.pair_runs() {
        return Err(ExperimentError::Data(
            "an experiment job did not finish".into(),
        ));
    }
    Ok(results)
}

/// What one job produced.
enum Outcome {
    Pair(Box<PairResult>),
    Oracle(OracleResult),
}

/// Runs the plan's jobs on [`pair_workers`] threads, in order of the list, and
/// returns their outcomes in that order. After a failure no new job starts. Each
/// job is deterministic on its own (seeded initialisation under a lock, our own
/// dropout generator), so the results do not depend on the interleaving.
fn run_on_workers(bench: &Benchmark, plan: &Plan<'_>, log: Log<'_>) -> Vec<Result<Outcome>> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let jobs = &plan.jobs;
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let outcomes: Mutex<Vec<Option<Result<Outcome>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..pair_workers().min(jobs.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= jobs.len() || failed.load(Ordering::SeqCst) {
                        break;
                    }
                    let outcome = match jobs[i].kind {
                        JobKind::Pair => {
                            run_pair(bench, plan, &jobs[i], log).map(|p| Outcome::Pair(Box::new(p)))
                        }
                        JobKind::Oracle => {
                            run_oracle(bench, plan, &jobs[i], log).map(Outcome::Oracle)
                        }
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

/// The folder `runs/<name>` of `job`, prepared for it: reused only when made by
/// the same model, frame, training config, normalizer and benchmark.
fn prepare_job(bench: &Benchmark, plan: &Plan<'_>, job: &Job<'_>) -> Result<PathBuf> {
    let dir = plan.spec.out.join("runs").join(job.name());
    let pair = job.run.pair;
    let normalizer = prep::NormalizerConfig {
        frame: pair.frame,
        ..prep::NormalizerConfig::default()
    };
    let step = match job.kind {
        JobKind::Pair => "pair",
        JobKind::Oracle => "oracle",
    };
    let stamp = Stamp::new(
        step,
        serde_json::json!({
            "model": pair.model,
            "frame": pair.frame.as_str(),
            "train_config": plan.config(job.run).resolved,
            // The cache key holds the sample layout version: samples made by
            // other code (another candidate search) are another run.
            "sample_cache_key": prep::cache::config_key(&normalizer),
            "normalizer": normalizer,
            "bench_manifest_fnv64": bench.fingerprint,
        }),
    );
    stamp::prepare(&dir, &stamp, plan.spec.overwrite)?;
    Ok(dir)
}

/// Trains `dir`'s run of `job` on `set`.
fn train(
    bench: &Benchmark,
    plan: &Plan<'_>,
    job: &Job<'_>,
    dir: &Path,
    set: TrainSet,
) -> Result<()> {
    let pair = job.run.pair;
    let config = &plan.config(job.run).given;
    train_run(
        bench,
        pair.model,
        pair.frame,
        config,
        dir,
        RunOptions::quiet(set),
    )?;
    Ok(())
}

/// Trains and evaluates one pair unless it finished before (resume): its seal
/// pins every file it wrote, its run folder and its prediction folders, and it
/// is reused only when each is as it was written, and its unseen predictions
/// still score to its row.
fn run_pair(bench: &Benchmark, plan: &Plan<'_>, job: &Job<'_>, log: Log<'_>) -> Result<PairResult> {
    let spec = plan.spec;
    let name = job.name();
    let dir = prepare_job(bench, plan, job)?;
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
        let unseen = read_json::<SplitPrediction>(&test, "predictions")?;
        let scored = evaluate_split(&unseen)?.all(K);
        if scored
            .as_ref()
            .is_some_and(|s| same_summary(s, &row.unseen))
        {
            log(&format!("{name}: already done (same config)"));
            return Ok(PairResult {
                row,
                unseen,
                ran_now: false,
            });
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
    train(bench, plan, job, &dir, TrainSet::Seen)?;
    let evaluate = |subset| -> Result<(SplitPrediction, SplitMetrics)> {
        let p = predict_split(&dir, bench, subset)?;
        let m = evaluate_split(&p)?;
        write_split(&split_dir(&predictions_root, &name, subset), &p, &m)?;
        Ok((p, m))
    };
    let (_, seen_select) = evaluate(Subset::Val)?;
    let (_, seen) = evaluate(Subset::ValReport)?;
    let (unseen, unseen_metrics) = evaluate(Subset::Test)?;
    let pair = job.run.pair;
    let row = table_row(pair.model, pair.frame, &seen, &seen_select, &unseen_metrics)?;
    write_json(&done, &row)?;
    stamp::seal(&dir, &spec.out, &outputs)?;
    log(&format!(
        "{name}: seen minFDE {:.3} m, unseen minFDE {:.3} m ({:.0} s)",
        row.seen.min_fde,
        row.unseen.min_fde,
        start.elapsed().as_secs_f64()
    ));
    Ok(PairResult {
        row,
        unseen,
        ran_now: true,
    })
}

/// Trains the oracle of a pair (fold `a` in its training set,
/// [`TrainSet::Oracle`]) unless it finished before (its seal pins its folder, as
/// a pair's does), and scores it on fold `b` at K = 6: the summary
/// (`oracle_b.json`), and each scenario's errors (`oracle_b_errors.json`).
fn run_oracle(
    bench: &Benchmark,
    plan: &Plan<'_>,
    job: &Job<'_>,
    log: Log<'_>,
) -> Result<OracleResult> {
    let spec = plan.spec;
    let name = job.name();
    let dir = prepare_job(bench, plan, job)?;
    let outputs = [dir.clone()];
    let done = dir.join("oracle_b.json");
    let errors_file = dir.join("oracle_b_errors.json");
    if stamp::verify_seal(&dir, &spec.out, &outputs, &done, spec.overwrite, log)? {
        let summary = read_json::<Summary>(&done, "an oracle result")?;
        let errors = read_json::<ScenarioErrors>(&errors_file, "oracle errors")?;
        log(&format!("{name}: already done (same config)"));
        return Ok(OracleResult { summary, errors });
    }
    let start = Instant::now();
    train(bench, plan, job, &dir, TrainSet::Oracle)?;
    let fold_b = on_fold_b(
        &predict_split(&dir, bench, Subset::Test)?,
        &bench.manifest.fold_b_ids(),
    );
    let summary = evaluate_split(&fold_b)?
        .all(K)
        .ok_or_else(|| ExperimentError::Data(format!("{name}: no scenario in fold b")))?;
    let errors = mean_scenario_errors(&[&fold_b], K)?;
    write_json(&errors_file, &errors)?;
    write_json(&done, &summary)?;
    stamp::seal(&dir, &spec.out, &outputs)?;
    log(&format!(
        "{name}: fold-b minFDE {:.3} m ({:.0} s)",
        summary.min_fde,
        start.elapsed().as_secs_f64()
    ));
    Ok(OracleResult { summary, errors })
}
