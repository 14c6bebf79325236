//! The plug-in point every predictor implements: a batch of [`Sample`]s in, K
//! modes per sample out, each mode tagged with the reference path (frame) it is
//! expressed in, so single-frame models and one-mode-per-path models share one
//! way back to the city frame.

use frenet::Point2;
use prep::{PrepError, Sample};

use crate::error::ModelError;

/// One predicted trajectory, in the frame of one of the sample's reference paths.
#[derive(Clone, Debug, PartialEq)]
pub struct Mode {
    /// The frame the points are in: reference path `path` of the sample's
    /// transform (`prep::SampleTransform::frame_map(path)`); 0 is the sample's own
    /// frame (and the only one of a Cartesian sample).
    pub path: usize,
    /// `[pred_steps]` positions in that frame, metres.
    pub points_sample: Vec<[f32; 2]>,
}

/// The K modes of one sample, best first when there are no probabilities.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Forecast {
    /// The modes.
    pub modes: Vec<Mode>,
    /// One probability per mode (summing to 1), or `None` for deterministic models,
    /// whose mode order is their ranking.
    pub probabilities: Option<Vec<f64>>,
}

impl Forecast {
    /// The modes in the city frame, `[K][pred_steps]`, metres.
    ///
    /// # Errors
    /// A mode names a reference path the sample does not hold, or a point cannot
    /// be transformed back.
    pub fn modes_city(&self, sample: &Sample) -> Result<Vec<Vec<Point2>>, PrepError> {
        // Each reference path's frame is built once, however many modes use it.
        let mut maps: std::collections::BTreeMap<usize, prep::FrameMap> = Default::default();
        self.modes
            .iter()
            .map(|m| {
                let map = match maps.entry(m.path) {
                    std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
                    std::collections::btree_map::Entry::Vacant(e) => {
                        e.insert(sample.transform.frame_map(m.path)?)
                    }
                };
                m.points_sample
                    .iter()
                    .map(|q| map.to_city([f64::from(q[0]), f64::from(q[1])]))
                    .collect()
            })
            .collect()
    }
}

/// A trained predictor.
pub trait Forecaster {
    /// Predicts up to `k` modes for every sample, in order.
    ///
    /// # Errors
    /// A sample the model cannot use (wrong number of steps, a path it cannot
    /// re-normalize along).
    fn predict(&self, samples: &[&Sample], k: usize) -> Result<Vec<Forecast>, ModelError>;
}

/// Softmax of mode scores (logits), in f64.
pub(crate) fn softmax(x: &[f32]) -> Vec<f64> {
    let max = x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f64> = x.iter().map(|&v| f64::from(v - max).exp()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|v| v / s).collect()
}
