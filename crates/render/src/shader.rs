//! The per-sample work after interpolation, prepared for the kernel: value → s, then
//! classification and compositing as a closed set of cases, and optionally gradient shading
//! ([`Lighting`]).

use brickcast_store::VoxelType;

use crate::error::RenderError;
use crate::kernel::value_shift;
use crate::packet::Simd;
use crate::ray::{RayState, TERMINATION_ALPHA};
use crate::transfer::{Compositing, TransferFunction, ValueRange};

/// Table resolution: entries at s = i / LUT_SIZE for i = 0..=LUT_SIZE.
pub const LUT_SIZE: usize = 4096;

/// Step-corrected opacity and premultiplied colour, tabulated over s and interpolated linearly.
#[derive(Clone, Debug, PartialEq)]
pub struct Lut {
    /// `[α', α'·r, α'·g, α'·b]` per entry.
    pub entries: Vec<[f32; 4]>,
}

impl Lut {
    pub fn new(tf: &TransferFunction, exponent: f64) -> Lut {
        let entries = (0..=LUT_SIZE)
            .map(|i| {
                let s = i as f64 / LUT_SIZE as f64;
                let (alpha, rgb) = tf.eval(s);
                let a = corrected_opacity(alpha, exponent);
                [
                    a as f32,
                    (a * rgb[0]) as f32,
                    (a * rgb[1]) as f32,
                    (a * rgb[2]) as f32,
                ]
            })
            .collect();
        Lut { entries }
    }

    #[inline(always)]
    pub fn lookup(&self, s: f32) -> [f32; 4] {
        let t = s * LUT_SIZE as f32;
        let i = (t as usize).min(LUT_SIZE - 1);
        let f = t - i as f32;
        let a = self.entries[i];
        let b = self.entries[i + 1];
        [
            a[0] + (b[0] - a[0]) * f,
            a[1] + (b[1] - a[1]) * f,
            a[2] + (b[2] - a[2]) * f,
            a[3] + (b[3] - a[3]) * f,
        ]
    }
}

/// `α' = 1 − (1 − α)^e`, with e = Δ / min spacing.
pub fn corrected_opacity(alpha: f64, exponent: f64) -> f64 {
    if exponent == 1.0 {
        alpha
    } else {
        1.0 - (1.0 - alpha).powf(exponent)
    }
}

/// The closed set of classification-and-compositing cases the kernel specialises on.
#[derive(Clone, Debug, PartialEq)]
pub enum Shade {
    /// α' = s, g = s: the paper's linear grey ramp at unit step (no table).
    LinearGrey,
    /// Grey through a table.
    TableGrey(Lut),
    /// Colour through a table.
    TableRgb(Lut),
    /// Maximum of s.
    Mip,
}

/// Everything the kernel needs after interpolation.
#[derive(Clone, Debug, PartialEq)]
pub struct Shader {
    pub shade: Shade,
    /// `s = clamp(q·scale + bias, 0, 1)` where q is the interpolated value in the kernel's
    /// fixed-point units (`v · 2^shift` for integer voxels, v for f32).
    pub scale: f32,
    pub bias: f32,
    /// The range and function this shader was built from (for reference and reporting).
    pub range: ValueRange,
    pub grey: bool,
    /// Integer voxels: the largest raw value `v` such that every sample whose eight corners
    /// are all at most `v` is exactly transparent ([`Shader::transparent`] over
    /// `[type minimum, v]`); the kernel skips such samples without interpolating them.
    /// `i32::MIN` when no value qualifies (and for f32 voxels).
    pub zero_max: i32,
    /// Which kernel marches rays (bit-identical images whichever runs).
    pub simd: Simd,
    /// Leap over the empty cells of resident bricks ([`crate::advance_all`]; exact).
    pub skip_cells: bool,
    /// Gradient shading (Blinn–Phong with a headlight), or `None` for none. Only with
    /// emission–absorption; the kernel then needs bricks with a halo of at least 2.
    pub lighting: Option<Lighting>,
}

/// Blinn–Phong coefficients of gradient shading with a headlight (`docs/rendering.md`,
/// § Shading): a sample's premultiplied colour `α'·colour` becomes
/// `α'·((ka + kd·c)·colour + ks·c^shininess)` with `c = |n·L|`; its opacity is unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Ambient coefficient (≥ 0).
    pub ka: f64,
    /// Diffuse coefficient (≥ 0).
    pub kd: f64,
    /// Specular coefficient (≥ 0); the highlight is white.
    pub ks: f64,
    /// Specular exponent (> 0).
    pub shininess: f64,
}

impl Default for Shading {
    fn default() -> Self {
        Shading {
            ka: 0.3,
            kd: 0.7,
            ks: 0.3,
            shininess: 32.0,
        }
    }
}

/// [`Shading`] prepared for the kernel and one volume's voxel spacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    pub ka: f32,
    pub kd: f32,
    pub ks: f32,
    pub shininess: f32,
    /// Per axis `1/(2·s)`: a central difference `V[i+1] − V[i−1]` of voxel values times this is
    /// the world-space gradient component.
    pub gradient_scale: [f32; 3],
    /// Voxel spacing: a ray's unit world direction is `normalize(d ⊙ spacing)` for its
    /// voxel-space step `d`.
    pub spacing: [f32; 3],
}

impl Lighting {
    /// Checks the coefficients and prepares them for a volume with `spacing`.
    pub fn new(shading: &Shading, spacing: [f64; 3]) -> Result<Lighting, RenderError> {
        let Shading {
            ka,
            kd,
            ks,
            shininess,
        } = *shading;
        let coeff_ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(coeff_ok(ka) && coeff_ok(kd) && coeff_ok(ks)) {
            return Err(RenderError::Shading(format!(
                "coefficients ka {ka}, kd {kd}, ks {ks} must be finite and non-negative"
            )));
        }
        if !(shininess.is_finite() && shininess > 0.0) {
            return Err(RenderError::Shading(format!(
                "shininess {shininess} must be positive"
            )));
        }
        if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(RenderError::Shading(format!(
                "voxel spacing {spacing:?} must be positive"
            )));
        }
        Ok(Lighting {
            ka: ka as f32,
            kd: kd as f32,
            ks: ks as f32,
            shininess: shininess as f32,
            gradient_scale: spacing.map(|s| (0.5 / s) as f32),
            spacing: spacing.map(|s| s as f32),
        })
    }

    /// The ray's unit world direction (up to sign, the headlight's direction `L`) from its
    /// voxel-space step `d`: `normalize(d ⊙ spacing)` in f32, in this order of operations.
    #[inline]
    pub fn light_dir(&self, d: [f32; 3]) -> [f32; 3] {
        let w = [
            d[0] * self.spacing[0],
            d[1] * self.spacing[1],
            d[2] * self.spacing[2],
        ];
        let len = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        if len > 0.0 && len.is_finite() {
            [w[0] / len, w[1] / len, w[2] / len]
        } else {
            [0.0; 3]
        }
    }

    /// The colour factor `ka + kd·c` and the highlight `ks·c^shininess` of a sample with
    /// voxel-space gradient `g` (interpolated central differences, not yet scaled) seen along
    /// unit direction `l`: `c = min(1, |G·l| / sqrt(G·G))` with `G = g ⊙ gradient_scale`; when
    /// `G·G` is zero or not finite there is no normal and the sample gets `ka` alone.
    #[inline(always)]
    pub fn factors(&self, g: [f32; 3], l: [f32; 3]) -> [f32; 2] {
        let gs = self.gradient_scale;
        let (x, y, z) = (g[0] * gs[0], g[1] * gs[1], g[2] * gs[2]);
        let len2 = x * x + y * y + z * z;
        if !(len2 > 0.0 && len2 < f32::INFINITY) {
            return [self.ka, 0.0];
        }
        let c = ((x * l[0] + y * l[1] + z * l[2]).abs() / len2.sqrt()).min(1.0);
        [self.ka + self.kd * c, self.ks * c.powf(self.shininess)]
    }
}

impl Shader {
    /// Prepares a shader for voxels of `ty`; `exponent` is Δ / min spacing (the step factor).
    pub fn new(
        tf: &TransferFunction,
        range: ValueRange,
        compositing: Compositing,
        exponent: f64,
        ty: VoxelType,
    ) -> Result<Shader, RenderError> {
        if !(range.lo.is_finite() && range.hi.is_finite()) {
            return Err(RenderError::Transfer(format!(
                "value range [{}, {}] must be finite",
                range.lo, range.hi
            )));
        }
        let unit = (1u64 << value_shift(ty)) as f64;
        let (scale, bias) = if range.hi > range.lo {
            let w = range.hi - range.lo;
            (1.0 / (w * unit), -range.lo / w)
        } else {
            (0.0, 0.0)
        };
        let shade = match compositing {
            Compositing::Mip => Shade::Mip,
            Compositing::EmissionAbsorption => match tf {
                TransferFunction::Linear if exponent == 1.0 => Shade::LinearGrey,
                tf if tf.is_grey() => Shade::TableGrey(Lut::new(tf, exponent)),
                tf => Shade::TableRgb(Lut::new(tf, exponent)),
            },
        };
        let grey = !matches!(shade, Shade::TableRgb(_));
        let mut shader = Shader {
            shade,
            scale: scale as f32,
            bias: bias as f32,
            range,
            grey,
            zero_max: i32::MIN,
            simd: Simd::Auto,
            skip_cells: true,
            lighting: None,
        };
        shader.zero_max = shader.find_zero_max(ty);
        Ok(shader)
    }

    /// This shader with gradient shading (or without, for `None`). Shading applies to
    /// emission–absorption only: MIP is refused. Opacity, and so [`Shader::transparent`] and
    /// [`Shader::zero_max`], are unchanged.
    pub fn with_lighting(mut self, lighting: Option<Lighting>) -> Result<Shader, RenderError> {
        if lighting.is_some() && self.shade == Shade::Mip {
            return Err(RenderError::Shading(
                "applies to emission-absorption compositing, not MIP".into(),
            ));
        }
        self.lighting = lighting;
        Ok(self)
    }

    /// Whether every sample interpolated from voxels in `[vmin, vmax]` is fully transparent,
    /// exactly as the kernel computes it (so skipping such samples leaves every image bit
    /// unchanged): `s` is evaluated with the kernel's own f32 arithmetic at the extremes
    /// (interpolation never leaves the corners' range; for f32 voxels the range is widened by
    /// a few ulps to cover rounding), and the opacity — and for MIP, `s` itself — must be
    /// exactly zero over that range.
    pub fn transparent(&self, vmin: f64, vmax: f64, ty: VoxelType) -> bool {
        if !(vmin.is_finite() && vmax.is_finite()) {
            return false;
        }
        let unit = (1u64 << value_shift(ty)) as f64;
        let (lo, hi) = if ty == VoxelType::F32 {
            let pad = |v: f64| 4.0 * f32::EPSILON as f64 * v.abs().max(f32::MIN_POSITIVE as f64);
            (vmin - pad(vmin), vmax + pad(vmax))
        } else {
            (vmin, vmax)
        };
        #[allow(clippy::manual_clamp)]
        let s = |v: f64| {
            ((v * unit) as f32 * self.scale + self.bias)
                .max(0.0)
                .min(1.0)
        };
        let (s0, s1) = (s(lo), s(hi));
        match &self.shade {
            Shade::LinearGrey | Shade::Mip => s1 == 0.0,
            Shade::TableGrey(l) | Shade::TableRgb(l) => {
                let i0 = ((s0 * LUT_SIZE as f32) as usize).min(LUT_SIZE);
                let i1 = ((s1 * LUT_SIZE as f32) as usize + 1).min(LUT_SIZE);
                l.entries[i0..=i1].iter().all(|e| *e == [0.0; 4])
            }
        }
    }

    /// Binary search for [`Shader::zero_max`]: transparency of `[type min, v]` is monotone in
    /// `v` (a larger range is a superset).
    fn find_zero_max(&self, ty: VoxelType) -> i32 {
        let (lo, hi) = match ty {
            VoxelType::U8 => (0i32, 255i32),
            VoxelType::U16 => (0, 65535),
            VoxelType::I16 => (-32768, 32767),
            VoxelType::F32 => return i32::MIN,
        };
        let ok = |v: i32| self.transparent(lo as f64, v as f64, ty);
        if !ok(lo) {
            return i32::MIN;
        }
        let (mut good, mut bad) = (lo, hi + 1);
        if ok(hi) {
            return hi;
        }
        while bad - good > 1 {
            let mid = good + (bad - good) / 2;
            if ok(mid) {
                good = mid;
            } else {
                bad = mid;
            }
        }
        good
    }

    /// Channels of the image this shader produces: 1 (grey, MIP) or 4 (RGBA).
    pub fn channels(&self) -> usize {
        if self.grey {
            1
        } else {
            4
        }
    }
}

/// One case of compositing, monomorphised into the kernel's inner loop.
pub(crate) trait Composite {
    /// Adds a sample with normalised value `s`; returns true when the ray is done (opaque).
    fn add(&self, st: &mut RayState, s: f32) -> bool;
    /// [`Composite::add`] with gradient shading: `light` gives the colour factor and the
    /// highlight ([`Lighting::factors`]); it is called only for samples with `α' > 0` (the
    /// others add exactly nothing, shaded or not).
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool;
}

pub(crate) struct LinearGreyOp;
pub(crate) struct TableGreyOp<'a>(pub &'a Lut);
pub(crate) struct TableRgbOp<'a>(pub &'a Lut);
pub(crate) struct MipOp;

impl Composite for LinearGreyOp {
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let t = (1.0 - st.a) * s;
        st.c[0] += t * s;
        st.a += t;
        st.a > TERMINATION_ALPHA
    }
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool {
        if s == 0.0 {
            return false;
        }
        let [m, sp] = light();
        let t = (1.0 - st.a) * s;
        st.c[0] += t * (s * m + sp);
        st.a += t;
        st.a > TERMINATION_ALPHA
    }
}

impl Composite for TableGreyOp<'_> {
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let e = self.0.lookup(s);
        let t = 1.0 - st.a;
        st.c[0] += t * e[1];
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool {
        let e = self.0.lookup(s);
        if e[0] == 0.0 {
            return false;
        }
        let [m, sp] = light();
        let t = 1.0 - st.a;
        st.c[0] += t * (e[1] * m + e[0] * sp);
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
}

impl Composite for TableRgbOp<'_> {
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        let e = self.0.lookup(s);
        let t = 1.0 - st.a;
        st.c[0] += t * e[1];
        st.c[1] += t * e[2];
        st.c[2] += t * e[3];
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, light: impl FnOnce() -> [f32; 2]) -> bool {
        let e = self.0.lookup(s);
        if e[0] == 0.0 {
            return false;
        }
        let [m, sp] = light();
        let t = 1.0 - st.a;
        let h = e[0] * sp;
        st.c[0] += t * (e[1] * m + h);
        st.c[1] += t * (e[2] * m + h);
        st.c[2] += t * (e[3] * m + h);
        st.a += t * e[0];
        st.a > TERMINATION_ALPHA
    }
}

impl Composite for MipOp {
    #[inline(always)]
    fn add(&self, st: &mut RayState, s: f32) -> bool {
        st.max = st.max.max(s);
        false
    }
    /// MIP is never shaded ([`Shader::with_lighting`] refuses it).
    #[inline(always)]
    fn add_lit(&self, st: &mut RayState, s: f32, _light: impl FnOnce() -> [f32; 2]) -> bool {
        self.add(st, s)
    }
}

#[cfg(test)]
mod lighting_tests {
    use super::*;

    fn lighting() -> Lighting {
        Lighting::new(&Shading::default(), [1.0, 1.0, 2.0]).unwrap()
    }

    #[test]
    fn facing_the_light_gives_ka_plus_kd_plus_ks_and_grazing_gives_ka() {
        let l = lighting();
        let [m, h] = l.factors([0.0, 0.0, -3.0], [0.0, 0.0, 1.0]);
        assert!((m - 1.0).abs() < 1e-6 && (h - 0.3).abs() < 1e-6, "{m} {h}");
        let [m, h] = l.factors([5.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        assert_eq!((m, h), (0.3, 0.0));
    }

    #[test]
    fn gradients_are_scaled_by_the_spacing() {
        // Equal voxel differences along x and z are a world gradient (1/2, 0, 1/4): at
        // cos = 1/√5 from z, not 1/√2.
        let [m, _] = lighting().factors([1.0, 0.0, 1.0], [0.0, 0.0, 1.0]);
        let c = 1.0 / 5f32.sqrt();
        assert!((m - (0.3 + 0.7 * c)).abs() < 1e-6, "{m}");
    }

    #[test]
    fn no_normal_means_ambient_only() {
        let l = lighting();
        for g in [
            [0.0; 3],
            [f32::NAN, 0.0, 1.0],
            [f32::INFINITY, 0.0, 0.0],
            [1e30, 1e30, 0.0],
        ] {
            assert_eq!(l.factors(g, [0.0, 0.0, 1.0]), [0.3, 0.0], "{g:?}");
        }
    }

    #[test]
    fn bad_coefficients_and_mip_are_refused() {
        for s in [
            Shading {
                ka: -0.1,
                ..Shading::default()
            },
            Shading {
                kd: f64::NAN,
                ..Shading::default()
            },
            Shading {
                shininess: 0.0,
                ..Shading::default()
            },
        ] {
            assert!(Lighting::new(&s, [1.0; 3]).is_err(), "{s:?}");
        }
        let range = ValueRange { lo: 0.0, hi: 1.0 };
        let mip = Shader::new(
            &TransferFunction::Linear,
            range,
            Compositing::Mip,
            1.0,
            VoxelType::U8,
        )
        .unwrap();
        assert!(mip.with_lighting(Some(lighting())).is_err());
    }
}
