//! Element types of input files, wider than the store's [`VoxelType`] set, and the one rule by
//! which every reader turns them into stored voxels (`docs/inputs.md` § Voxel types).
//!
//! The rule, in order:
//!
//! 1. u8, u16, i16 and f32 without scaling are stored as they are.
//! 2. Integer samples with integer scaling (slope and intercept whole numbers; no scaling
//!    counts as slope 1, intercept 0) become the first of **i16**, **u16** that holds every
//!    scaled value: judged from the type's range when that already fits, else from a first
//!    pass over the data ([`Conversion::needs_survey`]). i8 is therefore i16, and an int32
//!    label map whose labels fit is i16. When neither fits, **f32** if every value is an
//!    integer of magnitude ≤ 2^24 (exact in f32); otherwise the conversion is refused unless
//!    the caller accepts rounding ([`Rounding::Accept`], `--dtype f32`).
//! 3. Everything else — float samples, non-integer scaling — becomes **f32**: slope × value +
//!    intercept computed in f64 and rounded to the nearest f32. Unscaled f64 is refused
//!    unless every value survives that rounding unchanged (or rounding is accepted), and a
//!    finite value whose result is not finite in f32 (a slope of 1e300) is always refused.
//!
//! Values are little endian everywhere here: readers swap byte order before converting.

use std::fmt;

use crate::error::Num;
use crate::voxel::VoxelType;

/// Scalar type of the samples in an input file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SampleType {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
}

/// Largest integer magnitude every value up to which f32 holds exactly.
const F32_EXACT_INT: f64 = (1u32 << 24) as f64;

impl SampleType {
    /// Bytes per sample.
    pub const fn size(self) -> usize {
        match self {
            SampleType::U8 | SampleType::I8 => 1,
            SampleType::U16 | SampleType::I16 => 2,
            SampleType::U32 | SampleType::I32 | SampleType::F32 => 4,
            SampleType::U64 | SampleType::I64 | SampleType::F64 => 8,
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            SampleType::U8 => "u8",
            SampleType::I8 => "i8",
            SampleType::U16 => "u16",
            SampleType::I16 => "i16",
            SampleType::U32 => "u32",
            SampleType::I32 => "i32",
            SampleType::U64 => "u64",
            SampleType::I64 => "i64",
            SampleType::F32 => "f32",
            SampleType::F64 => "f64",
        }
    }

    pub const fn is_float(self) -> bool {
        matches!(self, SampleType::F32 | SampleType::F64)
    }

    /// The stored type with the same values, where one exists.
    pub const fn stored(self) -> Option<VoxelType> {
        match self {
            SampleType::U8 => Some(VoxelType::U8),
            SampleType::U16 => Some(VoxelType::U16),
            SampleType::I16 => Some(VoxelType::I16),
            SampleType::F32 => Some(VoxelType::F32),
            _ => None,
        }
    }

    /// The smallest and largest value of an integer type (`None` for floats).
    pub fn integer_range(self) -> Option<(f64, f64)> {
        Some(match self {
            SampleType::U8 => (0.0, u8::MAX as f64),
            SampleType::I8 => (i8::MIN as f64, i8::MAX as f64),
            SampleType::U16 => (0.0, u16::MAX as f64),
            SampleType::I16 => (i16::MIN as f64, i16::MAX as f64),
            SampleType::U32 => (0.0, u32::MAX as f64),
            SampleType::I32 => (i32::MIN as f64, i32::MAX as f64),
            SampleType::U64 => (0.0, u64::MAX as f64),
            SampleType::I64 => (i64::MIN as f64, i64::MAX as f64),
            SampleType::F32 | SampleType::F64 => return None,
        })
    }

    /// Sample `i` of little-endian `bytes` as f64 (exact for every type but 64-bit integers
    /// beyond 2^53, which no rule stores exactly anyway: they exceed 2^24 and are refused).
    #[inline]
    pub fn get(self, bytes: &[u8], i: usize) -> f64 {
        let s = self.size();
        let b = &bytes[i * s..i * s + s];
        let a = |n: usize| -> [u8; 8] {
            let mut x = [0u8; 8];
            x[..n].copy_from_slice(&b[..n]);
            x
        };
        match self {
            SampleType::U8 => b[0] as f64,
            SampleType::I8 => b[0] as i8 as f64,
            SampleType::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            SampleType::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            SampleType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            SampleType::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            SampleType::U64 => u64::from_le_bytes(a(8)) as f64,
            SampleType::I64 => i64::from_le_bytes(a(8)) as f64,
            SampleType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            SampleType::F64 => f64::from_le_bytes(a(8)),
        }
    }
}

impl fmt::Display for SampleType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl From<VoxelType> for SampleType {
    fn from(t: VoxelType) -> SampleType {
        match t {
            VoxelType::U8 => SampleType::U8,
            VoxelType::U16 => SampleType::U16,
            VoxelType::I16 => SampleType::I16,
            VoxelType::F32 => SampleType::F32,
        }
    }
}

/// A linear map applied to every sample: `slope × value + intercept` (NIfTI `scl_slope`,
/// DICOM `RescaleSlope`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaling {
    pub slope: f64,
    pub intercept: f64,
}

impl Scaling {
    pub const IDENTITY: Scaling = Scaling {
        slope: 1.0,
        intercept: 0.0,
    };

    pub fn is_identity(&self) -> bool {
        self.slope == 1.0 && self.intercept == 0.0
    }

    /// Whether slope and intercept are whole numbers.
    pub fn is_integer(&self) -> bool {
        self.slope.fract() == 0.0 && self.intercept.fract() == 0.0
    }

    #[inline]
    fn apply(&self, v: f64) -> f64 {
        if self.is_identity() {
            v
        } else {
            self.slope * v + self.intercept
        }
    }

    /// The scaled range of `lo..=hi`.
    fn range(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (a, b) = (self.apply(lo), self.apply(hi));
        (a.min(b), a.max(b))
    }
}

/// Whether the caller accepts rounding to f32 where rule 2 or 3 would otherwise refuse.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Rounding {
    #[default]
    Refuse,
    /// `--dtype f32` with an input that has a header.
    Accept,
}

/// What a pass over the (scaled) data found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Survey {
    /// Smallest and largest finite scaled value (`+∞, −∞` when none).
    pub lo: f64,
    pub hi: f64,
    /// Whether every finite scaled value is exact in f32.
    pub f32_exact: bool,
}

impl Default for Survey {
    fn default() -> Survey {
        Survey {
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
            f32_exact: true,
        }
    }
}

impl Survey {
    /// Adds the little-endian samples in `bytes`.
    pub fn add(&mut self, from: SampleType, scaling: Scaling, bytes: &[u8]) {
        for i in 0..bytes.len() / from.size() {
            let v = scaling.apply(from.get(bytes, i));
            if !v.is_finite() {
                continue;
            }
            self.lo = self.lo.min(v);
            self.hi = self.hi.max(v);
            if self.f32_exact && (v as f32) as f64 != v {
                self.f32_exact = false;
            }
        }
    }
}

/// How one input's samples become stored voxels, chosen by [`Conversion::choose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conversion {
    pub from: SampleType,
    pub scaling: Scaling,
    pub to: VoxelType,
}

/// Why a conversion was refused; `Display` is the reason, for the caller to prefix with the
/// file.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal(pub String);

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

fn fits(to: VoxelType, lo: f64, hi: f64) -> bool {
    match to.integer_range() {
        Some((a, b)) => lo >= a && hi <= b,
        None => true,
    }
}

impl Conversion {
    /// The output an integer-scaled integer input takes from its type's range alone, if any.
    fn from_type_range(from: SampleType, scaling: Scaling) -> Option<VoxelType> {
        if let (Some(t), true) = (from.stored(), scaling.is_identity()) {
            return Some(t);
        }
        if from.is_float() || !scaling.is_integer() {
            return None;
        }
        let (lo, hi) = from.integer_range()?;
        let (lo, hi) = scaling.range(lo, hi);
        [VoxelType::I16, VoxelType::U16]
            .into_iter()
            .find(|&t| fits(t, lo, hi))
    }

    /// Whether [`Conversion::choose`] needs a [`Survey`] of the data first.
    pub fn needs_survey(from: SampleType, scaling: Scaling, rounding: Rounding) -> bool {
        if Self::from_type_range(from, scaling).is_some() {
            return false;
        }
        if !from.is_float() && scaling.is_integer() {
            return true;
        }
        from == SampleType::F64 && scaling.is_identity() && rounding == Rounding::Refuse
    }

    /// Chooses the stored type by the module's rule; `survey` is required when
    /// [`Conversion::needs_survey`] says so.
    pub fn choose(
        from: SampleType,
        scaling: Scaling,
        survey: Option<&Survey>,
        rounding: Rounding,
    ) -> Result<Conversion, Refusal> {
        if !scaling.slope.is_finite() || !scaling.intercept.is_finite() || scaling.slope == 0.0 {
            return Err(Refusal(format!(
                "scale factors slope {} and intercept {} must be finite, and the slope non-zero",
                Num(scaling.slope),
                Num(scaling.intercept)
            )));
        }
        let done = |to| Ok(Conversion { from, scaling, to });
        if let Some(to) = Self::from_type_range(from, scaling) {
            return done(to);
        }
        let needs = Self::needs_survey(from, scaling, rounding);
        let s = match (needs, survey) {
            (true, Some(s)) => Some(*s),
            (true, None) => {
                return Err(Refusal(
                    "internal: the conversion needs a pass over the data first".into(),
                ))
            }
            (false, _) => None,
        };
        if !from.is_float() && scaling.is_integer() {
            let s = s.expect("integer conversions are surveyed");
            if s.lo > s.hi {
                // No values at all: an empty volume is refused elsewhere; store as i16.
                return done(VoxelType::I16);
            }
            if let Some(t) = [VoxelType::I16, VoxelType::U16]
                .into_iter()
                .find(|&t| fits(t, s.lo, s.hi))
            {
                return done(t);
            }
            if s.lo.abs().max(s.hi.abs()) <= F32_EXACT_INT || rounding == Rounding::Accept {
                return done(VoxelType::F32);
            }
            return Err(Refusal(format!(
                "{from} values {}..{} fit neither i16 nor u16, and f32 would round them \
                 (integers beyond ±2^24); pass --dtype f32 to accept the rounding",
                Num(s.lo),
                Num(s.hi)
            )));
        }
        if let Some(s) = s {
            if !s.f32_exact {
                return Err(Refusal(format!(
                    "{from} values (range {}..{}) are not all exact in f32, the widest stored \
                     type; pass --dtype f32 to accept rounding to f32",
                    Num(s.lo),
                    Num(s.hi)
                )));
            }
        }
        done(VoxelType::F32)
    }

    /// Whether samples are copied unchanged.
    pub fn is_identity(&self) -> bool {
        self.from.stored() == Some(self.to) && self.scaling.is_identity()
    }

    /// Converts the little-endian samples of `src` into the little-endian voxels of `dst`
    /// (`dst.len() / to.size()` samples). On a value the output cannot hold — a finite value
    /// whose f32 is not finite, or an integer out of range (only if the survey was wrong) —
    /// returns the voxel index and the value.
    pub fn apply(&self, src: &[u8], dst: &mut [u8]) -> Result<(), (usize, f64)> {
        if self.is_identity() {
            dst.copy_from_slice(src);
            return Ok(());
        }
        let n = dst.len() / self.to.size();
        debug_assert_eq!(src.len(), n * self.from.size());
        for i in 0..n {
            let x = self.from.get(src, i);
            let v = self.scaling.apply(x);
            match self.to {
                VoxelType::F32 => {
                    let f = v as f32;
                    if x.is_finite() && !f.is_finite() {
                        return Err((i, v));
                    }
                    dst[4 * i..4 * i + 4].copy_from_slice(&f.to_le_bytes());
                }
                VoxelType::I16 => {
                    if !(i16::MIN as f64..=i16::MAX as f64).contains(&v) {
                        return Err((i, v));
                    }
                    dst[2 * i..2 * i + 2].copy_from_slice(&(v as i16).to_le_bytes());
                }
                VoxelType::U16 => {
                    if !(0.0..=u16::MAX as f64).contains(&v) {
                        return Err((i, v));
                    }
                    dst[2 * i..2 * i + 2].copy_from_slice(&(v as u16).to_le_bytes());
                }
                VoxelType::U8 => {
                    if !(0.0..=u8::MAX as f64).contains(&v) {
                        return Err((i, v));
                    }
                    dst[i] = v as u8;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn choose(from: SampleType, s: Scaling, survey: Option<Survey>) -> Result<VoxelType, Refusal> {
        Conversion::choose(from, s, survey.as_ref(), Rounding::Refuse).map(|c| c.to)
    }

    fn survey(from: SampleType, s: Scaling, bytes: &[u8]) -> Survey {
        let mut v = Survey::default();
        v.add(from, s, bytes);
        v
    }

    #[test]
    fn the_rule_picks_the_documented_types() {
        let id = Scaling::IDENTITY;
        for t in [
            VoxelType::U8,
            VoxelType::U16,
            VoxelType::I16,
            VoxelType::F32,
        ] {
            assert_eq!(choose(t.into(), id, None), Ok(t));
        }
        assert_eq!(choose(SampleType::I8, id, None), Ok(VoxelType::I16));
        assert!(!Conversion::needs_survey(
            SampleType::I8,
            id,
            Rounding::Refuse
        ));
        // u16 with intercept −1024: [−1024, 64511] fits neither from the type: surveyed.
        let ct = Scaling {
            slope: 1.0,
            intercept: -1024.0,
        };
        assert!(Conversion::needs_survey(
            SampleType::U16,
            ct,
            Rounding::Refuse
        ));
        let bytes: Vec<u8> = [0u16, 3000].iter().flat_map(|v| v.to_le_bytes()).collect();
        let s = survey(SampleType::U16, ct, &bytes);
        assert_eq!((s.lo, s.hi), (-1024.0, 1976.0));
        assert_eq!(choose(SampleType::U16, ct, Some(s)), Ok(VoxelType::I16));
        // int32 labels 0..40000 → u16; up to 2^24 → f32; beyond → refused naming --dtype f32.
        let i32s = |v: &[i32]| -> Vec<u8> { v.iter().flat_map(|v| v.to_le_bytes()).collect() };
        let s = survey(SampleType::I32, id, &i32s(&[0, 40000]));
        assert_eq!(choose(SampleType::I32, id, Some(s)), Ok(VoxelType::U16));
        let s = survey(SampleType::I32, id, &i32s(&[-5, 1 << 24]));
        assert_eq!(choose(SampleType::I32, id, Some(s)), Ok(VoxelType::F32));
        let s = survey(SampleType::I32, id, &i32s(&[0, (1 << 24) + 1]));
        let e = choose(SampleType::I32, id, Some(s)).unwrap_err();
        assert!(e.0.contains("--dtype f32"), "{e}");
        let c = Conversion::choose(SampleType::I32, id, Some(&s), Rounding::Accept).unwrap();
        assert_eq!(c.to, VoxelType::F32);
    }

    #[test]
    fn f64_is_stored_only_when_exact_unless_rounding_is_accepted() {
        let id = Scaling::IDENTITY;
        let f64s = |v: &[f64]| -> Vec<u8> { v.iter().flat_map(|v| v.to_le_bytes()).collect() };
        let exact = survey(
            SampleType::F64,
            id,
            &f64s(&[0.5, -3.0, f64::NAN, 1e30f32 as f64]),
        );
        assert_eq!(choose(SampleType::F64, id, Some(exact)), Ok(VoxelType::F32));
        let inexact = survey(SampleType::F64, id, &f64s(&[0.1]));
        let e = choose(SampleType::F64, id, Some(inexact)).unwrap_err();
        assert!(e.0.contains("--dtype f32"), "{e}");
        assert!(!Conversion::needs_survey(
            SampleType::F64,
            id,
            Rounding::Accept
        ));
        let c = Conversion::choose(SampleType::F64, id, None, Rounding::Accept).unwrap();
        let mut out = [0u8; 4];
        c.apply(&0.1f64.to_le_bytes(), &mut out).unwrap();
        assert_eq!(f32::from_le_bytes(out), 0.1f32);
    }

    #[test]
    fn scaling_is_applied_and_overflow_refused() {
        let s = Scaling {
            slope: 0.5,
            intercept: 10.0,
        };
        let c = Conversion::choose(SampleType::I16, s, None, Rounding::Refuse).unwrap();
        assert_eq!(c.to, VoxelType::F32);
        let src: Vec<u8> = [-4i16, 3].iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut out = [0u8; 8];
        c.apply(&src, &mut out).unwrap();
        assert_eq!(f32::from_le_bytes(out[..4].try_into().unwrap()), 8.0);
        assert_eq!(f32::from_le_bytes(out[4..].try_into().unwrap()), 11.5);
        let huge = Scaling {
            slope: 1e300,
            intercept: 0.0,
        };
        // 1e300 is a whole number: the survey finds values no integer type holds, and f32
        // cannot either; accepting rounding still cannot store an infinity.
        let three = 3i16.to_le_bytes();
        let s = survey(SampleType::I16, huge, &three);
        assert!(choose(SampleType::I16, huge, Some(s)).is_err());
        let c = Conversion::choose(SampleType::I16, huge, Some(&s), Rounding::Accept).unwrap();
        let (i, v) = c.apply(&three, &mut [0u8; 4]).unwrap_err();
        assert!(i == 0 && v > f32::MAX as f64, "{i} {v}");
        assert!(Conversion::choose(
            SampleType::I16,
            Scaling {
                slope: f64::NAN,
                intercept: 0.0
            },
            None,
            Rounding::Refuse
        )
        .is_err());
        // An integer slope on u8: [0, 510] fits i16 from the type alone.
        let two = Scaling {
            slope: 2.0,
            intercept: 0.0,
        };
        assert_eq!(choose(SampleType::U8, two, None), Ok(VoxelType::I16));
        let mut o = [0u8; 2];
        Conversion::choose(SampleType::U8, two, None, Rounding::Refuse)
            .unwrap()
            .apply(&[255], &mut o)
            .unwrap();
        assert_eq!(i16::from_le_bytes(o), 510);
    }
}
