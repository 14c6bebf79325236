//! `frenetshift scan`: read every scenario of a dataset folder and report counts,
//! failures and throughput.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};
use serde::Serialize;

/// Dataset formats on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum FormatArg {
    /// Argoverse 1 CSV (+ vector map XML).
    Av1,
    /// Argoverse 2 parquet + map JSON.
    Av2,
    /// CommonRoad XML.
    Commonroad,
    /// Guess from the files in the folder.
    Auto,
}

impl FormatArg {
    /// The dataset format, guessing from the folder's files for `auto`.
    ///
    /// # Errors
    /// `auto` on a folder without recognisable data files.
    pub fn resolve(self, dir: &Path) -> Result<DatasetKind> {
        Ok(match self {
            FormatArg::Av1 => DatasetKind::Av1,
            FormatArg::Av2 => DatasetKind::Av2,
            FormatArg::Commonroad => DatasetKind::CommonRoad,
            FormatArg::Auto => dataset::detect(dir)?,
        })
    }
}

/// Reader options for a dataset folder ([`ReadOptions::for_dir`]), with the map
/// folder named in the error.
///
/// # Errors
/// A map folder that fails to load.
pub fn read_options(dir: &Path, kind: DatasetKind, maps: Option<&PathBuf>) -> Result<ReadOptions> {
    ReadOptions::for_dir(dir, kind, maps.map(PathBuf::as_path))
        .with_context(|| format!("loading the maps for {}", dir.display()))
}

/// The dataset arguments shared by commands that read a dataset folder.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    /// Dataset folder.
    #[arg(long)]
    pub data: PathBuf,
    /// Dataset format.
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    pub format: FormatArg,
    /// Argoverse 1 map folder (default: `map_files` beside or above the data folder).
    #[arg(long)]
    pub maps: Option<PathBuf>,
}

impl DatasetArgs {
    /// The resolved format and the reader options (maps loaded).
    ///
    /// # Errors
    /// As [`FormatArg::resolve`] and [`read_options`].
    pub fn open(&self) -> Result<(DatasetKind, ReadOptions)> {
        let kind = self.format.resolve(&self.data)?;
        Ok((kind, read_options(&self.data, kind, self.maps.as_ref())?))
    }
}

/// Arguments of `frenetshift scan`.
#[derive(Debug, Args)]
pub struct ScanArgs {
    /// Dataset folder.
    dir: PathBuf,
    /// Dataset format.
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    format: FormatArg,
    /// Argoverse 1 map folder (`*_vector_map.xml`); default: `map_files` beside or above DIR, if any.
    #[arg(long)]
    maps: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// One failed file.
#[derive(Debug, Serialize)]
pub struct Failure {
    /// The file.
    pub file: String,
    /// Why it failed.
    pub error: String,
}

/// What `scan` found.
#[derive(Debug, Serialize)]
pub struct ScanReport {
    /// Dataset folder.
    pub dir: String,
    /// Format read.
    pub format: &'static str,
    /// Data files found.
    pub files: usize,
    /// Scenarios that loaded.
    pub scenarios_ok: usize,
    /// Files that failed (a failed file's scenarios are not counted: for
    /// Argoverse one file is one scenario).
    pub scenarios_failed: usize,
    /// Every failure, sorted by file.
    pub failures: Vec<Failure>,
    /// Files that loaded but hold no scenario (CommonRoad scenes shorter than one window).
    pub files_without_scenarios: Vec<String>,
    /// Tracks over all loaded scenarios.
    pub tracks: usize,
    /// Distinct lane maps loaded.
    pub maps: usize,
    /// Lanes in those maps.
    pub lanes: usize,
    /// Wall time of reading (maps included), seconds.
    pub seconds: f64,
    /// Scenarios loaded per second of wall time.
    pub scenarios_per_s: f64,
}

/// Runs the command: exit 0 when everything loaded, 1 when any file failed.
pub fn run(args: &ScanArgs) -> Result<ExitCode> {
    let report = scan(args)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&report);
    }
    Ok(if report.failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn scan(args: &ScanArgs) -> Result<ScanReport> {
    let dir = &args.dir;
    anyhow::ensure!(dir.is_dir(), "{}: not a folder", dir.display());
    let kind = args.format.resolve(dir)?;
    let start = Instant::now();
    let options = read_options(dir, kind, args.maps.as_ref())?;
    let files = dataset::list_files(dir, kind)?;
    let (ok, tracks, lanes, maps) = (
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
    );
    let empty = Mutex::new(Vec::new());
    let per_file_maps = kind != DatasetKind::Av1;
    let failures = dataset::for_each_file(
        &files,
        kind,
        &options,
        !args.json,
        |file: &Path, scenarios| {
            if scenarios.is_empty()
                && let Ok(mut e) = empty.lock()
            {
                e.push(file.display().to_string());
            }
            ok.fetch_add(scenarios.len(), Ordering::Relaxed);
            tracks.fetch_add(
                scenarios.iter().map(|s| s.tracks.len()).sum(),
                Ordering::Relaxed,
            );
            if per_file_maps {
                // Scenarios cut from one file share its map: count each map once.
                let mut seen: Vec<&std::sync::Arc<scene::LaneMap>> = Vec::new();
                for m in scenarios.iter().filter_map(|s| s.map.as_ref()) {
                    if !seen.iter().any(|x| std::sync::Arc::ptr_eq(x, m)) {
                        seen.push(m);
                    }
                }
                maps.fetch_add(seen.len(), Ordering::Relaxed);
                lanes.fetch_add(seen.iter().map(|m| m.len()).sum(), Ordering::Relaxed);
            }
        },
    );
    if let Some(m) = &options.maps {
        maps.store(m.len(), Ordering::Relaxed);
        lanes.store(
            m.cities()
                .iter()
                .filter_map(|c| m.get(c))
                .map(|m| m.len())
                .sum(),
            Ordering::Relaxed,
        );
    }
    let seconds = start.elapsed().as_secs_f64();
    let scenarios_ok = ok.into_inner();
    let mut files_without_scenarios = empty.into_inner().unwrap_or_default();
    files_without_scenarios.sort();
    Ok(ScanReport {
        dir: dir.display().to_string(),
        format: kind.as_str(),
        files: files.len(),
        scenarios_ok,
        scenarios_failed: failures.len(),
        failures: failures
            .iter()
            .map(|f| Failure {
                file: f.file.display().to_string(),
                error: f.error.to_string(),
            })
            .collect(),
        files_without_scenarios,
        tracks: tracks.into_inner(),
        maps: maps.into_inner(),
        lanes: lanes.into_inner(),
        seconds,
        scenarios_per_s: scenarios_ok as f64 / seconds.max(1e-9),
    })
}

fn print_report(r: &ScanReport) {
    println!(
        "{} ({}): {} files, {} scenarios loaded, {} files failed, in {:.3} s ({:.0} scenarios/s)",
        r.dir, r.format, r.files, r.scenarios_ok, r.scenarios_failed, r.seconds, r.scenarios_per_s
    );
    println!("  tracks {}, maps {}, lanes {}", r.tracks, r.maps, r.lanes);
    if !r.files_without_scenarios.is_empty() {
        println!(
            "  {} file(s) hold no scenario (scene shorter than one window):",
            r.files_without_scenarios.len()
        );
        for f in &r.files_without_scenarios {
            println!("    {f}");
        }
    }
    if !r.failures.is_empty() {
        println!("  failures:");
        for f in &r.failures {
            println!("    {}: {}", f.file, f.error);
        }
    }
}
