//! `brickcast.Renderer`: one long-lived `brickcast_exec::Renderer` (a store, its brick cache
//! under the memory budget, render and reader threads) for Python.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use brickcast_exec::{
    CancelToken, FrameRequest, IoOptions, RenderStats, Renderer, SessionOptions, DEFAULT_READERS,
    MIN_SHADING_HALO,
};
use brickcast_formats::InputOptions;
use brickcast_render::Image;
use brickcast_store::{BrickData, MmapChoice, Storage, WriteOptions};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{exec_error, region_error};
use crate::frame::{FrameArgs, Output};
use crate::interrupt;
use crate::write::{input_options, parse_memory};

type LibRenderer = Renderer<Box<dyn Storage>>;

/// A 1-D array of a `Voxels`'s values: the vector itself when it owns them (regions always
/// do), a copy of a mapped view otherwise.
macro_rules! array {
    ($py:expr, $v:expr) => {{
        let v = $v;
        if v.is_mapped() {
            PyArray1::from_slice($py, &v)
        } else {
            PyArray1::from_vec($py, v.into_vec().unwrap_or_default())
        }
    }};
}

/// A renderer kept open on one volume: frames render from a brick cache shared by all of them
/// (bricks read for one view are there for the next), under the memory budget given to
/// ``brickcast.open``. Create one with ``brickcast.open(path)`` or
/// ``brickcast.from_array(array)``.
///
/// Coordinates follow the CLI: ``view``, ``up``, ``focus`` and ``crop`` are (x, y, z) in world
/// units (voxel index times spacing) or voxel coordinates (``crop``); numpy arrays of voxels
/// are indexed ``[z, y, x]``.
///
/// Thread-safe: frames from several threads render one after another. The GIL is released
/// while a frame renders; Ctrl-C interrupts it (``KeyboardInterrupt``).
#[pyclass(name = "Renderer", module = "brickcast", frozen)]
pub struct PyRenderer {
    inner: Arc<LibRenderer>,
    last: LastStats,
    /// The store's histogram and automatic range, computed by the first frame that needs it.
    defaults: OnceLock<brickcast_request::StoreDefaults>,
    /// What `_read_region` (the level arrays) has read: regions, bricks, stored bytes.
    regions: [AtomicU64; 3],
}

/// The last frame's stats and the range it mapped (`--stats-json`'s `tf_range`).
type LastStats = Arc<Mutex<Option<(RenderStats, [f64; 2])>>>;

impl PyRenderer {
    pub fn new(renderer: LibRenderer) -> PyRenderer {
        PyRenderer {
            inner: Arc::new(renderer),
            last: Arc::new(Mutex::new(None)),
            defaults: OnceLock::new(),
            regions: Default::default(),
        }
    }

    /// The store's defaults ([`brickcast_request::StoreDefaults`]), computed once.
    fn defaults(&self) -> PyResult<&brickcast_request::StoreDefaults> {
        if let Some(d) = self.defaults.get() {
            return Ok(d);
        }
        let store = self.inner.store();
        let hints = brickcast_request::range_hints(store.path(), &InputOptions::default());
        let d = brickcast_request::StoreDefaults::of(store, &hints)
            .map_err(crate::errors::store_error)?;
        Ok(self.defaults.get_or_init(|| d))
    }

    /// Gives `frame` the store's automatic range when its range is left to the store: what
    /// `brickcast render` does without `--tf-range`.
    fn resolve_range(
        &self,
        frame: &mut brickcast_exec::FrameRequest,
        origin: brickcast_request::RangeOrigin,
    ) -> PyResult<()> {
        if origin == brickcast_request::RangeOrigin::Auto {
            let [lo, hi] = self.defaults()?.tf_range();
            frame.range = Some(brickcast_render::ValueRange { lo, hi });
        }
        Ok(())
    }

    fn set_last(&self, stats: RenderStats, range: [f64; 2]) {
        *self.last.lock().unwrap_or_else(|p| p.into_inner()) = Some((stats, range));
    }
}

/// The session options from `open`'s keyword arguments.
pub fn session(
    memory: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
    readers: Option<usize>,
) -> PyResult<SessionOptions> {
    let memory = memory.map(parse_memory).transpose()?;
    if readers == Some(0) {
        return Err(PyValueError::new_err("readers must be at least 1"));
    }
    Ok(SessionOptions {
        memory,
        threads: threads.unwrap_or(0),
        readers: readers.unwrap_or(DEFAULT_READERS),
        // Frames from several Python threads render one after another; none cancels another.
        supersede: false,
    })
}

/// Opens a renderer on ``path``: a brickcast store (``.bcs``, or an ``http://`` URL of one), or
/// a volume file (raw, NRRD, NIfTI, MetaImage, and whatever else ``brickcast convert`` reads),
/// which is bricked in memory first (``brick`` voxels per side, a halo of 2 so that shading
/// works).
///
/// ``memory``: bytes bricks may occupy across frames (an int, or a string such as ``"256MiB"``);
/// ``None`` keeps every brick read. ``threads``: render threads (``None``: every core).
/// ``readers``: reader threads. Raw files need ``dims=(nx, ny, nz)`` and ``dtype``; the other
/// keyword arguments are ``convert``'s input options (``spacing``, ``byte_order``,
/// ``zarr_level``, ``channel``, ``time``, ``series``).
///
/// ``mmap``: bricks of a store file are read with ``pread`` by default. ``mmap=True``
/// memory-maps the file instead (bricks read in place from the page cache, no copy; not when
/// ``memory`` is smaller than the file), as ``brickcast render`` does. A mapped file must not be
/// changed in place while it is open: truncating or rewriting it can crash the process
/// (``SIGBUS``: a Jupyter kernel dies) or, for bricks already cached, go unnoticed.
/// brickcast's own writers write a new file and rename it over the old one, which is safe.
/// Unmapped, a store changed under an open renderer gives the original image or raises
/// ``brickcast.StoreError``.
///
/// An OME-Zarr image (a directory, or an ``http(s)://…/x.ome.zarr`` URL) is rendered in place:
/// bricks are assembled from its chunks as frames need them (no conversion), its own
/// multiscale datasets are the levels, and ``zarr_level``, ``channel`` and ``time`` select the
/// part rendered; ``channels="all"`` (or a list such as ``[0, 2]``) reads those channels as one
/// image of several channels (``render(channels=[…])`` then colours each). Its sidecar index (``brickcast index``) is used when one matches; without
/// one a ``UserWarning`` says how the default value range was chosen.
///
/// Raises ``FileNotFoundError`` when ``path`` does not exist, ``brickcast.StoreError`` (an
/// ``OSError``) when it is not a readable store or volume, ``ValueError`` for bad options.
#[pyfunction]
#[pyo3(signature = (path, memory=None, threads=None, readers=None, *, brick=32, mmap=false, **raw_options))]
#[allow(clippy::too_many_arguments)]
pub fn open(
    py: Python<'_>,
    path: PathBuf,
    memory: Option<&Bound<'_, PyAny>>,
    threads: Option<usize>,
    readers: Option<usize>,
    brick: u32,
    mmap: bool,
    raw_options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyRenderer> {
    let session = session(memory, threads, readers)?;
    let raw: InputOptions = input_options(raw_options)?;
    let write = WriteOptions {
        brick,
        halo: MIN_SHADING_HALO,
        ..WriteOptions::default()
    };
    // Mapped only when asked, and then as the CLI maps: not under a budget smaller than the
    // file (the request layer's one rule).
    let io = IoOptions {
        mmap: if brickcast_request::mmap_wanted(mmap, session.memory, &[path.as_path()]) {
            // SAFETY: the caller asked for a mapping with `mmap=True`, whose documented
            // condition (this docstring, `_brickcast.pyi`, python/README.md) is
            // `MmapChoice::auto`'s: the file is not modified or truncated while it is open.
            unsafe { MmapChoice::auto() }
        } else {
            MmapChoice::never()
        },
        ..IoOptions::default()
    };
    let cancel = CancelToken::new();
    let renderer = interrupt::run(py, &|| cancel.cancel(), || {
        let (store, _) = brickcast_request::open_input(&path, &raw, write, &io)?;
        Renderer::new(store, session)
    })?
    .map_err(exec_error)?;
    // What opening an OME-Zarr image in place noted (an index ignored, a value range guessed
    // without one) is a UserWarning, as the CLI prints it as a note.
    if let Some(src) = renderer.store().source() {
        for note in src.notes() {
            let msg =
                std::ffi::CString::new(note).unwrap_or_else(|_| c"a note with a NUL byte".into());
            PyErr::warn(
                py,
                &py.get_type::<pyo3::exceptions::PyUserWarning>(),
                &msg,
                1,
            )?;
        }
    }
    Ok(PyRenderer::new(renderer))
}

// `open`'s `brick=32` is written out so that `inspect.signature` shows it; it is the library's.
const _: () = assert!(brickcast_store::DEFAULT_BRICK == 32);

/// An image as Python wants it: RGBA8 pixels (the PNG's, grey and RGB expanded to RGBA), or the
/// float image. Computed without the GIL.
pub enum Pixels {
    Rgba8 {
        width: usize,
        height: usize,
        data: Vec<u8>,
    },
    Float(Image),
}

impl Pixels {
    pub fn of(image: Image, output: Output) -> Pixels {
        match output {
            Output::Float32 => Pixels::Float(image),
            Output::Rgba8 => Pixels::Rgba8 {
                width: image.width as usize,
                height: image.height as usize,
                data: image.to_rgba8(),
            },
        }
    }

    pub fn into_py(self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        match self {
            Pixels::Rgba8 {
                width,
                height,
                data,
            } => Ok(PyArray1::from_vec(py, data)
                .reshape([height, width, 4])?
                .into_any()
                .unbind()),
            Pixels::Float(image) => {
                let (w, h, c) = (image.width as usize, image.height as usize, image.channels);
                let a = PyArray1::from_vec(py, image.data);
                Ok(if c == 1 {
                    a.reshape([h, w])?.into_any().unbind()
                } else {
                    a.reshape([h, w, c])?.into_any().unbind()
                })
            }
        }
    }
}

/// One message of a progressive render's worker.
enum Pass {
    Image(u32, Pixels),
    Done(Box<Result<RenderStats, brickcast_exec::ExecError>>),
}

/// The iterator ``Renderer.render_progressive`` returns: ``(level, image)`` pairs, coarsest
/// level first, each a complete image of the requested size; the last is exactly
/// ``Renderer.render``'s image. Stopping early (``break``, or dropping the iterator) cancels
/// the passes still to come. The render runs on a worker thread without the GIL; waiting for
/// the next pass can be interrupted with Ctrl-C.
#[pyclass(module = "brickcast", frozen)]
pub struct Progressive {
    rx: crossbeam_channel::Receiver<Pass>,
    cancel: CancelToken,
    last: LastStats,
    /// The range the passes map.
    range: [f64; 2],
}

impl Drop for Progressive {
    fn drop(&mut self) {
        self.cancel.cancel();
    }
}

#[pymethods]
impl Progressive {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&self, py: Python<'_>) -> PyResult<Option<(u32, Py<PyAny>)>> {
        let cancel = self.cancel.clone();
        match interrupt::recv(py, &self.rx, &move || cancel.cancel())? {
            Some(Pass::Image(level, pixels)) => Ok(Some((level, pixels.into_py(py)?))),
            Some(Pass::Done(result)) => match *result {
                Ok(stats) => {
                    *self.last.lock().unwrap_or_else(|p| p.into_inner()) =
                        Some((stats, self.range));
                    Ok(None)
                }
                Err(e) => Err(exec_error(e)),
            },
            None => Ok(None),
        }
    }

    /// Stops the passes still to come (the iterator then ends).
    fn cancel(&self) {
        self.cancel.cancel();
    }
}

/// Renders one frame through `renderer` on a worker thread; Ctrl-C cancels it.
fn render_frame(
    py: Python<'_>,
    renderer: &LibRenderer,
    frame: &FrameRequest,
    output: Output,
) -> PyResult<(Pixels, RenderStats)> {
    let cancel = CancelToken::new();
    let started = Instant::now();
    let result = interrupt::run(py, &|| cancel.cancel(), || {
        renderer
            .render_from(frame, &cancel, started)
            .map(|(image, stats)| (Pixels::of(image, output), stats))
    })?;
    result.map_err(|e| match e {
        brickcast_exec::ExecError::Interrupted => PyKeyboardInterrupt::new_err("interrupted"),
        e => exec_error(e),
    })
}

fn dict_of_json(py: Python<'_>, json: &str) -> PyResult<Py<PyAny>> {
    Ok(py.import("json")?.call_method1("loads", (json,))?.unbind())
}

/// Writes the `#[pymethods]` block of `Renderer`: `render` and `render_progressive` from one
/// list of keyword arguments (name: type = default) and one text signature — what `help()` and
/// `inspect.signature` show, checked against the stub `_brickcast.pyi` and against the real
/// defaults by python/tests/test_package.py — followed by the other methods as given. PyO3's
/// attributes take literals only, so the two methods can share them only through a macro that
/// writes the whole block. Both hand one `FrameArgs` to `FrameArgs::build`, the one path from
/// keyword arguments to a frame.
macro_rules! renderer_methods {
    (
        text_signature = $text:literal;
        options = { $($name:ident: $ty:ty = $default:expr),+ $(,)? }
        $($rest:tt)*
    ) => {
        #[pymethods]
        impl PyRenderer {
            /// Renders one frame and returns it as a numpy array.
            ///
            /// The image is ``(H, W, 4)`` ``uint8`` RGBA (``dtype=None``, or ``"uint8"``) — the
            /// pixels of the PNG that ``brickcast render`` writes for the same options, bit for
            /// bit (grey and opaque RGB images come as RGBA with alpha 255).
            /// ``dtype="float32"`` returns the float image instead, as ``--out-npy`` writes it:
            /// ``(H, W)`` for grey, ``(H, W, 4)`` premultiplied RGBA, or ``(H, W, 3)`` over a
            /// background.
            ///
            /// Camera: ``view`` (direction from the camera into the volume) and ``up`` are
            /// (x, y, z); ``size=(width, height)``; ``zoom`` (2 shows half as much); ``focus``
            /// (the point looked at, world units; default the centre); ``azimuth``/``elevation``
            /// (degrees, turning about the focus); ``crop=(x0, x1, y0, y1, z0, z1)`` (voxel
            /// coordinates); ``perspective`` (field of view in degrees; default orthographic).
            /// ``step``: sample distance in voxels.
            ///
            /// Classification: ``tf`` is a preset name (``brickcast.TRANSFER_FUNCTIONS``;
            /// ``None``: ``"linear"``, the CLI's default), a transfer-function file, an
            /// ``(N, 4)`` array of RGBA control points spread evenly over ``tf_range`` (or
            /// ``(N, 5)`` rows ``s, r, g, b, a``), or a colormap object (anything callable on
            /// values in [0, 1] returning RGBA rows, e.g. a matplotlib colormap: its alpha is the
            /// opacity). ``tf_range=(lo, hi)``: the values mapped to [0, 1]; ``"auto"`` (the
            /// default, also over a file's range line: ``default_tf_range()``, from the store's
            /// histogram), ``"full"`` (``[min(0, vmin), vmax]``, the default before) or a CT
            /// window (``"ct-bone"``, ``"ct-soft-tissue"``, ``"ct-lung"``, ``"ct-vessels"``). ``compositing``: ``"ea"`` (emission–absorption),
            /// ``"mip"``, ``"minip"``, ``"average"``, ``"attenuated_mip"`` (with ``attenuation``,
            /// default 0.05), ``"additive"`` or ``"iso"`` (the first crossing of
            /// ``iso_threshold``, in data units, default the middle of ``tf_range``; always
            /// shaded, the store needs a halo of 2). ``shading=True``: Blinn–Phong with a headlight (``shading_params=(ka,
            /// kd, ks, shininess)``; the store needs a halo of 2). ``background=(r, g, b)``:
            /// composite over an opaque colour.
            ///
            /// Levels: ``level`` renders a coarser level of the store; ``lod="auto"`` (or
            /// ``"auto:BIAS"``, or a number) picks one per frame. ``mode``: ``"data"``,
            /// ``"program"`` or ``"conventional"``; ``kernel``: ``"auto"``, ``"scalar"``,
            /// ``"avx2"``, ``"avx2-loads"``, ``"avx512"`` (the image is the same whichever).
            ///
            /// The measurements of the frame are in ``last_stats`` afterwards. Raises
            /// ``ValueError`` for bad options, ``brickcast.StoreError`` when a brick cannot be
            /// read, ``KeyboardInterrupt`` on Ctrl-C (signals are checked every 20 ms while it
            /// renders).
            #[pyo3(signature = (*, $($name = $default),+), text_signature = $text)]
            #[allow(clippy::too_many_arguments)]
            fn render<'py>(&self, py: Python<'py>, $($name: $ty),+) -> PyResult<Py<PyAny>> {
                self.render_args(py, &FrameArgs { $($name),+ })
            }

            /// Renders progressively: an iterator of ``(level, image)``, one pass per level from
            /// the coarsest down to the frame's own (``level``, or the one ``lod`` picks), each a
            /// complete image of the requested size. The last pass is exactly ``render``'s image
            /// for the same options. Takes ``render``'s keyword arguments; ``last_stats`` (with
            /// ``first_image_s`` and ``passes``) is set when the iterator is exhausted.
            #[pyo3(signature = (*, $($name = $default),+), text_signature = $text)]
            #[allow(clippy::too_many_arguments)]
            fn render_progressive<'py>(
                &self,
                py: Python<'py>,
                $($name: $ty),+
            ) -> PyResult<Progressive> {
                self.progressive_args(py, &FrameArgs { $($name),+ })
            }

            /// The frame these keywords ask for, as a dict: the request layer's ``FrameSpec`` (the
            /// JSON that ``brickcast render --print-request`` prints for the same options, and
            /// what the viewer's messages become). Checked as ``render`` checks it
            /// (``ValueError``), but nothing is rendered; ``dtype`` only picks the image
            /// ``render`` returns and is not part of it.
            #[pyo3(signature = (*, $($name = $default),+), text_signature = $text)]
            #[allow(clippy::too_many_arguments)]
            fn request<'py>(&self, py: Python<'py>, $($name: $ty),+) -> PyResult<Py<PyAny>> {
                let args = FrameArgs { $($name),+ };
                let spec = args.spec(py)?;
                args.build(py)?;
                let json = serde_json::to_string(&spec)
                    .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
                dict_of_json(py, &json)
            }

            $($rest)*
        }
    };
}

impl PyRenderer {
    fn render_args(&self, py: Python<'_>, args: &FrameArgs<'_>) -> PyResult<Py<PyAny>> {
        let (mut frame, output, origin) = args.build(py)?;
        self.resolve_range(&mut frame, origin)?;
        let (pixels, stats) = render_frame(py, &self.inner, &frame, output)?;
        let range = brickcast_request::range_used(&frame, self.inner.store().header());
        self.set_last(stats, range);
        pixels.into_py(py)
    }

    fn progressive_args(&self, py: Python<'_>, args: &FrameArgs<'_>) -> PyResult<Progressive> {
        let (mut frame, output, origin) = args.build(py)?;
        self.resolve_range(&mut frame, origin)?;
        let range = brickcast_request::range_used(&frame, self.inner.store().header());
        // Passes queue up unbounded (one image per level: a few at most): the worker never waits
        // for the consumer while it holds the renderer, so a `render` on the same renderer
        // meanwhile only waits for the passes to finish. Dropping the iterator cancels them.
        let (tx, rx) = crossbeam_channel::unbounded();
        let cancel = CancelToken::new();
        let renderer = self.inner.clone();
        let token = cancel.clone();
        std::thread::Builder::new()
            .name("brickcast-progressive".into())
            .spawn(move || {
                let result = renderer.render_progressive(&frame, &token, |level, image, _| {
                    if tx
                        .send(Pass::Image(level, Pixels::of(image.clone(), output)))
                        .is_err()
                    {
                        token.cancel();
                    }
                });
                let _ = tx.send(Pass::Done(Box::new(result.map(|(_, stats)| stats))));
            })
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        Ok(Progressive {
            rx,
            cancel,
            last: self.last.clone(),
            range,
        })
    }
}

renderer_methods! {
    text_signature = "($self, *, view=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0), size=(512, 512), tf=None, tf_range=None, compositing='ea', attenuation=0.05, iso_threshold=None, shading=False, shading_params=None, step=1.0, mode='data', level=0, lod=None, zoom=1.0, focus=None, azimuth=0.0, elevation=0.0, crop=None, perspective=None, background=None, kernel='auto', dtype=None, channels=None)";
    options = {
        view: [f64; 3] = [0.0, 0.0, 1.0],
        up: [f64; 3] = [0.0, 1.0, 0.0],
        size: [u32; 2] = [512, 512],
        tf: Option<Bound<'py, PyAny>> = None,
        tf_range: Option<Bound<'py, PyAny>> = None,
        compositing: String = "ea".to_string(),
        attenuation: f64 = 0.05,
        iso_threshold: Option<f64> = None,
        shading: bool = false,
        shading_params: Option<[f64; 4]> = None,
        step: f64 = 1.0,
        mode: String = "data".to_string(),
        level: u32 = 0,
        lod: Option<Bound<'py, PyAny>> = None,
        zoom: f64 = 1.0,
        focus: Option<[f64; 3]> = None,
        azimuth: f64 = 0.0,
        elevation: f64 = 0.0,
        crop: Option<[f64; 6]> = None,
        perspective: Option<f64> = None,
        background: Option<[f64; 3]> = None,
        kernel: String = "auto".to_string(),
        dtype: Option<Bound<'py, PyAny>> = None,
        channels: Option<Bound<'py, PyAny>> = None,
    }

    /// The range a frame without ``tf_range`` maps to [0, 1], ``(lo, hi)``: chosen from the
    /// store's histogram (its coarsest level) with the background and padding left out, or a
    /// CT window for a CT in Hounsfield units, as ``brickcast render`` does without
    /// ``--tf-range`` and ``brickcast info`` prints (docs/rendering.md § The default range).
    fn default_tf_range(&self) -> PyResult<(f64, f64)> {
        let [lo, hi] = self.defaults()?.tf_range();
        Ok((lo, hi))
    }

    /// The measurements of the last frame rendered (``render``, or an exhausted
    /// ``render_progressive``) as a dict with the keys of ``brickcast render --stats-json``
    /// (times in seconds, ``_s`` suffix); ``None`` before the first frame.
    #[getter]
    fn last_stats(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        let json = self
            .last
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
            .map(|(s, range)| {
                let mut v = serde_json::to_value(s).expect("stats serialise");
                v.as_object_mut()
                    .expect("stats serialise to an object")
                    .insert("tf_range".into(), range.to_vec().into());
                v.to_string()
            });
        json.map(|j| dict_of_json(py, &j)).transpose()
    }

    /// What the volume is: the request layer's store summary, with the keys that
    /// ``brickcast info --json`` prints. Among them: ``path``, ``dims`` (x, y, z voxels),
    /// ``shape`` (z, y, x, as numpy indexes it), ``dtype`` (numpy's name) and ``voxel_type``,
    /// ``spacing`` and ``origin`` (x, y, z), ``value_range`` (min, max of the finite voxels;
    /// also ``value_min``, ``value_max``), ``brick_size``, ``halo``, ``brick_count``,
    /// ``file_size``, ``codecs``, ``level_count`` and ``levels`` (one dict per level:
    /// ``level``, ``dims``, ``shape``, ``spacing``, ``offset``, ``bricks``, ``bytes``).
    /// Sequences of numbers are tuples.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let summary = brickcast_request::StoreSummary::of(self.inner.store())
            .map_err(crate::errors::store_error)?;
        py_of_json(py, &summary.to_json())
    }

    /// How many levels the store has (1 without coarser levels).
    #[getter]
    fn level_count(&self) -> u32 {
        self.inner.store().level_count()
    }

    /// Level ``L`` of the volume as a lazy, read-only array (``shape`` (z, y, x), ``dtype``,
    /// ``ndim``): indexing it with ``[z0:z1, y0:y1, x0:x1]`` (ints, slices with steps, ``...``)
    /// returns a lazy view of the selection, and views compose; ``numpy.asarray(view)`` (or
    /// ``view.read()``, or any numpy function) reads only the bricks the final selection
    /// overlaps. ``numpy.asarray(level)`` reads all of it. What napari slices. ``channel``
    /// picks one channel of a store of several (``info["channels"]``; 0 otherwise).
    #[pyo3(signature = (level, channel = 0))]
    fn level<'py>(slf: &Bound<'py, Self>, level: u32, channel: u32) -> PyResult<Bound<'py, PyAny>> {
        let count = slf.get().inner.store().level_count();
        if level >= count {
            return Err(PyValueError::new_err(format!(
                "{}: no level {level} (the store has {count} level{}: 0..={})",
                slf.get().inner.store().path().display(),
                if count == 1 { "" } else { "s" },
                count - 1
            )));
        }
        let channels = slf.get().inner.store().channels();
        if channel >= channels {
            return Err(PyValueError::new_err(format!(
                "{}: no channel {channel} (the store has {channels})",
                slf.get().inner.store().path().display(),
            )));
        }
        slf.py()
            .import("brickcast._array")?
            .getattr("LevelArray")?
            .call1((slf, level, channel))
    }

    /// What the level arrays (``Renderer.level``) have read from the store since it was
    /// opened: ``{"regions": reads, "bricks": bricks read, "bytes": their stored bytes}``
    /// (bytes as stored, compressed or not; a constant brick costs none). Frames read through
    /// the brick cache and are not counted here (``last_stats``).
    #[getter]
    fn region_reads<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (key, n) in ["regions", "bricks", "bytes"].iter().zip(&self.regions) {
            d.set_item(key, n.load(Ordering::Relaxed))?;
        }
        Ok(d)
    }

    /// The voxels ``[z0:z1, y0:y1, x0:x1]`` of level ``level`` as a numpy array of shape
    /// ``(z1 - z0, y1 - y0, x1 - x0)``, from the bricks the box overlaps (``lo`` and ``hi``
    /// are (x, y, z), half-open) of channel ``channel``. Used by ``Renderer.level``.
    #[pyo3(signature = (level, lo, hi, channel = 0))]
    fn _read_region(
        &self,
        py: Python<'_>,
        level: u32,
        lo: [u64; 3],
        hi: [u64; 3],
        channel: u32,
    ) -> PyResult<Py<PyAny>> {
        let store = self.inner.store();
        let view = store.level(level).map_err(crate::errors::store_error)?;
        let bricks = view.region_bricks(lo, hi);
        let bytes: u64 = bricks.iter().map(|&b| view.entry(b).length).sum();
        let data = interrupt::run(py, &|| {}, || view.read_region_channel(lo, hi, channel))?
            .map_err(region_error)?;
        self.regions[0].fetch_add(1, Ordering::Relaxed);
        self.regions[1].fetch_add(bricks.len() as u64, Ordering::Relaxed);
        self.regions[2].fetch_add(bytes, Ordering::Relaxed);
        let shape = [
            (hi[2] - lo[2]) as usize,
            (hi[1] - lo[1]) as usize,
            (hi[0] - lo[0]) as usize,
        ];
        Ok(match data {
            BrickData::U8(v) => array!(py, v).reshape(shape)?.into_any().unbind(),
            BrickData::U16(v) => array!(py, v).reshape(shape)?.into_any().unbind(),
            BrickData::I16(v) => array!(py, v).reshape(shape)?.into_any().unbind(),
            BrickData::F32(v) => array!(py, v).reshape(shape)?.into_any().unbind(),
        })
    }

    fn __repr__(&self) -> String {
        let s = self.inner.store();
        let h = s.header();
        format!(
            "<brickcast.Renderer {} {}x{}x{} {}, {} level{}>",
            s.path().display(),
            h.dims[0],
            h.dims[1],
            h.dims[2],
            h.voxel_type.name(),
            s.level_count(),
            if s.level_count() == 1 { "" } else { "s" }
        )
    }
}

/// A JSON value as Python objects: objects as dicts, arrays of numbers as tuples (as numpy
/// shapes and spacings are), other arrays as lists.
fn py_of_json<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::types::PyTuple;
    use pyo3::IntoPyObjectExt;
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_bound_py_any(py)?,
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_bound_py_any(py)?,
            (None, Some(i)) => i.into_bound_py_any(py)?,
            _ => n.as_f64().unwrap_or(f64::NAN).into_bound_py_any(py)?,
        },
        Value::String(s) => s.into_bound_py_any(py)?,
        Value::Array(a) if a.iter().all(Value::is_number) => {
            let items = a
                .iter()
                .map(|x| py_of_json(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyTuple::new(py, items)?.into_any()
        }
        Value::Array(a) => {
            let list = PyList::empty(py);
            for x in a {
                list.append(py_of_json(py, x)?)?;
            }
            list.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, py_of_json(py, x)?)?;
            }
            d.into_any()
        }
    })
}
