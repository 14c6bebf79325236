//! What the CLI test binaries share: running the binary in a folder, writing
//! a fixture, a small benchmark, and an Argoverse 1 CSV's focal track read by
//! hand.

#![allow(dead_code)] // each test binary uses a part

use std::path::Path;
use std::process::{Command, Output};

/// Runs `frenetshift args` in `dir`.
pub fn frenetshift(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_frenetshift"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run frenetshift")
}

/// A run's standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Writes the fixture `dir/name`.
pub fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).expect("write fixture");
}

/// A 160-scenario synthetic benchmark (seed 4) split into `d/bench`.
pub fn small_bench(d: &Path) {
    let o = frenetshift(
        &["synth", "--out", "syn", "--scenarios", "160", "--seed", "4"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = frenetshift(&["split", "--data", "syn", "--out", "bench"], d);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The focal (AGENT) track of an Argoverse 1 CSV, in timestamp order: parsed here
/// by hand, sharing no code with the readers.
pub fn agent_track(file: &Path) -> Vec<[f64; 2]> {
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
