//! `bench interaction`: INTERACTION track-file reading on generated releases of
//! realistic size, maps loaded once per location, against re-reading the map
//! with every file in the same run.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use scene::interaction_synth::{ReleaseSpec, write_release};
use serde::Serialize;

use super::fastest;
use crate::Result;

/// The figures of one `bench interaction` run.
#[derive(Debug, Serialize)]
pub struct InteractionBenchReport {
    /// Vehicle track files read (one per location and file number).
    pub files: usize,
    /// Mean size of a vehicle + pedestrian file pair, bytes.
    pub mean_file_bytes: f64,
    /// Track rows over all files.
    pub rows: usize,
    /// Scenarios cut from them (2 s + 3 s windows, stride 1 s).
    pub scenarios: usize,
    /// Worker threads.
    pub threads: usize,
    /// Loading every location's Lanelet2 map once, seconds.
    pub map_load_s: f64,
    /// Reading all files with the maps loaded once (disk → scenarios), scenarios/s.
    pub read_scenarios_per_s: f64,
    /// The same in track rows per second.
    pub read_rows_per_s: f64,
    /// Baseline: the location's map parsed again for every file, scenarios/s.
    pub map_per_file_scenarios_per_s: f64,
    /// Files that failed to load (must be 0).
    pub failures: usize,
    /// A real Lanelet2 map timed on its own, where given: (file, lanes, seconds).
    pub real_map: Option<(String, usize, f64)>,
}

/// Writes a generated release (`spec`) into `dir` and times reading it back
/// (fastest of `repeats`).
///
/// # Errors
/// A file that cannot be written, or maps that fail to load.
pub fn bench_interaction(
    dir: &Path,
    spec: &ReleaseSpec,
    repeats: usize,
    real_map: Option<(&Path, scene::lanelet2::GeoOrigin)>,
) -> Result<InteractionBenchReport> {
    let stats = write_release(dir, spec)?;
    let files = dataset::list_files(dir, DatasetKind::Interaction)?;
    let t = Instant::now();
    let options = ReadOptions::for_dir(dir, DatasetKind::Interaction, None)?;
    let map_load_s = t.elapsed().as_secs_f64();
    let (scenarios, failures) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let read_s = fastest(repeats, || {
        scenarios.store(0, Ordering::Relaxed);
        let f =
            dataset::for_each_file(&files, DatasetKind::Interaction, &options, false, |_, s| {
                scenarios.fetch_add(s.len(), Ordering::Relaxed);
            });
        failures.store(f.len(), Ordering::Relaxed);
    });
    // Baseline: what a reader without a map cache adds, one map parse per file
    // (in parallel, as the reading is).
    let map_parse_s = fastest(repeats, || {
        files.par_iter().for_each(|f| {
            let location = scene::interaction::location_of(f);
            let map = dir.join("maps").join(format!("{location}.osm"));
            let parsed = scene::lanelet2::read_map(&map, options.origin, &location);
            std::hint::black_box(parsed.is_ok());
        });
    });
    let n = scenarios.into_inner();
    let real_map = match real_map {
        Some((path, origin)) => {
            let mut lanes = 0;
            let secs = fastest(repeats, || {
                lanes = scene::lanelet2::read_map(path, origin, "real").map_or(0, |m| m.map.len());
            });
            Some((path.display().to_string(), lanes, secs))
        }
        None => None,
    };
    Ok(InteractionBenchReport {
        files: files.len(),
        mean_file_bytes: stats.bytes as f64 / files.len().max(1) as f64,
        rows: stats.rows,
        scenarios: n,
        threads: rayon::current_num_threads(),
        map_load_s,
        read_scenarios_per_s: n as f64 / read_s,
        read_rows_per_s: stats.rows as f64 / read_s,
        map_per_file_scenarios_per_s: n as f64 / (read_s + map_parse_s),
        failures: failures.into_inner(),
        real_map,
    })
}

/// The report as `frenetshift bench` prints it.
impl std::fmt::Display for InteractionBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "INTERACTION track files: {} files of {:.0} KB, {} rows, {} scenarios, {} threads",
            r.files,
            r.mean_file_bytes / 1e3,
            r.rows,
            r.scenarios,
            r.threads
        )?;
        writeln!(
            f,
            "  maps loaded once per location       {:>9.3} s",
            r.map_load_s
        )?;
        writeln!(
            f,
            "  read (disk -> scenarios, parallel)  {:>9.0} scenarios/s   target >= 2000 ({:.2} M rows/s)",
            r.read_scenarios_per_s,
            r.read_rows_per_s / 1e6
        )?;
        writeln!(
            f,
            "  baseline: map parsed per file       {:>9.0} scenarios/s",
            r.map_per_file_scenarios_per_s
        )?;
        if let Some((path, lanes, secs)) = &r.real_map {
            writeln!(
                f,
                "  real map {path}: {lanes} lanes parsed in {:.1} ms",
                secs * 1e3
            )?;
        }
        writeln!(f, "  failures {}", r.failures)
    }
}
