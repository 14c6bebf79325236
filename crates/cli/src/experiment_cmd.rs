//! `frenetshift experiment` (every model × frame pair → Table II, results,
//! figures) and `frenetshift demo` (the whole pipeline on the synthetic benchmark).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use eval::{Summary, degradation_percent};
use frenet::Point2;
use models::train::TrainConfig;
use serde::{Deserialize, Serialize};
use shift::Subset;

use crate::io::write_atomic;
use crate::prep_cmd::FrameArg;
use crate::scan::FormatArg;
use crate::train_cmd::{K, ModelArg, predict_run, train_run};

/// Arguments of `frenetshift experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Shift benchmark folder (from `frenetshift split`).
    #[arg(long)]
    bench: PathBuf,
    /// Models, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "nn,lstm-ed")]
    models: Vec<ModelArg>,
    /// Frames, comma separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "cartesian,frenet,argo-nt"
    )]
    frames: Vec<FrameArg>,
    /// Training config (JSON) for the trained models.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override the number of epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// Report folder: `table2.md`, `table2.csv`, `results.json`, `figures/`, `runs/`.
    #[arg(long)]
    out: PathBuf,
}

/// One (model, frame) row of Table II.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Row {
    /// Model name.
    pub model: String,
    /// Frame name.
    pub frame: String,
    /// K of the seen/unseen figures.
    pub k: usize,
    /// Seen domains (the val split), K = 6.
    pub seen: Summary,
    /// Unseen domains (the test split), K = 6.
    pub unseen: Summary,
    /// The same at K = 1.
    pub seen_k1: Summary,
    /// The same at K = 1.
    pub unseen_k1: Summary,
    /// K = 6 per domain (seen and unseen domains).
    pub per_domain: std::collections::BTreeMap<usize, Summary>,
    /// Modes produced per scenario → scenarios (test split).
    pub modes_produced: std::collections::BTreeMap<usize, usize>,
}

fn model_name(m: ModelArg) -> &'static str {
    match m {
        ModelArg::Nn => "nn",
        ModelArg::LstmEd => "lstm-ed",
    }
}

fn frame_of(f: FrameArg) -> prep::Frame {
    f.into()
}

/// Trains and evaluates one pair unless its `result.json` exists (resume).
fn run_pair(
    bench: &Path,
    out: &Path,
    model: ModelArg,
    frame: FrameArg,
    config: Option<&TrainConfig>,
    epochs: Option<usize>,
) -> Result<Row> {
    let name = format!("{}-{}", model_name(model), frame_of(frame).as_str());
    let dir = out.join("runs").join(&name);
    let done = dir.join("result.json");
    if let Ok(text) = std::fs::read_to_string(&done)
        && let Ok(row) = serde_json::from_str::<Row>(&text)
    {
        println!("{name}: already done");
        return Ok(row);
    }
    let start = Instant::now();
    train_run(
        bench,
        model,
        frame_of(frame),
        config.cloned(),
        epochs,
        &dir,
        false,
    )?;
    let seen = predict_run(
        &dir,
        bench,
        Subset::Val,
        &out.join("predictions").join(format!("{name}-val")),
    )?;
    let unseen = predict_run(
        &dir,
        bench,
        Subset::Test,
        &out.join("predictions").join(format!("{name}-test")),
    )?;
    let all = |o: &crate::train_cmd::PredictOutcome, k: usize| {
        o.by_k.get(&k).map(|g| g.combined(|_| true))
    };
    let mut per_domain = seen
        .by_k
        .get(&K)
        .map(eval::Grouped::summaries)
        .unwrap_or_default();
    per_domain.extend(
        unseen
            .by_k
            .get(&K)
            .map(eval::Grouped::summaries)
            .unwrap_or_default(),
    );
    let row = Row {
        model: model_name(model).into(),
        frame: frame_of(frame).as_str().into(),
        k: K,
        seen: all(&seen, K).context("no seen metrics")?,
        unseen: all(&unseen, K).context("no unseen metrics")?,
        seen_k1: all(&seen, 1).context("no seen metrics")?,
        unseen_k1: all(&unseen, 1).context("no unseen metrics")?,
        per_domain,
        modes_produced: unseen.modes_produced,
    };
    write_atomic(&done, serde_json::to_string_pretty(&row)?.as_bytes())?;
    println!(
        "{name}: seen minFDE {:.3} m, unseen minFDE {:.3} m ({:.0} s)",
        row.seen.min_fde,
        row.unseen.min_fde,
        start.elapsed().as_secs_f64()
    );
    Ok(row)
}

/// Table II as Markdown: per model and frame, seen and unseen minADE / minFDE / MR
/// at K = 6, with the relative change unseen vs seen in parentheses.
pub fn table2_markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| model | frame | modes | seen minADE | seen minFDE | seen MR | unseen minADE | unseen minFDE | unseen MR |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let modes: Vec<String> = r.modes_produced.keys().map(usize::to_string).collect();
        s += &format!(
            "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} ({:+.1}%) | {:.3} ({:+.1}%) | {:.3} ({:+.1}%) |\n",
            r.model,
            r.frame,
            modes.join("/"),
            r.seen.min_ade,
            r.seen.min_fde,
            r.seen.mr,
            r.unseen.min_ade,
            degradation_percent(r.seen.min_ade, r.unseen.min_ade),
            r.unseen.min_fde,
            degradation_percent(r.seen.min_fde, r.unseen.min_fde),
            r.unseen.mr,
            degradation_percent(r.seen.mr, r.unseen.mr),
        );
    }
    s
}

fn table2_csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "model,frame,k,seen_min_ade,seen_min_fde,seen_mr,unseen_min_ade,unseen_min_fde,unseen_mr,min_ade_change_pct,min_fde_change_pct,mr_change_pct\n",
    );
    for r in rows {
        s += &format!(
            "{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.2},{:.2},{:.2}\n",
            r.model,
            r.frame,
            r.k,
            r.seen.min_ade,
            r.seen.min_fde,
            r.seen.mr,
            r.unseen.min_ade,
            r.unseen.min_fde,
            r.unseen.mr,
            degradation_percent(r.seen.min_ade, r.unseen.min_ade),
            degradation_percent(r.seen.min_fde, r.unseen.min_fde),
            degradation_percent(r.seen.mr, r.unseen.mr)
        );
    }
    s
}

#[derive(Deserialize)]
struct PredictionFile {
    scenarios: Vec<PredictedScenario>,
}

#[derive(Deserialize)]
struct PredictedScenario {
    id: String,
    modes: Vec<Vec<[f64; 2]>>,
}

fn points(v: &[[f64; 2]]) -> Vec<Point2> {
    v.iter().map(|p| Point2::new(p[0], p[1])).collect()
}

/// Fig. 5 for the first unseen scenarios: Cartesian (red) vs Frenét+ (purple)
/// predictions of `model`; Fig. 6: the error contour maps on a curve.
fn figures(bench: &Path, out: &Path, model: &str) -> Result<Vec<PathBuf>> {
    let dir = out.join("figures");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut written = Vec::new();
    let load = |frame: &str| -> Option<PredictionFile> {
        let p = out
            .join("predictions")
            .join(format!("{model}-{frame}-test"))
            .join("predictions.json");
        serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()
    };
    if let (Some(cart), Some(fren)) = (load("cartesian"), load("frenet")) {
        let text = std::fs::read_to_string(bench.join("manifest.json"))?;
        let manifest: shift::Manifest = serde_json::from_str(&text)?;
        for c in cart.scenarios.iter().take(3) {
            let Some(f) = fren.scenarios.iter().find(|f| f.id == c.id) else {
                continue;
            };
            let Some(entry) = manifest.scenarios.iter().find(|e| e.id == c.id) else {
                continue;
            };
            let file = PathBuf::from(&entry.file);
            let kind = FormatArg::Auto.resolve(file.parent().unwrap_or(Path::new(".")))?;
            let read =
                crate::scan::read_options(file.parent().unwrap_or(Path::new(".")), kind, None)?;
            let scenarios = scene::dataset::read_file(&file, kind, &read)?;
            let Some(s) = scenarios.iter().find(|s| s.id == c.id) else {
                continue;
            };
            let focal = s.focal_track();
            let history: Vec<Point2> = (0..s.obs_steps).filter_map(|t| focal.position(t)).collect();
            let truth: Vec<Point2> = (s.obs_steps..s.steps())
                .filter_map(|t| focal.position(t))
                .collect();
            let a: Vec<Vec<Point2>> = c.modes.iter().map(|m| points(m)).collect();
            let b: Vec<Vec<Point2>> = f.modes.iter().map(|m| points(m)).collect();
            let path = dir.join(format!("fig5_{model}_{}.png", c.id));
            report::plot_predictions(s.map.as_deref(), &history, &truth, [&a, &b], &path)?;
            written.push(path);
        }
    }
    // Fig. 6 on a quarter circle of radius 20 m sampled every 3°.
    let arc: Vec<Point2> = (0..=30)
        .map(|k| {
            let a = (3.0 * k as f64).to_radians();
            Point2::new(20.0 * a.cos(), 20.0 * a.sin())
        })
        .collect();
    let path = frenet::ReferencePath::new(&arc)?;
    let fig6 = dir.join("fig6_error_contours.png");
    let max_diff = report::plot_error_contours(&path, path.length_m() / 2.0, 8.0, &fig6)?;
    println!("Fig. 6: largest |Frenét error − Cartesian error| within ±8 m: {max_diff:.3} m");
    written.push(fig6);
    Ok(written)
}

/// Runs every pair, writes Table II, results and figures; returns the rows.
fn experiment(
    bench: &Path,
    out: &Path,
    models: &[ModelArg],
    frames: &[FrameArg],
    config: Option<&TrainConfig>,
    epochs: Option<usize>,
) -> Result<Vec<Row>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut rows = Vec::new();
    for &m in models {
        for &f in frames {
            rows.push(run_pair(bench, out, m, f, config, epochs)?);
        }
    }
    let table = table2_markdown(&rows);
    write_atomic(&out.join("table2.md"), table.as_bytes())?;
    write_atomic(&out.join("table2.csv"), table2_csv(&rows).as_bytes())?;
    let results = serde_json::json!({
        "bench": bench.display().to_string(),
        "train_config": config.cloned().unwrap_or_default(),
        "epochs_override": epochs,
        "normalizer": prep::NormalizerConfig::default(),
        "rows": rows,
    });
    write_atomic(
        &out.join("results.json"),
        serde_json::to_string_pretty(&results)?.as_bytes(),
    )?;
    let model = models
        .iter()
        .find(|m| **m == ModelArg::LstmEd)
        .or(models.first())
        .map_or("nn", |m| model_name(*m));
    let figs = figures(bench, out, model)?;
    println!("{table}");
    println!(
        "figures: {}",
        figs.iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(rows)
}

/// Runs `experiment`.
pub fn run_experiment(args: &ExperimentArgs) -> Result<()> {
    let config = crate::train_cmd::load_train_config(args.config.as_ref())?;
    experiment(
        &args.bench,
        &args.out,
        &args.models,
        &args.frames,
        config.as_ref(),
        args.epochs,
    )?;
    Ok(())
}

/// Demo sizes.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Profile {
    /// 400 scenarios, 2 epochs: seconds; for CI and smoke tests (numbers mean little).
    Tiny,
    /// 8,000 scenarios, 10 epochs: a few minutes on 2 cores.
    Quick,
    /// 40,000 scenarios, 30 epochs.
    Full,
}

/// Arguments of `frenetshift demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "demo")]
    out: PathBuf,
    /// Size of the run.
    #[arg(long, value_enum, default_value_t = Profile::Quick)]
    profile: Profile,
    /// Seed of the synthetic data, the split and training.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Runs the whole pipeline: synthetic benchmark → domain split → Frenét+ /
/// Cartesian / argo-nt normalization → NN+map and LSTM ED+map → Table II and figures.
pub fn run_demo(args: &DemoArgs) -> Result<()> {
    let start = Instant::now();
    let (scenarios, epochs) = match args.profile {
        Profile::Tiny => (400, 2),
        Profile::Quick => (8_000, 10),
        Profile::Full => (40_000, 30),
    };
    let synth_dir = args.out.join("synth");
    if synth_dir.join("synth.json").is_file() {
        println!(
            "[1/4] synthetic benchmark: {} exists, reused",
            synth_dir.display()
        );
    } else {
        println!(
            "[1/4] generating {scenarios} synthetic scenarios -> {}",
            synth_dir.display()
        );
        let config = synth::SynthConfig {
            scenarios,
            seed: args.seed,
            ..synth::SynthConfig::default()
        };
        synth::write_dataset(&synth_dir, &config, true)?;
    }
    let bench = args.out.join("bench");
    if bench.join("manifest.json").is_file() {
        println!("[2/4] domain split: {} exists, reused", bench.display());
    } else {
        println!(
            "[2/4] 21 road features -> PCA -> K-Means (10 domains) -> {}",
            bench.display()
        );
        let (records, failures) =
            crate::split_cmd::collect(&synth_dir.join("data"), FormatArg::Av1, None)?;
        anyhow::ensure!(
            failures.is_empty(),
            "{} synthetic files failed to load",
            failures.len()
        );
        let config = shift::SplitConfig {
            seed: args.seed,
            ..shift::SplitConfig::default()
        };
        let (manifest, _) = crate::split_cmd::write_bench(records, &config, &bench)?;
        print!("{}", manifest.table1_markdown());
    }
    println!("[3/4] training and evaluating NN+map and LSTM ED+map in 3 frames");
    let train = TrainConfig {
        epochs,
        seed: args.seed,
        ..TrainConfig::default()
    };
    let report = args.out.join("report");
    let frames = [FrameArg::Cartesian, FrameArg::Frenet, FrameArg::ArgoNt];
    experiment(
        &bench,
        &report,
        &[ModelArg::Nn, ModelArg::LstmEd],
        &frames,
        Some(&train),
        None,
    )?;
    println!(
        "[4/4] done in {:.0} s: {}/table2.md, {}/results.json, {}/figures/",
        start.elapsed().as_secs_f64(),
        report.display(),
        report.display(),
        report.display()
    );
    Ok(())
}
