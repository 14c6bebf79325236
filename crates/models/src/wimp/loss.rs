//! WIMP's training loss with evolving winner-takes-k (EWTA, as the `wimp`
//! module doc states it): the `k` best mixtures' L1 and the probabilities'
//! cross-entropy, the decoder waypoints' L1, and the encoder waypoints' L1.

use burn::tensor::{Device, Tensor, activation};

use crate::tensor::{floats, ints, to_host};

/// Probabilities are clamped into `[ε, 1 − ε]` for the cross-entropy.
const PROB_EPS: f32 = 1e-6;

/// The sizes of a batch's loss and EWTA's `k`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Ewta {
    /// Scenes `B`.
    pub(super) batch: usize,
    /// Mixtures `M`.
    pub(super) mixtures: usize,
    /// Future steps `P`.
    pub(super) pred_steps: usize,
    /// Steps between a point and its waypoint.
    pub(super) waypoint_step: usize,
    /// Mixtures that take the loss (clamped into `1..=M`).
    pub(super) k: usize,
}

impl Ewta {
    /// The loss of the network's outputs for `B` scenes (`pred` `[B · M, P, 3]`,
    /// `waypoints` `[B · M, P, 2]`, `encoder_waypoints` `[B, W, 2]`) against
    /// their focal futures `future` (`[B · P · 2]`, WIMP frame).
    pub(super) fn loss(
        &self,
        pred: Tensor<3>,
        waypoints: Tensor<3>,
        encoder_waypoints: Tensor<3>,
        future: &[f32],
        device: &Device,
    ) -> Tensor<1> {
        let (b, m, p, ws) = (
            self.batch,
            self.mixtures,
            self.pred_steps,
            self.waypoint_step,
        );
        let k = self.k.clamp(1, m);
        let target = floats(future.to_vec(), [b, 1, p, 2], device);

        // Trajectories: the k best mixtures' L1, and the probabilities' BCE.
        let pred = pred.reshape([b, m, p, 3]);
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
            let wp = waypoints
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
        let enc = encoder_waypoints.slice([0..b, 0..n_wp, 0..2]);
        loss + (enc - floats(targets, [b, n_wp, 2], device)).abs().sum() / (b * n_wp) as f32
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
