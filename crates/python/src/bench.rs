//! The metrics and the benchmark: `metrics` (one forecast), `load_benchmark`
//! (a shift benchmark folder) and `evaluate` (a split's predictions, scored
//! as `frenetshift evaluate` does).

use std::path::PathBuf;

use frenet::Point2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{FloatArray, from_json, points_of, to_json, value_error, values_of};

/// Argoverse metrics of one forecast (the code `frenetshift` scores with):
/// `modes` `[K', T, 2]` city frame, optional `probabilities` `[K']`,
/// `ground_truth` `[T, 2]`. Returns a dict: `min_ade`, `min_fde`, `miss`,
/// `brier_min_fde` (None without probabilities) and `best_mode`.
#[pyfunction]
#[pyo3(signature = (modes, probabilities, ground_truth, k=6))]
pub(crate) fn metrics<'py>(
    py: Python<'py>,
    modes: FloatArray<'py>,
    probabilities: Option<FloatArray<'py>>,
    ground_truth: FloatArray<'py>,
    k: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let view = modes.as_array();
    let shape = view.shape().to_vec();
    let [n, t, 2] = shape.as_slice() else {
        return Err(value_error(format!(
            "modes must have shape [K, T, 2], got {shape:?}"
        )));
    };
    let modes: Vec<Vec<Point2>> = (0..*n)
        .map(|j| {
            (0..*t)
                .map(|i| Point2::new(view[[j, i, 0]], view[[j, i, 1]]))
                .collect()
        })
        .collect();
    let probabilities = probabilities
        .map(|p| values_of(&p.as_array(), "probabilities"))
        .transpose()?;
    let gt = points_of(&ground_truth.as_array(), "ground_truth")?;
    let m = eval::evaluate(
        &eval::Forecast {
            modes: &modes,
            probabilities: probabilities.as_deref(),
        },
        &gt,
        k,
    )
    .map_err(value_error)?;
    let d = PyDict::new(py);
    d.set_item("min_ade", m.min_ade)?;
    d.set_item("min_fde", m.min_fde)?;
    d.set_item("miss", m.miss)?;
    d.set_item("brier_min_fde", m.brier_min_fde)?;
    d.set_item("best_mode", m.best_mode)?;
    Ok(d)
}

fn subset_of(split: &str) -> PyResult<shift::Subset> {
    Ok(match split {
        "train" => shift::Subset::Train,
        "val" | "val_select" => shift::Subset::Val,
        "val_report" => shift::Subset::ValReport,
        "test" => shift::Subset::Test,
        other => {
            return Err(value_error(format!(
                "unknown split '{other}' (train, val, val_report, test)"
            )));
        }
    })
}

/// Opens a shift benchmark folder: a dict with `manifest` (the whole
/// `manifest.json`), `splits` (split name → scenario ids, manifest order),
/// `files` (id → scenario file) and `domains` (id → domain).
#[pyfunction]
pub(crate) fn load_benchmark<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let (manifest, fingerprint) = shift::bench::open_manifest(&dir).map_err(value_error)?;
    shift::inputs::verify(&manifest, &dir.join("manifest.json")).map_err(value_error)?;
    let out = PyDict::new(py);
    out.set_item("dir", dir.display().to_string())?;
    out.set_item("fingerprint", fingerprint)?;
    let text = serde_json::to_string(&manifest).map_err(value_error)?;
    out.set_item("manifest", from_json(py, &text)?)?;
    let splits = PyDict::new(py);
    for subset in [
        shift::Subset::Train,
        shift::Subset::Val,
        shift::Subset::ValReport,
        shift::Subset::Test,
    ] {
        let ids: Vec<&str> = shift::bench::entries(&manifest, &[subset])
            .iter()
            .map(|e| e.id.as_str())
            .collect();
        splits.set_item(subset.as_str(), PyList::new(py, ids)?)?;
    }
    out.set_item("splits", splits)?;
    let files = PyDict::new(py);
    let domains = PyDict::new(py);
    for e in &manifest.scenarios {
        files.set_item(&e.id, &e.file)?;
        domains.set_item(&e.id, e.domain)?;
    }
    out.set_item("files", files)?;
    out.set_item("domains", domains)?;
    Ok(out)
}

/// Scores predictions on a benchmark split exactly as `frenetshift evaluate`
/// and `experiment` do. `predictions`: a path to a `predictions.json` or the
/// same structure as a dict (`{"k": 6, "scenarios": [{"id", "modes",
/// "probabilities"?}]}`, city frame). Every scenario of the split with a
/// future must be there once. Returns the `metrics.json` document as a dict.
#[pyfunction]
pub(crate) fn evaluate<'py>(
    py: Python<'py>,
    bench: PathBuf,
    split: &str,
    predictions: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let subset = subset_of(split)?;
    let text = if let Ok(path) = predictions.extract::<PathBuf>() {
        std::fs::read_to_string(&path)
            .map_err(|e| value_error(format!("{}: {e}", path.display())))?
    } else {
        to_json(py, predictions)?
    };
    let doc = py.detach(
        || -> Result<(String, Vec<eval::split::Normalised>), String> {
            let parsed = eval::split::parse_predictions(&text).map_err(|e| e.to_string())?;
            let (manifest, _) = shift::bench::open_manifest(&bench).map_err(|e| e.to_string())?;
            shift::inputs::verify(&manifest, &bench.join("manifest.json"))
                .map_err(|e| e.to_string())?;
            let (_, metrics) =
                shift::bench::score_predictions(&manifest, subset, parsed.predictions)
                    .map_err(|e| e.to_string())?;
            Ok((metrics.document().to_string(), parsed.normalised))
        },
    );
    let (doc, normalised) = doc.map_err(value_error)?;
    if !normalised.is_empty() {
        // Normalised probabilities are said, never silent: a UserWarning.
        let message = eval::split::normalised_summary("predictions", &normalised);
        let message = std::ffi::CString::new(message.replace('\0', " ")).map_err(value_error)?;
        let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
        PyErr::warn(py, category.as_any(), &message, 1)?;
    }
    from_json(py, &doc)
}
