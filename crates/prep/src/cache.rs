//! The sample cache: one postcard file per scenario under a folder named by the
//! normalizer config's hash, so a different config never reads a stale cache.
//! Files are written atomically (temporary file, then rename); each finished input
//! file leaves a marker, so an interrupted run resumes where it stopped.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use scene::DatasetKind;
use scene::dataset::{self, FileFailure, ReadOptions};

use crate::PrepError;
use crate::normalize::{NormalizerConfig, Sample, normalize};

/// Version of the cached sample layout: part of every cache key, so a cache
/// written by an older layout is never decoded as the new one (2: lane topology;
/// 3: candidate paths cut where they come back to themselves).
pub const SAMPLE_LAYOUT: u32 = 3;

/// The cache key of a config: frame name and the hash of the layout version and
/// the config's canonical JSON.
pub fn config_key(config: &NormalizerConfig) -> String {
    let json = format!(
        "{SAMPLE_LAYOUT}:{}",
        serde_json::to_string(config).unwrap_or_default()
    );
    format!(
        "{}-{:016x}",
        config.frame.as_str(),
        common::fnv1a64(json.as_bytes())
    )
}

/// A file-name-safe version of an id.
fn safe(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn cache_err(path: &Path, message: impl Into<String>) -> PrepError {
    PrepError::Cache {
        message: message.into(),
        path: path.to_path_buf(),
    }
}

/// Writes `bytes` to `path` atomically ([`common::write_atomic`]).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PrepError> {
    common::write_atomic(path, bytes)
        .map_err(|e| cache_err(&e.path, format!("{} failed: {}", e.action, e.source)))
}

/// One config's cache folder.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
}

impl Cache {
    /// Opens (creating) `root/<config key>/` and records the config there.
    ///
    /// # Errors
    /// The folder cannot be created, or holds a different config (a hash collision).
    pub fn open(root: &Path, config: &NormalizerConfig) -> Result<Self, PrepError> {
        let dir = root.join(config_key(config));
        std::fs::create_dir_all(dir.join("samples"))
            .map_err(|e| cache_err(&dir, format!("cannot create: {e}")))?;
        std::fs::create_dir_all(dir.join("done"))
            .map_err(|e| cache_err(&dir, format!("cannot create: {e}")))?;
        let config_path = dir.join("config.json");
        let json = serde_json::to_string_pretty(config)
            .map_err(|e| cache_err(&config_path, e.to_string()))?;
        match std::fs::read_to_string(&config_path) {
            Ok(existing) if existing == json => {}
            Ok(_) => return Err(cache_err(&config_path, "holds a different config")),
            Err(_) => write_atomic(&config_path, json.as_bytes())?,
        }
        Ok(Self { dir })
    }

    /// The cache folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the sample of scenario `id` is stored.
    pub fn sample_path(&self, id: &str) -> PathBuf {
        self.dir
            .join("samples")
            .join(format!("{}.sample", safe(id)))
    }

    fn marker(&self, source: &Path) -> PathBuf {
        let stem = source
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        let hash = common::fnv1a64(source.to_string_lossy().as_bytes());
        self.dir
            .join("done")
            .join(format!("{}-{hash:016x}", safe(&stem)))
    }

    /// Whether every sample of input file `source`, read with `read`, is
    /// already stored: its marker was written after the file last changed and
    /// for the same windows and origin ([`read_key`]), it lists each sample
    /// with its length, and every sample file is still there with that length
    /// (a deleted or truncated sample makes the file undone). A changed map is
    /// not detected: preprocess into another folder after changing maps.
    pub fn is_done(&self, source: &Path, read: &ReadOptions) -> bool {
        let marker = self.marker(source);
        let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified());
        // Rewritten after its marker (e.g. `synth --overwrite`): stale.
        match (modified(source), modified(&marker)) {
            (Ok(src), Ok(done)) if src <= done => {}
            _ => return false,
        }
        let Ok(text) = std::fs::read_to_string(&marker) else {
            return false;
        };
        let mut lines = text.lines().peekable();
        // Markers from before the key was recorded were written with the
        // default windows and origin.
        let key = match lines.peek().and_then(|l| l.strip_prefix(READ_KEY_PREFIX)) {
            Some(k) => {
                let k = k.to_string();
                lines.next();
                k
            }
            None => read_key(&ReadOptions::default()),
        };
        if key != read_key(read) {
            return false;
        }
        lines.all(|line| {
            let Some((id, len)) = line.split_once('\t') else {
                return false;
            };
            let size = std::fs::metadata(self.sample_path(id)).map(|m| m.len());
            len.parse::<u64>().is_ok_and(|l| size.is_ok_and(|s| s == l))
        })
    }

    /// Forgets that `source` is done, so the next [`preprocess`] recomputes it.
    ///
    /// # Errors
    /// The marker exists but cannot be removed.
    pub fn forget(&self, source: &Path) -> Result<(), PrepError> {
        let marker = self.marker(source);
        match std::fs::remove_file(&marker) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(cache_err(&marker, format!("cannot remove: {e}")))
            }
            _ => Ok(()),
        }
    }

    /// Stores a sample atomically: postcard bytes, then their FNV-1a 64 checksum
    /// (8 bytes, little-endian). Returns the file's length.
    ///
    /// # Errors
    /// Encoding or writing fails.
    pub fn write(&self, sample: &Sample) -> Result<u64, PrepError> {
        let path = self.sample_path(&sample.scenario_id);
        let mut bytes = postcard::to_stdvec(sample)
            .map_err(|e| cache_err(&path, format!("cannot encode: {e}")))?;
        let sum = common::fnv1a64(&bytes);
        bytes.extend_from_slice(&sum.to_le_bytes());
        write_atomic(&path, &bytes)?;
        Ok(bytes.len() as u64)
    }

    /// Reads the sample of scenario `id`, verifying its checksum.
    ///
    /// # Errors
    /// The file is missing, truncated, fails its checksum, or does not decode.
    pub fn read(&self, id: &str) -> Result<Sample, PrepError> {
        let path = self.sample_path(id);
        let bytes =
            std::fs::read(&path).map_err(|e| cache_err(&path, format!("cannot read: {e}")))?;
        let Some(split) = bytes.len().checked_sub(8) else {
            return Err(cache_err(&path, "truncated sample"));
        };
        let (body, sum) = bytes.split_at(split);
        let mut stored = [0u8; 8];
        stored.copy_from_slice(sum);
        if common::fnv1a64(body) != u64::from_le_bytes(stored) {
            return Err(cache_err(&path, "corrupt sample (checksum mismatch)"));
        }
        let sample: Sample = postcard::from_bytes(body)
            .map_err(|e| cache_err(&path, format!("cannot decode: {e}")))?;
        sample
            .check()
            .map_err(|why| cache_err(&path, format!("an inconsistent sample: {why}")))?;
        Ok(sample)
    }

    fn mark_done(
        &self,
        source: &Path,
        read: &ReadOptions,
        samples: &[(String, u64)],
    ) -> Result<(), PrepError> {
        let lines: Vec<String> = std::iter::once(format!("{READ_KEY_PREFIX}{}", read_key(read)))
            .chain(samples.iter().map(|(id, len)| format!("{id}\t{len}")))
            .collect();
        write_atomic(&self.marker(source), lines.join("\n").as_bytes())
    }
}

/// The first line of a done marker: the read options it was made with.
const READ_KEY_PREFIX: &str = "#read ";

/// What of the read options changes a file's samples besides the map: the
/// CommonRoad / INTERACTION windows and the Lanelet2 origin.
pub fn read_key(read: &ReadOptions) -> String {
    let w = &read.windows;
    format!(
        "window {}+{}+{} origin {},{}",
        w.obs_s, w.pred_s, w.stride_s, read.origin.lat_deg, read.origin.lon_deg
    )
}

/// What a preprocessing run did.
#[derive(Debug, Default)]
pub struct PreprocessReport {
    /// Samples written in this run.
    pub written: usize,
    /// Input files skipped because an earlier run finished them.
    pub files_skipped: usize,
    /// Samples written in this run whose lane frame is the straight-line
    /// fallback along the focal agent's heading (no usable lane near it: a
    /// missing or mismatched map, or an agent off the road).
    pub fallbacks: usize,
    /// Input files (or scenarios in them) that failed, with the reason.
    pub failures: Vec<(PathBuf, String)>,
}

/// Normalizes every scenario of `files` into `cache`, in parallel, with a progress
/// bar when `progress`; files finished by an earlier run are skipped.
pub fn preprocess(
    files: &[PathBuf],
    kind: DatasetKind,
    read: &ReadOptions,
    config: &NormalizerConfig,
    cache: &Cache,
    progress: bool,
) -> PreprocessReport {
    let todo: Vec<PathBuf> = files
        .iter()
        .filter(|f| !cache.is_done(f, read))
        .cloned()
        .collect();
    let written = AtomicUsize::new(0);
    let fallbacks = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    let fail = |file: &Path, message: String| {
        if let Ok(mut f) = failures.lock() {
            f.push((file.to_path_buf(), message));
        }
    };
    let read_failures = dataset::for_each_file(&todo, kind, read, progress, |file, scenarios| {
        let mut ids = Vec::with_capacity(scenarios.len());
        for s in &scenarios {
            let sample = normalize(s, config).inspect(|sample| {
                if matches!(
                    sample.transform,
                    crate::SampleTransform::Frenet { fallback: true, .. }
                ) {
                    fallbacks.fetch_add(1, Ordering::Relaxed);
                }
            });
            match sample.and_then(|sample| cache.write(&sample)) {
                Ok(len) => {
                    written.fetch_add(1, Ordering::Relaxed);
                    ids.push((s.id.clone(), len));
                }
                Err(e) => fail(file, format!("scenario {}: {e}", s.id)),
            }
        }
        if ids.len() == scenarios.len()
            && let Err(e) = cache.mark_done(file, read, &ids)
        {
            fail(file, e.to_string());
        }
    });
    let mut failures = failures.into_inner().unwrap_or_default();
    failures.extend(
        read_failures
            .into_iter()
            .map(|FileFailure { file, error }| (file, error.to_string())),
    );
    failures.sort();
    PreprocessReport {
        written: written.into_inner(),
        files_skipped: files.len() - todo.len(),
        fallbacks: fallbacks.into_inner(),
        failures,
    }
}
