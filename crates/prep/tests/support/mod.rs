//! What the prep test binaries share.

#![allow(dead_code)] // each test binary uses a part

use std::path::{Path, PathBuf};

use scene::DatasetKind;
use scene::dataset::{self, ReadOptions};

/// `../shared/data/<sub>` (the real sample files), or `None` with a SKIP
/// message when the folder is absent.
pub fn shared_data(sub: &str) -> Option<PathBuf> {
    let dir = common::manifest_dir(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(sub);
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIP: {} not found", dir.display());
        None
    }
}

/// An Argoverse 1 CSV (no map: the straight-line fallback frame), whose
/// scenario id is the file stem; `shift` moves the agent so that every
/// file's sample differs.
pub fn write_av1(dir: &Path, stem: &str, shift: f64) -> std::path::PathBuf {
    let mut s = String::from("TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n");
    for k in 0..50 {
        let t = 315_971_499.0 + 0.1 * f64::from(k);
        let x = f64::from(k) + shift;
        s += &format!("{t},agent-1,AGENT,{x},{},PIT\n", 0.5 * shift);
        s += &format!("{t},other-7,OTHERS,50,{},PIT\n", 0.1 * f64::from(k));
    }
    let path = dir.join(format!("{stem}.csv"));
    std::fs::write(&path, s).expect("write csv");
    path
}

/// Every scenario of the `kind` files in `dir`.
pub fn scenarios(dir: &Path, kind: DatasetKind) -> Vec<scene::Scenario> {
    let files = dataset::list_files(dir, kind).expect("list");
    let read = ReadOptions::for_dir(dir, kind, None).expect("read options");
    files
        .iter()
        .flat_map(|f| dataset::read_file(f, kind, &read).expect("read"))
        .collect()
}

/// A generated INTERACTION-format release in `dir` (a straight road, a merge
/// and a roundabout; `vehicles` per file over 40 s), read back.
pub fn interaction_scenes(dir: &Path, vehicles: usize) -> Vec<scene::Scenario> {
    let spec = scene::interaction_synth::ReleaseSpec {
        vehicles_per_file: vehicles,
        duration_s: 40.0,
        ..Default::default()
    };
    scene::interaction_synth::write_release(dir, &spec).expect("release");
    scenarios(dir, DatasetKind::Interaction)
}
