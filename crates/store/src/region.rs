//! Reading a box of voxels out of a store: the cores of the bricks that overlap it, each read
//! (and checksum-verified) once, assembled into one array. What the Python binding's
//! `Renderer.level(L)[z0:z1, y0:y1, x0:x1]` (and so napari's slicing) reads.

use std::path::PathBuf;

use crate::brick::BrickData;
use crate::error::StoreError;
use crate::reader::Store;
use crate::storage::Storage;
use crate::voxel::VoxelType;

/// Why [`Store::read_region`] could not read a box.
#[derive(Debug, thiserror::Error)]
pub enum RegionError {
    /// The box is empty, reversed or reaches outside the level's voxels.
    #[error(
        "{}: region x {}..{}, y {}..{}, z {}..{} is not a non-empty box inside the level's {}x{}x{} voxels",
        path.display(), lo[0], hi[0], lo[1], hi[1], lo[2], hi[2], dims[0], dims[1], dims[2]
    )]
    Bounds {
        path: PathBuf,
        lo: [u64; 3],
        hi: [u64; 3],
        dims: [u64; 3],
    },
    /// The voxels of the box could not be allocated.
    #[error("{}: cannot allocate {bytes} bytes for a region of {voxels} voxels", path.display())]
    Alloc {
        path: PathBuf,
        voxels: u64,
        bytes: u64,
    },
    /// The store has no such channel.
    #[error("{}: no channel {channel} (the store has {channels})", path.display())]
    Channel {
        path: PathBuf,
        channel: u32,
        channels: u32,
    },
    /// Reading or verifying a brick failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl<S: Storage> Store<S> {
    /// The bricks (this level's numbers, ascending) whose cores overlap the half-open box
    /// `[lo, hi)` (voxel coordinates x, y, z of this level): exactly those
    /// [`Store::read_region`] reads. Empty when the box is empty.
    pub fn region_bricks(&self, lo: [u64; 3], hi: [u64; 3]) -> Vec<u64> {
        let g = self.grid();
        if (0..3).any(|a| lo[a] >= hi[a] || hi[a] > g.dims[a]) {
            return Vec::new();
        }
        let k = g.brick as u64;
        let first: [u64; 3] = std::array::from_fn(|a| lo[a] / k);
        let last: [u64; 3] = std::array::from_fn(|a| (hi[a] - 1) / k);
        let mut out = Vec::new();
        for bz in first[2]..=last[2] {
            for by in first[1]..=last[1] {
                for bx in first[0]..=last[0] {
                    out.push(g.index([bx, by, bz]));
                }
            }
        }
        out
    }

    /// The voxels of the half-open box `[lo, hi)` (x, y, z) of this level, x fastest, then y,
    /// then z, typed as the store's voxels. Only the bricks whose cores overlap the box are
    /// read ([`Store::region_bricks`]), each once and checked like every brick read.
    ///
    /// In a store of several channels this is channel 0 ([`Store::read_region_channel`]).
    pub fn read_region(&self, lo: [u64; 3], hi: [u64; 3]) -> Result<BrickData, RegionError> {
        self.read_region_channel(lo, hi, 0)
    }

    /// [`Store::read_region`] of channel `channel` (0 for a one-channel store).
    pub fn read_region_channel(
        &self,
        lo: [u64; 3],
        hi: [u64; 3],
        channel: u32,
    ) -> Result<BrickData, RegionError> {
        if channel >= self.channels() {
            return Err(RegionError::Channel {
                path: self.path().to_path_buf(),
                channel,
                channels: self.channels(),
            });
        }
        let g = self.grid();
        let dims = g.dims;
        if (0..3).any(|a| lo[a] >= hi[a] || hi[a] > dims[a]) {
            return Err(RegionError::Bounds {
                path: self.path().to_path_buf(),
                lo,
                hi,
                dims,
            });
        }
        let n: [u64; 3] = std::array::from_fn(|a| hi[a] - lo[a]);
        let voxels = n[0] * n[1] * n[2];
        let ty = self.header().voxel_type;
        let mut out = alloc(ty, voxels).ok_or_else(|| RegionError::Alloc {
            path: self.path().to_path_buf(),
            voxels,
            bytes: voxels.saturating_mul(ty.size() as u64),
        })?;
        for i in self.region_bricks(lo, hi) {
            let brick = self.read_brick(i)?;
            let bb = brick.bbox();
            let h = brick.halo() as u64;
            // The part of the brick's core inside the box, in volume coordinates.
            let from: [u64; 3] = std::array::from_fn(|a| lo[a].max(bb.core_origin[a]));
            let to: [u64; 3] = std::array::from_fn(|a| hi[a].min(bb.core_origin[a] + bb.core[a]));
            let run = (to[0] - from[0]) as usize;
            let p = bb.padded;
            // The channel's plane of the brick's voxels.
            let plane = channel as usize * brick.plane_len();
            for z in from[2]..to[2] {
                for y in from[1]..to[1] {
                    let src = (((z - bb.core_origin[2] + h) * p[1] + (y - bb.core_origin[1] + h))
                        * p[0]
                        + (from[0] - bb.core_origin[0] + h)) as usize
                        + plane;
                    let dst =
                        (((z - lo[2]) * n[1] + (y - lo[1])) * n[0] + (from[0] - lo[0])) as usize;
                    copy_run(&mut out, brick.data(), dst, src, run);
                }
            }
        }
        Ok(out)
    }
}

/// Zeroed voxels of `ty`, or `None` when they cannot be allocated.
fn alloc(ty: VoxelType, voxels: u64) -> Option<BrickData> {
    fn zeroed<T: Clone + Default>(n: u64) -> Option<Vec<T>> {
        let n = usize::try_from(n).ok()?;
        let mut v = Vec::new();
        v.try_reserve_exact(n).ok()?;
        v.resize(n, T::default());
        Some(v)
    }
    Some(match ty {
        VoxelType::U8 => BrickData::U8(zeroed(voxels)?.into()),
        VoxelType::U16 => BrickData::U16(zeroed(voxels)?.into()),
        VoxelType::I16 => BrickData::I16(zeroed(voxels)?.into()),
        VoxelType::F32 => BrickData::F32(zeroed(voxels)?.into()),
    })
}

/// Copies `len` voxels from `src[from..]` to `dst[to..]` (both of the same type).
fn copy_run(dst: &mut BrickData, src: &BrickData, to: usize, from: usize, len: usize) {
    match (dst, src) {
        (BrickData::U8(d), BrickData::U8(s)) => {
            d.make_mut()[to..to + len].copy_from_slice(&s[from..from + len])
        }
        (BrickData::U16(d), BrickData::U16(s)) => {
            d.make_mut()[to..to + len].copy_from_slice(&s[from..from + len])
        }
        (BrickData::I16(d), BrickData::I16(s)) => {
            d.make_mut()[to..to + len].copy_from_slice(&s[from..from + len])
        }
        (BrickData::F32(d), BrickData::F32(s)) => {
            d.make_mut()[to..to + len].copy_from_slice(&s[from..from + len])
        }
        _ => unreachable!("a store's bricks have the store's voxel type"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{store_in_memory, MemSource, MemStorage, VolumeMeta, WriteOptions};

    const DIMS: [u64; 3] = [13, 9, 7];

    fn value(x: u64, y: u64, z: u64) -> u16 {
        (x + 100 * y + 1000 * z) as u16
    }

    fn voxels() -> Vec<u8> {
        let mut b = Vec::new();
        for z in 0..DIMS[2] {
            for y in 0..DIMS[1] {
                for x in 0..DIMS[0] {
                    b.extend_from_slice(&value(x, y, z).to_le_bytes());
                }
            }
        }
        b
    }

    fn store() -> Store<MemStorage> {
        let meta = VolumeMeta {
            dims: DIMS,
            voxel_type: VoxelType::U16,
            spacing: [1.0; 3],
            origin: [0.0; 3],
        };
        let opts = WriteOptions {
            brick: 4,
            halo: 1,
            ..WriteOptions::default()
        };
        store_in_memory("region".as_ref(), &mut MemSource::new(meta, voxels()), opts).unwrap()
    }

    #[test]
    fn every_box_matches_the_volume() {
        let s = store();
        let boxes = [
            ([0, 0, 0], DIMS),
            ([3, 2, 1], [9, 8, 7]),
            ([4, 4, 4], [5, 5, 5]),
            ([12, 8, 6], [13, 9, 7]),
            ([0, 5, 3], [13, 6, 4]),
        ];
        for (lo, hi) in boxes {
            let BrickData::U16(got) = s.read_region(lo, hi).unwrap() else {
                panic!("u16 store")
            };
            let mut want = Vec::new();
            for z in lo[2]..hi[2] {
                for y in lo[1]..hi[1] {
                    for x in lo[0]..hi[0] {
                        want.push(value(x, y, z));
                    }
                }
            }
            assert_eq!(&got[..], &want[..], "box {lo:?}..{hi:?}");
        }
    }

    #[test]
    fn each_channel_of_a_store_of_several_is_its_own_volume() {
        let meta = VolumeMeta {
            dims: DIMS,
            voxel_type: VoxelType::U16,
            spacing: [1.0; 3],
            origin: [0.0; 3],
        };
        // Channel 1 is channel 0's voxels plus 7.
        let plus7: Vec<u8> = voxels()
            .chunks(2)
            .flat_map(|b| (u16::from_le_bytes([b[0], b[1]]) + 7).to_le_bytes())
            .collect();
        let opts = WriteOptions {
            brick: 4,
            halo: 1,
            ..WriteOptions::default()
        };
        let mut a = MemSource::new(meta.clone(), voxels());
        let mut b = MemSource::new(meta, plus7);
        let s =
            crate::store_in_memory_channels("two".as_ref(), &mut [&mut a, &mut b], opts).unwrap();
        let (lo, hi) = ([3, 2, 1], [9, 8, 7]);
        let (BrickData::U16(c0), BrickData::U16(c1)) = (
            s.read_region_channel(lo, hi, 0).unwrap(),
            s.read_region_channel(lo, hi, 1).unwrap(),
        ) else {
            panic!("u16 store")
        };
        assert!(c0.iter().zip(c1.iter()).all(|(x, y)| *y == *x + 7));
        let BrickData::U16(plain) = s.read_region(lo, hi).unwrap() else {
            panic!("u16 store")
        };
        assert_eq!(&plain[..], &c0[..], "read_region is channel 0");
        let e = s.read_region_channel(lo, hi, 2).unwrap_err();
        assert!(
            e.to_string().contains("no channel 2 (the store has 2)"),
            "{e}"
        );
    }

    #[test]
    fn only_the_overlapping_bricks_are_read() {
        let s = store();
        // 4³ bricks over 13×9×7: 4×3×2 of them; x 3..5 spans bricks 0 and 1, y and z one each.
        assert_eq!(s.region_bricks([3, 0, 0], [5, 4, 4]), vec![0, 1]);
        assert_eq!(s.region_bricks([0, 0, 0], DIMS).len(), 24);
        // Corrupt brick 23 (the last): a box away from it still reads, one touching it fails.
        let last = *s.entry(23);
        let storage = s.into_storage().expect("no other views");
        let mut bytes = vec![0; storage.len().unwrap() as usize];
        storage.read_exact_at(0, &mut bytes).unwrap();
        bytes[last.offset as usize] ^= 0xff;
        let s = Store::from_storage(MemStorage::new("region", bytes)).unwrap();
        s.read_region([0, 0, 0], [12, 8, 4]).unwrap();
        let e = s.read_region([12, 8, 6], DIMS).unwrap_err();
        assert!(
            matches!(
                e,
                RegionError::Store(StoreError::BrickChecksum { brick: 23, .. })
            ),
            "{e}"
        );
    }

    #[test]
    fn boxes_outside_or_empty_are_refused() {
        let s = store();
        for (lo, hi) in [
            ([0, 0, 0], [14, 9, 7]),
            ([3, 3, 3], [3, 4, 4]),
            ([5, 0, 0], [4, 1, 1]),
        ] {
            let e = s.read_region(lo, hi).unwrap_err();
            assert!(matches!(e, RegionError::Bounds { .. }), "{e}");
            assert!(e.to_string().starts_with("region: region x "), "{e}");
            assert!(s.region_bricks(lo, hi).is_empty());
        }
    }
}
