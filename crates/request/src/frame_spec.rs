//! [`FrameSpec`]: one frame in names and numbers, as any front end can give it, and the one
//! place that checks it and builds the engine's [`FrameRequest`].

use brickcast_exec::{FrameRequest, LevelChoice, Mode, PrefetchOrder};
use brickcast_render::{
    Camera, Compositing, ControlPoint, Projection, Simd, TransferFunction, ValueRange,
};
use serde::{Deserialize, Serialize};

use crate::checks::*;
use crate::error::{Param, RequestError};
pub use crate::transfer_spec::TransferSpec;

/// A transfer-function range as a front end asks for it: `auto` (the range of
/// [`crate::auto_range`], from the store's histogram), `full` (the header's
/// `[min(0, vmin), vmax]`, the default before automatic ranges), or numbers. In JSON: `"auto"`,
/// `"full"` or `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RangeRepr", into = "RangeRepr")]
pub enum RangeSpec {
    Auto,
    Full,
    Values([f64; 2]),
}

#[derive(Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum RangeRepr {
    Values([f64; 2]),
    Word(String),
}

impl TryFrom<RangeRepr> for RangeSpec {
    type Error = String;
    fn try_from(r: RangeRepr) -> Result<RangeSpec, String> {
        match r {
            RangeRepr::Values(v) => Ok(RangeSpec::Values(v)),
            RangeRepr::Word(w) => w.parse(),
        }
    }
}

impl From<RangeSpec> for RangeRepr {
    fn from(r: RangeSpec) -> RangeRepr {
        match r {
            RangeSpec::Auto => RangeRepr::Word("auto".into()),
            RangeSpec::Full => RangeRepr::Word("full".into()),
            RangeSpec::Values(v) => RangeRepr::Values(v),
        }
    }
}

impl std::str::FromStr for RangeSpec {
    type Err = String;
    /// `auto`, `full`, a CT window's name ([`crate::CT_WINDOWS`]: its numbers) or `LO,HI`.
    fn from_str(s: &str) -> Result<RangeSpec, String> {
        let s = s.trim();
        match s {
            "auto" => return Ok(RangeSpec::Auto),
            "full" => return Ok(RangeSpec::Full),
            _ => {}
        }
        if let Some(w) = crate::auto_range::ct_window(s) {
            return Ok(RangeSpec::Values(w));
        }
        let parts: Vec<&str> = s.split(',').collect();
        let bad = || {
            format!(
                "expected auto, full, {} or LO,HI",
                crate::CT_WINDOWS.map(|(n, _)| n).join(", ")
            )
        };
        if parts.len() != 2 {
            return Err(bad());
        }
        let number = |p: &str| {
            let p = p.trim();
            match p.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(format!("`{p}` is not a finite number")),
                Err(_) => Err(format!("`{p}` is not a number ({})", bad())),
            }
        };
        let (lo, hi) = (number(parts[0])?, number(parts[1])?);
        check_range(lo, hi)?;
        Ok(RangeSpec::Values([lo, hi]))
    }
}

/// Where a built frame's range comes from ([`FrameSpec::build_parts`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RangeOrigin {
    /// `tf_range` numbers.
    Given,
    /// The transfer-function file's `range` line.
    File,
    /// `full`: the engine's default, the header's `[min(0, vmin), vmax]`.
    Full,
    /// `auto`, or nothing given: the store's automatic range, filled in by
    /// [`FrameSpec::build_for`].
    Auto,
}

/// How samples along a ray combine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompositingSpec {
    /// Front-to-back emission–absorption.
    #[default]
    Ea,
    /// Maximum intensity projection.
    Mip,
    /// Minimum intensity projection.
    Minip,
    /// The mean of s along the ray.
    Average,
    /// napari's attenuated MIP (with [`FrameSpec::attenuation`]).
    AttenuatedMip,
    /// Colours accumulate as `1 − (1 − C)(1 − c)`.
    Additive,
    /// The first crossing of [`FrameSpec::iso_threshold`], shaded.
    Iso,
}

impl std::str::FromStr for CompositingSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "ea" => Ok(CompositingSpec::Ea),
            "mip" => Ok(CompositingSpec::Mip),
            "minip" => Ok(CompositingSpec::Minip),
            "average" => Ok(CompositingSpec::Average),
            "attenuated-mip" | "attenuated_mip" => Ok(CompositingSpec::AttenuatedMip),
            "additive" => Ok(CompositingSpec::Additive),
            "iso" => Ok(CompositingSpec::Iso),
            _ => Err(
                "expected ea (emission–absorption), mip, minip, average, attenuated-mip, \
                 additive or iso"
                    .into(),
            ),
        }
    }
}

/// One frame, in names and numbers. The defaults are `brickcast render`'s: every field left
/// out means what leaving out the option means. Coordinates are the engine's
/// (docs/rendering.md § Camera): world units, `x, y, z` with `x` fastest in the volume.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrameSpec {
    /// View direction, from the camera into the volume.
    pub view: [f64; 3],
    /// Up hint.
    pub up: [f64; 3],
    /// Image width and height in pixels.
    pub size: [u32; 2],
    /// Sample distance as a multiple of the smallest voxel spacing.
    pub step: f64,
    /// Magnification: 1 fits the whole volume to the image.
    pub zoom: f64,
    /// The point looked at (default: the volume centre).
    pub focus: Option<[f64; 3]>,
    /// Degrees about the camera's up vector, after `view`/`up`.
    pub azimuth: f64,
    /// Then degrees about its right vector.
    pub elevation: f64,
    /// `[x0, x1, y0, y1, z0, z1]` in level-0 voxels (closed), or none.
    pub crop: Option<[f64; 6]>,
    /// Field of view in degrees (perspective), or none (orthographic).
    pub perspective: Option<f64>,
    pub tf: TransferSpec,
    /// Value range mapped to `[0, 1]`; none: a file's `range` line, else the automatic range
    /// (as `auto`). `full` is the header's `[min(0, vmin), vmax]`.
    pub tf_range: Option<RangeSpec>,
    /// Opacity factor: the function's opacities times this, clamped to 1 (the viewer's
    /// slider); 1 leaves the function as it is.
    pub opacity: f64,
    pub compositing: CompositingSpec,
    /// Attenuated MIP's attenuation, in [0, 64] (default 0.05; other compositings ignore it).
    pub attenuation: f64,
    /// The isosurface's threshold in data units (`iso` only; none: the middle of the value
    /// range).
    pub iso_threshold: Option<f64>,
    /// Gradient shading (emission–absorption; the store needs a halo of 2; an isosurface is
    /// always shaded).
    pub shading: bool,
    /// `[ka, kd, ks, shininess]` with `shading` (default 0.3, 0.7, 0.3, 32).
    pub shading_params: Option<[f64; 4]>,
    /// RGB in [0, 1] to composite over, or none (transparent black).
    pub background: Option<[f64; 3]>,
    /// A fixed level (default 0); excludes `lod`.
    pub level: Option<u32>,
    /// Pick the level per frame with this bias (`--lod auto:BIAS`; 1 for `auto`).
    pub lod: Option<f64>,
    /// `data`, `program` or `conventional`.
    #[serde(with = "crate::named")]
    pub mode: Mode,
    /// `front-to-back` or `rays`.
    #[serde(with = "crate::named")]
    pub prefetch: PrefetchOrder,
    /// Ray groups per side (1: the image is one group).
    pub group: u32,
    /// `auto`, `scalar`, `avx2`, `avx2-loads` or `avx512` (one this CPU can run).
    #[serde(with = "crate::named")]
    pub kernel: Simd,
    /// Skip transparent bricks and empty cells (exact).
    pub skip_empty: bool,
    /// Skip bricks no live ray can reach (exact).
    pub skip_occluded: bool,
    /// The channels of a store of several channels to show (`docs/rendering.md` § Channels);
    /// none: every channel in its default colour over its own range.
    pub channels: Option<Vec<crate::ChannelSpec>>,
}

impl Default for FrameSpec {
    fn default() -> Self {
        FrameSpec {
            view: [0.0, 0.0, 1.0],
            up: [0.0, 1.0, 0.0],
            size: [512, 512],
            step: 1.0,
            zoom: 1.0,
            focus: None,
            azimuth: 0.0,
            elevation: 0.0,
            crop: None,
            perspective: None,
            tf: TransferSpec::default(),
            tf_range: None,
            opacity: 1.0,
            compositing: CompositingSpec::Ea,
            attenuation: brickcast_render::DEFAULT_ATTENUATION,
            iso_threshold: None,
            shading: false,
            shading_params: None,
            background: None,
            level: None,
            lod: None,
            mode: Mode::Data,
            prefetch: PrefetchOrder::FrontToBack,
            group: 1,
            kernel: Simd::Auto,
            skip_empty: true,
            skip_occluded: true,
            channels: None,
        }
    }
}

/// `[a, b, c]` as `a,b,c` for a message.
fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

impl FrameSpec {
    /// Checks every parameter and builds the frame for `store`'s defaults: a frame whose range
    /// is automatic ([`RangeOrigin::Auto`]) gets `auto` (the store's
    /// [`crate::StoreDefaults::tf_range`]). What every front end renders.
    pub fn build_for(&self, auto: [f64; 2]) -> Result<FrameRequest, RequestError> {
        let (mut frame, origin) = self.build_parts()?;
        if origin == RangeOrigin::Auto {
            frame.range = Some(ValueRange {
                lo: auto[0],
                hi: auto[1],
            });
        }
        Ok(frame)
    }

    /// Checks every parameter and builds the frame without a store: an automatic range is
    /// left to the engine's default (`range: None`, the header's `[min(0, vmin), vmax]`), so
    /// front ends that render call [`FrameSpec::build_for`] (or [`FrameSpec::build_parts`]).
    pub fn build(&self) -> Result<FrameRequest, RequestError> {
        self.build_parts().map(|(f, _)| f)
    }

    /// Where the range of this frame comes from, the transfer function resolved (files read).
    pub fn range_origin(&self) -> Result<RangeOrigin, RequestError> {
        self.build_parts().map(|(_, o)| o)
    }

    /// The frame as [`FrameSpec::build`] gives it, and where its range comes from. Checks
    /// that need the store (its levels, its halo for shading, the image's memory) are the
    /// engine's, at render time.
    pub fn build_parts(&self) -> Result<(FrameRequest, RangeOrigin), RequestError> {
        for (p, v) in [(Param::View, self.view), (Param::Up, self.up)] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(RequestError::invalid(
                    p,
                    list(&v),
                    "expected finite numbers",
                ));
            }
        }
        let [width, height] = self.size;
        if width == 0 || height == 0 {
            return Err(RequestError::invalid(
                Param::Size,
                format!("{width}x{height}"),
                "width and height must be at least 1",
            ));
        }
        let step =
            check_step(self.step).map_err(|e| RequestError::invalid(Param::Step, self.step, e))?;
        let zoom =
            check_zoom(self.zoom).map_err(|e| RequestError::invalid(Param::Zoom, self.zoom, e))?;
        if let Some(f) = self.focus {
            if !f.iter().all(|x| x.is_finite()) {
                return Err(RequestError::invalid(
                    Param::Focus,
                    list(&f),
                    "expected a finite point",
                ));
            }
        }
        let azimuth = check_angle(self.azimuth)
            .map_err(|e| RequestError::invalid(Param::Azimuth, self.azimuth, e))?;
        let elevation = check_angle(self.elevation)
            .map_err(|e| RequestError::invalid(Param::Elevation, self.elevation, e))?;
        if let Some(b) = self.crop {
            if !b.iter().all(|x| x.is_finite()) {
                return Err(RequestError::invalid(
                    Param::Crop,
                    list(&b),
                    "expected finite numbers",
                ));
            }
        }
        let projection = match self.perspective {
            None => Projection::Orthographic,
            Some(f) => Projection::Perspective {
                fov_degrees: check_field_of_view(f)
                    .map_err(|e| RequestError::invalid(Param::Perspective, f, e))?,
            },
        };
        let attenuation = check_attenuation(self.attenuation)
            .map_err(|e| RequestError::invalid(Param::Attenuation, self.attenuation, e))?;
        let (mut transfer, file_range) = self.tf.resolve()?;
        let opacity = check_opacity(self.opacity)
            .map_err(|e| RequestError::invalid(Param::Opacity, self.opacity, e))?;
        if opacity != 1.0 {
            transfer = scale_opacity(&transfer, opacity);
        }
        let (range, origin) = match (self.tf_range, file_range) {
            (Some(RangeSpec::Values([lo, hi])), _) => {
                check_range(lo, hi)
                    .map_err(|e| RequestError::invalid(Param::TfRange, list(&[lo, hi]), e))?;
                (Some(ValueRange { lo, hi }), RangeOrigin::Given)
            }
            (Some(RangeSpec::Full), _) => (None, RangeOrigin::Full),
            (Some(RangeSpec::Auto), _) | (None, None) => (None, RangeOrigin::Auto),
            (None, Some([lo, hi])) => (Some(ValueRange { lo, hi }), RangeOrigin::File),
        };
        let iso = self.compositing == CompositingSpec::Iso;
        if !(self.shading || iso) && self.shading_params.is_some() {
            return Err(RequestError::Conflict(
                "`shading_params` applies only with `shading` or iso compositing".into(),
            ));
        }
        if let Some(v) = self.iso_threshold {
            if !v.is_finite() {
                return Err(RequestError::invalid(
                    Param::IsoThreshold,
                    v,
                    "expected a finite value in data units",
                ));
            }
        }
        // An isosurface is always shaded: `shading` changes nothing for it.
        let shading = match (self.shading || iso, self.shading_params) {
            (false, _) => None,
            (true, None) => Some(brickcast_render::BlinnPhong::default()),
            (true, Some(p)) => Some(
                check_shading_params(p)
                    .map_err(|e| RequestError::invalid(Param::ShadingParams, list(&p), e))?,
            ),
        };
        let background = match self.background {
            None => None,
            Some(b) => Some(
                check_background(b)
                    .map_err(|e| RequestError::invalid(Param::Background, list(&b), e))?,
            ),
        };
        let level = match (self.level, self.lod) {
            (Some(_), Some(_)) => {
                return Err(RequestError::Conflict(
                    "`level` and `lod` exclude each other".into(),
                ))
            }
            (_, Some(b)) => LevelChoice::Auto {
                bias: check_lod_bias(b).map_err(|e| RequestError::invalid(Param::Lod, b, e))?,
            },
            (l, None) => LevelChoice::Fixed(l.unwrap_or(0)),
        };
        if self.group == 0 {
            return Err(RequestError::invalid(
                Param::Group,
                0,
                "must be at least 1 (1 renders the image as one group)",
            ));
        }
        let simd = check_kernel(self.kernel.name())
            .map_err(|e| RequestError::invalid(Param::Kernel, self.kernel.name(), e))?;
        let frame = FrameRequest {
            camera: Camera {
                projection,
                view: self.view,
                up: self.up,
                width,
                height,
                step,
                zoom,
                focus: self.focus,
                azimuth,
                elevation,
                crop: self.crop,
            },
            transfer,
            range,
            compositing: match self.compositing {
                CompositingSpec::Ea => Compositing::EmissionAbsorption,
                CompositingSpec::Mip => Compositing::Mip,
                CompositingSpec::Minip => Compositing::MinIp,
                CompositingSpec::Average => Compositing::Average,
                CompositingSpec::AttenuatedMip => Compositing::AttenuatedMip,
                CompositingSpec::Additive => Compositing::Additive,
                CompositingSpec::Iso => Compositing::Iso,
            },
            attenuation,
            iso_threshold: self.iso_threshold,
            mode: self.mode,
            prefetch: self.prefetch,
            group: self.group,
            skip_empty: self.skip_empty,
            simd,
            shading,
            skip_occluded: self.skip_empty && self.skip_occluded,
            background,
            level,
            channels: crate::channel_spec::resolve_channels(&self.channels)?,
        };
        Ok((frame, origin))
    }
}

/// `tf` with every opacity multiplied by `k` and clamped to 1, as a piecewise-linear function
/// whose control points are written with the shortest digits that parse back (so the text of
/// [`scaled_text`] gives the same function, bit for bit). Where the scaled opacity crosses 1
/// between two points, a point is added at the crossing.
pub(crate) fn scale_opacity(tf: &TransferFunction, k: f64) -> TransferFunction {
    let text = scaled_text(tf, k);
    TransferFunction::parse(&text)
        .expect("scaled control points are a valid transfer function")
        .0
}

/// The text of a transfer-function file for `tf` with every opacity multiplied by `k` and
/// clamped to 1 (a point is added where the scaled opacity crosses 1, so the function stays
/// piecewise linear), numbers written with the shortest digits that parse back exactly: the
/// function [`FrameSpec::opacity`] gives is this text parsed, bit for bit.
pub fn scaled_text(tf: &TransferFunction, k: f64) -> String {
    let pts = tf.control_points();
    let mut out: Vec<ControlPoint> = Vec::new();
    let clamp = |v: f64| v.clamp(0.0, 1.0);
    for (i, p) in pts.iter().enumerate() {
        let a = p.opacity * k;
        out.push(ControlPoint {
            opacity: clamp(a),
            ..*p
        });
        if let Some(q) = pts.get(i + 1) {
            let b = q.opacity * k;
            if (a < 1.0 && b > 1.0) || (a > 1.0 && b < 1.0) {
                let t = (1.0 - a) / (b - a);
                let s = (p.s + t * (q.s - p.s)).clamp(p.s, q.s);
                let rgb = std::array::from_fn(|c| clamp(p.rgb[c] + t * (q.rgb[c] - p.rgb[c])));
                out.push(ControlPoint {
                    s,
                    opacity: 1.0,
                    rgb,
                });
            }
        }
    }
    let mut text = String::new();
    for p in out {
        text += &format!(
            "{:?} {:?} {:?} {:?} {:?}\n",
            p.s, p.opacity, p.rgb[0], p.rgb[1], p.rgb[2]
        );
    }
    text
}
