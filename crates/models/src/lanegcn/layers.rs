//! LaneGCN's layers in burn (uber-research/LaneGCN `layers.py` and `lanegcn.py`),
//! with GroupNorm(1) throughout: on `[N, C]` it is LayerNorm(C), on the 1-D CNN's
//! `[N, C, T]` burn's `GroupNorm` with one group.

use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, LayerNorm, Linear, LinearConfig, PaddingConfig1d};
use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData, activation};

use crate::tensor::norm;

/// A linear layer without bias (LaneGCN's `nn.Linear(.., bias=False)`).
fn bare(i: usize, o: usize, device: &Device) -> Linear {
    LinearConfig::new(i, o).with_bias(false).init(device)
}

/// LaneGCN's `Linear`: linear without bias, GroupNorm(1), then ReLU if `act`.
#[derive(Module, Debug)]
pub struct Lin {
    linear: Linear,
    norm: LayerNorm,
    act: bool,
}

impl Lin {
    /// `i → o`.
    pub fn new(i: usize, o: usize, act: bool, device: &Device) -> Self {
        Self {
            linear: bare(i, o, device),
            norm: norm(o, device),
            act,
        }
    }

    /// `[n, i] → [n, o]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let y = self.norm.forward(self.linear.forward(x));
        if self.act { activation::relu(y) } else { y }
    }
}

/// LaneGCN's `Conv1d`: convolution without bias (padding `(k − 1) / 2`),
/// GroupNorm(1), then ReLU if `act`.
#[derive(Module, Debug)]
pub struct Conv {
    conv: Conv1d,
    norm: GroupNorm,
    act: bool,
}

impl Conv {
    /// `i → o` channels, kernel `k`, stride `stride`.
    pub fn new(i: usize, o: usize, k: usize, stride: usize, act: bool, device: &Device) -> Self {
        let pad = (k - 1) / 2;
        Self {
            conv: Conv1dConfig::new(i, o, k)
                .with_stride(stride)
                .with_padding(PaddingConfig1d::Explicit(pad, pad))
                .with_bias(false)
                .init(device),
            norm: GroupNormConfig::new(1, o).init(device),
            act,
        }
    }

    /// `[n, i, t] → [n, o, ⌈t / stride⌉]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let y = self.norm.forward(self.conv.forward(x));
        if self.act { activation::relu(y) } else { y }
    }
}

/// LaneGCN's `Res1d`: conv–GN–ReLU–conv–GN, plus the input (through a 1×1 conv
/// and GN where the stride or width changes), then ReLU.
#[derive(Module, Debug)]
pub struct Res1d {
    conv1: Conv,
    conv2: Conv,
    downsample: Option<Conv>,
}

impl Res1d {
    /// `i → o` channels with stride `stride` (kernel 3).
    pub fn new(i: usize, o: usize, stride: usize, device: &Device) -> Self {
        Self {
            conv1: Conv::new(i, o, 3, stride, true, device),
            conv2: Conv::new(o, o, 3, 1, false, device),
            downsample: (stride != 1 || i != o).then(|| Conv::new(i, o, 1, stride, false, device)),
        }
    }

    /// `[n, i, t] → [n, o, ⌈t / stride⌉]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let out = self.conv2.forward(self.conv1.forward(x.clone()));
        let skip = match &self.downsample {
            Some(d) => d.forward(x),
            None => x,
        };
        activation::relu(out + skip)
    }
}

/// The `[t_in, t_out]` matrix of 1-D linear interpolation with
/// `align_corners = false` (PyTorch's `F.interpolate(mode="linear")`): a
/// `[n, c, t_in]` tensor times it is the upsampled `[n, c, t_out]`.
pub fn interpolation_matrix(t_in: usize, t_out: usize) -> Vec<f32> {
    let mut w = vec![0.0f32; t_in * t_out];
    let scale = t_in as f64 / t_out as f64;
    for i in 0..t_out {
        let src = ((i as f64 + 0.5) * scale - 0.5).max(0.0);
        let i0 = (src.floor() as usize).min(t_in - 1);
        let i1 = (i0 + 1).min(t_in - 1);
        let l1 = src - i0 as f64;
        w[i0 * t_out + i] += (1.0 - l1) as f32;
        w[i1 * t_out + i] += l1 as f32;
    }
    w
}

/// LaneGCN's ActorNet: groups of [`Res1d`] blocks (the first of each group
/// strided by 2 after the first group), a feature pyramid (lateral convs, linear
/// upsampling, sums), a last [`Res1d`] and the features of the last step.
#[derive(Module, Debug)]
pub struct ActorNet {
    groups: Vec<Vec<Res1d>>,
    lateral: Vec<Conv>,
    output: Res1d,
    /// Steps at each pyramid level (the input's first).
    lengths: Vec<usize>,
}

impl ActorNet {
    /// 3 input channels over `steps`, group widths `widths`, `blocks` per
    /// group, output width `n`.
    pub fn new(steps: usize, widths: &[usize], blocks: usize, n: usize, device: &Device) -> Self {
        let mut groups = Vec::new();
        let mut lengths = Vec::new();
        let (mut cin, mut len) = (3, steps);
        for (i, &w) in widths.iter().enumerate() {
            let stride = if i == 0 { 1 } else { 2 };
            len = len.div_ceil(stride);
            lengths.push(len);
            let mut group = vec![Res1d::new(cin, w, stride, device)];
            group.extend((1..blocks).map(|_| Res1d::new(w, w, 1, device)));
            groups.push(group);
            cin = w;
        }
        Self {
            groups,
            lateral: widths
                .iter()
                .map(|&w| Conv::new(w, n, 3, 1, false, device))
                .collect(),
            output: Res1d::new(n, n, 1, device),
            lengths,
        }
    }

    /// `[N, 3, T] → [N, n]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        let mut outputs = Vec::with_capacity(self.groups.len());
        let mut x = x;
        for group in &self.groups {
            for block in group {
                x = block.forward(x);
            }
            outputs.push(x.clone());
        }
        let last = outputs.len() - 1;
        let mut out = self.lateral[last].forward(outputs[last].clone());
        for i in (0..last).rev() {
            let (t_in, t_out) = (self.lengths[i + 1], self.lengths[i]);
            let device = out.device();
            let w = Tensor::<2>::from_data(
                TensorData::new(interpolation_matrix(t_in, t_out), [t_in, t_out]),
                &device,
            );
            out = out.matmul(w.unsqueeze::<3>()) + self.lateral[i].forward(outputs[i].clone());
        }
        let out = self.output.forward(out);
        let [n, c, t] = out.dims();
        out.slice([0..n, 0..c, t - 1..t]).reshape([n, c])
    }
}

/// The lane graph's edge types on the device, in MapNet's weight order, with the
/// flat row of each edge's source in `[M · E, n]` (node · E + type), all types
/// in one list.
pub struct LaneEdges {
    /// Edge types `E`.
    pub types: usize,
    /// Receiving node of every edge (all types).
    pub dst: Option<Tensor<1, Int>>,
    /// Row `src · E + type` of every edge.
    pub src_row: Option<Tensor<1, Int>>,
}

/// One fusion iteration of MapNet / M2M:
/// `relu(ctr2(relu(GN(W f + Σ_k index_add(u_k, W_k f[v_k])))) + res)`. The
/// centre weight and every edge type's weight are one linear layer
/// `n → (1 + E) · n` (no bias): the same parameters as the reference's separate
/// layers, and one matrix product instead of `1 + E`.
#[derive(Module, Debug)]
pub struct Fuse {
    weights: Linear,
    norm: LayerNorm,
    ctr2: Lin,
    types: usize,
}

impl Fuse {
    /// Width `n`, `types` edge types.
    pub fn new(n: usize, types: usize, device: &Device) -> Self {
        Self {
            weights: bare(n, (1 + types) * n, device),
            norm: norm(n, device),
            ctr2: Lin::new(n, n, false, device),
            types,
        }
    }

    /// `[M, n] → [M, n]`; `res` is the residual input.
    pub fn forward(&self, feat: Tensor<2>, res: Tensor<2>, edges: &LaneEdges) -> Tensor<2> {
        let [m, n] = feat.dims();
        let all = self.weights.forward(feat).reshape([m, 1 + self.types, n]);
        let centre = all.clone().slice([0..m, 0..1, 0..n]).reshape([m, n]);
        let messages = all
            .slice([0..m, 1..1 + self.types, 0..n])
            .reshape([m * self.types, n]);
        let temp = match (&edges.dst, &edges.src_row) {
            (Some(dst), Some(src)) => centre.select_assign(
                0,
                dst.clone(),
                messages.select(0, src.clone()),
                IndexingUpdateOp::Add,
            ),
            _ => centre,
        };
        let feat = activation::relu(self.norm.forward(temp));
        activation::relu(self.ctr2.forward(feat) + res)
    }
}

/// LaneGCN's `Att`: each receiving row sums `ctx(dist(Δp), query(x_dst), y_src)`
/// over its pairs, added to `agt(x)`, then GN, ReLU, a linear + GN, the residual
/// and ReLU (a summed message, not a softmax attention).
#[derive(Module, Debug)]
pub struct Att {
    dist1: Linear,
    dist2: Lin,
    query: Lin,
    ctx1: Lin,
    ctx2: Linear,
    agt: Linear,
    norm: LayerNorm,
    linear: Lin,
}

/// Pairs for an [`Att`] block on the device, with the relative position of each.
pub struct AttPairs {
    /// Receiving rows.
    pub dst: Tensor<1, Int>,
    /// Context rows.
    pub src: Tensor<1, Int>,
    /// `[pairs, 2]` receiver position − context position, metres.
    pub delta: Tensor<2>,
}

impl Att {
    /// Receivers of width `n_agt`, context of width `n_ctx`.
    pub fn new(n_agt: usize, n_ctx: usize, device: &Device) -> Self {
        Self {
            dist1: LinearConfig::new(2, n_ctx).init(device),
            dist2: Lin::new(n_ctx, n_ctx, true, device),
            query: Lin::new(n_agt, n_ctx, true, device),
            ctx1: Lin::new(3 * n_ctx, n_agt, true, device),
            ctx2: bare(n_agt, n_agt, device),
            agt: bare(n_agt, n_agt, device),
            norm: norm(n_agt, device),
            linear: Lin::new(n_agt, n_agt, false, device),
        }
    }

    /// `agts [n, n_agt]` read `ctx [m, n_ctx]` over `pairs`.
    pub fn forward(&self, agts: Tensor<2>, ctx: Tensor<2>, pairs: Option<&AttPairs>) -> Tensor<2> {
        let res = agts.clone();
        let x = self.agt.forward(agts.clone());
        let x = match pairs {
            Some(p) => {
                let dist = self
                    .dist2
                    .forward(activation::relu(self.dist1.forward(p.delta.clone())));
                let query = self.query.forward(agts.select(0, p.dst.clone()));
                let context = ctx.select(0, p.src.clone());
                let msg = self.ctx2.forward(
                    self.ctx1
                        .forward(Tensor::cat(vec![dist, query, context], 1)),
                );
                x.select_assign(0, p.dst.clone(), msg, IndexingUpdateOp::Add)
            }
            None => x,
        };
        // The reference skips this norm when the whole batch has no pair, which
        // makes a sample's prediction depend on its batch mates; we always apply it.
        let x = activation::relu(self.norm.forward(x));
        activation::relu(self.linear.forward(x) + res)
    }
}

/// LaneGCN's `LinearRes`: linear–GN–ReLU–linear–GN, plus the input, ReLU.
#[derive(Module, Debug)]
pub struct LinearRes {
    linear1: Linear,
    norm1: LayerNorm,
    linear2: Linear,
    norm2: LayerNorm,
}

impl LinearRes {
    /// Width `n` in and out.
    pub fn new(n: usize, device: &Device) -> Self {
        Self {
            linear1: bare(n, n, device),
            norm1: norm(n, device),
            linear2: bare(n, n, device),
            norm2: norm(n, device),
        }
    }

    /// `[r, n] → [r, n]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let out = activation::relu(self.norm1.forward(self.linear1.forward(x.clone())));
        let out = self.norm2.forward(self.linear2.forward(out));
        activation::relu(out + x)
    }
}

/// LaneGCN's `AttDest`: each mode's features from the actor's features and the
/// offset from the actor to the mode's endpoint.
#[derive(Module, Debug)]
pub struct AttDest {
    dist1: Linear,
    dist2: Lin,
    agt: Lin,
}

impl AttDest {
    /// Width `n`.
    pub fn new(n: usize, device: &Device) -> Self {
        Self {
            dist1: LinearConfig::new(2, n).init(device),
            dist2: Lin::new(n, n, true, device),
            agt: Lin::new(2 * n, n, true, device),
        }
    }

    /// `actors [N, n]`, `delta [N, K, 2]` (actor − endpoint) → `[N · K, n]`.
    pub fn forward(&self, actors: Tensor<2>, delta: Tensor<3>) -> Tensor<2> {
        let [n_actors, k, _] = delta.dims();
        let [_, n] = actors.dims();
        let dist = self.dist2.forward(activation::relu(
            self.dist1.forward(delta.reshape([n_actors * k, 2])),
        ));
        let agts = actors
            .unsqueeze_dim::<3>(1)
            .expand([n_actors, k, n])
            .reshape([n_actors * k, n]);
        self.agt.forward(Tensor::cat(vec![dist, agts], 1))
    }
}
