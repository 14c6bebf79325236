//! HiVT's layers in burn: input embeddings, the gated graph-attention block
//! shared by the agent–agent, lane–actor and global layers, the temporal
//! transformer, and the multimodal Laplace decoder.
//!
//! Graph attention is per edge: a query from the destination node, keys and
//! values from the edge's source features, a softmax over each destination's
//! incoming edges ([`crate::tensor::segment_softmax`], stabilised by the
//! per-destination max), the weighted values summed into the destination with
//! `select_assign(.., Add)`, and HiVT's gated update
//! `m + σ(W_ih m + W_hh c) ⊙ (W_self c − m)`.

use burn::module::{Module, Param};
use burn::nn::attention::{MhaInput, MultiHeadAttention, MultiHeadAttentionConfig};
use burn::nn::{LayerNorm, Linear};
use burn::tensor::{Bool, Device, Distribution, IndexingUpdateOp, Int, Tensor, activation};

use crate::tensor::{Dropper, linear, norm, segment_softmax};

/// A learned token, drawn from N(0, 0.02²) as in HiVT.
pub fn token<const D: usize>(shape: [usize; D], device: &Device) -> Param<Tensor<D>> {
    Param::from_tensor(Tensor::random(
        shape,
        Distribution::Normal(0.0, 0.02),
        device,
    ))
}

/// HiVT's `SingleInputEmbedding`: Linear, LN, ReLU, Linear, LN, ReLU, Linear, LN.
#[derive(Module, Debug)]
pub struct SingleEmbedding {
    l1: Linear,
    n1: LayerNorm,
    l2: Linear,
    n2: LayerNorm,
    l3: Linear,
    n3: LayerNorm,
}

impl SingleEmbedding {
    /// `input → d`.
    pub fn new(input: usize, d: usize, device: &Device) -> Self {
        Self {
            l1: linear(input, d, device),
            n1: norm(d, device),
            l2: linear(d, d, device),
            n2: norm(d, device),
            l3: linear(d, d, device),
            n3: norm(d, device),
        }
    }

    /// `[n, input] → [n, d]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let x = activation::relu(self.n1.forward(self.l1.forward(x)));
        let x = activation::relu(self.n2.forward(self.l2.forward(x)));
        self.n3.forward(self.l3.forward(x))
    }
}

/// One input branch of [`MultiEmbedding`]: Linear, LN, ReLU, Linear.
#[derive(Module, Debug)]
struct Branch {
    l1: Linear,
    n1: LayerNorm,
    l2: Linear,
}

/// HiVT's `MultipleInputEmbedding`: one branch per continuous input, summed with
/// the categorical embeddings, then LN, ReLU, Linear, LN.
#[derive(Module, Debug)]
pub struct MultiEmbedding {
    branches: Vec<Branch>,
    n1: LayerNorm,
    l: Linear,
    n2: LayerNorm,
}

impl MultiEmbedding {
    /// One branch per input width in `inputs`, each to `d`.
    pub fn new(inputs: &[usize], d: usize, device: &Device) -> Self {
        Self {
            branches: inputs
                .iter()
                .map(|&i| Branch {
                    l1: linear(i, d, device),
                    n1: norm(d, device),
                    l2: linear(d, d, device),
                })
                .collect(),
            n1: norm(d, device),
            l: linear(d, d, device),
            n2: norm(d, device),
        }
    }

    /// Continuous inputs `[n, inputs[i]]` (in order), plus already-embedded
    /// categoricals `[n, d]` → `[n, d]`.
    pub fn forward(&self, inputs: Vec<Tensor<2>>, categorical: Option<Tensor<2>>) -> Tensor<2> {
        let mut sum: Option<Tensor<2>> = categorical;
        for (b, x) in self.branches.iter().zip(inputs) {
            let y =
                b.l2.forward(activation::relu(b.n1.forward(b.l1.forward(x))));
            sum = Some(match sum {
                Some(s) => s + y,
                None => y,
            });
        }
        let s = sum.expect("a MultiEmbedding has at least one input");
        self.n2
            .forward(self.l.forward(activation::relu(self.n1.forward(s))))
    }
}

/// The feed-forward block: Linear `d → 4d`, ReLU, dropout, Linear `4d → d`, dropout.
#[derive(Module, Debug)]
pub struct FeedForward {
    l1: Linear,
    l2: Linear,
}

impl FeedForward {
    /// For width `d`.
    pub fn new(d: usize, device: &Device) -> Self {
        Self {
            l1: linear(d, 4 * d, device),
            l2: linear(4 * d, d, device),
        }
    }

    /// `[.., d] → [.., d]`.
    pub fn forward<const D: usize>(&self, x: Tensor<D>, drop: &mut Dropper) -> Tensor<D> {
        let h = drop.apply(activation::relu(self.l1.forward(x)));
        drop.apply(self.l2.forward(h))
    }
}

/// Where the keys and values of a [`GraphAttention`] come from.
#[allow(clippy::large_enum_variant)] // built once per layer call, never stored
pub enum Keys {
    /// Per-edge source features `[E, d]` (agent–agent and lane–actor layers).
    Edges(Tensor<2>),
    /// Source nodes (the same node set as the queries), plus per-edge features
    /// `[E, d]` added to their keys and values (the global interactor).
    NodesAndEdges {
        /// `[E]` source node of each edge.
        src: Tensor<1, Int>,
        /// `[E, d]` edge features.
        edges: Tensor<2>,
    },
}

/// HiVT's attention block: pre-LN gated graph attention plus a pre-LN MLP,
/// both residual.
#[derive(Module, Debug)]
pub struct GraphAttention {
    q: Linear,
    k: Linear,
    v: Linear,
    self_: Linear,
    ih: Linear,
    hh: Linear,
    out: Linear,
    norm_x: LayerNorm,
    norm_ff: LayerNorm,
    ff: FeedForward,
    /// Edge key / value projections and the edge LN (global interactor only).
    edge: Option<EdgeKeys>,
    heads: usize,
}

/// Key and value projections of edge features.
#[derive(Module, Debug)]
pub struct EdgeKeys {
    k: Linear,
    v: Linear,
    norm: LayerNorm,
}

impl GraphAttention {
    /// Width `d`, `heads` heads; with edge keys for the global interactor.
    pub fn new(d: usize, heads: usize, edge_keys: bool, device: &Device) -> Self {
        Self {
            q: linear(d, d, device),
            k: linear(d, d, device),
            v: linear(d, d, device),
            self_: linear(d, d, device),
            ih: linear(d, d, device),
            hh: linear(d, d, device),
            out: linear(d, d, device),
            norm_x: norm(d, device),
            norm_ff: norm(d, device),
            ff: FeedForward::new(d, device),
            edge: edge_keys.then(|| EdgeKeys {
                k: linear(d, d, device),
                v: linear(d, d, device),
                norm: norm(d, device),
            }),
            heads,
        }
    }

    /// Updates the destination nodes `x` (`[n, d]`) from their incoming edges:
    /// the keys and `[E]` destination rows of `x`, or `None` where there is no edge.
    pub fn forward(
        &self,
        x: Tensor<2>,
        edges: Option<(Keys, Tensor<1, Int>)>,
        drop: &mut Dropper,
    ) -> Tensor<2> {
        let [n, d] = x.dims();
        let c = self.norm_x.forward(x.clone());
        let m = match edges {
            Some((keys, dst)) => self.aggregate(&c, keys, dst, drop),
            None => Tensor::<2>::zeros([n, d], &x.device()),
        };
        let gate = activation::sigmoid(self.ih.forward(m.clone()) + self.hh.forward(c.clone()));
        let updated = m.clone() + gate * (self.self_.forward(c) - m);
        let x = x + drop.apply(self.out.forward(updated));
        let f = self.ff.forward(self.norm_ff.forward(x.clone()), drop);
        x + f
    }
}

impl GraphAttention {
    /// The attention-weighted sum of the values into each destination, `[n, d]`.
    fn aggregate(
        &self,
        c: &Tensor<2>,
        keys: Keys,
        dst: Tensor<1, Int>,
        drop: &mut Dropper,
    ) -> Tensor<2> {
        let [n, d] = c.dims();
        let (key, value) = match keys {
            Keys::Edges(e) => (self.k.forward(e.clone()), self.v.forward(e)),
            Keys::NodesAndEdges { src, edges } => {
                let ek = self
                    .edge
                    .as_ref()
                    .expect("the global interactor's block has edge keys");
                let e = ek.norm.forward(edges);
                (
                    self.k.forward(c.clone()).select(0, src.clone()) + ek.k.forward(e.clone()),
                    self.v.forward(c.clone()).select(0, src) + ek.v.forward(e),
                )
            }
        };
        let [edges, _] = key.dims();
        let h = self.heads;
        let dh = d / h;
        let query = self.q.forward(c.clone()).select(0, dst.clone());
        let scores = (query * key)
            .reshape([edges, h, dh])
            .sum_dim(2)
            .reshape([edges, h])
            / (dh as f64).sqrt();
        let alpha = drop.apply(segment_softmax(scores, dst.clone(), n));
        let messages =
            (value.reshape([edges, h, dh]) * alpha.reshape([edges, h, 1])).reshape([edges, d]);
        Tensor::<2>::zeros([n, d], &c.device()).select_assign(
            0,
            dst,
            messages,
            IndexingUpdateOp::Add,
        )
    }
}

/// One pre-LN transformer layer (PyTorch's `TransformerEncoderLayer` with
/// `norm_first`, ReLU, feed-forward 4d), dropout from a [`Dropper`].
#[derive(Module, Debug)]
pub struct TemporalLayer {
    norm1: LayerNorm,
    attention: MultiHeadAttention,
    norm2: LayerNorm,
    ff: FeedForward,
}

impl TemporalLayer {
    /// Width `d`, `heads` heads.
    pub fn new(d: usize, heads: usize, device: &Device) -> Self {
        Self {
            norm1: norm(d, device),
            attention: MultiHeadAttentionConfig::new(d, heads)
                .with_dropout(0.0)
                .init(device),
            norm2: norm(d, device),
            ff: FeedForward::new(d, device),
        }
    }

    /// `[n, s, d]` with the attention mask `[n, s, s]` (true = masked).
    pub fn forward(&self, x: Tensor<3>, mask: Tensor<3, Bool>, drop: &mut Dropper) -> Tensor<3> {
        let a = self
            .attention
            .forward(MhaInput::self_attn(self.norm1.forward(x.clone())).mask_attn(mask))
            .context;
        let x = x + drop.apply(a);
        let f = self.ff.forward(self.norm2.forward(x.clone()), drop);
        x + f
    }
}
