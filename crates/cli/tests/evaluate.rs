//! `frenetshift evaluate` on predictions made outside: scored as recomputed
//! by hand, from any working directory (the strict reading of the file is in
//! `evaluate_strict.rs`).

use std::path::Path;

mod support;
use support::{agent_track, frenetshift, small_bench, stderr, write};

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
