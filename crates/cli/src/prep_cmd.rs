//! `frenetshift preprocess` and `frenetshift bench prep`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use prep::cache::{Cache, preprocess};
use prep::{Frame, NormalizerConfig, SampleTransform, normalize};
use scene::dataset;
use scene::{DatasetKind, Scenario};
use serde::Serialize;

use crate::bench::fastest;
use crate::scan::{DatasetArgs, FormatArg, read_options};

/// Frames on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum FrameArg {
    /// Agent-centric Cartesian.
    Cartesian,
    /// Frenét+ along the selected reference path.
    Frenet,
    /// The original Argoverse "+map" (t, n) frame on heuristic centerlines.
    ArgoNt,
}

impl From<FrameArg> for Frame {
    fn from(f: FrameArg) -> Self {
        match f {
            FrameArg::Cartesian => Frame::Cartesian,
            FrameArg::Frenet => Frame::Frenet,
            FrameArg::ArgoNt => Frame::ArgoNt,
        }
    }
}

fn load_config(path: Option<&PathBuf>, frame: FrameArg) -> Result<NormalizerConfig> {
    let mut config: NormalizerConfig = match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str(&text)
                .with_context(|| format!("{}: not a normalizer config", p.display()))?
        }
        None => NormalizerConfig::default(),
    };
    config.frame = frame.into();
    Ok(config)
}

/// Arguments of `frenetshift preprocess`.
#[derive(Debug, Args)]
pub struct PreprocessArgs {
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Sample frame.
    #[arg(long, value_enum, default_value_t = FrameArg::Frenet)]
    frame: FrameArg,
    /// Normalizer config (JSON; fields default when absent).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Cache root: samples go to `OUT/<frame>-<config hash>/samples/`.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `preprocess`: exit 0 when every scenario was stored, 1 when any failed.
pub fn run_preprocess(args: &PreprocessArgs) -> Result<ExitCode> {
    let (kind, read) = args.dataset.open()?;
    let config = load_config(args.config.as_ref(), args.frame)?;
    let cache = Cache::open(&args.out, &config)?;
    let files = dataset::list_files(&args.dataset.data, kind)?;
    let start = Instant::now();
    let report = preprocess(&files, kind, &read, &config, &cache, true);
    println!(
        "{}: {} samples written, {} files already done, {} failures, in {:.2} s -> {}",
        args.dataset.data.display(),
        report.written,
        report.files_skipped,
        report.failures.len(),
        start.elapsed().as_secs_f64(),
        cache.dir().display()
    );
    for (file, why) in &report.failures {
        println!("  {}: {why}", file.display());
    }
    Ok(if report.failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Arguments of `frenetshift bench prep`.
#[derive(Debug, Args)]
pub struct PrepBenchArgs {
    /// Dataset folder with maps (default: the real Argoverse 2 samples in ../shared/data).
    #[arg(long, default_value = "../shared/data/argoverse2")]
    data: PathBuf,
    /// Dataset format.
    #[arg(long, value_enum, default_value_t = FormatArg::Auto)]
    format: FormatArg,
    /// Argoverse 1 map folder.
    #[arg(long)]
    maps: Option<PathBuf>,
    /// Scenarios per timed pass (the loaded ones repeated).
    #[arg(long, default_value_t = 2000)]
    scenarios: usize,
    /// Timed repetitions; the fastest is reported.
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Figures of one `bench prep` run.
#[derive(Debug, Serialize)]
pub struct PrepBenchReport {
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
    /// Share of scenarios whose selected path (observed only) is also the oracle's
    /// best path (future included).
    pub agreement_with_oracle: f64,
    /// Normalize → denormalize of the focal future, Frenét+, mean error, metres.
    pub roundtrip_mean_m: f64,
    /// Same, largest error, metres.
    pub roundtrip_max_m: f64,
}

/// Runs `bench prep`.
pub fn run_bench(args: &PrepBenchArgs) -> Result<()> {
    use rayon::prelude::*;
    anyhow::ensure!(
        args.data.is_dir(),
        "{}: not a folder (pass --data)",
        args.data.display()
    );
    let kind = args.format.resolve(&args.data)?;
    let read = read_options(&args.data, kind, args.maps.as_ref())?;
    let files = dataset::list_files(&args.data, kind)?;
    let mut loaded: Vec<Scenario> = Vec::new();
    for f in &files {
        loaded.extend(dataset::read_file(f, kind, &read)?);
    }
    anyhow::ensure!(!loaded.is_empty(), "{}: no scenarios", args.data.display());
    let work: Vec<&Scenario> = loaded.iter().cycle().take(args.scenarios.max(1)).collect();
    let frenet = NormalizerConfig::default();
    let cartesian = NormalizerConfig {
        frame: Frame::Cartesian,
        ..Default::default()
    };
    let run_all = |config: &NormalizerConfig| {
        work.par_iter().for_each(|s| {
            std::hint::black_box(normalize(s, config).ok());
        });
    };
    let frenet_s = fastest(args.repeats, || run_all(&frenet));
    let cartesian_s = fastest(args.repeats, || run_all(&cartesian));
    let one_s = fastest(args.repeats, || {
        for s in &work {
            std::hint::black_box(normalize(s, &frenet).ok());
        }
    });

    let (mut candidates, mut agree, mut with_future) = (0usize, 0usize, 0usize);
    let (mut err_sum, mut err_max, mut err_n) = (0.0, 0.0_f64, 0usize);
    for s in &loaded {
        let sample = normalize(s, &frenet)?;
        let focal = s.focal_track();
        let observed: Vec<frenet::Point2> =
            (0..s.obs_steps).filter_map(|t| focal.position(t)).collect();
        if let Some(map) = &s.map {
            let c = prep::candidate_paths(
                map,
                &observed,
                1.0 / s.step_hz,
                s.pred_steps as f64 / s.step_hz,
                &frenet.candidates,
            );
            candidates += c.paths.len();
            if s.has_future() && !c.paths.is_empty() {
                with_future += 1;
                let full: Vec<frenet::Point2> = (0..s.obs_steps + s.pred_steps)
                    .filter_map(|t| focal.position(t))
                    .collect();
                let honest = prep::rank(&c.paths, &observed)[0].index;
                let oracle = prep::rank_oracle(&c.paths, &full)[0].index;
                agree += usize::from(honest == oracle);
            }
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
        distinct_scenarios: loaded.len(),
        scenarios: work.len(),
        threads: rayon::current_num_threads(),
        frenet_scenarios_per_s: n / frenet_s,
        cartesian_scenarios_per_s: n / cartesian_s,
        frenet_one_thread_scenarios_per_s: n / one_s,
        mean_candidates: candidates as f64 / loaded.len() as f64,
        agreement_with_oracle: agree as f64 / with_future.max(1) as f64,
        roundtrip_mean_m: err_sum / err_n.max(1) as f64,
        roundtrip_max_m: err_max,
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "Frenet+ preprocessing: {} distinct scenarios from {} repeated to {}, {} threads",
            report.distinct_scenarios,
            args.data.display(),
            report.scenarios,
            report.threads
        );
        println!(
            "  Frenet+ (candidates + selection + normalize) {:>8.0} scenarios/s   target >= 2000",
            report.frenet_scenarios_per_s
        );
        println!(
            "  Frenet+ on one thread                        {:>8.0} scenarios/s",
            report.frenet_one_thread_scenarios_per_s
        );
        println!(
            "  baseline: Cartesian normalizer               {:>8.0} scenarios/s",
            report.cartesian_scenarios_per_s
        );
        println!(
            "  candidates per scenario {:.1}; selected = oracle's best in {:.0}% of scenarios with a future",
            report.mean_candidates,
            100.0 * report.agreement_with_oracle
        );
        println!(
            "  round trip of the future: mean {:.3e} m, max {:.3e} m",
            report.roundtrip_mean_m, report.roundtrip_max_m
        );
    }
    Ok(())
}

/// Arguments of `frenetshift plot-selection`.
#[derive(Debug, Args)]
pub struct PlotSelectionArgs {
    /// A scenario file: Argoverse 1 `.csv`, Argoverse 2 `scenario_<id>.parquet`
    /// (its map is found beside it) or CommonRoad `.xml`.
    file: PathBuf,
    /// Argoverse 1 map folder (default: `map_files` beside or above the file's folder).
    #[arg(long)]
    maps: Option<PathBuf>,
    /// CommonRoad: which scenario of the file (index in its windows); default 0.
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
    let kind = DatasetKind::from_path(&args.file).ok_or_else(|| {
        crate::usage(format!(
            "{}: not a .csv, .parquet or .xml scenario file",
            args.file.display()
        ))
    })?;
    let dir = args.file.parent().unwrap_or(std::path::Path::new("."));
    let read = read_options(dir, kind, args.maps.as_ref())?;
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
    let (w, h) = args
        .size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)))
        .filter(|&(w, h): &(u32, u32)| (64..=8192).contains(&w) && (64..=8192).contains(&h))
        .with_context(|| format!("--size {}: expected WIDTHxHEIGHT, 64..8192 each", args.size))?;
    let fig = report::plot_selection(scenario, &NormalizerConfig::default(), &args.out, (w, h))?;
    println!(
        "{}: scenario {}, {} candidates, selected #{} (S1 + S2 = {:.3}) -> {}",
        args.file.display(),
        scenario.id,
        fig.candidates,
        fig.selected,
        fig.score,
        args.out.display()
    );
    println!(
        "  colours: red selected path, grey candidates, light grey lanes, blue observed, black projections, green future"
    );
    Ok(())
}
