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
pub mod config;
pub mod layers;
mod loss;
pub mod scene;

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::{Device, Int, Tensor, activation};
use common::SplitMix64;
use prep::Sample;
use rayon::prelude::*;

use crate::error::ModelError;
use crate::forecast::{Forecast, Mode, softmax};
use crate::network::{DataShape, Network, TrainStep, ValidScore};
use crate::tensor::{Dropper, bools, floats, ints, linear, to_host};
use centerline::windows;
pub use config::WimpConfig;
use layers::{Gat, KERNELS, LstmState, MAX_KERNEL, PointConvs, StackedLstm, window_attention};
use loss::Ewta;
use scene::WimpBatch;
pub use scene::{Rigid, WimpScene};

/// Samples per forward pass at validation and prediction.
const PREDICT_CHUNK: usize = 64;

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

    /// The whole network on a batch: [`Self::encode`] every agent,
    /// [`Self::interact`] over each scene's agents, [`Self::decode`] the focal
    /// agents' mixtures.
    fn forward(&self, batch: &WimpBatch<'_>, drop: &mut Dropper, device: &Device) -> Output {
        let (agents, encoder_waypoints) = self.encode(batch, drop, device);
        let interaction = self.interact(batch, agents, drop, device);
        let (pred, waypoints) = self.decode(batch, interaction, drop, device);
        Output {
            pred,
            waypoints,
            encoder_waypoints,
        }
    }

    /// The encoder over every row of the batch: the last LSTM output `[N, d]`
    /// and the focal agents' encoder waypoints `[B, W, 2]`.
    fn encode(
        &self,
        batch: &WimpBatch<'_>,
        drop: &mut Dropper,
        device: &Device,
    ) -> (Tensor<2>, Tensor<3>) {
        let (n, t_obs, d, ws) = (
            batch.rows(),
            self.obs_steps,
            self.config.hidden,
            self.config.waypoint_step,
        );
        let scale = 1.0 / self.config.input_unit_m;
        // Encoder inputs: [N, 2, T] positions, [N, T] mask, [N, 2, L] centerlines.
        let (xy, mask) = batch.encoder_inputs(t_obs);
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
        (enc_out, encoder_waypoints)
    }

    /// The interaction over the dense `[B, A, d]` scene graph of the encoded
    /// rows `agents` `[N, d]` (padding slots point at a zero row and are cut
    /// off by the adjacency): the focal agents' outputs `[B, d]`.
    fn interact(
        &self,
        batch: &WimpBatch<'_>,
        agents: Tensor<2>,
        drop: &mut Dropper,
        device: &Device,
    ) -> Tensor<2> {
        let (b, a, d) = (batch.scenes.len(), batch.slots, self.config.hidden);
        let (slot_row, adjacency) = batch.dense_slots();
        let dense = Tensor::cat(vec![agents, Tensor::zeros([1, d], device)], 0)
            .select(0, ints(&slot_row, device))
            .reshape([b, a, d]);
        let graph = self
            .gat
            .forward(dense, bools(adjacency, [b, a, a], device), drop);
        graph.slice([0..b, 0..1, 0..d]).reshape([b, d])
    }

    /// The autoregressive decoder from the focal agents' interaction outputs
    /// `interaction` `[B, d]` (the initial `h` and `c` of every layer):
    /// `[B · M, P, 3]` predictions and `[B · M, P, 2]` waypoints, rows
    /// `b · M + mixture`.
    fn decode(
        &self,
        batch: &WimpBatch<'_>,
        interaction: Tensor<2>,
        drop: &mut Dropper,
        device: &Device,
    ) -> (Tensor<3>, Tensor<3>) {
        let (t_obs, d, m, ws) = (
            self.obs_steps,
            self.config.hidden,
            self.config.mixtures,
            self.config.waypoint_step,
        );
        let b = batch.scenes.len();
        let scale = 1.0 / self.config.input_unit_m;
        let mut state = LstmState {
            layers: (0..self.config.layers)
                .map(|_| (interaction.clone(), interaction.clone()))
                .collect(),
        };
        // Rows b · M + mixture.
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
        (Tensor::stack(preds, 1), Tensor::stack(waypoints, 1))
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
        let ewta = Ewta {
            batch: scenes.len(),
            mixtures: self.config.mixtures,
            pred_steps: self.pred_steps,
            waypoint_step: self.config.waypoint_step,
            k,
        };
        let future: Vec<f32> = scenes
            .iter()
            .flat_map(|s| s.future.iter().flatten().copied())
            .collect();
        let batch = WimpBatch::new(scenes);
        let out = self.forward(&batch, drop, device);
        ewta.loss(
            out.pred,
            out.waypoints,
            out.encoder_waypoints,
            &future,
            device,
        )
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
    ) -> Vec<ValidScore> {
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
                out.push(ValidScore {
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
