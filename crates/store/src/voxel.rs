//! The closed set of voxel types a store can hold.

use std::fmt;
use std::str::FromStr;

/// Scalar type of every voxel in a volume. Stored on disk as one byte (see `docs/format.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum VoxelType {
    U8,
    U16,
    I16,
    F32,
}

impl VoxelType {
    /// Bytes per voxel.
    pub const fn size(self) -> usize {
        match self {
            VoxelType::U8 => 1,
            VoxelType::U16 | VoxelType::I16 => 2,
            VoxelType::F32 => 4,
        }
    }

    /// The on-disk code (header byte 40).
    pub const fn code(self) -> u8 {
        match self {
            VoxelType::U8 => 1,
            VoxelType::U16 => 2,
            VoxelType::I16 => 3,
            VoxelType::F32 => 4,
        }
    }

    pub const fn from_code(code: u8) -> Option<VoxelType> {
        match code {
            1 => Some(VoxelType::U8),
            2 => Some(VoxelType::U16),
            3 => Some(VoxelType::I16),
            4 => Some(VoxelType::F32),
            _ => None,
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            VoxelType::U8 => "u8",
            VoxelType::U16 => "u16",
            VoxelType::I16 => "i16",
            VoxelType::F32 => "f32",
        }
    }

    /// The NumPy dtype of this type (`uint16`).
    pub const fn numpy_name(self) -> &'static str {
        match self {
            VoxelType::U8 => "uint8",
            VoxelType::U16 => "uint16",
            VoxelType::I16 => "int16",
            VoxelType::F32 => "float32",
        }
    }

    /// The smallest and largest value of an integer type (`None` for `f32`).
    pub const fn integer_range(self) -> Option<(f64, f64)> {
        match self {
            VoxelType::U8 => Some((0.0, u8::MAX as f64)),
            VoxelType::U16 => Some((0.0, u16::MAX as f64)),
            VoxelType::I16 => Some((i16::MIN as f64, i16::MAX as f64)),
            VoxelType::F32 => None,
        }
    }

    /// Decodes little-endian voxel `i` of `bytes` as f64.
    #[inline]
    pub fn value_at(self, bytes: &[u8], i: usize) -> f64 {
        let s = self.size();
        let b = &bytes[i * s..i * s + s];
        match self {
            VoxelType::U8 => b[0] as f64,
            VoxelType::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            VoxelType::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            VoxelType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        }
    }

    /// Minimum and maximum of the finite little-endian voxels in `bytes` (NaN and ±∞, f32 only,
    /// are not counted); no finite voxel, or an empty input, gives `(+∞, −∞)`.
    pub fn min_max(self, bytes: &[u8]) -> (f64, f64) {
        let s = self.stats(bytes);
        (s.min, s.max)
    }

    /// [`VoxelType::min_max`] and whether every voxel is finite.
    pub fn stats(self, bytes: &[u8]) -> ValueStats {
        fn fold<const N: usize, T: Copy + PartialOrd + Into<f64>>(
            bytes: &[u8],
            dec: impl Fn([u8; N]) -> T,
            init: (T, T),
        ) -> ValueStats {
            let mut lo = init.0;
            let mut hi = init.1;
            for c in bytes.chunks_exact(N) {
                let v = dec(c.try_into().expect("chunk of N"));
                if v < lo {
                    lo = v;
                }
                if v > hi {
                    hi = v;
                }
            }
            if bytes.is_empty() {
                ValueStats::EMPTY
            } else {
                ValueStats {
                    min: lo.into(),
                    max: hi.into(),
                    all_finite: true,
                }
            }
        }
        match self {
            VoxelType::U8 => fold::<1, u8>(bytes, |b| b[0], (u8::MAX, u8::MIN)),
            VoxelType::U16 => fold::<2, u16>(bytes, u16::from_le_bytes, (u16::MAX, u16::MIN)),
            VoxelType::I16 => fold::<2, i16>(bytes, i16::from_le_bytes, (i16::MAX, i16::MIN)),
            VoxelType::F32 => {
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                let mut all_finite = true;
                for c in bytes.chunks_exact(4) {
                    let v = f32::from_le_bytes(c.try_into().expect("chunk of 4"));
                    if !v.is_finite() {
                        all_finite = false;
                        continue;
                    }
                    if v < lo {
                        lo = v;
                    }
                    if v > hi {
                        hi = v;
                    }
                }
                ValueStats {
                    min: lo as f64,
                    max: hi as f64,
                    all_finite,
                }
            }
        }
    }
}

/// The value range of a run of voxels, as the writer records it (`docs/format.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueStats {
    /// Smallest finite voxel value; `+∞` when no voxel is finite.
    pub min: f64,
    /// Largest finite voxel value; `−∞` when no voxel is finite.
    pub max: f64,
    /// Whether every voxel is finite (always true for integer voxels).
    pub all_finite: bool,
}

impl ValueStats {
    const EMPTY: ValueStats = ValueStats {
        min: f64::INFINITY,
        max: f64::NEG_INFINITY,
        all_finite: true,
    };

    /// Whether at least one voxel is finite.
    pub fn any_finite(&self) -> bool {
        self.min <= self.max
    }
}

impl fmt::Display for VoxelType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for VoxelType {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" => Ok(VoxelType::U8),
            "u16" | "uint16" | "ushort" => Ok(VoxelType::U16),
            "i16" | "int16" | "short" => Ok(VoxelType::I16),
            "f32" | "float32" | "float" => Ok(VoxelType::F32),
            other => Err(format!(
                "unknown voxel type `{other}` (expected u8, u16, i16 or f32)"
            )),
        }
    }
}
