//! The `brickcast._brickcast` extension module: brickcast's long-lived renderer, conversion
//! and store writing for Python, numpy in and out (the Python package `brickcast` re-exports
//! it; `python/brickcast/_brickcast.pyi` is its typed surface).
//!
//! Everything renders through `brickcast_exec::Renderer` — the same code path as the CLI, so
//! an image equals the CLI's PNG for the same options, bit for bit. Long calls (rendering,
//! converting, writing, reading regions) run without the GIL on a worker thread while the
//! calling thread polls for signals, so Ctrl-C raises `KeyboardInterrupt` within a fraction of
//! a second and other Python threads keep running.

mod errors;
mod frame;
mod interrupt;
mod renderer;
mod write;

use pyo3::prelude::*;

/// brickcast's native core (use the `brickcast` package, which re-exports it).
#[pymodule]
fn _brickcast(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("StoreError", py.get_type::<errors::StoreError>())?;
    m.add_class::<renderer::PyRenderer>()?;
    m.add_class::<renderer::Progressive>()?;
    m.add_function(wrap_pyfunction!(renderer::open, m)?)?;
    m.add_function(wrap_pyfunction!(write::convert_native, m)?)?;
    m.add_function(wrap_pyfunction!(write::from_array_native, m)?)?;
    m.add_function(wrap_pyfunction!(write::write_store_native, m)?)?;
    m.add_function(wrap_pyfunction!(write::encode_png, m)?)?;
    m.add("TRANSFER_FUNCTIONS", brickcast_render::NAMED_MAPS.to_vec())?;
    // The defaults of `convert`, `from_array` and `write_store` (`brickcast convert`'s).
    m.add("DEFAULT_BRICK", brickcast_store::DEFAULT_BRICK)?;
    m.add("DEFAULT_HALO", brickcast_store::DEFAULT_HALO)?;
    m.add("MIN_SHADING_HALO", brickcast_exec::MIN_SHADING_HALO)?;
    // The package's one version: python/Cargo.toml's, which maturin also writes into the
    // wheel's metadata (pyproject.toml: `dynamic = ["version"]`).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
