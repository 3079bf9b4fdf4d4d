//! The library's errors as Python exceptions, each with the library's one-line message:
//! `FileNotFoundError` for a path that does not exist, `ValueError` for bad arguments,
//! `brickcast.StoreError` (an `OSError`) for corrupt or unreadable stores and inputs,
//! `MemoryError` when memory for an image or region cannot be had.

use std::io;

use brickcast_exec::ExecError;
use brickcast_render::RenderError;
use brickcast_store::{InputError, RegionError, StoreError as LibStoreError, WriteError};
use pyo3::exceptions::{
    PyFileNotFoundError, PyKeyboardInterrupt, PyMemoryError, PyOSError, PyRuntimeError,
    PyValueError,
};
use pyo3::PyErr;

pyo3::create_exception!(
    brickcast,
    StoreError,
    PyOSError,
    "A store or input volume is corrupt or cannot be read (an OSError); the message is the \
     library's one line naming the file and what is wrong."
);

/// An I/O error as the exception its kind calls for.
fn io_error(kind: io::ErrorKind, msg: String) -> PyErr {
    if kind == io::ErrorKind::NotFound {
        PyFileNotFoundError::new_err(msg)
    } else {
        StoreError::new_err(msg)
    }
}

pub fn store_error(e: LibStoreError) -> PyErr {
    let msg = e.to_string();
    match &e {
        LibStoreError::Io { source, .. } => io_error(source.kind(), msg),
        LibStoreError::NoSuchLevel { .. } => PyValueError::new_err(msg),
        _ => StoreError::new_err(msg),
    }
}

pub fn input_error(e: InputError) -> PyErr {
    let msg = e.to_string();
    match &e {
        InputError::Io { source, .. } => io_error(source.kind(), msg),
        // Missing or bad geometry options (dims, dtype, spacing) are arguments.
        InputError::Geometry { .. } => PyValueError::new_err(msg),
        _ => StoreError::new_err(msg),
    }
}

pub fn render_error(e: RenderError) -> PyErr {
    let msg = e.to_string();
    match &e {
        RenderError::ImageMemory { .. } => PyMemoryError::new_err(msg),
        RenderError::TransferFile { .. } | RenderError::Output { .. } | RenderError::Png { .. } => {
            PyOSError::new_err(msg)
        }
        _ => PyValueError::new_err(msg),
    }
}

pub fn exec_error(e: ExecError) -> PyErr {
    match e {
        ExecError::Store(e) => store_error(e),
        ExecError::Input(e) => input_error(e),
        ExecError::Write(e) => write_error(e),
        ExecError::Render(e) => render_error(e),
        ExecError::Invalid(_) | ExecError::ShadingHalo { .. } | ExecError::ImageMemory(_) => {
            PyValueError::new_err(e.to_string())
        }
        ExecError::Interrupted => PyKeyboardInterrupt::new_err("interrupted"),
        e => PyRuntimeError::new_err(e.to_string()),
    }
}

pub fn write_error(e: WriteError) -> PyErr {
    let msg = e.to_string();
    match e {
        WriteError::Input(e) => input_error(e),
        WriteError::Io { source, .. } => io_error(source.kind(), msg),
        WriteError::Geometry(_) | WriteError::Channels(_) => PyValueError::new_err(msg),
        WriteError::Alloc { .. } => PyMemoryError::new_err(msg),
        WriteError::Interrupted => PyKeyboardInterrupt::new_err("interrupted; nothing was written"),
        WriteError::Reopen(_) => PyRuntimeError::new_err(msg),
    }
}

pub fn region_error(e: RegionError) -> PyErr {
    let msg = e.to_string();
    match e {
        RegionError::Bounds { .. } => pyo3::exceptions::PyIndexError::new_err(msg),
        RegionError::Channel { .. } => PyValueError::new_err(msg),
        RegionError::Alloc { .. } => PyMemoryError::new_err(msg),
        RegionError::Store(e) => store_error(e),
    }
}
