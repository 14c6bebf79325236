//! `frenetshift synth` and `frenetshift motion-stats`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use scene::dataset::{self, ReadOptions};
use synth::{Family, SynthConfig};

use crate::scan::FormatArg;

/// Arguments of `frenetshift synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder: `data/*.csv`, `map_files/*.xml`, `synth.json`.
    #[arg(long)]
    out: PathBuf,
    /// Number of scenarios.
    #[arg(long, default_value_t = 1000)]
    scenarios: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Comma-separated families (default: all): straight, gentle-curve, sharp-curve,
    /// s-bend, roundabout, four-way, t-junction, on-ramp, hairpin.
    #[arg(long, value_delimiter = ',')]
    families: Option<Vec<String>>,
    /// Replace an earlier synthetic benchmark in OUT made with another config
    /// (default: refuse; only `data/`, `map_files/` and `synth.json` are removed).
    #[arg(long)]
    overwrite: bool,
    /// Write an INTERACTION-format release instead (`maps/*.osm`,
    /// `recorded_trackfiles/*/`): this many track files per location (3
    /// locations, ~100 vehicles over 5 minutes per file).
    #[arg(long)]
    interaction_files: Option<usize>,
}

/// Writes a generated INTERACTION release (`synth --interaction-files N`).
fn run_interaction(args: &SynthArgs, files: usize) -> Result<()> {
    let start = Instant::now();
    let stats = experiment::dataset::write_interaction_release(
        &args.out,
        files,
        args.seed,
        args.overwrite,
    )?;
    outln!(
        "{}: {} track files ({} rows, {:.1} MB) at {} locations in {:.2} s",
        args.out.display(),
        stats.track_files.len(),
        stats.rows,
        stats.bytes as f64 / 1e6,
        scene::interaction_synth::LOCATIONS.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Runs `synth`.
pub fn run_synth(args: &SynthArgs) -> Result<()> {
    if let Some(files) = args.interaction_files {
        return run_interaction(args, files);
    }
    let families = match &args.families {
        None => Family::ALL.to_vec(),
        Some(list) => list
            .iter()
            .map(|f| f.trim().parse::<Family>().map_err(anyhow::Error::msg))
            .collect::<Result<_>>()?,
    };
    if args.scenarios == 0 {
        return Err(crate::usage("--scenarios must be at least 1"));
    }
    let config = SynthConfig {
        scenarios: args.scenarios,
        seed: args.seed,
        families,
        ..SynthConfig::default()
    };
    // The folder then holds exactly what synth.json describes, never a mix.
    experiment::stamp::prepare_entries(
        &args.out,
        &experiment::stamp::synth_stamp(&config),
        args.overwrite,
        Some(&experiment::stamp::SYNTH_ENTRIES),
    )?;
    let start = Instant::now();
    let report = synth::write_dataset(&args.out, &config, true)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let secs = start.elapsed().as_secs_f64();
    outln!(
        "{}: {} scenarios from {} networks in {:.2} s ({:.0} scenarios/s)",
        args.out.display(),
        report.scenarios,
        report.networks,
        secs,
        report.scenarios as f64 / secs
    );
    for (name, c) in &report.families {
        outln!(
            "  {name:<13} {:>4} networks {:>6} scenarios",
            c.networks,
            c.scenarios
        );
    }
    Ok(())
}

/// Arguments of `frenetshift motion-stats`.
#[derive(Debug, Args)]
pub struct MotionStatsArgs {
    /// Dataset folders to compare, side by side.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Dataset format.
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    format: FormatArg,
}

/// Runs `motion-stats`: medians and 95th percentiles of the focal tracks' motion.
pub fn run_motion_stats(args: &MotionStatsArgs) -> Result<()> {
    outln!(
        "| data | scenarios | speed m/s median | p95 | accel m/s² median | p95 | heading rate °/s median | p95 |"
    );
    outln!("|---|---|---|---|---|---|---|---|");
    for dir in &args.dirs {
        let kind = args.format.resolve(dir)?;
        let files = dataset::list_files(dir, kind)?;
        // Maps where the format needs them to read at all (INTERACTION).
        let read = match kind {
            scene::DatasetKind::Interaction => ReadOptions::for_dir(dir, kind, None)?,
            _ => ReadOptions::default(),
        };
        let mut scenarios = Vec::new();
        for f in &files {
            scenarios.extend(dataset::read_file(f, kind, &read)?);
        }
        let m = synth::stats::motion_stats(&scenarios);
        outln!(
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {:.1} |",
            dir.display(),
            scenarios.len(),
            m.speed_mps.median,
            m.speed_mps.p95,
            m.accel_mps2.median,
            m.accel_mps2.p95,
            m.heading_rate_dps.median,
            m.heading_rate_dps.p95
        );
    }
    Ok(())
}
