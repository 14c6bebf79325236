//! `frenetshift bench ...`: performance figures measured in one run, each against
//! a baseline measured in the same run (the measurements live in `experiment::perf`).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use experiment::perf;

use crate::scan::MapArgs;
use scene::dataset::Format;

/// What to benchmark.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// The Cartesian ↔ Frenét transform on Argoverse-like centerlines (one thread).
    Frenet(FrenetBenchArgs),
    /// Argoverse 1 CSV reading: generated ~75 KB scenario files, read from disk in
    /// parallel, against plain file reading and single-thread parsing in the same run.
    Av1(Av1BenchArgs),
    /// Argoverse 2 reading: copies of real scenarios (parquet + map JSON) under new
    /// ids, with the parquet and map parts timed apart.
    Av2(Av2BenchArgs),
    /// INTERACTION reading: a generated release (3 locations, ~100 vehicles over
    /// 5 minutes per file), maps loaded once, against a map parse per file.
    Interaction(InteractionBenchArgs),
    /// Waymo Open Motion reading: generated TFRecord shards of realistic size,
    /// against the file bytes, the framing with its CRC32C checks and the proto
    /// decode alone in the same run.
    Womd(WomdBenchArgs),
    /// ScenarioNet reading: generated Waymo-style scenario pickles, against the
    /// file bytes and the pickle VM alone in the same run.
    Scenarionet(ScenarioNetBenchArgs),
    /// Frenét+ preprocessing (candidates + selection + normalization) on scenes with maps.
    Prep(PrepBenchArgs),
    /// Features + PCA + K-Means of the shift split on many scenarios in memory.
    Split(SplitBenchArgs),
    /// Synthetic benchmark generation in memory: the default generator (realism
    /// layer on) against the clean one in the same run.
    Synth(SynthBenchArgs),
    /// NN+map exact search: query time against a large training set.
    Nn(NnBenchArgs),
    /// Training steps of a model on synthetic scenes against LSTM ED+map's on the
    /// same samples, with the peak memory.
    Train(TrainBenchArgs),
}

/// Arguments of `frenetshift bench train`.
#[derive(Debug, Args)]
pub struct TrainBenchArgs {
    /// Model (`frenetshift models` lists them).
    #[arg(long, default_value = "hivt")]
    model: String,
    /// Sample frame.
    #[arg(long, value_enum, default_value_t = prep::Frame::Cartesian)]
    frame: prep::Frame,
    /// Training config (JSON: `{"model": {...}, ...}`; absent fields default).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Synthetic scenarios to generate.
    #[arg(long, default_value_t = 1000, value_parser = at_least_one)]
    scenarios: usize,
    /// Samples per step.
    #[arg(long, default_value_t = 32, value_parser = at_least_one)]
    batch: usize,
    /// Steps timed.
    #[arg(long, default_value_t = 20, value_parser = at_least_one)]
    steps: usize,
    /// Seed of the generator and of the models.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Training device: `cpu`; `wgpu` (the GPU wgpu picks), `wgpu-cpu` (a
    /// software Vulkan driver such as lavapipe) with a build made with
    /// `--features wgpu`; `cuda` with `--features cuda`. Weights are drawn on
    /// the CPU and moved, so every device starts from the same ones.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Arguments of `frenetshift bench nn`.
#[derive(Debug, Args)]
pub struct NnBenchArgs {
    /// Training samples (20 observed steps each).
    #[arg(long, default_value_t = 150_000, value_parser = at_least_one)]
    train: usize,
    /// Queries.
    #[arg(long, default_value_t = 2000, value_parser = at_least_one)]
    queries: usize,
}

/// A count flag that must be at least 1 (`--repeats 0` would time nothing).
fn at_least_one(text: &str) -> std::result::Result<usize, String> {
    match text.parse::<usize>() {
        Ok(0) => Err("must be at least 1".to_string()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// Prints a report: one JSON object, or its table.
fn print_report<R: serde::Serialize + std::fmt::Display>(report: &R, json: bool) -> Result<()> {
    if json {
        outln!("{}", serde_json::to_string(report)?);
    } else {
        out!("{report}");
    }
    Ok(())
}

/// Runs a benchmark.
pub fn run(what: BenchCommand) -> Result<()> {
    match what {
        BenchCommand::Frenet(args) => {
            if args.points < 50 {
                return Err(crate::usage(
                    "--points must be at least 50 (one 50-point trajectory)",
                ));
            }
            let report = perf::bench_frenet(args.points, args.seed, args.repeats)?;
            print_report(&report, args.json)
        }
        BenchCommand::Av1(args) => run_av1(&args),
        BenchCommand::Prep(args) => run_prep(&args),
        BenchCommand::Av2(args) => {
            let report = perf::in_temp_dir("av2", |dir| {
                perf::bench_av2(&args.data, dir, args.scenarios, args.repeats)
            })?;
            print_report(&report, args.json)
        }
        BenchCommand::Womd(args) => {
            let spec = scene::womd::synth::SynthSpec {
                scenarios_per_file: args.scenarios_per_file,
                files: args.files,
                tracks: args.tracks,
                seed: args.seed,
            };
            let report =
                perf::in_temp_dir("womd", |dir| perf::bench_womd(dir, &spec, args.repeats))?;
            print_report(&report, args.json)
        }
        BenchCommand::Scenarionet(args) => {
            let report = perf::in_temp_dir("scenarionet", |dir| {
                perf::bench_scenarionet(dir, args.files, args.tracks, args.seed, args.repeats)
            })?;
            print_report(&report, args.json)
        }
        BenchCommand::Interaction(args) => {
            let spec = scene::interaction_synth::ReleaseSpec {
                files_per_location: args.files,
                seed: args.seed,
                ..Default::default()
            };
            let real = args
                .map
                .as_deref()
                .filter(|m| m.is_file())
                .map(|m| (m, args.origin));
            let report = perf::in_temp_dir("int", |dir| {
                perf::bench_interaction(dir, &spec, args.repeats, real)
            })?;
            print_report(&report, args.json)
        }
        BenchCommand::Split(args) => run_split(&args),
        BenchCommand::Synth(args) => {
            print_report(&perf::bench_synth(args.scenarios, args.seed), args.json)
        }
        BenchCommand::Train(args) => {
            let config = experiment::run::load_train_config(args.config.as_deref(), None)?;
            let report = perf::bench_train(
                &args.model,
                args.frame,
                &config,
                args.scenarios,
                args.batch,
                args.steps,
                args.seed,
                &args.device,
            )?;
            print_report(&report, args.json)
        }
        BenchCommand::Nn(args) => {
            out!("{}", perf::bench_nn(args.train, args.queries));
            Ok(())
        }
    }
}

/// Arguments of `frenetshift bench av2`.
#[derive(Debug, Args)]
pub struct Av2BenchArgs {
    /// Argoverse 2 folder to copy scenarios from.
    #[arg(long, default_value = "../shared/data/argoverse2")]
    data: PathBuf,
    /// Scenarios to read (copies, cycled).
    #[arg(long, default_value_t = 3000, value_parser = at_least_one)]
    scenarios: usize,
    /// Timed repetitions (at least 1); the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeats: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Arguments of `frenetshift bench womd`.
#[derive(Debug, Args)]
pub struct WomdBenchArgs {
    /// TFRecord files (read in parallel).
    #[arg(long, default_value_t = 4, value_parser = at_least_one)]
    files: usize,
    /// Scenarios (records) per file.
    #[arg(long, default_value_t = 100, value_parser = at_least_one)]
    scenarios_per_file: usize,
    /// Tracks per scenario.
    #[arg(long, default_value_t = 80, value_parser = at_least_one)]
    tracks: usize,
    /// Seed of the generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repetitions (at least 1); the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeats: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Arguments of `frenetshift bench scenarionet`.
#[derive(Debug, Args)]
pub struct ScenarioNetBenchArgs {
    /// Scenario pickles (one scenario each, read in parallel).
    #[arg(long, default_value_t = 400, value_parser = at_least_one)]
    files: usize,
    /// Tracks per scenario.
    #[arg(long, default_value_t = 80, value_parser = at_least_one)]
    tracks: usize,
    /// Seed of the generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repetitions (at least 1); the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeats: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Arguments of `frenetshift bench interaction`.
#[derive(Debug, Args)]
pub struct InteractionBenchArgs {
    /// Track files per location (3 locations).
    #[arg(long, default_value_t = 4, value_parser = at_least_one)]
    files: usize,
    /// A real Lanelet2 map to time on its own (skipped when absent).
    #[arg(long, default_value = "../shared/data/lanelet2/mapping_example.osm")]
    map: Option<PathBuf>,
    /// That map's origin, `LAT,LON`.
    #[arg(long, default_value = "49.0,8.42")]
    origin: scene::lanelet2::GeoOrigin,
    /// Seed of the generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repetitions (at least 1); the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeats: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// Arguments of `frenetshift bench frenet`.
#[derive(Debug, Args)]
pub struct FrenetBenchArgs {
    /// Number of trajectory points in the workload (50-point trajectories).
    #[arg(long, default_value_t = 1_000_000)]
    points: usize,
    /// Seed of the workload generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repetitions (at least 1); the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeats: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Arguments of `frenetshift bench av1`.
#[derive(Debug, Args)]
pub struct Av1BenchArgs {
    /// Number of scenario files to generate and read.
    #[arg(long, default_value_t = 4000, value_parser = at_least_one)]
    scenarios: usize,
    /// Seed of the file generator.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Timed repetitions (at least 1); the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeats: usize,
    /// Folder to write the generated files to, new or empty (default: a
    /// temporary folder, removed after).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn run_av1(args: &Av1BenchArgs) -> Result<()> {
    let bench =
        |dir: &std::path::Path| perf::bench_av1(dir, args.scenarios, args.seed, args.repeats);
    let report = match &args.dir {
        Some(d) => bench(d)?,
        None => perf::in_temp_dir("av1", bench)?,
    };
    print_report(&report, args.json)
}

/// Arguments of `frenetshift bench prep`.
#[derive(Debug, Args)]
pub struct PrepBenchArgs {
    /// Dataset folder with maps (default: the real Argoverse 2 samples in ../shared/data).
    #[arg(long, default_value = "../shared/data/argoverse2")]
    data: PathBuf,
    /// Dataset format.
    #[arg(long, value_enum, default_value_t = Format::Auto)]
    format: Format,
    #[command(flatten)]
    maps: MapArgs,
    /// Scenarios per timed pass (the loaded ones repeated).
    #[arg(long, default_value_t = 2000, value_parser = at_least_one)]
    scenarios: usize,
    /// Timed repetitions (at least 1); the fastest is reported.
    #[arg(long, default_value_t = 3, value_parser = at_least_one)]
    repeats: usize,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn run_prep(args: &PrepBenchArgs) -> Result<()> {
    if !args.data.is_dir() {
        let why = format!("{}: not a folder (pass --data)", args.data.display());
        return Err(crate::usage(why));
    }
    let kind = args.format.resolve(&args.data)?;
    let read = args.maps.options(&args.data, kind)?;
    let report = perf::bench_prep(&args.data, kind, &read, args.scenarios, args.repeats)?;
    print_report(&report, args.json)
}

/// Arguments of `frenetshift bench synth`.
#[derive(Debug, Args)]
pub struct SynthBenchArgs {
    /// Scenarios to generate with each generator (at least).
    #[arg(long, default_value_t = 10_000, value_parser = at_least_one)]
    scenarios: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Arguments of `frenetshift bench split`.
#[derive(Debug, Args)]
pub struct SplitBenchArgs {
    /// Scenarios to split (distinct synthetic scenes, cycled).
    #[arg(long, default_value_t = 245_000, value_parser = at_least_one)]
    scenarios: usize,
    /// Distinct synthetic scenarios generated in memory.
    #[arg(long, default_value_t = 3000, value_parser = at_least_one)]
    distinct: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Runs `bench split`: features + standardize + PCA + K-Means on `--scenarios`
/// scenarios held in memory.
fn run_split(args: &SplitBenchArgs) -> Result<()> {
    let report = perf::bench_split(args.scenarios, args.distinct, args.seed)?;
    print_report(&report, args.json)
}
