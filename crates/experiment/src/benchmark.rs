//! A shift benchmark folder: `manifest.json` and the sample cache `cache/`.

use std::path::{Path, PathBuf};

use prep::cache::{Cache, preprocess};
use prep::{NormalizerConfig, Sample};
use scene::DatasetKind;
use scene::dataset::ReadOptions;
use shift::{Entry, Manifest, Subset};

use crate::{ExperimentError, Result, read_json};

/// An opened shift benchmark.
#[derive(Clone, Debug)]
pub struct Benchmark {
    /// Its folder.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
}

impl Benchmark {
    /// Opens `dir/manifest.json`.
    ///
    /// # Errors
    /// A missing or unreadable manifest.
    pub fn open(dir: &Path) -> Result<Self> {
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest: read_json(&dir.join("manifest.json"), "a shift manifest")?,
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
        let read = ReadOptions::for_dir(data_dir, kind, None)?;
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
        entries
            .iter()
            .map(|e| Ok((cache.read(&e.id)?, e.domain)))
            .collect()
    }
}
