//! WIMP (Khandelwal et al., 2020, "What-If Motion Prediction for Autonomous
//! Driving"), after the public reference code (wqi/WIMP: `WIMP.py`,
//! `WIMP_encoder.py`, `WIMP_decoder.py`, `GAT.py`, `util/loss.py`,
//! `data/argoverse_dataset.py`) run with its README's flags
//! (`--use-centerline-features --segment-CL-Encoder-Prob --num-mixtures 6
//! --output-conv --output-prediction --hidden-key-generator --non-linearity
//! relu --k-value-threshold 10`).
//!
//! * **Frame.** WIMP's own: the focal agent's first observed point at the
//!   origin, its last observed point on +x (the Cartesian sample rotated and
//!   shifted rigidly, undone exactly on the way out). In a lane frame
//!   (Frenét+, argo-nt) every position is the sample's `(s − s₁, d)` along the
//!   focal agent's selected path, unchanged.
//! * **Inputs.** The focal agent and up to `max_social` neighbours (nearest
//!   first), positions `[A, T, 2]` with zeros where unobserved, and one
//!   heuristic centerline per agent ([`centerline`]) in the same frame.
//! * **Encoder** (per agent): Conv1d with kernels 1, 3, 5 over the positions, a
//!   1-wide Conv1d and ReLU, masked; then per step a waypoint 5 steps ahead
//!   (the observed position while there is one, else a waypoint LSTM's
//!   prediction), attention over the centerline points between the nearest
//!   to the agent and the nearest to the waypoint (keys from every LSTM
//!   layer's hidden state), and a stacked LSTM step on
//!   `ReLU(W [features, attended])`.
//! * **Interaction.** [`layers::Gat`] over the scene's agents (4 heads, one
//!   iteration, residual and tanh); the focal agent's output is the decoder's
//!   initial `h` and `c` on every layer.
//! * **Decoder.** 30 autoregressive steps. Each mixture's last 1, 3 and 5
//!   (x, y, c) points (c = 1 for observed points, the fed-back logit after)
//!   through Conv1d kernels of their own length, a 1-wide Conv1d and ReLU;
//!   the six mixtures' features side by side into a waypoint LSTM (its state
//!   discarded, as in the reference) and, with each mixture's attention over
//!   the focal centerline window, into the decoder LSTM; a linear to (x, y,
//!   logit) per mixture, logit ← −ReLU(logit). Fed-back points are detached.
//! * **Loss** (EWTA): the L1 of the `k` best mixtures (summed over steps and
//!   coordinates) over `B · P · k`; binary cross-entropy of the mixture
//!   probabilities `softmax(Σₜ logitₜ)` against `1 / k` on those `k`; the
//!   decoder waypoints' L1 (their own `k` best, against the point
//!   `waypoint_step − 1` further); the encoder's focal waypoints' L1 against
//!   the first future steps. `k` goes from 6 to 1 ([`WimpConfig::ewta_k`]).
//! * **Augmentation** in training: a shift of up to 1 m and a rotation of up to
//!   27° about the origin (the reference's `add_noise`), both drawn per sample
//!   and step from the run's seed; the rotation only in the Cartesian frame
//!   (a lane frame's axes are the road's, and rotating them would move the
//!   path), the shift in every frame.
//!
//! Mode probabilities (for brier-minFDE) are `softmax(Σₜ logitₜ)`.
//!
//! Deliberate differences from the reference: the 1-wide decoder convolutions
//! over a window of exactly their kernel size are linears over the flattened
//! window (the same parameters and products); each head's `a₁`, `a₂` are rows
//! of one matrix; the query and value generators are one `d → 2d` linear (the
//! same parameters); centerlines are resampled every `centerline_spacing_m`
//! (at most `centerline_points`) instead of the map's own points; masked
//! scores are −1e9, not −∞ (no NaN on an empty window); ties between
//! centerlines go to the first found, not a random one; validation's loss is
//! the best mode's ADE.

pub mod centerline;
pub mod layers;

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Device, Int, Tensor, activation};
use common::SplitMix64;
use prep::Sample;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::forecast::softmax;
use crate::hivt::layers::{Dropper, bools, floats, ints, linear, to_host};
use crate::network::{DataShape, ModelConfig, Network, TrainStep, ValidError};
use crate::{ConfigError, Forecast, Mode, ModelError};
use centerline::{CenterlineConfig, heuristic_centerline, lane_polylines, windows};
use layers::{Gat, LstmState, PointConvs, StackedLstm, window_attention};

/// Samples per forward pass at validation and prediction.
const PREDICT_CHUNK: usize = 64;
/// The decoder's input windows: the last 1, 3 and 5 points.
const KERNELS: [usize; 3] = [1, 3, 5];
/// The largest kernel: observed steps needed at least.
const MAX_KERNEL: usize = 5;
/// Probabilities are clamped into `[ε, 1 − ε]` for the cross-entropy.
const PROB_EPS: f32 = 1e-6;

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

    fn training_defaults(train: &mut crate::train::TrainConfig<Self>) {
        // The reference's Adam at 1e-4 is for 120 epochs; at the quick
        // profile's ~650 steps 3e-3 learns faster (measured, Frenét+, 2 epochs,
        // val_select minFDE: 1e-3 3.99 m, 3e-3 3.89 m, 3e-3 with dropout 0.1
        // 3.56 m).
        train.batch_size = 32;
        train.learning_rate = 3e-3;
    }
}

/// A rigid map from WIMP's frame to the sample frame: `sample = origin + R w`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// The WIMP frame's origin in the sample frame.
    pub origin: [f32; 2],
    /// cos and sin of the rotation.
    pub cos_sin: (f32, f32),
}

impl Rigid {
    const IDENTITY: Rigid = Rigid {
        origin: [0.0, 0.0],
        cos_sin: (1.0, 0.0),
    };

    /// WIMP frame → sample frame.
    pub fn to_sample(&self, w: [f32; 2]) -> [f32; 2] {
        let (c, s) = self.cos_sin;
        [
            self.origin[0] + c * w[0] - s * w[1],
            self.origin[1] + s * w[0] + c * w[1],
        ]
    }

    /// Sample frame → WIMP frame.
    pub fn to_wimp(&self, p: [f32; 2]) -> [f32; 2] {
        let (c, s) = self.cos_sin;
        let d = [p[0] - self.origin[0], p[1] - self.origin[1]];
        [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
    }
}

/// One scene as WIMP sees it, in its frame.
#[derive(Clone, Debug, PartialEq)]
pub struct WimpScene {
    /// Agents, the focal one first.
    pub agents: usize,
    /// Observed steps `T`.
    pub obs: usize,
    /// `[A · T]` positions, metres; zero where unobserved.
    pub positions: Vec<[f32; 2]>,
    /// `[A · T]` which positions are observed.
    pub observed: Vec<bool>,
    /// One centerline per agent, at least 2 points each.
    pub centerlines: Vec<Vec<[f32; 2]>>,
    /// Points of each centerline the encoder attends to (a prefix, at least 1).
    pub encoder_points: Vec<usize>,
    /// `[P]` the focal agent's future (empty without one).
    pub future: Vec<[f32; 2]>,
    /// WIMP frame → sample frame.
    pub frame: Rigid,
    /// Whether training may rotate it (the Cartesian frame).
    pub rotate: bool,
}

impl WimpScene {
    /// The scene of `sample` (its observed steps must be checked).
    pub fn build(sample: &Sample, config: &WimpConfig) -> Self {
        let obs = sample.focal_history.len();
        let lanes = lane_polylines(sample);
        let cl = config.centerline();
        let mut positions = sample.focal_history.clone();
        let mut observed = vec![true; obs];
        let mut centerlines = vec![heuristic_centerline(
            sample,
            &lanes,
            &sample.focal_history,
            &cl,
        )];
        for (history, mask) in sample
            .neighbour_history
            .iter()
            .zip(&sample.neighbour_history_mask)
        {
            if centerlines.len() > config.max_social {
                break;
            }
            let seen: Vec<[f32; 2]> = history
                .iter()
                .zip(mask)
                .filter(|&(_, &m)| m)
                .map(|(&p, _)| p)
                .collect();
            if seen.is_empty() || history.len() != obs || mask.len() != obs {
                continue;
            }
            centerlines.push(heuristic_centerline(sample, &lanes, &seen, &cl));
            positions.extend(
                history
                    .iter()
                    .zip(mask)
                    .map(|(&p, &m)| if m { p } else { [0.0, 0.0] }),
            );
            observed.extend_from_slice(mask);
        }
        let rotate = sample.frame == prep::Frame::Cartesian;
        let frame = if rotate {
            let (first, last) = (sample.focal_history[0], sample.focal_history[obs - 1]);
            let d = [last[0] - first[0], last[1] - first[1]];
            let n = d[0].hypot(d[1]);
            // Hardly moving: the sample's x axis (the agent's heading) stays.
            let cos_sin = if n >= 0.5 {
                (d[0] / n, d[1] / n)
            } else {
                (1.0, 0.0)
            };
            Rigid {
                origin: first,
                cos_sin,
            }
        } else {
            Rigid::IDENTITY
        };
        let ahead = (config.encoder_centerline_ahead_m / config.centerline_spacing_m).ceil();
        let encoder_points = centerlines
            .iter()
            .enumerate()
            .map(|(a, line)| {
                let last = (0..obs)
                    .rev()
                    .find(|&t| observed[a * obs + t])
                    .map_or([0.0, 0.0], |t| positions[a * obs + t]);
                let near = centerline::closest(line, last);
                (near + 1 + ahead.min(1e6) as usize).min(line.len())
            })
            .collect();
        let to = |p: [f32; 2]| frame.to_wimp(p);
        Self {
            agents: centerlines.len(),
            encoder_points,
            obs,
            positions: positions
                .iter()
                .zip(&observed)
                .map(|(&p, &m)| if m { to(p) } else { [0.0, 0.0] })
                .collect(),
            observed,
            centerlines: centerlines
                .into_iter()
                .map(|l| l.into_iter().map(to).collect())
                .collect(),
            future: sample
                .focal_future
                .as_ref()
                .map(|f| f.iter().map(|&p| to(p)).collect())
                .unwrap_or_default(),
            frame,
            rotate,
        }
    }

    /// The reference's training noise: every point `p ← R(θ) (p + t)`, `t`
    /// with both coordinates in `[0, shift)` and one sign, `θ` in `±[0,
    /// rotation)` (no rotation when the scene may not rotate).
    pub fn augmented(&self, rng: &mut SplitMix64, rotation_deg: f32, shift_m: f32) -> Self {
        let sign = |rng: &mut SplitMix64| if rng.unit() < 0.5 { -1.0f32 } else { 1.0 };
        let rot_sign = sign(rng);
        let theta = (rng.unit() as f32 * rotation_deg * rot_sign).to_radians();
        let shift_sign = sign(rng);
        let t = [
            rng.unit() as f32 * shift_m * shift_sign,
            rng.unit() as f32 * shift_m * shift_sign,
        ];
        let (c, s) = if self.rotate {
            (theta.cos(), theta.sin())
        } else {
            (1.0, 0.0)
        };
        let f = |p: [f32; 2]| {
            let q = [p[0] + t[0], p[1] + t[1]];
            [c * q[0] - s * q[1], s * q[0] + c * q[1]]
        };
        Self {
            positions: self
                .positions
                .iter()
                .zip(&self.observed)
                .map(|(&p, &m)| if m { f(p) } else { [0.0, 0.0] })
                .collect(),
            centerlines: self
                .centerlines
                .iter()
                .map(|l| l.iter().map(|&p| f(p)).collect())
                .collect(),
            future: self.future.iter().map(|&p| f(p)).collect(),
            ..self.clone()
        }
    }
}

/// A batch of scenes on the host: agents packed into rows (row `r` is agent
/// `agent_of[r]` of scene `scene_of[r]`).
struct WimpBatch<'a> {
    scenes: Vec<&'a WimpScene>,
    /// Agent slots per scene in the dense graph.
    slots: usize,
    scene_of: Vec<usize>,
    agent_of: Vec<usize>,
    /// `[B]` the focal agents' rows.
    focal_rows: Vec<u32>,
}

impl<'a> WimpBatch<'a> {
    fn new(scenes: Vec<&'a WimpScene>) -> Self {
        let (mut scene_of, mut agent_of, mut focal_rows) = (Vec::new(), Vec::new(), Vec::new());
        for (b, s) in scenes.iter().enumerate() {
            focal_rows.push(scene_of.len() as u32);
            for a in 0..s.agents {
                scene_of.push(b);
                agent_of.push(a);
            }
        }
        Self {
            slots: scenes.iter().map(|s| s.agents).max().unwrap_or(1),
            scenes,
            scene_of,
            agent_of,
            focal_rows,
        }
    }

    fn rows(&self) -> usize {
        self.scene_of.len()
    }

    fn line(&self, row: usize) -> &[[f32; 2]] {
        &self.scenes[self.scene_of[row]].centerlines[self.agent_of[row]]
    }

    /// Row `row`'s velocity at step `t`: the per-coordinate median of its
    /// displacements over the `span` steps into `t` (those with both ends
    /// observed; zero without any). A median, not a mean: one step can jump
    /// (tracking noise, or a lane frame whose path passes the same place
    /// twice, as in a roundabout: docs/models/wimp.md).
    fn velocity(&self, row: usize, t: usize, span: usize) -> [f32; 2] {
        let s = self.scenes[self.scene_of[row]];
        let base = self.agent_of[row] * s.obs;
        let (mut xs, mut ys) = (Vec::with_capacity(span), Vec::with_capacity(span));
        for k in t.saturating_sub(span) + 1..=t {
            let (i, j) = (base + k - 1, base + k);
            if k >= 1 && s.observed[i] && s.observed[j] {
                xs.push(s.positions[j][0] - s.positions[i][0]);
                ys.push(s.positions[j][1] - s.positions[i][1]);
            }
        }
        [median(&mut xs), median(&mut ys)]
    }

    /// The part of row `row`'s centerline the encoder attends to.
    fn encoder_line(&self, row: usize) -> &[[f32; 2]] {
        let s = self.scenes[self.scene_of[row]];
        let a = self.agent_of[row];
        &s.centerlines[a][..s.encoder_points[a]]
    }

    /// The centerlines `lines` packed into one sequence `[1, 2, S]`, each
    /// after a gap of 2 zero points (and 2 after the last), so that the
    /// 5-wide convolutions see every line zero-padded exactly as alone; with
    /// each line's first index in the sequence.
    fn packed_points<'b>(
        lines: impl Iterator<Item = &'b [[f32; 2]]>,
        scale: f32,
        device: &Device,
    ) -> (Tensor<3>, Vec<usize>) {
        let gap = MAX_KERNEL / 2;
        let (mut xs, mut ys, mut offsets) = (vec![0.0; gap], vec![0.0; gap], Vec::new());
        for line in lines {
            offsets.push(xs.len());
            xs.extend(line.iter().map(|p| p[0] * scale));
            ys.extend(line.iter().map(|p| p[1] * scale));
            xs.extend(std::iter::repeat_n(0.0, gap));
            ys.extend(std::iter::repeat_n(0.0, gap));
        }
        let len = xs.len();
        xs.extend(ys);
        (floats(xs, [1, 2, len], device), offsets)
    }

    fn position(&self, row: usize, t: usize) -> [f32; 2] {
        let s = self.scenes[self.scene_of[row]];
        s.positions[self.agent_of[row] * s.obs + t]
    }
}

/// The network's outputs for a batch of `B` scenes.
pub struct Output {
    /// `[B · M, P, 3]`: (x, y, −ReLU(logit)) per mixture and step, WIMP frame.
    pub pred: Tensor<3>,
    /// `[B · M, P, 2]`: the decoder's waypoints.
    pub waypoints: Tensor<3>,
    /// `[B, W, 2]`: the encoder's focal waypoints, `W = waypoint_step`; row `j`
    /// predicts future step `j`.
    pub encoder_waypoints: Tensor<3>,
}

/// The network.
#[derive(Module, Debug)]
pub struct Wimp {
    enc_xy: PointConvs,
    enc_cl: PointConvs,
    enc_qv: Linear,
    enc_key: Linear,
    enc_in: Linear,
    enc_lstm: StackedLstm,
    enc_wp_lstm: StackedLstm,
    enc_wp: Linear,
    gat: Gat,
    dec_xy: Vec<Linear>,
    dec_combine: Linear,
    dec_cl: PointConvs,
    dec_qv: Linear,
    dec_key: Linear,
    dec_in: Linear,
    dec_lstm: StackedLstm,
    dec_wp_lstm: StackedLstm,
    dec_wp: Linear,
    dec_out: Linear,
    obs_steps: usize,
    pred_steps: usize,
    /// Sizes, scene and training settings (not weights: rebuilt from the config on load).
    #[module(skip)]
    config: WimpConfig,
}

fn pairs(v: &[f32]) -> Vec<[f32; 2]> {
    v.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
}

/// The median of `v` (the mean of the middle two for an even count; 0 when empty).
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f32::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Indices of the `k` smallest of `values[b · m .. (b + 1) · m]` for every `b`,
/// as flat indices `b · m + i` (ties to the lower index).
fn k_best(values: &[f32], m: usize, k: usize) -> Vec<u32> {
    values
        .chunks(m)
        .enumerate()
        .flat_map(|(b, row)| {
            let mut order: Vec<usize> = (0..m).collect();
            order.sort_by(|&x, &y| row[x].total_cmp(&row[y]).then(x.cmp(&y)));
            order.truncate(k);
            order.into_iter().map(move |i| (b * m + i) as u32)
        })
        .collect()
}

impl Wimp {
    /// The scene config this network was built with.
    pub fn config(&self) -> &WimpConfig {
        &self.config
    }

    fn zero_state(&self, rows: usize, device: &Device) -> LstmState {
        LstmState {
            layers: (0..self.config.layers)
                .map(|_| {
                    (
                        Tensor::zeros([rows, self.config.hidden], device),
                        Tensor::zeros([rows, self.config.hidden], device),
                    )
                })
                .collect(),
        }
    }

    /// The centerline features of packed points `[1, 2, S]` as a gather table
    /// `[S, 2d]` of queries and values.
    fn centerline_table(convs: &PointConvs, qv: &Linear, points: Tensor<3>) -> Tensor<2> {
        let table = qv.forward(convs.forward(points));
        let [_, s, width] = table.dims();
        table.reshape([s, width])
    }

    /// Window gather indices into a packed table (`offsets` per table row):
    /// `(table index, row)` per window entry.
    fn window_tensors(
        lines: &[&[[f32; 2]]],
        table_row: &[usize],
        offsets: &[usize],
        positions: &[[f32; 2]],
        waypoints: &[[f32; 2]],
        device: &Device,
    ) -> (Tensor<1, Int>, Tensor<1, Int>) {
        let (idx, rows) = windows(lines, positions, waypoints);
        let global: Vec<u32> = idx
            .iter()
            .zip(&rows)
            .map(|(&i, &r)| (offsets[table_row[r as usize]] + i as usize) as u32)
            .collect();
        (ints(&global, device), ints(&rows, device))
    }

    /// The whole network on a batch.
    fn forward(&self, batch: &WimpBatch<'_>, drop: &mut Dropper, device: &Device) -> Output {
        let (n, t_obs, d, m, ws) = (
            batch.rows(),
            self.obs_steps,
            self.config.hidden,
            self.config.mixtures,
            self.config.waypoint_step,
        );
        let b = batch.scenes.len();
        let scale = 1.0 / self.config.input_unit_m;
        // Encoder inputs: [N, 2, T] positions, [N, T] mask, [N, 2, L] centerlines.
        let mut xy = vec![0.0f32; n * 2 * t_obs];
        let mut mask = vec![0.0f32; n * t_obs];
        for r in 0..n {
            let s = batch.scenes[batch.scene_of[r]];
            let a = batch.agent_of[r];
            for t in 0..t_obs {
                let p = s.positions[a * t_obs + t];
                xy[(r * 2) * t_obs + t] = p[0];
                xy[(r * 2 + 1) * t_obs + t] = p[1];
                mask[r * t_obs + t] = f32::from(u8::from(s.observed[a * t_obs + t]));
            }
        }
        let (cl, offsets) =
            WimpBatch::packed_points((0..n).map(|r| batch.encoder_line(r)), scale, device);
        let xy = xy.into_iter().map(|v| v * scale).collect();
        let feats = self.enc_xy.forward(floats(xy, [n, 2, t_obs], device))
            * floats(mask, [n, t_obs, 1], device);
        let table = Self::centerline_table(&self.enc_cl, &self.enc_qv, cl);
        let lines: Vec<&[[f32; 2]]> = (0..n).map(|r| batch.encoder_line(r)).collect();
        let own_rows: Vec<usize> = (0..n).collect();
        let mut state = self.zero_state(n, device);
        let mut enc_out = Tensor::zeros([n, d], device);
        let mut enc_wps = Vec::new();
        for t in 0..t_obs {
            let cur = feats.clone().slice([0..n, t..t + 1, 0..d]).reshape([n, d]);
            let here: Vec<[f32; 2]> = (0..n).map(|r| batch.position(r, t)).collect();
            let waypoints: Vec<[f32; 2]> = if t + ws < t_obs {
                (0..n).map(|r| batch.position(r, t + ws)).collect()
            } else {
                let (out, _) = self.enc_wp_lstm.step(cur.clone(), &state, drop);
                let velocity: Vec<[f32; 2]> = (0..n).map(|r| batch.velocity(r, t, ws)).collect();
                let wp = self.offset(
                    self.enc_wp.forward(out),
                    &here,
                    &velocity,
                    ws as f32,
                    device,
                );
                let host = pairs(&to_host(wp.clone().detach()));
                enc_wps.push(wp);
                host
            };
            let (index, rows_of) =
                Self::window_tensors(&lines, &own_rows, &offsets, &here, &waypoints, device);
            let key = self.enc_key.forward(state.hidden_cat());
            let ctx = window_attention(&table, index, rows_of, key);
            let input = activation::relu(self.enc_in.forward(Tensor::cat(vec![cur, ctx], 1)));
            let (out, next) = self.enc_lstm.step(input, &state, drop);
            state = next;
            enc_out = out;
        }
        let focal = ints(&batch.focal_rows, device);
        let encoder_waypoints = Tensor::stack::<3>(enc_wps, 1).select(0, focal);

        // Interaction over the dense [B, A, d] scene graph (padding slots point
        // at a zero row and are cut off by the adjacency).
        let a = batch.slots;
        let mut slot_row = vec![n as u32; b * a];
        for r in 0..n {
            slot_row[batch.scene_of[r] * a + batch.agent_of[r]] = r as u32;
        }
        let real_slot: Vec<bool> = slot_row.iter().map(|&r| (r as usize) < n).collect();
        let adjacency: Vec<bool> = (0..b * a * a)
            .map(|i| {
                let (s, rest) = (i / (a * a), i % (a * a));
                real_slot[s * a + rest / a] && real_slot[s * a + rest % a]
            })
            .collect();
        let dense = Tensor::cat(vec![enc_out, Tensor::zeros([1, d], device)], 0)
            .select(0, ints(&slot_row, device))
            .reshape([b, a, d]);
        let graph = self
            .gat
            .forward(dense, bools(adjacency, [b, a, a], device), drop);
        let g = graph.slice([0..b, 0..1, 0..d]).reshape([b, d]);
        let mut state = LstmState {
            layers: (0..self.config.layers)
                .map(|_| (g.clone(), g.clone()))
                .collect(),
        };

        // Decoder: rows b · M + mixture.
        let rows = b * m;
        let (dec_points, dec_offsets) = WimpBatch::packed_points(
            batch.focal_rows.iter().map(|&r| batch.line(r as usize)),
            scale,
            device,
        );
        let dec_table = Self::centerline_table(&self.dec_cl, &self.dec_qv, dec_points);
        let dec_lines: Vec<&[[f32; 2]]> = (0..rows)
            .map(|r| batch.line(batch.focal_rows[r / m] as usize))
            .collect();
        let dec_table_rows: Vec<usize> = (0..rows).map(|r| r / m).collect();
        // The last MAX_KERNEL (x, y, c) points per row.
        let mut history: Vec<Vec<[f32; 3]>> = (0..rows)
            .map(|r| {
                let focal = batch.focal_rows[r / m] as usize;
                (t_obs - MAX_KERNEL..t_obs)
                    .map(|t| {
                        let p = batch.position(focal, t);
                        [p[0], p[1], 1.0]
                    })
                    .collect()
            })
            .collect();
        let last_seen: Vec<[f32; 2]> = (0..rows)
            .map(|r| batch.position(batch.focal_rows[r / m] as usize, t_obs - 1))
            .collect();
        let last_velocity: Vec<[f32; 2]> = (0..rows)
            .map(|r| batch.velocity(batch.focal_rows[r / m] as usize, t_obs - 1, ws))
            .collect();
        let (mut preds, mut waypoints) = (Vec::new(), Vec::new());
        for step in 0..self.pred_steps {
            let convs: Vec<Tensor<2>> = KERNELS
                .iter()
                .zip(&self.dec_xy)
                .map(|(&k, lin)| {
                    let window: Vec<f32> = history
                        .iter()
                        .flat_map(|h| {
                            h[MAX_KERNEL - k..]
                                .iter()
                                .flat_map(|p| [p[0] * scale, p[1] * scale, p[2]])
                        })
                        .collect();
                    lin.forward(floats(window, [rows, 3 * k], device))
                })
                .collect();
            let cur = activation::relu(self.dec_combine.forward(Tensor::cat(convs, 1)));
            let (wp_out, _) = self
                .dec_wp_lstm
                .step(cur.clone().reshape([b, m * d]), &state, drop);
            let here: Vec<[f32; 2]> = history
                .iter()
                .map(|h| [h[MAX_KERNEL - 1][0], h[MAX_KERNEL - 1][1]])
                .collect();
            // Offsets are from the constant-velocity rollout of the last
            // observed step, not from the fed-back points: errors do not compound.
            let wp = self.offset(
                self.dec_wp.forward(wp_out).reshape([rows, 2]),
                &last_seen,
                &last_velocity,
                (step + ws) as f32,
                device,
            );
            let wp_host = pairs(&to_host(wp.clone().detach()));
            let (index, rows_of) = Self::window_tensors(
                &dec_lines,
                &dec_table_rows,
                &dec_offsets,
                &here,
                &wp_host,
                device,
            );
            let key = self.dec_key.forward(state.hidden_cat()).reshape([rows, d]);
            let ctx = window_attention(&dec_table, index, rows_of, key);
            let input = activation::relu(self.dec_in.forward(Tensor::cat(vec![cur, ctx], 1)));
            let (out, next) = self.dec_lstm.step(input.reshape([b, m * d]), &state, drop);
            state = next;
            let raw = self.dec_out.forward(out).reshape([rows, 3]);
            let step = Tensor::cat(
                vec![
                    self.offset(
                        raw.clone().slice([0..rows, 0..2]),
                        &last_seen,
                        &last_velocity,
                        (step + 1) as f32,
                        device,
                    ),
                    -activation::relu(raw.slice([0..rows, 2..3])),
                ],
                1,
            );
            let host = to_host(step.clone().detach());
            for (r, h) in history.iter_mut().enumerate() {
                h.remove(0);
                h.push([host[3 * r], host[3 * r + 1], host[3 * r + 2]]);
            }
            preds.push(step);
            waypoints.push(wp);
        }
        Output {
            pred: Tensor::stack(preds, 1),
            waypoints: Tensor::stack(waypoints, 1),
            encoder_waypoints,
        }
    }

    /// `raw` `[R, 2]` as positions `steps` ahead of `from` (moving at
    /// `velocity` per step): with [`WimpConfig::predict_offsets`],
    /// `from + steps · velocity + raw`.
    fn offset(
        &self,
        raw: Tensor<2>,
        from: &[[f32; 2]],
        velocity: &[[f32; 2]],
        steps: f32,
        device: &Device,
    ) -> Tensor<2> {
        if !self.config.predict_offsets {
            return raw;
        }
        let rows = from.len();
        let base: Vec<f32> = from
            .iter()
            .zip(velocity)
            .flat_map(|(p, v)| [p[0] + steps * v[0], p[1] + steps * v[1]])
            .collect();
        raw + floats(base, [rows, 2], device)
    }

    /// WIMP's loss on a batch of scenes with futures, with EWTA's `k`.
    pub fn batch_loss(
        &self,
        scenes: Vec<&WimpScene>,
        k: usize,
        drop: &mut Dropper,
        device: &Device,
    ) -> Tensor<1> {
        let (m, p, ws) = (
            self.config.mixtures,
            self.pred_steps,
            self.config.waypoint_step,
        );
        let k = k.clamp(1, m);
        let b = scenes.len();
        let future: Vec<f32> = scenes
            .iter()
            .flat_map(|s| s.future.iter().flatten().copied())
            .collect();
        let batch = WimpBatch::new(scenes);
        let out = self.forward(&batch, drop, device);
        let target = floats(future.clone(), [b, 1, p, 2], device);

        // Trajectories: the k best mixtures' L1, and the probabilities' BCE.
        let pred = out.pred.reshape([b, m, p, 3]);
        let xy = pred.clone().slice([0..b, 0..m, 0..p, 0..2]);
        let l1 = (xy - target.clone())
            .abs()
            .sum_dim(3)
            .sum_dim(2)
            .reshape([b * m]);
        let chosen = k_best(&to_host(l1.clone().detach()), m, k);
        let trajectory = l1.select(0, ints(&chosen, device)).sum() / (b * p * k) as f32;
        let logits = pred
            .slice([0..b, 0..m, 0..p, 2..3])
            .sum_dim(2)
            .reshape([b, m]);
        let probs = activation::softmax(logits, 1).clamp(PROB_EPS, 1.0 - PROB_EPS);
        let mut labels = vec![0.0f32; b * m];
        for &i in &chosen {
            labels[i as usize] = 1.0 / k as f32;
        }
        let y = floats(labels, [b, m], device);
        let bce = -(y.clone() * probs.clone().log() + (-y + 1.0) * (-probs + 1.0).log()).mean();
        let mut loss = trajectory + bce;

        // Decoder waypoints: step t against future step t + ws − 1.
        let reach = ws - 1;
        if p > reach {
            let valid = p - reach;
            let targets: Vec<f32> = (0..b)
                .flat_map(|i| future[(i * p + reach) * 2..(i + 1) * p * 2].iter().copied())
                .collect();
            let wp = out
                .waypoints
                .reshape([b, m, p, 2])
                .slice([0..b, 0..m, 0..valid, 0..2]);
            let wl1 = (wp - floats(targets, [b, 1, valid, 2], device))
                .abs()
                .sum_dim(3)
                .sum_dim(2)
                .reshape([b * m]);
            let best = k_best(&to_host(wl1.clone().detach()), m, k);
            loss = loss + wl1.select(0, ints(&best, device)).sum() / (b * valid * k) as f32;
        }

        // The encoder's focal waypoints against the first future steps.
        let n_wp = ws.min(p);
        let targets: Vec<f32> = (0..b)
            .flat_map(|i| future[i * p * 2..(i * p + n_wp) * 2].iter().copied())
            .collect();
        let enc = out.encoder_waypoints.slice([0..b, 0..n_wp, 0..2]);
        loss + (enc - floats(targets, [b, n_wp, 2], device)).abs().sum() / (b * n_wp) as f32
    }

    /// Positions `[B · M · P · 2]` and sequence logits `[B · M]` of `scenes` on
    /// the host; `self` is the inference copy, `device` its plain device.
    fn predict_host(&self, scenes: Vec<&WimpScene>, device: &Device) -> (Vec<f32>, Vec<f32>) {
        let (m, p) = (self.config.mixtures, self.pred_steps);
        let b = scenes.len();
        let batch = WimpBatch::new(scenes);
        let out = self.forward(&batch, &mut Dropper::off(), device);
        let pred = to_host(out.pred);
        let mut xy = Vec::with_capacity(b * m * p * 2);
        let mut logits = vec![0.0f32; b * m];
        for (r, logit) in logits.iter_mut().enumerate() {
            for t in 0..p {
                let o = (r * p + t) * 3;
                xy.extend_from_slice(&pred[o..o + 2]);
                *logit += pred[o + 2];
            }
        }
        (xy, logits)
    }

    fn shape(&self) -> DataShape {
        DataShape {
            obs_steps: self.obs_steps,
            pred_steps: self.pred_steps,
        }
    }

    fn check_shape(shape: DataShape, config: &WimpConfig) -> Result<(), ModelError> {
        if shape.obs_steps < MAX_KERNEL || shape.obs_steps <= config.waypoint_step {
            return Err(ModelError::Data(format!(
                "WIMP needs more than {} observed steps (and at least {MAX_KERNEL}), the samples have {}",
                config.waypoint_step, shape.obs_steps
            )));
        }
        Ok(())
    }
}

impl Network for Wimp {
    type Config = WimpConfig;
    type Data = Vec<WimpScene>;

    fn init(config: &WimpConfig, shape: DataShape, device: &Device) -> Self {
        let (d, lay, m) = (config.hidden, config.layers, config.mixtures);
        Wimp {
            enc_xy: PointConvs::new(2, d, device),
            enc_cl: PointConvs::new(2, d, device),
            enc_qv: linear(d, 2 * d, device),
            enc_key: linear(d * lay, d, device),
            enc_in: linear(2 * d, d, device),
            enc_lstm: StackedLstm::new(d, d, lay, device),
            enc_wp_lstm: StackedLstm::new(d, d, lay, device),
            enc_wp: linear(d, 2, device),
            gat: Gat::new(d, config.heads, config.graph_iterations, device),
            dec_xy: KERNELS.iter().map(|&k| linear(3 * k, d, device)).collect(),
            dec_combine: linear(3 * d, d, device),
            dec_cl: PointConvs::new(2, d, device),
            dec_qv: linear(d, 2 * d, device),
            dec_key: linear(d * lay, d * m, device),
            dec_in: linear(2 * d, d, device),
            dec_lstm: StackedLstm::new(d * m, d, lay, device),
            dec_wp_lstm: StackedLstm::new(d * m, d, lay, device),
            dec_wp: linear(d, 2 * m, device),
            dec_out: linear(d, 3 * m, device),
            obs_steps: shape.obs_steps,
            pred_steps: shape.pred_steps,
            config: config.clone(),
        }
    }

    fn touch(&self, device: &Device) {
        let t = self.obs_steps;
        if Self::check_shape(self.shape(), &self.config).is_err() {
            return;
        }
        let history: Vec<[f32; 2]> = (0..t).map(|i| [i as f32, 0.0]).collect();
        let future: Vec<[f32; 2]> = (0..self.pred_steps)
            .map(|i| [(t + i) as f32, 0.0])
            .collect();
        let s = Sample::focal_only("touch".into(), history, future);
        let scene = WimpScene::build(&s, &self.config);
        let _ = self
            .forward(&WimpBatch::new(vec![&scene]), &mut Dropper::off(), device)
            .pred
            .into_data();
    }

    fn prepare(
        config: &WimpConfig,
        samples: &[Sample],
        shape: DataShape,
    ) -> Result<Vec<WimpScene>, ModelError> {
        Self::check_shape(shape, config)?;
        let kept: Vec<&Sample> = samples
            .iter()
            .filter(|s| s.focal_future.is_some())
            .collect();
        for s in &kept {
            shape.check_sample(s)?;
            if s.focal_future.as_ref().map_or(0, Vec::len) != shape.pred_steps {
                return Err(ModelError::Data(format!(
                    "sample {} has a future of another length than {}",
                    s.scenario_id, shape.pred_steps
                )));
            }
        }
        Ok(kept
            .par_iter()
            .map(|s| WimpScene::build(s, config))
            .collect())
    }

    fn len(data: &Vec<WimpScene>) -> usize {
        data.len()
    }

    fn loss(
        &self,
        data: &Vec<WimpScene>,
        indices: &[usize],
        step: TrainStep,
        device: &Device,
    ) -> Tensor<1> {
        let seed = step.rng_seed();
        let c = &self.config;
        let noisy: Vec<WimpScene> = indices
            .iter()
            .map(|&i| {
                let mut rng =
                    SplitMix64::new(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                data[i].augmented(&mut rng, c.augment_rotation_deg, c.augment_shift_m)
            })
            .collect();
        let mut drop = Dropper::train(self.config.dropout, SplitMix64::new(seed).next_u64());
        self.batch_loss(
            noisy.iter().collect(),
            c.ewta_k(step.epoch, step.epochs),
            &mut drop,
            device,
        )
    }

    fn validate(
        &self,
        data: &Vec<WimpScene>,
        indices: &[usize],
        device: &Device,
    ) -> Vec<ValidError> {
        let (m, p) = (self.config.mixtures, self.pred_steps);
        let (plain, plain_device) = (self.valid(), device.clone().inner());
        let mut out = Vec::with_capacity(indices.len());
        for chunk in indices.chunks(PREDICT_CHUNK) {
            let scenes: Vec<&WimpScene> = chunk.iter().map(|&i| &data[i]).collect();
            let (xy, _) = plain.predict_host(scenes.clone(), &plain_device);
            for (i, s) in scenes.iter().enumerate() {
                let dist = |mode: usize, t: usize| {
                    let o = ((i * m + mode) * p + t) * 2;
                    f64::from((xy[o] - s.future[t][0]).hypot(xy[o + 1] - s.future[t][1]))
                };
                let best = (0..m)
                    .min_by(|&a, &c| dist(a, p - 1).total_cmp(&dist(c, p - 1)))
                    .unwrap_or(0);
                let ade = (0..p).map(|t| dist(best, t)).sum::<f64>() / p as f64;
                out.push(ValidError {
                    loss: ade,
                    ade_m: ade,
                    fde_m: dist(best, p - 1),
                });
            }
        }
        out
    }

    fn forecast(
        &self,
        samples: &[&Sample],
        k: usize,
        device: &Device,
    ) -> Result<Vec<Forecast>, ModelError> {
        self.shape().check_samples(samples)?;
        let (m, p) = (self.config.mixtures, self.pred_steps);
        let k = k.min(m);
        let (plain, plain_device) = (self.valid(), device.clone().inner());
        let mut out = Vec::with_capacity(samples.len());
        for chunk in samples.chunks(PREDICT_CHUNK) {
            let scenes: Vec<WimpScene> = chunk
                .par_iter()
                .map(|s| WimpScene::build(s, &plain.config))
                .collect();
            let (xy, logits) = plain.predict_host(scenes.iter().collect(), &plain_device);
            for (i, scene) in scenes.iter().enumerate() {
                let row = &logits[i * m..(i + 1) * m];
                let probs = softmax(row);
                let mut order: Vec<usize> = (0..m).collect();
                order.sort_by(|&a, &c| probs[c].total_cmp(&probs[a]).then(a.cmp(&c)));
                order.truncate(k);
                let kept: Vec<f32> = order.iter().map(|&j| row[j]).collect();
                out.push(Forecast {
                    modes: order
                        .iter()
                        .map(|&j| Mode {
                            path: 0,
                            points_sample: (0..p)
                                .map(|t| {
                                    let o = ((i * m + j) * p + t) * 2;
                                    scene.frame.to_sample([xy[o], xy[o + 1]])
                                })
                                .collect(),
                        })
                        .collect(),
                    probabilities: Some(softmax(&kept)),
                });
            }
        }
        Ok(out)
    }
}
