//! A shift benchmark folder: `manifest.json` and the sample cache `cache/`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use frenet::Point2;

use prep::cache::{Cache, preprocess};
use prep::{NormalizerConfig, Sample};
use scene::DatasetKind;
use scene::dataset::ReadOptions;
use shift::{Entry, Manifest, Subset};

use crate::{ExperimentError, Result};

/// An opened shift benchmark.
#[derive(Clone, Debug)]
pub struct Benchmark {
    /// Its folder.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
    /// FNV-1a 64 of `manifest.json`'s bytes, hex: the benchmark's identity in stamps.
    pub fingerprint: String,
}

impl Benchmark {
    /// Opens `dir/manifest.json`.
    ///
    /// # Errors
    /// A missing or unreadable manifest.
    pub fn open(dir: &Path) -> Result<Self> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path).map_err(|e| crate::io_error(&path, e))?;
        let manifest: Manifest = serde_json::from_str(&text)
            .map_err(|e| crate::io_error(&path, format!("not a shift manifest: {e}")))?;
        // A manifest is trusted only once checked: this tool's, domains in range,
        // finite positions.
        let k = manifest.centers.len();
        let bad_entry = manifest
            .scenarios
            .iter()
            .find(|e| e.domain >= k || !e.pc.iter().all(|v| v.is_finite()));
        let why = if !manifest.tool.starts_with("frenetshift ") {
            Some(format!("made by '{}', not frenetshift", manifest.tool))
        } else {
            bad_entry.map(|e| {
                format!(
                    "scenario {} has domain {} of {k} or a non-finite position",
                    e.id, e.domain
                )
            })
        };
        if let Some(why) = why {
            return Err(crate::io_error(
                &path,
                format!("not a usable shift manifest: {why}"),
            ));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            fingerprint: format!("{:016x}", common::fnv1a64(text.as_bytes())),
        })
    }

    /// The manifest entries of `subsets`, in manifest order.
    pub fn entries(&self, subsets: &[Subset]) -> Vec<&Entry> {
        self.manifest
            .scenarios
            .iter()
            .filter(|e| subsets.contains(&e.split))
            .collect()
    }

    /// The data format and reader options of the scenario files of `entries`.
    fn reader(&self, entries: &[&Entry], subsets: &[Subset]) -> Result<(DatasetKind, ReadOptions)> {
        let Some(first) = entries.first() else {
            return Err(ExperimentError::Data(format!(
                "{}: the manifest has no scenario in {subsets:?}",
                self.dir.display()
            )));
        };
        let first_file = Path::new(&first.file);
        let kind = DatasetKind::from_path(first_file).ok_or_else(|| {
            ExperimentError::Data(format!("{}: unknown scenario file type", first.file))
        })?;
        let data_dir = first_file.parent().unwrap_or(Path::new("."));
        Ok((kind, ReadOptions::for_dir(data_dir, kind, None)?))
    }

    /// The ground-truth future of the focal agent of every scenario of `subsets`
    /// that has one (every future step observed), in the city frame, read from
    /// the scenario files themselves: never through a sample frame, whose
    /// inverse may not be exact (`argo-nt`).
    ///
    /// # Errors
    /// A scenario file that cannot be read (every failure is listed).
    pub fn ground_truth(&self, subsets: &[Subset]) -> Result<HashMap<String, Vec<Point2>>> {
        let entries = self.entries(subsets);
        let (kind, read) = self.reader(&entries, subsets)?;
        let wanted: std::collections::HashSet<&str> =
            entries.iter().map(|e| e.id.as_str()).collect();
        let mut files: Vec<PathBuf> = entries.iter().map(|e| PathBuf::from(&e.file)).collect();
        files.sort();
        files.dedup();
        let truth = Mutex::new(HashMap::new());
        let failures = scene::dataset::for_each_file(&files, kind, &read, false, |_, scenarios| {
            let found: Vec<(String, Vec<Point2>)> = scenarios
                .iter()
                .filter(|s| wanted.contains(s.id.as_str()) && s.has_future())
                .filter_map(|s| {
                    let focal = s.focal_track();
                    let future: Option<Vec<Point2>> = (s.obs_steps..s.obs_steps + s.pred_steps)
                        .map(|t| focal.position(t))
                        .collect();
                    Some((s.id.clone(), future?))
                })
                .collect();
            if let Ok(mut t) = truth.lock() {
                t.extend(found);
            }
        });
        if !failures.is_empty() {
            let list: Vec<String> = failures
                .iter()
                .map(|f| format!("  {}: {}", f.file.display(), f.error))
                .collect();
            return Err(ExperimentError::Data(format!(
                "{} scenario file(s) could not be read for the ground truth:\n{}",
                failures.len(),
                list.join("\n")
            )));
        }
        Ok(truth.into_inner().unwrap_or_default())
    }

    /// Normalizes (through the cache in `cache/`, resuming) and loads the samples
    /// of `subsets`, in manifest order, with their domains.
    ///
    /// # Errors
    /// An empty subset, an unknown file type, or files that fail to normalize
    /// (the message lists how many; each is named).
    pub fn samples(
        &self,
        normalizer: &NormalizerConfig,
        subsets: &[Subset],
    ) -> Result<Vec<(Sample, usize)>> {
        let entries = self.entries(subsets);
        let (kind, read) = self.reader(&entries, subsets)?;
        let cache = Cache::open(&self.dir.join("cache"), normalizer)?;
        let mut files: Vec<PathBuf> = entries.iter().map(|e| PathBuf::from(&e.file)).collect();
        files.sort();
        files.dedup();
        let report = preprocess(&files, kind, &read, normalizer, &cache, true);
        if !report.failures.is_empty() {
            let list: Vec<String> = report
                .failures
                .iter()
                .map(|(f, why)| format!("  {}: {why}", f.display()))
                .collect();
            return Err(ExperimentError::Data(format!(
                "{} file(s) could not be normalized:\n{}",
                report.failures.len(),
                list.join("\n")
            )));
        }
        // Verify what is read; recompute the files of samples that fail (deleted,
        // truncated or corrupt since their file was marked done), once.
        let mut out = Vec::with_capacity(entries.len());
        let mut stale: Vec<PathBuf> = Vec::new();
        for e in &entries {
            match cache.read(&e.id) {
                Ok(s) => out.push(Some((s, e.domain))),
                Err(_) => {
                    out.push(None);
                    stale.push(PathBuf::from(&e.file));
                }
            }
        }
        if !stale.is_empty() {
            stale.sort();
            stale.dedup();
            for f in &stale {
                cache.forget(f)?;
            }
            let again = preprocess(&stale, kind, &read, normalizer, &cache, false);
            if let Some((f, why)) = again.failures.first() {
                return Err(ExperimentError::Data(format!(
                    "recomputing stale samples: {} file(s) failed, first {}: {why}",
                    again.failures.len(),
                    f.display()
                )));
            }
        }
        entries
            .iter()
            .zip(out)
            .map(|(e, s)| match s {
                Some(s) => Ok(s),
                None => Ok((cache.read(&e.id)?, e.domain)),
            })
            .collect()
    }
}
