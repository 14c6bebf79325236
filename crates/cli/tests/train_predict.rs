//! `frenetshift models`, `train` and `predict` on a tiny benchmark.

mod support;
use support::{frenetshift, stderr};

#[test]
fn train_and_predict_both_baselines_on_a_tiny_benchmark() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let run = |args: &[&str]| {
        let o = frenetshift(args, d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    run(&["synth", "--out", "syn", "--scenarios", "300", "--seed", "5"]);
    run(&["split", "--data", "syn/data", "--out", "bench"]);
    let trained = run(&[
        "train", "--bench", "bench", "--model", "lstm-ed", "--frame", "frenet", "--epochs", "2",
        "--out", "lstm",
    ]);
    assert!(trained.contains("epoch   2:"), "{trained}");
    for f in [
        "run.json",
        "config.json",
        "metrics.jsonl",
        "best.model",
        "last.model",
        "last.optim",
        "state.json",
    ] {
        assert!(d.join("lstm").join(f).is_file(), "missing {f}");
    }
    // Resuming a finished run trains nothing more.
    let again = run(&[
        "train", "--bench", "bench", "--model", "lstm-ed", "--frame", "frenet", "--epochs", "2",
        "--out", "lstm",
    ]);
    assert_eq!(again.matches("epoch ").count(), 2, "{again}");
    let predicted = run(&[
        "predict", "--run", "lstm", "--bench", "bench", "--split", "test", "--out", "pred",
    ]);
    assert!(predicted.contains("K=6: minADE"), "{predicted}");
    let p: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.join("pred/predictions.json")).expect("predictions"),
    )
    .expect("json");
    let first = &p["scenarios"][0];
    assert!(!first["modes"].as_array().expect("modes").is_empty());
    assert_eq!(first["ground_truth"].as_array().expect("gt").len(), 30);
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("pred/metrics.json")).expect("metrics"))
            .expect("json");
    assert!(
        m["k6"]["all"]["min_fde"]
            .as_f64()
            .expect("minFDE")
            .is_finite()
    );

    run(&[
        "train",
        "--bench",
        "bench",
        "--model",
        "nn",
        "--frame",
        "cartesian",
        "--out",
        "nn",
    ]);
    let nn = run(&[
        "predict", "--run", "nn", "--bench", "bench", "--split", "val", "--out", "nn-pred",
    ]);
    assert!(nn.contains("{6: "), "NN gives 6 modes: {nn}");
    // The same files split with other unseen domains: its test set holds the
    // run's training scenarios, so scoring there is refused, naming them.
    run(&[
        "split", "--data", "syn/data", "--out", "other", "--unseen", "0,1,2",
    ]);
    let o = frenetshift(
        &[
            "predict", "--run", "nn", "--bench", "other", "--split", "test", "--out", "leak",
        ],
        d,
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("training or validation set of nn"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("leak/predictions.json").exists());
    // The run's own folder split again with other unseen domains: refused too.
    run(&[
        "split", "--data", "syn/data", "--out", "bench", "--unseen", "0,1,2",
    ]);
    let o = frenetshift(
        &[
            "predict", "--run", "nn", "--bench", "bench", "--split", "test", "--out", "leak",
        ],
        d,
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("its manifest changed since"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn models_lists_the_registry_and_bad_configs_are_usage_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let o = frenetshift(&["models", "--json"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let names: Vec<&str> = v
        .as_array()
        .expect("array")
        .iter()
        .filter_map(|m| m["name"].as_str())
        .collect();
    assert_eq!(names, vec!["nn", "lstm-ed", "hivt", "lanegcn", "wimp"]);
    let lstm = &v[1]["presets"][0];
    // 2→8 embedding, LSTM 8→16, twice, and the 16→2 head.
    let lstm_params = (2 * 8 + 8) * 2 + 2 * 4 * (8 * 16 + 16 * 16 + 2 * 16) + (16 * 2 + 2);
    assert_eq!(lstm["parameters"], lstm_params, "{lstm}");

    // A bad config value: exit 2 and the field's name, before any data is read.
    std::fs::write(d.join("bad.json"), r#"{"model": {"hidden": 0}}"#).expect("write");
    let o = frenetshift(
        &[
            "train", "--bench", "nowhere", "--model", "lstm-ed", "--config", "bad.json", "--out",
            "run",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("bad.json: ") && stderr(&o).contains("model.hidden"),
        "{}",
        stderr(&o)
    );
    let o = frenetshift(
        &[
            "train", "--bench", "nowhere", "--model", "gpt", "--out", "run",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("lstm-ed"), "{}", stderr(&o));
}
