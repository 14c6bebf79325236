//! Honest reuse: every reusable step (synthetic data, split, experiment pair)
//! records the config that made it in its folder, and is reused only when that
//! record matches. Otherwise the step refuses, naming the difference, or — when
//! the caller asks to overwrite — removes its own folder and rebuilds. Never mixed.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::{ExperimentError, Result, create_dir, io_error, read_json, write_json};

/// The file a step's folder records its origin in.
pub const STAMP_FILE: &str = "frenetshift-step.json";

/// What made a step's output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stamp {
    /// The step (`synth`, `split`, `pair`).
    pub step: String,
    /// The tool and version that made it.
    pub tool: String,
    /// Everything that determines the output.
    pub config: serde_json::Value,
}

impl Stamp {
    /// A stamp of this tool's version.
    pub fn new(step: &str, config: serde_json::Value) -> Self {
        Self {
            step: step.to_string(),
            tool: format!("frenetshift {}", env!("CARGO_PKG_VERSION")),
            config,
        }
    }
}

/// The differences between two stamps, as `key: old → new` (top-level config keys).
fn differences(old: &Stamp, new: &Stamp) -> Vec<String> {
    let mut out = Vec::new();
    if old.step != new.step {
        out.push(format!("step: {} → {}", old.step, new.step));
    }
    if old.tool != new.tool {
        out.push(format!("tool: {} → {}", old.tool, new.tool));
    }
    let empty = serde_json::Map::new();
    let (a, b) = (
        old.config.as_object().unwrap_or(&empty),
        new.config.as_object().unwrap_or(&empty),
    );
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        let (x, y) = (a.get(k), b.get(k));
        if x != y {
            let show =
                |v: Option<&serde_json::Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
            out.push(format!("{k}: {} → {}", show(x), show(y)));
        }
    }
    if out.is_empty() && old.config != new.config {
        out.push("config differs".into());
    }
    out
}

/// Prepares `dir` for a step made by `stamp`:
/// * it holds the same stamp: kept as it is (the caller reuses what is finished);
/// * it is absent or empty: created and stamped;
/// * it holds another stamp, or output without one: with `overwrite`, removed and
///   rebuilt (stamped); without, a usage error naming the differences.
///
/// `dir` must be a folder the step owns (never a user's output root): on
/// overwrite it is removed whole. For a user-named folder use [`prepare_entries`].
///
/// # Errors
/// A mismatch without `overwrite`, or a file-system failure.
pub fn prepare(dir: &Path, stamp: &Stamp, overwrite: bool) -> Result<()> {
    prepare_entries(dir, stamp, overwrite, None)
}

/// As [`prepare`], but on overwrite removes only `owned` (the step's own files and
/// folders inside `dir`), when given, and keeps everything else the user put there.
///
/// # Errors
/// A mismatch without `overwrite`, or a file-system failure.
pub fn prepare_entries(
    dir: &Path,
    stamp: &Stamp,
    overwrite: bool,
    owned: Option<&[&str]>,
) -> Result<()> {
    let path = dir.join(STAMP_FILE);
    let why = if path.is_file() {
        let old: Stamp = read_json(&path, "a step stamp")?;
        if &old == stamp {
            return Ok(());
        }
        differences(&old, stamp).join(", ")
    } else {
        let empty = std::fs::read_dir(dir).map_or(true, |mut d| d.next().is_none());
        if empty {
            create_dir(dir)?;
            return write_json(&path, stamp);
        }
        "it holds output without a record of what made it".to_string()
    };
    if !overwrite {
        return Err(ExperimentError::Usage(format!(
            "{}: made by a different {} config ({why}); use another output folder, or pass --overwrite to rebuild it",
            dir.display(),
            stamp.step
        )));
    }
    match owned {
        None => {
            std::fs::remove_dir_all(dir)
                .map_err(|e| io_error(dir, format!("cannot remove: {e}")))?;
        }
        Some(entries) => {
            for name in entries.iter().copied().chain([STAMP_FILE]) {
                let p = dir.join(name);
                let gone = match std::fs::symlink_metadata(&p) {
                    Err(_) => Ok(()),
                    Ok(m) if m.is_dir() => std::fs::remove_dir_all(&p),
                    Ok(_) => std::fs::remove_file(&p),
                };
                gone.map_err(|e| io_error(&p, format!("cannot remove: {e}")))?;
            }
        }
    }
    create_dir(dir)?;
    write_json(&path, stamp)
}

/// The stamp of a synthetic benchmark made with `config`.
pub fn synth_stamp(config: &synth::SynthConfig) -> Stamp {
    Stamp::new(
        "synth",
        serde_json::json!({
            "scenarios": config.scenarios,
            "seed": config.seed,
            "families": format!("{:?}", config.families),
            "scenarios_per_network": config.scenarios_per_network,
        }),
    )
}

/// What `synth::write_dataset` writes into its folder.
pub const SYNTH_ENTRIES: [&str; 3] = ["data", "map_files", "synth.json"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reuse_only_what_the_same_config_made() {
        let root = tempfile::tempdir().expect("tempdir");
        let dir = root.path().join("synth");
        let a = Stamp::new("synth", serde_json::json!({"seed": 1, "scenarios": 400}));
        prepare(&dir, &a, false).expect("fresh");
        std::fs::write(dir.join("data.csv"), "x").expect("write");
        prepare(&dir, &a, false).expect("same config: reused");
        assert!(dir.join("data.csv").is_file());

        let b = Stamp::new("synth", serde_json::json!({"seed": 2, "scenarios": 400}));
        let err = prepare(&dir, &b, false)
            .expect_err("different seed")
            .to_string();
        assert!(
            err.contains("seed: 1 → 2") && err.contains("--overwrite"),
            "{err}"
        );
        assert!(!err.contains("scenarios"), "{err}");
        assert!(dir.join("data.csv").is_file(), "a refusal touches nothing");

        prepare(&dir, &b, true).expect("overwrite");
        assert!(!dir.join("data.csv").exists(), "rebuilt from empty");
        prepare(&dir, &b, false).expect("now stamped with b");

        let legacy = root.path().join("legacy");
        std::fs::create_dir(&legacy).expect("mkdir");
        std::fs::write(legacy.join("synth.json"), "{}").expect("write");
        let err = prepare(&legacy, &a, false)
            .expect_err("unknown origin")
            .to_string();
        assert!(err.contains("without a record"), "{err}");
    }
}
