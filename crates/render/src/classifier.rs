//! Classification: what an interpolated sample contributes. The value becomes
//! `s = clamp(q·scale + bias, 0, 1)`, and `s` an opacity and colour through one case of a
//! closed set ([`Classification`]), optionally shaded by its gradient ([`GradientShading`]).

use std::sync::Arc;

use brickcast_store::VoxelType;

use crate::error::RenderError;
use crate::fixed_point::value_shift;
use crate::lut::{Lut, LUT_SIZE};
use crate::shading::GradientShading;
use crate::transfer::{
    Compositing, TransferFunction, ValueRange, DEFAULT_ATTENUATION, MAX_ATTENUATION,
};

/// The closed set of classification-and-compositing cases the kernels specialise on.
#[derive(Clone, Debug, PartialEq)]
pub enum Classification {
    /// α' = s, g = s: the paper's linear grey ramp at unit step (no table).
    LinearGrey,
    /// Grey through a table.
    TableGrey(Lut),
    /// Colour through a table.
    TableRgb(Lut),
    /// Maximum of s.
    Mip,
    /// Minimum of s.
    MinIp,
    /// Mean of s.
    Average,
    /// Attenuated maximum of s.
    AttenuatedMip,
    /// Additive grey through a table.
    AdditiveGrey(Lut),
    /// Additive colour through a table.
    AdditiveRgb(Lut),
    /// Isosurface (always shaded; see [`Classifier::with_iso_threshold`]).
    Iso(IsoSurface),
}

/// What the isosurface kernel needs: the threshold in the kernel's units and the surface's
/// colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IsoSurface {
    /// The threshold in data units.
    pub threshold: f64,
    /// The threshold in the kernel's units (`v·2^shift` for integer voxels, `v` for f32),
    /// rounded to f32: a sample hits when its interpolated value is at least this.
    pub(crate) threshold_q: f32,
    /// Colour of the surface before shading: the transfer function's colour at the
    /// threshold's `s` for a coloured function, white for a grey one.
    pub colour: [f32; 3],
}

/// Everything the kernels do with a sample after interpolating it: normalise, classify,
/// optionally shade. Built once per frame; read by every kernel and thread.
#[derive(Clone, Debug, PartialEq)]
pub struct Classifier {
    pub(crate) classification: Classification,
    /// The channels shown, for bricks of several channels ([`Classifier::for_channels`]).
    pub(crate) channels: Option<std::sync::Arc<ChannelSet>>,
    /// `s = clamp(q·scale + bias, 0, 1)` where q is the interpolated value in the kernel's
    /// fixed-point units (`v · 2^shift` for integer voxels, v for f32).
    pub(crate) scale: f32,
    pub(crate) bias: f32,
    pub(crate) range: ValueRange,
    /// See [`Classifier::zero_max`].
    pub(crate) zero_max: i32,
    pub(crate) shading: Option<GradientShading>,
    /// Colour the image is composited over (see [`Classifier::with_background`]).
    pub(crate) background: Option<[f32; 3]>,
    /// Attenuated MIP: the step in units of level 0's smallest voxel spacing (the camera's
    /// step × the level's sample factor), and minus the attenuation, both in f32.
    pub(crate) att_step: f32,
    pub(crate) neg_attenuation: f32,
    /// `2^shift` of the voxel type (1 for f32): data units to the kernel's.
    pub(crate) unit: f64,
    /// The transfer function where the image's colour comes from it after the ray: a
    /// coloured function of an isosurface (its colour at the threshold), and the function of
    /// a MIP or minimum-intensity classifier (a channel's colour at its extremum when several
    /// channels are shown, [`Classifier::for_channels`]; one channel's projection is grey).
    tf: Option<TransferFunction>,
}

impl Classifier {
    /// Prepares the classification of voxels of `ty`: `tf` over `range`, composited by
    /// `compositing`; `exponent` is Δ / min spacing (the opacity-correction step factor).
    pub fn new(
        tf: &TransferFunction,
        range: ValueRange,
        compositing: Compositing,
        exponent: f64,
        ty: VoxelType,
    ) -> Result<Classifier, RenderError> {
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
        let classification = match compositing {
            Compositing::Mip => Classification::Mip,
            Compositing::MinIp => Classification::MinIp,
            Compositing::Average => Classification::Average,
            Compositing::AttenuatedMip => Classification::AttenuatedMip,
            Compositing::Additive if tf.is_grey() => {
                Classification::AdditiveGrey(Lut::new(tf, exponent))
            }
            Compositing::Additive => Classification::AdditiveRgb(Lut::new(tf, exponent)),
            // The threshold defaults to the middle of the range until one is set.
            Compositing::Iso => Classification::Iso(IsoSurface {
                threshold: 0.0,
                threshold_q: 0.0,
                colour: [1.0; 3],
            }),
            Compositing::EmissionAbsorption => match tf {
                TransferFunction::Linear if exponent == 1.0 => Classification::LinearGrey,
                tf if tf.is_grey() => Classification::TableGrey(Lut::new(tf, exponent)),
                tf => Classification::TableRgb(Lut::new(tf, exponent)),
            },
        };
        let mut c = Classifier {
            classification,
            channels: None,
            scale: scale as f32,
            bias: bias as f32,
            range,
            zero_max: i32::MIN,
            shading: None,
            background: None,
            att_step: exponent as f32,
            neg_attenuation: -DEFAULT_ATTENUATION as f32,
            unit,
            tf: match compositing {
                Compositing::Iso if !tf.is_grey() => Some(tf.clone()),
                Compositing::Mip | Compositing::MinIp => Some(tf.clone()),
                _ => None,
            },
        };
        if compositing == Compositing::Iso {
            return c.with_iso_threshold(0.5 * (range.lo + range.hi), ty);
        }
        c.zero_max = c.find_zero_max(ty);
        Ok(c)
    }

    /// This isosurface classifier with threshold `v` in data units (finite; other
    /// compositings ignore it). A sample hits when its interpolated value, in the kernel's
    /// units, is at least `v` in those units rounded to f32 (`docs/rendering.md`
    /// § Isosurface); the surface is white for a grey transfer function, else the function's
    /// colour at `s(v)`.
    pub fn with_iso_threshold(mut self, v: f64, ty: VoxelType) -> Result<Classifier, RenderError> {
        if !v.is_finite() {
            return Err(RenderError::Transfer(format!(
                "iso threshold {v} must be a finite number"
            )));
        }
        if let Classification::Iso(iso) = &mut self.classification {
            iso.threshold = v;
            iso.threshold_q = (v * self.unit) as f32;
            iso.colour = match &self.tf {
                Some(tf) => tf.eval(self.range.normalise(v)).1.map(|c| c as f32),
                None => [1.0; 3],
            };
            self.zero_max = self.find_zero_max(ty);
        }
        Ok(self)
    }

    /// This classifier with gradient shading (or without, for `None`). Shading applies to
    /// emission–absorption only: MIP is refused. Opacity, and so [`Classifier::transparent`]
    /// and [`Classifier::zero_max`], are unchanged. Shaded samples read one voxel further
    /// than unshaded ones, so bricks need a halo of at least 2.
    pub fn with_shading(
        mut self,
        shading: Option<GradientShading>,
    ) -> Result<Classifier, RenderError> {
        if shading.is_some() && !(self.emission_absorption() || self.iso()) {
            return Err(RenderError::Shading(format!(
                "applies to emission-absorption compositing, not {}",
                self.mode_name()
            )));
        }
        self.shading = shading;
        Ok(self)
    }

    /// This classifier compositing each pixel over `background` (RGB in [0, 1]) at the end of
    /// its ray: `out = C + (1 − A)·background` per channel, an opaque pixel. Emission–
    /// absorption, iso and projections of several channels ([`ChannelSet::projection`]; the
    /// projections of one channel are refused). The image then has one channel if both the colours
    /// and the background are grey, else three (RGB, not premultiplied). `None`: no
    /// background, today's premultiplied images.
    pub fn with_background(
        mut self,
        background: Option<[f64; 3]>,
    ) -> Result<Classifier, RenderError> {
        if let Some(bg) = background {
            let projected = self.channel_set().is_some_and(|s| s.projection.is_some());
            if !(self.emission_absorption() || self.iso() || projected) {
                return Err(RenderError::Transfer(format!(
                    "a background applies to emission-absorption and iso compositing and to \
                     projections of several channels, not {}",
                    self.mode_name()
                )));
            }
            if !bg.iter().all(|c| (0.0..=1.0).contains(c)) {
                return Err(RenderError::Transfer(format!(
                    "background {bg:?}: each component must be in [0, 1]"
                )));
            }
        }
        self.background = background.map(|b| b.map(|c| c as f32));
        Ok(self)
    }

    /// This classifier with the attenuation of attenuated MIP (finite, in
    /// `[0, MAX_ATTENUATION]`; [`DEFAULT_ATTENUATION`] unless set). Other compositings
    /// ignore it.
    pub fn with_attenuation(mut self, attenuation: f64) -> Result<Classifier, RenderError> {
        if !(attenuation.is_finite() && (0.0..=MAX_ATTENUATION).contains(&attenuation)) {
            return Err(RenderError::Transfer(format!(
                "attenuation {attenuation} must be in [0, {MAX_ATTENUATION}]"
            )));
        }
        self.neg_attenuation = -attenuation as f32;
        Ok(self)
    }

    /// Attenuated MIP's terms as the kernels use them: `h` (the step in units of level 0's
    /// smallest voxel spacing, times the level's sample factor) and `−A` (docs/rendering.md
    /// § Compositing).
    pub fn attenuation_terms(&self) -> (f32, f32) {
        (self.att_step, self.neg_attenuation)
    }

    /// Whether the case composites by emission–absorption (the only one that can be shaded,
    /// have a background, terminate early and so occlude bricks).
    pub fn emission_absorption(&self) -> bool {
        matches!(
            self.classification,
            Classification::LinearGrey | Classification::TableGrey(_) | Classification::TableRgb(_)
        )
    }

    /// Whether the case is an isosurface.
    pub fn iso(&self) -> bool {
        matches!(self.classification, Classification::Iso(_))
    }

    /// The compositing's name in messages.
    fn mode_name(&self) -> &'static str {
        match self.classification {
            Classification::Mip => "MIP",
            Classification::MinIp => "minimum intensity projection",
            Classification::Average => "average",
            Classification::AttenuatedMip => "attenuated MIP",
            Classification::AdditiveGrey(_) | Classification::AdditiveRgb(_) => "additive",
            Classification::Iso(_) => "iso",
            _ => "emission-absorption",
        }
    }

    /// Whether a ray that meets only transparent bricks ([`Classifier::transparent`]) ends
    /// as [`crate::RayState::UNTOUCHED`], so that tiles onto which no other brick projects
    /// need not be traced ([`crate::covered_tiles`]). Not for minimum intensity projection:
    /// there such a ray shows 1 if it has samples, 0 if not.
    pub fn untouched_if_transparent(&self) -> bool {
        self.classification != Classification::MinIp
    }

    /// The background the image is composited over, if any.
    pub fn background(&self) -> Option<[f32; 3]> {
        self.background
    }

    /// The classification case.
    pub fn classification(&self) -> &Classification {
        &self.classification
    }

    /// The value range mapped to s ∈ [0, 1].
    pub fn range(&self) -> ValueRange {
        self.range
    }

    /// Gradient shading, if any.
    pub fn shading(&self) -> Option<&GradientShading> {
        self.shading.as_ref()
    }

    /// Integer voxels: the largest raw value `v` such that every sample whose eight corners
    /// are all at most `v` is exactly transparent ([`Classifier::transparent`] over
    /// `[type minimum, v]`); the kernels skip such samples without interpolating them.
    /// `i32::MIN` when no value qualifies (and for f32 voxels).
    pub fn zero_max(&self) -> i32 {
        self.zero_max
    }

    /// Whether the image is grey (one channel): every case but [`Classification::TableRgb`],
    /// [`Classification::AdditiveRgb`], an isosurface of a coloured transfer function and a
    /// projection of several channels ([`ChannelSet::projection`]).
    pub fn grey(&self) -> bool {
        let coloured = matches!(
            self.classification,
            Classification::TableRgb(_) | Classification::AdditiveRgb(_)
        ) || (self.iso() && self.tf.is_some())
            || self.channel_set().is_some_and(|s| s.projection.is_some());
        !coloured
    }

    /// Channels of the image: 1 (grey, MIP), 4 (RGBA, premultiplied), or with a background 1
    /// (grey colours over a grey background) or 3 (opaque RGB).
    pub fn channels(&self) -> usize {
        match self.background {
            None if self.grey() => 1,
            None => 4,
            Some(b) if self.grey() && b[0] == b[1] && b[1] == b[2] => 1,
            Some(_) => 3,
        }
    }

    /// Whether every sample interpolated from voxels in `[vmin, vmax]` is fully transparent,
    /// exactly as the kernel computes it (so skipping such samples leaves every image bit
    /// unchanged): `s` is evaluated with the kernel's own f32 arithmetic at the extremes
    /// (interpolation never leaves the corners' range; for f32 voxels the range is widened by
    /// a few ulps to cover rounding), and the opacity — and for MIP, `s` itself — must be
    /// exactly zero over that range. For minimum intensity projection `s` must be exactly 1
    /// (a ray's minimum starts at 1, so such a sample changes nothing); for the average never
    /// (every sample counts). Never true for a non-finite bound.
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
        match &self.classification {
            // s = 0 adds 0 to the attenuated sum and can raise no maximum.
            Classification::LinearGrey | Classification::Mip | Classification::AttenuatedMip => {
                s1 == 0.0
            }
            // s is monotone in v (f32 rounding is), so s(lo) = 1 makes every s = 1.
            Classification::MinIp => s0 == 1.0,
            // Every sample counts (it moves the mean), so no brick is transparent and no
            // sample is passed over.
            Classification::Average => false,
            // No hit: the interpolated value (in [lo, hi], widened for f32) stays below the
            // threshold, compared as the kernel compares.
            Classification::Iso(iso) => ((hi * unit) as f32) < iso.threshold_q,
            // Additive: a sample with a zero entry adds (1 − C)·0 = 0 to every channel.
            Classification::TableGrey(l)
            | Classification::TableRgb(l)
            | Classification::AdditiveGrey(l)
            | Classification::AdditiveRgb(l) => {
                let i0 = ((s0 * LUT_SIZE as f32) as usize).min(LUT_SIZE);
                let i1 = ((s1 * LUT_SIZE as f32) as usize + 1).min(LUT_SIZE);
                l.entries()[i0..=i1].iter().all(|e| *e == [0.0; 4])
            }
        }
    }

    /// Binary search for [`Classifier::zero_max`]: transparency of `[type min, v]` is
    /// monotone in `v` (a larger range is a superset).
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
}

// ---------------------------------------------------------------------------------------------
// Several channels: the classifiers of the channels a frame shows (the kernel is
// `multi_channel.rs`)
// ---------------------------------------------------------------------------------------------

/// The most channels a frame shows at once (a store's most channels).
pub const MAX_SHOWN: usize = brickcast_store::MAX_CHANNELS as usize;

/// The most channels a MIP or minimum intensity projection of several channels shows at once:
/// a ray keeps one extremum per channel in the slots of its [`crate::RayState`].
pub const MAX_PROJECTED: usize = 5;

/// The channels a frame shows, each with its own classifier (unshaded emission–absorption,
/// or all MIP, or all minimum intensity projection).
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelSet {
    /// (the store's channel, its classifier), in the order given.
    pub(crate) shown: Vec<(u32, Classifier)>,
    /// What the kernel reads of each channel, in the same order: emission–absorption of two
    /// or more channels, every channel through its table (a grey table as it is, the linear
    /// map tabulated); a projection, every channel's normalisation and bound (its table at a
    /// unit step, the colour at the extremum).
    pub(crate) tables: Vec<ChannelTable>,
    /// Planes of the store's bricks.
    pub(crate) planes: u32,
    /// MIP or minimum intensity projection of the channels (`None`: emission–absorption).
    pub(crate) projection: Option<ChannelProjection>,
}

/// How a projection of several channels keeps each channel's extremum along the ray.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChannelProjection {
    /// The largest `s` of each channel.
    Max,
    /// The smallest `s` of each channel.
    Min,
}

/// One shown channel as the kernel reads it: its normalisation, exactly-transparent bound
/// and table.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ChannelTable {
    pub(crate) scale: f32,
    pub(crate) bias: f32,
    pub(crate) zero_max: i32,
    pub(crate) lut: Lut,
}

impl ChannelSet {
    /// The channels shown: (store channel, classifier).
    pub fn shown(&self) -> &[(u32, Classifier)] {
        &self.shown
    }

    /// MIP or minimum intensity projection of the channels, or `None` (emission–absorption).
    pub fn projection(&self) -> Option<ChannelProjection> {
        self.projection
    }

    /// The premultiplied RGBA pixel of a projection whose channels' extrema are `s[j]` (in
    /// the order shown): each channel's opacity `α_j` and premultiplied colour `α_j·rgb_j`
    /// at `s[j]` from its transfer function (unit step), added over the channels and clamped
    /// at 1 — colour `min(1, Σ_j α_j·rgb_j)`, opacity `min(1, Σ_j α_j)`. A MIP channel whose
    /// maximum is 0 adds nothing (as a ray that meets none of its samples).
    pub fn projected_pixel(&self, s: &[f32]) -> [f32; 4] {
        let mut out = [0.0f32; 4];
        for (t, &v) in self.tables.iter().zip(s) {
            if self.projection == Some(ChannelProjection::Max) && v == 0.0 {
                continue;
            }
            let e = t.lut.lookup(v);
            out[0] += e[1];
            out[1] += e[2];
            out[2] += e[3];
            out[3] += e[0];
        }
        out.map(|v| v.min(1.0))
    }
}

impl Classifier {
    /// The classifier of a frame showing `shown` — (channel of the store, that channel's
    /// classifier) — of a store of `planes` channels. The channels' classifiers are all
    /// unshaded emission–absorption, or all MIP, or all minimum intensity projection (at most
    /// [`MAX_PROJECTED`] channels). Emission–absorption of one shown channel classifies as
    /// that channel's classifier does; of several, and every projection, the image is RGBA.
    /// Refuses an empty list, a channel out of range or shown twice, and other classifiers.
    pub fn for_channels(
        shown: Vec<(u32, Classifier)>,
        planes: u32,
    ) -> Result<Classifier, RenderError> {
        let err = |s: String| Err(RenderError::Transfer(s));
        if shown.is_empty() {
            return err("no channel is shown (turn at least one on)".into());
        }
        let projection = match shown[0].1.classification {
            Classification::Mip => Some(ChannelProjection::Max),
            Classification::MinIp => Some(ChannelProjection::Min),
            _ => None,
        };
        for (i, (ch, c)) in shown.iter().enumerate() {
            if *ch >= planes {
                return err(format!(
                    "channel {ch} does not exist (the store has {planes} channels, 0..={})",
                    planes - 1
                ));
            }
            if shown[..i].iter().any(|(o, _)| o == ch) {
                return err(format!("channel {ch} is given twice"));
            }
            let same = match projection {
                Some(ChannelProjection::Max) => c.classification == Classification::Mip,
                Some(ChannelProjection::Min) => c.classification == Classification::MinIp,
                None => c.emission_absorption(),
            };
            if !same || c.shading.is_some() || c.background.is_some() {
                return err(format!(
                    "channel {ch}: several channels composite by unshaded emission-absorption, \
                     MIP or minip, the same for every channel (not {}, not --shading)",
                    c.mode_name()
                ));
            }
        }
        if projection.is_some() && shown.len() > MAX_PROJECTED {
            return err(format!(
                "{} channels shown: a projection of several channels shows at most \
                 {MAX_PROJECTED} at once (turn some off)",
                shown.len()
            ));
        }
        let tables = if shown.len() > 1 || projection.is_some() {
            shown
                .iter()
                .map(|(_, c)| ChannelTable {
                    scale: c.scale,
                    bias: c.bias,
                    zero_max: c.zero_max,
                    lut: match (&c.classification, &c.tf) {
                        (Classification::TableGrey(l) | Classification::TableRgb(l), _) => {
                            l.clone()
                        }
                        // A projection's colour at the extremum: its function at a unit step.
                        (Classification::Mip | Classification::MinIp, Some(tf)) => {
                            Lut::new(tf, 1.0)
                        }
                        // `LinearGrey` is the linear map at a unit step (no table).
                        _ => Lut::new(&TransferFunction::Linear, 1.0),
                    },
                })
                .collect()
        } else {
            Vec::new()
        };
        let mut outer = shown[0].1.clone();
        if shown.len() > 1 && projection.is_none() {
            outer.classification =
                Classification::TableRgb(Lut::new(&TransferFunction::Linear, 1.0));
        }
        // Cells are leapt per channel inside the kernel, never by the traversal.
        outer.zero_max = i32::MIN;
        outer.channels = Some(Arc::new(ChannelSet {
            shown,
            tables,
            planes,
            projection,
        }));
        Ok(outer)
    }

    /// The channels this classifier shows, when it classifies bricks of several channels.
    pub fn channel_set(&self) -> Option<&ChannelSet> {
        self.channels.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shading::BlinnPhong;

    #[test]
    fn mip_cannot_be_shaded() {
        let range = ValueRange { lo: 0.0, hi: 1.0 };
        let mip = Classifier::new(
            &TransferFunction::Linear,
            range,
            Compositing::Mip,
            1.0,
            VoxelType::U8,
        )
        .unwrap();
        let shading = GradientShading::new(&BlinnPhong::default(), [1.0; 3]).unwrap();
        assert!(mip.with_shading(Some(shading)).is_err());
    }

    #[test]
    fn zero_max_is_the_largest_exactly_transparent_value() {
        // Linear grey over [100, 200] of u8: s = 0 up to 100 exactly.
        let c = Classifier::new(
            &TransferFunction::Linear,
            ValueRange {
                lo: 100.0,
                hi: 200.0,
            },
            Compositing::EmissionAbsorption,
            1.0,
            VoxelType::U8,
        )
        .unwrap();
        let z = c.zero_max();
        assert!((99..=100).contains(&z), "{z}");
        assert!(c.transparent(0.0, z as f64, VoxelType::U8));
        assert!(!c.transparent(0.0, z as f64 + 1.0, VoxelType::U8));
        assert!(!c.transparent(0.0, f64::INFINITY, VoxelType::U8));
    }
}
