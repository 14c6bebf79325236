//! `frenetshift scan`: read every scenario of a dataset folder and report counts,
//! failures and throughput.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};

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

/// Runs the command: exit 0 when everything loaded, 1 when any file failed.
pub fn run(args: &ScanArgs) -> Result<ExitCode> {
    let dir = &args.dir;
    if !dir.is_dir() {
        return Err(crate::usage(format!("{}: not a folder", dir.display())));
    }
    let kind = args.format.resolve(dir)?;
    let start = Instant::now();
    // A bad map file is one more failure in the report, not the end of the scan.
    let (options, map_failures) = ReadOptions::for_dir_lenient(dir, kind, args.maps.as_deref())
        .with_context(|| format!("loading the maps for {}", dir.display()))?;
    let mut report = experiment::dataset::scan(dir, kind, &options, !args.json, start)?;
    report
        .failures
        .extend(map_failures.iter().map(|e| experiment::dataset::Failure {
            file: e.file.display().to_string(),
            error: e.to_string(),
        }));
    report.failures.sort_by(|a, b| a.file.cmp(&b.file));
    if args.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&report)?;
    }
    Ok(if report.failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn print_report(r: &experiment::dataset::ScanReport) -> Result<()> {
    outln!(
        "{} ({}): {} files, {} scenarios loaded, {} files failed, in {:.3} s ({:.0} scenarios/s)",
        r.dir,
        r.format,
        r.files,
        r.scenarios_ok,
        r.scenarios_failed,
        r.seconds,
        r.scenarios_per_s
    );
    outln!("  tracks {}, maps {}, lanes {}", r.tracks, r.maps, r.lanes);
    if !r.files_without_scenarios.is_empty() {
        outln!(
            "  {} file(s) hold no scenario (scene shorter than one window):",
            r.files_without_scenarios.len()
        );
        for f in &r.files_without_scenarios {
            outln!("    {f}");
        }
    }
    if !r.failures.is_empty() {
        outln!("  failures:");
        for f in &r.failures {
            outln!("    {}: {}", f.file, f.error);
        }
    }
    Ok(())
}
