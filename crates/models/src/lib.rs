//! Baseline predictors and their training loop — the only crate that knows burn.
//!
//! * [`nn::NearestNeighbours`]: NN+map. No training: an exact, vectorised search
//!   over the training set's focal histories in the sample frame; the prediction is
//!   the futures of the nearest training samples.
//! * [`lstm_ed::LstmEd`]: LSTM ED+map, the Argoverse baseline: a linear embedding
//!   (2 → 8) and an LSTM encoder (hidden 16) over the observed steps, an LSTM
//!   decoder (hidden 16) rolling out the future one step at a time from its own
//!   predictions, trained with MSE. Deterministic: one trajectory per reference
//!   path, so K modes come from the top-K ranked paths (Frenét frames).
//! * [`train`]: Adam/AdamW, exponential learning-rate decay, gradient-norm
//!   clipping, per-epoch validation, best checkpoint kept, atomic checkpoints,
//!   resume, `config.json` + `metrics.jsonl` in the run directory.
//!
//! Backend: burn's `flex` CPU backend by default; `wgpu` and `cuda` are opt-in
//! cargo features that CI does not build.

pub mod data;
pub mod lstm_ed;
pub mod nn;
pub mod train;

/// Why training or prediction failed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("{message} ({})", path.display())]
    Io {
        /// What went wrong.
        message: String,
        /// The file.
        path: std::path::PathBuf,
    },
    /// The data cannot be used (empty set, inconsistent shapes).
    #[error("{0}")]
    Data(String),
    /// Normalization or denormalization failed.
    #[error(transparent)]
    Prep(#[from] prep::PrepError),
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub(crate) fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<(), ModelError> {
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let err = |e: std::io::Error, p: &std::path::Path| ModelError::Io {
        message: e.to_string(),
        path: p.to_path_buf(),
    };
    std::fs::write(&tmp, bytes).map_err(|e| err(e, &tmp))?;
    std::fs::rename(&tmp, path).map_err(|e| err(e, path))
}
