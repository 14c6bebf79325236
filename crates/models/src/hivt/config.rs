//! HiVT's config: sizes of the network and of its scene graph, its presets, its
//! check and its training defaults.

use serde::{Deserialize, Serialize};

use crate::config::{LrSchedule, ModelConfig, TrainConfig};
use crate::error::ConfigError;

/// Sizes of the network and of its scene graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HivtConfig {
    /// Embedding width `D`.
    pub hidden: usize,
    /// Attention heads (must divide `hidden`).
    pub heads: usize,
    /// Temporal transformer layers.
    pub temporal_layers: usize,
    /// Global interactor layers.
    pub global_layers: usize,
    /// Predicted modes `K`.
    pub modes: usize,
    /// Agent–agent edges are kept within this distance, metres.
    pub local_radius_m: f32,
    /// Lane → actor edges are kept where the lane vector starts within this
    /// distance of the actor, metres (HiVT uses its local radius for both).
    pub lane_radius_m: f32,
    /// Agents per scene (focal included), nearest first.
    pub max_agents: usize,
    /// Lane vectors per scene, nearest lanes first.
    pub max_lane_vectors: usize,
    /// Dropout probability.
    pub dropout: f64,
    /// At prediction, spread the K modes over the sample's top reference paths
    /// (lane frames): the scene re-expressed along each of P = min(paths, K)
    /// paths ([`prep::Sample::reframed`]); the K − P + 1 most probable modes
    /// along the selected path and the most probable one along each other path,
    /// each path's probabilities renormalized over its kept modes and scaled by
    /// its share of the K. (NN+map's ⌊K/P⌋ per path measured worse for HiVT.)
    /// Training is unchanged. `false` (the default, the paper's row): all K
    /// along the selected path.
    #[serde(skip_serializing_if = "is_false")]
    pub spread_over_paths: bool,
    /// The decoder's locations are offsets from a constant-velocity rollout of
    /// each agent ([`super::SceneBatch::velocity`] × steps ahead) instead of
    /// positions (the reference): a CPU-length run starts from that prior
    /// instead of from zero motion (docs/models/hivt.md). The CPU default; off in
    /// `hivt-64`. Checkpoints written before this field existed must be
    /// retrained: a stored config without it reads as the CPU default.
    pub predict_offsets: bool,
    /// Train on the focal agent only (the reference trains on every agent
    /// observed at the last step with a future; prediction and metrics are
    /// on the focal agent either way). The CPU default: with 4 quick-profile
    /// epochs the neighbours' mostly straight futures dominated the loss and
    /// the focal agent's turns were not learned (docs/models/hivt.md); off in
    /// `hivt-64`.
    pub train_focal_only: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl HivtConfig {
    /// HiVT-64, the reference `hparams.yaml` (653k parameters).
    pub fn hivt64() -> Self {
        Self {
            hidden: 64,
            heads: 8,
            temporal_layers: 4,
            global_layers: 3,
            modes: 6,
            local_radius_m: 50.0,
            lane_radius_m: 50.0,
            max_agents: 128,
            max_lane_vectors: 100_000,
            dropout: 0.1,
            spread_over_paths: false,
            predict_offsets: false,
            train_focal_only: false,
        }
    }
}

impl Default for HivtConfig {
    /// The CPU-sized config of the demos, chosen by measurement (docs/models/hivt.md):
    /// 20 m radii and 100 lane vectors train faster than 30 m and 200, and lanes
    /// within 50 m instead of 20 m gave no better validation FDE while training
    /// slower.
    fn default() -> Self {
        Self {
            hidden: 32,
            heads: 4,
            temporal_layers: 2,
            global_layers: 1,
            modes: 6,
            local_radius_m: 20.0,
            lane_radius_m: 20.0,
            max_agents: 16,
            max_lane_vectors: 100,
            dropout: 0.0,
            spread_over_paths: false,
            predict_offsets: true,
            train_focal_only: true,
        }
    }
}

impl ModelConfig for HivtConfig {
    fn check(&self) -> Result<(), ConfigError> {
        ConfigError::positive("hidden", self.hidden)?;
        ConfigError::positive("heads", self.heads)?;
        if !self.hidden.is_multiple_of(self.heads) {
            return Err(ConfigError::new(
                "heads",
                format!("{} heads do not divide hidden {}", self.heads, self.hidden),
            ));
        }
        ConfigError::positive("temporal_layers", self.temporal_layers)?;
        ConfigError::positive("global_layers", self.global_layers)?;
        ConfigError::positive("modes", self.modes)?;
        ConfigError::finite_positive("local_radius_m", f64::from(self.local_radius_m))?;
        ConfigError::finite_positive("lane_radius_m", f64::from(self.lane_radius_m))?;
        ConfigError::positive("max_agents", self.max_agents)?;
        if !(self.dropout.is_finite() && (0.0..1.0).contains(&self.dropout)) {
            return Err(ConfigError::new(
                "dropout",
                format!("{} must be in [0, 1)", self.dropout),
            ));
        }
        Ok(())
    }

    fn presets() -> Vec<(&'static str, &'static str, Self)> {
        vec![
            (
                "cpu",
                "CPU-sized (the default): hidden 32, 4 heads, 2 temporal + 1 global layers, agents and lanes within 20 m, 16 agents, 100 lane vectors, no dropout",
                Self::default(),
            ),
            (
                "hivt-64",
                "the paper's HiVT-64: hidden 64, 8 heads, 4 temporal + 3 global layers, 50 m, dropout 0.1 (train it as the paper: learning_rate 5e-4, batch_size 32, 64 epochs)",
                Self::hivt64(),
            ),
        ]
    }

    fn training_defaults(train: &mut TrainConfig<Self>) {
        // HiVT's optimiser: AdamW, weight decay 1e-4, cosine schedule. The paper's
        // 5e-4 at batch 32 is for 64 epochs (~400k steps); the CPU budget is a few
        // thousand steps, where a larger rate learns several times faster. Batch 8
        // at 2e-3 (docs/models/hivt.md): twice the steps of batch 16 at no cost
        // per sample, and a better seen minFDE on the quick profile than 16 / 3e-3.
        train.learning_rate = 2e-3;
        train.weight_decay = 1e-4;
        train.lr_schedule = LrSchedule::Cosine;
        train.batch_size = 8;
    }
}
