//! End-to-end tests of the `frenetshift` binary in a temporary directory.

use std::path::Path;
use std::process::{Command, Output};

fn frenetshift(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_frenetshift"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run frenetshift")
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).expect("write fixture");
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn frenet_command_round_trips_through_csv() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    write(d, "path.csv", "x,y\n0,0\n0,10\n0,20\n10,20\n");
    write(d, "points.csv", "y,x\n5,-1\n22,-3\n-2,0.5\n25,12\n");
    let o = frenetshift(
        &[
            "frenet",
            "--path",
            "path.csv",
            "--points",
            "points.csv",
            "--out",
            "sd.csv",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let sd = std::fs::read_to_string(d.join("sd.csv")).expect("output");
    let lines: Vec<&str> = sd.lines().collect();
    assert_eq!(lines.len(), 5, "{sd}");
    assert_eq!(lines[0], "s,d,status");
    assert_eq!(lines[1], "5,1,interior");
    assert!(lines[3].ends_with(",before_start"), "{sd}");
    assert!(lines[4].ends_with(",after_end"), "{sd}");

    // Back to x,y with --inverse, printed to stdout.
    let o = frenetshift(
        &[
            "frenet",
            "--path",
            "path.csv",
            "--points",
            "sd.csv",
            "--inverse",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let xy = String::from_utf8(o.stdout).expect("utf8");
    let rows: Vec<(f64, f64)> = xy
        .lines()
        .skip(1)
        .map(|l| {
            let (x, y) = l.split_once(',').expect("two columns");
            (x.parse().expect("x"), y.parse().expect("y"))
        })
        .collect();
    let expected = [(-1.0, 5.0), (-3.0, 22.0), (0.5, -2.0), (12.0, 25.0)];
    assert_eq!(rows.len(), expected.len());
    for (got, want) in rows.iter().zip(expected) {
        assert!(
            (got.0 - want.0).abs() < 1e-12 && (got.1 - want.1).abs() < 1e-12,
            "{got:?} vs {want:?}"
        );
    }
}

#[test]
fn malformed_csv_names_file_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    write(d, "path.csv", "x,y\n0,0\n10,0\n");
    write(d, "bad_value.csv", "x,y\n1,2\n3,abc\n");
    write(d, "no_column.csv", "x,z\n1,2\n");
    write(d, "nan.csv", "x,y\n1,NaN\n");
    write(d, "short_path.csv", "x,y\n1,1\n1,1\n");

    let cases = [
        (
            vec!["--points", "bad_value.csv"],
            "bad_value.csv line 3: column 'y': 'abc'",
        ),
        (
            vec!["--points", "no_column.csv"],
            "no_column.csv line 1: missing column 'y'",
        ),
        (
            vec!["--points", "nan.csv"],
            "nan.csv line 2: column 'y': 'NaN' is not a finite number",
        ),
        (vec!["--points", "missing.csv"], "cannot open missing.csv"),
    ];
    for (extra, message) in cases {
        let mut args = vec!["frenet", "--path", "path.csv"];
        args.extend(extra);
        let o = frenetshift(&args, d);
        assert!(!o.status.success());
        assert!(
            stderr(&o).contains(message),
            "expected '{message}' in: {}",
            stderr(&o)
        );
    }
    let o = frenetshift(
        &["frenet", "--path", "short_path.csv", "--points", "nan.csv"],
        d,
    );
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("short_path.csv") && err.contains("at least 2 distinct points"),
        "{err}"
    );
    // Nothing is written when the command fails.
    let o = frenetshift(
        &[
            "frenet",
            "--path",
            "path.csv",
            "--points",
            "bad_value.csv",
            "--out",
            "o.csv",
        ],
        d,
    );
    assert!(!o.status.success());
    assert!(!d.join("o.csv").exists());
}

#[test]
fn bench_frenet_json_has_the_documented_keys() {
    let dir = tempfile::tempdir().expect("tempdir");
    let o = frenetshift(
        &[
            "bench",
            "frenet",
            "--points",
            "5000",
            "--repeats",
            "1",
            "--json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    for key in [
        "forward_pts_per_s",
        "inverse_pts_per_s",
        "brute_force_pts_per_s",
        "roundtrip_mean_m",
        "roundtrip_max_m",
        "nan_count",
    ] {
        assert!(v[key].is_number(), "missing {key} in {v}");
    }
    assert_eq!(v["nan_count"], 0);
    assert_eq!(v["sweep_mismatch_count"], 0);
    assert_eq!(v["points"], 5000);
    assert!(v["roundtrip_max_m"].as_f64().expect("number") < 1e-6);
}

fn toy_av1_csv(agent: &str) -> String {
    let mut s = String::from("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n");
    for k in 0..50 {
        let t = 100.0 + 0.1 * k as f64;
        s += &format!("{t},av,AV,{},1,PIT\n{t},a,{agent},{},2,PIT\n", k, 2 * k);
    }
    s
}

#[test]
fn scan_reports_failures_and_exit_codes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    std::fs::create_dir(d.join("data")).expect("mkdir");
    for k in 0..3 {
        write(&d.join("data"), &format!("{k}.csv"), &toy_av1_csv("AGENT"));
    }
    let o = frenetshift(&["scan", "data", "--json"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["scenarios_ok"], 3);
    assert_eq!(v["scenarios_failed"], 0);
    assert!(v["scenarios_per_s"].as_f64().expect("number") > 0.0);
    assert_eq!(v["failures"], serde_json::json!([]));

    write(&d.join("data"), "1.csv", &toy_av1_csv("OTHERS"));
    write(&d.join("data"), "2.csv", "TIMESTAMP,TRACK_ID\n");
    let o = frenetshift(&["scan", "data", "--format", "av1", "--json"], d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["scenarios_ok"], 1);
    assert_eq!(v["scenarios_failed"], 2);
    let failures = v["failures"].as_array().expect("list");
    assert!(
        failures[0]["file"]
            .as_str()
            .expect("file")
            .ends_with("1.csv")
    );
    assert!(
        failures[0]["error"]
            .as_str()
            .expect("error")
            .contains("exactly one AGENT")
    );
    assert!(
        failures[1]["file"]
            .as_str()
            .expect("file")
            .ends_with("2.csv")
    );
    assert!(
        failures[1]["error"]
            .as_str()
            .expect("error")
            .contains("missing column")
    );

    // Text output names every failure too.
    let o = frenetshift(&["scan", "data"], d);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("2 files failed") && text.contains("1.csv") && text.contains("2.csv"),
        "{text}"
    );

    // Usage errors exit 2.
    assert_eq!(
        frenetshift(&["scan", "no-such-dir"], d).status.code(),
        Some(2)
    );
    assert_eq!(
        frenetshift(&["scan", "data", "--format", "xyz"], d)
            .status
            .code(),
        Some(2)
    );
    // A map folder without this city's map: every scenario fails with "unknown city".
    std::fs::create_dir(d.join("maps")).expect("mkdir");
    let o = frenetshift(&["scan", "data", "--maps", "maps", "--json"], d);
    assert_eq!(o.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(
        v["failures"][0]["error"]
            .as_str()
            .expect("e")
            .contains("unknown city 'PIT'"),
        "{v}"
    );
    // A bad map file is a data error listed with the others (exit 1, JSON printed).
    write(
        &d.join("maps"),
        "MIA_1_vector_map.xml",
        "<ArgoverseVectorMap><node id=",
    );
    let o = frenetshift(&["scan", "data", "--maps", "maps", "--json"], d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let failures = v["failures"].as_array().expect("failures");
    assert!(
        failures.iter().any(|f| f["file"]
            .as_str()
            .is_some_and(|p| p.ends_with("MIA_1_vector_map.xml"))),
        "{v}"
    );
}

#[test]
fn scan_reads_the_real_sample_folders() {
    let shared = common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if !shared.is_dir() {
        eprintln!("SKIP: {} not found", shared.display());
        return;
    }
    for (sub, format, scenarios) in [
        ("argoverse1", "av1", 24),
        ("argoverse2", "av2", 3),
        ("commonroad", "commonroad", 74),
    ] {
        let o = frenetshift(
            &["scan", shared.join(sub).to_str().expect("utf8"), "--json"],
            &shared,
        );
        assert_eq!(o.status.code(), Some(0), "{sub}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        assert_eq!(v["format"], format);
        assert_eq!(v["scenarios_ok"], scenarios, "{sub}");
    }
}

#[test]
fn preprocess_resumes_and_plot_selection_writes_a_png() {
    let av2 =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/argoverse2");
    if !av2.is_dir() {
        eprintln!("SKIP: {} not found", av2.display());
        return;
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let data = av2.to_str().expect("utf8");
    let o = frenetshift(&["preprocess", "--data", data, "--out", "cache"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        out.contains("3 samples written, 0 files already done, 0 failures"),
        "{out}"
    );
    assert!(!out.contains("no usable lane"), "{out}");
    // Argoverse 1 without its city maps: every sample falls back to a straight
    // reference path, and preprocess says so.
    let av1 = av2.with_file_name("argoverse1");
    let o = frenetshift(
        &[
            "preprocess",
            "--data",
            av1.to_str().expect("utf8"),
            "--out",
            "av1",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let written = String::from_utf8_lossy(&o.stdout).into_owned();
    let n = written
        .split(" samples written")
        .next()
        .and_then(|h| h.rsplit(' ').next())
        .and_then(|n| n.parse::<usize>().ok())
        .expect("a count");
    assert!(n > 0, "{written}");
    assert!(
        written.contains(&format!("{n} of the samples written have no usable lane")),
        "{written}"
    );
    let o = frenetshift(&["preprocess", "--data", data, "--out", "cache"], d);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        out.contains("0 samples written, 3 files already done"),
        "{out}"
    );
    let frenet_dirs: Vec<_> = std::fs::read_dir(d.join("cache")).expect("cache").collect();
    assert_eq!(frenet_dirs.len(), 1);
    let o = frenetshift(
        &[
            "preprocess",
            "--data",
            data,
            "--out",
            "cache",
            "--frame",
            "cartesian",
        ],
        d,
    );
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(
        std::fs::read_dir(d.join("cache")).expect("cache").count(),
        2,
        "one folder per config"
    );

    let scenario = av2
        .join("0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca")
        .join("scenario_0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca.parquet");
    let o = frenetshift(
        &[
            "plot-selection",
            scenario.to_str().expect("utf8"),
            "--out",
            "fig.png",
            "--size",
            "400x300",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(d.join("fig.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // Width and height from the IHDR chunk.
    assert_eq!(
        u32::from_be_bytes([png[16], png[17], png[18], png[19]]),
        400
    );
    assert_eq!(
        u32::from_be_bytes([png[20], png[21], png[22], png[23]]),
        300
    );
    let o = frenetshift(&["plot-selection", "nothing.txt", "--out", "x.png"], d);
    assert!(!o.status.success());
}

#[test]
fn synth_then_split_then_assign() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let o = frenetshift(&["synth", "--out", "none", "--interaction-files", "0"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!d.join("none").exists(), "nothing written");
    // Five scenarios in two domains leave no validation scenario: split says
    // so (its manifest still serves `--assign` and the figures).
    let o = frenetshift(
        &["synth", "--out", "syn5", "--scenarios", "5", "--seed", "3"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    // No INTERACTION release beside Argoverse 1 CSVs, and auto-detection refuses
    // a folder that holds two formats instead of reading one of them.
    let o = frenetshift(&["synth", "--out", "syn5", "--interaction-files", "1"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("already holds an Argoverse 1 synth"),
        "{}",
        stderr(&o)
    );
    assert!(!d.join("syn5/recorded_trackfiles").exists());
    std::fs::create_dir(d.join("mixed")).expect("mkdir");
    std::fs::copy(d.join("syn5/data/0.csv"), d.join("mixed/0.csv")).expect("copy");
    std::fs::write(d.join("mixed/scene.xml"), "<commonRoad/>").expect("write");
    let o = frenetshift(&["scan", "mixed"], d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("more than one format (1 av1 file, e.g. ")
            && stderr(&o).contains("mixed/scene.xml"),
        "{}",
        stderr(&o)
    );
    let o = frenetshift(&["scan", "mixed", "--format", "av1"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    // An Argoverse 1 city map beside the CSVs is no CommonRoad file.
    std::fs::remove_file(d.join("mixed/scene.xml")).expect("rm");
    std::fs::write(
        d.join("mixed/pruned_argoverse_MIA_10316_vector_map.xml"),
        "<NonExistent/>",
    )
    .expect("write");
    let o = frenetshift(&["scan", "mixed"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("(av1)"), "{out}");
    let o = frenetshift(
        &[
            "split",
            "--data",
            "syn5",
            "--out",
            "b5",
            "--domains",
            "2",
            "--unseen",
            "1",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: the split leaves no scenario in val"),
        "{}",
        stderr(&o)
    );
    let o = frenetshift(
        &["synth", "--out", "syn", "--scenarios", "240", "--seed", "3"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = frenetshift(&["scan", "syn", "--json"], d);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["scenarios_ok"], 240);
    let o = frenetshift(&["split", "--data", "syn", "--out", "bench"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "manifest.json",
        "table1.md",
        "table1.csv",
        "domains.png",
        "overlap.png",
        "city_mix.csv",
    ] {
        assert!(d.join("bench").join(f).is_file(), "missing {f}");
    }
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("bench/manifest.json")).expect("manifest"))
            .expect("json");
    let scenarios = m["scenarios"].as_array().expect("scenarios");
    assert_eq!(scenarios.len(), 240);
    for key in ["id", "file", "domain", "split"] {
        assert!(!scenarios[0][key].is_null(), "entry lacks {key}");
    }
    assert_eq!(m["feature_names"].as_array().expect("names").len(), 21);
    assert_eq!(m["centers"].as_array().expect("centers").len(), 10);
    let csv = std::fs::read_to_string(d.join("bench/table1.csv")).expect("csv");
    assert!(
        csv.starts_with("subset,domains,scenarios,share_percent\ntrain,"),
        "{csv}"
    );
    // Re-assigning the same data reproduces every domain.
    let o = frenetshift(
        &[
            "split",
            "--data",
            "syn",
            "--out",
            "again",
            "--assign",
            "bench/manifest.json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let a: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("again/assigned.json")).expect("assigned"))
            .expect("json");
    let domain_of: std::collections::HashMap<&str, &serde_json::Value> = scenarios
        .iter()
        .map(|e| (e["id"].as_str().expect("id"), &e["domain"]))
        .collect();
    for e in a["scenarios"].as_array().expect("list") {
        assert_eq!(&e["domain"], domain_of[e["id"].as_str().expect("id")]);
    }
    // Too few scenarios for 10 domains is a clear error.
    let av2 =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/argoverse2");
    if av2.is_dir() {
        let data = av2.to_str().expect("utf8");
        let o = frenetshift(&["split", "--data", data, "--out", "av2"], d);
        assert!(!o.status.success());
        assert!(
            stderr(&o).contains("cannot form 10 domains"),
            "{}",
            stderr(&o)
        );
        let o = frenetshift(
            &[
                "split",
                "--data",
                data,
                "--out",
                "av2",
                "--domains",
                "3",
                "--unseen",
                "2",
            ],
            d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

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
fn bench_train_times_the_graph_models_against_lstm_ed() {
    let dir = tempfile::tempdir().expect("tempdir");
    for model in ["hivt", "lanegcn", "wimp"] {
        let o = frenetshift(
            &[
                "bench",
                "train",
                "--model",
                model,
                "--frame",
                "frenet",
                "--scenarios",
                "40",
                "--steps",
                "2",
                "--batch",
                "4",
                "--json",
            ],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        assert_eq!(v["model"], model);
        assert!(v["scenarios"].as_u64().is_some_and(|n| n > 0), "{v}");
        for part in ["timing", "baseline"] {
            assert_eq!(v[part]["steps"], 2, "{v}");
            for rate in ["samples_per_s", "prepare_samples_per_s"] {
                assert!(v[part][rate].as_f64().is_some_and(|x| x > 0.0), "{v}");
            }
        }
        assert!(
            v["timing"]["parameters"]
                .as_u64()
                .is_some_and(|p| p > 100_000)
        );
    }
    // A model without training is a usage error.
    let o = frenetshift(&["bench", "train", "--model", "nn"], dir.path());
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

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
    assert_eq!(rows.len(), 15, "5 models x 3 frames");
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
    // Every pair and NN+map's three oracles.
    assert_eq!(
        again.matches("already done").count(),
        rows.len() + 3,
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
    assert_eq!(log.matches("already done").count(), rows.len() + 2, "{log}");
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
    assert_eq!(
        added.matches("already done").count(),
        rows.len() + 3,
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

/// `split --maps` is recorded in the manifest, and the later steps read the
/// maps from there: without it they found no map beside the data, trained
/// without lanes and diagnosed nothing, without a word.
#[test]
fn split_records_its_map_folder_for_the_later_steps() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let o = frenetshift(
        &["synth", "--out", "syn", "--scenarios", "160", "--seed", "4"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::rename(d.join("syn/map_files"), d.join("city maps")).expect("move the maps");
    let o = frenetshift(&["split", "--data", "syn", "--out", "bench"], d);
    assert!(!o.status.success(), "no map beside the data: refused");
    let o = frenetshift(
        &[
            "split",
            "--data",
            "syn",
            "--maps",
            "city maps",
            "--out",
            "bench",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("bench/manifest.json")).expect("manifest"),
    )
    .expect("json");
    let maps = manifest["read"]["maps"].as_str().expect("read.maps");
    assert!(
        Path::new(maps).is_absolute() && maps.ends_with("city maps"),
        "{maps}"
    );
    assert_eq!(manifest["read"]["window"], "2+3");
    let o = frenetshift(&["diagnose", "--bench", "bench"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(!out.contains("not diagnosed"), "{out}");
}

/// The preprocess cache resumes only files that did not change since, read
/// with the same windows: a rewritten dataset or another `--window` is
/// recomputed, not served stale.
#[test]
fn preprocess_recomputes_changed_files_and_other_windows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let run = |args: &[&str]| {
        let o = frenetshift(args, d);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let synth = |seed: &str| {
        run(&[
            "synth",
            "--out",
            "syn",
            "--scenarios",
            "5",
            "--seed",
            seed,
            "--overwrite",
        ])
    };
    let prep = |extra: &[&str]| {
        let mut args = vec!["preprocess", "--data", "syn", "--out", "cache"];
        args.extend_from_slice(extra);
        run(&args)
    };
    synth("1");
    assert!(prep(&[]).contains("5 samples written, 0 files already done"));
    assert!(prep(&[]).contains("0 samples written, 5 files already done"));
    synth("2");
    let out = prep(&[]);
    assert!(
        out.contains("5 samples written, 0 files already done"),
        "{out}"
    );
    // Windows do not change Argoverse samples: still done.
    let out = prep(&["--window", "1+3"]);
    assert!(
        out.contains("0 samples written, 5 files already done"),
        "{out}"
    );
    // For CommonRoad another window is another set of samples, kept beside
    // the first: both resume.
    let cr =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/commonroad");
    if cr.is_dir() {
        let cr = cr.to_str().expect("utf8");
        let prep_cr = |extra: &[&str]| {
            let mut args = vec!["preprocess", "--data", cr, "--out", "crcache"];
            args.extend_from_slice(extra);
            let o = frenetshift(&args, d);
            String::from_utf8_lossy(&o.stdout).into_owned()
        };
        let first = prep_cr(&[]);
        assert!(first.contains(" 0 files already done"), "{first}");
        let other = prep_cr(&["--window", "1+3"]);
        assert!(other.contains(" 0 files already done"), "{other}");
        assert_ne!(
            first.split(" samples").next(),
            other.split(" samples").next(),
            "other windows, other counts: {first} / {other}"
        );
        for extra in [&[][..], &["--window", "1+3"]] {
            let again = prep_cr(extra);
            assert!(again.contains("0 samples written"), "{extra:?}: {again}");
        }
    }
    // A bad normalizer config is one error before anything is read or made,
    // and a config naming another frame than --frame is refused.
    for (config, says) in [
        (r#"{"top_k": 0}"#, "top_k"),
        (r#"{"frame": "cartesian"}"#, "--frame is frenet"),
    ] {
        write(d, "n.json", config);
        let o = frenetshift(
            &[
                "preprocess",
                "--data",
                "syn",
                "--config",
                "n.json",
                "--out",
                "bad",
            ],
            d,
        );
        assert_eq!(o.status.code(), Some(2), "{config}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{config}: {}", stderr(&o));
        assert_eq!(stderr(&o).matches("n.json").count(), 1, "{}", stderr(&o));
        assert!(!d.join("bad").exists(), "{config}: nothing made");
    }
}

/// A 160-scenario synthetic benchmark (seed 4) split into `d/bench`.
fn small_bench(d: &Path) {
    let o = frenetshift(
        &["synth", "--out", "syn", "--scenarios", "160", "--seed", "4"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = frenetshift(&["split", "--data", "syn", "--out", "bench"], d);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `evaluate` scores predictions made outside (here: stand still at the last
/// observed position) exactly as recomputed by hand, from any working
/// directory, and names the scenarios a predictions file lacks.
#[test]
fn evaluate_scores_outside_predictions_and_names_missing_ones() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    small_bench(d);
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("bench/manifest.json")).expect("manifest"))
            .expect("json");
    let (mut scenarios, mut fde_sum) = (Vec::new(), 0.0);
    for e in m["scenarios"].as_array().expect("scenarios") {
        if e["split"] != "test" {
            continue;
        }
        let file = e["file"].as_str().expect("file");
        assert!(Path::new(file).is_absolute(), "absolute paths: {file}");
        let track = agent_track(Path::new(file));
        let last = track[19];
        fde_sum += (last[0] - track[49][0]).hypot(last[1] - track[49][1]);
        scenarios.push(serde_json::json!({"id": e["id"], "modes": [vec![last; 30]]}));
    }
    let n = scenarios.len();
    assert!(n > 0, "a test split");
    write(
        d,
        "pred.json",
        &serde_json::json!({"k": 6, "scenarios": scenarios}).to_string(),
    );
    let evaluate = |predictions: &str, out: &str| {
        frenetshift(
            &[
                "evaluate",
                "--bench",
                "bench",
                "--split",
                "test",
                "--predictions",
                predictions,
                "--out",
                out,
            ],
            d,
        )
    };
    std::fs::create_dir(d.join("elsewhere")).expect("dir");
    let o = frenetshift(
        &[
            "evaluate",
            "--bench",
            "../bench",
            "--split",
            "test",
            "--predictions",
            "../pred.json",
            "--out",
            "ev",
        ],
        &d.join("elsewhere"),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let metrics: serde_json::Value = serde_json::from_slice(
        &std::fs::read(d.join("elsewhere/ev/metrics.json")).expect("metrics"),
    )
    .expect("json");
    assert_eq!(metrics["k6"]["all"]["count"], n);
    let min_fde = metrics["k6"]["all"]["min_fde"].as_f64().expect("min_fde");
    assert!((min_fde - fde_sum / n as f64).abs() < 1e-9, "{min_fde}");
    // One scenario left out: an error naming it, exit 1.
    let first = scenarios[0]["id"].as_str().expect("id").to_string();
    write(
        d,
        "short.json",
        &serde_json::json!({"k": 6, "scenarios": scenarios[1..]}).to_string(),
    );
    let o = evaluate("short.json", "ev2");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 scenario(s) of test have no prediction"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains(&first), "{}", stderr(&o));
    // A mode longer than the ground truth: the error names the scenario, the
    // mode and the predictions file.
    let mut long = scenarios.clone();
    long[0]["modes"][0]
        .as_array_mut()
        .expect("mode")
        .push(serde_json::json!([0.0, 0.0]));
    write(
        d,
        "long.json",
        &serde_json::json!({"k": 6, "scenarios": long}).to_string(),
    );
    let o = evaluate("long.json", "ev3");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains(&format!("scenario {first}: trajectory 0 has 31 points"))
            && e.contains("long.json"),
        "{e}"
    );
    // An --out whose predictions.json is the input: refused (exit 2), the
    // input untouched.
    let before = std::fs::read(d.join("elsewhere/ev/predictions.json")).expect("scored");
    let o = evaluate("elsewhere/ev/predictions.json", "elsewhere/ev");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("would overwrite"), "{}", stderr(&o));
    #[cfg(unix)]
    {
        // Also through a link to the folder.
        std::os::unix::fs::symlink(d.join("elsewhere/ev"), d.join("ev-link")).expect("symlink");
        let o = evaluate("elsewhere/ev/predictions.json", "ev-link");
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    }
    let after = std::fs::read(d.join("elsewhere/ev/predictions.json")).expect("scored");
    assert_eq!(before, after);
}

/// The focal (AGENT) track of an Argoverse 1 CSV, in timestamp order: parsed here
/// by hand, sharing no code with the readers.
fn agent_track(file: &Path) -> Vec<[f64; 2]> {
    let text = std::fs::read_to_string(file).expect("csv");
    let mut rows: Vec<(f64, [f64; 2])> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f.get(2) == Some(&"AGENT")).then(|| {
                let v = |i: usize| f[i].parse::<f64>().expect("number");
                (v(0), [v(3), v(4)])
            })
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows.into_iter().map(|r| r.1).collect()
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

/// Runs the command with its stdout already closed by the reader (as `| head -0`).
fn with_closed_stdout(args: &[&str], dir: &Path) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_frenetshift"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    child.wait_with_output().expect("wait")
}

#[test]
fn a_closed_stdout_never_panics() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    write(d, "lane.csv", "x,y\n0,0\n10,0\n20,5\n");
    let points: String = std::iter::once("x,y\n".to_string())
        .chain((0..5000).map(|i| format!("{},{}\n", i % 20, 1)))
        .collect();
    write(d, "points.csv", &points);
    let shared =
        common::manifest_dir(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/argoverse1");
    let mut cases: Vec<Vec<String>> = vec![
        vec!["models".into()],
        vec!["models".into(), "--json".into()],
        vec![
            "frenet".into(),
            "--path".into(),
            "lane.csv".into(),
            "--points".into(),
            "points.csv".into(),
        ],
        vec![
            "synth".into(),
            "--out".into(),
            "syn".into(),
            "--scenarios".into(),
            "30".into(),
        ],
        vec!["motion-stats".into(), "syn".into()],
        vec!["scan".into(), "syn".into()],
        vec![
            "bench".into(),
            "nn".into(),
            "--train".into(),
            "500".into(),
            "--queries".into(),
            "5".into(),
        ],
        vec!["--help".into()],
    ];
    let more: &[&[&str]] = &[
        &[
            "split",
            "--data",
            "syn/data",
            "--out",
            "b",
            "--domains",
            "3",
            "--unseen",
            "2",
        ],
        &["preprocess", "--data", "syn/data", "--out", "cache"],
        &[
            "train",
            "--bench",
            "b",
            "--model",
            "nn",
            "--frame",
            "cartesian",
            "--out",
            "r",
        ],
        &[
            "predict", "--run", "r", "--bench", "b", "--split", "test", "--out", "p",
        ],
        &[
            "experiment",
            "--bench",
            "b",
            "--models",
            "nn",
            "--frames",
            "cartesian",
            "--out",
            "e",
        ],
        &["plot-selection", "syn/data/0.csv", "--out", "sel.png"],
        &["bench", "frenet", "--points", "2000", "--repeats", "1"],
        &["bench", "av1", "--scenarios", "10", "--repeats", "1"],
        &["bench", "split", "--scenarios", "200", "--distinct", "20"],
        &[
            "bench",
            "train",
            "--scenarios",
            "20",
            "--steps",
            "1",
            "--batch",
            "4",
        ],
    ];
    cases.extend(
        more.iter()
            .map(|c| c.iter().map(|a| (*a).to_string()).collect()),
    );
    if shared.is_dir() {
        cases.push(vec![
            "scan".into(),
            shared.display().to_string(),
            "--json".into(),
        ]);
        let av2 = shared.join("../argoverse2").display().to_string();
        cases.push(vec![
            "bench".into(),
            "prep".into(),
            "--data".into(),
            av2,
            "--scenarios".into(),
            "10".into(),
            "--repeats".into(),
            "1".into(),
        ]);
    }
    for args in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = with_closed_stdout(&args, d);
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(
            matches!(o.status.code(), Some(0..=2)),
            "{args:?}: exit {:?}, {err}",
            o.status.code()
        );
        assert!(
            !err.contains("Broken pipe"),
            "{args:?} complains about the pipe: {err}"
        );
    }
    // A device is not an input file: refused at once, naming it.
    let o = frenetshift(
        &["frenet", "--path", "/dev/zero", "--points", "points.csv"],
        d,
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("/dev/zero") && stderr(&o).contains("not a regular file"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn silent_wrong_results_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let run = |args: &[&str]| frenetshift(args, d);
    // A folder with nothing of the asked format: an error saying what was looked for.
    std::fs::create_dir(d.join("empty")).expect("mkdir");
    let o = run(&["scan", "empty", "--format", "av2"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no av2 data files") && stderr(&o).contains("scenario_*.parquet"),
        "{}",
        stderr(&o)
    );

    assert!(
        run(&["synth", "--out", "syn", "--scenarios", "120", "--seed", "3"])
            .status
            .success()
    );
    // The same synth again is fine (deterministic); another seed over it is refused...
    assert!(
        run(&["synth", "--out", "syn", "--scenarios", "120", "--seed", "3"])
            .status
            .success()
    );
    let o = run(&["synth", "--out", "syn", "--scenarios", "120", "--seed", "4"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("seed: 3 → 4"), "{}", stderr(&o));
    // ... unless asked, and then the folder holds exactly the new data.
    std::fs::write(d.join("syn/notes.txt"), "mine").expect("write");
    let o = run(&[
        "synth",
        "--out",
        "syn",
        "--scenarios",
        "60",
        "--seed",
        "4",
        "--overwrite",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csvs = std::fs::read_dir(d.join("syn/data")).expect("data").count();
    let described: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("syn/synth.json")).expect("synth.json"))
            .expect("json");
    assert_eq!(
        Some(csvs as u64),
        described["scenarios"].as_u64(),
        "{described}"
    );
    assert!(
        d.join("syn/notes.txt").is_file(),
        "only synth's own files are replaced"
    );
    // `bench av1 --dir` never writes over a user's files.
    let before = std::fs::read(d.join("syn/data/0.csv")).expect("0.csv");
    let o = run(&["bench", "av1", "--scenarios", "2", "--dir", "syn/data"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not empty"), "{}", stderr(&o));
    assert_eq!(
        std::fs::read(d.join("syn/data/0.csv")).expect("0.csv"),
        before
    );

    // Unseen domains covering every domain leave nothing to train on.
    let o = run(&[
        "split",
        "--data",
        "syn/data",
        "--out",
        "b0",
        "--domains",
        "3",
        "--unseen",
        "0,1,2",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("nothing to train on"), "{}", stderr(&o));
    assert!(
        !d.join("b0").exists(),
        "a split that cannot be built leaves no folder"
    );
    // Scenarios without maps have no road features: refused, each file named.
    std::fs::create_dir(d.join("nomap")).expect("mkdir");
    for entry in std::fs::read_dir(d.join("syn/data"))
        .expect("data")
        .take(12)
    {
        let p = entry.expect("entry").path();
        std::fs::copy(&p, d.join("nomap").join(p.file_name().expect("name"))).expect("copy");
    }
    let o = run(&[
        "split",
        "--data",
        "nomap",
        "--out",
        "b1",
        "--domains",
        "2",
        "--unseen",
        "1",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no lane map"), "{}", stderr(&o));
    assert!(!d.join("b1").exists(), "a failed split leaves no folder");
    // No file loads: said as such (not as an unknown city), each failure once.
    std::fs::create_dir(d.join("allbad")).expect("mkdir");
    std::fs::write(d.join("allbad/0.csv"), "TIMESTAMP,TRACK_ID\n1,2\n").expect("write");
    let o = run(&[
        "split",
        "--data",
        "allbad",
        "--out",
        "b2",
        "--domains-by",
        "city",
        "--unseen",
        "MIA",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no scenario loaded"), "{}", stderr(&o));
    assert_eq!(
        stderr(&o).matches("allbad/0.csv").count(),
        1,
        "{}",
        stderr(&o)
    );
    assert!(!d.join("b2").exists());
    let o = run(&[
        "split",
        "--data",
        "syn/data",
        "--out",
        "b3",
        "--restarts",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for bad in [
        &["bench", "frenet", "--points", "0"][..],
        &["bench", "frenet", "--repeats", "0"],
        &["bench", "av1", "--scenarios", "0"],
    ] {
        let o = run(bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
    }

    // A run folder of another frame is not resumed.
    assert!(
        run(&[
            "split",
            "--data",
            "syn/data",
            "--out",
            "bench",
            "--domains",
            "3",
            "--unseen",
            "2"
        ])
        .status
        .success()
    );
    assert!(
        run(&[
            "train",
            "--bench",
            "bench",
            "--model",
            "nn",
            "--frame",
            "cartesian",
            "--out",
            "r"
        ])
        .status
        .success()
    );
    let o = run(&[
        "train", "--bench", "bench", "--model", "nn", "--frame", "frenet", "--out", "r",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(r#"normalizer.frame: "cartesian" → "frenet""#),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "train",
        "--bench",
        "bench",
        "--model",
        "nn",
        "--frame",
        "frenet",
        "--out",
        "r",
        "--overwrite",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A figure must be a PNG.
    let o = run(&["plot-selection", "syn/data/0.csv", "--out", "sel.jpg"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains(".png"), "{}", stderr(&o));
    // A missing folder is said plainly, not as the encoder's debug dump.
    let o = run(&["plot-selection", "syn/data/0.csv", "--out", "nodir/sel.png"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the folder nodir does not exist") && !stderr(&o).contains("Os {"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn interaction_release_scans_and_splits_by_location() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let release = d.join("INTERACTION");
    let spec = scene::interaction_synth::ReleaseSpec {
        vehicles_per_file: 40,
        duration_s: 120.0,
        ..Default::default()
    };
    scene::interaction_synth::write_release(&release, &spec).expect("release");

    let o = frenetshift(&["scan", "INTERACTION", "--json"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(report["format"], "interaction");
    assert_eq!(report["maps"], 3);
    assert!(
        report["scenarios_ok"].as_u64().expect("count") > 100,
        "{report}"
    );
    // The generated vehicles drive within 0.3 m of their lanes' centerlines.
    let median = report["lane_fit_median_m"].as_f64().expect("lane fit");
    let p95 = report["lane_fit_p95_m"].as_f64().expect("lane fit");
    assert!(median <= 0.3 && p95 <= 0.5, "{report}");

    let o = frenetshift(
        &[
            "split",
            "--data",
            "INTERACTION",
            "--out",
            "bench",
            "--domains-by",
            "location",
            "--unseen",
            "GEN_CHN_Roundabout",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.join("bench/manifest.json")).expect("manifest");
    let manifest: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert_eq!(manifest["config"]["domains_by"], "location");
    let names: Vec<&str> = manifest["domain_names"]
        .as_array()
        .expect("names")
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    assert_eq!(
        names,
        ["GEN_CHN_Roundabout", "GEN_DEU_Merge", "GEN_USA_Straight"]
    );
    assert_eq!(manifest["config"]["unseen"], serde_json::json!([0]));
    for e in manifest["scenarios"].as_array().expect("entries") {
        let unseen = e["city"] == "GEN_CHN_Roundabout";
        assert_eq!(e["split"] == "test", unseen, "{e}");
        assert_eq!(e["domain"] == 0, unseen, "{e}");
    }
    let table = std::fs::read_to_string(d.join("bench/table1.md")).expect("table");
    assert!(table.contains("| 0 GEN_CHN_Roundabout |"), "{table}");

    // A place that is not in the data is named with the ones that are.
    let o = frenetshift(
        &[
            "split",
            "--data",
            "INTERACTION",
            "--out",
            "bench2",
            "--domains-by",
            "location",
            "--unseen",
            "DR_USA_Roundabout_FT",
        ],
        d,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("GEN_DEU_Merge"), "{}", stderr(&o));
    // Geometry domains still want numbers.
    let o = frenetshift(
        &[
            "split",
            "--data",
            "INTERACTION",
            "--out",
            "bench3",
            "--unseen",
            "GEN_DEU_Merge",
        ],
        d,
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not a domain number"), "{}", stderr(&o));
}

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
        table2.contains("Frenét+ against each model's original frame"),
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
