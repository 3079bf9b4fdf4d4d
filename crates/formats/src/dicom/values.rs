//! From stored values to output voxels: the Modality LUT or the rescale, and the output type
//! that holds the results.

use std::path::Path;
use std::sync::Arc;

use brickcast_store::{InputError, VoxelType};
use dicom_dictionary_std::tags;
use dicom_object::InMemDicomObject;

use super::element::{first_item, ints, one};
use super::message::{format_err, mm, tag_name};

/// A Modality LUT (PS3.3 C.11.1): stored value `first + i` maps to `data[i]`; values below
/// `first` map to `data[0]`, values past the last entry to the last entry.
#[derive(Debug, PartialEq)]
pub(super) struct Lut {
    pub first: i64,
    pub data: Vec<u16>,
}

/// How one image's stored values become output values.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum ValueMap {
    /// `slope × stored + intercept` (RescaleSlope, RescaleIntercept; 1 and 0 when absent).
    Linear { slope: f64, intercept: f64 },
    /// The Modality LUT Sequence's table.
    Lut(Arc<Lut>),
}

impl ValueMap {
    pub(super) const IDENTITY: ValueMap = ValueMap::Linear {
        slope: 1.0,
        intercept: 0.0,
    };

    /// The output value of stored value `v`.
    pub(super) fn apply(&self, v: i64) -> f64 {
        match self {
            ValueMap::Linear { slope, intercept } => slope * v as f64 + intercept,
            ValueMap::Lut(l) => l.data[l.index(v)] as f64,
        }
    }

    /// The smallest and largest output value of stored values `lo..=hi`.
    pub(super) fn range(&self, lo: f64, hi: f64) -> (f64, f64) {
        match self {
            ValueMap::Linear { slope, intercept } => {
                let (a, b) = (slope * lo + intercept, slope * hi + intercept);
                (a.min(b), a.max(b))
            }
            ValueMap::Lut(l) => {
                let (i, j) = (l.index(lo as i64), l.index(hi as i64));
                l.data[i..=j]
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                        (a.min(v as f64), b.max(v as f64))
                    })
            }
        }
    }

    /// Whether every output value is an integer.
    pub(super) fn integer(&self) -> bool {
        match self {
            ValueMap::Linear { slope, intercept } => {
                slope.fract() == 0.0 && intercept.fract() == 0.0
            }
            ValueMap::Lut(_) => true,
        }
    }

    /// For messages: what maps the values.
    pub(super) fn describe(&self) -> String {
        match self {
            ValueMap::Linear { slope, intercept } => {
                format!(
                    "RescaleSlope {} and RescaleIntercept {}",
                    mm(*slope),
                    mm(*intercept)
                )
            }
            ValueMap::Lut(l) => format!(
                "the Modality LUT ({} entries from stored value {})",
                l.data.len(),
                l.first
            ),
        }
    }
}

impl Lut {
    fn index(&self, v: i64) -> usize {
        (v - self.first).clamp(0, self.data.len() as i64 - 1) as usize
    }
}

/// The value map of a data set: its Modality LUT Sequence when present, else its
/// RescaleSlope and RescaleIntercept (from `rescale`, the item that holds them: the file, or
/// a functional group). `signed`: PixelRepresentation 1, under which the LUT's first mapped
/// value is read as signed.
pub(super) fn value_map(
    path: &Path,
    file: &InMemDicomObject,
    rescale: Option<&InMemDicomObject>,
    signed: bool,
) -> Result<ValueMap, InputError> {
    let e = |what: String| format_err(path, what);
    if let Some(item) = first_item(file, tags::MODALITY_LUT_SEQUENCE) {
        return Ok(ValueMap::Lut(Arc::new(lut(path, item, signed)?)));
    }
    match rescale {
        Some(obj) => linear(obj).map_err(e),
        None => Ok(ValueMap::IDENTITY),
    }
}

/// RescaleSlope and RescaleIntercept of a data set (1 and 0 when absent).
pub(super) fn linear(obj: &InMemDicomObject) -> Result<ValueMap, String> {
    let slope = one(obj, tags::RESCALE_SLOPE)?.unwrap_or(1.0);
    let intercept = one(obj, tags::RESCALE_INTERCEPT)?.unwrap_or(0.0);
    if slope == 0.0 {
        return Err("RescaleSlope is 0".into());
    }
    Ok(ValueMap::Linear { slope, intercept })
}

/// Reads one item of the Modality LUT Sequence: LUTDescriptor (entries, first stored value
/// mapped, bits per entry) and LUTData.
fn lut(path: &Path, item: &InMemDicomObject, signed: bool) -> Result<Lut, InputError> {
    let e = |what: String| format_err(path, format!("Modality LUT Sequence: {what}"));
    let d = ints(item, tags::LUT_DESCRIPTOR)
        .map_err(e)?
        .ok_or_else(|| e(format!("missing {}", tag_name(tags::LUT_DESCRIPTOR))))?;
    if d.len() != 3 {
        return Err(e(format!(
            "{} has {} values, not 3",
            tag_name(tags::LUT_DESCRIPTOR),
            d.len()
        )));
    }
    // 0 entries means 65536; the first mapped value is US or SS, signed when the pixels are.
    let entries = if d[0] == 0 { 65536 } else { d[0] };
    let first = if signed && d[1] >= 32768 {
        d[1] - 65536
    } else {
        d[1]
    };
    let bits = d[2];
    if !(1..=65536).contains(&entries) || !(-32768..=65535).contains(&first) {
        return Err(e(format!(
            "{} {}\\{}\\{} is not a table",
            tag_name(tags::LUT_DESCRIPTOR),
            d[0],
            d[1],
            d[2]
        )));
    }
    if !(8..=16).contains(&bits) {
        return Err(e(format!(
            "{} gives {bits} bits per entry (brickcast reads 8 to 16)",
            tag_name(tags::LUT_DESCRIPTOR)
        )));
    }
    let data = ints(item, tags::LUT_DATA)
        .map_err(e)?
        .ok_or_else(|| e(format!("missing {}", tag_name(tags::LUT_DATA))))?;
    if data.len() as i64 != entries {
        return Err(e(format!(
            "{} holds {} entries, but {} says {entries}",
            tag_name(tags::LUT_DATA),
            data.len(),
            tag_name(tags::LUT_DESCRIPTOR)
        )));
    }
    let max = (1i64 << bits) - 1;
    let data = data
        .into_iter()
        .map(|v| (v & 0xFFFF).min(max) as u16)
        .collect();
    Ok(Lut { first, data })
}

/// How output values are written as voxels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Output {
    I16,
    U16,
    F32,
}

impl Output {
    pub(super) fn voxel_type(self) -> VoxelType {
        match self {
            Output::I16 => VoxelType::I16,
            Output::U16 => VoxelType::U16,
            Output::F32 => VoxelType::F32,
        }
    }

    /// Whether every value of `lo..=hi` is one this output writes (integers assumed for
    /// i16 and u16).
    pub(super) fn holds(self, lo: f64, hi: f64) -> bool {
        match self {
            Output::I16 => lo >= i16::MIN as f64 && hi <= i16::MAX as f64,
            Output::U16 => lo >= 0.0 && hi <= u16::MAX as f64,
            Output::F32 => lo >= -(f32::MAX as f64) && hi <= f32::MAX as f64,
        }
    }

    /// Writes output value `r` as one voxel, little endian; `false` when it does not fit.
    pub(super) fn write(self, r: f64, out: &mut [u8]) -> bool {
        if !self.holds(r, r) {
            return false;
        }
        match self {
            Output::I16 => out.copy_from_slice(&(r as i16).to_le_bytes()),
            Output::U16 => out.copy_from_slice(&(r as u16).to_le_bytes()),
            Output::F32 => out.copy_from_slice(&(r as f32).to_le_bytes()),
        }
        true
    }
}

/// The integer output for an output range: the first of i16, u16 that holds it.
pub(super) fn integer_output(lo: f64, hi: f64) -> Option<Output> {
    [Output::I16, Output::U16]
        .into_iter()
        .find(|o| o.holds(lo, hi))
}
