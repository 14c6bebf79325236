//! `bench prep`: Frenét+ preprocessing throughput on scenes with maps.

use std::path::Path;

use prep::{Frame, NormalizerConfig, Ranking, SampleTransform, normalize};
use rayon::prelude::*;
use scene::dataset::{self, ReadOptions};
use scene::{DatasetKind, Scenario};
use serde::Serialize;

use super::fastest;
use crate::{ExperimentError, Result};

/// Figures of one `bench prep` run.
#[derive(Debug, Serialize)]
pub struct PrepBenchReport {
    /// The dataset folder.
    pub data: String,
    /// Distinct scenarios loaded.
    pub distinct_scenarios: usize,
    /// Scenarios per timed pass.
    pub scenarios: usize,
    /// Worker threads.
    pub threads: usize,
    /// Frenét+: candidates + selection + normalization, all threads, scenarios/s.
    pub frenet_scenarios_per_s: f64,
    /// Baseline: the Cartesian normalizer (no path search), all threads, scenarios/s.
    pub cartesian_scenarios_per_s: f64,
    /// Frenét+ on one thread, scenarios/s.
    pub frenet_one_thread_scenarios_per_s: f64,
    /// Mean number of candidate paths per scenario.
    pub mean_candidates: f64,
    /// Scenarios whose candidate search hit its `max_per_seed` bound.
    pub capped_scenarios: usize,
    /// Share of scenarios whose selected path (observed only) is also the oracle's
    /// best path (future included).
    pub agreement_with_oracle: f64,
    /// Normalize → denormalize of the focal future, Frenét+, mean error, metres.
    pub roundtrip_mean_m: f64,
    /// Same, largest error, metres.
    pub roundtrip_max_m: f64,
}

/// Times candidates + selection + normalization on the scenarios of `data`
/// (repeated to `scenarios` per pass, fastest of `repeats`) against the
/// Cartesian normalizer, and measures selection agreement with the oracle and
/// the round trip of the future.
///
/// The timed passes cycle the distinct scenarios of `data` (for the shared
/// Argoverse 2 samples: 3 scenes); every one is normalized once before timing
/// and any failure is an error listing each.
///
/// # Errors
/// An unreadable folder, no scenarios, or a scenario that fails to normalize.
pub fn bench_prep(
    data: &Path,
    kind: DatasetKind,
    read: &ReadOptions,
    scenarios: usize,
    repeats: usize,
) -> Result<PrepBenchReport> {
    let files = dataset::list_files(data, kind)?;
    let mut loaded: Vec<Scenario> = Vec::new();
    for f in &files {
        loaded.extend(dataset::read_file(f, kind, read)?);
    }
    if loaded.is_empty() {
        return Err(ExperimentError::Data(format!(
            "{}: no scenarios",
            data.display()
        )));
    }
    let work: Vec<&Scenario> = loaded.iter().cycle().take(scenarios.max(1)).collect();
    let frenet = NormalizerConfig::default();
    let cartesian = NormalizerConfig {
        frame: Frame::Cartesian,
        ..Default::default()
    };
    // Every distinct scenario must normalize in both frames before anything is
    // timed: a timed pass never hides a failure.
    let mut failed = Vec::new();
    for s in &loaded {
        for config in [&frenet, &cartesian] {
            if let Err(e) = normalize(s, config) {
                failed.push(format!("  {} ({}): {e}", s.id, config.frame.as_str()));
            }
        }
    }
    if !failed.is_empty() {
        return Err(ExperimentError::Data(format!(
            "{} normalization(s) of {} distinct scenarios failed:\n{}",
            failed.len(),
            loaded.len(),
            failed.join("\n")
        )));
    }
    let run_all = |config: &NormalizerConfig| {
        work.par_iter().for_each(|s| {
            std::hint::black_box(normalize(s, config).ok());
        });
    };
    let frenet_s = fastest(repeats, || run_all(&frenet));
    let cartesian_s = fastest(repeats, || run_all(&cartesian));
    let one_s = fastest(repeats, || {
        for s in &work {
            std::hint::black_box(normalize(s, &frenet).ok());
        }
    });

    let (mut candidates, mut agree, mut with_future, mut capped) = (0usize, 0usize, 0usize, 0usize);
    let (mut err_sum, mut err_max, mut err_n) = (0.0, 0.0_f64, 0usize);
    for s in &loaded {
        let sample = normalize(s, &frenet)?;
        let focal = s.focal_track();
        let observed: Vec<frenet::Point2> =
            (0..s.obs_steps).filter_map(|t| focal.position(t)).collect();
        let selection = prep::select_reference(s, &observed, Ranking::S1S2, &frenet.candidates);
        candidates += selection.candidates.paths.len();
        capped += usize::from(selection.candidates.capped_seeds > 0);
        if s.has_future() && !selection.candidates.paths.is_empty() {
            with_future += 1;
            let full: Vec<frenet::Point2> = (0..s.obs_steps + s.pred_steps)
                .filter_map(|t| focal.position(t))
                .collect();
            let oracle = prep::rank_oracle(&selection.candidates.paths, &full)[0].index;
            agree += usize::from(selection.ranked[0].index == oracle);
        }
        if let (Some(future), SampleTransform::Frenet { .. }) =
            (&sample.focal_future, &sample.transform)
        {
            let back = sample.denormalize(std::slice::from_ref(future))?;
            for (k, p) in back[0].iter().enumerate() {
                if let Some(truth) = focal.position(s.obs_steps + k) {
                    let e = p.distance(truth);
                    err_sum += e;
                    err_max = err_max.max(e);
                    err_n += 1;
                }
            }
        }
    }
    let n = work.len() as f64;
    let report = PrepBenchReport {
        data: data.display().to_string(),
        distinct_scenarios: loaded.len(),
        scenarios: work.len(),
        threads: rayon::current_num_threads(),
        frenet_scenarios_per_s: n / frenet_s,
        cartesian_scenarios_per_s: n / cartesian_s,
        frenet_one_thread_scenarios_per_s: n / one_s,
        mean_candidates: candidates as f64 / loaded.len() as f64,
        capped_scenarios: capped,
        agreement_with_oracle: agree as f64 / with_future.max(1) as f64,
        roundtrip_mean_m: err_sum / err_n.max(1) as f64,
        roundtrip_max_m: err_max,
    };
    Ok(report)
}

/// The report as `frenetshift bench` prints it.
impl std::fmt::Display for PrepBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "Frenet+ preprocessing: {} distinct scenarios from {} repeated to {}, {} threads",
            r.distinct_scenarios, r.data, r.scenarios, r.threads
        )?;
        writeln!(
            f,
            "  Frenet+ (candidates + selection + normalize) {:>8.0} scenarios/s   target >= 2000",
            r.frenet_scenarios_per_s
        )?;
        writeln!(
            f,
            "  Frenet+ on one thread                        {:>8.0} scenarios/s",
            r.frenet_one_thread_scenarios_per_s
        )?;
        writeln!(
            f,
            "  baseline: Cartesian normalizer               {:>8.0} scenarios/s",
            r.cartesian_scenarios_per_s
        )?;
        writeln!(
            f,
            "  candidates per scenario {:.1} ({} scenarios hit the search bound); selected = oracle's best in {:.0}% of scenarios with a future",
            r.mean_candidates,
            r.capped_scenarios,
            100.0 * r.agreement_with_oracle
        )?;
        writeln!(
            f,
            "  round trip of the future: mean {:.3e} m, max {:.3e} m",
            r.roundtrip_mean_m, r.roundtrip_max_m
        )?;
        Ok(())
    }
}
