//! `Renderer.render(...)`'s keyword arguments turned into the library's `FrameRequest`,
//! exactly as the CLI's `frame_request` turns `brickcast render`'s options into one (same
//! defaults, same meaning), so the images match the CLI's bit for bit.

use std::path::Path;

use brickcast_exec::{FrameRequest, LevelChoice, Mode};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, ControlPoint, Projection, Simd, TransferFunction, ValueRange,
    NAMED_MAPS,
};
use numpy::PyReadonlyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::errors::render_error;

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
    pub size: (u32, u32),
    pub tf: Option<Bound<'py, PyAny>>,
    pub tf_range: Option<(f64, f64)>,
    pub compositing: String,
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
}

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

impl FrameArgs<'_> {
    /// The frame, and which image to hand back.
    pub fn build(&self, py: Python<'_>) -> PyResult<(FrameRequest, Output)> {
        let (transfer, mut range) = match &self.tf {
            None => (TransferFunction::Linear, None),
            Some(tf) => transfer_function(py, tf)?,
        };
        if let Some((lo, hi)) = self.tf_range {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(value_error(format!(
                    "tf_range ({lo}, {hi}): expected finite LO < HI"
                )));
            }
            range = Some(ValueRange { lo, hi });
        }
        if !self.shading && self.shading_params.is_some() {
            return Err(value_error("shading_params applies only with shading=True"));
        }
        let projection = match self.perspective {
            None => Projection::Orthographic,
            Some(f) if f.is_finite() && f > 0.0 && f < 180.0 => {
                Projection::Perspective { fov_degrees: f }
            }
            Some(f) => {
                return Err(value_error(format!(
                    "perspective {f}: the field of view must be in (0, 180) degrees"
                )))
            }
        };
        for (name, a) in [("azimuth", self.azimuth), ("elevation", self.elevation)] {
            if a.is_nan() || a.abs() > 1e6 {
                return Err(value_error(format!(
                    "{name} {a}: must be within ±1e6 degrees"
                )));
            }
        }
        let compositing = match self.compositing.as_str() {
            "ea" => Compositing::EmissionAbsorption,
            "mip" => Compositing::Mip,
            o => {
                return Err(value_error(format!(
                    "compositing `{o}`: expected \"ea\" (emission–absorption) or \"mip\""
                )))
            }
        };
        let mode: Mode = self.mode.parse().map_err(value_error)?;
        let simd: Simd = self.kernel.parse().map_err(value_error)?;
        let shading = if self.shading {
            Some(match self.shading_params {
                None => BlinnPhong::default(),
                Some([ka, kd, ks, shininess]) => BlinnPhong {
                    ka,
                    kd,
                    ks,
                    shininess,
                },
            })
        } else {
            None
        };
        let level = match &self.lod {
            None => LevelChoice::Fixed(self.level),
            Some(l) => {
                if self.level != 0 {
                    return Err(value_error("level and lod exclude each other"));
                }
                LevelChoice::Auto { bias: lod_bias(l)? }
            }
        };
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
        let frame = FrameRequest {
            camera: Camera {
                projection,
                view: self.view,
                up: self.up,
                width: self.size.0,
                height: self.size.1,
                step: self.step,
                zoom: self.zoom,
                focus: self.focus,
                azimuth: self.azimuth,
                elevation: self.elevation,
                crop: self.crop,
            },
            transfer,
            range,
            compositing,
            mode,
            simd,
            shading,
            background: self.background,
            level,
            ..FrameRequest::default()
        };
        Ok((frame, output))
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

/// A transfer function from what `tf=` was given: a preset name or a transfer-function file
/// (as `--tf`), an (N, 4) array of RGBA control points spread evenly over `[0, 1]` (or
/// (N, 5): `s, r, g, b, a`), or a colormap object — anything callable on an array of values
/// in `[0, 1]` that returns their RGBA rows (matplotlib's colormaps are).
fn transfer_function(
    py: Python<'_>,
    tf: &Bound<'_, PyAny>,
) -> PyResult<(TransferFunction, Option<ValueRange>)> {
    if let Ok(s) = tf.cast::<PyString>() {
        let name = s.to_cow()?;
        if let Some(tf) = TransferFunction::named(&name) {
            return Ok((tf, None));
        }
        if Path::new(&*name).exists() {
            let (tf, r) = TransferFunction::from_file(Path::new(&*name)).map_err(render_error)?;
            return Ok((tf, r.map(|[lo, hi]| ValueRange { lo, hi })));
        }
        return Err(value_error(format!(
            "tf `{name}`: neither a named map ({}) nor an existing file",
            NAMED_MAPS.join(", ")
        )));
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
            ControlPoint {
                s,
                opacity: row[c + 3],
                rgb: [row[c], row[c + 1], row[c + 2]],
            }
        })
        .collect();
    let tf = TransferFunction::from_points(points).map_err(|e| value_error(format!("tf: {e}")))?;
    Ok((tf, None))
}
