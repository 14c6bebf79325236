//! A benchmark split's samples for a data loader: `open_store` builds the
//! split's sample cache on first use (one builder, under the cache's build
//! lock; other processes wait, then read) and returns a `SampleStore`, which
//! reads samples by index and hands whole padded batches (`batch`, `collate`)
//! as numpy arrays; `denormalize_batch` is the batched way back to the city
//! frame. `frenetshift.torch` wraps these for PyTorch.

use std::path::{Path, PathBuf};

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayMethods};
use prep::cache::Cache;
use prep::collate::{Batch, BatchDims, BatchTransform, EdgeList};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::arrays::{FloatArray, value_error};
use crate::sample::{PySample, config_of};

/// The split names a store takes: `train`, `val` (`val_select`), `val_report`,
/// `test`, and the unseen folds `test_a` (given to oracles) and `test_b` (held out).
const SPLITS: &str = "train, val, val_report, test, test_a, test_b";

fn entries_of<'m>(manifest: &'m shift::Manifest, split: &str) -> PyResult<Vec<&'m shift::Entry>> {
    use shift::{Fold, Subset};
    let (subset, fold) = match split {
        "train" => (Subset::Train, None),
        "val" | "val_select" => (Subset::Val, None),
        "val_report" => (Subset::ValReport, None),
        "test" => (Subset::Test, None),
        "test_a" => (Subset::Test, Some(Fold::A)),
        "test_b" => (Subset::Test, Some(Fold::B)),
        other => {
            return Err(value_error(format!("unknown split '{other}' ({SPLITS})")));
        }
    };
    let entries: Vec<&shift::Entry> = shift::bench::entries(manifest, &[subset])
        .into_iter()
        .filter(|e| fold.is_none() || e.fold == fold)
        .collect();
    Ok(entries)
}

/// One benchmark split's samples in one frame, read from the sample cache.
#[pyclass(name = "SampleStore", module = "frenetshift", frozen)]
pub(crate) struct PySampleStore {
    cache: Cache,
    bench: String,
    split: String,
    ids: Vec<String>,
    /// Each id's sample file (named once: the name is a SHA-256 of the id).
    paths: Vec<PathBuf>,
    domains: Vec<i64>,
    frame: &'static str,
    written: usize,
}

impl PySampleStore {
    fn collate_indices(&self, indices: &[usize], parallel: bool) -> PyResult<Batch> {
        let samples = if parallel {
            use rayon::prelude::*;
            indices
                .par_iter()
                .map(|&i| self.read(i))
                .collect::<PyResult<Vec<_>>>()?
        } else {
            indices
                .iter()
                .map(|&i| self.read(i))
                .collect::<PyResult<Vec<_>>>()?
        };
        let refs: Vec<&prep::Sample> = samples.iter().collect();
        Batch::collate(&refs).map_err(value_error)
    }

    /// `domain` and `index` (`[B]`, int64) of the samples at `indices`.
    fn put_positions(&self, sink: &mut impl Sink, indices: &[usize]) -> PyResult<()> {
        let domains: Vec<i64> = indices.iter().map(|&i| self.domains[i]).collect();
        sink.put("domain", domains, &[indices.len()])?;
        let index: Vec<i64> = indices.iter().map(|&i| i as i64).collect();
        sink.put("index", index, &[indices.len()])
    }

    fn read(&self, index: usize) -> PyResult<prep::Sample> {
        let id = self.ids.get(index).ok_or_else(|| {
            pyo3::exceptions::PyIndexError::new_err(format!(
                "sample index {index} out of range (the split has {})",
                self.ids.len()
            ))
        })?;
        self.cache
            .read_at(&self.paths[index], id)
            .map_err(value_error)
    }
}

#[pymethods]
impl PySampleStore {
    /// Samples in the split.
    fn __len__(&self) -> usize {
        self.ids.len()
    }
    /// Scenario ids, manifest order.
    #[getter]
    fn ids(&self) -> Vec<String> {
        self.ids.clone()
    }
    /// Domain of each scenario, manifest order.
    #[getter]
    fn domains(&self) -> Vec<i64> {
        self.domains.clone()
    }
    /// The cache folder the samples are read from.
    #[getter]
    fn cache_dir(&self) -> String {
        self.cache.dir().display().to_string()
    }
    /// The benchmark folder.
    #[getter]
    fn bench(&self) -> &str {
        &self.bench
    }
    /// The split's name.
    #[getter]
    fn split(&self) -> &str {
        &self.split
    }
    /// The frame of the samples.
    #[getter]
    fn frame(&self) -> &'static str {
        self.frame
    }
    /// Samples this process wrote while opening the store (0 when another
    /// process or an earlier run had built the cache).
    #[getter]
    fn written(&self) -> usize {
        self.written
    }
    /// Sample `index` (manifest order).
    fn sample(&self, py: Python<'_>, index: usize) -> PyResult<PySample> {
        let s = py.detach(|| self.read(index))?;
        Ok(PySample::from(s))
    }
    /// The samples at `indices`, read and padded into one batch: a dict of
    /// numpy arrays (the table in `frenetshift.torch`). With `parallel` the
    /// samples are read on every core (the main process, no DataLoader
    /// workers); a worker reads them on its own thread.
    #[pyo3(signature = (indices, parallel=false))]
    fn batch<'py>(
        &self,
        py: Python<'py>,
        indices: Vec<usize>,
        parallel: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let batch = py.detach(|| self.collate_indices(&indices, parallel))?;
        let d = batch_dict(py, batch)?;
        let mut sink = DictSink { py, dict: d };
        self.put_positions(&mut sink, &indices)?;
        Ok(sink.dict)
    }
    /// `batch` as one byte buffer: `(uint8 array, layout, rest)`, the layout a
    /// list of `(name, dtype, shape, offset, nbytes)` (offsets 8-byte aligned),
    /// `rest` the lists (`scenario_id`, `city`). With `alloc`, a callable
    /// given the byte count that returns a writable contiguous uint8 array of
    /// at least that many bytes, the batch is written straight into that
    /// array (a DataLoader worker's reused shared-memory slot); else into a
    /// new one.
    #[pyo3(signature = (indices, alloc=None))]
    fn batch_packed<'py>(
        &self,
        py: Python<'py>,
        indices: Vec<usize>,
        alloc: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let (packed, ids, cities) = py.detach(|| -> PyResult<_> {
            let mut batch = self.collate_indices(&indices, false)?;
            let ids = std::mem::take(&mut batch.scenario_id);
            let cities = std::mem::take(&mut batch.city);
            let mut sink = PackSink::default();
            fill(&mut sink, batch)?;
            self.put_positions(&mut sink, &indices)?;
            Ok((sink, ids, cities))
        })?;
        let rest = PyDict::new(py);
        rest.set_item("scenario_id", PyList::new(py, &ids)?)?;
        rest.set_item("city", PyList::new(py, &cities)?)?;
        let buf = match alloc {
            Some(alloc) => {
                let out = alloc.call1((packed.total,))?;
                let arr = out.cast::<numpy::PyArray1<u8>>().map_err(|_| {
                    value_error(format!(
                        "alloc({}) must return a 1-D uint8 numpy array",
                        packed.total
                    ))
                })?;
                let mut rw = arr.try_readwrite().map_err(value_error)?;
                let slice = rw.as_slice_mut().map_err(|_| {
                    value_error("alloc must return a contiguous, writable uint8 array")
                })?;
                if slice.len() < packed.total {
                    return Err(value_error(format!(
                        "alloc({}) returned {} bytes",
                        packed.total,
                        slice.len()
                    )));
                }
                py.detach(|| packed.write(slice));
                drop(rw);
                out
            }
            None => {
                let mut bytes = vec![0u8; packed.total];
                packed.write(&mut bytes);
                let n = bytes.len();
                array(py, bytes, &[n])?
            }
        };
        let layout = PyList::empty(py);
        for a in &packed.arrays {
            layout.append((
                a.name.as_str(),
                a.dtype,
                PyTuple::new(py, &a.shape)?,
                a.offset,
                a.bytes.bytes().len(),
            ))?;
        }
        PyTuple::new(py, [buf, layout.into_any(), rest.into_any()])
    }
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.get();
        let restore = py.get_type::<PySampleStore>().getattr("_restore")?;
        let state = (
            me.cache.dir().display().to_string(),
            me.bench.clone(),
            me.split.clone(),
            me.ids.clone(),
            me.domains.clone(),
        );
        PyTuple::new(
            py,
            [
                restore,
                PyTuple::new(py, [state.into_pyobject(py)?])?.into_any(),
            ],
        )
    }
    /// Rebuilds a pickled store (in a DataLoader worker or another rank)
    /// without opening the benchmark again.
    #[staticmethod]
    fn _restore(state: (String, String, String, Vec<String>, Vec<i64>)) -> PyResult<Self> {
        let (dir, bench, split, ids, domains) = state;
        let cache = Cache::open_dir(Path::new(&dir)).map_err(value_error)?;
        let frame = cache.config().map_err(value_error)?.frame.as_str();
        let paths = ids.iter().map(|id| cache.sample_path(id)).collect();
        Ok(Self {
            cache,
            bench,
            split,
            ids,
            paths,
            domains,
            frame,
            written: 0,
        })
    }
    fn __repr__(&self) -> String {
        format!(
            "SampleStore(bench={:?}, split={}, samples={}, cache={:?})",
            self.bench,
            self.split,
            self.ids.len(),
            self.cache.dir().display().to_string()
        )
    }
}

/// Opens split `split` of the shift benchmark folder `bench` in `frame`
/// (other keyword arguments: `NormalizerConfig` fields, as `normalize`
/// takes them). With `build` (the default) the split's samples are
/// normalized into `bench/cache/` where missing — by one process at a time,
/// so of several workers or ranks one builds and the others then read; with
/// `build=False` a split whose cache is incomplete raises `ValueError`
/// naming the frame and the caches that exist.
#[pyfunction]
#[pyo3(signature = (bench, split, frame="frenet", build=true, progress=false, **config))]
pub(crate) fn open_store(
    py: Python<'_>,
    bench: PathBuf,
    split: &str,
    frame: &str,
    build: bool,
    progress: bool,
    config: Option<&Bound<'_, PyDict>>,
) -> PyResult<PySampleStore> {
    let cfg = config_of(py, frame, config)?;
    if !bench.join("manifest.json").is_file() {
        return Err(value_error(format!(
            "{}: not a shift benchmark folder (no manifest.json; make one with `frenetshift split`)",
            bench.display()
        )));
    }
    let (manifest, _) = shift::bench::open_manifest(&bench).map_err(value_error)?;
    let entries = entries_of(&manifest, split)?;
    if entries.is_empty() {
        return Err(value_error(format!(
            "split '{split}' of {} holds no scenario",
            bench.display()
        )));
    }
    let split_name = split.to_string();
    let result = py.detach(|| -> Result<(Cache, usize), String> {
        shift::inputs::verify(&manifest, &bench.join("manifest.json"))
            .map_err(|e| e.to_string())?;
        let (kind, read) =
            shift::bench::reader(&manifest, &entries, &format!("the {split_name} split"))
                .map_err(|e| e.to_string())?;
        let key = prep::cache::read_key(kind, &read);
        let root = bench.join("cache");
        let pairs: Vec<(&str, &Path)> = entries
            .iter()
            .map(|e| (e.id.as_str(), Path::new(&e.file)))
            .collect();
        if !build {
            return ready_cache(&root, &cfg, &key, &pairs).map(|c| (c, 0));
        }
        let cache = Cache::open_read(&root, &cfg, &key).map_err(|e| e.to_string())?;
        let report = prep::cache::build(&pairs, kind, &read, &cfg, &cache, progress)
            .map_err(|e| e.to_string())?;
        Ok((cache, report.written))
    });
    let (cache, written) = result.map_err(value_error)?;
    let ids: Vec<String> = entries.iter().map(|e| e.id.clone()).collect();
    Ok(PySampleStore {
        paths: ids.iter().map(|id| cache.sample_path(id)).collect(),
        cache,
        bench: bench.display().to_string(),
        split: split.to_string(),
        ids,
        domains: entries.iter().map(|e| e.domain as i64).collect(),
        frame: cfg.frame.as_str(),
        written,
    })
}

/// The cache folder of `config` under `root` when it holds every sample of
/// `pairs`; else why not, naming the frame and the frames cached there.
fn ready_cache(
    root: &Path,
    config: &prep::NormalizerConfig,
    key: &str,
    pairs: &[(&str, &Path)],
) -> Result<Cache, String> {
    let name = prep::cache::folder_name(config, key);
    let frames = || {
        let mut found: Vec<String> = prep::cache::folders(root)
            .map(|f| {
                f.iter()
                    .filter_map(|c| c.config().ok())
                    .map(|c| c.frame.as_str().to_string())
                    .collect()
            })
            .unwrap_or_default();
        found.sort();
        found.dedup();
        if found.is_empty() {
            "none".to_string()
        } else {
            found.join(", ")
        }
    };
    let cache = Cache::open_dir(&root.join(&name)).map_err(|_| {
        format!(
            "the cache in {} was not built for frame '{}' with this config (frames built: {}); pass build=True",
            root.display(),
            config.frame.as_str(),
            frames()
        )
    })?;
    if let Some((id, _)) = pairs
        .iter()
        .find(|(id, _)| !cache.sample_path(id).is_file())
    {
        return Err(format!(
            "the cache {} lacks the sample of scenario {id:?} (and perhaps more); pass build=True",
            cache.dir().display()
        ));
    }
    Ok(cache)
}

/// Pads `samples` (a list of `Sample`) into one batch: the dict `SampleStore.batch` returns.
#[pyfunction]
pub(crate) fn collate<'py>(
    py: Python<'py>,
    samples: Vec<PyRef<'py, PySample>>,
) -> PyResult<Bound<'py, PyDict>> {
    let refs: Vec<&prep::Sample> = samples.iter().map(|s| s.inner()).collect();
    let batch = Batch::collate(&refs).map_err(value_error)?;
    batch_dict(py, batch)
}

fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    values: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(ArrayD::from_shape_vec(IxDyn(shape), values)
        .map_err(value_error)?
        .into_pyarray(py)
        .into_any())
}

/// Where [`fill`] puts a batch's arrays.
trait Sink {
    /// One array, row-major, of `shape`.
    fn put<T: Dtype>(&mut self, name: &str, values: Vec<T>, shape: &[usize]) -> PyResult<()>;
}

/// The numpy dtype name of an element type.
trait Dtype: numpy::Element + bytemuck::NoUninit + Send + Sync {
    const NAME: &'static str;
}

macro_rules! dtype {
    ($($t:ty => $n:literal),*) => { $(impl Dtype for $t { const NAME: &'static str = $n; })* };
}
dtype!(f32 => "float32", f64 => "float64", i64 => "int64", i8 => "int8", u8 => "uint8", bool => "bool");

/// Arrays as numpy arrays in a dict.
struct DictSink<'py> {
    py: Python<'py>,
    dict: Bound<'py, PyDict>,
}

impl Sink for DictSink<'_> {
    fn put<T: Dtype>(&mut self, name: &str, values: Vec<T>, shape: &[usize]) -> PyResult<()> {
        self.dict.set_item(name, array(self.py, values, shape)?)
    }
}

/// A typed array's bytes.
trait Bytes: Send + Sync {
    fn bytes(&self) -> &[u8];
}

impl<T: bytemuck::NoUninit + Send + Sync> Bytes for Vec<T> {
    fn bytes(&self) -> &[u8] {
        bytemuck::cast_slice(self)
    }
}

/// One array of a packed batch: where it goes in the buffer.
struct PackedArray {
    name: String,
    dtype: &'static str,
    shape: Vec<usize>,
    /// Byte offset in the buffer (8-byte aligned).
    offset: usize,
    bytes: Box<dyn Bytes>,
}

/// A batch's arrays laid out in one byte buffer (each at an 8-byte aligned
/// offset), kept as they are until [`PackSink::write`] copies them once into
/// the buffer: what crosses from a DataLoader worker as one shared-memory block.
#[derive(Default)]
struct PackSink {
    arrays: Vec<PackedArray>,
    /// Bytes the buffer needs.
    total: usize,
}

impl PackSink {
    /// Copies every array to its offset in `out` (at least `total` bytes;
    /// alignment gaps are zeroed).
    fn write(&self, out: &mut [u8]) {
        let mut end = 0;
        for a in &self.arrays {
            let raw = a.bytes.bytes();
            out[end..a.offset].fill(0);
            out[a.offset..a.offset + raw.len()].copy_from_slice(raw);
            end = a.offset + raw.len();
        }
    }
}

impl Sink for PackSink {
    fn put<T: Dtype>(&mut self, name: &str, values: Vec<T>, shape: &[usize]) -> PyResult<()> {
        let offset = self.total.div_ceil(8) * 8;
        self.total = offset + std::mem::size_of_val(values.as_slice());
        self.arrays.push(PackedArray {
            name: name.to_string(),
            dtype: T::NAME,
            shape: shape.to_vec(),
            offset,
            bytes: Box::new(values),
        });
        Ok(())
    }
}

fn put_edges(sink: &mut impl Sink, name: &str, e: EdgeList) -> PyResult<()> {
    let n = e.edges.len();
    let flat: Vec<i64> = e.edges.into_iter().flatten().collect();
    sink.put(name, flat, &[n, 2])?;
    let m = e.offsets.len();
    sink.put(&format!("{name}_offsets"), e.offsets, &[m])
}

/// The batch as a dict of numpy arrays (names and shapes: [`Batch`]'s).
fn batch_dict<'py>(py: Python<'py>, b: Batch) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("scenario_id", PyList::new(py, &b.scenario_id)?)?;
    dict.set_item("city", PyList::new(py, &b.city)?)?;
    let mut sink = DictSink { py, dict };
    fill(&mut sink, b)?;
    Ok(sink.dict)
}

/// Every array of the batch into `sink` (names and shapes: [`Batch`]'s).
fn fill(sink: &mut impl Sink, b: Batch) -> PyResult<()> {
    let BatchDims {
        batch,
        agents,
        obs,
        pred,
        vectors,
        lanes,
        paths,
        path_points,
    } = b.dims;
    sink.put("agent_history", b.agent_history, &[batch, agents, obs, 2])?;
    sink.put(
        "agent_history_mask",
        b.agent_history_mask,
        &[batch, agents, obs],
    )?;
    sink.put("agent_future", b.agent_future, &[batch, agents, pred, 2])?;
    sink.put(
        "agent_future_mask",
        b.agent_future_mask,
        &[batch, agents, pred],
    )?;
    sink.put("agent_mask", b.agent_mask, &[batch, agents])?;
    sink.put("has_future", b.has_future, &[batch])?;
    sink.put("focal_heading", b.focal_heading, &[batch, obs])?;
    sink.put("focal_heading_mask", b.focal_heading_mask, &[batch])?;
    sink.put("lane_vectors", b.lane_vectors, &[batch, vectors, 4])?;
    sink.put("lane_vector_mask", b.lane_vector_mask, &[batch, vectors])?;
    sink.put("lane_of_vector", b.lane_of_vector, &[batch, vectors])?;
    sink.put("lane_mask", b.lane_mask, &[batch, lanes])?;
    sink.put("lane_id", b.lane_id, &[batch, lanes])?;
    sink.put(
        "lane_is_intersection",
        b.lane_is_intersection,
        &[batch, lanes],
    )?;
    sink.put("lane_turn", b.lane_turn, &[batch, lanes])?;
    sink.put(
        "lane_has_traffic_control",
        b.lane_has_traffic_control,
        &[batch, lanes],
    )?;
    put_edges(sink, "lane_successors", b.lane_successors)?;
    put_edges(sink, "lane_predecessors", b.lane_predecessors)?;
    put_edges(sink, "lane_left", b.lane_left)?;
    put_edges(sink, "lane_right", b.lane_right)?;
    let t = b.transform;
    sink.put("frame_kind", t.kind, &[batch])?;
    sink.put("origin", t.origin, &[batch, 2])?;
    sink.put("heading_rad", t.heading_rad, &[batch])?;
    sink.put("path_xy", t.path_xy, &[batch, paths, path_points, 2])?;
    sink.put("path_len", t.path_len, &[batch, paths])?;
    sink.put("path_s_offset", t.s_offset, &[batch, paths])?;
    sink.put("path_score", t.path_score, &[batch, paths])?;
    sink.put("projection", t.projection, &[batch])?;
    sink.put("fallback", t.fallback, &[batch])?;
    Ok(())
}

fn flat<'py, T: numpy::Element + Copy>(
    a: &Bound<'py, PyAny>,
    name: &str,
    ndim: usize,
) -> PyResult<(Vec<T>, Vec<usize>)> {
    let arr = a.cast::<numpy::PyArrayDyn<T>>().map_err(|_| {
        value_error(format!(
            "{name} must be a numpy array of {} (convert with .numpy() / np.asarray)",
            std::any::type_name::<T>()
        ))
    })?;
    let ro = arr.readonly();
    let view = ro.as_array();
    if view.ndim() != ndim {
        return Err(value_error(format!(
            "{name} must be {ndim}-D, got shape {:?}",
            view.shape()
        )));
    }
    Ok((view.iter().copied().collect(), view.shape().to_vec()))
}

/// Sample-frame modes `[B, K, T, 2]` → city frame (float64, same shape), each
/// sample by its own transform: the batch's `frame_kind` (uint8 `[B]`),
/// `origin` (float64 `[B, 2]`), `heading_rad` (float64 `[B]`), `path_xy`
/// (float64 `[B, P, M, 2]`), `path_len` (int64 `[B, P]`), `path_s_offset`
/// (float64 `[B, P]`) and `projection` (uint8 `[B]`); equal bit for bit to
/// `Sample.denormalize` of each sample.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
pub(crate) fn denormalize_batch<'py>(
    py: Python<'py>,
    frame_kind: &Bound<'py, PyAny>,
    origin: &Bound<'py, PyAny>,
    heading_rad: &Bound<'py, PyAny>,
    path_xy: &Bound<'py, PyAny>,
    path_len: &Bound<'py, PyAny>,
    path_s_offset: &Bound<'py, PyAny>,
    projection: &Bound<'py, PyAny>,
    modes: FloatArray<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let (kind, _) = flat::<u8>(frame_kind, "frame_kind", 1)?;
    let (origin, _) = flat::<f64>(origin, "origin", 2)?;
    let (heading_rad, _) = flat::<f64>(heading_rad, "heading_rad", 1)?;
    let (path_xy, path_shape) = flat::<f64>(path_xy, "path_xy", 4)?;
    let (path_len, _) = flat::<i64>(path_len, "path_len", 2)?;
    let (s_offset, _) = flat::<f64>(path_s_offset, "path_s_offset", 2)?;
    let (projection, _) = flat::<u8>(projection, "projection", 1)?;
    let view = modes.as_array();
    let shape = view.shape().to_vec();
    let [b, k, t, 2] = shape.as_slice() else {
        return Err(value_error(format!(
            "modes must have shape [B, K, T, 2], got {shape:?}"
        )));
    };
    let (b, k, t) = (*b, *k, *t);
    if path_shape[0] != b || kind.len() != b {
        return Err(value_error(format!(
            "modes hold {b} samples, the batch's transform {}",
            kind.len()
        )));
    }
    let values: Vec<f64> = view.iter().copied().collect();
    let tf = BatchTransform {
        kind,
        origin,
        heading_rad,
        path_xy,
        path_len,
        s_offset,
        projection,
        ..Default::default()
    };
    let dims = BatchDims {
        batch: b,
        paths: path_shape[1],
        path_points: path_shape[2],
        ..Default::default()
    };
    let city = py
        .detach(|| prep::collate::denormalize(&tf, dims, &values, k, t))
        .map_err(value_error)?;
    array(py, city, &[b, k, t, 2])
}
