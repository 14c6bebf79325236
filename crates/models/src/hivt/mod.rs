//! HiVT (Zhou et al., CVPR 2022, "HiVT: Hierarchical Vector Transformer for
//! Multi-Agent Motion Prediction"), after the public reference code
//! (ZikangZhou/HiVT: `models/local_encoder.py`, `global_interactor.py`,
//! `decoder.py`, `hivt.py`, `losses/`).
//!
//! * **Local encoder.** Per agent and observed step, its displacement in its own
//!   frame (rotated by its heading θᵢ) is embedded, replaced by a learned BOS token
//!   where the agent appears; an agent–agent attention block (AAEncoder) over the
//!   neighbours within the local radius at that step, all steps at once (HiVT's
//!   `parallel` form); a pre-LN temporal transformer with a causal mask, learned
//!   padding tokens and a cls token read out last; then a lane → actor attention
//!   block (ALEncoder) over the lane vectors near the agent at the last step, with
//!   the intersection / turn / traffic-control embeddings.
//! * **Global interactor.** Attention over all agent pairs at the last step, the
//!   keys and values augmented with the relative pose `(R(−θᵢ)Δp, cos Δθ, sin Δθ)`;
//!   LayerNorm, then one linear to `K` mode embeddings per agent.
//! * **Decoder.** `K` modes × `P` steps of Laplace parameters (location, and scale
//!   = ELU + 1 + 1e-3) and a mode score per agent, in the agent's own frame.
//! * **Loss.** Laplace NLL of the best mode (least summed L2 over the observed
//!   target steps) plus soft-target cross-entropy of the scores against
//!   `softmax(−l2 / steps)` (detached), over every agent observed at the last step
//!   with any future step; validation and prediction use the focal agent.
//!
//! Any frame: the model sees only the sample's coordinates. In the Frenét frame
//! the headings are those of the Frenét displacements and the same per-agent
//! rotation applies; predictions are rotated back and denormalized exactly by the
//! sample's transform.
//!
//! Differences from the reference code, all deliberate: dropout masks come from
//! our own seeded generator (burn's is global, so concurrent runs would not be
//! reproducible) and the temporal layers' attention weights get no dropout; lane →
//! actor edges go only to agents observed at the last step; linear layers keep
//! burn's default (PyTorch-style Kaiming-uniform) initialisation.

pub mod config;
pub mod graph;
pub mod layers;

use burn::module::{Module, Param};
use burn::nn::attention::generate_autoregressive_mask;
use burn::nn::{LayerNorm, Linear};
use burn::tensor::{Device, Tensor, activation};
use common::SplitMix64;
use prep::Sample;

use crate::error::ModelError;
use crate::forecast::{Forecast, Mode, softmax};
use crate::network::{DataShape, Network, TrainStep, ValidScore};
use crate::tensor::{Dropper, bools, floats, ints, linear, norm, to_host};
pub use config::HivtConfig;
pub use graph::SceneBatch;
use layers::{GraphAttention, Keys, MultiEmbedding, SingleEmbedding, TemporalLayer};

/// The decoder's Laplace locations and scales are in units of this, metres: the
/// loss is HiVT's in those units (the same optimum, a constant apart), and the
/// heads start at the scale of a 3 s future instead of 1 m.
pub const OUTPUT_SCALE_M: f32 = 10.0;

/// Samples per forward pass at validation and prediction.
const PREDICT_CHUNK: usize = 64;

/// The network.
#[derive(Module, Debug)]
pub struct Hivt {
    center: SingleEmbedding,
    neighbour: MultiEmbedding,
    bos: Param<Tensor<2>>,
    aa: GraphAttention,
    padding: Param<Tensor<2>>,
    cls: Param<Tensor<2>>,
    position: Param<Tensor<2>>,
    temporal: Vec<TemporalLayer>,
    temporal_norm: LayerNorm,
    lane: MultiEmbedding,
    intersection: Param<Tensor<2>>,
    turn: Param<Tensor<2>>,
    control: Param<Tensor<2>>,
    al: GraphAttention,
    relative: MultiEmbedding,
    global: Vec<GraphAttention>,
    global_norm: LayerNorm,
    multihead: Linear,
    aggregate: Linear,
    aggregate_norm: LayerNorm,
    loc1: Linear,
    loc_norm: LayerNorm,
    loc2: Linear,
    scale1: Linear,
    scale_norm: LayerNorm,
    scale2: Linear,
    pi1: Linear,
    pi_norm1: LayerNorm,
    pi2: Linear,
    pi_norm2: LayerNorm,
    pi3: Linear,
    hidden: usize,
    modes: usize,
    obs_steps: usize,
    pred_steps: usize,
    local_radius_m: f32,
    lane_radius_m: f32,
    max_agents: usize,
    max_lane_vectors: usize,
    dropout: f64,
    spread_over_paths: bool,
    predict_offsets: bool,
    train_focal_only: bool,
}

/// The decoder's output for some agents: `[n, K, P, 2]` locations and scales in
/// each agent's frame (metres) and `[n, K]` mode scores.
pub struct Decoded {
    /// Laplace locations.
    pub loc: Tensor<4>,
    /// Laplace scales (> 0).
    pub scale: Tensor<4>,
    /// Mode scores (logits).
    pub pi: Tensor<2>,
}

impl Hivt {
    /// The graph config this network was built with.
    pub fn graph_config(&self) -> HivtConfig {
        HivtConfig {
            local_radius_m: self.local_radius_m,
            lane_radius_m: self.lane_radius_m,
            max_agents: self.max_agents,
            max_lane_vectors: self.max_lane_vectors,
            train_focal_only: self.train_focal_only,
            ..HivtConfig::default()
        }
    }

    /// Builds the scene graph of `samples` for this network.
    pub fn scene(&self, samples: &[&Sample]) -> SceneBatch {
        SceneBatch::build(
            samples,
            &self.graph_config(),
            self.obs_steps,
            self.pred_steps,
        )
    }

    /// The local encoder: `[N, D]` per agent.
    fn local(&self, b: &SceneBatch, device: &Device, drop: &mut Dropper) -> Tensor<2> {
        let (n, t, d) = (b.nodes, b.obs, self.hidden);
        let nt = n * t;
        let x = floats(b.displacement.clone(), [nt, 2], device);
        let embedded = self.center.forward(x);
        let bos = self
            .bos
            .val()
            .unsqueeze::<3>()
            .expand([n, t, d])
            .reshape([nt, d]);
        let bos_mask = bools(b.bos.clone(), [nt, 1], device).expand([nt, d]);
        let c = embedded.mask_where(bos_mask, bos);
        let aa_edges = b.aa_dst.len();
        let keys = (aa_edges > 0).then(|| {
            let nbr = self.neighbour.forward(
                vec![
                    floats(b.aa_source.clone(), [aa_edges, 2], device),
                    floats(b.aa_relative.clone(), [aa_edges, 2], device),
                ],
                None,
            );
            (Keys::Edges(nbr), ints(&b.aa_dst, device))
        });
        let c = self.aa.forward(c, keys, drop);

        // Temporal transformer over each agent's steps, cls token last.
        let x = c.reshape([n, t, d]);
        let pad = bools(b.padding.clone(), [n, t, 1], device).expand([n, t, d]);
        let x = x.mask_where(pad, self.padding.val().unsqueeze::<3>().expand([n, t, d]));
        let cls = self.cls.val().unsqueeze::<3>().expand([n, 1, d]);
        let mut x = Tensor::cat(vec![x, cls], 1) + self.position.val().unsqueeze::<3>();
        let mask = generate_autoregressive_mask(n, t + 1, device);
        for layer in &self.temporal {
            x = layer.forward(x, mask.clone(), drop);
        }
        let x = self
            .temporal_norm
            .forward(x)
            .slice([0..n, t..t + 1, 0..d])
            .reshape([n, d]);

        // Lane → actor.
        let lanes = b.al_dst.len();
        let keys = (lanes > 0).then(|| {
            let categorical = self
                .intersection
                .val()
                .select(0, ints(&b.al_intersection, device))
                + self.turn.val().select(0, ints(&b.al_turn, device))
                + self.control.val().select(0, ints(&b.al_control, device));
            let e = self.lane.forward(
                vec![
                    floats(b.al_vector.clone(), [lanes, 2], device),
                    floats(b.al_relative.clone(), [lanes, 2], device),
                ],
                Some(categorical),
            );
            (Keys::Edges(e), ints(&b.al_dst, device))
        });
        self.al.forward(x, keys, drop)
    }

    /// The global interactor: `[N, K, D]` mode embeddings per agent.
    fn global(
        &self,
        local: Tensor<2>,
        b: &SceneBatch,
        device: &Device,
        drop: &mut Dropper,
    ) -> Tensor<3> {
        let [n, d] = local.dims();
        let g = b.gl_dst.len();
        let edges = (g > 0).then(|| {
            self.relative.forward(
                vec![
                    floats(b.gl_relative.clone(), [g, 2], device),
                    floats(b.gl_heading.clone(), [g, 2], device),
                ],
                None,
            )
        });
        let (src, dst) = (ints(&b.gl_src, device), ints(&b.gl_dst, device));
        let mut x = local;
        for layer in &self.global {
            let keys = edges.clone().map(|e| {
                (
                    Keys::NodesAndEdges {
                        src: src.clone(),
                        edges: e,
                    },
                    dst.clone(),
                )
            });
            x = layer.forward(x, keys, drop);
        }
        self.multihead
            .forward(self.global_norm.forward(x))
            .reshape([n, self.modes, d])
    }

    /// The decoder on agents' local `[n, D]` and global `[n, K, D]` embeddings.
    fn decode(&self, local: Tensor<2>, global: Tensor<3>) -> Decoded {
        let [n, k, d] = global.dims();
        let p = self.pred_steps;
        let local = local.unsqueeze_dim::<3>(1).expand([n, k, d]);
        let pi = self.pi3.forward(activation::relu(
            self.pi_norm2.forward(
                self.pi2.forward(activation::relu(
                    self.pi_norm1.forward(
                        self.pi1
                            .forward(Tensor::cat(vec![local.clone(), global.clone()], 2)),
                    ),
                )),
            ),
        ));
        let out = activation::relu(
            self.aggregate_norm
                .forward(self.aggregate.forward(Tensor::cat(vec![global, local], 2))),
        );
        let loc = self
            .loc2
            .forward(activation::relu(
                self.loc_norm.forward(self.loc1.forward(out.clone())),
            ))
            .reshape([n, k, p, 2])
            * OUTPUT_SCALE_M;
        let scale = activation::elu(
            self.scale2.forward(activation::relu(
                self.scale_norm.forward(self.scale1.forward(out)),
            )),
            1.0,
        )
        .reshape([n, k, p, 2])
        .add_scalar(1.0 + 1e-3)
            * OUTPUT_SCALE_M;
        Decoded {
            loc,
            scale,
            pi: pi.reshape([n, k]),
        }
    }

    /// The whole network; decodes every agent, or only the rows `only` (e.g. the
    /// focal agents).
    pub fn forward(
        &self,
        b: &SceneBatch,
        only: Option<&[u32]>,
        device: &Device,
        drop: &mut Dropper,
    ) -> Decoded {
        let local = self.local(b, device, drop);
        let global = self.global(local.clone(), b, device, drop);
        let mut out = match only {
            Some(rows) => {
                let idx = ints(rows, device);
                self.decode(local.select(0, idx.clone()), global.select(0, idx))
            }
            None => self.decode(local, global),
        };
        if self.predict_offsets {
            let all: Vec<u32>;
            let rows = match only {
                Some(rows) => rows,
                None => {
                    all = (0..b.nodes as u32).collect();
                    &all
                }
            };
            let p = self.pred_steps;
            let rollout: Vec<f32> = rows
                .iter()
                .flat_map(|&r| {
                    let v = &b.velocity[2 * r as usize..2 * r as usize + 2];
                    (1..=p).flat_map(move |t| [t as f32 * v[0], t as f32 * v[1]])
                })
                .collect();
            let [n, k, _, _] = out.loc.dims();
            out.loc = out.loc + floats(rollout, [n, 1, p, 2], device).expand([n, k, p, 2]);
        }
        out
    }

    /// HiVT's training loss on a batch (a one-element tensor with a graph).
    pub fn batch_loss(&self, b: &SceneBatch, device: &Device, drop: &mut Dropper) -> Tensor<1> {
        let out = self.forward(b, None, device, drop);
        let (n, k, p) = (b.nodes, self.modes, self.pred_steps);
        let y = floats(b.target.clone(), [n, p, 2], device);
        let mask_values: Vec<f32> = b
            .target_mask
            .iter()
            .map(|&m| f32::from(u8::from(m)))
            .collect();
        let count: f32 = mask_values.iter().sum();
        let mask = floats(mask_values, [n, p], device);
        // Summed L2 per mode, on detached locations (argmin and soft targets only).
        let l2 = ((out.loc.clone().detach() - y.clone().unsqueeze_dim::<4>(1))
            .powi_scalar(2)
            .sum_dim(3)
            .reshape([n, k, p])
            .sqrt()
            * mask.clone().unsqueeze_dim::<3>(1))
        .sum_dim(2)
        .reshape([n, k]);
        let l2_host: Vec<f32> = l2
            .clone()
            .into_data()
            .try_to_vec::<f32>()
            .unwrap_or_default();
        let best: Vec<u32> = (0..n)
            .map(|i| {
                let row = &l2_host[i * k..(i + 1) * k];
                let m = (0..k)
                    .min_by(|&a, &c| row[a].total_cmp(&row[c]))
                    .unwrap_or(0);
                (i * k + m) as u32
            })
            .collect();
        let best = ints(&best, device);
        let loc = out.loc.reshape([n * k, p, 2]).select(0, best.clone());
        let scale = out.scale.reshape([n * k, p, 2]).select(0, best);
        let nll =
            ((scale.clone() * 2.0).log() + (y - loc).abs() / scale) * mask.unsqueeze_dim::<3>(2);
        let reg = nll.sum() / (2.0 * count.max(1.0));
        let (nodes, steps) = b.predicted_nodes();
        if nodes.is_empty() {
            return reg;
        }
        let sel = ints(&nodes, device);
        let m = nodes.len();
        let steps = floats(steps, [m, 1], device);
        let target = activation::softmax(-(l2.select(0, sel.clone()) / steps), 1);
        let cls = -(target * activation::log_softmax(out.pi.select(0, sel), 1))
            .sum_dim(1)
            .mean();
        reg + cls
    }
}

/// The focal rows of a decoded batch on the host: `[B, K, P, 2]` locations and
/// scales, `[B, K]` scores.
struct FocalHost {
    loc: Vec<f32>,
    scale: Vec<f32>,
    pi: Vec<f32>,
}

impl Hivt {
    /// Decodes the focal agents of `samples`; `self` is the inference copy
    /// (`Module::valid`, made once per call) and `device` its plain device.
    fn focal_host(&self, samples: &[&Sample], device: &Device) -> (SceneBatch, FocalHost) {
        let b = self.scene(samples);
        let out = self.forward(&b, Some(&b.focal), device, &mut Dropper::off());
        let host = FocalHost {
            loc: to_host(out.loc),
            scale: to_host(out.scale),
            pi: to_host(out.pi),
        };
        (b, host)
    }
}

impl Network for Hivt {
    type Config = HivtConfig;
    type Data = Vec<Sample>;

    fn init(config: &HivtConfig, shape: DataShape, device: &Device) -> Self {
        let d = config.hidden;
        let (t, k, p) = (shape.obs_steps, config.modes, shape.pred_steps);
        Hivt {
            center: SingleEmbedding::new(2, d, device),
            neighbour: MultiEmbedding::new(&[2, 2], d, device),
            bos: layers::token([t, d], device),
            aa: GraphAttention::new(d, config.heads, false, device),
            padding: layers::token([t, d], device),
            cls: layers::token([1, d], device),
            position: layers::token([t + 1, d], device),
            temporal: (0..config.temporal_layers)
                .map(|_| TemporalLayer::new(d, config.heads, device))
                .collect(),
            temporal_norm: norm(d, device),
            lane: MultiEmbedding::new(&[2, 2], d, device),
            intersection: layers::token([2, d], device),
            turn: layers::token([3, d], device),
            control: layers::token([2, d], device),
            al: GraphAttention::new(d, config.heads, false, device),
            relative: MultiEmbedding::new(&[2, 2], d, device),
            global: (0..config.global_layers)
                .map(|_| GraphAttention::new(d, config.heads, true, device))
                .collect(),
            global_norm: norm(d, device),
            multihead: linear(d, k * d, device),
            aggregate: linear(2 * d, d, device),
            aggregate_norm: norm(d, device),
            loc1: linear(d, d, device),
            loc_norm: norm(d, device),
            loc2: linear(d, p * 2, device),
            scale1: linear(d, d, device),
            scale_norm: norm(d, device),
            scale2: linear(d, p * 2, device),
            pi1: linear(2 * d, d, device),
            pi_norm1: norm(d, device),
            pi2: linear(d, d, device),
            pi_norm2: norm(d, device),
            pi3: linear(d, 1, device),
            hidden: d,
            modes: k,
            obs_steps: t,
            pred_steps: p,
            local_radius_m: config.local_radius_m,
            lane_radius_m: config.lane_radius_m,
            max_agents: config.max_agents,
            max_lane_vectors: config.max_lane_vectors,
            dropout: config.dropout,
            spread_over_paths: config.spread_over_paths,
            predict_offsets: config.predict_offsets,
            train_focal_only: config.train_focal_only,
        }
    }

    fn touch(&self, device: &Device) {
        let b = SceneBatch::touch(self.obs_steps, self.pred_steps);
        let _ = self
            .forward(&b, None, device, &mut Dropper::off())
            .loc
            .into_data();
    }

    fn prepare(
        _config: &HivtConfig,
        samples: &[Sample],
        shape: DataShape,
    ) -> Result<Vec<Sample>, ModelError> {
        let kept: Vec<Sample> = samples
            .iter()
            .filter(|s| s.focal_future.is_some())
            .cloned()
            .collect();
        for s in &kept {
            shape.check_sample(s)?;
        }
        Ok(kept)
    }

    fn len(data: &Vec<Sample>) -> usize {
        data.len()
    }

    fn loss(
        &self,
        data: &Vec<Sample>,
        indices: &[usize],
        _step: TrainStep,
        device: &Device,
    ) -> Tensor<1> {
        let samples: Vec<&Sample> = indices.iter().map(|&i| &data[i]).collect();
        let b = self.scene(&samples);
        // Dropout seeded by the batch's content: reproducible, different per batch.
        let mut h = SplitMix64::new(0x4869_5654).next_u64();
        for &i in indices {
            h = SplitMix64::new(h ^ i as u64).next_u64();
        }
        let mut drop = Dropper::train(self.dropout, h);
        self.batch_loss(&b, device, &mut drop)
    }

    fn validate(&self, data: &Vec<Sample>, indices: &[usize], device: &Device) -> Vec<ValidScore> {
        let samples: Vec<&Sample> = indices.iter().map(|&i| &data[i]).collect();
        let mut out = Vec::with_capacity(samples.len());
        let (plain, plain_device) = (self.valid(), device.clone().inner());
        for chunk in samples.chunks(PREDICT_CHUNK) {
            let (b, h) = plain.focal_host(chunk, &plain_device);
            let (k, p) = (self.modes, self.pred_steps);
            for (i, &node) in b.focal.iter().enumerate() {
                let n = node as usize;
                let target = &b.target[n * p * 2..(n + 1) * p * 2];
                let mask = &b.target_mask[n * p..(n + 1) * p];
                let steps = mask.iter().filter(|&&m| m).count().max(1);
                // Distances per mode and step.
                let dist = |m: usize, t: usize| {
                    let o = ((i * k + m) * p + t) * 2;
                    f64::from((h.loc[o] - target[2 * t]).hypot(h.loc[o + 1] - target[2 * t + 1]))
                };
                let l2: Vec<f64> = (0..k)
                    .map(|m| (0..p).filter(|&t| mask[t]).map(|t| dist(m, t)).sum())
                    .collect();
                let best = (0..k).min_by(|&a, &c| l2[a].total_cmp(&l2[c])).unwrap_or(0);
                let last = (0..p).rev().find(|&t| mask[t]).unwrap_or(p - 1);
                let mut nll = 0.0;
                for t in (0..p).filter(|&t| mask[t]) {
                    for c in 0..2 {
                        let o = ((i * k + best) * p + t) * 2 + c;
                        let (mu, s) = (f64::from(h.loc[o]), f64::from(h.scale[o]));
                        nll += (2.0 * s).ln() + (f64::from(target[2 * t + c]) - mu).abs() / s;
                    }
                }
                let pi = &h.pi[i * k..(i + 1) * k];
                let logp: Vec<f64> = softmax(pi).iter().map(|v| v.max(1e-300).ln()).collect();
                let soft: Vec<f32> = l2.iter().map(|v| (-v / steps as f64) as f32).collect();
                let cls: f64 = softmax(&soft).iter().zip(&logp).map(|(q, l)| -q * l).sum();
                out.push(ValidScore {
                    loss: nll / (2 * steps) as f64 + cls,
                    ade_m: l2[best] / steps as f64,
                    fde_m: dist(best, last),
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
        DataShape {
            obs_steps: self.obs_steps,
            pred_steps: self.pred_steps,
        }
        .check_samples(samples)?;
        let k = k.min(self.modes);
        if !self.spread_over_paths {
            return Ok(self
                .modes_by_probability(samples, device)
                .into_iter()
                .map(|modes| {
                    let kept = &modes[..k.min(modes.len())];
                    let logits: Vec<f32> = kept.iter().map(|m| m.0).collect();
                    Forecast {
                        modes: kept.iter().map(|m| m.1.clone()).collect(),
                        probabilities: Some(softmax(&logits)),
                    }
                })
                .collect());
        }
        // Every sample along each of its top P paths, in one batched pass.
        let mut pairs: Vec<(usize, usize, usize)> = Vec::new();
        let mut reframed: Vec<Sample> = Vec::new();
        for (i, s) in samples.iter().enumerate() {
            let paths = s.path_count().min(k).max(1);
            for j in 0..paths {
                let quota = if j == 0 { k + 1 - paths } else { 1 };
                pairs.push((i, j, quota));
                reframed.push(s.reframed(j)?);
            }
        }
        let refs: Vec<&Sample> = reframed.iter().collect();
        let per_pair = self.modes_by_probability(&refs, device);
        let mut kept: Vec<Vec<(f64, Mode)>> = vec![Vec::new(); samples.len()];
        for (&(i, j, quota), modes) in pairs.iter().zip(per_pair) {
            let modes = &modes[..quota.min(modes.len())];
            let logits: Vec<f32> = modes.iter().map(|m| m.0).collect();
            let share = quota as f64 / k.max(1) as f64;
            for ((_, mode), p) in modes.iter().zip(softmax(&logits)) {
                kept[i].push((
                    p * share,
                    Mode {
                        path: j,
                        ..mode.clone()
                    },
                ));
            }
        }
        Ok(kept
            .into_iter()
            .map(|mut modes| {
                modes.sort_by(|a, b| b.0.total_cmp(&a.0));
                let total: f64 = modes.iter().map(|m| m.0).sum();
                Forecast {
                    probabilities: Some(
                        modes
                            .iter()
                            .map(|m| m.0 / total.max(f64::MIN_POSITIVE))
                            .collect(),
                    ),
                    modes: modes.into_iter().map(|m| m.1).collect(),
                }
            })
            .collect())
    }
}

impl Hivt {
    /// Every mode of every sample in the sample's own frame (path 0), most
    /// probable first, with its mixture logit.
    fn modes_by_probability(&self, samples: &[&Sample], device: &Device) -> Vec<Vec<(f32, Mode)>> {
        let (modes, p) = (self.modes, self.pred_steps);
        let mut out = Vec::with_capacity(samples.len());
        let (plain, plain_device) = (self.valid(), device.clone().inner());
        for chunk in samples.chunks(PREDICT_CHUNK) {
            let (b, h) = plain.focal_host(chunk, &plain_device);
            for (i, &node) in b.focal.iter().enumerate() {
                let n = node as usize;
                let (cs, last) = (b.heading[n], b.last[n]);
                let pi = &h.pi[i * modes..(i + 1) * modes];
                let mut order: Vec<usize> = (0..modes).collect();
                order.sort_by(|&a, &c| pi[c].total_cmp(&pi[a]));
                out.push(
                    order
                        .iter()
                        .map(|&m| {
                            let points_sample = (0..p)
                                .map(|t| {
                                    let o = ((i * modes + m) * p + t) * 2;
                                    let q = graph::rotate_out(
                                        [f64::from(h.loc[o]), f64::from(h.loc[o + 1])],
                                        cs,
                                    );
                                    [(last[0] + q[0]) as f32, (last[1] + q[1]) as f32]
                                })
                                .collect();
                            (
                                pi[m],
                                Mode {
                                    path: 0,
                                    points_sample,
                                },
                            )
                        })
                        .collect(),
                );
            }
        }
        out
    }
}
