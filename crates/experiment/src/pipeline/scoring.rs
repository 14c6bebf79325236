//! Stage 3: the jobs' results → Table II's rows: each seed's shift gap, the
//! seeds averaged, the gap's paired intervals, Frenét+ against each model's own
//! frame, the reference-path diagnostics of the evaluated scenarios, and the
//! route classifier's accuracy of a `frenet-routes` pair.

use std::collections::HashMap;

use eval::TableRow;
use prep::Frame;
use shift::Subset;

use super::jobs::JobResults;
use super::rows::on_fold_b;
use super::spec::{JobKind, Pair, Plan, RunKey, pair_name};
use crate::diagnose::{
    Diagnostics, ScenarioError, ScenarioErrors, SelectionSplit, mean_scenario_errors,
};
use crate::run::{K, SplitPrediction, evaluate_split};
use crate::{Benchmark, ExperimentError, Log, Result};

/// What the scoring stage gives the report.
pub(crate) struct Scores {
    /// Table II: one row per pair (seeds averaged), in table order.
    pub rows: Vec<TableRow>,
    /// Each pair's rows per seed, by pair name (empty with one seed).
    pub per_seed: serde_json::Map<String, serde_json::Value>,
    /// The reference-path diagnostics per domain and road family.
    pub diagnostics: Diagnostics,
    /// Every pair's unseen errors split by whether the future stays on the
    /// Frenét+ path.
    pub splits: Vec<SelectionSplit>,
    /// The route classifier of the first `frenet-routes` pair, on the seen
    /// (`val_report`) and unseen (`test`) scenes; empty without such a pair.
    pub routes: Vec<(String, crate::run::RouteChoice)>,
}

/// Scores the plan's results: rows with their shift gaps and intervals, frame
/// differences and diagnostics.
///
/// # Errors
/// A pair without any run, predictions that cannot be scored, or a
/// benchmark whose scenarios cannot be diagnosed.
pub(crate) fn score<'a>(
    bench: &Benchmark,
    plan: &Plan<'a>,
    results: &JobResults<'a>,
    log: Log<'_>,
) -> Result<Scores> {
    let (mut rows, per_seed) = rows_with_gaps(bench, plan, results)?;
    let errors = scenario_errors(plan, results)?;
    for (row, pair) in rows.iter_mut().zip(&plan.pairs) {
        gap_interval(row, *pair, plan, results, &errors, log);
        row.diff_ci = frame_difference(*pair, &errors, plan.interval_seed)?;
    }
    let (diagnostics, diagnoses) = crate::diagnose::diagnose_bench(bench)?;
    let splits: Vec<SelectionSplit> = plan
        .pairs
        .iter()
        .filter_map(|p| {
            let e = errors.get(p)?;
            Some(crate::diagnose::split_by_selection(
                p.model,
                p.frame.as_str(),
                e,
                &diagnoses,
            ))
        })
        .collect();
    let mut routes = Vec::new();
    if let Some(job) = plan
        .jobs
        .iter()
        .find(|j| j.kind == JobKind::Pair && j.run.pair.frame == Frame::FrenetRoutes)
    {
        let dir = plan.spec.out.join("runs").join(job.name());
        for (side, subset) in [
            ("seen (val_report)", Subset::ValReport),
            ("unseen (test)", Subset::Test),
        ] {
            routes.push((
                side.to_string(),
                crate::run::route_choice(&dir, bench, subset)?,
            ));
        }
    }
    Ok(Scores {
        rows,
        per_seed,
        diagnostics,
        splits,
        routes,
    })
}

/// The shift gap: the seen-only model and its oracle on the same fold-`b`
/// scenarios, per seed; then every pair's seeds averaged into its row. Also
/// each pair's per-seed rows (with two or more seeds).
fn rows_with_gaps(
    bench: &Benchmark,
    plan: &Plan<'_>,
    results: &JobResults<'_>,
) -> Result<(Vec<TableRow>, serde_json::Map<String, serde_json::Value>)> {
    let ids = bench.manifest.fold_b_ids();
    let mut rows = Vec::with_capacity(plan.pairs.len());
    let mut per_seed = serde_json::Map::new();
    for &pair in &plan.pairs {
        let mut runs = Vec::with_capacity(plan.seeds.len());
        for &seed in &plan.seeds {
            let run = RunKey { pair, seed };
            let Some(result) = results.pairs.get(&run) else {
                continue;
            };
            let mut row = result.row.clone();
            if plan.folds {
                row.unseen_b = evaluate_split(&on_fold_b(&result.unseen, &ids))?.all(K);
            }
            row.oracle_b = results.oracles.get(&run).map(|o| o.summary);
            row.shift_gap_pct = row
                .unseen_b
                .as_ref()
                .zip(row.oracle_b.as_ref())
                .map(|(a, b)| eval::shift_gap_percent(a, b));
            runs.push(row);
        }
        let named: Vec<u64> = plan.seeds.iter().flatten().copied().collect();
        let name = pair_name(pair.model, pair.frame);
        let row = eval::mean_row(&runs, &named)
            .ok_or_else(|| ExperimentError::Data(format!("{name}: no run")))?;
        if plan.seeds.len() > 1 {
            per_seed.insert(name, serde_json::to_value(&runs).unwrap_or_default());
        }
        rows.push(row);
    }
    Ok((rows, per_seed))
}

/// Each pair's per-scenario unseen errors, averaged over its seeds.
fn scenario_errors<'a>(
    plan: &Plan<'a>,
    results: &JobResults<'a>,
) -> Result<HashMap<Pair<'a>, ScenarioErrors>> {
    let mut errors = HashMap::new();
    for &pair in &plan.pairs {
        // Every seed's run, read in place (no copy of the predictions).
        let runs: Option<Vec<&SplitPrediction>> = plan
            .seeds
            .iter()
            .map(|&seed| Some(&results.pairs.get(&RunKey { pair, seed })?.unseen))
            .collect();
        if let Some(runs) = runs {
            errors.insert(pair, mean_scenario_errors(&runs, K)?);
        }
    }
    Ok(errors)
}

/// The shift gap's intervals: each fold-`b` scenario's seen-only errors against
/// its oracle's, both averaged over the seeds. Kept only when they give the
/// row's own gap on as many scenarios (every seed's oracle errors known, the
/// same fold `b` on both sides); otherwise said, and left out.
fn gap_interval(
    row: &mut TableRow,
    pair: Pair<'_>,
    plan: &Plan<'_>,
    results: &JobResults<'_>,
    errors: &HashMap<Pair<'_>, ScenarioErrors>,
    log: Log<'_>,
) {
    let (Some(gap), Some(count)) = (row.shift_gap_pct, row.oracle_b.map(|o| o.count)) else {
        return;
    };
    let oracle_runs: Vec<ScenarioErrors> = plan
        .seeds
        .iter()
        .filter_map(|&seed| Some(results.oracles.get(&RunKey { pair, seed })?.errors.clone()))
        .collect();
    let Some(seen_only) = errors.get(&pair) else {
        return;
    };
    let paired: Vec<(ScenarioError, ScenarioError)> = crate::diagnose::mean_errors(&oracle_runs)
        .into_iter()
        .filter_map(|(id, o)| Some((*seen_only.get(&id)?, o)))
        .collect();
    let ci = |metric: fn(&ScenarioError) -> f64, row_gap: f64| {
        let v: Vec<(f64, f64)> = paired.iter().map(|(a, o)| (metric(a), metric(o))).collect();
        let ci = eval::bootstrap_gap_ci(&v, eval::BOOTSTRAP_RESAMPLES, plan.interval_seed)?;
        let agrees = (ci.gap_pct - row_gap).abs() <= 1e-6 * row_gap.abs().max(1.0);
        agrees.then_some(eval::GapCi {
            gap_pct: row_gap,
            ..ci
        })
    };
    let complete = oracle_runs.len() == plan.seeds.len()
        && paired.len() == count
        && row.unseen_b.is_some_and(|b| b.count == count);
    let (ade, fde) = (
        |e: &ScenarioError| e.min_ade_m,
        |e: &ScenarioError| e.min_fde_m,
    );
    match (complete, ci(ade, gap.min_ade), ci(fde, gap.min_fde)) {
        (true, Some(min_ade), Some(min_fde)) => {
            row.shift_gap_ci = Some(eval::ShiftGapCi { min_ade, min_fde });
        }
        _ => log(&format!(
            "{}: no interval for its shift gap: {} of {} seeds' oracle errors, {} paired fold-b scenarios of {count}",
            pair_name(pair.model, pair.frame),
            oracle_runs.len(),
            plan.seeds.len(),
            paired.len()
        )),
    }
}

/// Frenét+ against the model's original frame, and Frenét+ routes against
/// Frenét+, on the same unseen scenarios: each scenario's (minADE, minFDE) at
/// K = 6, averaged over its runs; the mean differences with paired bootstrap
/// 95% intervals. `None` for other frames, for a model whose own frame is
/// Frenét+, or without both pairs' errors.
///
/// # Errors
/// The model is not registered.
fn frame_difference(
    pair: Pair<'_>,
    errors: &HashMap<Pair<'_>, ScenarioErrors>,
    seed: u64,
) -> Result<Option<eval::FrameDiff>> {
    let original = match pair.frame {
        Frame::Frenet => models::find(pair.model)?.original_frame,
        Frame::FrenetRoutes => Frame::Frenet,
        _ => return Ok(None),
    };
    if original == pair.frame {
        return Ok(None);
    }
    let against = Pair {
        frame: original,
        ..pair
    };
    let (Some(ma), Some(mb)) = (errors.get(&pair), errors.get(&against)) else {
        return Ok(None);
    };
    let pairs: Vec<(ScenarioError, ScenarioError)> = ma
        .iter()
        .filter_map(|(id, x)| Some((*x, *mb.get(id)?)))
        .collect();
    let diffs = |f: fn(&ScenarioError) -> f64| -> Vec<f64> {
        pairs.iter().map(|(x, y)| f(x) - f(y)).collect()
    };
    let ci = |d: Vec<f64>| eval::bootstrap_mean_ci(&d, eval::BOOTSTRAP_RESAMPLES, seed);
    Ok(
        match (ci(diffs(|m| m.min_ade_m)), ci(diffs(|m| m.min_fde_m))) {
            (Some(min_ade), Some(min_fde)) => Some(eval::FrameDiff {
                against: original.as_str().to_string(),
                min_ade,
                min_fde,
            }),
            _ => None,
        },
    )
}
