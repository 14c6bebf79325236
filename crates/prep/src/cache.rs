//! The sample cache: one postcard file per scenario under a folder named by the
//! normalizer config's hash, so a different config never reads a stale cache.
//! A sample's file is named by a readable prefix of its scenario id and a
//! 128-bit hash (SHA-256, cut) of the exact id ([`sample_file_name`]), and holds the id, which
//! [`Cache::read`] checks.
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
/// 3: candidate paths cut where they come back to themselves; 4: a CRC-32
/// trailer instead of FNV-1a 64, 10× faster to check on read; 5: the
/// compact form of [`crate::codec`]).
pub const SAMPLE_LAYOUT: u32 = 5;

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

/// The folder of `config`'s samples read with options of [`read_key`]
/// `read_key` under a cache root: [`config_key`], and `-r<hash>` of a
/// non-empty read key ([`Cache::open_read`]).
pub fn folder_name(config: &NormalizerConfig, read_key: &str) -> String {
    let mut name = config_key(config);
    if !read_key.is_empty() {
        name.push_str(&format!(
            "-r{:08x}",
            common::fnv1a64(read_key.as_bytes()) as u32
        ));
    }
    name
}

/// A file-name-safe version of an id (not injective: `a b` and `a_b` give
/// the same; [`sample_file_name`] adds a hash of the exact id).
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

/// Characters of the readable prefix of a sample's file name.
const NAME_PREFIX_CHARS: usize = 48;

/// The file name of scenario `id`'s sample: a readable prefix (the id made
/// file-name safe, at most [`NAME_PREFIX_CHARS`] characters), `-`, the first
/// 128 bits of the SHA-256 of the exact id in 32 lowercase hex digits,
/// `.sample`. The hash, unlike the prefix, depends on every byte of the id, so
/// distinct ids get distinct names unless their 128-bit hashes collide (and
/// [`Cache::read`] refuses a file holding another id's sample even then),
/// also on case-insensitive file systems (the hex digits are lowercase);
/// every name is at most 88 bytes long, whatever the id's length.
pub fn sample_file_name(id: &str) -> String {
    let prefix: String = safe(id).chars().take(NAME_PREFIX_CHARS).collect();
    format!(
        "{prefix}-{}.sample",
        &common::sha256_hex(id.as_bytes())[..32]
    )
}

/// Whether `name` has the form of [`sample_file_name`] (`…-<32 hex>.sample`).
fn is_current_name(name: &str) -> bool {
    name.strip_suffix(".sample")
        .and_then(|stem| stem.get(stem.len().checked_sub(33)?..))
        .and_then(|tail| tail.strip_prefix('-'))
        .is_some_and(|hex| {
            hex.len() == 32 && hex.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
        })
}

/// The file in a cache folder that says its samples are named by
/// [`sample_file_name`] (caches written before hold `<safe id>.sample` files).
const NAMES_MARKER: &str = "sample-names";

/// What [`NAMES_MARKER`] holds.
const NAMES_VERSION: &str = "prefix-sha256-128 1\n";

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

/// The file whose lock serializes builders of one cache folder.
const LOCK_FILE: &str = "build.lock";

/// A held build lock of a cache folder ([`Cache::lock`]); dropping it releases it.
#[derive(Debug)]
pub struct BuildLock {
    _file: std::fs::File,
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
        Self::open_read(root, config, "")
    }

    /// Like [`Cache::open`] for files read with options of [`read_key`]
    /// `read_key`: another window or origin gives other samples under the same
    /// scenario ids, so they get their own folder (`<config key>-r<hash>`; the
    /// default options keep the plain one).
    ///
    /// # Errors
    /// As [`Cache::open`].
    pub fn open_read(
        root: &Path,
        config: &NormalizerConfig,
        read_key: &str,
    ) -> Result<Self, PrepError> {
        let dir = root.join(folder_name(config, read_key));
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
        let cache = Self { dir };
        cache.drop_old_names()?;
        Ok(cache)
    }

    /// A cache written before samples were named by [`sample_file_name`] is
    /// rebuilt, not misread: its `<safe id>.sample` files (where two ids could
    /// share one) are never opened by the new names, so the marker of every
    /// input file lists samples that are missing and the file is normalized
    /// again ([`Cache::is_done`]). Here, once per folder (until
    /// [`NAMES_MARKER`] is written), those old files are removed so they do
    /// not take up space beside the new ones.
    fn drop_old_names(&self) -> Result<(), PrepError> {
        let marker = self.dir.join(NAMES_MARKER);
        if std::fs::read_to_string(&marker).is_ok_and(|m| m == NAMES_VERSION) {
            return Ok(());
        }
        let samples = self.dir.join("samples");
        let entries = std::fs::read_dir(&samples)
            .map_err(|e| cache_err(&samples, format!("cannot list: {e}")))?;
        for entry in entries {
            let entry = entry.map_err(|e| cache_err(&samples, format!("cannot list: {e}")))?;
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if name.ends_with(".sample") && !is_current_name(name) {
                let path = entry.path();
                match std::fs::remove_file(&path) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                        return Err(cache_err(
                            &path,
                            format!("cannot remove an old sample: {e}"),
                        ));
                    }
                    _ => {}
                }
            }
        }
        write_atomic(&marker, NAMES_VERSION.as_bytes())
    }

    /// Takes the folder's build lock (`build.lock`, an exclusive advisory file
    /// lock), waiting while another process holds it; released when the guard
    /// drops or its process ends, also by a crash, so a dead builder never
    /// blocks the others (its samples were written atomically: none is half there).
    ///
    /// # Errors
    /// The lock file cannot be opened or locked.
    pub fn lock(&self) -> Result<BuildLock, PrepError> {
        let path = self.dir.join(LOCK_FILE);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| cache_err(&path, format!("cannot open the build lock: {e}")))?;
        file.lock()
            .map_err(|e| cache_err(&path, format!("cannot take the build lock: {e}")))?;
        Ok(BuildLock { _file: file })
    }

    /// Opens an existing cache folder (`root/<key>/` as [`Cache::open`] made
    /// it) for reading, without creating anything.
    ///
    /// # Errors
    /// The folder or its `config.json` is missing.
    pub fn open_dir(dir: &Path) -> Result<Self, PrepError> {
        let config = dir.join("config.json");
        if !config.is_file() || !dir.join("samples").is_dir() {
            return Err(cache_err(
                dir,
                "not a sample cache folder (no config.json and samples/)",
            ));
        }
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    /// The config the folder was built with.
    ///
    /// # Errors
    /// `config.json` cannot be read or parsed.
    pub fn config(&self) -> Result<NormalizerConfig, PrepError> {
        let path = self.dir.join("config.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| cache_err(&path, format!("cannot read: {e}")))?;
        serde_json::from_str(&text).map_err(|e| cache_err(&path, format!("cannot parse: {e}")))
    }

    /// Removes the temporary files of unfinished writes under `samples/`,
    /// `done/` and the folder itself; returns how many. Call only while
    /// holding [`Cache::lock`] (no other writer is then running).
    fn remove_temporaries(&self) -> usize {
        let mut removed = 0;
        for dir in [
            self.dir.clone(),
            self.dir.join("samples"),
            self.dir.join("done"),
        ] {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for entry in entries.flatten() {
                if is_temporary(&entry.file_name()) && std::fs::remove_file(entry.path()).is_ok() {
                    removed += 1;
                }
            }
        }
        removed
    }

    /// The cache folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the sample of scenario `id` is stored: `samples/` and
    /// [`sample_file_name`], one file per distinct id.
    pub fn sample_path(&self, id: &str) -> PathBuf {
        self.dir.join("samples").join(sample_file_name(id))
    }

    /// The marker of input file `source`, named by its stem and a hash of its
    /// absolute path, so that a file reached by another spelling (relative to
    /// another working folder, or absolute) finds the same marker.
    fn marker(&self, source: &Path) -> PathBuf {
        let stem = source
            .file_stem()
            .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
        let absolute = std::path::absolute(source).unwrap_or_else(|_| source.to_path_buf());
        let hash = common::fnv1a64(absolute.to_string_lossy().as_bytes());
        self.dir
            .join("done")
            .join(format!("{}-{hash:016x}", safe(&stem)))
    }

    /// Beside a marker: the size and modification time of its source when it
    /// was read ([`source_stamp`]).
    fn stamp_path(marker: &Path) -> PathBuf {
        let mut p = marker.as_os_str().to_owned();
        p.push(".source");
        PathBuf::from(p)
    }

    /// Whether every sample of input file `source` is already stored: the file has the size and
    /// modification time it had when it was read (markers from before that was
    /// recorded: it is not newer than its marker), its marker lists each
    /// sample with its length, and every sample file is still there with that
    /// length (a deleted or truncated sample makes the file undone). A changed
    /// map is not detected: preprocess into another folder after changing maps.
    pub fn is_done(&self, source: &Path) -> bool {
        let marker = self.marker(source);
        let Ok(text) = std::fs::read_to_string(&marker) else {
            return false;
        };
        let unchanged = match std::fs::read_to_string(Self::stamp_path(&marker)) {
            Ok(stamp) => source_stamp(source).is_some_and(|now| now == stamp),
            Err(_) => {
                let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified());
                matches!((modified(source), modified(&marker)), (Ok(src), Ok(done)) if src <= done)
            }
        };
        unchanged
            && text.lines().all(|line| {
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

    /// Stores a sample atomically at [`Cache::sample_path`] of its scenario id:
    /// its compact bytes ([`crate::codec`], holding the id, `Sample::scenario_id`, which
    /// [`Cache::read`] checks), then their CRC-32 (IEEE, 4 bytes,
    /// little-endian). Returns the file's length.
    ///
    /// # Errors
    /// Encoding or writing fails.
    pub fn write(&self, sample: &Sample) -> Result<u64, PrepError> {
        let path = self.sample_path(&sample.scenario_id);
        let mut bytes = crate::codec::encode(sample)
            .map_err(|e| cache_err(&path, format!("cannot encode: {e}")))?;
        let sum = crc32fast::hash(&bytes);
        bytes.extend_from_slice(&sum.to_le_bytes());
        write_atomic(&path, &bytes)?;
        Ok(bytes.len() as u64)
    }

    /// Reads the sample of scenario `id`, verifying its checksum and that it is
    /// the sample of `id` (the id stored in it, `Sample::scenario_id`, is
    /// exactly `id`).
    ///
    /// # Errors
    /// The file is missing, truncated, fails its checksum, does not decode, or
    /// holds another scenario's sample (naming both ids).
    pub fn read(&self, id: &str) -> Result<Sample, PrepError> {
        self.read_at(&self.sample_path(id), id)
    }

    /// [`Cache::read`] with the sample's file already named
    /// ([`Cache::sample_path`] of `id`; a reader of many batches names each
    /// file once).
    pub fn read_at(&self, path: &Path, id: &str) -> Result<Sample, PrepError> {
        let path = path.to_path_buf();
        let bytes =
            std::fs::read(&path).map_err(|e| cache_err(&path, format!("cannot read: {e}")))?;
        let Some(split) = bytes.len().checked_sub(4) else {
            return Err(cache_err(&path, "truncated sample"));
        };
        let (body, sum) = bytes.split_at(split);
        let mut stored = [0u8; 4];
        stored.copy_from_slice(sum);
        if crc32fast::hash(body) != u32::from_le_bytes(stored) {
            return Err(cache_err(&path, "corrupt sample (checksum mismatch)"));
        }
        let sample: Sample = crate::codec::decode(body)
            .map_err(|e| cache_err(&path, format!("cannot decode: {e}")))?;
        if sample.scenario_id != id {
            return Err(cache_err(
                &path,
                format!(
                    "holds the sample of scenario {:?}, not of {id:?} (a file name collision or a misplaced file)",
                    sample.scenario_id
                ),
            ));
        }
        sample
            .check()
            .map_err(|why| cache_err(&path, format!("an inconsistent sample: {why}")))?;
        Ok(sample)
    }

    /// Records `source` as done: first its stamp taken before it was read,
    /// then the marker listing its samples (the marker is what counts).
    fn mark_done(
        &self,
        source: &Path,
        stamp: Option<&str>,
        samples: &[(String, u64)],
    ) -> Result<(), PrepError> {
        let marker = self.marker(source);
        let stamp_path = Self::stamp_path(&marker);
        match stamp {
            Some(stamp) => write_atomic(&stamp_path, stamp.as_bytes())?,
            None => {
                let _ = std::fs::remove_file(&stamp_path);
            }
        }
        let lines: Vec<String> = samples
            .iter()
            .map(|(id, len)| format!("{id}\t{len}"))
            .collect();
        write_atomic(&marker, lines.join("\n").as_bytes())
    }
}

/// A file's size and modification time (nanoseconds since the epoch), or
/// `None` when they cannot be read.
fn source_stamp(source: &Path) -> Option<String> {
    let meta = std::fs::metadata(source).ok()?;
    let since = meta
        .modified()
        .ok()?
        .duration_since(std::time::UNIX_EPOCH)
        .ok()?;
    Some(format!("{} {}", meta.len(), since.as_nanos()))
}

/// What of the read options changes the samples of a `kind` file besides the
/// map: the windows (CommonRoad, INTERACTION), the Lanelet2 origin
/// (INTERACTION) and the tracks to predict taken (Waymo Open Motion, ScenarioNet). Empty when they are the defaults or do not apply, so that
/// Argoverse caches and default ones keep their folder ([`Cache::open_read`]).
pub fn read_key(kind: DatasetKind, read: &ReadOptions) -> String {
    let default = ReadOptions::default();
    let mut key = Vec::new();
    if matches!(kind, DatasetKind::CommonRoad | DatasetKind::Interaction)
        && read.windows != default.windows
    {
        let w = &read.windows;
        key.push(format!("window {}+{}+{}", w.obs_s, w.pred_s, w.stride_s));
    }
    if kind == DatasetKind::Interaction && read.origin != default.origin {
        key.push(format!(
            "origin {},{}",
            read.origin.lat_deg, read.origin.lon_deg
        ));
    }
    if matches!(kind, DatasetKind::Womd | DatasetKind::ScenarioNet)
        && read.targets != default.targets
    {
        key.push(format!("targets {:?}", read.targets).to_lowercase());
    }
    key.join(" ")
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
    /// Temporary files of writes that never finished (a builder killed
    /// mid-write) found and removed before this run started.
    pub temporaries_removed: usize,
}

/// Whether `name` is the temporary file of an atomic write
/// ([`common::write_atomic`]: `.<name>.<pid>-<n>.tmp<ext>`), never a result.
fn is_temporary(name: &std::ffi::OsStr) -> bool {
    let name = name.to_string_lossy();
    name.starts_with('.') && name.contains(".tmp")
}

/// Normalizes every scenario of `files` into `cache`, in parallel, with a progress
/// bar when `progress`; files finished by an earlier run are skipped.
///
/// The whole run holds the cache folder's build lock ([`Cache::lock`]): of
/// several processes (DataLoader workers, DDP ranks, two jobs) preprocessing
/// into one folder, one builds while the others wait, then find its files done.
pub fn preprocess(
    files: &[PathBuf],
    kind: DatasetKind,
    read: &ReadOptions,
    config: &NormalizerConfig,
    cache: &Cache,
    progress: bool,
) -> PreprocessReport {
    let _lock = match cache.lock() {
        Ok(lock) => lock,
        Err(e) => {
            return PreprocessReport {
                failures: vec![(cache.dir().to_path_buf(), e.to_string())],
                ..Default::default()
            };
        }
    };
    // Only a holder of the lock writes here: a temporary file now is the
    // remains of a builder that died mid-write.
    let temporaries_removed = cache.remove_temporaries();
    // Each file's stamp is taken before it is read: a file rewritten while it
    // is read is not taken for done next time.
    let todo: Vec<(PathBuf, Option<String>)> = files
        .iter()
        .filter(|f| !cache.is_done(f))
        .map(|f| (f.clone(), source_stamp(f)))
        .collect();
    let stamps: std::collections::HashMap<&Path, Option<&str>> = todo
        .iter()
        .map(|(f, s)| (f.as_path(), s.as_deref()))
        .collect();
    let todo_files: Vec<PathBuf> = todo.iter().map(|(f, _)| f.clone()).collect();
    let written = AtomicUsize::new(0);
    let fallbacks = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    let fail = |file: &Path, message: String| {
        if let Ok(mut f) = failures.lock() {
            f.push((file.to_path_buf(), message));
        }
    };
    let read_failures =
        dataset::for_each_file(&todo_files, kind, read, progress, |file, scenarios| {
            let mut ids = Vec::with_capacity(scenarios.len());
            for s in &scenarios {
                let written_sample = normalize(s, config).and_then(|sample| {
                    let fell_back = matches!(
                        sample.transform,
                        crate::SampleTransform::Frenet { fallback: true, .. }
                    );
                    cache.write(&sample).map(|len| (len, fell_back))
                });
                match written_sample {
                    Ok((len, fell_back)) => {
                        if fell_back {
                            fallbacks.fetch_add(1, Ordering::Relaxed);
                        }
                        written.fetch_add(1, Ordering::Relaxed);
                        ids.push((s.id.clone(), len));
                    }
                    Err(e) => fail(file, format!("scenario {}: {e}", s.id)),
                }
            }
            if ids.len() == scenarios.len()
                && let Err(e) = cache.mark_done(file, stamps.get(file).copied().flatten(), &ids)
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
        files_skipped: files.len() - todo_files.len(),
        fallbacks: fallbacks.into_inner(),
        failures,
        temporaries_removed,
    }
}

/// Which of `n` shards a preprocessing job takes: `index` in `0..count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This job's shard, `0..count`.
    pub index: usize,
    /// Shards in all, ≥ 1.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` with `0 ≤ I < N`.
    fn from_str(text: &str) -> Result<Self, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("shard {text:?} is not I/N (e.g. 0/4)"))?;
        let parse = |v: &str, what: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("shard {text:?}: {what} {v:?} is not a whole number"))
        };
        let (index, count) = (parse(i, "index")?, parse(n, "count")?);
        if count == 0 {
            return Err(format!("shard {text:?}: the count must be at least 1"));
        }
        if index >= count {
            return Err(format!(
                "shard {text:?}: the index must be below the count (0..{count})"
            ));
        }
        Ok(Self { index, count })
    }
}

impl Shard {
    /// This shard's files of `files` (which the caller lists in a fixed
    /// order): every `count`-th, starting at `index`. The shards of `0..count`
    /// are disjoint and together hold every file; a file's shard depends only
    /// on its position, so every job computes the same partition.
    pub fn of<T: Clone>(&self, files: &[T]) -> Vec<T> {
        files
            .iter()
            .skip(self.index)
            .step_by(self.count)
            .cloned()
            .collect()
    }
}

/// Normalizes what is missing of `entries` (scenario id, its file) into
/// `cache` ([`preprocess`], under the build lock) and reads their samples in
/// the order given; a sample that fails to read (deleted, truncated or
/// corrupt since its file was marked done) has its file recomputed, once.
///
/// # Errors
/// Files that fail to normalize (each named), or samples still unreadable
/// after their file was recomputed.
pub fn load(
    entries: &[(&str, &Path)],
    kind: DatasetKind,
    read: &ReadOptions,
    config: &NormalizerConfig,
    cache: &Cache,
    progress: bool,
) -> Result<Vec<Sample>, PrepError> {
    build(entries, kind, read, config, cache, progress)?;
    let mut out = Vec::with_capacity(entries.len());
    let mut stale: Vec<PathBuf> = Vec::new();
    for (id, file) in entries {
        match cache.read(id) {
            Ok(s) => out.push(Some(s)),
            Err(_) => {
                out.push(None);
                stale.push(file.to_path_buf());
            }
        }
    }
    if !stale.is_empty() {
        stale.sort();
        stale.dedup();
        for f in &stale {
            cache.forget(f)?;
        }
        let again = preprocess(&stale, kind, read, config, cache, false);
        if let Some((f, why)) = again.failures.first() {
            return Err(cache_err(
                f,
                format!(
                    "recomputing stale samples: {} file(s) failed, first: {why}",
                    again.failures.len()
                ),
            ));
        }
    }
    entries
        .iter()
        .zip(out)
        .map(|((id, _), s)| match s {
            Some(s) => Ok(s),
            None => cache.read(id),
        })
        .collect()
}

/// Normalizes what is missing of the files of `entries` into `cache`
/// ([`preprocess`], under the build lock), without reading the samples back.
///
/// # Errors
/// Files that fail to normalize: how many, each named with why.
pub fn build(
    entries: &[(&str, &Path)],
    kind: DatasetKind,
    read: &ReadOptions,
    config: &NormalizerConfig,
    cache: &Cache,
    progress: bool,
) -> Result<PreprocessReport, PrepError> {
    let mut files: Vec<PathBuf> = entries.iter().map(|(_, f)| f.to_path_buf()).collect();
    files.sort();
    files.dedup();
    let report = preprocess(&files, kind, read, config, cache, progress);
    if !report.failures.is_empty() {
        let list: Vec<String> = report
            .failures
            .iter()
            .map(|(f, why)| format!("  {}: {why}", f.display()))
            .collect();
        return Err(cache_err(
            cache.dir(),
            format!(
                "{} file(s) could not be normalized:\n{}",
                report.failures.len(),
                list.join("\n")
            ),
        ));
    }
    Ok(report)
}

/// What a cache folder holds ([`info`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CacheInfo {
    /// The folder.
    pub dir: PathBuf,
    /// Its config.
    pub config: NormalizerConfig,
    /// Sample files.
    pub samples: usize,
    /// Their bytes.
    pub sample_bytes: u64,
    /// Input files marked done.
    pub inputs_done: usize,
    /// Bytes of those input files when they were read (from their stamps;
    /// inputs done before stamps were recorded are not counted).
    pub input_bytes: u64,
    /// Scenarios those inputs gave (the samples their markers list).
    pub input_scenarios: usize,
}

impl CacheInfo {
    /// Cache bytes per sample (0 without samples).
    pub fn bytes_per_sample(&self) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            self.sample_bytes as f64 / self.samples as f64
        }
    }

    /// Input bytes per scenario (0 without stamped inputs).
    pub fn input_bytes_per_scenario(&self) -> f64 {
        if self.input_scenarios == 0 {
            0.0
        } else {
            self.input_bytes as f64 / self.input_scenarios as f64
        }
    }
}

fn list(dir: &Path) -> Result<Vec<PathBuf>, PrepError> {
    let mut out = Vec::new();
    let entries =
        std::fs::read_dir(dir).map_err(|e| cache_err(dir, format!("cannot list: {e}")))?;
    for entry in entries {
        out.push(
            entry
                .map_err(|e| cache_err(dir, format!("cannot list: {e}")))?
                .path(),
        );
    }
    out.sort();
    Ok(out)
}

/// The config folders under `path`: `path` itself when it is one, else its
/// subfolders that are (a cache root such as `preprocess --out`).
///
/// # Errors
/// `path` cannot be listed, or holds no cache folder.
pub fn folders(path: &Path) -> Result<Vec<Cache>, PrepError> {
    if let Ok(cache) = Cache::open_dir(path) {
        return Ok(vec![cache]);
    }
    let found: Vec<Cache> = list(path)?
        .iter()
        .filter_map(|p| Cache::open_dir(p).ok())
        .collect();
    if found.is_empty() {
        return Err(cache_err(
            path,
            "holds no sample cache (no folder with config.json and samples/)",
        ));
    }
    Ok(found)
}

/// Sizes and counts of a cache folder.
///
/// # Errors
/// The folder cannot be listed or its config read.
pub fn info(cache: &Cache) -> Result<CacheInfo, PrepError> {
    let config = cache.config()?;
    let mut samples = 0;
    let mut sample_bytes = 0;
    for p in list(&cache.dir.join("samples"))? {
        let temporary = p.file_name().is_some_and(is_temporary);
        if !temporary && p.extension().is_some_and(|e| e == "sample") {
            samples += 1;
            sample_bytes += std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        }
    }
    let (mut inputs_done, mut input_bytes, mut input_scenarios) = (0, 0, 0);
    for p in list(&cache.dir.join("done"))? {
        if p.extension().is_some_and(|e| e == "source") || p.file_name().is_some_and(is_temporary) {
            continue;
        }
        inputs_done += 1;
        let stamp = std::fs::read_to_string(Cache::stamp_path(&p)).ok();
        let bytes = stamp
            .as_deref()
            .and_then(|s| s.split_whitespace().next())
            .and_then(|b| b.parse::<u64>().ok());
        if let Some(bytes) = bytes {
            input_bytes += bytes;
            input_scenarios += std::fs::read_to_string(&p)
                .map(|t| t.lines().count())
                .unwrap_or(0);
        }
    }
    Ok(CacheInfo {
        dir: cache.dir.clone(),
        config,
        samples,
        sample_bytes,
        inputs_done,
        input_bytes,
        input_scenarios,
    })
}

/// What [`merge`] did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct MergeReport {
    /// Config folders merged into.
    pub folders: usize,
    /// Files copied.
    pub copied: usize,
    /// Files already there with the same bytes.
    pub same: usize,
}

/// Merges cache roots (each the `--out` of a `preprocess --shard I/N` job)
/// into `out`: every config folder's samples, markers and stamps, hard-linked
/// where `out` is on the same file system, else copied atomically. The shards of one run are disjoint, so `out` then equals the
/// cache one unsharded run writes, file for file and byte for byte.
///
/// # Errors
/// A shard that holds no cache, a file that exists on both sides with
/// different bytes (shards of different runs or data; nothing is
/// overwritten), or a copy that fails.
pub fn merge(shards: &[PathBuf], out: &Path) -> Result<MergeReport, PrepError> {
    let mut report = MergeReport::default();
    let mut seen = std::collections::BTreeSet::new();
    for shard in shards {
        for cache in folders(shard)? {
            let name = cache.dir.file_name().map(PathBuf::from).unwrap_or_default();
            let target = out.join(&name);
            if seen.insert(name) {
                report.folders += 1;
            }
            for sub in ["", "samples", "done"] {
                let from_dir = cache.dir.join(sub);
                let to_dir = target.join(sub);
                std::fs::create_dir_all(&to_dir)
                    .map_err(|e| cache_err(&to_dir, format!("cannot create: {e}")))?;
                for from in list(&from_dir)? {
                    let Some(file) = from.file_name() else {
                        continue;
                    };
                    if !from.is_file() || file == LOCK_FILE || is_temporary(file) {
                        continue;
                    }
                    let to = to_dir.join(file);
                    // Cache files are never changed in place (every write is a
                    // new file renamed over the old), so a hard link is a copy.
                    if std::fs::hard_link(&from, &to).is_ok() {
                        report.copied += 1;
                        continue;
                    }
                    let bytes = std::fs::read(&from)
                        .map_err(|e| cache_err(&from, format!("cannot read: {e}")))?;
                    match std::fs::read(&to) {
                        Ok(existing) if existing == bytes => report.same += 1,
                        Ok(_) => {
                            return Err(cache_err(
                                &to,
                                format!(
                                    "differs from {} (shards of different runs, configs or data?); nothing overwritten",
                                    from.display()
                                ),
                            ));
                        }
                        Err(_) => {
                            write_atomic(&to, &bytes)?;
                            report.copied += 1;
                        }
                    }
                }
            }
        }
    }
    Ok(report)
}
