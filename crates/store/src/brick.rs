//! A brick in memory: its geometry and its typed voxels (core plus halo).

use std::sync::Arc;

use crate::grid::BrickBox;
use crate::mapping::Mapping;
use crate::voxel::VoxelType;
use crate::voxels::Voxels;

/// Typed voxels of one brick, x fastest, then y, then z, over the stored (padded) box: owned,
/// or a view of the store file's mapping ([`Voxels`]).
#[derive(Clone, Debug, PartialEq)]
pub enum BrickData {
    U8(Voxels<u8>),
    U16(Voxels<u16>),
    I16(Voxels<i16>),
    F32(Voxels<f32>),
}

impl BrickData {
    /// Decodes little-endian bytes into typed voxels.
    pub fn from_le_bytes(ty: VoxelType, bytes: &[u8]) -> BrickData {
        BrickData::from_le_bytes_reusing(ty, bytes, None)
    }

    /// Decodes little-endian bytes into typed voxels, reusing `spare`'s allocation when it
    /// holds owned voxels of the same type (decoded bricks are the renderer's largest and most
    /// frequent allocations; reusing them spares the allocator and fresh pages).
    pub fn from_le_bytes_reusing(
        ty: VoxelType,
        bytes: &[u8],
        spare: Option<BrickData>,
    ) -> BrickData {
        /// The voxels of `bytes` in `v`'s allocation (a new one when `v` is `None`): one
        /// `memcpy` on a little-endian machine, element by element elsewhere.
        fn fill<T: bytemuck::Pod, const N: usize>(
            v: Option<Voxels<T>>,
            bytes: &[u8],
            f: impl Fn([u8; N]) -> T,
        ) -> Voxels<T> {
            let mut v = v.and_then(Voxels::into_vec).unwrap_or_default();
            v.clear();
            if cfg!(target_endian = "little") {
                let n = bytes.len() / N;
                v.resize(n, T::zeroed());
                bytemuck::cast_slice_mut::<T, u8>(&mut v).copy_from_slice(&bytes[..n * N]);
            } else {
                v.extend(
                    bytes
                        .chunks_exact(N)
                        .map(|c| f(c.try_into().expect("chunks of N bytes"))),
                );
            }
            v.into()
        }
        match (ty, spare) {
            (VoxelType::U8, spare) => {
                let spare = match spare {
                    Some(BrickData::U8(v)) => v.into_vec(),
                    _ => None,
                };
                let mut v = spare.unwrap_or_default();
                v.clear();
                v.extend_from_slice(bytes);
                BrickData::U8(v.into())
            }
            (VoxelType::U16, Some(BrickData::U16(v))) => {
                BrickData::U16(fill(Some(v), bytes, u16::from_le_bytes))
            }
            (VoxelType::U16, _) => BrickData::U16(fill(None, bytes, u16::from_le_bytes)),
            (VoxelType::I16, Some(BrickData::I16(v))) => {
                BrickData::I16(fill(Some(v), bytes, i16::from_le_bytes))
            }
            (VoxelType::I16, _) => BrickData::I16(fill(None, bytes, i16::from_le_bytes)),
            (VoxelType::F32, Some(BrickData::F32(v))) => {
                BrickData::F32(fill(Some(v), bytes, f32::from_le_bytes))
            }
            (VoxelType::F32, _) => BrickData::F32(fill(None, bytes, f32::from_le_bytes)),
        }
    }

    /// Voxels of type `ty` viewing bytes `start..start + len` of `map` in place, or `None`
    /// when they are not aligned to the voxel type (a compressed brick before them shifted
    /// them), not a whole number of voxels, or outside the mapping.
    pub fn mapped(
        ty: VoxelType,
        map: &Arc<Mapping>,
        start: usize,
        len: usize,
    ) -> Option<BrickData> {
        Some(match ty {
            VoxelType::U8 => BrickData::U8(Voxels::mapped(map, start, len)?),
            VoxelType::U16 => BrickData::U16(Voxels::mapped(map, start, len)?),
            VoxelType::I16 => BrickData::I16(Voxels::mapped(map, start, len)?),
            VoxelType::F32 => BrickData::F32(Voxels::mapped(map, start, len)?),
        })
    }

    /// Whether the voxels are a view of a mapped store file rather than memory of their own.
    pub fn is_mapped(&self) -> bool {
        match self {
            BrickData::U8(v) => v.is_mapped(),
            BrickData::U16(v) => v.is_mapped(),
            BrickData::I16(v) => v.is_mapped(),
            BrickData::F32(v) => v.is_mapped(),
        }
    }

    pub fn voxel_type(&self) -> VoxelType {
        match self {
            BrickData::U8(_) => VoxelType::U8,
            BrickData::U16(_) => VoxelType::U16,
            BrickData::I16(_) => VoxelType::I16,
            BrickData::F32(_) => VoxelType::F32,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            BrickData::U8(v) => v.len(),
            BrickData::U16(v) => v.len(),
            BrickData::I16(v) => v.len(),
            BrickData::F32(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Voxel `i` as f64.
    pub fn get(&self, i: usize) -> f64 {
        match self {
            BrickData::U8(v) => v[i] as f64,
            BrickData::U16(v) => v[i] as f64,
            BrickData::I16(v) => v[i] as f64,
            BrickData::F32(v) => v[i] as f64,
        }
    }

    /// Bytes of memory the voxels occupy.
    pub fn bytes(&self) -> usize {
        self.len() * self.voxel_type().size()
    }
}

/// Side of the cells of [`Brick::cell_max`], in core voxels.
pub const CELL: u64 = 8;

/// Why [`Brick::new`] refused its parts.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BrickError {
    #[error("brick {index}: padded box {padded:?} is not its core {core:?} plus a halo of {halo} on every side")]
    Box {
        index: u64,
        core: [u64; 3],
        padded: [u64; 3],
        halo: u32,
    },
    #[error("brick {index}: {len} voxels for a padded box of {want}")]
    Length { index: u64, len: usize, want: u64 },
    #[error("brick {index}: a padded box of {voxels} voxels is too large (at most {max})", max = MAX_BRICK_VOXELS)]
    TooLarge { index: u64, voxels: u64 },
}

/// The largest padded box a [`Brick`] may have, in voxels: the kernels address voxels with
/// 32-bit signed offsets.
pub const MAX_BRICK_VOXELS: u64 = i32::MAX as u64;

/// One decoded brick: its place in the grid, its halo and its typed voxels.
///
/// **Invariants** (checked by [`Brick::new`], the only way to make one, and relied on by the
/// kernels, which address voxels without bounds checks): the core is at least one voxel on
/// every axis; the padded box is the core plus `halo` on every side; the data holds exactly
/// the padded box's voxels, fewer than [`MAX_BRICK_VOXELS`]. Fields are private so these
/// cannot be broken afterwards.
///
/// ```compile_fail
/// # use brickcast_store::*;
/// # let grid = BrickGrid::new([8, 8, 8], 8, 1).unwrap();
/// let mut b = Brick::new(0, grid.brick_box(0), 1, BrickData::U8(vec![0; 1000].into())).unwrap();
/// b.halo = 3; // private: a brick cannot claim a halo its data does not have
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Brick {
    index: u64,
    bbox: BrickBox,
    halo: u32,
    data: BrickData,
    /// Planes in `data`, one per channel of the store, each the padded box's voxels.
    channels: u32,
    /// Per-cell maxima, computed on first use ([`Brick::cell_max`]).
    cells: std::sync::OnceLock<Vec<i32>>,
    min: f64,
}

impl Brick {
    /// A brick from its parts, checked against the invariants above.
    pub fn new(
        index: u64,
        bbox: BrickBox,
        halo: u32,
        data: BrickData,
    ) -> Result<Brick, BrickError> {
        Brick::with_planes(index, bbox, halo, 1, data)
    }

    /// A brick of a store of `channels` channels: `data` holds its `channels` planes one after
    /// another (channel 0 first), each the padded box's voxels; checked as [`Brick::new`].
    pub fn with_planes(
        index: u64,
        bbox: BrickBox,
        halo: u32,
        channels: u32,
        data: BrickData,
    ) -> Result<Brick, BrickError> {
        let ok_box = (0..3).all(|a| {
            bbox.core[a] >= 1
                && bbox.core[a]
                    .checked_add(2 * halo as u64)
                    .is_some_and(|p| p == bbox.padded[a])
        });
        if !ok_box {
            return Err(BrickError::Box {
                index,
                core: bbox.core,
                padded: bbox.padded,
                halo,
            });
        }
        let voxels = bbox.padded[0]
            .checked_mul(bbox.padded[1])
            .and_then(|v| v.checked_mul(bbox.padded[2]))
            .unwrap_or(u64::MAX);
        if voxels > MAX_BRICK_VOXELS {
            return Err(BrickError::TooLarge { index, voxels });
        }
        let want = voxels.saturating_mul(channels.max(1) as u64);
        if data.len() as u64 != want {
            return Err(BrickError::Length {
                index,
                len: data.len(),
                want,
            });
        }
        Ok(Brick {
            index,
            bbox,
            halo,
            data,
            channels: channels.max(1),
            cells: std::sync::OnceLock::new(),
            min: f64::NEG_INFINITY,
        })
    }

    /// This brick with the smallest voxel value of its stored box (halo included) known to be
    /// `min` (from the store's index). Only a lower bound is used: a `min` larger than the
    /// true minimum makes empty-cell skipping consider fewer bricks, never a wrong image.
    pub fn with_min(mut self, min: f64) -> Brick {
        self.min = min;
        self
    }

    /// Linear brick index in the store.
    pub fn index(&self) -> u64 {
        self.index
    }

    /// Where the brick lies: core and padded box.
    pub fn bbox(&self) -> &BrickBox {
        &self.bbox
    }

    /// Voxels duplicated around the core on every side.
    pub fn halo(&self) -> u32 {
        self.halo
    }

    /// Channels (planes) the brick holds: 1 but in a store of several channels.
    pub fn channels(&self) -> u32 {
        self.channels
    }

    /// Voxels of one plane (the padded box's): plane `c` is `data()[c·n .. (c + 1)·n]`.
    pub fn plane_len(&self) -> usize {
        self.data.len() / self.channels as usize
    }

    /// The typed voxels of the padded box, x fastest (every plane, channel 0 first, in a
    /// brick of several channels).
    pub fn data(&self) -> &BrickData {
        &self.data
    }

    /// Takes the voxels back (e.g. to reuse the allocation).
    pub fn into_data(self) -> BrickData {
        self.data
    }

    /// The smallest voxel value of the stored box (halo included), from the store's index;
    /// `-∞` when unknown.
    pub fn min(&self) -> f64 {
        self.min
    }

    /// The cell maxima if some thread has computed them ([`Brick::cell_max`]), without
    /// computing them.
    pub fn computed_cell_max(&self) -> Option<&[i32]> {
        self.cells.get().map(|v| v.as_slice())
    }

    /// Cells per axis: the core split into cubes of [`CELL`] voxels (the last ones smaller).
    pub fn cell_counts(&self) -> [u64; 3] {
        self.bbox.core.map(|c| c.div_ceil(CELL))
    }

    /// For integer voxels, per cell (x fastest; in a brick of several channels, plane 0's
    /// cells, then plane 1's, …): the largest voxel value any sample whose base
    /// voxel lies in the cell can read — the cell's voxels plus one more layer on the high
    /// side of each axis (the trilinear neighbours), clipped to the stored box. Empty for
    /// `f32` voxels. Computed once, on first use, by whichever thread asks first.
    pub fn cell_max(&self) -> &[i32] {
        self.cells.get_or_init(|| self.compute_cell_max())
    }

    fn compute_cell_max(&self) -> Vec<i32> {
        // A brick of several channels: each plane's cells, plane after plane.
        let n = self.plane_len();
        match &self.data {
            BrickData::U8(v) => v
                .chunks_exact(n)
                .flat_map(|p| self.cell_max_of(p))
                .collect(),
            BrickData::U16(v) => v
                .chunks_exact(n)
                .flat_map(|p| self.cell_max_of(p))
                .collect(),
            BrickData::I16(v) => v
                .chunks_exact(n)
                .flat_map(|p| self.cell_max_of(p))
                .collect(),
            BrickData::F32(_) => Vec::new(),
        }
    }

    /// Separable: the maximum over each cell's z range of whole planes (contiguous, so it
    /// vectorises), then over its y range of rows, then over its x range.
    fn cell_max_of<T: Copy + Ord + Into<i32>>(&self, d: &[T]) -> Vec<i32> {
        let n = self.cell_counts();
        let p = self.bbox.padded.map(|v| v as usize);
        let h = self.halo as usize;
        // Stored coordinates read by samples based in cell c of an axis: the cell's voxels and
        // the +1 layer, clipped to the stored box.
        let range = |c: u64, axis: usize| {
            let lo = h + (c * CELL) as usize;
            let last = (h + self.bbox.core[axis] as usize).min(p[axis] - 1);
            (lo, (lo + CELL as usize).min(last))
        };
        let plane = p[0] * p[1];
        let mut out = Vec::with_capacity((n[0] * n[1] * n[2]) as usize);
        let mut zmax: Vec<T> = d[..plane].to_vec();
        let mut ymax: Vec<T> = d[..p[0]].to_vec();
        let max_into = |acc: &mut [T], src: &[T]| {
            for (a, &b) in acc.iter_mut().zip(src) {
                *a = (*a).max(b);
            }
        };
        for cz in 0..n[2] {
            let (z0, z1) = range(cz, 2);
            zmax.copy_from_slice(&d[z0 * plane..(z0 + 1) * plane]);
            for z in z0 + 1..=z1 {
                max_into(&mut zmax, &d[z * plane..(z + 1) * plane]);
            }
            for cy in 0..n[1] {
                let (y0, y1) = range(cy, 1);
                ymax.copy_from_slice(&zmax[y0 * p[0]..(y0 + 1) * p[0]]);
                for y in y0 + 1..=y1 {
                    max_into(&mut ymax, &zmax[y * p[0]..(y + 1) * p[0]]);
                }
                for cx in 0..n[0] {
                    let (x0, x1) = range(cx, 0);
                    let m = ymax[x0..=x1].iter().copied().max();
                    out.push(m.map_or(i32::MIN, Into::into));
                }
            }
        }
        out
    }

    /// The voxel at volume coordinates `v`, which must lie inside the stored box (core ± halo;
    /// coordinates below 0 or past the volume read the replicated edge).
    pub fn voxel(&self, v: [i64; 3]) -> Option<f64> {
        let h = self.halo as i64;
        let mut l = [0usize; 3];
        for a in 0..3 {
            let o = v[a] - (self.bbox.core_origin[a] as i64 - h);
            if o < 0 || o >= self.bbox.padded[a] as i64 {
                return None;
            }
            l[a] = o as usize;
        }
        let p = self.bbox.padded;
        Some(
            self.data
                .get((l[2] * p[1] as usize + l[1]) * p[0] as usize + l[0]),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::BrickGrid;

    /// `cell_max` equals brute force: for every cell, the maximum over every base voxel in the
    /// cell of its eight trilinear corners.
    #[test]
    fn cell_max_is_the_maximum_over_every_sample_of_the_cell() {
        let mut x = 0x9e37_79b9u64;
        for case in 0..40u64 {
            let k = 4 + (case % 13) as u32;
            let halo = 1 + (case % 2) as u32;
            let dims = [5 + case % 23, 3 + case % 17, 2 + case % 11];
            let grid = BrickGrid::new(dims, k, halo).unwrap();
            let i = case % grid.brick_count();
            let bbox = grid.brick_box(i);
            let len = bbox.voxel_count() as usize;
            let data: Vec<u16> = (0..len)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x % 1000) as u16
                })
                .collect();
            let b = Brick::new(i, bbox, halo, BrickData::U16(data.clone().into())).unwrap();
            let n = b.cell_counts();
            let cm = b.cell_max();
            let p = bbox.padded;
            let h = halo as u64;
            // The exact maximum: over every corner of every base voxel in the cell.
            let mut want = vec![i32::MIN; cm.len()];
            for rz in 0..bbox.core[2] {
                for ry in 0..bbox.core[1] {
                    for rx in 0..bbox.core[0] {
                        let c = (((rz / CELL) * n[1] + ry / CELL) * n[0] + rx / CELL) as usize;
                        for d in 0..8u64 {
                            let (x, y, z) =
                                (rx + h + (d & 1), ry + h + (d >> 1 & 1), rz + h + (d >> 2));
                            let v = data[((z * p[1] + y) * p[0] + x) as usize] as i32;
                            want[c] = want[c].max(v);
                        }
                    }
                }
            }
            assert_eq!(
                cm,
                &want[..],
                "case {case}: K={k} halo={halo} dims {dims:?}"
            );
        }
    }
}

#[cfg(test)]
mod invariant_tests {
    use super::*;
    use crate::grid::BrickGrid;

    /// Hand-made parts that would let a kernel read outside the data are refused.
    #[test]
    fn inconsistent_parts_are_refused() {
        let grid = BrickGrid::new([20, 20, 20], 8, 1).unwrap();
        let bbox = grid.brick_box(0);
        let n = bbox.voxel_count() as usize;
        assert!(Brick::new(0, bbox, 1, BrickData::U8(vec![0; n].into())).is_ok());
        // Data shorter than the padded box.
        assert!(matches!(
            Brick::new(0, bbox, 1, BrickData::U8(vec![0; n - 1].into())),
            Err(BrickError::Length { .. })
        ));
        // A halo the padded box does not have.
        assert!(matches!(
            Brick::new(0, bbox, 2, BrickData::U8(vec![0; n].into())),
            Err(BrickError::Box { .. })
        ));
        // A padded box that does not match its core.
        let mut bad = bbox;
        bad.padded[0] -= 1;
        let m = bad.voxel_count() as usize;
        assert!(matches!(
            Brick::new(0, bad, 1, BrickData::U8(vec![0; m].into())),
            Err(BrickError::Box { .. })
        ));
        // An empty core.
        let mut empty = bbox;
        empty.core = [0, 8, 8];
        empty.padded = [2, 10, 10];
        assert!(Brick::new(0, empty, 1, BrickData::U8(vec![0; 200].into())).is_err());
        // Too many voxels for 32-bit addressing (checked before the data's length).
        let mut huge = bbox;
        huge.core = [2000, 2000, 2000];
        huge.padded = [2002, 2002, 2002];
        assert!(matches!(
            Brick::new(0, huge, 1, BrickData::U8(Vec::new().into())),
            Err(BrickError::TooLarge { .. })
        ));
    }
}
