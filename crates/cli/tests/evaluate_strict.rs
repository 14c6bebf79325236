//! `frenetshift evaluate` reads a predictions file strictly: unknown keys at
//! any level and trailing data exit 1 naming the file and the key path;
//! probabilities must be finite and non-negative (exit 1 naming the scenario),
//! and those not summing to 1 within 1e-6 are normalised with a warning naming
//! the scenario; huge ones never overflow brier-minFDE.

use std::path::Path;
use std::process::Output;

mod support;
use support::{agent_track, frenetshift, small_bench, stderr};

/// A small benchmark in `d/bench` and a valid predictions document for its
/// test split: two modes per scenario (stand still at the last observed
/// position, and 1 m east of it), no probabilities.
fn bench_and_predictions(d: &Path) -> serde_json::Value {
    small_bench(d);
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("bench/manifest.json")).expect("manifest"))
            .expect("json");
    let mut scenarios = Vec::new();
    for e in m["scenarios"].as_array().expect("scenarios") {
        if e["split"] != "test" {
            continue;
        }
        // The focal agent's position at the last observed step (20th of 50).
        let last = agent_track(Path::new(e["file"].as_str().expect("file")))[19];
        let east = [last[0] + 1.0, last[1]];
        scenarios
            .push(serde_json::json!({"id": e["id"], "modes": [vec![last; 30], vec![east; 30]]}));
    }
    assert!(!scenarios.is_empty(), "a test split");
    serde_json::json!({"k": 6, "scenarios": scenarios})
}

fn evaluate(d: &Path, file: &str, text: &str, out: &str) -> Output {
    std::fs::write(d.join(file), text).expect("write predictions");
    frenetshift(
        &[
            "evaluate",
            "--bench",
            "bench",
            "--split",
            "test",
            "--predictions",
            file,
            "--out",
            out,
        ],
        d,
    )
}

fn metrics(d: &Path, out: &str) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(d.join(out).join("metrics.json")).expect("metrics"))
        .expect("json")
}

/// Exit 1, the file and every `want` named on stderr, nothing written.
fn refused(d: &Path, o: &Output, file: &str, out: &str, want: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains(file), "names the file: {e}");
    for w in want {
        assert!(e.contains(w), "{w:?} in {e}");
    }
    assert!(!d.join(out).join("metrics.json").exists(), "{e}");
}

#[test]
fn evaluate_rejects_a_misspelt_probabilities_key_naming_its_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let mut doc = bench_and_predictions(d);
    doc["scenarios"][0]["probabilites"] = serde_json::json!([0.9, 0.1]);
    let o = evaluate(d, "misspelt.json", &doc.to_string(), "ev");
    refused(
        d,
        &o,
        "misspelt.json",
        "ev",
        &["at scenarios[0].probabilites: unknown field `probabilites`"],
    );
}

#[test]
fn evaluate_rejects_an_uppercase_k_instead_of_defaulting_to_6() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let mut doc = bench_and_predictions(d);
    let o = doc.as_object_mut().expect("object");
    o.remove("k");
    o.insert("K".into(), 1.into());
    let o = evaluate(d, "upper-k.json", &doc.to_string(), "ev");
    refused(d, &o, "upper-k.json", "ev", &["at K: unknown field `K`"]);
}

#[test]
fn evaluate_rejects_trailing_data_after_the_json() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let doc = bench_and_predictions(d);
    let o = evaluate(
        d,
        "trailing.json",
        &format!("{doc}\n{{\"garbage\": 1}}"),
        "ev",
    );
    refused(
        d,
        &o,
        "trailing.json",
        "ev",
        &["data after the JSON document", "trailing characters"],
    );
    // Trailing whitespace is fine.
    let o = evaluate(d, "spaces.json", &format!("{doc}\n\n  "), "ev-ok");
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn evaluate_rejects_negative_and_nan_like_probabilities() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let doc = bench_and_predictions(d);
    let first = doc["scenarios"][0]["id"].as_str().expect("id").to_string();
    let mut negative = doc.clone();
    negative["scenarios"][0]["probabilities"] = serde_json::json!([1.2, -0.2]);
    let o = evaluate(d, "negative.json", &negative.to_string(), "ev1");
    refused(
        d,
        &o,
        "negative.json",
        "ev1",
        &[&format!(
            "scenario {first}: probabilities: probability 1 is -0.2: each must be finite and non-negative"
        )],
    );
    let mut strings = doc.clone();
    strings["scenarios"][0]["probabilities"] = serde_json::json!(["NaN", 0.5]);
    let o = evaluate(d, "nan-string.json", &strings.to_string(), "ev2");
    refused(
        d,
        &o,
        "nan-string.json",
        "ev2",
        &["at scenarios[0].probabilities[0]: invalid type: string \"NaN\""],
    );
    let mut bare = doc.clone();
    bare["scenarios"][0]["probabilities"] = serde_json::json!([0.25, 0.75]);
    for (token, want) in [("NaN", "expected value"), ("1e999", "number out of range")] {
        let text = bare
            .to_string()
            .replace("[0.25,0.75]", &format!("[{token},0.5]"));
        assert!(text.contains(token), "{text}");
        let o = evaluate(d, "bare.json", &text, "ev3");
        refused(
            d,
            &o,
            "bare.json",
            "ev3",
            &["at scenarios[0].probabilities[0]", want],
        );
    }
}

#[test]
fn evaluate_normalises_probabilities_not_summing_to_one_with_a_warning() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let mut doc = bench_and_predictions(d);
    let first = doc["scenarios"][0]["id"].as_str().expect("id").to_string();
    // Summing to 1 (within 1e-6): no warning.
    for s in doc["scenarios"].as_array_mut().expect("scenarios") {
        s["probabilities"] = serde_json::json!([0.7500004, 0.25]);
    }
    let o = evaluate(d, "sums.json", &doc.to_string(), "ev1");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let reference = metrics(d, "ev1");
    // 3 and 1 for one scenario: normalised to 0.75 and 0.25, named.
    doc["scenarios"][0]["probabilities"] = serde_json::json!([3, 1]);
    let o = evaluate(d, "sum4.json", &doc.to_string(), "ev2");
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("warning: sum4.json: the probabilities of 1 scenario(s) do not sum to 1")
            && e.contains(&format!("scenario {first}: probabilities sum to 4")),
        "{e}"
    );
    let got = metrics(d, "ev2");
    let brier = |m: &serde_json::Value| m["k6"]["all"]["brier_min_fde"].as_f64().expect("brier");
    assert!(
        (brier(&got) - brier(&reference)).abs() < 1e-6,
        "{got} vs {reference}"
    );
    let scored: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("ev2/predictions.json")).expect("scored"))
            .expect("json");
    let p = scored["scenarios"]
        .as_array()
        .expect("scenarios")
        .iter()
        .find(|s| s["id"] == first.as_str())
        .expect("first")["probabilities"]
        .clone();
    assert_eq!(p, serde_json::json!([0.75, 0.25]));
}

#[test]
fn evaluate_huge_probabilities_do_not_overflow_brier_min_fde() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let mut doc = bench_and_predictions(d);
    let n = doc["scenarios"].as_array().expect("scenarios").len();
    for s in doc["scenarios"].as_array_mut().expect("scenarios") {
        s["probabilities"] = serde_json::json!([1e308, 1e308]);
    }
    let o = evaluate(d, "huge.json", &doc.to_string(), "ev");
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains(&format!(
            "the probabilities of {n} scenario(s) do not sum to 1"
        )) && e.contains("sum beyond the range of f64"),
        "{e}"
    );
    let m = metrics(d, "ev");
    for k in ["k1", "k6"] {
        let all = &m[k]["all"];
        let (fde, brier) = (
            all["min_fde"].as_f64().expect("min_fde"),
            all["brier_min_fde"].as_f64().expect("brier"),
        );
        // Both modes 0.5 at K = 6: + (1 − 0.5)² = 0.25 (1.0 when 1e308 + 1e308
        // overflowed to infinity); one mode renormalised to 1 at K = 1.
        let want = if k == "k6" { 0.25 } else { 0.0 };
        assert!((brier - fde - want).abs() < 1e-9, "{k}: {all}");
        assert_eq!(all["brier_count"], n);
    }
}
