//! The pipeline as a library: a small experiment over two seeds with oracles
//! gives every row its shift gap with an interval and the Frenét+ difference
//! against the model's own frame; run again, it trains nothing and gives the
//! same rows; a plan that cannot run is refused before any work.

use std::path::Path;
use std::sync::Mutex;

use experiment::pipeline::{ExperimentSpec, run_experiment};
use prep::Frame;
use scene::DatasetKind;
use scene::dataset::ReadOptions;

/// A shift benchmark of 400 synthetic scenarios in `dir/bench`.
fn bench(dir: &Path) -> std::path::PathBuf {
    let synth_dir = dir.join("synth");
    let config = synth::SynthConfig {
        scenarios: 400,
        seed: 3,
        ..synth::SynthConfig::default()
    };
    synth::write_dataset(&synth_dir, &config, false).expect("synth");
    let data = synth_dir.join("data");
    let read = ReadOptions::for_dir(&data, DatasetKind::Av1, None).expect("maps");
    let (records, failures) =
        experiment::dataset::collect_records(&data, DatasetKind::Av1, &read).expect("records");
    assert!(failures.is_empty(), "{failures:?}");
    let bench = dir.join("bench");
    let split = shift::SplitConfig {
        seed: 3,
        ..shift::SplitConfig::default()
    };
    experiment::dataset::write_bench(records, &split, shift::ReadSpec::default(), &bench)
        .expect("split");
    bench
}

#[test]
fn two_seeds_with_oracles_give_gaps_with_intervals_and_resume_to_the_same_rows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = ExperimentSpec {
        bench: bench(dir.path()),
        out: dir.path().join("report"),
        models: vec!["nn".into(), "lstm-ed".into()],
        frames: Frame::ALL.to_vec(),
        config: serde_json::json!({"epochs": 1, "seed": 2}),
        overwrite: false,
        oracle: vec!["nn".into(), "lstm-ed".into()],
        seeds: vec![1, 2],
        about: Vec::new(),
    };
    let lines = Mutex::new(Vec::<String>::new());
    let log = |l: &str| lines.lock().expect("log").push(l.to_string());
    let first = run_experiment(&spec, &log).expect("experiment");
    assert_eq!(first.rows.len(), 2 * Frame::ALL.len());
    for row in &first.rows {
        let name = format!("{}-{}", row.model, row.frame);
        assert_eq!(row.seeds, vec![1, 2], "{name}");
        assert!(row.std.is_some(), "{name}: no std over seeds");
        let gap = row.shift_gap_pct.expect("a shift gap");
        let ci = row.shift_gap_ci.expect("an interval for the gap");
        assert!(gap.min_fde.is_finite(), "{name}");
        assert_eq!(ci.min_fde.gap_pct, gap.min_fde, "{name}");
        assert!(ci.min_fde.lo_pct <= ci.min_fde.hi_pct, "{name}: {ci:?}");
        // Frenét+ against the model's own frame (argo-nt for both).
        assert_eq!(
            row.diff_ci.is_some(),
            row.frame == "frenet",
            "{name}: {:?}",
            row.diff_ci
        );
    }
    let results: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(spec.out.join("results.json")).expect("results.json"),
    )
    .expect("json");
    assert_eq!(
        results["per_seed"]["nn-frenet"].as_array().map(Vec::len),
        Some(2)
    );
    assert!(first.page.is_file());
    assert!(first.figures.iter().all(|f| f.is_file()));

    lines.lock().expect("log").clear();
    let again = run_experiment(&spec, &log).expect("resumed");
    let said = lines.lock().expect("log").clone();
    let reused = said
        .iter()
        .filter(|l| l.ends_with("already done (same config)"))
        .count();
    // Every pair and oracle run: 2 models × 3 frames × 2 seeds, twice.
    assert_eq!(reused, 24, "{said:#?}");
    assert_eq!(
        serde_json::to_value(&again.rows).expect("rows"),
        serde_json::to_value(&first.rows).expect("rows")
    );
}

#[test]
fn a_plan_that_cannot_run_is_refused_before_the_benchmark_is_read() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = ExperimentSpec {
        bench: dir.path().join("no-such-bench"),
        out: dir.path().join("report"),
        models: vec!["nn".into(), "no-such-model".into()],
        frames: vec![Frame::Frenet],
        config: serde_json::json!({}),
        overwrite: false,
        oracle: Vec::new(),
        seeds: Vec::new(),
        about: Vec::new(),
    };
    let err = run_experiment(&spec, &|_| {}).expect_err("unknown model");
    assert!(err.to_string().contains("no-such-model"), "{err}");
    let bad_config = ExperimentSpec {
        models: vec!["lstm-ed".into()],
        config: serde_json::json!({"epochs": 0}),
        ..spec.clone()
    };
    let err = run_experiment(&bad_config, &|_| {}).expect_err("epochs 0");
    assert!(err.to_string().contains("epochs"), "{err}");
    let no_frames = ExperimentSpec {
        frames: Vec::new(),
        models: vec!["nn".into()],
        ..spec
    };
    let err = run_experiment(&no_frames, &|_| {}).expect_err("no frame");
    assert!(err.to_string().contains("at least one"), "{err}");
    assert!(!dir.path().join("report").exists(), "nothing written");
}

#[test]
fn the_routes_frame_trains_every_model_kind_through_the_seam_and_reports_its_route_choice() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = ExperimentSpec {
        bench: bench(dir.path()),
        out: dir.path().join("report"),
        models: vec!["nn".into(), "lstm-ed".into()],
        frames: vec![Frame::Frenet, Frame::FrenetRoutes],
        config: serde_json::json!({"epochs": 1, "seed": 2}),
        overwrite: false,
        oracle: vec!["nn".into()],
        seeds: Vec::new(),
        about: Vec::new(),
    };
    let result = run_experiment(&spec, &|_| {}).expect("experiment");
    assert_eq!(result.rows.len(), 4);
    for row in &result.rows {
        let name = format!("{}-{}", row.model, row.frame);
        assert!(
            row.unseen.min_fde.is_finite() && row.seen.count > 0,
            "{name}"
        );
        if row.frame == "frenet-routes" {
            let diff = row.diff_ci.as_ref().expect("routes against Frenét+");
            assert_eq!(diff.against, "frenet", "{name}");
            let run = spec.out.join("runs").join(&name);
            let classifier: prep::routes::RouteClassifier = serde_json::from_str(
                &std::fs::read_to_string(run.join("routes.json")).expect("routes.json"),
            )
            .expect("a route classifier");
            assert_eq!(classifier.weights.len(), prep::routes::FEATURES);
            assert!(classifier.weights.iter().all(|w| w.is_finite()));
        }
        if row.model == "nn" {
            assert!(row.shift_gap_pct.is_some(), "{name}: the oracle's gap");
        }
    }
    let diagnostics = std::fs::read_to_string(spec.out.join("diagnostics.md")).expect("md");
    assert!(
        diagnostics.contains("## Route choice (frenet-routes)"),
        "{diagnostics}"
    );
    let results: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(spec.out.join("results.json")).expect("results.json"),
    )
    .expect("json");
    let choice = results["route_choice"].as_array().expect("route choice");
    assert_eq!(choice.len(), 2, "seen and unseen");
    for side in choice {
        let top1 = side[1]["top1"].as_f64().expect("top1");
        let top2 = side[1]["top2"].as_f64().expect("top2");
        assert!((0.0..=1.0).contains(&top1) && top1 <= top2, "{side}");
    }
}
