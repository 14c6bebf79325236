//! Training data: the focal history and future of each sample, in the sample
//! frame, as flat f32 arrays; deterministic shuffled batches.

use prep::Sample;

use crate::error::ModelError;

/// Focal histories and futures of a set of samples.
///
/// `histories` is `[n, obs, 2]` and `futures` is `[n, pred, 2]`, row-major.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrajectorySet {
    /// Observed steps per sample.
    pub obs: usize,
    /// Future steps per sample.
    pub pred: usize,
    /// Histories, `[n, obs, 2]`.
    pub histories: Vec<f32>,
    /// Futures, `[n, pred, 2]`.
    pub futures: Vec<f32>,
    /// Scenario ids, `[n]`.
    pub ids: Vec<String>,
}

impl TrajectorySet {
    /// Collects the samples that have a future. All must share `obs` and `pred`.
    ///
    /// # Errors
    /// Samples of different shapes, or none with a future.
    pub fn from_samples<'a>(
        samples: impl IntoIterator<Item = &'a Sample>,
    ) -> Result<Self, ModelError> {
        let mut set = Self {
            obs: 0,
            pred: 0,
            histories: Vec::new(),
            futures: Vec::new(),
            ids: Vec::new(),
        };
        for s in samples {
            let Some(future) = &s.focal_future else {
                continue;
            };
            if set.ids.is_empty() {
                set.obs = s.focal_history.len();
                set.pred = future.len();
            } else if s.focal_history.len() != set.obs || future.len() != set.pred {
                return Err(ModelError::Data(format!(
                    "sample {} has {} + {} steps, others {} + {}",
                    s.scenario_id,
                    s.focal_history.len(),
                    future.len(),
                    set.obs,
                    set.pred
                )));
            }
            set.histories.extend(s.focal_history.iter().flatten());
            set.futures.extend(future.iter().flatten());
            set.ids.push(s.scenario_id.clone());
        }
        if set.ids.is_empty() {
            return Err(ModelError::Data(
                "no sample with a ground-truth future".into(),
            ));
        }
        Ok(set)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// History of sample `i`, `[obs * 2]`.
    pub fn history(&self, i: usize) -> &[f32] {
        &self.histories[i * self.obs * 2..(i + 1) * self.obs * 2]
    }

    /// Future of sample `i`, `[pred * 2]`.
    pub fn future(&self, i: usize) -> &[f32] {
        &self.futures[i * self.pred * 2..(i + 1) * self.pred * 2]
    }

    /// Checks a set read from disk: shapes consistent with `obs`, `pred` and the
    /// ids, every value finite.
    ///
    /// # Errors
    /// The first inconsistency, as a message.
    pub fn check(&self) -> Result<(), String> {
        let n = self.ids.len();
        if self.obs == 0 || self.pred == 0 {
            return Err(format!(
                "{} observed and {} future steps",
                self.obs, self.pred
            ));
        }
        if self.histories.len() != n * self.obs * 2 || self.futures.len() != n * self.pred * 2 {
            return Err(format!(
                "{n} samples but {} history and {} future values",
                self.histories.len(),
                self.futures.len()
            ));
        }
        if let Some(i) = self
            .histories
            .iter()
            .chain(&self.futures)
            .position(|v| !v.is_finite())
        {
            return Err(format!("value {i} is not finite"));
        }
        Ok(())
    }
}
