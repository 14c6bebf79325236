//! Every model × frame pair → Table II, `results.json`, figures and the report
//! page, in one-way stages (each reads only what the stages before it made):
//!
//! 1. [`spec`]: the [`ExperimentSpec`] checked into a plan (pairs, seeds, jobs,
//!    every config resolved once);
//! 2. `jobs`: pair and oracle jobs on worker threads, each resumed when its
//!    seal verifies (`rows`: a pair's Table II row and the fold-`b` subset of
//!    its predictions, shared with scoring);
//! 3. `scoring`: rows, shift gaps and their intervals, frame differences,
//!    reference-path diagnostics;
//! 4. `figures`: the report's figures;
//! 5. `page`: Table II, `results.json`, `diagnostics.md` and `index.html`.
//!
//! The demo ([`crate::demo`]) builds a benchmark and hands it to
//! [`run_experiment`].

mod figures;
mod jobs;
mod page;
mod rows;
mod scoring;
pub mod spec;

use std::path::PathBuf;
use std::time::Instant;

use eval::TableRow;

pub use jobs::{MAX_PAIR_WORKERS, pair_workers};
pub use spec::{ExperimentSpec, model_config, pair_name, run_name};

use crate::{Benchmark, Log, Result, create_dir};

/// What [`run_experiment`] produced.
#[derive(Clone, Debug)]
pub struct ExperimentOutcome {
    /// Table II, one row per (model, frame).
    pub rows: Vec<TableRow>,
    /// The figures written.
    pub figures: Vec<PathBuf>,
    /// The report page, `out/index.html`.
    pub page: PathBuf,
    /// Fig. 6: the largest |Frenét error − Cartesian error| on its grid, metres.
    pub fig6_max_difference_m: f64,
}

/// Runs every (model, frame) pair (resuming finished ones), writes Table II
/// (`table2.md`, `table2.csv`), `results.json`, `diagnostics.md`, the figures
/// and `index.html`.
///
/// # Errors
/// An unknown model or a config it rejects (usage), a benchmark whose inputs
/// changed, or any step's failure.
pub fn run_experiment(spec: &ExperimentSpec, log: Log<'_>) -> Result<ExperimentOutcome> {
    // Models and configs are checked before the benchmark is opened.
    let plan = spec::Plan::new(spec)?;
    let started = Instant::now();
    let bench = Benchmark::open(&spec.bench)?;
    log(&format!(
        "inputs: {} scenario files ({:.1} MB) as the split pinned them (SHA-256, {:.2} s)",
        bench.inputs.files,
        bench.inputs.bytes as f64 / 1e6,
        bench.inputs_check_s
    ));
    let plan = plan.schedule(bench.manifest.has_folds(), log);
    create_dir(&spec.out)?;
    let results = jobs::run(&bench, &plan, log)?;
    let scores = scoring::score(&bench, &plan, &results, log)?;
    page::write_tables(&plan, &scores)?;
    let figures = figures::draw(&bench, &plan, &results, &scores.rows)?;
    let timing = page::Timing::of(&plan, started, results.trained_now());
    let page = page::write_page(&plan, &bench, &scores, &figures, &timing)?;
    Ok(ExperimentOutcome {
        rows: scores.rows,
        figures: figures.paths,
        page,
        fig6_max_difference_m: figures.fig6_max_difference_m,
    })
}
