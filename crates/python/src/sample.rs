//! The normalization: `normalize` turns a `Scenario` into a `Sample` (the
//! sample frame's arrays) with its exact inverse, `Sample.denormalize`.

use std::sync::Arc;

use frenet::Point2;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};

use crate::arrays::{FloatArray, f32_nxt, f32_xy, mask_nxt, to_json, value_error, xy_array};
use crate::scenario::PyScenario;

/// A normalized scenario: the focal agent, its neighbours and lanes in the
/// sample frame (float32, metres), and the way back to the city frame.
#[pyclass(name = "Sample", module = "frenetshift", frozen)]
pub(crate) struct PySample {
    inner: prep::Sample,
}

impl From<prep::Sample> for PySample {
    fn from(inner: prep::Sample) -> Self {
        Self { inner }
    }
}

impl PySample {
    /// The Rust sample.
    pub(crate) fn inner(&self) -> &prep::Sample {
        &self.inner
    }
}

#[pymethods]
impl PySample {
    /// Pickles as the sample's compact bytes (`prep::codec`, what the sample
    /// cache stores), so samples cross DataLoader worker processes exactly.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let bytes = prep::codec::encode(&slf.get().inner).map_err(value_error)?;
        let restore = py.get_type::<PySample>().getattr("_from_bytes")?;
        PyTuple::new(
            py,
            [
                restore,
                PyTuple::new(py, [PyBytes::new(py, &bytes)])?.into_any(),
            ],
        )
    }
    /// A sample from its compact bytes (the inverse of pickling it).
    #[staticmethod]
    fn _from_bytes(bytes: &[u8]) -> PyResult<Self> {
        let inner = prep::codec::decode(bytes).map_err(value_error)?;
        inner.check().map_err(value_error)?;
        Ok(Self { inner })
    }
    /// Scenario id.
    #[getter]
    fn scenario_id(&self) -> &str {
        &self.inner.scenario_id
    }
    /// The frame: `cartesian`, `frenet`, `argo-nt`, `frenet-shared` or `frenet-routes`.
    #[getter]
    fn frame(&self) -> &'static str {
        self.inner.frame.as_str()
    }
    /// Focal positions at the observed steps, float32 `[obs, 2]`.
    #[getter]
    fn focal_history<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        f32_xy(py, &self.inner.focal_history)
    }
    /// The focal heading at the observed steps relative to the frame, radians,
    /// float32 `[obs]`, or None where the dataset gives none.
    #[getter]
    fn focal_heading<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f32>>> {
        self.inner
            .focal_heading
            .as_ref()
            .map(|h| h.clone().into_pyarray(py))
    }
    /// The focal ground-truth future, float32 `[pred, 2]`, or None.
    #[getter]
    fn focal_future<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f32>>> {
        self.inner.focal_future.as_ref().map(|f| f32_xy(py, f))
    }
    /// Neighbour track ids.
    #[getter]
    fn neighbour_ids(&self) -> Vec<String> {
        self.inner.neighbour_ids.clone()
    }
    /// Neighbour positions at the observed steps, float32 `[N, obs, 2]` (0 where masked).
    #[getter]
    fn neighbour_history<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        f32_nxt(py, &self.inner.neighbour_history, self.inner.obs_steps)
    }
    /// Which neighbour history entries are observed, bool `[N, obs]`.
    #[getter]
    fn neighbour_history_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        mask_nxt(py, &self.inner.neighbour_history_mask, self.inner.obs_steps)
    }
    /// Neighbour future positions, float32 `[N, pred, 2]` (0 where masked).
    #[getter]
    fn neighbour_future<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        f32_nxt(py, &self.inner.neighbour_future, self.inner.pred_steps)
    }
    /// Which neighbour future entries are observed, bool `[N, pred]`.
    #[getter]
    fn neighbour_future_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        mask_nxt(py, &self.inner.neighbour_future_mask, self.inner.pred_steps)
    }
    /// Lane centerline segments `(x0, y0, x1, y1)`, float32 `[V, 4]`.
    #[getter]
    fn lane_vectors<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let flat: Vec<f32> = self.inner.lane_vectors.iter().flatten().copied().collect();
        Array2::from_shape_vec((self.inner.lane_vectors.len(), 4), flat)
            .expect("V x 4 values")
            .into_pyarray(py)
    }
    /// The lane of each vector, uint32 `[V]`.
    #[getter]
    fn lane_of_vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        Array1::from(self.inner.lane_of_vector.clone()).into_pyarray(py)
    }
    /// The top-k reference paths, city frame, best first: a list of float64
    /// `[P, 2]` (empty in the Cartesian frame).
    #[getter]
    fn paths<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        match &self.inner.transform {
            prep::normalize::SampleTransform::Frenet { paths, .. } => paths
                .iter()
                .map(|p| {
                    let pts: Vec<Point2> = p.iter().map(|q| Point2::new(q[0], q[1])).collect();
                    xy_array(py, &pts)
                })
                .collect(),
            prep::normalize::SampleTransform::Cartesian { .. } => Vec::new(),
        }
    }
    /// Sample-frame predictions `[K, T, 2]` (or one `[T, 2]`) → city frame,
    /// float64, same shape; exact.
    fn denormalize<'py>(
        &self,
        py: Python<'py>,
        modes: FloatArray<'py>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let view = modes.as_array();
        let shape = view.shape().to_vec();
        let (k, t) = match shape.as_slice() {
            [k, t, 2] => (*k, *t),
            [t, 2] => (1, *t),
            _ => {
                return Err(value_error(format!(
                    "modes must have shape [K, T, 2] or [T, 2], got {shape:?}"
                )));
            }
        };
        let flat: Vec<f64> = view.iter().copied().collect();
        let city = py.detach(|| -> PyResult<Vec<f64>> {
            let map = self.inner.transform.frame_map(0).map_err(value_error)?;
            let mut out = Vec::with_capacity(flat.len());
            for q in flat.chunks_exact(2) {
                let p = map.to_city([q[0], q[1]]).map_err(value_error)?;
                out.extend([p.x, p.y]);
            }
            Ok(out)
        })?;
        let arr = Array3::from_shape_vec((k, t, 2), city).map_err(value_error)?;
        Ok(if shape.len() == 2 {
            arr.index_axis_move(numpy::ndarray::Axis(0), 0)
                .into_pyarray(py)
                .into_any()
        } else {
            arr.into_pyarray(py).into_any()
        })
    }
    /// A `frenet-routes` sample's scene along each of its routes (the top lane
    /// candidates, then the Cartesian candidate): a list of `Sample`s, each in
    /// its route's frame and holding that route alone, so that its
    /// `denormalize` brings a prediction back through that route. Raises
    /// `ValueError` for a sample of another frame.
    fn route_views(&self, py: Python<'_>) -> PyResult<Vec<PySample>> {
        let views = py
            .detach(|| prep::routes::views(&self.inner))
            .map_err(value_error)?;
        Ok(views.into_iter().map(PySample::from).collect())
    }

    /// The route the whole focal track follows, an index into `route_views()`
    /// (**reads the future: a training label only**), or `None` without a
    /// future. Raises `ValueError` for a sample of another frame.
    fn oracle_route(&self) -> PyResult<Option<usize>> {
        prep::routes::oracle_route(&self.inner).map_err(value_error)
    }

    /// Route features from the observed history only, float64
    /// `[routes, 13]` (`prep::routes::features`): what the route classifier
    /// reads; a model's own route head may take them as extra inputs.
    fn route_features<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = prep::routes::features(&self.inner).map_err(value_error)?;
        let n = f.len();
        let flat: Vec<f64> = f.into_iter().flatten().collect();
        Ok(Array2::from_shape_vec((n, prep::routes::FEATURES), flat)
            .map_err(value_error)?
            .into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Sample(scenario={:?}, frame={}, neighbours={}, lane_vectors={})",
            self.inner.scenario_id,
            self.inner.frame.as_str(),
            self.inner.neighbour_ids.len(),
            self.inner.lane_vectors.len()
        )
    }
}

/// Normalizes a scenario into a sample. `frame`: `frenet` (Frenét+, the
/// default), `cartesian` (agent-centric), `argo-nt` (the original Argoverse
/// "+map" heuristic), `frenet-shared` or `frenet-routes` (Frenét+ holding the
/// top `route_paths` candidates and the Cartesian one: see
/// `Sample.route_views`). Other keyword arguments are `NormalizerConfig`
/// fields (`top_k`, `route_paths`, `max_neighbours`, `neighbour_radius_m`,
/// `lane_radius_m`, `max_lanes`, `candidates={...}`); unknown ones raise
/// `ValueError`.
#[pyfunction]
#[pyo3(signature = (scenario, frame="frenet", **config))]
pub(crate) fn normalize(
    py: Python<'_>,
    scenario: &PyScenario,
    frame: &str,
    config: Option<&Bound<'_, PyDict>>,
) -> PyResult<PySample> {
    let cfg = config_of(py, frame, config)?;
    let scenario = Arc::clone(&scenario.inner);
    let sample = py
        .detach(|| prep::normalize(&scenario, &cfg))
        .map_err(value_error)?;
    Ok(PySample { inner: sample })
}

/// The normalizer config of `frame` and keyword arguments (`NormalizerConfig`
/// fields; unknown ones raise `ValueError` naming them).
pub(crate) fn config_of(
    py: Python<'_>,
    frame: &str,
    config: Option<&Bound<'_, PyDict>>,
) -> PyResult<prep::NormalizerConfig> {
    let frame = prep::Frame::from_name(frame).ok_or_else(|| {
        let names: Vec<&str> = prep::Frame::ALL
            .iter()
            .chain(&prep::Frame::VARIANTS)
            .map(|f| f.as_str())
            .collect();
        value_error(format!("unknown frame '{frame}' ({})", names.join(", ")))
    })?;
    let mut cfg = match config {
        Some(c) if !c.is_empty() => {
            let text = to_json(py, c.as_any())?;
            let mut de = serde_json::Deserializer::from_str(&text);
            serde_path_to_error::deserialize::<_, prep::NormalizerConfig>(&mut de)
                .map_err(|e| value_error(format!("config: at {}: {}", e.path(), e.inner())))?
        }
        _ => prep::NormalizerConfig::default(),
    };
    cfg.frame = frame;
    Ok(cfg)
}
