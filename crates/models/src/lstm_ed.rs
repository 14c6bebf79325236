//! LSTM ED+map (argoverse-forecasting's `lstm_train_test.py` baseline): embedding
//! 2 → 8 with ReLU, LSTM encoder 8 → 16 over the observed steps; the decoder
//! embeds its last position (2 → 8, ReLU), advances an LSTM 8 → 16 seeded with the
//! encoder state, and a linear head (16 → 2) predicts the next position as a
//! displacement from the last one. Inputs are divided by [`POSITION_SCALE_M`].

use burn::module::Module;
use burn::nn::{Linear, LinearConfig, Lstm, LstmConfig};
use burn::tensor::{Device, Tensor, activation};
use serde::{Deserialize, Serialize};

/// Positions are divided by this before entering the network, metres.
pub const POSITION_SCALE_M: f32 = 10.0;

/// Sizes of the network (defaults: the Argoverse baseline).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LstmEdConfig {
    /// Embedding size.
    pub embedding: usize,
    /// LSTM hidden size.
    pub hidden: usize,
    /// Steps to predict.
    pub pred_steps: usize,
}

impl Default for LstmEdConfig {
    fn default() -> Self {
        Self {
            embedding: 8,
            hidden: 16,
            pred_steps: 30,
        }
    }
}

/// The network.
#[derive(Module, Debug)]
pub struct LstmEd {
    encoder_embedding: Linear,
    encoder: Lstm,
    decoder_embedding: Linear,
    decoder: Lstm,
    head: Linear,
    pred_steps: usize,
}

impl LstmEdConfig {
    /// Initialises the network on `device` (seed the device first for reproducible weights).
    pub fn init(&self, device: &Device) -> LstmEd {
        LstmEd {
            encoder_embedding: LinearConfig::new(2, self.embedding).init(device),
            encoder: LstmConfig::new(self.embedding, self.hidden, true).init(device),
            decoder_embedding: LinearConfig::new(2, self.embedding).init(device),
            decoder: LstmConfig::new(self.embedding, self.hidden, true).init(device),
            head: LinearConfig::new(self.hidden, 2).init(device),
            pred_steps: self.pred_steps,
        }
    }
}

impl LstmEd {
    /// The same network predicting `pred_steps` steps.
    pub fn with_pred_steps(mut self, pred_steps: usize) -> Self {
        self.pred_steps = pred_steps;
        self
    }

    /// Predicts the future from the history.
    ///
    /// `history`: `[batch, obs, 2]` in the sample frame, metres. Returns
    /// `[batch, pred_steps, 2]`, metres.
    pub fn forward(&self, history: Tensor<3>) -> Tensor<3> {
        let [batch, obs, _] = history.dims();
        let x = history / POSITION_SCALE_M;
        let embedded = activation::relu(self.encoder_embedding.forward(x.clone()));
        let (_, mut state) = self.encoder.forward(embedded, None);
        let mut last = x.slice([0..batch, obs - 1..obs, 0..2]);
        let mut steps = Vec::with_capacity(self.pred_steps);
        for _ in 0..self.pred_steps {
            let e = activation::relu(self.decoder_embedding.forward(last.clone()));
            let (out, next) = self.decoder.forward(e, Some(state));
            state = next;
            last = last + self.head.forward(out);
            steps.push(last.clone());
        }
        Tensor::cat(steps, 1) * POSITION_SCALE_M
    }
}
