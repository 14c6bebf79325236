//! `import frenetshift`: Frenét+ inside any PyTorch pipeline.
//!
//! The transform ([`PyReferencePath`]), the dataset readers ([`read_scenario`],
//! [`read_dir`]), the normalization ([`normalize`] → [`PySample`] with its exact
//! inverse), the metrics ([`metrics`], the same code as `frenetshift eval`), and
//! the benchmark ([`load_benchmark`], [`evaluate`]). Every array call copies its
//! input once, releases the GIL and loops in Rust; any float array (C or F
//! order, float32 or float64, or a nested list) is accepted. Bad input raises
//! `ValueError` with the Rust message; nothing returns NaN.

mod arrays;
mod bench;
mod path;
mod sample;
mod scenario;
mod store;

use pyo3::prelude::*;

use bench::{evaluate, load_benchmark, metrics};
use path::PyReferencePath;
use sample::{PySample, normalize};
use scenario::{PyScenario, PyScenarioIter, list_files, read_dir, read_scenario};
use store::{PySampleStore, collate, denormalize_batch, open_store};

/// The native module, `frenetshift._native`; the package `frenetshift`
/// (`python/frenetshift/__init__.py`) re-exports it and adds `frenetshift.torch`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyReferencePath>()?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PyScenarioIter>()?;
    m.add_class::<PySample>()?;
    m.add_class::<PySampleStore>()?;
    m.add_function(wrap_pyfunction!(open_store, m)?)?;
    m.add_function(wrap_pyfunction!(collate, m)?)?;
    m.add_function(wrap_pyfunction!(denormalize_batch, m)?)?;
    m.add_function(wrap_pyfunction!(read_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(read_dir, m)?)?;
    m.add_function(wrap_pyfunction!(list_files, m)?)?;
    m.add_function(wrap_pyfunction!(normalize, m)?)?;
    m.add_function(wrap_pyfunction!(metrics, m)?)?;
    m.add_function(wrap_pyfunction!(load_benchmark, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    Ok(())
}

/// The extension's allocator: samples decode into many small vectors, which
/// mimalloc serves faster than the system allocator.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;
