//! Determinism as a property of training: every registered model gives the same
//! numbers, to the bit, for a seed whether it trains alone or beside another model, while a
//! third thread keeps drawing from burn's global generator (by loading a
//! network, which seeds and draws), as an experiment's parallel pairs and
//! tests do. Before every lazy weight was drawn inside the seeding lock,
//! LaneGCN's attention and lane-fusion weights were drawn at its first training
//! step from whatever state the generator was in.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use prep::{Frame, NormalizerConfig, Sample, normalize};
use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};

/// Frenét+ samples of a small synthetic benchmark (lanes, neighbours, links).
fn samples() -> Vec<Sample> {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = synth::SynthConfig {
        scenarios: 36,
        seed: 5,
        ..synth::SynthConfig::default()
    };
    synth::write_dataset(dir.path(), &config, false).expect("synth");
    let data = dir.path().join("data");
    let read = ReadOptions::for_dir(&data, DatasetKind::Av1, None).expect("maps");
    let normalizer = NormalizerConfig {
        frame: Frame::Frenet,
        ..NormalizerConfig::default()
    };
    dataset::list_files(&data, DatasetKind::Av1)
        .expect("list")
        .iter()
        .flat_map(|f| dataset::read_file(f, DatasetKind::Av1, &read).expect("read"))
        .filter(|s| s.has_future())
        .map(|s| normalize(&s, &normalizer).expect("normalize"))
        .collect()
}

/// What training determined, to the bit: every epoch's losses and errors
/// (`metrics.jsonl` less its timings), the best epoch (`state.json` less its
/// checkpoint hashes: burn writes random parameter ids into a record, so two
/// equal networks never have equal files), and the loaded best network's modes
/// and probabilities on `samples`.
fn fingerprint(model: &str, run: &Path, samples: &[Sample]) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).expect("metrics line");
            if let Some(o) = v.as_object_mut() {
                o.remove("seconds");
                o.remove("samples_per_s");
            }
            v.to_string()
        })
        .collect();
    if let Ok(text) = std::fs::read_to_string(run.join("state.json")) {
        let mut v: serde_json::Value = serde_json::from_str(&text).expect("state");
        if let Some(o) = v.as_object_mut() {
            o.remove("checkpoints");
        }
        out.push(v.to_string());
    }
    let trained = (models::find(model).expect("registered").load)(run).expect("load");
    let refs: Vec<&Sample> = samples.iter().collect();
    for f in trained.predict(&refs, 6).expect("predict") {
        let bits: Vec<String> = f
            .modes
            .iter()
            .flat_map(|m| {
                m.points_sample
                    .iter()
                    .flatten()
                    .map(|v| format!("{:08x}", v.to_bits()))
            })
            .chain(
                f.probabilities
                    .iter()
                    .flatten()
                    .map(|p| format!("{:016x}", p.to_bits())),
            )
            .collect();
        out.push(bits.join(""));
    }
    out
}

fn train(model: &str, samples: &[Sample], run: &Path) -> Vec<String> {
    let (val, train) = samples.split_at(samples.len() / 4);
    let entry = models::find(model).expect("registered");
    let config = serde_json::json!({"epochs": 2, "batch_size": 8, "seed": 3});
    let job = models::TrainJob {
        run,
        config: &config,
        train,
        val,
        progress: false,
    };
    (entry.train)(&job).unwrap_or_else(|e| panic!("{model}: {e}"));
    fingerprint(model, run, val)
}

/// Set in the child process the test starts: train every model alone and
/// write the fingerprints as JSON to the file it names.
const CHILD: &str = "FRENETSHIFT_DETERMINISM_CHILD";

#[test]
fn every_model_trains_to_the_same_numbers_alone_beside_another_and_in_another_process() {
    let samples = samples();
    assert!(samples.len() >= 16, "{} samples", samples.len());
    let names: Vec<&str> = models::registry().iter().map(|m| m.name).collect();
    let root = tempfile::tempdir().expect("tempdir");
    if let Some(out) = std::env::var_os(CHILD) {
        let prints: Vec<Vec<String>> = names
            .iter()
            .map(|m| train(m, &samples, &root.path().join(m)))
            .collect();
        std::fs::write(out, serde_json::to_vec(&prints).expect("json")).expect("write");
        return;
    }
    // Another process (other hash seeds, parameter ids, addresses) trains
    // every model alone too, while this one trains them beside each other.
    let child_out = root.path().join("child.json");
    let mut child = std::process::Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "--exact",
            "every_model_trains_to_the_same_numbers_alone_beside_another_and_in_another_process",
            "--test-threads",
            "1",
        ])
        .env(CHILD, &child_out)
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("start the child process");
    // A finished run the drawing thread loads again and again.
    let loaded = root.path().join("loaded");
    train("lstm-ed", &samples, &loaded);
    let mut alones = Vec::new();
    for (i, model) in names.iter().enumerate() {
        let alone = train(model, &samples, &root.path().join(format!("{model}-alone")));
        assert!(alone.len() > 2, "{model}: nothing to compare");
        let other = names[(i + 1) % names.len()];
        let done = AtomicBool::new(false);
        let (beside, _) = std::thread::scope(|s| {
            let drawer = s.spawn(|| {
                let load = models::find("lstm-ed").expect("registered").load;
                let mut loads = 0usize;
                while !done.load(Ordering::Relaxed) {
                    load(&loaded).expect("load");
                    loads += 1;
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
                loads
            });
            let mate =
                s.spawn(|| train(other, &samples, &root.path().join(format!("{model}-mate"))));
            let this = train(
                model,
                &samples,
                &root.path().join(format!("{model}-beside")),
            );
            let mate = mate.join().expect("mate");
            done.store(true, Ordering::Relaxed);
            let loads = drawer.join().expect("drawer");
            assert!(loads > 0, "the drawing thread never ran");
            (this, mate)
        });
        alones.push(alone.clone());
        assert_eq!(alone.len(), beside.len(), "{model}");
        for (i, (a, b)) in alone.iter().zip(&beside).enumerate() {
            assert!(
                a == b,
                "{model}: item {i} differs when trained beside {other}:\n{a}\n{b}"
            );
        }
    }
    assert!(
        child.wait().expect("child").success(),
        "the child process failed"
    );
    let other: Vec<Vec<String>> =
        serde_json::from_slice(&std::fs::read(&child_out).expect("child output")).expect("json");
    for ((model, here), there) in names.iter().zip(&alones).zip(&other) {
        for (i, (a, b)) in here.iter().zip(there).enumerate() {
            assert!(
                a == b,
                "{model}: item {i} differs in another process:\n{a}\n{b}"
            );
        }
        assert_eq!(here.len(), there.len(), "{model}");
    }
}
