//! Honest reuse: every reusable step (synthetic data, split, experiment pair)
//! records the config that made it in its folder, and is reused only when that
//! record matches. Otherwise the step refuses, naming the difference, or — when
//! the caller asks to overwrite — removes its own folder and rebuilds. Never mixed.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::{ExperimentError, Result, create_dir, io_error, read_json, write_json};

/// The file a step's folder records its origin in: `frenetshift-<step>.json`
/// (several steps may share a folder: an experiment pair holds its training run).
pub fn stamp_file(step: &str) -> String {
    format!("frenetshift-{step}.json")
}

/// Whether a folder entry is some step's stamp.
fn is_stamp(name: &std::ffi::OsStr) -> bool {
    let n = name.to_string_lossy();
    n.starts_with("frenetshift-") && n.ends_with(".json")
}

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

/// Appends `path: old → new` for every leaf where two JSON values differ
/// (objects are compared key by key, with dotted paths).
fn diff_values(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    if let (Value::Object(x), Value::Object(y)) = (a, b) {
        let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
        keys.sort();
        keys.dedup();
        for k in keys {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => diff_values(&p, u, v, out),
                (u, v) => out.push(format!(
                    "{p}: {} → {}",
                    u.map_or("(absent)".into(), Value::to_string),
                    v.map_or("(absent)".into(), Value::to_string)
                )),
            }
        }
    } else if a != b {
        out.push(format!("{path}: {a} → {b}"));
    }
}

/// The differences between two stamps, as `key.path: old → new`.
fn differences(old: &Stamp, new: &Stamp) -> Vec<String> {
    let mut out = Vec::new();
    if old.step != new.step {
        out.push(format!("step: {} → {}", old.step, new.step));
    }
    if old.tool != new.tool {
        out.push(format!("tool: {} → {}", old.tool, new.tool));
    }
    diff_values("", &old.config, &new.config, &mut out);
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
    let stamp_name = stamp_file(&stamp.step);
    let path = dir.join(&stamp_name);
    let why = if path.is_file() {
        let old: Stamp = read_json(&path, "a step stamp")?;
        if &old == stamp {
            return Ok(());
        }
        format!(
            "made by another config: {}",
            differences(&old, stamp).join(", ")
        )
    } else {
        // Empty but for other steps' stamps.
        let empty = std::fs::read_dir(dir).map_or(true, |d| {
            d.filter_map(|e| e.ok()).all(|e| is_stamp(&e.file_name()))
        });
        if empty {
            create_dir(dir)?;
            return write_json(&path, stamp);
        }
        "it holds output without a record of what made it".to_string()
    };
    if !overwrite {
        return Err(ExperimentError::Usage(format!(
            "{}: not reused for this {} step ({why}); use another output folder, or pass --overwrite to rebuild it",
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
            for name in entries.iter().copied().chain([stamp_name.as_str()]) {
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

/// The file in a job's folder that pins what the job wrote: each output file's
/// size and SHA-256, by path relative to the experiment's output root. A job is
/// finished only when its seal exists and every file still matches it.
pub const SEAL_FILE: &str = "frenetshift-outputs.json";

pub use shift::inputs::Pinned;

/// Every regular file under `dirs` (recursively; missing folders hold none),
/// sorted, except seals and stamps.
fn files_under(dirs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut todo: Vec<PathBuf> = dirs.iter().filter(|d| d.is_dir()).cloned().collect();
    while let Some(dir) = todo.pop() {
        for entry in std::fs::read_dir(&dir).map_err(|e| io_error(&dir, e))? {
            let entry = entry.map_err(|e| io_error(&dir, e))?;
            let path = entry.path();
            let kind = entry.file_type().map_err(|e| io_error(&path, e))?;
            if kind.is_dir() {
                todo.push(path);
            } else if kind.is_file() && !is_stamp(&entry.file_name()) {
                out.push(path);
            }
        }
    }
    out.sort();
    Ok(out)
}

fn relative(path: &Path, root: &Path) -> String {
    path.strip_prefix(root)
        .unwrap_or(path)
        .to_string_lossy()
        .replace('\\', "/")
}

fn pin(path: &Path) -> Result<Pinned> {
    Pinned::of(path).map_err(|e| io_error(path, e))
}

/// Seals a finished job: writes [`SEAL_FILE`] into `dir` with every file under
/// `outputs` (its run folder, its prediction folders), keyed relative to `root`.
///
/// # Errors
/// A file that cannot be read, or the seal cannot be written.
pub fn seal(dir: &Path, root: &Path, outputs: &[PathBuf]) -> Result<()> {
    let mut files = std::collections::BTreeMap::new();
    for f in files_under(outputs)? {
        files.insert(relative(&f, root), pin(&f)?);
    }
    write_json(&dir.join(SEAL_FILE), &files)
}

/// Whether `dir` holds a seal whose every file is as it was sealed.
///
/// `Ok(false)`: neither a seal nor the job's `done` file (the job has not
/// finished; its training resumes). A `done` file without a seal, a seal that
/// does not parse or names a path outside `outputs`, or a pinned file missing,
/// not a regular file or changed since, is an error naming the file and what
/// is wrong, unless `overwrite`: then everything under `outputs` and the seal
/// are removed (the steps' stamps stay), the reason is logged, and `Ok(false)`
/// says the job runs again.
///
/// # Errors
/// A mismatch without `overwrite`; a file-system failure.
pub fn verify_seal(
    dir: &Path,
    root: &Path,
    outputs: &[PathBuf],
    done: &Path,
    overwrite: bool,
    log: crate::Log<'_>,
) -> Result<bool> {
    let seal_path = dir.join(SEAL_FILE);
    let why = if !seal_path.is_file() {
        if !done.exists() {
            // Not finished: training resumes from its own checked checkpoints.
            return Ok(false);
        }
        Some(format!(
            "{}: a finished job's result without its seal {} (deleted, or the run stopped between the two)",
            done.display(),
            seal_path.display()
        ))
    } else {
        match read_json::<std::collections::BTreeMap<String, Pinned>>(&seal_path, "a seal") {
            Err(e) => Some(e.to_string()),
            Ok(files) => files
                .iter()
                .find_map(|(name, want)| check_pinned(root, outputs, &seal_path, name, want)),
        }
    };
    let Some(why) = why else {
        return Ok(true);
    };
    if !overwrite {
        return Err(ExperimentError::Usage(format!(
            "{why}; not reused: pass --overwrite to rebuild it"
        )));
    }
    log(&format!("{why}: --overwrite, rebuilding"));
    clear(outputs)?;
    Ok(false)
}

/// Why the file `name` (relative to `root`) of a seal is not as pinned: a path
/// outside the job's `outputs`, not a regular file, missing, or changed.
fn check_pinned(
    root: &Path,
    outputs: &[PathBuf],
    seal_path: &Path,
    name: &str,
    want: &Pinned,
) -> Option<String> {
    let path = root.join(name);
    let inside = Path::new(name)
        .components()
        .all(|c| matches!(c, std::path::Component::Normal(_)))
        && outputs.iter().any(|o| path.starts_with(o));
    if !inside {
        return Some(format!(
            "{}: names {name}, outside the job's folders",
            seal_path.display()
        ));
    }
    let why = match std::fs::symlink_metadata(&path) {
        Err(_) => "missing".to_string(),
        Ok(m) if !m.is_file() => "not a regular file".to_string(),
        Ok(_) => match pin(&path) {
            Err(e) => format!("unreadable: {e}"),
            Ok(got) if &got == want => return None,
            Ok(got) => format!(
                "changed since the step wrote it ({} bytes, sha256 {} now; {} bytes, sha256 {} pinned)",
                got.bytes,
                &got.sha256[..12],
                want.bytes,
                &want.sha256[..want.sha256.len().min(12)],
            ),
        },
    };
    Some(format!(
        "{}: {why}, though {} pins it",
        path.display(),
        seal_path.display()
    ))
}

/// Removes what a job wrote under `outputs` (files, folders, links) and its
/// seal, keeping the steps' stamps at the top of each folder.
///
/// # Errors
/// A file-system failure, naming the path.
pub fn clear(outputs: &[PathBuf]) -> Result<()> {
    for dir in outputs.iter().filter(|d| d.is_dir()) {
        for entry in std::fs::read_dir(dir).map_err(|e| io_error(dir, e))? {
            let entry = entry.map_err(|e| io_error(dir, e))?;
            let name = entry.file_name();
            if is_stamp(&name) && name != SEAL_FILE {
                continue;
            }
            let path = entry.path();
            let kind = entry.file_type().map_err(|e| io_error(&path, e))?;
            let gone = if kind.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            gone.map_err(|e| io_error(&path, format!("cannot remove: {e}")))?;
        }
    }
    Ok(())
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
            "realism": config.realism,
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

        // Two steps share a folder: each checks its own stamp.
        let shared = root.path().join("pair");
        let pair = Stamp::new("pair", serde_json::json!({"model": "nn"}));
        let run = Stamp::new("run", serde_json::json!({"frame": "frenet"}));
        prepare(&shared, &pair, false).expect("pair");
        prepare(&shared, &run, false).expect("run beside it");
        let other = Stamp::new("run", serde_json::json!({"frame": "cartesian"}));
        let err = prepare(&shared, &other, false)
            .expect_err("other run")
            .to_string();
        assert!(err.contains(r#"frame: "frenet" → "cartesian""#), "{err}");
    }
}
