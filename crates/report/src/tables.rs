//! The paper's tables as Markdown and CSV: Table I (the shift split) and Table II
//! (seen vs unseen accuracy per model and frame).

use eval::{TableRow, degradation_percent};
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

/// Table II as Markdown: per model and frame, seen and unseen minADE / minFDE / MR
/// at K = 6, with the relative change unseen vs seen in parentheses.
pub fn table2_markdown(rows: &[TableRow]) -> String {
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

/// Table II as CSV, one line per row, 4 decimals.
pub fn table2_csv(rows: &[TableRow]) -> String {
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

/// `table2.md`: Table II, then the selection-bias table when there is one.
pub fn table2_document(rows: &[TableRow]) -> String {
    let mut table = table2_markdown(rows);
    let bias = selection_bias_markdown(rows);
    if !bias.is_empty() {
        table += "\nSeen domains, K = 6: the validation half that chose the checkpoint (val_select) against the half that reports (val_report, the seen columns above).\n\n";
        table += &bias;
    }
    table
}
