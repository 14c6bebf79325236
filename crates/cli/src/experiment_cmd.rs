//! `frenetshift experiment` (every model × frame pair → Table II, results,
//! figures) and `frenetshift demo` (the whole pipeline on the synthetic benchmark).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use experiment::demo::{DEMO_MODELS, DemoSpec, Profile, run_demo};
use experiment::pipeline::{ExperimentOutcome, ExperimentSpec, run_experiment};

use experiment::run::load_train_config;
use prep::Frame;

/// Arguments of `frenetshift experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Shift benchmark folder (from `frenetshift split`).
    #[arg(long)]
    bench: PathBuf,
    /// Models, comma separated (`frenetshift models` lists them).
    #[arg(long, value_delimiter = ',', default_value = "nn,lstm-ed")]
    models: Vec<String>,
    /// Frames, comma separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "cartesian,frenet,argo-nt"
    )]
    frames: Vec<Frame>,
    /// Training config (JSON) for the trained models.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override the number of epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// Report folder: `table2.md`, `table2.csv`, `results.json`, `figures/`, `runs/`.
    #[arg(long)]
    out: PathBuf,
    /// Rebuild pairs whose run folder was made by another config (default: refuse).
    #[arg(long)]
    overwrite: bool,
    /// Models (comma separated, or `all`) that also train an oracle in every
    /// frame: fold `a` of the unseen domains replaces as many seen training
    /// scenarios; both are scored on fold `b` for the shift gap.
    #[arg(long, value_delimiter = ',')]
    oracle: Vec<String>,
    /// Training seeds, comma separated: with two or more every run is repeated
    /// per seed and Table II shows mean ± std (one seed replaces the config's).
    #[arg(long, value_delimiter = ',')]
    seeds: Vec<u64>,
}

fn print_outcome(outcome: &ExperimentOutcome) -> Result<()> {
    outln!(
        "Fig. 6: largest |Frenét error − Cartesian error| within ±8 m: {:.3} m",
        outcome.fig6_max_difference_m
    );
    out!("{}", report::tables::table2_document(&outcome.rows));
    let dir = outcome.page.with_file_name("figures");
    outln!("{} figures in {}", outcome.figures.len(), dir.display());
    Ok(())
}

/// Progress lines; a closed stdout drops them (the final output reports it).
fn log(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stdout().lock(), "{}", crate::printable(line));
}

/// A usage error when `list` (the values of `flag`) names one twice: two jobs
/// would write the same run folder.
fn no_repeats<T: std::fmt::Display>(flag: &str, list: &[T]) -> Result<()> {
    let names: Vec<String> = list.iter().map(ToString::to_string).collect();
    match names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        Some((_, n)) => Err(crate::usage(format!("{flag}: {n} is repeated"))),
        None => Ok(()),
    }
}

/// The models of `--oracle` (`all`: every one of `models`): a usage error for
/// one not in `models` (named `what` in the message) or named twice.
fn oracle_models(oracle: &[String], models: &[String], what: &str) -> Result<Vec<String>> {
    if oracle.iter().any(|o| o == "all") {
        return Ok(models.to_vec());
    }
    no_repeats("--oracle", oracle)?;
    for o in oracle {
        if !models.contains(o) {
            return Err(crate::usage(format!(
                "--oracle {o}: not one of {what} ({})",
                models.join(",")
            )));
        }
    }
    Ok(oracle.to_vec())
}

/// Runs `experiment`.
pub fn run(args: &ExperimentArgs) -> Result<()> {
    no_repeats("--models", &args.models)?;
    no_repeats("--seeds", &args.seeds)?;
    let frames = args.frames.clone();
    no_repeats(
        "--frames",
        &frames.iter().map(|f| f.as_str()).collect::<Vec<_>>(),
    )?;
    let spec = ExperimentSpec {
        bench: args.bench.clone(),
        out: args.out.clone(),
        models: args.models.clone(),
        frames,
        config: {
            let mut c = load_train_config(args.config.as_deref(), args.epochs)?;
            if let ([seed], Some(o)) = (args.seeds.as_slice(), c.as_object_mut()) {
                o.insert("seed".into(), (*seed).into());
            }
            c
        },
        seeds: args.seeds.clone(),
        overwrite: args.overwrite,
        oracle: oracle_models(&args.oracle, &args.models, "--models")?,
        about: vec![(
            "command".to_string(),
            std::env::args().collect::<Vec<_>>().join(" "),
        )],
    };
    let outcome = run_experiment(&spec, &log)?;
    print_outcome(&outcome)?;
    outln!("open the report: {}", outcome.page.display());
    Ok(())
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
    /// Rebuild steps whose folder was made by another profile or seed (default: refuse).
    #[arg(long)]
    overwrite: bool,
    /// Generate the synthetic benchmark without tracking noise, irregular timing,
    /// broken tracks and other road users (the benchmark before they were added).
    #[arg(long)]
    clean: bool,
    /// Models (comma separated, or `all`) that also train an oracle for the shift
    /// gap, beside the profile's (quick: nn,lstm-ed; full: every model; `all` adds
    /// about 45 min on 2 cores to the quick profile, docs/performance.md). A re-run
    /// into the same `--out` trains only the oracles that are missing.
    #[arg(long, value_delimiter = ',')]
    oracle: Vec<String>,
}

/// Runs `demo`: synthetic benchmark → domain split → every demo model in every
/// frame → Table II, figures and the report page.
pub fn run_demo_cmd(args: &DemoArgs) -> Result<()> {
    let start = Instant::now();
    let demo = DemoSpec {
        out: args.out.clone(),
        profile: args.profile,
        seed: args.seed,
        overwrite: args.overwrite,
        clean: args.clean,
        extra_oracles: oracle_models(
            &args.oracle,
            &DEMO_MODELS.map(String::from),
            "the demo's models",
        )?,
    };
    let outcome = run_demo(&demo, &log)?;
    print_outcome(&outcome)?;
    outln!(
        "[4/4] done in {:.0} s; open the report: {}",
        start.elapsed().as_secs_f64(),
        outcome.page.display()
    );
    Ok(())
}

/// Arguments of `frenetshift diagnose`.
#[derive(Debug, Args)]
pub struct DiagnoseArgs {
    /// Shift benchmark folder (from `frenetshift split`).
    #[arg(long)]
    bench: PathBuf,
    /// Print one JSON object instead of the Markdown tables.
    #[arg(long)]
    json: bool,
}

/// Runs `diagnose`: the reference-path diagnostics of a benchmark's evaluated
/// scenarios (seen `val_report`, unseen `test`), per domain and road family.
pub fn run_diagnose(args: &DiagnoseArgs) -> Result<()> {
    let bench = experiment::Benchmark::open(&args.bench)?;
    let (d, _) = experiment::diagnose::diagnose_bench(&bench)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&d)?);
    } else {
        outln!(
            "{}",
            experiment::diagnose::diagnostics_markdown(&d, &[], &[])
        );
    }
    Ok(())
}
