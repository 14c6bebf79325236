//! `bench av1`: Argoverse 1 CSV reading throughput on generated files.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::SplitMix64;
use rayon::prelude::*;
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use serde::Serialize;

use super::fastest;
use crate::{Result, io_error};

/// The figures of one `bench av1` run.
#[derive(Debug, Serialize)]
pub struct Av1BenchReport {
    /// Scenario files read.
    pub scenarios: usize,
    /// Mean file size, bytes.
    pub mean_file_bytes: f64,
    /// Worker threads used by the parallel read.
    pub threads: usize,
    /// Full read (disk → `Scenario`), all threads, scenarios per second.
    pub read_scenarios_per_s: f64,
    /// Parsing only (bytes already in memory), one thread, scenarios per second.
    pub parse_one_thread_scenarios_per_s: f64,
    /// Baseline: `std::fs::read` of the same files, all threads, files per second.
    pub raw_read_files_per_s: f64,
    /// Files that failed to load (must be 0).
    pub failures: usize,
}

/// Writes one Argoverse-1-like scenario CSV: 50 timestamps about 0.1 s apart, an
/// AGENT and an AV at every step, and OTHERS over random contiguous spans.
fn scenario_csv(rng: &mut SplitMix64) -> String {
    let city = if rng.unit() < 0.5 { "PIT" } else { "MIA" };
    let base = (rng.uniform(500.0, 4000.0), rng.uniform(500.0, 4000.0));
    let mut t = 315_971_499.0 + rng.uniform(0.0, 1e6);
    let others = rng.range(20, 60);
    let spans: Vec<(usize, usize)> = (0..others)
        .map(|_| {
            let a = rng.range(0, 40);
            (a, rng.range(a + 1, 50))
        })
        .collect();
    let mut s = String::with_capacity(100_000);
    s.push_str(scene::av1::CSV_HEADER);
    for step in 0..50 {
        let k = step as f64;
        let _ = writeln!(
            s,
            "{t},00000000-0000-0000-0000-000000000000,AV,{},{},{city}",
            base.0 + 1.1 * k,
            base.1 + 0.3 * k
        );
        let _ = writeln!(
            s,
            "{t},00000000-0000-0000-0000-000000012345,AGENT,{},{},{city}",
            base.0 + 20.0 + 1.3 * k,
            base.1 - 4.0 + 0.2 * k
        );
        for (i, &(a, b)) in spans.iter().enumerate() {
            if (a..b).contains(&step) {
                let _ = writeln!(
                    s,
                    "{t},00000000-0000-0000-0000-{:012},OTHERS,{},{},{city}",
                    70_000 + i,
                    base.0 + rng.uniform(-60.0, 60.0),
                    base.1 + rng.uniform(-60.0, 60.0)
                );
            }
        }
        t += rng.uniform(0.095, 0.105);
    }
    s
}

fn write_files(dir: &Path, n: usize, seed: u64) -> Result<Vec<PathBuf>> {
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|k| {
            let p = dir.join(format!("{k}.csv"));
            std::fs::write(&p, scenario_csv(&mut rng)).map_err(|e| io_error(&p, e))?;
            Ok(p)
        })
        .collect()
}

/// Writes `scenarios` generated Argoverse 1 files (seed `seed`) into `dir`, a
/// new or empty folder (never over a user's files), and times reading them
/// back (fastest of `repeats`) against plain file reading and single-thread
/// parsing.
///
/// # Errors
/// `dir` is not empty (a usage error), or a file cannot be written or read.
pub fn bench_av1(
    dir: &Path,
    scenarios: usize,
    seed: u64,
    repeats: usize,
) -> Result<Av1BenchReport> {
    std::fs::create_dir_all(dir).map_err(|e| io_error(dir, e))?;
    let mut entries = std::fs::read_dir(dir).map_err(|e| io_error(dir, e))?;
    if entries.next().is_some() {
        return Err(crate::ExperimentError::Usage(format!(
            "--dir {}: not empty; the benchmark writes its CSVs (0.csv, 1.csv, ...) there, so give a new or empty folder",
            dir.display()
        )));
    }
    let files = write_files(dir, scenarios.max(1), seed)?;
    let bytes: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(f).map_err(|e| io_error(f, e)))
        .collect::<Result<_>>()?;
    let total_bytes: usize = bytes.iter().map(Vec::len).sum();
    let n = files.len();

    let raw_s = fastest(repeats, || {
        let sum: usize = files
            .par_iter()
            .map(|f| std::fs::read(f).map_or(0, |b| b.len()))
            .sum();
        std::hint::black_box(sum);
    });
    let failures = AtomicUsize::new(0);
    let read_s = fastest(repeats, || {
        failures.store(0, Ordering::Relaxed);
        let f = dataset::for_each_file(
            &files,
            DatasetKind::Av1,
            &ReadOptions::default(),
            false,
            |_, s| {
                std::hint::black_box(s);
            },
        );
        failures.fetch_add(f.len(), Ordering::Relaxed);
    });
    let parse_s = fastest(repeats, || {
        for (f, b) in files.iter().zip(&bytes) {
            std::hint::black_box(scene::av1::parse_scenario(f, b, None).ok());
        }
    });
    Ok(Av1BenchReport {
        scenarios: n,
        mean_file_bytes: total_bytes as f64 / n as f64,
        threads: rayon::current_num_threads(),
        read_scenarios_per_s: n as f64 / read_s,
        parse_one_thread_scenarios_per_s: n as f64 / parse_s,
        raw_read_files_per_s: n as f64 / raw_s,
        failures: failures.into_inner(),
    })
}

/// The report as `frenetshift bench` prints it.
impl std::fmt::Display for Av1BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "Argoverse 1 CSV reading: {} files of {:.0} KB on average, {} threads",
            r.scenarios,
            r.mean_file_bytes / 1e3,
            r.threads
        )?;
        writeln!(
            f,
            "  read (disk -> Scenario, parallel)  {:>9.0} scenarios/s   target >= 2000",
            r.read_scenarios_per_s
        )?;
        writeln!(
            f,
            "  parse only (in memory, 1 thread)   {:>9.0} scenarios/s",
            r.parse_one_thread_scenarios_per_s
        )?;
        writeln!(
            f,
            "  baseline: fs::read only (parallel) {:>9.0} files/s",
            r.raw_read_files_per_s
        )?;
        writeln!(f, "  failures {}", r.failures)?;
        Ok(())
    }
}
