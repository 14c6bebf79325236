//! Rows and the predictions they are scored from, shared by the jobs (which
//! make and check rows) and the scoring stage (which adds the shift gap).

use std::collections::HashSet;

use eval::{Summary, TableRow};
use prep::Frame;

use super::spec::pair_name;
use crate::run::{K, SplitMetrics, SplitPrediction};
use crate::{ExperimentError, Result};

/// A pair's Table II row (one seed, no shift gap) from its metrics on the seen
/// report split, the seen selection split and the unseen split.
///
/// # Errors
/// A split without metrics at K = 6 or K = 1.
pub(crate) fn table_row(
    model: &str,
    frame: Frame,
    seen: &SplitMetrics,
    seen_select: &SplitMetrics,
    unseen: &SplitMetrics,
) -> Result<TableRow> {
    let missing = || ExperimentError::Data(format!("{}: no metrics", pair_name(model, frame)));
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
    Ok(TableRow {
        model: model.to_string(),
        frame: frame.as_str().to_string(),
        k: K,
        seen: seen.all(K).ok_or_else(missing)?,
        seen_select: seen_select.all(K),
        unseen: unseen.all(K).ok_or_else(missing)?,
        seen_k1: seen.all(1).ok_or_else(missing)?,
        unseen_k1: unseen.all(1).ok_or_else(missing)?,
        per_domain,
        modes_produced: unseen.modes_produced.clone(),
        unseen_b: None,
        oracle_b: None,
        shift_gap_pct: None,
        shift_gap_ci: None,
        diff_ci: None,
        seeds: Vec::new(),
        std: None,
    })
}

/// The predictions of `p` on the fold-`b` scenarios only.
pub(crate) fn on_fold_b(p: &SplitPrediction, ids: &HashSet<&str>) -> SplitPrediction {
    SplitPrediction {
        scenarios: p
            .scenarios
            .iter()
            .filter(|s| ids.contains(s.id.as_str()))
            .cloned()
            .collect(),
        ..p.clone()
    }
}

/// Whether two summaries of the same scenarios agree (to 1e-9, relative).
pub(crate) fn same_summary(a: &Summary, b: &Summary) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0);
    a.count == b.count
        && close(a.min_ade, b.min_ade)
        && close(a.min_fde, b.min_fde)
        && close(a.mr, b.mr)
}
