//! `frenetshift bench av1`: Argoverse 1 CSV reading throughput.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result};
use clap::Args;
use common::SplitMix64;
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use serde::Serialize;

use crate::bench::fastest;

/// Arguments of `frenetshift bench av1`.
#[derive(Debug, Args)]
pub struct Av1BenchArgs {
    /// Number of scenario files to generate and read.
    #[arg(long, default_value_t = 4000)]
    scenarios: usize,
    /// Seed of the file generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repetitions; the fastest is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Folder to write the generated files to (default: a temporary folder, removed after).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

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
            std::fs::write(&p, scenario_csv(&mut rng))
                .with_context(|| format!("writing {}", p.display()))?;
            Ok(p)
        })
        .collect()
}

/// Runs the benchmark.
pub fn run(args: &Av1BenchArgs) -> Result<()> {
    let tmp;
    let dir = match &args.dir {
        Some(d) => {
            std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
            d.clone()
        }
        None => {
            tmp =
                std::env::temp_dir().join(format!("frenetshift-bench-av1-{}", std::process::id()));
            std::fs::create_dir_all(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
            tmp
        }
    };
    let result = bench(args, &dir);
    if args.dir.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    let report = result?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "Argoverse 1 CSV reading: {} files of {:.0} KB on average, {} threads",
            report.scenarios,
            report.mean_file_bytes / 1e3,
            report.threads
        );
        println!(
            "  read (disk -> Scenario, parallel)  {:>9.0} scenarios/s   target >= 2000",
            report.read_scenarios_per_s
        );
        println!(
            "  parse only (in memory, 1 thread)   {:>9.0} scenarios/s",
            report.parse_one_thread_scenarios_per_s
        );
        println!(
            "  baseline: fs::read only (parallel) {:>9.0} files/s",
            report.raw_read_files_per_s
        );
        println!("  failures {}", report.failures);
    }
    Ok(())
}

fn bench(args: &Av1BenchArgs, dir: &Path) -> Result<Av1BenchReport> {
    use rayon::prelude::*;
    let files = write_files(dir, args.scenarios.max(1), args.seed)?;
    let bytes: Vec<Vec<u8>> = files
        .iter()
        .map(|f| std::fs::read(f).with_context(|| format!("reading {}", f.display())))
        .collect::<Result<_>>()?;
    let total_bytes: usize = bytes.iter().map(Vec::len).sum();
    let n = files.len();

    let raw_s = fastest(args.repeats, || {
        let sum: usize = files
            .par_iter()
            .map(|f| std::fs::read(f).map_or(0, |b| b.len()))
            .sum();
        std::hint::black_box(sum);
    });
    let failures = AtomicUsize::new(0);
    let read_s = fastest(args.repeats, || {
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
    let parse_s = fastest(args.repeats, || {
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
