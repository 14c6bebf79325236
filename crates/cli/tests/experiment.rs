//! `frenetshift experiment` over several seeds, with oracles, and its pinned
//! outputs.

mod support;
use support::{frenetshift, small_bench, stderr};

/// `experiment --seeds 1,2 --oracle nn`: every pair runs per seed, Table II shows
/// mean ± std, the Frenét+ rows carry a paired interval against the model's
/// original frame, NN+map rows carry the shift gap; bad flags are usage errors.
#[test]
fn experiment_over_seeds_reports_std_intervals_and_the_shift_gap() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    small_bench(d);
    let base = [
        "experiment",
        "--bench",
        "bench",
        "--models",
        "nn,lstm-ed",
        "--epochs",
        "1",
        "--out",
        "r",
    ];
    // Refused before anything runs: a repeated seed, model or frame would run
    // two jobs into one folder.
    for (bad, says) in [
        (&["--seeds", "1,1"][..], "--seeds: 1 is repeated"),
        (&["--oracle", "hivt"], "--oracle hivt"),
        (&["--models", "nn,nn"], "--models: nn is repeated"),
        (
            &["--frames", "frenet,frenet"],
            "--frames: frenet is repeated",
        ),
    ] {
        let args: Vec<&str> = base.iter().copied().chain(bad.iter().copied()).collect();
        let o = frenetshift(&args, d);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{bad:?}: {}", stderr(&o));
        assert!(!d.join("r/runs").exists(), "{bad:?}: nothing ran");
    }
    let args: Vec<&str> = base
        .iter()
        .copied()
        .chain(["--seeds", "1,2", "--oracle", "nn"])
        .collect();
    let o = frenetshift(&args, d);
    assert!(o.status.success(), "{}", stderr(&o));
    let results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("r/results.json")).expect("results"))
            .expect("json");
    let rows = results["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 6);
    assert_eq!(results["seeds"], serde_json::json!([1, 2]));
    for row in rows {
        let (model, frame) = (
            row["model"].as_str().expect("model"),
            row["frame"].as_str().expect("frame"),
        );
        assert_eq!(row["seeds"], serde_json::json!([1, 2]), "{row}");
        let pair = format!("{model}-{frame}");
        assert_eq!(
            results["per_seed"][&pair].as_array().map(Vec::len),
            Some(2),
            "{pair}"
        );
        let std = row["std"]["unseen"]["min_fde"].as_f64().expect("std");
        if model == "nn" {
            // NN+map has no training randomness: its seeds agree.
            assert_eq!(std, 0.0, "{row}");
            assert!(row["shift_gap_pct"]["min_fde"].is_number(), "{row}");
            assert!(
                d.join(format!("r/runs/{pair}-seed2-oracle/oracle_b.json"))
                    .is_file()
            );
            // The gap's interval: around the row's own gap, over fold b.
            for metric in ["min_ade", "min_fde"] {
                let ci = &row["shift_gap_ci"][metric];
                let (lo, gap, hi) = (
                    ci["lo_pct"].as_f64().expect("lo"),
                    ci["gap_pct"].as_f64().expect("gap"),
                    ci["hi_pct"].as_f64().expect("hi"),
                );
                let table = row["shift_gap_pct"][metric].as_f64().expect("gap");
                assert!((gap - table).abs() < 1e-9, "{row}");
                assert!(lo <= gap && gap <= hi, "{row}");
                assert_eq!(ci["count"], row["unseen_b"]["count"], "{row}");
            }
        } else {
            assert!(row.get("shift_gap_pct").is_none(), "{row}");
        }
        if frame == "frenet" {
            let ci = &row["diff_ci"];
            assert_eq!(ci["against"], "argo-nt", "{row}");
            let (lo, mean, hi) = (
                ci["min_fde"]["lo"].as_f64().expect("lo"),
                ci["min_fde"]["mean"].as_f64().expect("mean"),
                ci["min_fde"]["hi"].as_f64().expect("hi"),
            );
            assert!(lo <= mean && mean <= hi, "{ci}");
        } else {
            assert!(row.get("diff_ci").is_none(), "{row}");
        }
    }
    let lstm_std = rows
        .iter()
        .filter(|r| r["model"] == "lstm-ed")
        .map(|r| r["std"]["seen"]["min_fde"].as_f64().unwrap_or(0.0))
        .fold(0.0, f64::max);
    assert!(lstm_std > 0.0, "LSTM ED's seeds differ");
    let table2 = std::fs::read_to_string(d.join("r/table2.md")).expect("table2.md");
    assert!(
        table2.contains(" ± ") && table2.contains("seeds 1, 2"),
        "{table2}"
    );
    assert!(
        table2.contains("Frenét+ against the model's original frame"),
        "{table2}"
    );
    // Outputs are pinned: a file of a finished job that is gone or edited
    // (valid JSON, other numbers) is refused on re-run, naming it, and
    // `--overwrite` runs that job again to the same row.
    let same_rows = |label: &str| {
        let again: serde_json::Value =
            serde_json::from_slice(&std::fs::read(d.join("r/results.json")).expect("results"))
                .expect("json");
        for (a, b) in again["rows"].as_array().expect("rows").iter().zip(rows) {
            for (k, v) in b.as_object().expect("row") {
                assert_eq!(&a[k], v, "{label}: {k} of {}-{}", b["model"], b["frame"]);
            }
        }
    };
    let overwrite: Vec<&str> = args.iter().copied().chain(["--overwrite"]).collect();
    let errors = d.join("r/runs/nn-frenet-seed1-oracle/oracle_b_errors.json");
    std::fs::remove_file(&errors).expect("errors file");
    let o = frenetshift(&args, d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("oracle_b_errors.json: missing, though")
            && stderr(&o).contains("--overwrite"),
        "{}",
        stderr(&o)
    );
    let predictions = d.join("r/predictions/nn-cartesian-seed2-test/predictions.json");
    let kept = std::fs::read_to_string(&predictions).expect("predictions");
    let mut edited: serde_json::Value = serde_json::from_str(&kept).expect("json");
    let first = &mut edited["scenarios"][0]["modes"][0][0][0];
    *first = serde_json::json!(first.as_f64().expect("x") + 2.0);
    std::fs::write(&predictions, edited.to_string()).expect("edit predictions");
    let o = frenetshift(&overwrite, d);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        log.contains("predictions.json: changed since the step wrote it")
            && log.contains("oracle_b_errors.json: missing")
            && log.matches("--overwrite, rebuilding").count() == 2,
        "{log}"
    );
    assert!(errors.is_file());
    assert_eq!(
        std::fs::read_to_string(&predictions).expect("predictions"),
        kept,
        "rebuilt to the same predictions"
    );
    same_rows("rebuilt");
    // An oracle trained on fold a: `predict --split test` scores fold b only,
    // the same scenarios its shift-gap row used, and says so.
    let oracle = "r/runs/nn-frenet-seed2-oracle";
    let o = frenetshift(
        &[
            "predict", "--run", oracle, "--bench", "bench", "--split", "test", "--out", "po",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("fold-b test scenarios only"),
        "{}",
        stderr(&o)
    );
    let scored: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("po/predictions.json")).expect("predictions"))
            .expect("json");
    let gap: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.join(format!("{oracle}/oracle_b.json"))).expect("oracle_b"),
    )
    .expect("json");
    assert_eq!(scored["split"], "test-fold-b");
    assert_eq!(
        scored["scenarios"].as_array().map(|a| a.len() as u64),
        gap["count"].as_u64(),
        "{gap}"
    );
}
