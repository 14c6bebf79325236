//! Stage 5: what the report folder holds besides its figures: Table II
//! (`table2.md`, `table2.csv`), `results.json`, `diagnostics.md`, and the page
//! `index.html` that shows them all.

use std::path::PathBuf;
use std::time::Instant;

use super::figures::Figures;
use super::scoring::Scores;
use super::spec::Plan;
use crate::{Benchmark, Result, write_file, write_json};

/// Writes `diagnostics.md`, `table2.md`, `table2.csv` and `results.json`.
///
/// # Errors
/// A file cannot be written.
pub(crate) fn write_tables(plan: &Plan<'_>, scores: &Scores) -> Result<()> {
    let spec = plan.spec;
    write_file(
        &spec.out.join("diagnostics.md"),
        crate::diagnose::diagnostics_markdown(&scores.diagnostics, &scores.splits, &scores.routes)
            .as_bytes(),
    )?;
    let table = report::tables::table2_document(&scores.rows);
    write_file(&spec.out.join("table2.md"), table.as_bytes())?;
    write_file(
        &spec.out.join("table2.csv"),
        report::tables::table2_csv(&scores.rows).as_bytes(),
    )?;
    let mut results = serde_json::json!({
        "bench": spec.bench.display().to_string(),
        "train_config": spec.config,
        "normalizer": prep::NormalizerConfig::default(),
        "rows": scores.rows,
        "diagnostics": scores.diagnostics,
        "selection_split": scores.splits,
        "route_choice": scores.routes,
    });
    if !scores.per_seed.is_empty()
        && let Some(o) = results.as_object_mut()
    {
        o.insert("seeds".into(), serde_json::json!(spec.seeds));
        o.insert(
            "per_seed".into(),
            serde_json::Value::Object(scores.per_seed.clone()),
        );
    }
    write_json(&spec.out.join("results.json"), &results)
}

/// How long an experiment took: this invocation, and the training epochs of
/// all its runs, those of earlier invocations included.
pub(crate) struct Timing {
    /// Wall time of this invocation, seconds.
    wall_s: f64,
    /// Pairs (model × frame × seed) trained in this invocation.
    trained_now: usize,
    /// Pairs in all.
    pairs: usize,
    /// Seconds of every recorded training epoch, summed over runs (pairs and
    /// oracles; each trains on one core).
    epochs_s: f64,
    /// Runs with recorded epochs (NN+map has none).
    timed_runs: usize,
    /// Runs in all (pairs and oracles).
    runs: usize,
}

impl Timing {
    /// The plan's timing since `started`, with `trained_now` pairs trained in
    /// this invocation; the epochs are read from every run's history.
    pub fn of(plan: &Plan<'_>, started: Instant, trained_now: usize) -> Timing {
        let histories: Vec<Vec<models::train::EpochMetrics>> = plan
            .jobs
            .iter()
            .map(|j| models::train::read_history(&plan.spec.out.join("runs").join(j.name())))
            .collect();
        Timing {
            wall_s: started.elapsed().as_secs_f64(),
            trained_now,
            pairs: plan.pair_runs(),
            epochs_s: histories.iter().flatten().map(|e| e.seconds).sum(),
            timed_runs: histories.iter().filter(|h| !h.is_empty()).count(),
            runs: plan.jobs.len(),
        }
    }

    /// The page's "wall time" line.
    fn line(&self) -> String {
        let Timing {
            wall_s,
            trained_now,
            pairs,
            epochs_s,
            timed_runs,
            runs,
        } = self;
        let mut line = format!(
            "{wall_s:.0} s for this invocation ({trained_now} of {pairs} pairs (model × frame × seed) trained now, the rest resumed)"
        );
        if *timed_runs > 0 {
            line.push_str(&format!(
                "; training: {:.2} h summed over the epochs of {timed_runs} of {runs} runs (pairs and oracles, one core each, all invocations)",
                epochs_s / 3600.0
            ));
        }
        line
    }
}

/// Writes `out/index.html`: what was run (the spec's lines, then models,
/// frames, config, machine and wall time), the tables, the diagnostics and the
/// figures.
///
/// # Errors
/// The page cannot be written.
pub(crate) fn write_page(
    plan: &Plan<'_>,
    bench: &Benchmark,
    scores: &Scores,
    figures: &Figures,
    timing: &Timing,
) -> Result<PathBuf> {
    let spec = plan.spec;
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    let mut about = spec.about.clone();
    about.extend([
        ("benchmark".to_string(), spec.bench.display().to_string()),
        ("models".to_string(), spec.models.join(", ")),
        (
            "frames".to_string(),
            spec.frames
                .iter()
                .map(|f| f.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        ),
        ("training config".to_string(), spec.config.to_string()),
        (
            "machine".to_string(),
            format!(
                "{} {}, {cores} cores, frenetshift {}",
                std::env::consts::OS,
                std::env::consts::ARCH,
                env!("CARGO_PKG_VERSION")
            ),
        ),
        ("wall time".to_string(), timing.line()),
    ]);
    let files = [
        ("table2.md", "Table II, Markdown"),
        ("table2.csv", "Table II, CSV"),
        (
            "diagnostics.md",
            "reference-path diagnostics per domain and road family",
        ),
        (
            "results.json",
            "every row with per-domain and K = 1 figures",
        ),
    ]
    .map(|(p, w)| (p.to_string(), w.to_string()));
    let sections =
        crate::diagnose::page_sections(&scores.diagnostics, &scores.splits, &scores.routes);
    let html = report::html::index_html(&report::html::Page {
        title: "frenetshift report: seen vs unseen road layouts",
        run: &about,
        manifest: Some(&bench.manifest),
        rows: &scores.rows,
        figures: &figures.page,
        files: &files,
        sections: &sections,
    });
    let page = spec.out.join("index.html");
    write_file(&page, html.as_bytes())?;
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_time_line_sums_the_runs_epochs() {
        let timing = Timing {
            wall_s: 3.2,
            trained_now: 0,
            pairs: 15,
            epochs_s: 9000.0,
            timed_runs: 12,
            runs: 18,
        };
        assert_eq!(
            timing.line(),
            "3 s for this invocation (0 of 15 pairs (model × frame × seed) trained now, the rest resumed); training: 2.50 h summed over the epochs of 12 of 18 runs (pairs and oracles, one core each, all invocations)"
        );
        let untimed = Timing {
            timed_runs: 0,
            runs: 3,
            epochs_s: 0.0,
            ..timing
        };
        assert!(!untimed.line().contains("training"), "{}", untimed.line());
    }
}
