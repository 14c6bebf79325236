//! `bench av2`: Argoverse 2 reading (parquet tracks + map JSON) on copies of real
//! scenario files under new ids, split into its two parts in the same run.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use serde::Serialize;

use super::fastest;
use crate::{ExperimentError, Result, io_error};

/// The figures of one `bench av2` run.
#[derive(Debug, Serialize)]
pub struct Av2BenchReport {
    /// Scenario folders read (copies of the source ones).
    pub scenarios: usize,
    /// Distinct source scenarios copied.
    pub sources: usize,
    /// Worker threads.
    pub threads: usize,
    /// Full read (parquet + map JSON → `Scenario`), all threads, scenarios/s.
    pub read_scenarios_per_s: f64,
    /// Parquet tracks only, one thread, scenarios/s.
    pub tracks_one_thread_per_s: f64,
    /// Map JSON only, one thread, maps/s.
    pub maps_one_thread_per_s: f64,
    /// Files that failed to load (must be 0).
    pub failures: usize,
}

/// Copies the Argoverse 2 scenario folders of `source` into `dir` until there are
/// `scenarios`, each under a new id, and times reading them (fastest of `repeats`).
///
/// # Errors
/// No scenario in `source`, or a file that cannot be copied.
pub fn bench_av2(
    source: &Path,
    dir: &Path,
    scenarios: usize,
    repeats: usize,
) -> Result<Av2BenchReport> {
    let sources = dataset::list_files(source, DatasetKind::Av2)?;
    if sources.is_empty() {
        return Err(ExperimentError::Data(format!(
            "{}: no Argoverse 2 scenario_*.parquet files to copy",
            source.display()
        )));
    }
    let mut files: Vec<PathBuf> = Vec::with_capacity(scenarios);
    for k in 0..scenarios.max(1) {
        let src = &sources[k % sources.len()];
        let map = scene::av2::map_file_for(src).unwrap_or_default();
        let id = format!("00000000-0000-0000-0000-{k:012}");
        let folder = dir.join(&id);
        std::fs::create_dir_all(&folder).map_err(|e| io_error(&folder, e))?;
        let parquet = folder.join(format!("scenario_{id}.parquet"));
        std::fs::copy(src, &parquet).map_err(|e| io_error(&parquet, e))?;
        let json = folder.join(format!("log_map_archive_{id}.json"));
        std::fs::copy(&map, &json).map_err(|e| io_error(&json, e))?;
        files.push(parquet);
    }
    let failures = AtomicUsize::new(0);
    let read_s = fastest(repeats, || {
        let f = dataset::for_each_file(
            &files,
            DatasetKind::Av2,
            &ReadOptions::default(),
            false,
            |_, s| {
                std::hint::black_box(s);
            },
        );
        failures.store(f.len(), Ordering::Relaxed);
    });
    let few = &files[..files.len().min(500)];
    let tracks_s = fastest(repeats, || {
        for f in few {
            std::hint::black_box(scene::av2::read_tracks(f).ok());
        }
    });
    let maps_s = fastest(repeats, || {
        for f in few {
            let map = scene::av2::map_file_for(f).unwrap_or_default();
            std::hint::black_box(scene::av2::read_map(&map, "bench").ok());
        }
    });
    Ok(Av2BenchReport {
        scenarios: files.len(),
        sources: sources.len(),
        threads: rayon::current_num_threads(),
        read_scenarios_per_s: files.len() as f64 / read_s,
        tracks_one_thread_per_s: few.len() as f64 / tracks_s,
        maps_one_thread_per_s: few.len() as f64 / maps_s,
        failures: failures.into_inner(),
    })
}

/// The report as `frenetshift bench` prints it.
impl std::fmt::Display for Av2BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "Argoverse 2 reading: {} scenarios (copies of {} real ones), {} threads",
            r.scenarios, r.sources, r.threads
        )?;
        writeln!(
            f,
            "  read (parquet + map -> Scenario, parallel) {:>8.0} scenarios/s   target >= 2000",
            r.read_scenarios_per_s
        )?;
        writeln!(
            f,
            "  parquet tracks only (1 thread)             {:>8.0} scenarios/s",
            r.tracks_one_thread_per_s
        )?;
        writeln!(
            f,
            "  map JSON only (1 thread)                   {:>8.0} maps/s",
            r.maps_one_thread_per_s
        )?;
        writeln!(f, "  failures {}", r.failures)
    }
}
