//! Frenét+ normalization, plug-and-play between any data source and any model:
//! the frames and what defines them ([`frame`]), candidate reference paths from
//! the lane graph ([`candidates`]), S1 + S2 selection on the observed history
//! only ([`select`]), the Cartesian and Frenét normalizers with their exact
//! inverse ([`normalize`]), route choice over several candidate paths
//! ([`routes`]), the sample cache ([`cache`]), and padded batches
//! with their batched inverse ([`collate`]).
//!
//! ```no_run
//! use prep::{Frame, NormalizerConfig, normalize};
//! # fn demo(scenario: &scene::Scenario) -> Result<(), prep::PrepError> {
//! let config = NormalizerConfig { frame: Frame::Frenet, ..Default::default() };
//! let sample = normalize(scenario, &config)?;
//! // A model predicts in the sample frame; bring its modes back to the city frame.
//! let modes = vec![sample.focal_future.clone().unwrap_or_default()];
//! let city = sample.denormalize(&modes)?;
//! # Ok(()) }
//! ```

pub mod cache;
pub mod candidates;
pub mod codec;
pub mod collate;
pub mod diagnose;
pub mod frame;
pub mod normalize;
pub mod routes;
pub mod select;

pub use candidates::{CandidateConfig, CandidatePath, Candidates, candidate_paths};
pub use frame::{DEFAULT_ROUTE_PATHS, Frame, MAX_ROUTE_PATHS, Projection, Ranking};
pub use normalize::{
    FrameMap, LaneAttributes, NormalizerConfig, Sample, SampleTransform, normalize,
};
pub use select::{Ranked, Selection, rank, rank_in_lane_polygons, rank_oracle, select_reference};

use std::path::PathBuf;

/// Why preprocessing failed.
#[derive(Debug, thiserror::Error)]
pub enum PrepError {
    /// The focal track lacks a position at an observed step.
    #[error("scenario {0}: the focal track is missing at an observed step")]
    FocalIncomplete(String),
    /// A reference path could not be built or a point transformed.
    #[error(transparent)]
    Frenet(#[from] frenet::FrenetError),
    /// A sample holds fewer reference paths than asked for.
    #[error("reference path {index} requested, the sample has {count}")]
    NoSuchPath {
        /// Requested index.
        index: usize,
        /// Paths in the sample.
        count: usize,
    },
    /// A scenario file could not be read.
    #[error(transparent)]
    Scene(#[from] scene::SceneError),
    /// A normalizer config value that cannot be used (never clamped).
    #[error("normalizer config field `{field}`: {why}")]
    Config {
        /// The field.
        field: &'static str,
        /// Why it is rejected.
        why: String,
    },
    /// A cache file could not be written or read.
    #[error("{message} ({})", path.display())]
    Cache {
        /// What went wrong.
        message: String,
        /// The file or folder.
        path: PathBuf,
    },
    /// Samples that cannot be batched together, or a batch's arrays that disagree.
    #[error("batch: {0}")]
    Batch(String),
}
