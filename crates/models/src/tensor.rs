//! Helpers every burn model here shares: host data to tensors and back, burn's
//! linear and LayerNorm with default initialisation, seeded dropout, and the
//! softmax over a graph's incoming edges.

use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::{Bool, Device, IndexingUpdateOp, Int, Tensor, TensorData};
use common::SplitMix64;

/// Dropout from our own seeded generator, so a training run is deterministic
/// even when other runs share burn's global generator; `None` at inference.
pub struct Dropper {
    rng: Option<SplitMix64>,
    p: f64,
}

impl Dropper {
    /// Training dropout with probability `p`, seeded.
    pub fn train(p: f64, seed: u64) -> Self {
        Self {
            rng: (p > 0.0).then(|| SplitMix64::new(seed)),
            p,
        }
    }

    /// No dropout.
    pub fn off() -> Self {
        Self { rng: None, p: 0.0 }
    }

    /// Zeroes each element with probability `p` and scales the rest by `1 / (1 − p)`.
    pub fn apply<const D: usize>(&mut self, x: Tensor<D>) -> Tensor<D> {
        let Some(rng) = self.rng.as_mut() else {
            return x;
        };
        let shape = x.dims();
        let n: usize = shape.iter().product();
        let keep = 1.0 - self.p;
        let scale = (1.0 / keep) as f32;
        let mask: Vec<f32> = (0..n)
            .map(|_| if rng.unit() < keep { scale } else { 0.0 })
            .collect();
        let device = x.device();
        x * Tensor::<D>::from_data(TensorData::new(mask, shape), &device)
    }
}

/// An f32 tensor from host data.
pub fn floats<const D: usize>(values: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// A tensor's values on the host (row-major).
pub fn to_host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap_or_default()
}

/// An index tensor from host data.
pub fn ints(values: &[u32], device: &Device) -> Tensor<1, Int> {
    let v: Vec<i64> = values.iter().map(|&x| i64::from(x)).collect();
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

/// A boolean tensor from host data.
pub fn bools<const D: usize>(
    values: Vec<bool>,
    shape: [usize; D],
    device: &Device,
) -> Tensor<D, Bool> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

/// A linear layer `i → o` (burn's default initialisation).
pub fn linear(i: usize, o: usize, device: &Device) -> Linear {
    LinearConfig::new(i, o).init(device)
}

/// A LayerNorm over `d` features.
pub fn norm(d: usize, device: &Device) -> LayerNorm {
    LayerNormConfig::new(d).init(device)
}

/// Softmax of `scores` (`[E, H]`) over the edges of each destination in `dst`,
/// among `nodes` destinations.
pub fn segment_softmax(scores: Tensor<2>, dst: Tensor<1, Int>, nodes: usize) -> Tensor<2> {
    let [_, heads] = scores.dims();
    let device = scores.device();
    let max = Tensor::<2>::full([nodes, heads], -1e30, &device).select_assign(
        0,
        dst.clone(),
        scores.clone().detach(),
        IndexingUpdateOp::Max,
    );
    let e = (scores - max.select(0, dst.clone())).exp();
    let sum = Tensor::<2>::zeros([nodes, heads], &device).select_assign(
        0,
        dst.clone(),
        e.clone(),
        IndexingUpdateOp::Add,
    );
    e / (sum.select(0, dst) + 1e-16)
}
