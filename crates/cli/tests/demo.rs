//! `frenetshift demo --profile tiny` end to end: every step, the report and
//! its page, Table II recomputed by hand, and every re-run (resumes, pinned
//! inputs and outputs, `--overwrite`, `--oracle`). The slowest test: one run
//! of the demo, kept in this one binary.

use std::path::Path;

mod support;
use support::{agent_track, frenetshift, stderr};

#[test]
fn tiny_demo_runs_end_to_end_and_resumes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let o = frenetshift(&["demo", "--out", "demo", "--profile", "tiny"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        out.contains("| model | frame | modes |"),
        "Table II printed: {out}"
    );
    let r = d.join("demo/report");
    for f in [
        "table2.md",
        "table2.csv",
        "results.json",
        "figures/fig6_error_contours.png",
    ] {
        assert!(r.join(f).is_file(), "missing {f}");
    }
    let results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(r.join("results.json")).expect("results"))
            .expect("json");
    let rows = results["rows"].as_array().expect("rows");
    assert_eq!(
        rows.len(),
        20,
        "5 models x 4 frames (the paper's three and frenet-routes)"
    );
    for row in rows {
        for key in ["model", "frame", "k"] {
            assert!(!row[key].is_null(), "row lacks {key}");
        }
        for part in ["seen", "unseen"] {
            for key in ["min_ade", "min_fde", "mr", "count"] {
                assert!(row[part][key].is_number(), "{part}.{key} in {row}");
            }
            assert!(row[part].get("brier_min_fde").is_some());
            if ["hivt", "lanegcn", "wimp"].contains(&row["model"].as_str().unwrap_or("")) {
                // HiVT's, LaneGCN's and WIMP's mode probabilities feed brier-minFDE.
                assert!(row[part]["brier_min_fde"].is_number(), "{row}");
            }
        }
        // The tiny profile trains NN+map's oracles: its rows carry the shift gap.
        if row["model"] == "nn" {
            for part in ["unseen_b", "oracle_b"] {
                assert!(row[part]["count"].as_u64().is_some_and(|n| n > 0), "{row}");
            }
            assert_eq!(row["unseen_b"]["count"], row["oracle_b"]["count"]);
            assert!(row["shift_gap_pct"]["min_fde"].is_number(), "{row}");
        } else {
            assert!(row.get("shift_gap_pct").is_none(), "{row}");
        }
    }
    let table2 = std::fs::read_to_string(r.join("table2.md")).expect("table2.md");
    assert!(table2.contains("Shift gap, K = 6"), "{table2}");
    // Reference-path diagnostics: every evaluated scenario counted once, each
    // row's unseen errors split into futures that stay on / leave the path.
    let diag = &results["diagnostics"];
    let n = |v: &serde_json::Value| v.as_u64().unwrap_or(u64::MAX);
    for side in ["seen", "unseen"] {
        let c = &diag[side];
        assert!(n(&c["scenarios"]) > 0, "{diag}");
        for key in [
            "frenet_is_oracle",
            "frenet_leaves",
            "route_in_top_k",
            "tie_within",
            "frenet_track_jumps",
        ] {
            assert!(n(&c[key]) <= n(&c["scenarios"]), "{side}.{key}: {diag}");
        }
        assert!(n(&c["tie_exact"]) <= n(&c["tie_within"]), "{diag}");
    }
    let per_domain: u64 = diag["per_domain"]
        .as_object()
        .expect("per_domain")
        .values()
        .map(|c| n(&c["scenarios"]) + n(&c["undiagnosed"]))
        .sum();
    let sides: u64 = ["seen", "unseen"]
        .iter()
        .map(|s| n(&diag[s]["scenarios"]) + n(&diag[s]["undiagnosed"]))
        .sum();
    assert_eq!(per_domain, sides);
    let splits = results["selection_split"]
        .as_array()
        .expect("selection_split");
    assert_eq!(splits.len(), rows.len(), "one split per pair");
    for (sp, row) in splits.iter().zip(rows) {
        assert_eq!(sp["model"], row["model"]);
        let counted = n(&sp["stays"]["count"]) + n(&sp["leaves"]["count"]);
        assert!(counted > 0 && counted <= n(&row["unseen"]["count"]), "{sp}");
    }
    assert!(
        std::fs::read_to_string(r.join("diagnostics.md"))
            .expect("diagnostics.md")
            .contains("| unseen (test) |")
    );
    // `diagnose` computes the same diagnostics on its own.
    let o = frenetshift(&["diagnose", "--bench", "demo/bench", "--json"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let alone: serde_json::Value = serde_json::from_slice(&o.stdout).expect("diagnose json");
    assert_eq!(&alone, diag);
    let fig5 = std::fs::read_dir(r.join("figures"))
        .expect("figures")
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.file_name().to_string_lossy().starts_with("fig5_"))
        });
    assert!(fig5.count() >= 2, "Fig. 5 for each model");
    assert!(
        out.lines()
            .last()
            .is_some_and(|l| l.contains("demo/report/index.html")),
        "the last line names the page: {out}"
    );
    check_page(&r, rows);
    recompute_table2(d);
    // A second run reuses everything: no pair is trained again.
    let o = frenetshift(&["demo", "--out", "demo", "--profile", "tiny"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let again = String::from_utf8_lossy(&o.stdout).into_owned();
    // Every pair and NN+map's oracles, one per frame.
    let nn_oracles = rows.iter().filter(|r| r["model"] == "nn").count();
    assert_eq!(
        again.matches("already done").count(),
        rows.len() + nn_oracles,
        "{again}"
    );
    // Outputs are pinned: a finished pair's predictions edited after the run
    // (valid JSON, 2 m off) are refused, naming the file; `--overwrite`
    // rebuilds that pair alone, to the same rows, and removes a figure no run
    // drew any more.
    let predictions = r.join("predictions/nn-frenet-test/predictions.json");
    let kept = std::fs::read_to_string(&predictions).expect("predictions");
    let mut edited: serde_json::Value = serde_json::from_str(&kept).expect("json");
    let first = &mut edited["scenarios"][0]["modes"][0][0][0];
    *first = serde_json::json!(first.as_f64().expect("x") + 2.0);
    std::fs::write(&predictions, edited.to_string()).expect("edit");
    let o = frenetshift(&["demo", "--out", "demo", "--profile", "tiny"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("nn-frenet-test/predictions.json: changed since the step wrote it"),
        "{}",
        stderr(&o)
    );
    std::fs::write(r.join("figures/stale.png"), b"x").expect("stale figure");
    let o = frenetshift(
        &["demo", "--out", "demo", "--profile", "tiny", "--overwrite"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let log = String::from_utf8_lossy(&o.stdout).into_owned();
    // All but the rebuilt pair, and NN+map's oracles.
    assert_eq!(
        log.matches("already done").count(),
        rows.len() - 1 + nn_oracles,
        "{log}"
    );
    assert_eq!(
        std::fs::read_to_string(&predictions).expect("predictions"),
        kept
    );
    assert!(!r.join("figures/stale.png").exists(), "stale figure kept");
    let rebuilt: serde_json::Value =
        serde_json::from_slice(&std::fs::read(r.join("results.json")).expect("results"))
            .expect("json");
    assert_eq!(&rebuilt["rows"], &results["rows"], "rebuilt to other rows");
    // A seal deleted, or forged to match edited predictions, is no way round:
    // the first is refused as a result without its seal, the second because
    // the predictions no longer score to the pair's row; both rebuild with
    // `--overwrite`.
    let seal = r.join("runs/nn-cartesian/frenetshift-outputs.json");
    std::fs::remove_file(&seal).expect("remove seal");
    let o = frenetshift(&["demo", "--out", "demo", "--profile", "tiny"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("without its seal"), "{}", stderr(&o));
    let o = frenetshift(
        &["demo", "--out", "demo", "--profile", "tiny", "--overwrite"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(seal.is_file());
    // +2 m on every mode, as a hand edit would.
    let mut shifted: serde_json::Value = serde_json::from_str(&kept).expect("json");
    for scenario in shifted["scenarios"].as_array_mut().expect("scenarios") {
        for mode in scenario["modes"].as_array_mut().expect("modes") {
            for point in mode.as_array_mut().expect("points") {
                point[0] = serde_json::json!(point[0].as_f64().expect("x") + 2.0);
            }
        }
    }
    std::fs::write(&predictions, shifted.to_string()).expect("edit");
    let mut pins: serde_json::Value = serde_json::from_slice(
        &std::fs::read(r.join("runs/nn-frenet/frenetshift-outputs.json")).expect("seal"),
    )
    .expect("json");
    let forged = std::fs::read(&predictions).expect("predictions");
    pins["predictions/nn-frenet-test/predictions.json"] = serde_json::json!({
        "bytes": forged.len(),
        "sha256": common::sha256_hex(&forged),
    });
    std::fs::write(
        r.join("runs/nn-frenet/frenetshift-outputs.json"),
        pins.to_string(),
    )
    .expect("forge seal");
    let o = frenetshift(&["demo", "--out", "demo", "--profile", "tiny"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("does not score to the unseen row"),
        "{}",
        stderr(&o)
    );
    let o = frenetshift(
        &["demo", "--out", "demo", "--profile", "tiny", "--overwrite"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&predictions).expect("predictions"),
        kept
    );
    // Inputs are pinned: a scenario file edited after the split is refused,
    // naming it.
    let data = d.join("demo/synth/data");
    let csv = std::fs::read_dir(&data)
        .expect("data")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .expect("a csv");
    let original = std::fs::read(&csv).expect("csv");
    let mut changed = original.clone();
    changed.extend_from_slice(b"\n");
    std::fs::write(&csv, &changed).expect("edit csv");
    let o = frenetshift(&["demo", "--out", "demo", "--profile", "tiny"], d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let name = csv
        .file_name()
        .expect("name")
        .to_string_lossy()
        .into_owned();
    assert!(
        stderr(&o).contains(&name) && stderr(&o).contains("when split read it"),
        "{}",
        stderr(&o)
    );
    std::fs::write(&csv, &original).expect("restore csv");
    // Another seed into the same folder is refused, naming the difference.
    let o = frenetshift(
        &["demo", "--out", "demo", "--profile", "tiny", "--seed", "2"],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("seed: 1 → 2"), "{}", stderr(&o));
    assert!(stderr(&o).contains("--overwrite"), "{}", stderr(&o));
    // `--oracle` adds oracles beside the profile's: a re-run trains only LSTM
    // ED's three, and its rows gain the shift gap; NN+map's keep theirs.
    let with_oracle = |models: &str| {
        frenetshift(
            &[
                "demo",
                "--out",
                "demo",
                "--profile",
                "tiny",
                "--oracle",
                models,
            ],
            d,
        )
    };
    let o = with_oracle("nope");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("--oracle nope: not one of the demo's models"),
        "{}",
        stderr(&o)
    );
    let o = with_oracle("lstm-ed");
    assert!(o.status.success(), "{}", stderr(&o));
    let added = String::from_utf8_lossy(&o.stdout).into_owned();
    // Every pair and NN+map's oracles (one per frame) were done already.
    let nn_oracles = rows.iter().filter(|r| r["model"] == "nn").count();
    assert_eq!(
        added.matches("already done").count(),
        rows.len() + nn_oracles,
        "{added}"
    );
    let results: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.join("demo/report/results.json")).expect("results"),
    )
    .expect("json");
    for row in results["rows"].as_array().expect("rows") {
        let has_gap = !row["shift_gap_pct"].is_null();
        let oracle = matches!(row["model"].as_str(), Some("nn" | "lstm-ed"));
        assert_eq!(has_gap, oracle, "{row}");
    }
    // A scenario file broken after the split: `diagnose` refuses it by name
    // before reading anything (the manifest pinned its size and hash).
    let manifest: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.join("demo/bench/manifest.json")).expect("manifest"),
    )
    .expect("json");
    let file = manifest["scenarios"]
        .as_array()
        .expect("scenarios")
        .iter()
        .find(|e| e["split"] == "test")
        .and_then(|e| e["file"].as_str())
        .expect("a test scenario")
        .to_string();
    std::fs::write(&file, "not,a,scenario\n").expect("break a file");
    let o = frenetshift(&["diagnose", "--bench", "demo/bench"], d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let name = std::path::Path::new(&file)
        .file_name()
        .expect("name")
        .to_string_lossy()
        .into_owned();
    assert!(
        stderr(&o).contains("1 scenario file(s) differ from what")
            && stderr(&o).contains(&format!("{name}: 15 bytes")),
        "{}",
        stderr(&o)
    );
}

/// `index.html` links only files that exist (relative to the page) and shows
/// every Table II number of `results.json`, as printed (3 decimals).
fn check_page(report: &Path, rows: &[serde_json::Value]) {
    let page = std::fs::read_to_string(report.join("index.html")).expect("index.html");
    let mut links = 0;
    for attr in ["src=\"", "href=\""] {
        for piece in page.split(attr).skip(1) {
            let target = piece.split('"').next().expect("a quoted link");
            assert!(
                !target.contains("://") && !target.starts_with('/'),
                "relative: {target}"
            );
            assert!(report.join(target).is_file(), "{target} exists");
            links += 1;
        }
    }
    assert!(links >= 8, "figures and files are linked: {links}");
    assert!(!page.contains("<script"), "no script");
    for row in rows {
        for part in ["seen", "unseen"] {
            for key in ["min_ade", "min_fde", "mr"] {
                let v = row[part][key].as_f64().expect("number");
                assert!(
                    page.contains(&format!("{v:.3}")),
                    "{part}.{key} {v:.3} on the page"
                );
            }
        }
    }
}

/// Recomputes every seen / unseen figure of the demo's Table II from its
/// `predictions.json` files and the source CSVs, with metrics written out here
/// (Argoverse: minADE is the ADE of the first min-FDE mode; a miss is minFDE > 2 m).
fn recompute_table2(d: &Path) {
    let manifest: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.join("demo/bench/manifest.json")).expect("manifest"),
    )
    .expect("json");
    let files: std::collections::HashMap<String, String> = manifest["scenarios"]
        .as_array()
        .expect("scenarios")
        .iter()
        .map(|e| {
            (
                e["id"].as_str().expect("id").to_string(),
                e["file"].as_str().expect("file").to_string(),
            )
        })
        .collect();
    let r = d.join("demo/report");
    let results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(r.join("results.json")).expect("results"))
            .expect("json");
    let csv = std::fs::read_to_string(r.join("table2.csv")).expect("table2.csv");
    for row in results["rows"].as_array().expect("rows") {
        let pair = format!(
            "{}-{}",
            row["model"].as_str().expect("model"),
            row["frame"].as_str().expect("frame")
        );
        let line = csv
            .lines()
            .find(|l| {
                l.starts_with(&format!(
                    "{},{},",
                    row["model"].as_str().unwrap_or(""),
                    row["frame"].as_str().unwrap_or("")
                ))
            })
            .expect("csv row");
        let cells: Vec<f64> = line
            .split(',')
            .skip(3)
            .take(6)
            .map(|c| c.parse().expect("number"))
            .collect();
        for (k, (part, split)) in [("seen", "val_report"), ("unseen", "test")]
            .into_iter()
            .enumerate()
        {
            let file = r
                .join("predictions")
                .join(format!("{pair}-{split}"))
                .join("predictions.json");
            let p: serde_json::Value =
                serde_json::from_slice(&std::fs::read(&file).expect("predictions")).expect("json");
            let (mut ade, mut fde, mut misses, mut n) = (0.0, 0.0, 0usize, 0usize);
            for sc in p["scenarios"].as_array().expect("scenarios") {
                let id = sc["id"].as_str().expect("id");
                let track = agent_track(&d.join(&files[id]));
                let truth = &track[20..50];
                let xy =
                    |v: &serde_json::Value| [v[0].as_f64().expect("x"), v[1].as_f64().expect("y")];
                let gt: Vec<[f64; 2]> = sc["ground_truth"]
                    .as_array()
                    .expect("gt")
                    .iter()
                    .map(xy)
                    .collect();
                assert_eq!(gt.len(), truth.len(), "{pair} {id}");
                for (a, b) in gt.iter().zip(truth) {
                    assert!(
                        (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
                        "{pair} {id}: ground truth {a:?} vs the CSV's {b:?}"
                    );
                }
                let dist =
                    |m: &[[f64; 2]], t: usize| (m[t][0] - truth[t][0]).hypot(m[t][1] - truth[t][1]);
                let modes: Vec<Vec<[f64; 2]>> = sc["modes"]
                    .as_array()
                    .expect("modes")
                    .iter()
                    .take(6)
                    .map(|m| m.as_array().expect("mode").iter().map(xy).collect())
                    .collect();
                let mut best = 0;
                for (j, m) in modes.iter().enumerate() {
                    if dist(m, 29) < dist(&modes[best], 29) {
                        best = j;
                    }
                }
                let min_fde = dist(&modes[best], 29);
                ade += (0..30).map(|t| dist(&modes[best], t)).sum::<f64>() / 30.0;
                fde += min_fde;
                misses += usize::from(min_fde > 2.0);
                n += 1;
            }
            let nf = n as f64;
            let ours = [ade / nf, fde / nf, misses as f64 / nf];
            let theirs = &row[part];
            assert_eq!(theirs["count"].as_u64(), Some(n as u64), "{pair} {part}");
            for (i, key) in ["min_ade", "min_fde", "mr"].into_iter().enumerate() {
                let v = theirs[key].as_f64().expect("metric");
                assert!(
                    (v - ours[i]).abs() < 1e-9,
                    "{pair} {part} {key}: {v} vs recomputed {}",
                    ours[i]
                );
                assert!(
                    (cells[3 * k + i] - ours[i]).abs() <= 5e-5,
                    "{pair} {part} {key}: table2.csv {} vs {}",
                    cells[3 * k + i],
                    ours[i]
                );
            }
        }
    }
}
