//! The volume builder: a volume's voxels, typed (u8, u16, i16, f32), as a [`VolumeMeta`] plus
//! little-endian bytes, built from a function of `(x, y, z)`, from values, or from a random
//! [`Content`] kind.
//!
//! Voxels are produced and stored x fastest, then y, then z (the store format's order), and a
//! function is called exactly once per voxel in that order, so one that draws from an
//! [`Rng`] gives the same volume from the same seed.

use std::path::Path;

use brickcast_store::input::ByteOrder;
use brickcast_store::{MemSource, MemStorage, Store, VolumeMeta, VoxelType, WriteOptions};

use crate::rng::Rng;

/// Every voxel type of the store format.
pub const VOXEL_TYPES: [VoxelType; 4] = [
    VoxelType::U8,
    VoxelType::U16,
    VoxelType::I16,
    VoxelType::F32,
];

/// A voxel type of the store format as a Rust type.
pub trait Voxel: Copy {
    const TYPE: VoxelType;
    /// Appends the value's little-endian bytes.
    fn put_le(self, out: &mut Vec<u8>);
}

impl Voxel for u8 {
    const TYPE: VoxelType = VoxelType::U8;
    fn put_le(self, out: &mut Vec<u8>) {
        out.push(self);
    }
}
impl Voxel for u16 {
    const TYPE: VoxelType = VoxelType::U16;
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl Voxel for i16 {
    const TYPE: VoxelType = VoxelType::I16;
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}
impl Voxel for f32 {
    const TYPE: VoxelType = VoxelType::F32;
    fn put_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

/// Appends `v` as a voxel of `ty`: integers rounded to nearest and clamped into the type's
/// range (NaN becomes 0), f32 rounded to the nearest f32 (NaN and infinities kept).
pub fn put_value(out: &mut Vec<u8>, ty: VoxelType, v: f64) {
    match ty {
        VoxelType::U8 => (v.round().clamp(0.0, 255.0) as u8).put_le(out),
        VoxelType::U16 => (v.round().clamp(0.0, 65535.0) as u16).put_le(out),
        VoxelType::I16 => (v.round().clamp(-32768.0, 32767.0) as i16).put_le(out),
        VoxelType::F32 => (v as f32).put_le(out),
    }
}

/// The values tests draw a voxel type's voxels from: the integer types' whole range, and
/// ±1000 for f32.
pub fn type_range(ty: VoxelType) -> (f64, f64) {
    match ty {
        VoxelType::U8 => (0.0, 255.0),
        VoxelType::U16 => (0.0, 65535.0),
        VoxelType::I16 => (-32768.0, 32767.0),
        VoxelType::F32 => (-1000.0, 1000.0),
    }
}

/// How a random volume ([`RawVolume::random`]) is filled. Every kind but `Noise` leaves empty
/// (zero) regions, so that many bricks are constant and many rays cross empty space. Values
/// span `[0, 255]` for u8 and `[0, min(4095, type maximum)]` otherwise, so that the default
/// value range gives visible, partly translucent images.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Content {
    /// Independent values everywhere.
    Noise,
    /// Zero, with a few random boxes and balls of noisy or constant values.
    Shapes,
    /// Zero on one side of a random plane, a smooth ramp plus noise on the other.
    HalfSpace,
    /// Zero, with ~3 % of voxels set.
    Sparse,
    /// Piecewise constant in 3–7 voxel blocks, half of them zero.
    Blocks,
}

/// Every [`Content`] kind.
pub const CONTENTS: [Content; 5] = [
    Content::Noise,
    Content::Shapes,
    Content::HalfSpace,
    Content::Sparse,
    Content::Blocks,
];

/// A dense volume: its meta (spacing 1 and origin 0 unless set) and its voxels as
/// little-endian bytes of `meta.voxel_type`, x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct RawVolume {
    pub meta: VolumeMeta,
    pub bytes: Vec<u8>,
}

impl RawVolume {
    /// From little-endian voxel bytes (their count must match `meta`).
    pub fn new(meta: VolumeMeta, bytes: Vec<u8>) -> RawVolume {
        let voxels: u64 = meta.dims.iter().product();
        assert_eq!(
            bytes.len() as u64,
            voxels * meta.voxel_type.size() as u64,
            "RawVolume: {} bytes for {:?} {} voxels",
            bytes.len(),
            meta.dims,
            meta.voxel_type
        );
        RawVolume { meta, bytes }
    }

    fn meta_for(dims: [u64; 3], ty: VoxelType) -> VolumeMeta {
        VolumeMeta {
            dims,
            voxel_type: ty,
            spacing: [1.0; 3],
            origin: [0.0; 3],
        }
    }

    /// Voxels of type `T` from `f([x, y, z])`, called once per voxel, x fastest.
    pub fn from_fn<T: Voxel>(dims: [u64; 3], mut f: impl FnMut([u64; 3]) -> T) -> RawVolume {
        let mut bytes = Vec::with_capacity(voxel_count(dims) * T::TYPE.size());
        for_each_voxel(dims, |p| f(p).put_le(&mut bytes));
        RawVolume::new(RawVolume::meta_for(dims, T::TYPE), bytes)
    }

    /// Voxels of type `T` in storage order (x fastest), bits kept (f32 NaN payloads too).
    pub fn from_slice<T: Voxel>(dims: [u64; 3], voxels: &[T]) -> RawVolume {
        assert_eq!(
            voxels.len(),
            voxel_count(dims),
            "RawVolume: {} voxels for {dims:?}",
            voxels.len()
        );
        let mut it = voxels.iter();
        RawVolume::from_fn(dims, |_| *it.next().expect("one voxel per position"))
    }

    /// Voxels of type `ty` from `f([x, y, z])` as f64, called once per voxel, x fastest, and
    /// converted as [`put_value`] says.
    pub fn from_f64(
        dims: [u64; 3],
        ty: VoxelType,
        mut f: impl FnMut([u64; 3]) -> f64,
    ) -> RawVolume {
        let mut bytes = Vec::with_capacity(voxel_count(dims) * ty.size());
        for_each_voxel(dims, |p| put_value(&mut bytes, ty, f(p)));
        RawVolume::new(RawVolume::meta_for(dims, ty), bytes)
    }

    /// Voxels of type `ty` from values in storage order (x fastest), converted as
    /// [`put_value`] says.
    pub fn from_values(dims: [u64; 3], ty: VoxelType, values: &[f64]) -> RawVolume {
        assert_eq!(
            values.len(),
            voxel_count(dims),
            "RawVolume: {} values for {dims:?}",
            values.len()
        );
        let mut it = values.iter();
        RawVolume::from_f64(dims, ty, |_| *it.next().expect("one value per voxel"))
    }

    /// A random volume of `dims` (each ≥ 1) whose content is drawn from `seed`.
    pub fn random(dims: [u64; 3], ty: VoxelType, content: Content, seed: u64) -> RawVolume {
        let mut rng = Rng::new(seed);
        let (_, hi) = type_range(ty);
        let span_hi = if ty == VoxelType::U8 {
            hi
        } else {
            hi.min(4095.0)
        };
        let val = |t: f64| t.clamp(0.0, 1.0) * span_hi;
        let [nx, ny, nz] = dims;
        // Shapes: (centre, half-size, ball?, value, noisy?). Drawn whatever the content, so
        // that the stream (and so the volume of a seed) stays what it always was.
        #[allow(clippy::type_complexity)]
        let shapes: Vec<([f64; 3], [f64; 3], bool, f64, bool)> = (0..1 + rng.below(4))
            .map(|_| {
                let c = [
                    rng.unit() * nx as f64,
                    rng.unit() * ny as f64,
                    rng.unit() * nz as f64,
                ];
                let h = [
                    1.0 + rng.unit() * nx as f64 / 3.0,
                    1.0 + rng.unit() * ny as f64 / 3.0,
                    1.0 + rng.unit() * nz as f64 / 3.0,
                ];
                (
                    c,
                    h,
                    rng.unit() < 0.5,
                    0.2 + 0.8 * rng.unit(),
                    rng.unit() < 0.5,
                )
            })
            .collect();
        let normal = [rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5];
        let offset = rng.unit() - 0.5;
        let block = 3 + rng.below(5);
        let block_vals: Vec<f64> = (0..4096)
            .map(|_| if rng.unit() < 0.5 { 0.0 } else { rng.unit() })
            .collect();
        RawVolume::from_f64(dims, ty, |[i, j, k]| {
            let p = [i as f64, j as f64, k as f64];
            let t = match content {
                Content::Noise => rng.unit(),
                Content::Shapes => {
                    let mut t = 0.0;
                    for (c, h, ball, v, noisy) in &shapes {
                        let q: Vec<f64> = (0..3).map(|a| (p[a] - c[a]) / h[a]).collect();
                        let inside = if *ball {
                            q.iter().map(|x| x * x).sum::<f64>() <= 1.0
                        } else {
                            q.iter().all(|x| x.abs() <= 1.0)
                        };
                        if inside {
                            t = if *noisy {
                                v * (0.5 + 0.5 * rng.unit())
                            } else {
                                *v
                            };
                        }
                    }
                    t
                }
                Content::HalfSpace => {
                    let s: f64 = (0..3)
                        .map(|a| normal[a] * (p[a] / dims[a].max(2) as f64 - 0.5))
                        .sum();
                    if s > offset * 0.5 {
                        (0.3 + s).clamp(0.0, 1.0) * (0.8 + 0.2 * rng.unit())
                    } else {
                        0.0
                    }
                }
                Content::Sparse => {
                    if rng.unit() < 0.03 {
                        rng.unit()
                    } else {
                        0.0
                    }
                }
                Content::Blocks => {
                    let b = (i / block) + 16 * (j / block) + 256 * (k / block);
                    block_vals[b as usize % block_vals.len()]
                }
            };
            val(t)
        })
    }

    /// The same voxels with another spacing.
    pub fn with_spacing(mut self, spacing: [f64; 3]) -> RawVolume {
        self.meta.spacing = spacing;
        self
    }

    /// The same voxels with another origin.
    pub fn with_origin(mut self, origin: [f64; 3]) -> RawVolume {
        self.meta.origin = origin;
        self
    }

    pub fn dims(&self) -> [u64; 3] {
        self.meta.dims
    }

    pub fn voxel_type(&self) -> VoxelType {
        self.meta.voxel_type
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        voxel_count(self.meta.dims)
    }

    /// Whether the volume has no voxels (never, for valid dims).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Voxel `i` (in storage order) as f64.
    pub fn value(&self, i: usize) -> f64 {
        self.meta.voxel_type.value_at(&self.bytes, i)
    }

    /// Voxel `[x, y, z]` as f64.
    pub fn at(&self, [x, y, z]: [u64; 3]) -> f64 {
        let [nx, ny, _] = self.meta.dims;
        self.value(((z * ny + y) * nx + x) as usize)
    }

    /// Every voxel as f64, in storage order.
    pub fn values(&self) -> Vec<f64> {
        (0..self.len()).map(|i| self.value(i)).collect()
    }

    /// The voxel bytes in `order` (each voxel's bytes reversed for big-endian).
    pub fn bytes_in(&self, order: ByteOrder) -> Vec<u8> {
        let mut b = self.bytes.clone();
        if order == ByteOrder::Big {
            for c in b.chunks_exact_mut(self.meta.voxel_type.size()) {
                c.reverse();
            }
        }
        b
    }

    /// A source that yields the volume's slices.
    pub fn source(&self) -> MemSource {
        MemSource::new(self.meta.clone(), self.bytes.clone())
    }

    /// The volume bricked into an in-memory store named `test-volume`.
    pub fn store(&self, brick: u32, halo: u32) -> Store<MemStorage> {
        self.store_named(
            "test-volume",
            WriteOptions {
                brick,
                halo,
                ..WriteOptions::default()
            },
        )
    }

    /// The volume bricked into an in-memory store named `name`; panics when it cannot be.
    pub fn store_named(&self, name: &str, opts: WriteOptions) -> Store<MemStorage> {
        crate::store::memory_store(Path::new(name), &mut self.source(), opts)
    }

    /// The bytes of the store file of the volume (brick size `brick`, halo `halo`).
    pub fn store_bytes(&self, brick: u32, halo: u32) -> Vec<u8> {
        crate::store::store_bytes(
            Path::new("test-volume"),
            &mut self.source(),
            WriteOptions {
                brick,
                halo,
                ..WriteOptions::default()
            },
        )
    }
}

fn voxel_count(dims: [u64; 3]) -> usize {
    dims.iter().product::<u64>() as usize
}

/// Calls `f` for every voxel position, x fastest.
fn for_each_voxel(dims: [u64; 3], mut f: impl FnMut([u64; 3])) {
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                f([x, y, z]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxels_are_little_endian_x_fastest() {
        let v = RawVolume::from_fn([3, 2, 2], |[x, y, z]| (x + 10 * y + 100 * z) as u16);
        assert_eq!(v.meta.voxel_type, VoxelType::U16);
        assert_eq!(&v.bytes[..6], &[0, 0, 1, 0, 2, 0]);
        assert_eq!(v.at([2, 1, 1]), 112.0);
        assert_eq!(v.value(11), 112.0);
        assert_eq!(v.bytes_in(ByteOrder::Big)[..6], [0, 0, 0, 1, 0, 2]);
        let f = RawVolume::from_fn([2, 1, 1], |[x, _, _]| {
            f32::from_bits(0x7f80_0001 + x as u32)
        });
        assert_eq!(f.bytes[..4], 0x7f80_0001u32.to_le_bytes(), "f32 bits kept");
    }

    #[test]
    fn f64_values_are_rounded_and_clamped_into_the_type() {
        let vals = [-3.0, 2.5, 70000.0, f64::NAN];
        let u16s = RawVolume::from_values([4, 1, 1], VoxelType::U16, &vals);
        assert_eq!(u16s.values(), [0.0, 3.0, 65535.0, 0.0]);
        let i16s = RawVolume::from_values([4, 1, 1], VoxelType::I16, &vals);
        assert_eq!(i16s.values(), [-3.0, 3.0, 32767.0, 0.0]);
        let f32s = RawVolume::from_values([4, 1, 1], VoxelType::F32, &vals);
        assert_eq!(f32s.values()[..3], [-3.0, 2.5, 70000.0]);
        assert!(f32s.value(3).is_nan());
    }

    #[test]
    fn random_volumes_follow_their_seed_and_leave_empty_space() {
        for content in CONTENTS {
            for ty in VOXEL_TYPES {
                let a = RawVolume::random([24, 20, 16], ty, content, 11);
                assert_eq!(a, RawVolume::random([24, 20, 16], ty, content, 11));
                assert_eq!(a.bytes.len(), 24 * 20 * 16 * ty.size());
                let vals = a.values();
                let hi = if ty == VoxelType::U8 { 255.0 } else { 4095.0 };
                assert!(
                    vals.iter().all(|&v| (0.0..=hi).contains(&v)),
                    "{content:?} {ty}"
                );
                if content != Content::Noise {
                    assert!(vals.contains(&0.0), "{content:?} {ty}: no empty voxel");
                }
            }
        }
        let a = RawVolume::random([9, 7, 5], VoxelType::U8, Content::Noise, 1);
        assert_ne!(
            a,
            RawVolume::random([9, 7, 5], VoxelType::U8, Content::Noise, 2)
        );
    }

    #[test]
    fn stores_hold_the_voxels() {
        let v = RawVolume::from_fn([5, 4, 3], |[x, y, z]| (x + 5 * y + 20 * z) as u8)
            .with_spacing([1.0, 2.0, 3.0])
            .with_origin([1.0, -2.0, 0.5]);
        let s = v.store(4, 1);
        assert_eq!(s.path(), Path::new("test-volume"));
        let h = s.header();
        assert_eq!(
            (h.dims, h.spacing, h.origin),
            (v.meta.dims, v.meta.spacing, v.meta.origin)
        );
        assert_eq!(s.read_brick(1).unwrap().voxel([4, 3, 2]), Some(59.0));
        assert_eq!(s.storage().bytes(), &v.store_bytes(4, 1)[..]);
    }
}
