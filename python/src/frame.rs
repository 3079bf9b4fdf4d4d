//! `Renderer.render(...)`'s keyword arguments turned into the request layer's `FrameSpec`,
//! which builds the frame: the CLI's flags and the viewer's messages go the same way (same
//! defaults, same checks, same words), so the images match the CLI's bit for bit.

use brickcast_exec::{FrameRequest, Mode};
use brickcast_request::{
    check_kernel, CompositingSpec, FrameSpec, RangeOrigin, RangeSpec, RequestError, TransferSpec,
};
use numpy::PyReadonlyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::errors::exec_error;

/// Points at which a colormap object is sampled: the kernel tabulates any transfer function
/// at 4097 points; 256 is what colormaps themselves hold.
const COLORMAP_SAMPLES: usize = 256;

/// The image a render returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// H×W×4 RGBA uint8: the CLI's PNG pixels (grey and RGB images as RGBA with alpha 255).
    Rgba8,
    /// The float image (H×W, or H×W×C for C = 3 or 4), as `--out-npy` writes it.
    Float32,
}

/// Everything `render` and `render_progressive` take.
pub struct FrameArgs<'py> {
    pub view: [f64; 3],
    pub up: [f64; 3],
    /// Any sequence of two (a tuple, a list, a numpy array).
    pub size: [u32; 2],
    pub tf: Option<Bound<'py, PyAny>>,
    /// `(lo, hi)`, or `"auto"`, `"full"` or a CT window's name (what `--tf-range` takes).
    pub tf_range: Option<Bound<'py, PyAny>>,
    pub compositing: String,
    pub attenuation: f64,
    pub iso_threshold: Option<f64>,
    pub shading: bool,
    pub shading_params: Option<[f64; 4]>,
    pub step: f64,
    pub mode: String,
    pub level: u32,
    pub lod: Option<Bound<'py, PyAny>>,
    pub zoom: f64,
    pub focus: Option<[f64; 3]>,
    pub azimuth: f64,
    pub elevation: f64,
    pub crop: Option<[f64; 6]>,
    pub perspective: Option<f64>,
    pub background: Option<[f64; 3]>,
    pub kernel: String,
    pub dtype: Option<Bound<'py, PyAny>>,
    /// A list of channel dicts (`{"channel": 0, "color": "green", "range": (100, 900),
    /// "on": True}`) for a store of several channels (docs/rendering.md § Channels).
    pub channels: Option<Bound<'py, PyAny>>,
}

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

impl FrameArgs<'_> {
    /// The frame in the request layer's terms: keyword for keyword the fields of
    /// [`FrameSpec`], which the CLI's flags and the viewer's messages also fill.
    pub fn spec(&self, py: Python<'_>) -> PyResult<FrameSpec> {
        let compositing = self
            .compositing
            .parse::<CompositingSpec>()
            .map_err(|e| value_error(format!("compositing `{}`: {e}", self.compositing)))?;
        let mode: Mode = self.mode.parse().map_err(value_error)?;
        let kernel = check_kernel(&self.kernel)
            .map_err(|e| value_error(format!("kernel `{}`: {e}", self.kernel)))?;
        let lod = self.lod.as_ref().map(lod_bias).transpose()?;
        Ok(FrameSpec {
            view: self.view,
            up: self.up,
            size: self.size,
            step: self.step,
            zoom: self.zoom,
            focus: self.focus,
            azimuth: self.azimuth,
            elevation: self.elevation,
            crop: self.crop,
            perspective: self.perspective,
            tf: match &self.tf {
                None => TransferSpec::default(),
                Some(tf) => transfer_spec(py, tf)?,
            },
            tf_range: range_spec(self.tf_range.as_ref())?,
            compositing,
            attenuation: self.attenuation,
            iso_threshold: self.iso_threshold,
            shading: self.shading,
            shading_params: self.shading_params,
            background: self.background,
            // `level=0` is the keyword's default, the full resolution: as not given.
            level: (self.level != 0).then_some(self.level),
            lod,
            mode,
            kernel,
            channels: self
                .channels
                .as_ref()
                .map(|c| channel_specs(py, c))
                .transpose()?,
            ..FrameSpec::default()
        })
    }

    /// The frame, which image to hand back, and where its range comes from (an automatic
    /// range is the renderer's to fill in: `PyRenderer::resolve_range`).
    pub fn build(&self, py: Python<'_>) -> PyResult<(FrameRequest, Output, RangeOrigin)> {
        let (frame, origin) = self.spec(py)?.build_parts().map_err(request_error)?;
        let output = match &self.dtype {
            None => Output::Rgba8,
            Some(d) => {
                let name: String = py
                    .import("numpy")?
                    .getattr("dtype")?
                    .call1((d,))?
                    .getattr("name")?
                    .extract()?;
                match name.as_str() {
                    "uint8" => Output::Rgba8,
                    "float32" => Output::Float32,
                    o => {
                        return Err(value_error(format!(
                            "dtype {o}: expected uint8 (RGBA pixels) or float32 (the float image)"
                        )))
                    }
                }
            }
        };
        Ok((frame, output, origin))
    }
}

/// `tf_range=`: `(lo, hi)` (any sequence of two numbers), or a word `--tf-range` takes
/// (`"auto"`, `"full"`, `"ct-bone"`, …).
fn range_spec(v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<RangeSpec>> {
    let Some(v) = v else { return Ok(None) };
    if let Ok(s) = v.cast::<PyString>() {
        let s = s.to_cow()?;
        return s
            .parse()
            .map(Some)
            .map_err(|e: String| value_error(format!("tf_range `{s}`: {e}")));
    }
    let [lo, hi]: [f64; 2] = v.extract().map_err(|_| {
        value_error("tf_range: expected (lo, hi), \"auto\", \"full\" or a CT window's name")
    })?;
    Ok(Some(RangeSpec::Values([lo, hi])))
}

/// A request error as Python raises it: the engine's errors as they always are, the
/// request's own as a `ValueError` naming the keyword.
fn request_error(e: RequestError) -> PyErr {
    match e {
        RequestError::Exec(e) => exec_error(e),
        e => value_error(e.spelled(|p| p.name().to_string())),
    }
}

/// `lod="auto"`, `"auto:BIAS"` or a number (the bias).
fn lod_bias(l: &Bound<'_, PyAny>) -> PyResult<f64> {
    let bias = if let Ok(s) = l.cast::<PyString>() {
        let s = s.to_cow()?;
        match s.trim().split_once(':') {
            None if s.trim() == "auto" => 1.0,
            Some(("auto", b)) => b.trim().parse::<f64>().map_err(|_| {
                value_error(format!("lod `{s}`: expected \"auto\" or \"auto:BIAS\""))
            })?,
            _ => {
                return Err(value_error(format!(
                    "lod `{s}`: expected \"auto\", \"auto:BIAS\" or a number"
                )))
            }
        }
    } else {
        l.extract::<f64>()?
    };
    if !(bias.is_finite() && bias > 0.0) {
        return Err(value_error(format!("lod bias {bias}: must be positive")));
    }
    Ok(bias)
}

/// The transfer function `tf=` names: a preset name or a transfer-function file (as `--tf`),
/// an (N, 4) array of RGBA control points spread evenly over `[0, 1]` (or (N, 5): `s, r, g,
/// b, a`), or a colormap object — anything callable on an array of values in `[0, 1]` that
/// returns their RGBA rows (matplotlib's colormaps are).
fn transfer_spec(py: Python<'_>, tf: &Bound<'_, PyAny>) -> PyResult<TransferSpec> {
    if let Ok(s) = tf.cast::<PyString>() {
        return Ok(TransferSpec::Name(s.to_cow()?.into_owned()));
    }
    let np = py.import("numpy")?;
    let table = if tf.is_callable() && !tf.hasattr("shape")? {
        let s = np.call_method1("linspace", (0.0, 1.0, COLORMAP_SAMPLES))?;
        tf.call1((s,))?
    } else {
        tf.clone()
    };
    let table = np.call_method1("asarray", (table, "float64"))?;
    let arr: PyReadonlyArray2<f64> = table.extract().map_err(|_| {
        value_error("tf: expected a preset name, a file, an (N, 4) or (N, 5) array, or a colormap")
    })?;
    let a = arr.as_array();
    let (n, cols) = a.dim();
    if n == 0 || !(cols == 4 || cols == 5) {
        return Err(value_error(format!(
            "tf: an array of shape ({n}, {cols}); expected (N, 4) RGBA rows or (N, 5) rows of s, r, g, b, a"
        )));
    }
    let points = (0..n)
        .map(|i| {
            let row = a.row(i);
            let (s, c) = if cols == 5 {
                (row[0], 1)
            } else if n == 1 {
                (0.0, 0)
            } else {
                (i as f64 / (n - 1) as f64, 0)
            };
            [s, row[c], row[c + 1], row[c + 2], row[c + 3]]
        })
        .collect();
    Ok(TransferSpec::Points(points))
}

/// `channels=[{"channel": 0, "color": "green", "range": (100, 900)}, …]` as the request
/// layer's channels: the list goes through Python's `json` (tuples become lists) into
/// [`brickcast_request::ChannelSpec`]'s fields, so unknown keys and wrong types are refused
/// with one line.
fn channel_specs(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
) -> PyResult<Vec<brickcast_request::ChannelSpec>> {
    let text: String = py
        .import("json")?
        .getattr("dumps")?
        .call1((obj,))
        .map_err(|e| value_error(format!("channels: not a list of dicts ({e})")))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| {
        value_error(format!(
            "channels: expected a list of {{\"channel\": C, \"color\": NAME, \"range\": (LO, HI), \"on\": BOOL}} ({})",
            e.to_string().replace('\n', " ")
        ))
    })
}
