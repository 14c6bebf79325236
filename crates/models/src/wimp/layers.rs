//! WIMP's layers in burn: a stacked LSTM stepped one time step at a time, the
//! graph attention layer (`GAT.py`), and the centerline attention of the
//! encoder and decoder.

use burn::module::{Module, Param};
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::{Linear, PaddingConfig1d};
use burn::tensor::{Bool, Device, Distribution, IndexingUpdateOp, Int, Tensor, activation};

use crate::tensor::{Dropper, linear, segment_softmax};

/// The windows of WIMP's point convolutions, and of the decoder's input
/// windows over its last 1, 3 and 5 points.
pub const KERNELS: [usize; 3] = [1, 3, 5];
/// The largest kernel: observed steps needed at least.
pub const MAX_KERNEL: usize = 5;

/// One LSTM layer with PyTorch's parameters (`W_ih`, `W_hh`, both biases; gates
/// i, f, g, o), stepped once per call.
#[derive(Module, Debug)]
pub struct LstmCell {
    input: Linear,
    hidden: Linear,
    width: usize,
}

impl LstmCell {
    /// A layer `input → width`.
    pub fn new(input: usize, width: usize, device: &Device) -> Self {
        Self {
            input: linear(input, 4 * width, device),
            hidden: linear(width, 4 * width, device),
            width,
        }
    }

    /// One step: `x` `[N, input]`, state `(h, c)` `[N, width]` each → new state.
    pub fn step(&self, x: Tensor<2>, h: Tensor<2>, c: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let [n, _] = x.dims();
        let w = self.width;
        let gates = self.input.forward(x) + self.hidden.forward(h);
        let sig = activation::sigmoid(gates.clone());
        let i = sig.clone().slice([0..n, 0..w]);
        let f = sig.clone().slice([0..n, w..2 * w]);
        let o = sig.slice([0..n, 3 * w..4 * w]);
        let g = gates.slice([0..n, 2 * w..3 * w]).tanh();
        let c = f * c + i * g;
        let h = o * c.clone().tanh();
        (h, c)
    }
}

/// The state of a stacked LSTM: `(h, c)` per layer, `[N, width]` each.
#[derive(Clone, Debug)]
pub struct LstmState {
    /// Per layer, bottom first.
    pub layers: Vec<(Tensor<2>, Tensor<2>)>,
}

impl LstmState {
    /// Every layer's `h` side by side, `[N, layers · width]` (WIMP's
    /// `hidden[0].transpose(0, 1).view(N, -1)`, the key generators' input).
    pub fn hidden_cat(&self) -> Tensor<2> {
        if self.layers.len() == 1 {
            return self.layers[0].0.clone();
        }
        Tensor::cat(self.layers.iter().map(|(h, _)| h.clone()).collect(), 1)
    }
}

/// `nn.LSTM(num_layers = L, dropout = p)`, one step per call: dropout on the
/// outputs of every layer but the last, in training.
#[derive(Module, Debug)]
pub struct StackedLstm {
    layers: Vec<LstmCell>,
}

impl StackedLstm {
    /// `layers` layers, the first `input → width`, the others `width → width`.
    pub fn new(input: usize, width: usize, layers: usize, device: &Device) -> Self {
        Self {
            layers: (0..layers)
                .map(|l| LstmCell::new(if l == 0 { input } else { width }, width, device))
                .collect(),
        }
    }

    /// One step: `x` `[N, input]` → the top layer's output `[N, width]` and
    /// the new state.
    pub fn step(
        &self,
        x: Tensor<2>,
        state: &LstmState,
        drop: &mut Dropper,
    ) -> (Tensor<2>, LstmState) {
        let mut input = x;
        let mut next = Vec::with_capacity(self.layers.len());
        for (l, (cell, (h, c))) in self.layers.iter().zip(&state.layers).enumerate() {
            let (h, c) = cell.step(input, h.clone(), c.clone());
            input = if l + 1 < self.layers.len() {
                drop.apply(h.clone())
            } else {
                h.clone()
            };
            next.push((h, c));
        }
        (input, LstmState { layers: next })
    }
}

/// WIMP's `GraphAttentionLayer`: per head `W`, `a₁`, `a₂`; scores
/// `LeakyReLU₀.₂(a₁(W hᵢ) + a₂(W hⱼ))` softmaxed over the agents `j` of the
/// scene (self included), dropout on the weights, `h ← tanh(h + mean over heads
/// of Σⱼ αᵢⱼ W hⱼ)`, `iterations` times.
#[derive(Module, Debug)]
pub struct Gat {
    /// All heads' `W` as one `d → heads · d` linear.
    w: Linear,
    a1: Param<Tensor<2>>,
    a1_bias: Param<Tensor<1>>,
    a2: Param<Tensor<2>>,
    a2_bias: Param<Tensor<1>>,
    heads: usize,
    iterations: usize,
}

impl Gat {
    /// A layer over `d` features.
    pub fn new(d: usize, heads: usize, iterations: usize, device: &Device) -> Self {
        // PyTorch's Linear(d, 1) initialisation: U(±1/√d).
        let bound = 1.0 / (d as f64).sqrt();
        let uniform = |shape: [usize; 2]| {
            Param::from_tensor(Tensor::random(
                shape,
                Distribution::Uniform(-bound, bound),
                device,
            ))
        };
        let bias = || {
            Param::from_tensor(Tensor::random(
                [heads],
                Distribution::Uniform(-bound, bound),
                device,
            ))
        };
        Self {
            w: linear(d, heads * d, device),
            a1: uniform([heads, d]),
            a1_bias: bias(),
            a2: uniform([heads, d]),
            a2_bias: bias(),
            heads,
            iterations,
        }
    }

    /// `h` `[B, A, d]`, `adjacency` `[B, A, A]` (true = connected) → `[B, A, d]`.
    pub fn forward(
        &self,
        h: Tensor<3>,
        adjacency: Tensor<3, Bool>,
        drop: &mut Dropper,
    ) -> Tensor<3> {
        let [b, a, d] = h.dims();
        let heads = self.heads;
        let blocked = adjacency.bool_not().reshape([b, 1, a, a]);
        let mut cur = h;
        for _ in 0..self.iterations {
            // [B, heads, A, d]
            let wh = self
                .w
                .forward(cur.clone())
                .reshape([b, a, heads, d])
                .swap_dims(1, 2);
            let score = |p: &Param<Tensor<2>>, bias: &Param<Tensor<1>>| {
                (wh.clone() * p.val().reshape([1, heads, 1, d])).sum_dim(3)
                    + bias.val().reshape([1, heads, 1, 1])
            };
            // e[b, k, i, j] = a₁(W hᵢ) + a₂(W hⱼ)
            let e = score(&self.a1, &self.a1_bias) + score(&self.a2, &self.a2_bias).swap_dims(2, 3);
            let e = activation::leaky_relu(e, 0.2).mask_fill(blocked.clone(), -1e9);
            let alpha = drop.apply(activation::softmax(e, 3));
            let messages = alpha.matmul(wh).mean_dim(1).reshape([b, a, d]);
            cur = (cur + messages).tanh();
        }
        cur
    }
}

/// WIMP's centerline features: Conv1d with kernels 1, 3 and 5 (padded to keep
/// the length) over the points, concatenated, a 1-wide Conv1d and the
/// non-linearity.
#[derive(Module, Debug)]
pub struct PointConvs {
    convs: Vec<Conv1d>,
    /// The 1-wide Conv1d, as the linear it equals (the same parameters).
    combine: Linear,
}

impl PointConvs {
    /// Over `input` channels to `d` features.
    pub fn new(input: usize, d: usize, device: &Device) -> Self {
        Self {
            convs: KERNELS
                .into_iter()
                .map(|k| {
                    let pad = (k - 1) / 2;
                    Conv1dConfig::new(input, d, k)
                        .with_padding(PaddingConfig1d::Explicit(pad, pad))
                        .init(device)
                })
                .collect(),
            combine: linear(3 * d, d, device),
        }
    }

    /// `x` `[N, input, L]` → `[N, L, d]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let feats = Tensor::cat(self.convs.iter().map(|c| c.forward(x.clone())).collect(), 1);
        activation::relu(self.combine.forward(feats.swap_dims(1, 2)))
    }
}

/// WIMP's attention over centerline windows: the gather table `[P, 2d]` of
/// query and value features (query first), the windows as flat `(point,
/// row)` pairs (every row at least one), each row's key `[R, d]` → the attended
/// values `[R, d]`, `softmax(LeakyReLU(q · k))` over each row's window.
/// Ragged: no row pays for the longest window.
pub fn window_attention(
    table: &Tensor<2>,
    points: Tensor<1, Int>,
    rows: Tensor<1, Int>,
    key: Tensor<2>,
) -> Tensor<2> {
    let [r, d] = key.dims();
    let e = points.dims()[0];
    let qv = table.clone().select(0, points);
    let q = qv.clone().slice([0..e, 0..d]);
    let v = qv.slice([0..e, d..2 * d]);
    let score = activation::leaky_relu((q * key.select(0, rows.clone())).sum_dim(1), 0.01);
    let alpha = segment_softmax(score, rows.clone(), r);
    Tensor::zeros([r, d], &v.device()).select_assign(0, rows, v * alpha, IndexingUpdateOp::Add)
}
