//! WIMP's config: sizes, scene, EWTA schedule and augmentation, its presets
//! and its check.

use serde::{Deserialize, Serialize};

use super::centerline::CenterlineConfig;
use crate::config::{ModelConfig, TrainConfig};
use crate::error::ConfigError;

/// WIMP's sizes, scene, schedule and augmentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WimpConfig {
    /// Hidden width `d` of every layer.
    pub hidden: usize,
    /// Layers of each of the four LSTMs.
    pub layers: usize,
    /// Mixtures (predicted modes).
    pub mixtures: usize,
    /// Graph attention heads.
    pub heads: usize,
    /// Graph attention iterations.
    pub graph_iterations: usize,
    /// Steps between a point and its waypoint.
    pub waypoint_step: usize,
    /// Dropout between LSTM layers and on the graph attention weights.
    pub dropout: f64,
    /// Social agents per scene (nearest first).
    pub max_social: usize,
    /// Distance between centerline points, metres.
    pub centerline_spacing_m: f32,
    /// Most points per centerline.
    pub centerline_points: usize,
    /// Centerlines start this far behind the agent's first observed point, metres.
    pub centerline_back_m: f32,
    /// An observed point this close to a lane's centerline is in the lane, metres.
    pub lane_half_width_m: f32,
    /// The encoder attends to each agent's centerline up to this far past the
    /// point nearest its last observed position, metres (its waypoints are at
    /// most `waypoint_step` steps ahead); the decoder to the whole focal one.
    pub encoder_centerline_ahead_m: f32,
    /// Positions enter the convolutions in this unit, metres (the reference:
    /// 1; larger keeps a short run's activations and attention scores out of
    /// saturation).
    pub input_unit_m: f32,
    /// Waypoints and positions are predicted as offsets from a constant-velocity
    /// rollout (the agent's position and median displacement over the last
    /// `waypoint_step` steps at the step the encoder's waypoint starts from;
    /// the focal agent's last observed ones for the decoder's points and
    /// waypoints) instead of absolutely (the reference): a CPU-length run
    /// learns them in a few epochs (docs/models/wimp.md).
    pub predict_offsets: bool,
    /// EWTA: epochs per decrement of `k` (the reference's `k_value_threshold`,
    /// 10); 0 spreads `k` from `mixtures` down to 1 evenly over the run.
    pub ewta_epochs_per_k: usize,
    /// Largest training rotation, degrees (Cartesian frame only).
    pub augment_rotation_deg: f32,
    /// Largest training shift per coordinate, metres.
    pub augment_shift_m: f32,
}

impl WimpConfig {
    /// The README's WIMP: hidden 512, 4-layer LSTMs, 6 mixtures, 4 heads, 30
    /// social agents (57.8M parameters).
    pub fn paper() -> Self {
        Self {
            hidden: 512,
            layers: 4,
            mixtures: 6,
            heads: 4,
            graph_iterations: 1,
            waypoint_step: 5,
            dropout: 0.5,
            max_social: 30,
            centerline_spacing_m: 2.0,
            centerline_points: 80,
            centerline_back_m: 5.0,
            lane_half_width_m: 1.8,
            encoder_centerline_ahead_m: 1000.0,
            input_unit_m: 1.0,
            predict_offsets: false,
            ewta_epochs_per_k: 10,
            augment_rotation_deg: 27.0,
            augment_shift_m: 1.0,
        }
    }

    /// The centerline builder's part.
    pub fn centerline(&self) -> CenterlineConfig {
        CenterlineConfig {
            spacing_m: self.centerline_spacing_m,
            max_points: self.centerline_points,
            back_m: self.centerline_back_m,
            lane_half_width_m: self.lane_half_width_m,
        }
    }

    /// EWTA's `k` at `epoch` (from 0) of `epochs`: with `ewta_epochs_per_k = n
    /// > 0`, `mixtures − ⌊epoch / n⌋` (at least 1), the reference's schedule;
    /// with 0, `mixtures − round(epoch · (mixtures − 1) / (epochs − 1))`, so a
    /// run of any length starts at `mixtures` and ends at 1.
    pub fn ewta_k(&self, epoch: usize, epochs: usize) -> usize {
        let m = self.mixtures.max(1);
        let drop = if let Some(per) = epoch.checked_div(self.ewta_epochs_per_k) {
            per
        } else if epochs <= 1 {
            m - 1
        } else {
            ((epoch.min(epochs - 1) * (m - 1)) as f64 / (epochs - 1) as f64).round() as usize
        };
        m - drop.min(m - 1)
    }
}

impl Default for WimpConfig {
    /// The CPU-sized config of the demos (docs/models/wimp.md): hidden 64, 1-layer
    /// LSTMs, 8 social agents, 80 centerline points, dropout 0.1, `k` spread
    /// over the run, inputs in 10 m, offsets from constant velocity, the
    /// encoder's centerlines up to 20 m ahead.
    fn default() -> Self {
        Self {
            hidden: 64,
            layers: 1,
            max_social: 8,
            dropout: 0.1,
            encoder_centerline_ahead_m: 20.0,
            input_unit_m: 10.0,
            predict_offsets: true,
            ewta_epochs_per_k: 0,
            ..Self::paper()
        }
    }
}

impl ModelConfig for WimpConfig {
    fn check(&self) -> Result<(), ConfigError> {
        ConfigError::positive("hidden", self.hidden)?;
        ConfigError::positive("layers", self.layers)?;
        ConfigError::positive("mixtures", self.mixtures)?;
        ConfigError::positive("heads", self.heads)?;
        ConfigError::positive("graph_iterations", self.graph_iterations)?;
        ConfigError::positive("waypoint_step", self.waypoint_step)?;
        if !(self.dropout.is_finite() && (0.0..1.0).contains(&self.dropout)) {
            return Err(ConfigError::new(
                "dropout",
                format!("{} must be in [0, 1)", self.dropout),
            ));
        }
        if self.centerline_points < 2 {
            return Err(ConfigError::new(
                "centerline_points",
                format!("must be at least 2, got {}", self.centerline_points),
            ));
        }
        ConfigError::finite_positive("centerline_spacing_m", f64::from(self.centerline_spacing_m))?;
        ConfigError::finite_positive("lane_half_width_m", f64::from(self.lane_half_width_m))?;
        ConfigError::finite_positive("input_unit_m", f64::from(self.input_unit_m))?;
        for (field, v, max) in [
            ("centerline_back_m", self.centerline_back_m, 1000.0),
            (
                "encoder_centerline_ahead_m",
                self.encoder_centerline_ahead_m,
                100_000.0,
            ),
            ("augment_rotation_deg", self.augment_rotation_deg, 180.0),
            ("augment_shift_m", self.augment_shift_m, 100.0),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(ConfigError::new(
                    field,
                    format!("{v} must be in [0, {max}]"),
                ));
            }
        }
        Ok(())
    }

    fn presets() -> Vec<(&'static str, &'static str, Self)> {
        vec![
            (
                "cpu",
                "CPU-sized (the default): hidden 64, 1-layer LSTMs, 6 mixtures, 4 heads, 8 social agents, 80 centerline points, k spread over the run",
                Self::default(),
            ),
            (
                "wimp",
                "the README's WIMP: hidden 512, 4-layer LSTMs, 6 mixtures, 4 heads, 30 social agents, k − 1 every 10 epochs (train it as the paper: learning_rate 1e-4, batch_size 100, 120 epochs; far too large for 2 cores)",
                Self::paper(),
            ),
        ]
    }

    fn training_defaults(train: &mut TrainConfig<Self>) {
        // The reference's Adam at 1e-4 is for 120 epochs; at the quick
        // profile's ~650 steps 3e-3 learns faster than 1e-3 (docs/models/wimp.md).
        train.batch_size = 32;
        train.learning_rate = 3e-3;
    }
}
