//! Reference-path diagnostics of a benchmark ([`prep::diagnose`] over its
//! scenarios): per split side (seen `val_report`, unseen `test`), per domain and
//! per road family (synthetic benchmarks; the city elsewhere), and the minFDE of
//! each model split by whether the future stays on the Frenét+ path.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;
use std::sync::Mutex;

use eval::split::SplitPrediction;
use prep::diagnose::{DiagnosisCounts, LEAVE_DISTANCE_M, PathDiagnosis, TIE_RELATIVE, diagnose};
use serde::{Deserialize, Serialize};
use shift::Subset;

use crate::{Benchmark, ExperimentError, Result};

/// The diagnostics of a benchmark's evaluated scenarios.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    /// [`LEAVE_DISTANCE_M`], metres.
    pub leave_distance_m: f64,
    /// [`TIE_RELATIVE`].
    pub tie_relative: f64,
    /// Candidates counted for "route in the top k".
    pub top_k: usize,
    /// The seen domains' `val_report` scenarios.
    pub seen: DiagnosisCounts,
    /// The unseen domains' `test` scenarios.
    pub unseen: DiagnosisCounts,
    /// Per domain (both sides), by domain number.
    pub per_domain: BTreeMap<usize, DiagnosisCounts>,
    /// Per road family on synthetic benchmarks (city codes `STR0001` …), per
    /// city elsewhere.
    pub per_family: BTreeMap<String, DiagnosisCounts>,
}

/// The road family of a synthetic city name (`RBT0042` → `roundabout`), or the
/// city itself.
pub fn family_of_city(city: &str) -> String {
    synth::Family::ALL
        .into_iter()
        .find(|f| {
            city.strip_prefix(f.code())
                .is_some_and(|rest| !rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()))
        })
        .map_or_else(|| city.to_string(), |f| f.name().to_string())
}

/// Diagnoses every `val_report` and `test` scenario of `bench` with the default
/// normalizer's candidate search; returns the counts and each scenario's
/// diagnosis (`None`: not diagnosed) by id.
///
/// # Errors
/// Scenario files that cannot be read (all listed).
pub fn diagnose_bench(
    bench: &Benchmark,
) -> Result<(Diagnostics, HashMap<String, Option<PathDiagnosis>>)> {
    let normalizer = prep::NormalizerConfig::default();
    let entries = bench.entries(&[Subset::ValReport, Subset::Test]);
    let mut out = Diagnostics {
        leave_distance_m: LEAVE_DISTANCE_M,
        tie_relative: TIE_RELATIVE,
        top_k: normalizer.top_k,
        ..Default::default()
    };
    if entries.is_empty() {
        return Ok((out, HashMap::new()));
    }
    let (kind, read) = shift::bench::reader(&bench.manifest, &entries, "the evaluated scenarios")?;
    let wanted: HashSet<&str> = entries.iter().map(|e| e.id.as_str()).collect();
    let mut files: Vec<PathBuf> = entries.iter().map(|e| PathBuf::from(&e.file)).collect();
    files.sort();
    files.dedup();
    let found = Mutex::new(HashMap::new());
    let failures = scene::dataset::for_each_file(&files, kind, &read, true, |_, scenarios| {
        let d: Vec<(String, Option<PathDiagnosis>)> = scenarios
            .iter()
            .filter(|s| wanted.contains(s.id.as_str()))
            .map(|s| {
                (
                    s.id.clone(),
                    diagnose(s, &normalizer.candidates, normalizer.top_k),
                )
            })
            .collect();
        if let Ok(mut f) = found.lock() {
            f.extend(d);
        }
    });
    if !failures.is_empty() {
        return Err(ExperimentError::Data(scene::dataset::failures_message(
            &failures,
            "the diagnostics",
        )));
    }
    let found: HashMap<String, Option<PathDiagnosis>> = found.into_inner().unwrap_or_default();
    for e in &entries {
        // A manifest scenario its file no longer holds counts as undiagnosed.
        let d = found.get(&e.id).copied().flatten();
        let side = if e.split == Subset::Test {
            &mut out.unseen
        } else {
            &mut out.seen
        };
        side.add(d.as_ref());
        out.per_domain.entry(e.domain).or_default().add(d.as_ref());
        out.per_family
            .entry(family_of_city(&e.city))
            .or_default()
            .add(d.as_ref());
    }
    Ok((out, found))
}

/// One scenario's errors at K = 6. Stored as the pair `[minADE, minFDE]`
/// (`oracle_b_errors.json`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "(f64, f64)", into = "(f64, f64)")]
pub struct ScenarioError {
    /// minADE, metres.
    pub min_ade_m: f64,
    /// minFDE, metres.
    pub min_fde_m: f64,
}

impl From<(f64, f64)> for ScenarioError {
    fn from((min_ade_m, min_fde_m): (f64, f64)) -> Self {
        Self {
            min_ade_m,
            min_fde_m,
        }
    }
}

impl From<ScenarioError> for (f64, f64) {
    fn from(e: ScenarioError) -> Self {
        (e.min_ade_m, e.min_fde_m)
    }
}

/// Each scenario's errors at K = 6, by scenario id.
pub type ScenarioErrors = BTreeMap<String, ScenarioError>;

/// Mean errors of one group of scenarios.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroupErrors {
    /// Scenarios.
    pub count: usize,
    /// Mean minADE at K = 6, metres.
    pub min_ade: f64,
    /// Mean minFDE at K = 6, metres.
    pub min_fde: f64,
}

/// One model and frame's unseen errors, split by whether the ground-truth future
/// stays within [`LEAVE_DISTANCE_M`] of the Frenét+ path (the same scenario
/// groups for every frame, so rows compare).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SelectionSplit {
    /// Model.
    pub model: String,
    /// Frame.
    pub frame: String,
    /// Futures that stay on the Frenét+ path.
    pub stays: GroupErrors,
    /// Futures that leave it.
    pub leaves: GroupErrors,
}

/// Splits per-scenario errors by the Frenét+ selection.
pub fn split_by_selection(
    model: &str,
    frame: &str,
    errors: &ScenarioErrors,
    diagnoses: &HashMap<String, Option<PathDiagnosis>>,
) -> SelectionSplit {
    let (mut stays, mut leaves) = (GroupErrors::default(), GroupErrors::default());
    for (id, e) in errors {
        let Some(Some(d)) = diagnoses.get(id) else {
            continue;
        };
        let g = if d.frenet_leaves {
            &mut leaves
        } else {
            &mut stays
        };
        g.count += 1;
        g.min_ade += e.min_ade_m;
        g.min_fde += e.min_fde_m;
    }
    for g in [&mut stays, &mut leaves] {
        if g.count > 0 {
            g.min_ade /= g.count as f64;
            g.min_fde /= g.count as f64;
        }
    }
    SelectionSplit {
        model: model.to_string(),
        frame: frame.to_string(),
        stays,
        leaves,
    }
}

/// Each scenario's errors at K = 6, averaged over the runs (seeds) that
/// predicted it.
///
/// # Errors
/// A prediction the metrics reject.
pub fn mean_scenario_errors(runs: &[&SplitPrediction], k: usize) -> Result<ScenarioErrors> {
    let per_run = runs
        .iter()
        .map(|p| {
            Ok(eval::split::scenario_metrics(p, k)?
                .into_iter()
                .map(|(id, m)| (id, (m.min_ade, m.min_fde).into()))
                .collect())
        })
        .collect::<Result<Vec<ScenarioErrors>>>()?;
    Ok(mean_errors(&per_run))
}

/// Each scenario's errors averaged over the runs (seeds) that have it, by
/// scenario id.
pub fn mean_errors(runs: &[ScenarioErrors]) -> ScenarioErrors {
    let mut sum: BTreeMap<&str, (f64, f64, usize)> = BTreeMap::new();
    for run in runs {
        for (id, e) in run {
            let sum = sum.entry(id.as_str()).or_insert((0.0, 0.0, 0));
            sum.0 += e.min_ade_m;
            sum.1 += e.min_fde_m;
            sum.2 += 1;
        }
    }
    sum.into_iter()
        .map(|(id, (a, f, n))| (id.to_string(), (a / n as f64, f / n as f64).into()))
        .collect()
}

/// The columns of a diagnostics table, in [`cells`] order.
const COLUMNS: [&str; 14] = [
    "group",
    "scenarios",
    "candidates (mean)",
    "Frenét+ = oracle",
    "argo-nt = oracle",
    "tie-break = oracle",
    "leaves Frenét+",
    "leaves argo-nt",
    "leaves tie-break",
    "route in top k",
    "route in candidates",
    "tie exact",
    "tie ≤ 1%",
    "s jumps (Frenét+)",
];

/// One group's row of a diagnostics table ([`COLUMNS`]).
fn cells(name: &str, c: &DiagnosisCounts) -> Vec<String> {
    if c.scenarios == 0 {
        // An empty group has no rates: "–", not 0.0%.
        let mut row = vec![name.to_string(), "0".to_string()];
        row.resize(COLUMNS.len(), "–".to_string());
        return row;
    }
    vec![
        name.to_string(),
        c.scenarios.to_string(),
        format!("{:.1}", c.candidates as f64 / c.scenarios as f64),
        pct(c, c.frenet_is_oracle),
        pct(c, c.argo_is_oracle),
        pct(c, c.tie_break_is_oracle),
        pct(c, c.frenet_leaves),
        pct(c, c.argo_leaves),
        pct(c, c.tie_break_leaves),
        pct(c, c.route_in_top_k),
        pct(c, c.route_in_candidates),
        pct(c, c.tie_exact),
        pct(c, c.tie_within),
        pct(c, c.frenet_track_jumps),
    ]
}

fn pct(c: &DiagnosisCounts, n: usize) -> String {
    format!("{:.1}%", 100.0 * c.rate(n))
}

/// The diagnostics as Markdown: one table per grouping, then the split minFDE.
pub fn diagnostics_markdown(
    d: &Diagnostics,
    splits: &[SelectionSplit],
    routes: &[(String, crate::run::RouteChoice)],
) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "# Reference-path diagnostics\n\n\
         Oracle path: the candidate ranked first by S1 + S2 on the whole focal track, future included (analysis only). \
         A future *leaves* a path when its last point is more than {:.0} m from it. \
         *Route in top {}*: one of the Frenét+ top {} keeps the last point within {:.0} m. \
         *Tie*: the second Frenét+ score equals the best (exact) or is within {:.0}% of it. \
         *Kinematic tie-break*: among candidates within {:.0}% of the best score, the one nearest to the observed motion continued at constant speed and yaw rate (observed steps only). \
         *s jumps*: the focal track, projected step by step onto the Frenét+ path, changes `s` by more than it moved plus {:.0} m between two steps (the path passes the same place twice, as around a roundabout).\n",
        d.leave_distance_m,
        d.top_k,
        d.top_k,
        d.leave_distance_m,
        100.0 * d.tie_relative,
        100.0 * d.tie_relative,
        prep::diagnose::JUMP_M
    ));
    let header = format!(
        "| {} |\n|{}\n",
        COLUMNS.join(" | "),
        "---|".repeat(COLUMNS.len())
    );
    let line = |name: &str, c: &DiagnosisCounts| format!("| {} |\n", cells(name, c).join(" | "));
    s.push_str("\n## Seen and unseen\n\n");
    s.push_str(&header);
    s.push_str(&line("seen (val_report)", &d.seen));
    s.push_str(&line("unseen (test)", &d.unseen));
    s.push_str("\n## Per domain\n\n");
    s.push_str(&header);
    for (domain, c) in &d.per_domain {
        s.push_str(&line(&format!("domain {domain}"), c));
    }
    s.push_str("\n## Per road family\n\n");
    s.push_str(&header);
    for (family, c) in &d.per_family {
        s.push_str(&line(family, c));
    }
    let undiagnosed = d.seen.undiagnosed + d.unseen.undiagnosed;
    if undiagnosed > 0 {
        s.push_str(&format!(
            "\n{undiagnosed} scenario(s) not diagnosed (no map, incomplete focal track or no candidate path).\n"
        ));
    }
    if !splits.is_empty() {
        s.push_str(
            "\n## Unseen minFDE by whether the future stays on the Frenét+ path\n\n\
             | model | frame | stays: scenarios | stays: minADE | stays: minFDE | leaves: scenarios | leaves: minADE | leaves: minFDE |\n|---|---|---|---|---|---|---|---|\n",
        );
        for r in splits {
            s.push_str(&format!(
                "| {} | {} | {} | {:.3} | {:.3} | {} | {:.3} | {:.3} |\n",
                r.model,
                r.frame,
                r.stays.count,
                r.stays.min_ade,
                r.stays.min_fde,
                r.leaves.count,
                r.leaves.min_ade,
                r.leaves.min_fde
            ));
        }
    }
    if !routes.is_empty() {
        s.push_str(&route_choice_markdown(routes));
    }
    s
}

/// The `frenet-routes` route classifier against the S1 + S2 order.
fn route_choice_markdown(routes: &[(String, crate::run::RouteChoice)]) -> String {
    let mut s = String::from(
        "\n## Route choice (frenet-routes)\n\n\
         The learned route classifier against Frenét+'s S1 + S2 order on the scenes with two or more routes (the top lane candidates and the Cartesian one). \
         Label: the lane route S1 + S2 ranks first on the whole track, future included, or the Cartesian route when the future's last point is more than 3 m from it (evaluation only).\n\n\
         | split | scenes with 2+ routes | routes (mean) | classifier top-1 | classifier top-2 | S1 + S2 order top-1 | Cartesian labels | no lane (one route) |\n|---|---|---|---|---|---|---|---|\n",
    );
    for (side, r) in routes {
        s.push_str(&format!(
            "| {side} | {} | {:.1} | {:.1}% | {:.1}% | {:.1}% | {:.1}% | {} |\n",
            r.scenes,
            r.routes_mean,
            100.0 * r.top1,
            100.0 * r.top2,
            100.0 * r.s1s2_top1,
            100.0 * r.cartesian_labels,
            r.fallbacks
        ));
    }
    s
}

/// The diagnostics as tables of the report page: seen / unseen and per road
/// family, then each pair's unseen minFDE split by stays / leaves.
pub fn page_sections(
    d: &Diagnostics,
    splits: &[SelectionSplit],
    routes: &[(String, crate::run::RouteChoice)],
) -> Vec<report::html::Section> {
    let row = cells;
    let mut rows = vec![
        row("seen (val_report)", &d.seen),
        row("unseen (test)", &d.unseen),
    ];
    rows.extend(d.per_family.iter().map(|(f, c)| row(f, c)));
    let mut out = vec![report::html::Section {
        title: "Reference-path diagnostics".into(),
        header: COLUMNS.iter().map(|h| (*h).to_string()).collect(),
        rows,
        note: format!(
            "Oracle path: the candidate S1 + S2 ranks first on the whole focal track, future included (analysis only). A future leaves a path when its last point is more than {:.0} m from it; route in top {}: one of the Frenét+ top {} keeps it within {:.0} m; tie: the second Frenét+ score equals the best (exact) or is within {:.0}% of it; s jumps: the focal track, projected step by step onto the Frenét+ path, changes s by more than it moved plus {:.0} m between two steps (the path passes the same place twice). Groups below the first two are road families (or cities), seen and unseen together; per domain in diagnostics.md.",
            d.leave_distance_m,
            d.top_k,
            d.top_k,
            d.leave_distance_m,
            100.0 * d.tie_relative,
            prep::diagnose::JUMP_M
        ),
        text_columns: 1,
    }];
    if !splits.is_empty() {
        out.push(report::html::Section {
            title: "Unseen errors by whether the future stays on the Frenét+ path".into(),
            header: [
                "model",
                "frame",
                "stays: scenarios",
                "stays: minFDE",
                "leaves: scenarios",
                "leaves: minFDE",
            ]
            .iter()
            .map(|h| (*h).to_string())
            .collect(),
            rows: splits
                .iter()
                .map(|r| {
                    vec![
                        r.model.clone(),
                        r.frame.clone(),
                        r.stays.count.to_string(),
                        format!("{:.3}", r.stays.min_fde),
                        r.leaves.count.to_string(),
                        format!("{:.3}", r.leaves.min_fde),
                    ]
                })
                .collect(),
            note: "K = 6, metres; the same scenario groups for every frame (split by the Frenét+ selection).".into(),
            text_columns: 2,
        });
    }
    if !routes.is_empty() {
        out.push(report::html::Section {
            title: "Route choice (frenet-routes)".into(),
            header: [
                "split",
                "scenes with 2+ routes",
                "routes (mean)",
                "classifier top-1",
                "classifier top-2",
                "S1 + S2 order top-1",
                "Cartesian labels",
            ]
            .iter()
            .map(|h| (*h).to_string())
            .collect(),
            rows: routes
                .iter()
                .map(|(side, r)| {
                    vec![
                        side.clone(),
                        r.scenes.to_string(),
                        format!("{:.1}", r.routes_mean),
                        format!("{:.1}%", 100.0 * r.top1),
                        format!("{:.1}%", 100.0 * r.top2),
                        format!("{:.1}%", 100.0 * r.s1s2_top1),
                        format!("{:.1}%", 100.0 * r.cartesian_labels),
                    ]
                })
                .collect(),
            note: "The learned route classifier against Frenét+'s S1 + S2 order; label: the lane route S1 + S2 ranks first on the whole track (future included, evaluation only), or the Cartesian route when the future ends more than 3 m from it.".into(),
            text_columns: 1,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_cities_name_their_family_and_other_cities_stay() {
        assert_eq!(family_of_city("RBT0042"), "roundabout");
        assert_eq!(family_of_city("XFW0001"), "four-way");
        assert_eq!(family_of_city("PIT"), "PIT");
        assert_eq!(family_of_city("RBT"), "RBT");
        assert_eq!(family_of_city("RBTx1"), "RBTx1");
    }

    #[test]
    fn an_empty_group_shows_dashes_not_zero_rates() {
        let row = cells("seen (val_report)", &DiagnosisCounts::default());
        assert_eq!(row.len(), COLUMNS.len());
        assert_eq!(row[1], "0");
        assert!(row[2..].iter().all(|c| c == "–"), "{row:?}");
        let one = DiagnosisCounts {
            scenarios: 1,
            frenet_is_oracle: 1,
            ..DiagnosisCounts::default()
        };
        assert_eq!(cells("x", &one)[3], "100.0%");
    }
}
