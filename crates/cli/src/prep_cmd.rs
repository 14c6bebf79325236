//! `frenetshift preprocess` and `frenetshift bench prep`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use prep::cache::{Cache, preprocess};
use prep::{Frame, NormalizerConfig};
use scene::DatasetKind;
use scene::dataset;

use crate::scan::{DatasetArgs, MapArgs};

/// Arguments of `frenetshift preprocess`.
#[derive(Debug, Args)]
pub struct PreprocessArgs {
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Sample frame.
    #[arg(long, value_enum, default_value_t = Frame::Frenet)]
    frame: Frame,
    /// Normalizer config (JSON; fields default when absent).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Cache root: samples go to `OUT/<frame>-<config hash>/samples/`.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `preprocess`: exit 0 when every scenario was stored, 1 when any failed.
pub fn run_preprocess(args: &PreprocessArgs) -> Result<ExitCode> {
    let config = experiment::run::load_normalizer_config(args.config.as_deref(), args.frame)?;
    let (kind, read) = args.dataset.open()?;
    let cache = Cache::open_read(&args.out, &config, &prep::cache::read_key(kind, &read))?;
    let files = dataset::list_files(&args.dataset.data, kind)?;
    let start = Instant::now();
    let report = preprocess(&files, kind, &read, &config, &cache, true);
    outln!(
        "{}: {} samples written, {} files already done, {} failures, in {:.2} s -> {}",
        args.dataset.data.display(),
        report.written,
        report.files_skipped,
        report.failures.len(),
        start.elapsed().as_secs_f64(),
        cache.dir().display()
    );
    if report.fallbacks > 0 {
        outln!(
            "  {} of the samples written have no usable lane near the focal agent: their reference path is a straight line along its heading (is the map missing or for another place?)",
            report.fallbacks
        );
    }
    for (file, why) in &report.failures {
        outln!(
            "  {}",
            crate::printable(&format!("{}: {why}", file.display()))
        );
    }
    Ok(if report.failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Arguments of `frenetshift plot-selection`.
#[derive(Debug, Args)]
pub struct PlotSelectionArgs {
    /// A scenario file: Argoverse 1 `.csv`, Argoverse 2 `scenario_<id>.parquet`
    /// (its map is found beside it) or CommonRoad `.xml`.
    file: PathBuf,
    #[command(flatten)]
    maps: MapArgs,
    /// CommonRoad, INTERACTION: which scenario of the file (index in its windows); default 0.
    #[arg(long, default_value_t = 0)]
    index: usize,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Image size in pixels, `WIDTHxHEIGHT`.
    #[arg(long, default_value = "1000x1000")]
    size: String,
}

/// Runs `plot-selection`.
pub fn run_plot_selection(args: &PlotSelectionArgs) -> Result<()> {
    let (w, h) = args
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .filter(|&(w, h): &(u32, u32)| (64..=8192).contains(&w) && (64..=8192).contains(&h))
        .ok_or_else(|| {
            crate::usage(format!(
                "--size {}: expected WIDTHxHEIGHT, 64..8192 each",
                crate::printable(&args.size)
            ))
        })?;
    if !args
        .out
        .extension()
        .is_some_and(|x| x.eq_ignore_ascii_case("png"))
    {
        return Err(crate::usage(format!(
            "--out {}: the figure is a PNG; name it *.png",
            crate::printable(&args.out.display().to_string())
        )));
    }
    let kind = DatasetKind::from_path(&args.file).ok_or_else(|| {
        crate::usage(format!(
            "{}: not a .csv, .parquet or .xml scenario file",
            args.file.display()
        ))
    })?;
    let dir = args.file.parent().unwrap_or(std::path::Path::new("."));
    let read = args.maps.options(dir, kind)?;
    anyhow::ensure!(
        kind != DatasetKind::Av1 || read.maps.is_some(),
        "{}: Argoverse 1 needs its city map (pass --maps)",
        args.file.display()
    );
    let scenarios = dataset::read_file(&args.file, kind, &read)?;
    let scenario = scenarios.get(args.index).with_context(|| {
        format!(
            "{}: holds {} scenario(s), no index {}",
            args.file.display(),
            scenarios.len(),
            args.index
        )
    })?;
    let fig = report::plot_selection(scenario, &NormalizerConfig::default(), &args.out, (w, h))?;
    let line = format!(
        "{}: scenario {}, {}, selected #{} (S1 + S2 = {:.3}) -> {}",
        args.file.display(),
        scenario.id,
        report::candidates_phrase(fig.candidates),
        fig.selected,
        fig.score,
        args.out.display()
    );
    outln!("{}", crate::printable(&line));
    Ok(())
}
