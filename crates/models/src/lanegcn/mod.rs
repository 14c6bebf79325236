//! LaneGCN (Liang et al., ECCV 2020, "Learning Lane Graph Representations for
//! Motion Forecasting"), after the public reference code (uber-research/LaneGCN:
//! `lanegcn.py`, `layers.py`, `data.py`, `preprocess_data.py`).
//!
//! * **ActorNet.** A 1-D CNN with a feature pyramid over each actor's
//!   `[3, T]` = (Δx, Δy, valid); the features of the last step.
//! * **MapNet.** Lane nodes (segment midpoints) embedded from their centre and
//!   vector, then fusion iterations `W f + Σ_k index_add(u_k, W_k f[v_k])` over
//!   predecessor / successor edges dilated to `2^i` steps and left / right edges,
//!   GroupNorm(1), a linear and a residual.
//! * **Fusion.** A2M (map nodes read actors within 7 m, after a linear on the
//!   nodes' turn / control / intersection attributes), M2M (more fusion
//!   iterations), M2A (actors read nodes within 6 m), A2A (actors read actors
//!   within 100 m): [`layers::Att`] blocks.
//! * **PredNet.** `K` regression heads (each a `LinearRes` and a linear to
//!   `P × 2`, added to the actor's position) and one score per mode from
//!   `AttDest` (the actor's features and the offset to the mode's endpoint).
//! * **Loss.** SmoothL1 of the mode nearest the ground truth at the last known
//!   future step, over the known steps, plus the max-margin score loss (margin
//!   0.2, for actors whose best endpoint is within 2 m, against modes more than
//!   0.2 m worse), over every actor observed at the last step with a future;
//!   validation and prediction use the focal agent.
//!
//! Any frame: the model sees only the sample's coordinates. In LaneGCN's own
//! frame (the Cartesian sample frame: the focal agent's last position, its
//! heading as x) the predictions are the reference's; with Frenét+ every actor
//! and lane node is in `(s − s₁, d)` along the selected path, the lane topology
//! is unchanged, and the sample's exact inverse replaces `reg · rot + orig`.
//!
//! Mode probabilities (for brier-minFDE) are the softmax of the AttDest scores.
//!
//! Deliberate differences from the reference: `Att` always applies its
//! GroupNorm (the reference skips it when a whole batch has no pair, so a
//! prediction would depend on its batch mates); each sample's pairs are offset
//! by its own actor and node counts (the reference's `Att` advances its offsets
//! only past samples that have pairs, so after a sample without any, later
//! samples' indices point into the wrong sample), and MapNet runs whatever
//! edges a batch has (the reference returns empty features without a
//! `pre[-1]` edge); MapNet's centre and edge weights of one iteration are one
//! `n → (1 + E) n` matrix (the same parameters, one product); the FPN upsampling
//! is an exact interpolation matrix (PyTorch's `linear`, `align_corners =
//! false`); the learning rate is 3e-3, not 1e-3 ([`LaneGcnConfig`]'s training
//! defaults). The scene is the shared normalizer's (`prep::NormalizerConfig`):
//! neighbours within 50 m (at most 64) and lanes within 50 m (at most 128)
//! instead of LaneGCN's ±100 m box, and the frame's heading from the last point
//! at least 0.5 m back instead of `traj[19] − traj[18]`, so that every model
//! sees the same samples.

pub mod graph;
pub mod layers;

use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor, activation};
use prep::Sample;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::batch::Edges;
use crate::config::{LrSchedule, ModelConfig, TrainConfig};
use crate::error::{ConfigError, ModelError};
use crate::forecast::{Forecast, Mode, softmax};
use crate::network::{DataShape, Network, TrainStep, ValidScore};
use crate::tensor::{floats, ints, to_host};
pub use graph::{GraphBatch, GraphConfig, SceneGraph};
use layers::{ActorNet, Att, AttDest, AttPairs, Fuse, LaneEdges, Lin, LinearRes};

/// Samples per forward pass at validation and prediction.
const PREDICT_CHUNK: usize = 64;
/// The score loss applies to actors whose best endpoint is within this, metres.
const CLS_THRESHOLD_M: f32 = 2.0;
/// … against modes whose endpoint is more than this much farther, metres.
const CLS_IGNORE_M: f32 = 0.2;
/// The score margin.
const MARGIN: f32 = 0.2;

/// Sizes of the network and of its scene graph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaneGcnConfig {
    /// Width of actor and map features `n`.
    pub channels: usize,
    /// ActorNet's group widths (the first group at stride 1, the others 2).
    pub actor_widths: Vec<usize>,
    /// Res1d blocks per ActorNet group.
    pub actor_blocks: usize,
    /// Dilation scales of the predecessor / successor edges (`2^0 … 2^(S−1)` steps).
    pub scales: usize,
    /// Fusion iterations of MapNet, and again of M2M.
    pub fuse_iterations: usize,
    /// Att blocks in each of A2M, M2A and A2A.
    pub att_layers: usize,
    /// Predicted modes `K`.
    pub modes: usize,
    /// Left / right edges reach at most this far, metres.
    pub cross_lane_m: f32,
    /// Map nodes read actors within this distance, metres.
    pub actor_to_map_m: f32,
    /// Actors read map nodes within this distance, metres.
    pub map_to_actor_m: f32,
    /// Actors read actors within this distance, metres.
    pub actor_to_actor_m: f32,
    /// Actors per scene (focal included), nearest first.
    pub max_actors: usize,
    /// Lane nodes per scene, nearest lanes first.
    pub max_lane_nodes: usize,
}

impl LaneGcnConfig {
    /// The paper's config (`lanegcn.py`): 128 channels, 6 scales, 4 fusion
    /// iterations, 2 Att blocks per stage (3.70M parameters).
    pub fn paper() -> Self {
        Self {
            channels: 128,
            actor_widths: vec![32, 64, 128],
            actor_blocks: 2,
            scales: 6,
            fuse_iterations: 4,
            att_layers: 2,
            modes: 6,
            cross_lane_m: 6.0,
            actor_to_map_m: 7.0,
            map_to_actor_m: 6.0,
            actor_to_actor_m: 100.0,
            max_actors: 256,
            max_lane_nodes: 100_000,
        }
    }

    /// The parts the host graph depends on.
    pub fn graph(&self) -> GraphConfig {
        GraphConfig {
            max_actors: self.max_actors,
            max_lane_nodes: self.max_lane_nodes,
            scales: self.scales,
            cross_lane_m: self.cross_lane_m,
            actor_to_map_m: self.actor_to_map_m,
            map_to_actor_m: self.map_to_actor_m,
            actor_to_actor_m: self.actor_to_actor_m,
        }
    }
}

impl Default for LaneGcnConfig {
    /// The CPU-sized config of the demos (docs/models/lanegcn.md): 48 channels,
    /// ActorNet 16/32/48, dilations 1/2/4, 2 fusion iterations, 1 Att block per
    /// stage, 16 actors, 150 lane nodes.
    fn default() -> Self {
        Self {
            channels: 48,
            actor_widths: vec![16, 32, 48],
            actor_blocks: 2,
            scales: 3,
            fuse_iterations: 2,
            att_layers: 1,
            max_actors: 16,
            max_lane_nodes: 150,
            ..Self::paper()
        }
    }
}

impl ModelConfig for LaneGcnConfig {
    fn check(&self) -> Result<(), ConfigError> {
        ConfigError::positive("channels", self.channels)?;
        if self.actor_widths.is_empty() || self.actor_widths.contains(&0) {
            return Err(ConfigError::new(
                "actor_widths",
                format!(
                    "needs at least one width, all ≥ 1, got {:?}",
                    self.actor_widths
                ),
            ));
        }
        ConfigError::positive("actor_blocks", self.actor_blocks)?;
        ConfigError::positive("scales", self.scales)?;
        ConfigError::positive("fuse_iterations", self.fuse_iterations)?;
        ConfigError::positive("att_layers", self.att_layers)?;
        ConfigError::positive("modes", self.modes)?;
        for (field, v) in [
            ("cross_lane_m", self.cross_lane_m),
            ("actor_to_map_m", self.actor_to_map_m),
            ("map_to_actor_m", self.map_to_actor_m),
            ("actor_to_actor_m", self.actor_to_actor_m),
        ] {
            ConfigError::finite_positive(field, f64::from(v))?;
        }
        ConfigError::positive("max_actors", self.max_actors)
    }

    fn presets() -> Vec<(&'static str, &'static str, Self)> {
        vec![
            (
                "cpu",
                "CPU-sized (the default): 48 channels, ActorNet 16/32/48, dilations 1/2/4, 2 fusion iterations, 1 Att block per stage, 16 actors, 150 lane nodes",
                Self::default(),
            ),
            (
                "lanegcn",
                "the paper's LaneGCN: 128 channels, ActorNet 32/64/128, 6 dilation scales, 4 fusion iterations, 2 Att blocks per stage (train it as the paper: learning_rate 1e-3, batch_size 32, 36 epochs)",
                Self::paper(),
            ),
        ]
    }

    fn training_defaults(train: &mut TrainConfig<Self>) {
        // LaneGCN's optimiser: Adam, a tenth of the rate at the end, batch 32.
        // The reference's 1e-3 is for ~57k steps at batch 128; at the quick
        // profile's ~1k steps 3e-3 learns faster than 1e-3 (docs/models/lanegcn.md).
        train.learning_rate = 3e-3;
        train.lr_schedule = LrSchedule::StepDrop;
        train.batch_size = 32;
    }
}

/// The network.
#[derive(Module, Debug)]
pub struct LaneGcn {
    actor_net: ActorNet,
    map_input1: Linear,
    map_input2: Lin,
    map_seg1: Linear,
    map_seg2: Lin,
    map_fuse: Vec<Fuse>,
    a2m_meta: Lin,
    a2m: Vec<Att>,
    m2m: Vec<Fuse>,
    m2a: Vec<Att>,
    a2a: Vec<Att>,
    pred_res: Vec<LinearRes>,
    pred_out: Vec<Linear>,
    att_dest: AttDest,
    cls_res: LinearRes,
    cls_out: Linear,
    modes: usize,
    obs_steps: usize,
    pred_steps: usize,
    /// The host graph's config (not a weight: rebuilt from the config on load).
    #[module(skip)]
    graph: GraphConfig,
}

/// The network's output: `[N, K, P, 2]` positions in the sample frame (metres)
/// and `[N, K]` mode scores, for every actor of the batch.
pub struct Output {
    /// Predicted positions.
    pub reg: Tensor<4>,
    /// Mode scores.
    pub cls: Tensor<2>,
}

/// Distance from mode `m`'s point at step `t` to `target`, for rows of `reg`
/// laid out `[rows, K, P, 2]`.
fn endpoint_distance(
    reg: &[f32],
    k: usize,
    p: usize,
    row: usize,
    m: usize,
    t: usize,
    target: [f32; 2],
) -> f32 {
    let o = ((row * k + m) * p + t) * 2;
    (reg[o] - target[0]).hypot(reg[o + 1] - target[1])
}

impl LaneGcn {
    /// The graph config this network was built with.
    pub fn graph_config(&self) -> GraphConfig {
        self.graph
    }

    /// The scene graph of one sample for this network.
    pub fn scene(&self, sample: &Sample) -> SceneGraph {
        SceneGraph::build(
            sample,
            &self.graph_config(),
            self.obs_steps,
            self.pred_steps,
        )
    }

    fn lane_edges(b: &GraphBatch, device: &Device) -> LaneEdges {
        let types = b.lane_edges.len();
        let (mut dst, mut src_row) = (Vec::new(), Vec::new());
        for (k, e) in b.lane_edges.iter().enumerate() {
            dst.extend_from_slice(&e.dst);
            src_row.extend(e.src.iter().map(|&s| s * types as u32 + k as u32));
        }
        let some = !dst.is_empty();
        LaneEdges {
            types,
            dst: some.then(|| ints(&dst, device)),
            src_row: some.then(|| ints(&src_row, device)),
        }
    }

    fn pairs(e: &Edges, dst_ctrs: &[f32], src_ctrs: &[f32], device: &Device) -> Option<AttPairs> {
        if e.is_empty() {
            return None;
        }
        let delta: Vec<f32> = e
            .dst
            .iter()
            .zip(&e.src)
            .flat_map(|(&d, &s)| {
                let (d, s) = (d as usize, s as usize);
                [
                    dst_ctrs[2 * d] - src_ctrs[2 * s],
                    dst_ctrs[2 * d + 1] - src_ctrs[2 * s + 1],
                ]
            })
            .collect();
        Some(AttPairs {
            dst: ints(&e.dst, device),
            src: ints(&e.src, device),
            delta: floats(delta, [e.len(), 2], device),
        })
    }

    /// The whole network on a batch.
    pub fn forward(&self, b: &GraphBatch, device: &Device) -> Output {
        let (n_act, m, k, p) = (b.actors, b.nodes, self.modes, self.pred_steps);
        let actor_ctrs = floats(b.actor_ctrs.clone(), [n_act, 2], device);
        let mut actors =
            self.actor_net
                .forward(floats(b.actor_features.clone(), [n_act, 3, b.obs], device));

        // MapNet.
        let lane = Self::lane_edges(b, device);
        let nodes = if m > 0 {
            let ctrs = floats(b.node_ctrs.clone(), [m, 2], device);
            let feats = floats(b.node_feats.clone(), [m, 2], device);
            let mut feat = activation::relu(
                self.map_input2
                    .forward(activation::relu(self.map_input1.forward(ctrs)))
                    + self
                        .map_seg2
                        .forward(activation::relu(self.map_seg1.forward(feats))),
            );
            for fuse in &self.map_fuse {
                feat = fuse.forward(feat.clone(), feat, &lane);
            }
            // A2M, then M2M.
            let meta = floats(b.node_meta.clone(), [m, 4], device);
            feat = self.a2m_meta.forward(Tensor::cat(vec![feat, meta], 1));
            let a2m = Self::pairs(&b.actor_to_map, &b.node_ctrs, &b.actor_ctrs, device);
            for att in &self.a2m {
                feat = att.forward(feat, actors.clone(), a2m.as_ref());
            }
            for fuse in &self.m2m {
                feat = fuse.forward(feat.clone(), feat, &lane);
            }
            Some(feat)
        } else {
            None
        };

        // M2A, A2A.
        let m2a = Self::pairs(&b.map_to_actor, &b.actor_ctrs, &b.node_ctrs, device);
        for att in &self.m2a {
            actors = match &nodes {
                Some(feat) => att.forward(actors, feat.clone(), m2a.as_ref()),
                None => att.forward(actors.clone(), actors, None),
            };
        }
        let a2a = Self::pairs(&b.actor_to_actor, &b.actor_ctrs, &b.actor_ctrs, device);
        for att in &self.a2a {
            actors = att.forward(actors.clone(), actors, a2a.as_ref());
        }

        // PredNet.
        let reg = Tensor::cat(
            self.pred_res
                .iter()
                .zip(&self.pred_out)
                .map(|(res, out)| {
                    out.forward(res.forward(actors.clone()))
                        .reshape([n_act, 1, p, 2])
                })
                .collect(),
            1,
        ) + actor_ctrs.clone().reshape([n_act, 1, 1, 2]);
        let dest = reg
            .clone()
            .slice([0..n_act, 0..k, p - 1..p, 0..2])
            .reshape([n_act, k, 2])
            .detach();
        let delta = actor_ctrs.reshape([n_act, 1, 2]) - dest;
        let feats = self.att_dest.forward(actors, delta);
        let cls = self
            .cls_out
            .forward(self.cls_res.forward(feats))
            .reshape([n_act, k]);
        Output { reg, cls }
    }

    /// LaneGCN's training loss on a batch (a one-element tensor with a graph).
    pub fn batch_loss(&self, b: &GraphBatch, device: &Device) -> Tensor<1> {
        let out = self.forward(b, device);
        let (n, k, p) = (b.actors, self.modes, self.pred_steps);
        let reg_host = to_host(out.reg.clone().detach());
        let cls_host = to_host(out.cls.clone().detach());
        // Per actor with a future: the last known step, the best mode there.
        let (mut best_rows, mut step_mask) = (Vec::new(), Vec::new());
        let mut targets = Vec::new();
        let (mut win, mut lose) = (Vec::new(), Vec::new());
        for a in 0..n {
            let known = &b.has_future[a * p..(a + 1) * p];
            // LaneGCN's `max_last > 1.0`: actors whose last known step is the
            // first are left out too.
            let Some(last) = (0..p).rev().find(|&t| known[t]).filter(|&t| t > 0) else {
                continue;
            };
            let target = [
                b.future[(a * p + last) * 2],
                b.future[(a * p + last) * 2 + 1],
            ];
            let dist: Vec<f32> = (0..k)
                .map(|mode| endpoint_distance(&reg_host, k, p, a, mode, last, target))
                .collect();
            let best = (0..k)
                .min_by(|&x, &y| dist[x].total_cmp(&dist[y]))
                .unwrap_or(0);
            best_rows.push((a * k + best) as u32);
            step_mask.extend(known.iter().map(|&m| f32::from(u8::from(m))));
            targets.extend_from_slice(&b.future[a * p * 2..(a + 1) * p * 2]);
            if dist[best] < CLS_THRESHOLD_M {
                for mode in 0..k {
                    let margin = cls_host[a * k + best] - cls_host[a * k + mode];
                    if dist[mode] - dist[best] > CLS_IGNORE_M && margin < MARGIN {
                        win.push((a * k + best) as u32);
                        lose.push((a * k + mode) as u32);
                    }
                }
            }
        }
        let rows = best_rows.len();
        if rows == 0 {
            return (out.reg.sum() * 0.0).reshape([1]);
        }
        let steps: f32 = step_mask.iter().sum();
        let reg = out
            .reg
            .reshape([n * k, p, 2])
            .select(0, ints(&best_rows, device));
        let y = floats(targets, [rows, p, 2], device);
        let mask = floats(step_mask, [rows, p, 1], device);
        let diff = (reg - y).abs();
        // SmoothL1 (β = 1), summed over the known steps and both coordinates.
        let small = diff.clone().lower_elem(1.0);
        let huber = diff
            .clone()
            .powi_scalar(2)
            .mul_scalar(0.5)
            .mask_where(small.bool_not(), diff.sub_scalar(0.5));
        let reg_loss = (huber * mask).sum() / (steps + 1e-10);
        if win.is_empty() {
            return reg_loss;
        }
        let cls = out.cls.reshape([n * k]);
        let margin = cls.clone().select(0, ints(&win, device)) - cls.select(0, ints(&lose, device));
        let cls_loss = (-margin).add_scalar(MARGIN).sum() / (win.len() as f32 + 1e-10);
        reg_loss + cls_loss
    }

    /// The focal rows of `samples` on the host: `[B, K, P, 2]` positions and
    /// `[B, K]` scores; `self` is the inference copy, `device` its plain device.
    fn focal_host(&self, graphs: &[&SceneGraph], device: &Device) -> (Vec<f32>, Vec<f32>) {
        let b = GraphBatch::build(graphs);
        let out = self.forward(&b, device);
        let rows = ints(&b.focal, device);
        (
            to_host(out.reg.select(0, rows.clone())),
            to_host(out.cls.select(0, rows)),
        )
    }

    fn shape(&self) -> DataShape {
        DataShape {
            obs_steps: self.obs_steps,
            pred_steps: self.pred_steps,
        }
    }
}

impl Network for LaneGcn {
    type Config = LaneGcnConfig;
    type Data = Vec<SceneGraph>;

    fn init(config: &LaneGcnConfig, shape: DataShape, device: &Device) -> Self {
        let n = config.channels;
        let (k, p) = (config.modes, shape.pred_steps);
        let types = 2 * config.scales + 2;
        let atts =
            |count: usize| -> Vec<Att> { (0..count).map(|_| Att::new(n, n, device)).collect() };
        let fuses = |count: usize| -> Vec<Fuse> {
            (0..count).map(|_| Fuse::new(n, types, device)).collect()
        };
        LaneGcn {
            actor_net: ActorNet::new(
                shape.obs_steps,
                &config.actor_widths,
                config.actor_blocks,
                n,
                device,
            ),
            map_input1: LinearConfig::new(2, n).init(device),
            map_input2: Lin::new(n, n, false, device),
            map_seg1: LinearConfig::new(2, n).init(device),
            map_seg2: Lin::new(n, n, false, device),
            map_fuse: fuses(config.fuse_iterations),
            a2m_meta: Lin::new(n + 4, n, true, device),
            a2m: atts(config.att_layers),
            m2m: fuses(config.fuse_iterations),
            m2a: atts(config.att_layers),
            a2a: atts(config.att_layers),
            pred_res: (0..k).map(|_| LinearRes::new(n, device)).collect(),
            pred_out: (0..k)
                .map(|_| LinearConfig::new(n, 2 * p).init(device))
                .collect(),
            att_dest: AttDest::new(n, device),
            cls_res: LinearRes::new(n, device),
            cls_out: LinearConfig::new(n, 1).init(device),
            modes: k,
            obs_steps: shape.obs_steps,
            pred_steps: p,
            graph: config.graph(),
        }
    }

    fn touch(&self, device: &Device) {
        let history: Vec<[f32; 2]> = (0..self.obs_steps).map(|t| [t as f32, 0.0]).collect();
        let future: Vec<[f32; 2]> = (0..self.pred_steps)
            .map(|t| [(self.obs_steps + t) as f32, 0.0])
            .collect();
        let mut s = Sample::focal_only("touch".into(), history, future);
        s.lane_vectors = vec![[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 2.0, 0.0]];
        s.lane_of_vector = vec![0, 0];
        s.lane_attributes = vec![prep::LaneAttributes::default()];
        let g = self.scene(&s);
        let _ = self
            .forward(&GraphBatch::build(&[&g]), device)
            .reg
            .into_data();
    }

    fn prepare(
        config: &LaneGcnConfig,
        samples: &[Sample],
        shape: DataShape,
    ) -> Result<Vec<SceneGraph>, ModelError> {
        let kept: Vec<&Sample> = samples
            .iter()
            .filter(|s| s.focal_future.is_some())
            .collect();
        for s in &kept {
            shape.check_sample(s)?;
        }
        let graph = config.graph();
        Ok(kept
            .par_iter()
            .map(|s| SceneGraph::build(s, &graph, shape.obs_steps, shape.pred_steps))
            .collect())
    }

    fn len(data: &Vec<SceneGraph>) -> usize {
        data.len()
    }

    fn loss(
        &self,
        data: &Vec<SceneGraph>,
        indices: &[usize],
        _step: TrainStep,
        device: &Device,
    ) -> Tensor<1> {
        let graphs: Vec<&SceneGraph> = indices.iter().map(|&i| &data[i]).collect();
        self.batch_loss(&GraphBatch::build(&graphs), device)
    }

    fn validate(
        &self,
        data: &Vec<SceneGraph>,
        indices: &[usize],
        device: &Device,
    ) -> Vec<ValidScore> {
        let graphs: Vec<&SceneGraph> = indices.iter().map(|&i| &data[i]).collect();
        let (k, p) = (self.modes, self.pred_steps);
        let (plain, plain_device) = (self.valid(), device.clone().inner());
        let mut out = Vec::with_capacity(graphs.len());
        for chunk in graphs.chunks(PREDICT_CHUNK) {
            let (reg, _) = plain.focal_host(chunk, &plain_device);
            for (i, g) in chunk.iter().enumerate() {
                let known = &g.has_future[..p];
                let steps = known.iter().filter(|&&m| m).count().max(1);
                let last = (0..p).rev().find(|&t| known[t]).unwrap_or(p - 1);
                let dist = |m: usize, t: usize| endpoint_distance(&reg, k, p, i, m, t, g.future[t]);
                let best = (0..k)
                    .min_by(|&a, &c| dist(a, last).total_cmp(&dist(c, last)))
                    .unwrap_or(0);
                let ade: f64 = (0..p)
                    .filter(|&t| known[t])
                    .map(|t| f64::from(dist(best, t)))
                    .sum::<f64>()
                    / steps as f64;
                let fde = f64::from(dist(best, last));
                out.push(ValidScore {
                    loss: ade,
                    ade_m: ade,
                    fde_m: fde,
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
        let (modes, p) = (self.modes, self.pred_steps);
        let k = k.min(modes);
        let (plain, plain_device) = (self.valid(), device.clone().inner());
        let mut out = Vec::with_capacity(samples.len());
        for chunk in samples.chunks(PREDICT_CHUNK) {
            let graphs: Vec<SceneGraph> = chunk.par_iter().map(|s| plain.scene(s)).collect();
            let refs: Vec<&SceneGraph> = graphs.iter().collect();
            let (reg, cls) = plain.focal_host(&refs, &plain_device);
            for i in 0..chunk.len() {
                let scores = &cls[i * modes..(i + 1) * modes];
                let mut order: Vec<usize> = (0..modes).collect();
                order.sort_by(|&a, &c| scores[c].total_cmp(&scores[a]));
                order.truncate(k);
                let logits: Vec<f32> = order.iter().map(|&m| scores[m]).collect();
                out.push(Forecast {
                    modes: order
                        .iter()
                        .map(|&m| Mode {
                            path: 0,
                            points_sample: (0..p)
                                .map(|t| {
                                    let o = ((i * modes + m) * p + t) * 2;
                                    [reg[o], reg[o + 1]]
                                })
                                .collect(),
                        })
                        .collect(),
                    probabilities: Some(softmax(&logits)),
                });
            }
        }
        Ok(out)
    }
}
