//! `index.html`: one static page for a report folder — what was run, Table I,
//! Table II (with the per-domain breakdown and the selection bias), and every
//! figure with a caption. No script, no network: every link is relative to the
//! page, so the folder can be zipped and sent.

use std::fmt::Write as _;

use eval::{TableRow, degradation_percent};
use shift::Manifest;

/// A figure on the page.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// Path of the PNG relative to the page (forward slashes).
    pub path: String,
    /// One-line caption.
    pub caption: String,
    /// Full page width (charts); otherwise two figures share a row (maps).
    pub wide: bool,
}

/// What the page shows.
#[derive(Clone, Debug, Default)]
pub struct Page<'a> {
    /// Heading and `<title>`.
    pub title: &'a str,
    /// "What was run": (what, value) lines, e.g. command, seed, machine, wall time.
    pub run: &'a [(String, String)],
    /// The benchmark's manifest, for Table I.
    pub manifest: Option<&'a Manifest>,
    /// Table II.
    pub rows: &'a [TableRow],
    /// Figures, in page order.
    pub figures: &'a [Figure],
    /// Other files to link, (relative path, description).
    pub files: &'a [(String, String)],
    /// More tables, after the shift gap.
    pub sections: &'a [Section],
}

/// A plain table on the page: a heading, a header row, rows of cells (text,
/// escaped when drawn) and a note under it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Section {
    /// The heading.
    pub title: String,
    /// Column names.
    pub header: Vec<String>,
    /// Rows of cells, as many as the header.
    pub rows: Vec<Vec<String>>,
    /// The note under the table.
    pub note: String,
    /// Leading columns that hold text (left-aligned); the rest are numbers.
    pub text_columns: usize,
}

fn section(s: &mut String, sec: &Section) {
    let _ = writeln!(s, "<h2>{}</h2>\n<table><tr>", escape(&sec.title));
    for h in &sec.header {
        let _ = write!(s, "<th>{}</th>", escape(h));
    }
    s.push_str("</tr>\n");
    for row in &sec.rows {
        s.push_str("<tr>");
        for (i, c) in row.iter().enumerate() {
            let align = if i < sec.text_columns { "l" } else { "r" };
            let _ = write!(s, "<td class=\"{align}\">{}</td>", escape(c));
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</table>\n");
    if !sec.note.is_empty() {
        let _ = writeln!(s, "<p class=\"note\">{}</p>", escape(&sec.note));
    }
}

/// Escapes `&`, `<`, `>` and `"` for HTML text and attributes.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'DejaVu Sans',sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ddd}\
table{border-collapse:collapse;margin:.8em 0;font-size:.92em}th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}\
th{background:#f3f3f3}td{white-space:nowrap}td:first-child,td:nth-child(2),th:first-child{text-align:left}\
.worse{color:#b34000}.better{color:#006b4f}figure{margin:1.5em 0}figure.half{display:inline-block;width:49%;margin:.5em 0;vertical-align:top}figure img{max-width:100%;border:1px solid #ddd}\
figcaption{font-size:.92em;color:#444;margin-top:.3em}dl{display:grid;grid-template-columns:max-content auto;gap:.2em 1em}\
dt{font-weight:600}dd{margin:0;font-family:monospace;white-space:pre-wrap}.note{color:#555;font-size:.9em}.ci{color:#555;font-size:.85em;white-space:nowrap}\
td.l{text-align:left}td.r{text-align:right}";

/// A relative change, coloured: higher error unseen than seen is worse.
fn change(seen: f64, unseen: f64) -> String {
    let Some(pct) = degradation_percent(seen, unseen) else {
        return " (–)".into();
    };
    let class = if pct > 0.0 { "worse" } else { "better" };
    format!(" <span class=\"{class}\">({pct:+.1}%)</span>")
}

fn table1(s: &mut String, manifest: &Manifest) {
    s.push_str("<table><tr><th>subset</th><th>domains</th><th>scenarios</th><th>share</th></tr>");
    for (subset, ids, n, share) in manifest.table1() {
        let ids: Vec<String> = ids.iter().map(usize::to_string).collect();
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{n}</td><td>{share:.1}%</td></tr>",
            escape(subset.as_str()),
            ids.join(", ")
        );
    }
    s.push_str("</table>\n<table><tr><th>domain</th><th>scenarios</th><th>subset</th></tr>");
    for (d, n) in manifest.domain_counts() {
        let subset = if manifest.config.unseen.contains(&d) {
            "unseen (test)"
        } else {
            "seen (train/val)"
        };
        let _ = write!(s, "<tr><td>{d}</td><td>{n}</td><td>{subset}</td></tr>");
    }
    s.push_str("</table>\n");
}

fn table2(s: &mut String, rows: &[TableRow]) {
    let k = rows.first().map_or(6, |r| r.k);
    let _ = write!(
        s,
        "<table><tr><th rowspan=\"2\">model</th><th rowspan=\"2\">frame</th><th rowspan=\"2\">modes</th>\
<th colspan=\"3\">seen domains (val_report)</th><th colspan=\"3\">unseen domains (test)</th><th rowspan=\"2\">unseen minFDE<br>K = 1</th></tr>\
<tr><th>minADE</th><th>minFDE</th><th>MR</th><th>minADE</th><th>minFDE</th><th>MR</th></tr>"
    );
    for r in rows {
        let modes = match (r.modes_produced.keys().min(), r.modes_produced.keys().max()) {
            (Some(a), Some(b)) if a != b => format!("{a}–{b}"),
            (Some(a), _) => a.to_string(),
            _ => "–".into(),
        };
        // Mean, and ± its std over seeds when there are several.
        let num = |v: f64, std: Option<f64>| match std {
            Some(sd) => format!("{v:.3}<span class=\"note\"> ± {sd:.3}</span>"),
            None => format!("{v:.3}"),
        };
        let (ss, us) = (r.std.map(|x| x.seen), r.std.map(|x| x.unseen));
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
<td>{}{}</td><td>{}{}</td><td>{}{}</td><td>{:.3}</td></tr>",
            escape(&r.model),
            escape(&r.frame),
            modes,
            num(r.seen.min_ade, ss.map(|x| x.min_ade)),
            num(r.seen.min_fde, ss.map(|x| x.min_fde)),
            num(r.seen.mr, ss.map(|x| x.mr)),
            num(r.unseen.min_ade, us.map(|x| x.min_ade)),
            change(r.seen.min_ade, r.unseen.min_ade),
            num(r.unseen.min_fde, us.map(|x| x.min_fde)),
            change(r.seen.min_fde, r.unseen.min_fde),
            num(r.unseen.mr, us.map(|x| x.mr)),
            change(r.seen.mr, r.unseen.mr),
            r.unseen_k1.min_fde,
        );
    }
    let _ = write!(
        s,
        "</table>\n<p class=\"note\">K = {k}; metres; MR: share of forecasts with minFDE &gt; 2 m. \
Seen: the validation half that chose nothing (val_report); unseen: the test domains. \
In parentheses: change from seen to unseen.</p>\n"
    );
}

fn per_domain(s: &mut String, rows: &[TableRow], unseen: &[usize]) {
    let mut domains: Vec<usize> = rows
        .iter()
        .flat_map(|r| r.per_domain.keys().copied())
        .collect();
    domains.sort_by_key(|d| (unseen.contains(d), *d));
    domains.dedup();
    if domains.is_empty() {
        return;
    }
    s.push_str("<table><tr><th>model</th><th>frame</th>");
    for d in &domains {
        let mark = if unseen.contains(d) { " (unseen)" } else { "" };
        let _ = write!(s, "<th>{d}{mark}</th>");
    }
    s.push_str("</tr>");
    for r in rows {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td>",
            escape(&r.model),
            escape(&r.frame)
        );
        for d in &domains {
            match r.per_domain.get(d) {
                Some(v) => {
                    let _ = write!(s, "<td>{:.3}</td>", v.min_fde);
                }
                None => s.push_str("<td>–</td>"),
            }
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>\n");
}

fn shift_gap(s: &mut String, rows: &[TableRow]) {
    let gaps = crate::tables::gap_rows(rows);
    if gaps.is_empty() {
        return;
    }
    s.push_str("<h2>Shift gap: seen-only model against an in-domain oracle</h2>\n");
    s.push_str(
        "<table><tr><th rowspan=\"2\">model</th><th rowspan=\"2\">frame</th><th rowspan=\"2\">fold-b scenarios</th>\
<th colspan=\"3\">minADE</th><th colspan=\"3\">minFDE</th><th colspan=\"3\">MR</th></tr>\
<tr><th>seen-only</th><th>oracle</th><th>gap</th><th>seen-only</th><th>oracle</th><th>gap</th><th>seen-only</th><th>oracle</th><th>gap</th></tr>",
    );
    let gap = |v: Option<f64>| match v {
        Some(v) => {
            let class = if v > 0.0 { "worse" } else { "better" };
            format!("<span class=\"{class}\">{v:+.1}%</span>")
        }
        None => "–".into(),
    };
    // With an interval, coloured only when the whole interval is on one side
    // of zero.
    let gap_ci = |v: f64, ci: Option<eval::GapCi>| match ci {
        Some(c) => {
            let open = if c.lo_pct > 0.0 {
                "<span class=\"worse\">"
            } else if c.hi_pct < 0.0 {
                "<span class=\"better\">"
            } else {
                "<span>"
            };
            format!(
                "{open}{v:+.1}%</span><br><span class=\"ci\">[{:+.1}, {:+.1}]</span>",
                c.lo_pct, c.hi_pct
            )
        }
        None => gap(Some(v)),
    };
    for (r, a, b, g) in gaps {
        let ci = r.shift_gap_ci;
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td></tr>",
            escape(&r.model),
            escape(&r.frame),
            a.count,
            a.min_ade,
            b.min_ade,
            gap_ci(g.min_ade, ci.map(|c| c.min_ade)),
            a.min_fde,
            b.min_fde,
            gap_ci(g.min_fde, ci.map(|c| c.min_fde)),
            a.mr,
            b.mr,
            gap(g.mr)
        );
    }
    s.push_str(
        "</table>\n<p class=\"note\">K = 6. Both models are scored on the same scenarios: fold b, a seeded half of each unseen domain. \
The oracle trains on a set of the same size in which fold a of the unseen domains replaces as many seen training scenarios. \
gap = seen-only / oracle − 1: what the domain shift itself costs, with the scenarios' difficulty held fixed \
(the change in parentheses in Table II compares different scenarios).",
    );
    if rows.iter().any(|r| r.shift_gap_ci.is_some()) {
        let _ = write!(
            s,
            " Below a minADE or minFDE gap: its paired bootstrap 95% interval over the fold-b scenarios \
({} resamples); such a gap is coloured only when its interval excludes zero, the MR gap by its sign. \
The interval leaves out training noise, which only seeds show.",
            thousands(eval::BOOTSTRAP_RESAMPLES)
        );
    }
    s.push_str("</p>\n");
}

/// `n` with commas between thousands: 2,000.
fn thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn frame_diff(s: &mut String, rows: &[TableRow]) {
    let diffs: Vec<(&TableRow, &eval::FrameDiff)> = rows
        .iter()
        .filter_map(|r| r.diff_ci.as_ref().map(|d| (r, d)))
        .collect();
    if diffs.is_empty() {
        return;
    }
    s.push_str("<h2>Frenét+ against the original frame</h2>\n<table><tr><th>model</th><th>frame</th><th>against</th><th>scenarios</th><th>Δ minADE [95% CI]</th><th>Δ minFDE [95% CI]</th></tr>");
    // Green when the whole interval is below 0 (Frenét+ better), orange above.
    let cell = |c: &eval::DiffCi| {
        let class = if c.hi < 0.0 {
            " class=\"better\""
        } else if c.lo > 0.0 {
            " class=\"worse\""
        } else {
            ""
        };
        format!(
            "<td{class}>{:+.3} [{:+.3}, {:+.3}]</td>",
            c.mean, c.lo, c.hi
        )
    };
    for (r, d) in diffs {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td>{}{}</tr>",
            escape(&r.model),
            escape(&r.frame),
            escape(&d.against),
            d.min_ade.count,
            cell(&d.min_ade),
            cell(&d.min_fde)
        );
    }
    let _ = writeln!(
        s,
        "</table>\n<p class=\"note\">K = 6, metres, this frame minus the original on the same unseen (test) scenarios; negative: Frenét+ is better (green when the whole interval is below zero, orange above). Interval: 2.5th–97.5th percentile of {} paired bootstrap resamples of the scenarios.</p>",
        thousands(eval::BOOTSTRAP_RESAMPLES)
    );
}

fn selection_bias(s: &mut String, rows: &[TableRow]) {
    let with: Vec<(&TableRow, &eval::Summary)> = rows
        .iter()
        .filter_map(|r| r.seen_select.as_ref().map(|v| (r, v)))
        .collect();
    if with.is_empty() {
        return;
    }
    s.push_str(
        "<h2>Selection bias of the seen columns</h2>\n<p>The checkpoint is chosen on one validation half \
(val_select); Table II reports the other (val_report).</p>\n<table><tr><th>model</th><th>frame</th>\
<th>val_select minFDE</th><th>val_report minFDE</th></tr>",
    );
    for (r, sel) in with {
        let _ = write!(
            s,
            "<tr><td>{}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td></tr>",
            escape(&r.model),
            escape(&r.frame),
            sel.min_fde,
            r.seen.min_fde
        );
    }
    s.push_str("</table>\n");
}

/// The page as one HTML document.
pub fn index_html(page: &Page<'_>) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
<title>{t}</title><style>{STYLE}</style></head><body>\n<h1>{t}</h1>\n",
        t = escape(page.title)
    );
    if !page.run.is_empty() {
        s.push_str("<h2>What was run</h2>\n<dl>");
        for (k, v) in page.run {
            let _ = write!(s, "<dt>{}</dt><dd>{}</dd>", escape(k), escape(v));
        }
        s.push_str("</dl>\n");
    }
    if let Some(m) = page.manifest {
        s.push_str("<h2>Table I: the shift split</h2>\n");
        table1(&mut s, m);
    }
    s.push_str("<h2>Table II: seen vs unseen domains</h2>\n");
    table2(&mut s, page.rows);
    frame_diff(&mut s, page.rows);
    shift_gap(&mut s, page.rows);
    for sec in page.sections {
        section(&mut s, sec);
    }
    let unseen: &[usize] = page.manifest.map_or(&[], |m| &m.config.unseen);
    s.push_str("<h2>minFDE per domain</h2>\n");
    per_domain(&mut s, page.rows, unseen);
    selection_bias(&mut s, page.rows);
    if !page.figures.is_empty() {
        s.push_str("<h2>Figures</h2>\n");
        for f in page.figures {
            let _ = writeln!(
                s,
                "<figure class=\"{w}\"><a href=\"{p}\"><img src=\"{p}\" alt=\"{c}\" loading=\"lazy\"></a>\
<figcaption>{c}</figcaption></figure>",
                w = if f.wide { "wide" } else { "half" },
                p = escape(&f.path),
                c = escape(&f.caption)
            );
        }
    }
    if !page.files.is_empty() {
        s.push_str("<h2>Files</h2>\n<ul>");
        for (p, what) in page.files {
            let _ = write!(
                s,
                "<li><a href=\"{p}\">{p}</a>: {}</li>",
                escape(what),
                p = escape(p)
            );
        }
        s.push_str("</ul>\n");
    }
    s.push_str("</body></html>\n");
    s
}

/// Every `src="…"` and `href="…"` target of an HTML document, unescaped
/// (for checking that a page's links exist).
pub fn links(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            if let Some(j) = rest.find('"') {
                out.push(
                    rest[..j]
                        .replace("&quot;", "\"")
                        .replace("&lt;", "<")
                        .replace("&gt;", ">")
                        .replace("&amp;", "&"),
                );
                rest = &rest[j..];
            }
        }
    }
    out
}
