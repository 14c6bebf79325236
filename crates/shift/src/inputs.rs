//! Pinned inputs: `split` records every scenario file's size and SHA-256 in the
//! manifest; every later step (training, prediction, `evaluate`) checks them
//! before reading, so data edited after the split is refused, never mixed in.

use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Manifest;
use crate::bench::BenchError;

/// A file's size and content hash: as the split read it (here), or as a
/// step wrote it (the experiment's job seals).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Pinned {
    /// Size, bytes.
    pub bytes: u64,
    /// SHA-256 of the content, lowercase hex.
    pub sha256: String,
}

impl Pinned {
    /// The size and SHA-256 of the file at `path` now.
    ///
    /// # Errors
    /// The file cannot be opened or read.
    pub fn of(path: &Path) -> std::io::Result<Self> {
        common::hash_file(path).map(|h| Self {
            bytes: h.bytes,
            sha256: h.sha256,
        })
    }
}

fn hash(path: &str) -> Result<Pinned, String> {
    Pinned::of(Path::new(path)).map_err(|e| format!("{path}: cannot be read: {e}"))
}

/// The scenario files of `manifest`, each once, sorted.
fn files(manifest: &Manifest) -> Vec<&str> {
    let mut files: Vec<&str> = manifest.scenarios.iter().map(|e| e.file.as_str()).collect();
    files.sort_unstable();
    files.dedup();
    files
}

/// Records the size and SHA-256 of every scenario file of `manifest` in
/// [`Manifest::inputs`] (the files are hashed on the threads rayon has).
///
/// # Errors
/// A file that cannot be read (all are listed).
pub fn pin(manifest: &mut Manifest) -> Result<(), BenchError> {
    let hashed: Vec<(String, Result<Pinned, String>)> = files(manifest)
        .par_iter()
        .map(|f| (f.to_string(), hash(f)))
        .collect();
    let mut failed = Vec::new();
    for (file, h) in hashed {
        match h {
            Ok(p) => {
                manifest.inputs.insert(file, p);
            }
            Err(e) => failed.push(e),
        }
    }
    if failed.is_empty() {
        Ok(())
    } else {
        Err(BenchError::Data(format!(
            "{} scenario file(s) cannot be pinned:\n  {}",
            failed.len(),
            failed.join("\n  ")
        )))
    }
}

/// How many files [`verify`] checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Verified {
    /// Files hashed and found as pinned.
    pub files: usize,
    /// Their bytes.
    pub bytes: u64,
}

/// Checks every scenario file of `manifest` (read from `path`, named in
/// errors) against its pinned size and SHA-256; the sizes first, so a file
/// whose size changed is refused without hashing the rest.
///
/// # Errors
/// A manifest made before inputs were pinned, or files missing or changed
/// since the split (up to 10 are named, with the count).
pub fn verify(manifest: &Manifest, path: &Path) -> Result<Verified, BenchError> {
    let files = files(manifest);
    if manifest.inputs.is_empty() && !files.is_empty() {
        return Err(BenchError::Data(format!(
            "{}: made before scenario files were pinned (no `inputs`): run split again to use it",
            path.display()
        )));
    }
    let check = |f: &&str| -> Option<String> {
        let Some(want) = manifest.inputs.get(*f) else {
            return Some(format!("{f}: not pinned in the manifest"));
        };
        let size = std::fs::metadata(f).map(|m| m.len());
        match size {
            Err(e) => return Some(format!("{f}: cannot be read: {e}")),
            Ok(_) if !Path::new(f).is_file() => {
                return Some(format!("{f}: not a regular file"));
            }
            Ok(n) if n != want.bytes => {
                return Some(format!("{f}: {n} bytes, {} when split read it", want.bytes));
            }
            Ok(_) => {}
        }
        match hash(f) {
            Err(e) => Some(e),
            Ok(got) if got.sha256 != want.sha256 => Some(format!(
                "{f}: changed since split read it (sha256 {} now, {} pinned)",
                &got.sha256[..12],
                &want.sha256[..want.sha256.len().min(12)]
            )),
            Ok(_) => None,
        }
    };
    let mut bad: Vec<String> = files.par_iter().filter_map(check).collect();
    if bad.is_empty() {
        return Ok(Verified {
            files: files.len(),
            bytes: files
                .iter()
                .filter_map(|f| manifest.inputs.get(*f))
                .map(|p| p.bytes)
                .sum(),
        });
    }
    bad.sort();
    let count = bad.len();
    bad.truncate(10);
    Err(BenchError::Data(format!(
        "{count} scenario file(s) differ from what {} pinned at split time (run split again into a new folder, or pass --overwrite where the step offers it):\n  {}",
        path.display(),
        bad.join("\n  ")
    )))
}
