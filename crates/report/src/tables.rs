//! The paper's tables as Markdown and CSV: Table I (the shift split) and Table II
//! (seen vs unseen accuracy per model and frame).

use eval::{GapCi, ShiftGap, Summary, TableRow, degradation_percent};
use shift::Manifest;

/// Table I as Markdown: subsets with their domains, then scenarios per domain.
pub fn table1_markdown(manifest: &Manifest) -> String {
    let mut s = String::from("| subset | domains | scenarios | share |\n|---|---|---|---|\n");
    for (subset, ids, n, share) in manifest.table1() {
        let ids: Vec<String> = ids.iter().map(usize::to_string).collect();
        s += &format!(
            "| {} | {} | {n} | {share:.1}% |\n",
            subset.as_str(),
            ids.join(", ")
        );
    }
    s += "\n| domain | scenarios | share | subset |\n|---|---|---|---|\n";
    let total = manifest.scenarios.len().max(1) as f64;
    for (d, n) in manifest.domain_counts() {
        let subset = if manifest.config.unseen.contains(&d) {
            "unseen (test)"
        } else {
            "seen (train/val)"
        };
        s += &format!(
            "| {} | {n} | {:.1}% | {subset} |\n",
            manifest.domain_label(d),
            100.0 * n as f64 / total
        );
    }
    s
}

/// Table I as CSV (`subset,domains,scenarios,share_percent`).
pub fn table1_csv(manifest: &Manifest) -> String {
    let mut s = String::from("subset,domains,scenarios,share_percent\n");
    for (subset, ids, n, share) in manifest.table1() {
        let ids: Vec<String> = ids.iter().map(usize::to_string).collect();
        s += &format!("{},{},{n},{share:.3}\n", subset.as_str(), ids.join(" "));
    }
    s
}

/// A figure with its standard deviation over seeds, when there is one.
fn with_std(v: f64, std: Option<f64>) -> String {
    match std {
        Some(s) => format!("{v:.3} ± {s:.3}"),
        None => format!("{v:.3}"),
    }
}

/// Table II as Markdown: per model and frame, seen and unseen minADE / minFDE / MR
/// at K = 6 (mean ± std over seeds when there are several), with the relative
/// change unseen vs seen in parentheses and the shift gap.
pub fn table2_markdown(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "| model | frame | modes | seen minADE | seen minFDE | seen MR | unseen minADE | unseen minFDE | unseen MR | shift gap minADE | shift gap minFDE |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let modes: Vec<String> = r.modes_produced.keys().map(usize::to_string).collect();
        let (ss, us) = (r.std.map(|x| x.seen), r.std.map(|x| x.unseen));
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} ({}) | {} ({}) | {} ({}) | {} | {} |\n",
            r.model,
            r.frame,
            modes.join("/"),
            with_std(r.seen.min_ade, ss.map(|x| x.min_ade)),
            with_std(r.seen.min_fde, ss.map(|x| x.min_fde)),
            with_std(r.seen.mr, ss.map(|x| x.mr)),
            with_std(r.unseen.min_ade, us.map(|x| x.min_ade)),
            pct(degradation_percent(r.seen.min_ade, r.unseen.min_ade)),
            with_std(r.unseen.min_fde, us.map(|x| x.min_fde)),
            pct(degradation_percent(r.seen.min_fde, r.unseen.min_fde)),
            with_std(r.unseen.mr, us.map(|x| x.mr)),
            pct(degradation_percent(r.seen.mr, r.unseen.mr)),
            pct(r.shift_gap_pct.map(|g| g.min_ade)),
            pct(r.shift_gap_pct.map(|g| g.min_fde)),
        );
    }
    if let Some(seeds) = rows.iter().find(|r| r.seeds.len() > 1).map(|r| &r.seeds) {
        let list: Vec<String> = seeds.iter().map(u64::to_string).collect();
        s += &format!("\nMean ± sample std over seeds {}.\n", list.join(", "));
    }
    s
}

/// Table II as CSV, one line per row, 4 decimals.
pub fn table2_csv(rows: &[TableRow]) -> String {
    let mut s = String::from(
        "model,frame,k,seen_min_ade,seen_min_fde,seen_mr,unseen_min_ade,unseen_min_fde,unseen_mr,min_ade_change_pct,min_fde_change_pct,mr_change_pct,unseen_b_min_ade,unseen_b_min_fde,unseen_b_mr,oracle_b_min_ade,oracle_b_min_fde,oracle_b_mr,shift_gap_min_ade_pct,shift_gap_min_fde_pct,shift_gap_mr_pct,shift_gap_min_ade_lo_pct,shift_gap_min_ade_hi_pct,shift_gap_min_fde_lo_pct,shift_gap_min_fde_hi_pct\n",
    );
    for r in rows {
        let f4 = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.4}"));
        let f2 = |v: Option<f64>| v.map_or_else(String::new, |v| format!("{v:.2}"));
        let (a, b, g) = (r.unseen_b.as_ref(), r.oracle_b.as_ref(), r.shift_gap_pct);
        let ci = r.shift_gap_ci;
        s += &format!(
            "{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.model,
            r.frame,
            r.k,
            r.seen.min_ade,
            r.seen.min_fde,
            r.seen.mr,
            r.unseen.min_ade,
            r.unseen.min_fde,
            r.unseen.mr,
            f2(degradation_percent(r.seen.min_ade, r.unseen.min_ade)),
            f2(degradation_percent(r.seen.min_fde, r.unseen.min_fde)),
            f2(degradation_percent(r.seen.mr, r.unseen.mr)),
            f4(a.map(|x| x.min_ade)),
            f4(a.map(|x| x.min_fde)),
            f4(a.map(|x| x.mr)),
            f4(b.map(|x| x.min_ade)),
            f4(b.map(|x| x.min_fde)),
            f4(b.map(|x| x.mr)),
            f2(g.map(|x| x.min_ade)),
            f2(g.map(|x| x.min_fde)),
            f2(g.and_then(|x| x.mr)),
            f2(ci.map(|c| c.min_ade.lo_pct)),
            f2(ci.map(|c| c.min_ade.hi_pct)),
            f2(ci.map(|c| c.min_fde.lo_pct)),
            f2(ci.map(|c| c.min_fde.hi_pct)),
        );
    }
    s
}

/// The selection bias of the seen columns: K = 6 minADE / minFDE on the
/// validation half that chose the checkpoint (`val_select`) against the half that
/// did not (`val_report`, Table II's seen columns). Empty when no row has both.
pub fn selection_bias_markdown(rows: &[TableRow]) -> String {
    let mut s = String::new();
    for r in rows {
        let Some(sel) = &r.seen_select else {
            continue;
        };
        if s.is_empty() {
            s += "| model | frame | val_select minADE | val_report minADE | val_select minFDE | val_report minFDE |\n|---|---|---|---|---|---|\n";
        }
        s += &format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            r.model, r.frame, sel.min_ade, r.seen.min_ade, sel.min_fde, r.seen.min_fde
        );
    }
    s
}

/// The rows that have a shift gap, with it.
pub fn gap_rows(rows: &[TableRow]) -> Vec<(&TableRow, &Summary, &Summary, ShiftGap)> {
    rows.iter()
        .filter_map(|r| {
            Some((
                r,
                r.unseen_b.as_ref()?,
                r.oracle_b.as_ref()?,
                r.shift_gap_pct?,
            ))
        })
        .collect()
}

fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{v:+.1}%"))
}

/// A gap in percent, with its 95% interval when there is one:
/// `+7.1% [+4.0, +10.2]`.
pub fn gap_with_ci(gap_pct: f64, ci: Option<GapCi>) -> String {
    match ci {
        Some(c) => format!("{gap_pct:+.1}% [{:+.1}, {:+.1}]", c.lo_pct, c.hi_pct),
        None => pct(Some(gap_pct)),
    }
}

/// The shift gap as Markdown: the seen-only model and its oracle on fold `b`
/// of the unseen domains, K = 6. Empty when no row has one.
pub fn shift_gap_markdown(rows: &[TableRow]) -> String {
    let gaps = gap_rows(rows);
    if gaps.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "| model | frame | fold-b scenarios | seen-only minADE | oracle minADE | gap | seen-only minFDE | oracle minFDE | gap | seen-only MR | oracle MR | gap |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (r, a, b, g) in gaps {
        let ci = r.shift_gap_ci;
        s += &format!(
            "| {} | {} | {} | {:.3} | {:.3} | {} | {:.3} | {:.3} | {} | {:.3} | {:.3} | {} |\n",
            r.model,
            r.frame,
            a.count,
            a.min_ade,
            b.min_ade,
            gap_with_ci(g.min_ade, ci.map(|c| c.min_ade)),
            a.min_fde,
            b.min_fde,
            gap_with_ci(g.min_fde, ci.map(|c| c.min_fde)),
            a.mr,
            b.mr,
            pct(g.mr)
        );
    }
    s
}

/// Frenét+ against each model's original frame on the same unseen scenarios:
/// mean differences with paired bootstrap 95% intervals. Empty without any.
pub fn frame_diff_markdown(rows: &[TableRow]) -> String {
    let mut s = String::new();
    for r in rows {
        let Some(d) = &r.diff_ci else { continue };
        if s.is_empty() {
            s += "| model | frame | against | scenarios | Δ minADE [95% CI] | Δ minFDE [95% CI] |\n|---|---|---|---|---|---|\n";
        }
        s += &format!(
            "| {} | {} | {} | {} | {:+.3} [{:+.3}, {:+.3}] | {:+.3} [{:+.3}, {:+.3}] |\n",
            r.model,
            r.frame,
            d.against,
            d.min_ade.count,
            d.min_ade.mean,
            d.min_ade.lo,
            d.min_ade.hi,
            d.min_fde.mean,
            d.min_fde.lo,
            d.min_fde.hi
        );
    }
    s
}

/// `table2.md`: Table II, then the shift gap and the selection-bias table when
/// there are any.
pub fn table2_document(rows: &[TableRow]) -> String {
    let mut table = table2_markdown(rows);
    let diff = frame_diff_markdown(rows);
    if !diff.is_empty() {
        table += "\nEach frame against the one in `against` on the same unseen scenarios (Frenét+ against the model's original frame, Frenét+ routes against Frenét+; K = 6, metres, negative = the row's frame better), paired bootstrap over scenarios.\n\n";
        table += &diff;
    }
    let gap = shift_gap_markdown(rows);
    if !gap.is_empty() {
        table += "\nShift gap, K = 6: each model trained on the seen domains only against its oracle (the same training-set size with fold a of the unseen domains in it), both on fold b of the unseen domains; gap = seen-only / oracle − 1";
        if rows.iter().any(|r| r.shift_gap_ci.is_some()) {
            table += ", in brackets its paired bootstrap 95% interval over the fold-b scenarios (it leaves out training noise: compare seeds for that)";
        }
        table += ".\n\n";
        table += &gap;
    }
    let bias = selection_bias_markdown(rows);
    if !bias.is_empty() {
        table += "\nSeen domains, K = 6: the validation half that chose the checkpoint (val_select) against the half that reports (val_report, the seen columns above).\n\n";
        table += &bias;
    }
    table
}
