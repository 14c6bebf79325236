//! NN+map: exact nearest neighbours over the training histories (sum of squared
//! distances over the observed steps, in the sample frame); the prediction is the
//! futures of the nearest training samples (ties: lower index), applied in the
//! query's own frame. "Training" builds and saves the index (`nn.index`). The
//! registry names it `nn` (the module is `nearest`, apart from `burn::nn`).
//!
//! **Modes over reference paths** (as argoverse-forecasting's NN+map spreads its
//! K predictions over the candidate centerlines): in a lane frame with `P` kept
//! paths, the history is re-normalized along each of the top `min(P, K)` paths,
//! neighbours are searched in that path's frame, and path `j` (by ranking) gets
//! `⌊K / P⌋` modes, one more for the first `K mod P` paths. Modes are ordered by
//! neighbour rank, then path rank (the best neighbour along every path first),
//! so K = 1 is the nearest neighbour along the selected path. Cartesian samples
//! have one frame: the `K` nearest. `"spread_over_paths": false` keeps all `K`
//! along the selected path.

use std::path::Path;

use prep::{Sample, SampleTransform};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{ModelConfig, TrainConfig, TrainJob, parse_config};
use crate::data::TrajectorySet;
use crate::error::{ConfigError, ModelError, io_error, write_file};
use crate::forecast::{Forecast, Forecaster, Mode};
use crate::train::EpochMetrics;

/// NN+map's config (the training fields of its config are ignored).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NnConfig {
    /// Spread the K modes over the top reference paths (see the module doc);
    /// `false`: all K along the selected path.
    pub spread_over_paths: bool,
}

impl Default for NnConfig {
    fn default() -> Self {
        Self {
            spread_over_paths: true,
        }
    }
}

impl ModelConfig for NnConfig {
    fn check(&self) -> Result<(), ConfigError> {
        Ok(())
    }

    fn presets() -> Vec<(&'static str, &'static str, Self)> {
        vec![
            (
                "exact",
                "exact search, K modes spread over the top reference paths",
                Self::default(),
            ),
            (
                "single-path",
                "exact search, all K modes along the selected path",
                Self {
                    spread_over_paths: false,
                },
            ),
        ]
    }
}

/// The training set, ready for queries.
#[derive(Clone, Debug)]
pub struct NearestNeighbours {
    set: TrajectorySet,
    spread_over_paths: bool,
}

/// Training samples per parallel chunk of the search.
const CHUNK: usize = 4096;

/// The index file of a run.
const INDEX_FILE: &str = "nn.index";

impl NearestNeighbours {
    /// Indexes a training set ("training" NN+map is building this index), with
    /// the modes spread over reference paths.
    pub fn new(set: TrajectorySet) -> Self {
        Self {
            set,
            spread_over_paths: true,
        }
    }

    /// The same index with `config`'s mode rule.
    pub fn with_config(self, config: &NnConfig) -> Self {
        Self {
            spread_over_paths: config.spread_over_paths,
            ..self
        }
    }

    /// The forecast of one sample (see the module doc for the rule).
    fn forecast(&self, s: &Sample, k: usize) -> Result<Forecast, ModelError> {
        let paths = match &s.transform {
            SampleTransform::Frenet { paths, .. } if self.spread_over_paths => paths.len().min(k),
            _ => 1,
        };
        let flat = |h: &[[f32; 2]]| -> Vec<f32> { h.iter().flatten().copied().collect() };
        // Per path: its neighbours' futures, nearest first.
        let mut per_path: Vec<Vec<Vec<f32>>> = Vec::with_capacity(paths);
        if paths <= 1 {
            per_path.push(NearestNeighbours::predict(self, &flat(&s.focal_history), k));
        } else {
            let frame0 = s.transform.frame_map(0)?;
            let city: Vec<frenet::Point2> = s
                .focal_history
                .iter()
                .map(|q| frame0.to_city([f64::from(q[0]), f64::from(q[1])]))
                .collect::<Result<_, _>>()?;
            for j in 0..paths {
                let quota = k / paths + usize::from(j < k % paths);
                let history: Vec<f32> = s
                    .transform
                    .frame_map(j)?
                    .to_sample_many(&city)?
                    .iter()
                    .flat_map(|q| [q[0] as f32, q[1] as f32])
                    .collect();
                per_path.push(NearestNeighbours::predict(self, &history, quota));
            }
        }
        let depth = per_path.iter().map(Vec::len).max().unwrap_or(0);
        let mut modes = Vec::with_capacity(k);
        for rank in 0..depth {
            for (path, futures) in per_path.iter().enumerate() {
                if let Some(f) = futures.get(rank) {
                    modes.push(Mode {
                        path,
                        points_sample: f.chunks(2).map(|q| [q[0], q[1]]).collect(),
                    });
                }
            }
        }
        Ok(Forecast {
            modes,
            probabilities: None,
        })
    }

    /// The indexed set.
    pub fn set(&self) -> &TrajectorySet {
        &self.set
    }

    /// The `k` nearest training samples to `history` (`[obs * 2]`): `(index,
    /// squared distance)`, nearest first, ties by index. Exact.
    pub fn query(&self, history: &[f32], k: usize) -> Vec<(usize, f32)> {
        let d = self.set.obs * 2;
        let n = self.set.len();
        if history.len() != d || k == 0 || n == 0 {
            return Vec::new();
        }
        let chunks: Vec<Vec<(usize, f32)>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut best: Vec<(usize, f32)> = Vec::with_capacity(k + 1);
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let row = self.set.history(i);
                    let dist: f32 = row
                        .iter()
                        .zip(history)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum();
                    insert(&mut best, (i, dist), k);
                }
                best
            })
            .collect();
        let mut best = Vec::with_capacity(k + 1);
        for c in chunks {
            for item in c {
                insert(&mut best, item, k);
            }
        }
        best
    }

    /// Futures (`[pred * 2]` each) of the `k` nearest neighbours of `history`.
    pub fn predict(&self, history: &[f32], k: usize) -> Vec<Vec<f32>> {
        self.query(history, k)
            .into_iter()
            .map(|(i, _)| self.set.future(i).to_vec())
            .collect()
    }
}

impl Forecaster for NearestNeighbours {
    fn predict(&self, samples: &[&Sample], k: usize) -> Result<Vec<Forecast>, ModelError> {
        samples
            .iter()
            .map(|s| {
                if s.focal_history.len() != self.set.obs {
                    return Err(ModelError::Data(format!(
                        "sample {} has {} observed steps, the index {}",
                        s.scenario_id,
                        s.focal_history.len(),
                        self.set.obs
                    )));
                }
                self.forecast(s, k)
            })
            .collect()
    }
}

/// Keeps `best` sorted by (distance, index) with at most `k` entries.
fn insert(best: &mut Vec<(usize, f32)>, item: (usize, f32), k: usize) {
    let pos = best.partition_point(|&(i, d)| d < item.1 || (d == item.1 && i < item.0));
    if pos < k {
        best.insert(pos, item);
        best.truncate(k);
    }
}

/// Builds the index of the training samples and saves it with the config.
///
/// # Errors
/// A bad config, no usable sample, or a file that cannot be written.
pub fn train(job: &TrainJob<'_>) -> Result<Vec<EpochMetrics>, ModelError> {
    let config = parse_config::<NnConfig>(job.config)?;
    let set = TrajectorySet::from_samples(job.train)?;
    std::fs::create_dir_all(job.run).map_err(|e| io_error(job.run, e))?;
    let index = job.run.join(INDEX_FILE);
    let bytes = postcard::to_stdvec(&set).map_err(|e| io_error(&index, e))?;
    write_file(&index, &bytes)?;
    let config_path = job.run.join("config.json");
    let text = serde_json::to_string_pretty(&config).map_err(|e| io_error(&config_path, e))?;
    write_file(&config_path, text.as_bytes())?;
    Ok(Vec::new())
}

/// Loads the index of a run.
///
/// # Errors
/// A missing or corrupt index.
pub fn load(run: &Path) -> Result<Box<dyn Forecaster>, ModelError> {
    let path = run.join(INDEX_FILE);
    let bytes = std::fs::read(&path).map_err(|e| io_error(&path, e))?;
    let set: TrajectorySet = postcard::from_bytes(&bytes)
        .map_err(|e| io_error(&path, format!("not an NN+map index: {e}")))?;
    set.check()
        .map_err(|why| io_error(&path, format!("a corrupt NN+map index: {why}")))?;
    // The mode rule from the run's config (a run without one: the default).
    let config_path = run.join("config.json");
    let config: NnConfig = match std::fs::read_to_string(&config_path) {
        Ok(text) => {
            serde_json::from_str::<TrainConfig<NnConfig>>(&text)
                .map_err(|e| io_error(&config_path, format!("not an NN+map config: {e}")))?
                .model
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => NnConfig::default(),
        Err(e) => return Err(io_error(&config_path, e)),
    };
    Ok(Box::new(NearestNeighbours::new(set).with_config(&config)))
}
