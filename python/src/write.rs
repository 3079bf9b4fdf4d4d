//! Making stores: `convert` (a volume file into a store file), `from_array` (a numpy volume
//! bricked in memory behind a renderer) and `write_store` (a numpy volume into a store file),
//! and the PNG encoder `show()` uses. Their Python halves (`brickcast/__init__.py`) hold the
//! signatures, whose defaults are the store crate's (`DEFAULT_BRICK`, `DEFAULT_HALO`, exported
//! by `lib.rs`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use brickcast_exec::Renderer;
use brickcast_formats::{ByteOrder, InputOptions};
use brickcast_store::{
    check_output, store_in_memory, write_store_file, Levels, Storage, VolumeMeta, VolumeSource,
    VoxelType, WriteOptions,
};
use numpy::{PyReadonlyArray1, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyString};

use crate::errors::{exec_error, input_error, write_error};
use crate::interrupt;
use crate::renderer::{session, PyRenderer};

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// A byte count: an int, or a string such as `"256MiB"` (the CLI's `--memory`).
pub fn parse_memory(v: &Bound<'_, PyAny>) -> PyResult<u64> {
    if let Ok(s) = v.cast::<PyString>() {
        let s = s.to_cow()?;
        return brickcast_exec::parse_byte_size(&s)
            .map_err(|e| value_error(format!("memory `{s}`: {e}")));
    }
    let n: i128 = v.extract().map_err(|_| {
        PyTypeError::new_err("memory: expected an int (bytes) or a string such as \"256MiB\"")
    })?;
    if n <= 0 || n > u64::MAX as i128 {
        return Err(value_error(format!(
            "memory {n}: must be a positive number of bytes"
        )));
    }
    Ok(n as u64)
}

/// `levels="auto"` (or `None`) or a number of coarser levels.
fn levels(v: Option<&Bound<'_, PyAny>>) -> PyResult<Levels> {
    let Some(v) = v else {
        return Ok(Levels::Auto);
    };
    if let Ok(s) = v.cast::<PyString>() {
        return s
            .to_cow()?
            .parse::<Levels>()
            .map_err(|e| value_error(format!("levels: {e}")));
    }
    let n: i64 = v
        .extract()
        .map_err(|_| PyTypeError::new_err("levels: expected \"auto\" or a number"))?;
    u32::try_from(n)
        .map(Levels::Count)
        .map_err(|_| value_error(format!("levels {n}: expected \"auto\" or a number ≥ 0")))
}

/// Input options from keyword arguments: `dims` (x, y, z), `dtype`, `spacing`, `byte_order`
/// ("little"/"big"), `zarr_level`, `channel`, `channels` (`"all"` or a list of channels: an
/// OME-Zarr image read in place as one image of several channels), `time`, `series`.
pub fn input_options(kw: Option<&Bound<'_, PyDict>>) -> PyResult<InputOptions> {
    let mut o = InputOptions::default();
    let Some(kw) = kw else { return Ok(o) };
    for (k, v) in kw.iter() {
        let key: String = k.extract()?;
        if v.is_none() {
            continue;
        }
        match key.as_str() {
            "dims" => o.raw.dims = Some(v.extract()?),
            "dtype" => {
                let name: String = match v.cast::<PyString>() {
                    Ok(s) => s.to_cow()?.into_owned(),
                    Err(_) => v
                        .py()
                        .import("numpy")?
                        .getattr("dtype")?
                        .call1((&v,))?
                        .getattr("name")?
                        .extract()?,
                };
                o.raw.voxel_type = Some(name.parse::<VoxelType>().map_err(value_error)?);
            }
            "spacing" => o.raw.spacing = Some(v.extract()?),
            "byte_order" => {
                let s: String = v.extract()?;
                o.raw.byte_order = s.parse::<ByteOrder>().map_err(value_error)?;
            }
            "zarr_level" => o.zarr_level = v.extract()?,
            "channel" => o.channel = Some(v.extract()?),
            "channels" => {
                o.channels = Some(match v.extract::<String>() {
                    Ok(s) if s == "all" => brickcast_formats::Channels::All,
                    Ok(s) => {
                        return Err(value_error(format!(
                            "channels {s:?}: expected \"all\" or a list of channels"
                        )))
                    }
                    Err(_) => brickcast_formats::Channels::These(v.extract().map_err(|_| {
                        PyTypeError::new_err("channels: expected \"all\" or a list of ints")
                    })?),
                })
            }
            "time" => o.time = Some(v.extract()?),
            "series" => o.series = Some(v.extract()?),
            other => {
                return Err(PyTypeError::new_err(format!(
                    "unexpected keyword argument `{other}` (input options: dims, dtype, spacing, \
                     byte_order, zarr_level, channel, channels, time, series)"
                )))
            }
        }
    }
    Ok(o)
}

/// Native half of `brickcast.convert` (whose defaults and documentation are in
/// `brickcast/__init__.py`, beside `from_array`'s and `write_store`'s).
#[pyfunction]
#[pyo3(signature = (src, dst, brick, halo, levels, progress, **raw_options))]
#[allow(clippy::too_many_arguments)]
pub fn convert_native<'py>(
    py: Python<'py>,
    src: PathBuf,
    dst: PathBuf,
    brick: u32,
    halo: u32,
    levels: Option<Bound<'py, PyAny>>,
    progress: Option<Bound<'py, PyAny>>,
    raw_options: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let raw = input_options(raw_options)?;
    let opts = WriteOptions {
        brick,
        halo,
        levels: self::levels(levels.as_ref())?,
        ..WriteOptions::default()
    };
    check_output(&dst, "store").map_err(|e| {
        let msg = e.to_string();
        let io = e.into_io();
        if io.kind() == std::io::ErrorKind::NotFound {
            pyo3::exceptions::PyFileNotFoundError::new_err(msg)
        } else {
            PyValueError::new_err(msg)
        }
    })?;
    let mut source = brickcast_formats::open(&src, &raw).map_err(input_error)?;
    // What the reader noted (a rotation it did not apply, DICOM files it skipped) is a
    // UserWarning, as `brickcast convert` prints it as a note.
    for note in source.notes() {
        let msg = std::ffi::CString::new(format!("{}: {note}", src.display()))
            .unwrap_or_else(|_| c"a note with a NUL byte".into());
        PyErr::warn(
            py,
            &py.get_type::<pyo3::exceptions::PyUserWarning>(),
            &msg,
            1,
        )?;
    }
    write_file(py, &dst, &mut *source, opts, progress)
}

/// Writes `source` into the store file `dst` on a worker thread, calling `progress` (with the
/// GIL) per slice; Ctrl-C or an exception from `progress` stops it, leaving nothing.
fn write_file<'py>(
    py: Python<'py>,
    dst: &std::path::Path,
    source: &mut (dyn VolumeSource + Send),
    opts: WriteOptions,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let cancel = AtomicBool::new(false);
    let failed: Mutex<Option<PyErr>> = Mutex::new(None);
    let progress = progress.map(Bound::unbind);
    let result = interrupt::run(py, &|| cancel.store(true, Ordering::SeqCst), || {
        let mut report = |done: u64, total: u64| {
            let Some(cb) = &progress else { return };
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            Python::attach(|py| {
                if let Err(e) = cb.call1(py, (done, total)) {
                    *failed.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
                    cancel.store(true, Ordering::SeqCst);
                }
            });
        };
        write_store_file(dst, source, opts, &mut report, &cancel)
    })?;
    if let Some(e) = failed.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let summary = result.map_err(write_error)?;
    let d = PyDict::new(py);
    d.set_item("path", dst.to_string_lossy())?;
    d.set_item("bricks", summary.header.brick_count)?;
    d.set_item("bytes", summary.file_bytes)?;
    d.set_item("levels", summary.header.level_count)?;
    Ok(d)
}

/// A numpy volume's bytes as a volume source, read in place (no copy).
struct SliceSource<'a> {
    meta: VolumeMeta,
    bytes: &'a [u8],
    next: usize,
}

impl VolumeSource for SliceSource<'_> {
    fn meta(&self) -> &VolumeMeta {
        &self.meta
    }
    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), brickcast_store::InputError> {
        let n = buf.len();
        buf.copy_from_slice(&self.bytes[self.next..self.next + n]);
        self.next += n;
        Ok(())
    }
}

/// The volume `bytes` (little-endian voxels of `dtype`, C order (z, y, x) of `shape`) as a
/// source.
fn slice_source<'a>(
    bytes: &'a PyReadonlyArray1<'_, u8>,
    shape: (u64, u64, u64),
    dtype: &str,
    spacing: [f64; 3],
    origin: [f64; 3],
) -> PyResult<SliceSource<'a>> {
    let voxel_type: VoxelType = dtype.parse().map_err(|_| {
        value_error(format!(
            "dtype {dtype}: brickcast volumes are uint8, uint16, int16 or float32"
        ))
    })?;
    let (nz, ny, nx) = shape;
    let slice = bytes.as_slice()?;
    let want = nx
        .checked_mul(ny)
        .and_then(|v| v.checked_mul(nz))
        .and_then(|v| v.checked_mul(voxel_type.size() as u64));
    if want != Some(slice.len() as u64) || bytes.ndim() != 1 {
        return Err(value_error("the array's bytes do not match its shape"));
    }
    Ok(SliceSource {
        meta: VolumeMeta {
            dims: [nx, ny, nz],
            voxel_type,
            spacing,
            origin,
        },
        bytes: slice,
        next: 0,
    })
}

/// Native half of `brickcast.from_array` (which checks and normalises the array).
#[pyfunction]
#[pyo3(signature = (data, shape, dtype, spacing, origin, brick, halo, levels, memory, threads, readers))]
#[allow(clippy::too_many_arguments)]
pub fn from_array_native(
    py: Python<'_>,
    data: PyReadonlyArray1<'_, u8>,
    shape: (u64, u64, u64),
    dtype: &str,
    spacing: [f64; 3],
    origin: [f64; 3],
    brick: u32,
    halo: u32,
    levels: Option<Bound<'_, PyAny>>,
    memory: Option<Bound<'_, PyAny>>,
    threads: Option<usize>,
    readers: Option<usize>,
) -> PyResult<PyRenderer> {
    let session = session(memory.as_ref(), threads, readers)?;
    let opts = WriteOptions {
        brick,
        halo,
        levels: self::levels(levels.as_ref())?,
        ..WriteOptions::default()
    };
    let mut source = slice_source(&data, shape, dtype, spacing, origin)?;
    let renderer = interrupt::run(py, &|| {}, || {
        let store = store_in_memory("array".as_ref(), &mut source, opts)?;
        let storage: Box<dyn Storage> = Box::new(
            store
                .into_storage()
                .expect("a store just opened has no other views"),
        );
        let store = brickcast_store::Store::from_storage(storage)?;
        Renderer::new(store, session)
    })?
    .map_err(exec_error)?;
    Ok(PyRenderer::new(renderer))
}

/// Native half of `brickcast.write_store`.
#[pyfunction]
#[pyo3(signature = (data, shape, dtype, path, spacing, origin, brick, halo, levels, progress))]
#[allow(clippy::too_many_arguments)]
pub fn write_store_native<'py>(
    py: Python<'py>,
    data: PyReadonlyArray1<'py, u8>,
    shape: (u64, u64, u64),
    dtype: &str,
    path: PathBuf,
    spacing: [f64; 3],
    origin: [f64; 3],
    brick: u32,
    halo: u32,
    levels: Option<Bound<'py, PyAny>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = WriteOptions {
        brick,
        halo,
        levels: self::levels(levels.as_ref())?,
        ..WriteOptions::default()
    };
    let mut source = slice_source(&data, shape, dtype, spacing, origin)?;
    write_file(py, &path, &mut source, opts, progress)
}

/// PNG bytes of an (H, W, 4) uint8 RGBA image (what ``brickcast.show`` displays).
#[pyfunction]
pub fn encode_png<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
) -> PyResult<Bound<'py, PyBytes>> {
    let shape = image.shape();
    let (h, w, c) = (shape[0], shape[1], shape[2]);
    if c != 4 {
        return Err(value_error(format!(
            "image of shape ({h}, {w}, {c}): expected (H, W, 4) RGBA"
        )));
    }
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(value_error("image too large for PNG"));
    };
    let pixels = image.as_array().iter().copied().collect::<Vec<u8>>();
    let mut out = Vec::new();
    brickcast_render::encode_png(&mut out, w32, h32, 4, &pixels)
        .map_err(|e| value_error(format!("PNG encoding failed: {e}")))?;
    Ok(PyBytes::new(py, &out))
}
