//! `modlat._modlat`: the Python extension module over the Rust core (PyO3 +
//! rust-numpy). The Python package `modlat` (python/modlat/__init__.py)
//! converts every array argument to float64 / int64 first and re-exports
//! these functions and classes with their documentation; the type stubs are
//! python/modlat/__init__.pyi.
//!
//! Conventions: meshes are `(V, F)` pairs as pyFM and potpourri3d take them
//! (V: n × 3 float64, F: m × 3 int64, 0-based); per-vertex matrices are
//! n × m (rows are vertices); every long call releases the GIL and accepts
//! an optional `progress(task, done, total, detail)` callable, fed from the
//! `modlat_observe::Observer` events of the computation. Errors raise
//! `modlat.ModlatError` (a `ValueError`) carrying the Rust message with its
//! causes; unreadable files raise `OSError`.

mod convert;
mod module;
mod observe;
mod shapes;

use pyo3::prelude::*;

pyo3::create_exception!(
    _modlat,
    ModlatError,
    pyo3::exceptions::PyValueError,
    "An error of the Rust core (bad input, failed solve, ...), with its message and causes."
);

pyo3::create_exception!(
    _modlat,
    NumericalError,
    ModlatError,
    "A numerical failure of the Rust core: valid input and options, but a decomposition or an iterative \
     solver that failed at run time (an eigensolver that did not converge, a system singular at run time)."
);

/// The extension module.
#[pymodule]
fn _modlat(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ModlatError", m.py().get_type::<ModlatError>())?;
    m.add("NumericalError", m.py().get_type::<NumericalError>())?;
    m.add_function(wrap_pyfunction!(shapes::read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::write_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::spectrum, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::resolve_spec, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::descriptors, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::point_map, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::zoomout, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::nearest_point_map, m)?)?;
    m.add_function(wrap_pyfunction!(shapes::transfer_segmentation, m)?)?;
    m.add_function(wrap_pyfunction!(module::transfer, m)?)?;
    m.add_class::<module::PyShapeModule>()?;
    m.add_class::<module::PyCollection>()?;
    Ok(())
}
