//! `import frenetshift`: Frenét+ inside any PyTorch pipeline.
//!
//! The transform ([`PyReferencePath`]), the dataset readers ([`read_scenario`],
//! [`read_dir`]), the normalization ([`normalize`] → [`PySample`] with its exact
//! inverse), the metrics ([`metrics`], the same code as `frenetshift eval`), and
//! the benchmark ([`load_benchmark`], [`evaluate`]). Every array call copies its
//! input once, releases the GIL and loops in Rust; any float array (C or F
//! order, float32 or float64, or a nested list) is accepted. Bad input raises
//! `ValueError` with the Rust message; nothing returns NaN.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use frenet::{Point2, Status};
use numpy::ndarray::{Array1, Array2, Array3, ArrayViewD};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use scene::DatasetKind;
use scene::dataset::ReadOptions;

/// A float array argument, converted to float64 when needed.
type FloatArray<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The rows of an `[N, 2]` array as points; `what` names the argument. A
/// C-ordered array is read as one slice; any other layout row by row.
fn points_of(a: &ArrayViewD<'_, f64>, what: &str) -> PyResult<Vec<Point2>> {
    let shape = a.shape();
    if shape.len() != 2 || shape[1] != 2 {
        return Err(value_error(format!(
            "{what} must have shape [N, 2], got {shape:?}"
        )));
    }
    if let Some(flat) = a.as_slice() {
        return Ok(flat
            .chunks_exact(2)
            .map(|p| Point2::new(p[0], p[1]))
            .collect());
    }
    let a2 = a
        .view()
        .into_dimensionality::<numpy::ndarray::Ix2>()
        .map_err(value_error)?;
    Ok(a2
        .rows()
        .into_iter()
        .map(|r| Point2::new(r[0], r[1]))
        .collect())
}

/// A 1-D array's values; `what` names the argument.
fn values_of(a: &ArrayViewD<'_, f64>, what: &str) -> PyResult<Vec<f64>> {
    if a.ndim() != 1 {
        return Err(value_error(format!(
            "{what} must be 1-D, got shape {:?}",
            a.shape()
        )));
    }
    Ok(match a.as_slice() {
        Some(v) => v.to_vec(),
        None => a.iter().copied().collect(),
    })
}

/// `[N, 2]` float64 from points.
fn xy_array<'py>(py: Python<'py>, points: &[Point2]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y]).collect();
    Array2::from_shape_vec((points.len(), 2), flat)
        .expect("N x 2 values")
        .into_pyarray(py)
}

/// The `int8` code of a [`Status`]: 0 interior, 1 before the start, 2 after
/// the end, 3 ambiguous.
fn status_code(s: Status) -> i8 {
    match s {
        Status::Interior => 0,
        Status::BeforeStart => 1,
        Status::AfterEnd => 2,
        Status::Ambiguous => 3,
    }
}

/// A reference path: a polyline (float64 `[N, 2]`, metres) with city ↔ Frenét
/// transforms. `s` is the arc length from the first vertex, `d` the signed
/// offset, positive left of the driving direction.
#[pyclass(name = "ReferencePath", module = "frenetshift", frozen)]
struct PyReferencePath {
    inner: frenet::ReferencePath,
}

#[pymethods]
impl PyReferencePath {
    #[new]
    fn new(points: FloatArray<'_>) -> PyResult<Self> {
        let points = points_of(&points.as_array(), "points")?;
        Ok(Self {
            inner: frenet::ReferencePath::new(&points).map_err(value_error)?,
        })
    }

    /// Length of the path, metres.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length_m()
    }

    /// The path's vertices, float64 `[N, 2]`.
    #[getter]
    fn vertices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        xy_array(py, self.inner.vertices())
    }

    /// City `[M, 2]` → `(s, d, status)`: float64 `[M]`, float64 `[M]`, int8 `[M]`
    /// (0 interior, 1 before the start, 2 after the end, 3 ambiguous). Points in
    /// trajectory order are fastest (a sweep); any order is exact.
    #[allow(clippy::type_complexity)]
    fn to_frenet<'py>(
        &self,
        py: Python<'py>,
        xy: FloatArray<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<i8>>,
    )> {
        let points = points_of(&xy.as_array(), "xy")?;
        let (s, d, status) = py
            .detach(|| self.frenet_columns(&points))
            .map_err(value_error)?;
        Ok((
            s.into_pyarray(py),
            d.into_pyarray(py),
            status.into_pyarray(py),
        ))
    }

    /// `(s [M], d [M])` → city float64 `[M, 2]`, exactly inverting `to_frenet`
    /// for every point it marks interior.
    fn to_cartesian<'py>(
        &self,
        py: Python<'py>,
        s: FloatArray<'py>,
        d: FloatArray<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = values_of(&s.as_array(), "s")?;
        let d = values_of(&d.as_array(), "d")?;
        if s.len() != d.len() {
            return Err(value_error(format!(
                "s and d differ in length: {} and {}",
                s.len(),
                d.len()
            )));
        }
        let flat = py
            .detach(|| -> Result<Vec<f64>, frenet::FrenetError> {
                let sd: Vec<(f64, f64)> = s.iter().copied().zip(d.iter().copied()).collect();
                let run = |c: &[(f64, f64)]| -> Result<Vec<f64>, frenet::FrenetError> {
                    let mut sweep = self.inner.sweep();
                    let mut out = Vec::with_capacity(2 * c.len());
                    for &(s, d) in c {
                        let p = sweep.to_cartesian(s, d)?;
                        out.extend([p.x, p.y]);
                    }
                    Ok(out)
                };
                let threads = rayon::current_num_threads();
                if sd.len() < PARALLEL_FROM_POINTS || threads < 2 {
                    // On an error, the single walk names the first bad pair.
                    return run(&sd).or_else(|e| {
                        self.inner.to_cartesian_trajectory(&sd)?;
                        Err(e)
                    });
                }
                let parts: Vec<Result<Vec<f64>, frenet::FrenetError>> =
                    sd.par_chunks(sd.len().div_ceil(threads)).map(run).collect();
                let mut all = Vec::with_capacity(2 * sd.len());
                for part in parts {
                    match part {
                        Ok(v) => all.extend(v),
                        // The single walk names the first bad pair.
                        Err(e) => {
                            self.inner.to_cartesian_trajectory(&sd)?;
                            return Err(e);
                        }
                    }
                }
                Ok(all)
            })
            .map_err(value_error)?;
        let n = flat.len() / 2;
        Ok(Array2::from_shape_vec((n, 2), flat)
            .map_err(value_error)?
            .into_pyarray(py))
    }

    /// City headings (radians) at arc lengths `s` → Frenét headings, float64 `[M]`.
    fn heading_to_frenet<'py>(
        &self,
        py: Python<'py>,
        s: FloatArray<'py>,
        heading: FloatArray<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.map_angles(py, s, heading, frenet::ReferencePath::heading_to_frenet)
    }

    /// Frenét headings (radians) at arc lengths `s` → city headings, float64 `[M]`.
    fn heading_to_city<'py>(
        &self,
        py: Python<'py>,
        s: FloatArray<'py>,
        heading: FloatArray<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.map_angles(py, s, heading, frenet::ReferencePath::heading_to_city)
    }

    /// City velocities `[M, 2]` (m/s) at arc lengths `s` → `(ds/dt, dd/dt)` `[M, 2]`.
    fn velocity_to_frenet<'py>(
        &self,
        py: Python<'py>,
        s: FloatArray<'py>,
        v: FloatArray<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.map_velocities(py, s, v, frenet::ReferencePath::velocity_to_frenet)
    }

    /// Frenét velocities `[M, 2]` at arc lengths `s` → city velocities `[M, 2]`.
    fn velocity_to_city<'py>(
        &self,
        py: Python<'py>,
        s: FloatArray<'py>,
        v: FloatArray<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.map_velocities(py, s, v, frenet::ReferencePath::velocity_to_city)
    }

    fn __repr__(&self) -> String {
        format!(
            "ReferencePath({} vertices, {:.3} m)",
            self.inner.vertices().len(),
            self.inner.length_m()
        )
    }
}

/// `(s, d, status)` columns of a forward transform.
type Columns = (Vec<f64>, Vec<f64>, Vec<i8>);

/// Inputs at least this long are transformed in parallel, one sweep per thread.
const PARALLEL_FROM_POINTS: usize = 65_536;

/// A velocity transform of [`frenet::ReferencePath`] at an arc length.
type VelocityMap = fn(&frenet::ReferencePath, f64, (f64, f64)) -> (f64, f64);

impl PyReferencePath {
    /// City → Frenét for every point as `(s, d, status)` columns: one sweep,
    /// or one per thread on a long input (each point's result does not depend
    /// on where a sweep starts: the transform verifies every candidate segment
    /// within reach). An error is reported as the single sweep reports it (the
    /// first bad point's index).
    fn frenet_columns(&self, points: &[Point2]) -> Result<Columns, frenet::FrenetError> {
        let run = |c: &[Point2]| -> Option<Columns> {
            let mut sweep = self.inner.sweep();
            let mut out: Columns = (
                Vec::with_capacity(c.len()),
                Vec::with_capacity(c.len()),
                Vec::with_capacity(c.len()),
            );
            for &p in c {
                let f = sweep.to_frenet(p).ok()?;
                out.0.push(f.s);
                out.1.push(f.d);
                out.2.push(status_code(f.status));
            }
            Some(out)
        };
        let threads = rayon::current_num_threads();
        let mut parts: Vec<Option<Columns>> = if points.len() < PARALLEL_FROM_POINTS || threads < 2
        {
            vec![run(points)]
        } else {
            points
                .par_chunks(points.len().div_ceil(threads))
                .map(run)
                .collect()
        };
        if parts.iter().any(Option::is_none) {
            // The single sweep names the first bad point.
            let f = self.inner.to_frenet_trajectory(points)?;
            return Ok((
                f.iter().map(|p| p.s).collect(),
                f.iter().map(|p| p.d).collect(),
                f.iter().map(|p| status_code(p.status)).collect(),
            ));
        }
        let mut all: Columns = parts.remove(0).unwrap_or_default();
        for (s, d, st) in parts.into_iter().flatten() {
            all.0.extend(s);
            all.1.extend(d);
            all.2.extend(st);
        }
        Ok(all)
    }

    fn map_angles<'py>(
        &self,
        py: Python<'py>,
        s: FloatArray<'py>,
        angle: FloatArray<'py>,
        f: fn(&frenet::ReferencePath, f64, f64) -> f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = finite(values_of(&s.as_array(), "s")?, "s")?;
        let a = finite(values_of(&angle.as_array(), "heading")?, "heading")?;
        if s.len() != a.len() {
            return Err(value_error("s and heading differ in length"));
        }
        let out: Vec<f64> = py.detach(|| {
            s.iter()
                .zip(&a)
                .map(|(&s, &a)| f(&self.inner, s, a))
                .collect()
        });
        Ok(out.into_pyarray(py))
    }

    fn map_velocities<'py>(
        &self,
        py: Python<'py>,
        s: FloatArray<'py>,
        v: FloatArray<'py>,
        f: VelocityMap,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let s = finite(values_of(&s.as_array(), "s")?, "s")?;
        let v = points_of(&v.as_array(), "v")?;
        if v.iter().any(|p| !p.is_finite()) {
            return Err(value_error("v holds a non-finite value"));
        }
        if s.len() != v.len() {
            return Err(value_error("s and v differ in length"));
        }
        let out: Vec<Point2> = py.detach(|| {
            s.iter()
                .zip(&v)
                .map(|(&s, p)| {
                    let (a, b) = f(&self.inner, s, (p.x, p.y));
                    Point2::new(a, b)
                })
                .collect()
        });
        Ok(xy_array(py, &out))
    }
}

fn finite(v: Vec<f64>, what: &str) -> PyResult<Vec<f64>> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(value_error(format!("{what}[{i}] is not finite"))),
        None => Ok(v),
    }
}

/// A scenario read from a dataset file: every track over every step, with a
/// validity mask (no NaN: missing positions are 0 and masked), and its lane map.
#[pyclass(name = "Scenario", module = "frenetshift", frozen)]
struct PyScenario {
    inner: Arc<scene::Scenario>,
}

#[pymethods]
impl PyScenario {
    /// Scenario id.
    #[getter]
    fn id(&self) -> &str {
        &self.inner.id
    }
    /// City or map name.
    #[getter]
    fn city(&self) -> &str {
        &self.inner.city
    }
    /// The format it was read from: `av1`, `av2`, `commonroad` or `interaction`.
    #[getter]
    fn format(&self) -> &'static str {
        self.inner.dataset.as_str()
    }
    /// The file it was read from.
    #[getter]
    fn source_file(&self) -> String {
        self.inner.source_file.display().to_string()
    }
    /// Observed (history) steps.
    #[getter]
    fn obs_steps(&self) -> usize {
        self.inner.obs_steps
    }
    /// Steps to predict after the observed ones.
    #[getter]
    fn pred_steps(&self) -> usize {
        self.inner.pred_steps
    }
    /// Nominal step rate, Hz.
    #[getter]
    fn step_hz(&self) -> f64 {
        self.inner.step_hz
    }
    /// Index of the focal track.
    #[getter]
    fn focal(&self) -> usize {
        self.inner.focal
    }
    /// Track ids, in track order.
    #[getter]
    fn track_ids(&self) -> Vec<String> {
        self.inner.tracks.iter().map(|t| t.id.clone()).collect()
    }
    /// Object classes (`vehicle`, `pedestrian`, …), in track order.
    #[getter]
    fn object_types(&self) -> Vec<String> {
        self.inner
            .tracks
            .iter()
            .map(|t| format!("{:?}", t.object_type).to_lowercase())
            .collect()
    }
    /// Time of each step, seconds, float64 `[T]`.
    #[getter]
    fn timestamps<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.timestamps_s.clone().into_pyarray(py)
    }
    /// Positions, city frame, metres, float64 `[tracks, T, 2]` (0 where masked).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        let (n, t) = (self.inner.tracks.len(), self.inner.steps());
        let mut a = Array3::<f64>::zeros((n, t, 2));
        for (i, track) in self.inner.tracks.iter().enumerate() {
            for (j, s) in track.states.iter().enumerate().take(t) {
                if let Some(s) = s {
                    a[[i, j, 0]] = s.position.x;
                    a[[i, j, 1]] = s.position.y;
                }
            }
        }
        a.into_pyarray(py)
    }
    /// Where a track was observed, bool `[tracks, T]`.
    #[getter]
    fn mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let (n, t) = (self.inner.tracks.len(), self.inner.steps());
        let mut a = Array2::<bool>::from_elem((n, t), false);
        for (i, track) in self.inner.tracks.iter().enumerate() {
            for (j, s) in track.states.iter().enumerate().take(t) {
                a[[i, j]] = s.is_some();
            }
        }
        a.into_pyarray(py)
    }
    /// Headings, radians counter-clockwise from +x, float64 `[tracks, T]`, and
    /// where the dataset gives one, bool `[tracks, T]` (0 elsewhere).
    #[getter]
    fn headings<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<bool>>) {
        let (n, t) = (self.inner.tracks.len(), self.inner.steps());
        let mut a = Array2::<f64>::zeros((n, t));
        let mut m = Array2::<bool>::from_elem((n, t), false);
        for (i, track) in self.inner.tracks.iter().enumerate() {
            for (j, s) in track.states.iter().enumerate().take(t) {
                if let Some(h) = s.as_ref().and_then(|s| s.heading_rad) {
                    a[[i, j]] = h;
                    m[[i, j]] = true;
                }
            }
        }
        (a.into_pyarray(py), m.into_pyarray(py))
    }
    /// Velocities `(vx, vy)`, m/s, float64 `[tracks, T, 2]`, and where the
    /// dataset gives one, bool `[tracks, T]` (0 elsewhere).
    #[getter]
    fn velocities<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray2<bool>>) {
        let (n, t) = (self.inner.tracks.len(), self.inner.steps());
        let mut a = Array3::<f64>::zeros((n, t, 2));
        let mut m = Array2::<bool>::from_elem((n, t), false);
        for (i, track) in self.inner.tracks.iter().enumerate() {
            for (j, s) in track.states.iter().enumerate().take(t) {
                if let Some((vx, vy)) = s.as_ref().and_then(|s| s.velocity_mps) {
                    a[[i, j, 0]] = vx;
                    a[[i, j, 1]] = vy;
                    m[[i, j]] = true;
                }
            }
        }
        (a.into_pyarray(py), m.into_pyarray(py))
    }
    /// Whether a lane map was loaded.
    #[getter]
    fn has_map(&self) -> bool {
        self.inner.map.is_some()
    }
    /// Lane centerlines, city frame, a list of float64 `[P, 2]`: all lanes of
    /// the map, or those within `radius_m` of the focal agent's last observed
    /// position (nearest first).
    #[pyo3(signature = (radius_m=None))]
    fn lanes<'py>(
        &self,
        py: Python<'py>,
        radius_m: Option<f64>,
    ) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
        let Some(map) = &self.inner.map else {
            return Ok(Vec::new());
        };
        let indices: Vec<usize> = match radius_m {
            None => (0..map.len()).collect(),
            Some(r) if r.is_finite() && r >= 0.0 => {
                let last = self.inner.obs_steps.saturating_sub(1);
                let centre = self.inner.focal_track().position(last).ok_or_else(|| {
                    value_error("the focal track is not observed at the last observed step")
                })?;
                map.lanes_within(centre, r)
                    .into_iter()
                    .map(|(i, _)| i)
                    .collect()
            }
            Some(r) => {
                return Err(value_error(format!(
                    "radius_m must be finite and >= 0, got {r}"
                )));
            }
        };
        Ok(indices
            .into_iter()
            .map(|i| xy_array(py, &map.lane(i).centerline))
            .collect())
    }
    fn __repr__(&self) -> String {
        format!(
            "Scenario(id={:?}, format={}, tracks={}, steps={}, lanes={})",
            self.inner.id,
            self.inner.dataset.as_str(),
            self.inner.tracks.len(),
            self.inner.steps(),
            self.inner.map.as_ref().map_or(0, |m| m.len())
        )
    }
}

fn kind_of(path: &Path, format: Option<&str>) -> PyResult<DatasetKind> {
    match format {
        Some(f) => f.parse::<DatasetKind>().map_err(value_error),
        None => DatasetKind::from_path(path).ok_or_else(|| {
            value_error(format!(
                "{}: unknown file type (pass format='av1', 'av2', 'commonroad' or 'interaction')",
                path.display()
            ))
        }),
    }
}

/// Reads every scenario of one file (CommonRoad files can hold several
/// windows; Argoverse files hold one). `maps` is the Argoverse 1 map folder
/// (default: found beside the data).
fn read_file(
    path: &Path,
    format: Option<&str>,
    maps: Option<&Path>,
) -> PyResult<Vec<scene::Scenario>> {
    let kind = kind_of(path, format)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let read = ReadOptions::for_dir(dir, kind, maps).map_err(value_error)?;
    scene::dataset::read_file(path, kind, &read).map_err(value_error)
}

/// Reads one scenario file (`format`: `av1`, `av2`, `commonroad`, `interaction`; default from
/// the extension). A CommonRoad file holding several windows gives the first.
#[pyfunction]
#[pyo3(signature = (path, format=None, maps=None))]
fn read_scenario(
    py: Python<'_>,
    path: PathBuf,
    format: Option<String>,
    maps: Option<PathBuf>,
) -> PyResult<PyScenario> {
    let scenarios = py.detach(|| read_file(&path, format.as_deref(), maps.as_deref()))?;
    scenarios
        .into_iter()
        .next()
        .map(|s| PyScenario { inner: Arc::new(s) })
        .ok_or_else(|| value_error(format!("{}: no scenario in the file", path.display())))
}

/// An iterator over the scenarios of a dataset folder: files are read `chunk`
/// at a time in parallel (GIL released). A bad file raises `ValueError` naming
/// it when the iteration reaches it.
#[pyclass(name = "ScenarioIterator", module = "frenetshift")]
struct PyScenarioIter {
    files: Vec<PathBuf>,
    next_file: usize,
    kind: DatasetKind,
    read: ReadOptions,
    chunk: usize,
    ready: std::collections::VecDeque<scene::Scenario>,
}

#[pymethods]
impl PyScenarioIter {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&mut self, py: Python<'_>) -> PyResult<Option<PyScenario>> {
        while self.ready.is_empty() && self.next_file < self.files.len() {
            let end = (self.next_file + self.chunk).min(self.files.len());
            let batch = &self.files[self.next_file..end];
            let (kind, read) = (self.kind, &self.read);
            let results: Vec<(PathBuf, scene::Result<Vec<scene::Scenario>>)> = py.detach(|| {
                batch
                    .par_iter()
                    .map(|f| (f.clone(), scene::dataset::read_file(f, kind, read)))
                    .collect()
            });
            self.next_file = end;
            for (file, r) in results {
                match r {
                    Ok(s) => self.ready.extend(s),
                    Err(e) => {
                        return Err(value_error(format!("{}: {e}", file.display())));
                    }
                }
            }
        }
        Ok(self
            .ready
            .pop_front()
            .map(|s| PyScenario { inner: Arc::new(s) }))
    }

    /// Number of data files in the folder.
    #[getter]
    fn files(&self) -> usize {
        self.files.len()
    }
}

/// Iterates over every scenario of a dataset folder (the CLI's layouts:
/// Argoverse 1 `DIR/*.csv` or `DIR/data/*.csv`, Argoverse 2
/// `DIR/*/scenario_*.parquet`, CommonRoad `DIR/*.xml`, INTERACTION
/// `DIR/recorded_trackfiles/*/vehicle_tracks_*.csv` or the prediction-challenge
/// `DIR/train/<LOCATION>_train.csv` and `DIR/val/<LOCATION>_val.csv`, with
/// `DIR/maps/*.osm`).
#[pyfunction]
#[pyo3(signature = (dir, format, maps=None, chunk=64))]
fn read_dir(
    dir: PathBuf,
    format: &str,
    maps: Option<PathBuf>,
    chunk: usize,
) -> PyResult<PyScenarioIter> {
    let kind: DatasetKind = format.parse().map_err(value_error)?;
    let files = scene::dataset::list_files(&dir, kind).map_err(value_error)?;
    // Maps are looked up beside the data files, as the CLI does.
    let data = files
        .first()
        .and_then(|f| f.parent())
        .unwrap_or(&dir)
        .to_path_buf();
    let read = ReadOptions::for_dir(&data, kind, maps.as_deref()).map_err(value_error)?;
    Ok(PyScenarioIter {
        files,
        next_file: 0,
        kind,
        read,
        chunk: chunk.max(1),
        ready: std::collections::VecDeque::new(),
    })
}

/// A normalized scenario: the focal agent, its neighbours and lanes in the
/// sample frame (float32, metres), and the way back to the city frame.
#[pyclass(name = "Sample", module = "frenetshift", frozen)]
struct PySample {
    inner: prep::Sample,
}

fn f32_xy<'py>(py: Python<'py>, v: &[[f32; 2]]) -> Bound<'py, PyArray2<f32>> {
    let flat: Vec<f32> = v.iter().flatten().copied().collect();
    Array2::from_shape_vec((v.len(), 2), flat)
        .expect("N x 2 values")
        .into_pyarray(py)
}

fn f32_nxt<'py>(py: Python<'py>, v: &[Vec<[f32; 2]>], steps: usize) -> Bound<'py, PyArray3<f32>> {
    let mut a = Array3::<f32>::zeros((v.len(), steps, 2));
    for (i, row) in v.iter().enumerate() {
        for (j, p) in row.iter().enumerate().take(steps) {
            a[[i, j, 0]] = p[0];
            a[[i, j, 1]] = p[1];
        }
    }
    a.into_pyarray(py)
}

fn mask_nxt<'py>(py: Python<'py>, v: &[Vec<bool>], steps: usize) -> Bound<'py, PyArray2<bool>> {
    let mut a = Array2::<bool>::from_elem((v.len(), steps), false);
    for (i, row) in v.iter().enumerate() {
        for (j, &m) in row.iter().enumerate().take(steps) {
            a[[i, j]] = m;
        }
    }
    a.into_pyarray(py)
}

#[pymethods]
impl PySample {
    /// Scenario id.
    #[getter]
    fn scenario_id(&self) -> &str {
        &self.inner.scenario_id
    }
    /// The frame: `cartesian`, `frenet`, `argo-nt` or `frenet-shared`.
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

/// A Python value as JSON text (through the `json` module).
fn to_json(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?
        .call_method1("dumps", (value,))?
        .extract()
}

/// JSON text as a Python value.
fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// Normalizes a scenario into a sample. `frame`: `frenet` (Frenét+, the
/// default), `cartesian` (agent-centric) or `argo-nt` (the original Argoverse
/// "+map" heuristic). Other keyword arguments are `NormalizerConfig` fields
/// (`top_k`, `max_neighbours`, `neighbour_radius_m`, `lane_radius_m`,
/// `max_lanes`, `candidates={...}`); unknown ones raise `ValueError`.
#[pyfunction]
#[pyo3(signature = (scenario, frame="frenet", **config))]
fn normalize(
    py: Python<'_>,
    scenario: &PyScenario,
    frame: &str,
    config: Option<&Bound<'_, PyDict>>,
) -> PyResult<PySample> {
    let frame = prep::Frame::from_name(frame).ok_or_else(|| {
        value_error(format!(
            "unknown frame '{frame}' (cartesian, frenet, argo-nt, frenet-shared)"
        ))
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
    let scenario = Arc::clone(&scenario.inner);
    let sample = py
        .detach(|| prep::normalize(&scenario, &cfg))
        .map_err(value_error)?;
    Ok(PySample { inner: sample })
}

/// Argoverse metrics of one forecast (the code `frenetshift` scores with):
/// `modes` `[K', T, 2]` city frame, optional `probabilities` `[K']`,
/// `ground_truth` `[T, 2]`. Returns a dict: `min_ade`, `min_fde`, `miss`,
/// `brier_min_fde` (None without probabilities) and `best_mode`.
#[pyfunction]
#[pyo3(signature = (modes, probabilities, ground_truth, k=6))]
fn metrics<'py>(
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
fn load_benchmark<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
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
fn evaluate<'py>(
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

/// The `frenetshift` Python module.
#[pymodule]
fn frenetshift(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyReferencePath>()?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PyScenarioIter>()?;
    m.add_class::<PySample>()?;
    m.add_function(wrap_pyfunction!(read_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(read_dir, m)?)?;
    m.add_function(wrap_pyfunction!(normalize, m)?)?;
    m.add_function(wrap_pyfunction!(metrics, m)?)?;
    m.add_function(wrap_pyfunction!(load_benchmark, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    Ok(())
}
