//! The `ReferencePath` class: a polyline with city ↔ Frenét transforms of
//! points, headings and velocities.

use frenet::{Point2, Status};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::arrays::{FloatArray, points_of, value_error, values_of, xy_array};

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
pub(crate) struct PyReferencePath {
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
                        let p = sweep.to_city(s, d)?;
                        out.extend([p.x, p.y]);
                    }
                    Ok(out)
                };
                let threads = rayon::current_num_threads();
                if sd.len() < PARALLEL_FROM_POINTS || threads < 2 {
                    // On an error, the single walk names the first bad pair.
                    return run(&sd).or_else(|e| {
                        self.inner.to_city_trajectory(&sd)?;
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
                            self.inner.to_city_trajectory(&sd)?;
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
