//! `frenetshift bench`: the throughput benchmarks' JSON reports.

mod support;
use support::{frenetshift, stderr};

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
    let hard = v["hard"].as_array().expect("hard cases");
    assert_eq!(hard.len(), 4, "{v}");
    for h in hard {
        assert_eq!(h["mismatch_count"], 0, "{h}");
        assert!(
            h["forward_pts_per_s"].as_f64().is_some_and(|r| r > 0.0),
            "{h}"
        );
    }
    assert!(v["roundtrip_max_m"].as_f64().expect("number") < 1e-6);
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
    // So is a device this build does not have, or no device at all, named.
    let o = frenetshift(&["bench", "train", "--device", "tpu"], dir.path());
    assert_ne!(o.status.code(), Some(0));
    assert!(
        stderr(&o).contains("cpu, wgpu, wgpu-cpu, cuda"),
        "{}",
        stderr(&o)
    );
    #[cfg(not(feature = "cuda"))]
    {
        let o = frenetshift(&["bench", "train", "--device", "cuda"], dir.path());
        assert_ne!(o.status.code(), Some(0));
        assert!(stderr(&o).contains("--features cuda"), "{}", stderr(&o));
    }
}
