//! Brick geometry: how a volume of `dims` voxels is cut into bricks of `K³` core voxels with a
//! duplicated halo, and in which order the bricks are stored.

use crate::error::GeometryError;
use crate::voxel::VoxelType;

/// Smallest brick size (core voxels per axis) a store may use.
pub const MIN_BRICK: u32 = 4;
/// Largest brick size a store may use.
pub const MAX_BRICK: u32 = 256;
/// Largest halo width.
pub const MAX_HALO: u32 = 4;
/// Largest dimension along one axis. Sample positions are held in 24.8 fixed point in `i32`
/// (see `docs/rendering.md`), which bounds every axis well below 2²³.
pub const MAX_DIM: u64 = 1 << 20;

/// The brick decomposition of a volume.
///
/// Brick `(bx,by,bz)` owns the core voxels `[b·K, min((b+1)·K, n))` on each axis and stores
/// those plus `halo` voxels on each side, copied from its neighbours; positions outside the
/// volume are clamped to the nearest voxel (edge replication). Bricks are numbered
/// `(bz·nby + by)·nbx + bx` (x fastest) and stored in that order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BrickGrid {
    pub dims: [u64; 3],
    pub brick: u32,
    pub halo: u32,
    pub counts: [u64; 3],
}

/// Where one brick sits and how big its stored box is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BrickBox {
    /// Brick coordinates (bx, by, bz).
    pub coord: [u64; 3],
    /// First core voxel on each axis (`b·K`).
    pub core_origin: [u64; 3],
    /// Core voxels on each axis (K, or fewer for the last brick of an axis).
    pub core: [u64; 3],
    /// Stored voxels on each axis: `core + 2·halo`.
    pub padded: [u64; 3],
}

impl BrickBox {
    /// Voxels stored for this brick.
    pub fn voxel_count(&self) -> u64 {
        self.padded[0] * self.padded[1] * self.padded[2]
    }
}

impl BrickGrid {
    pub fn new(dims: [u64; 3], brick: u32, halo: u32) -> Result<BrickGrid, GeometryError> {
        let [x, y, z] = dims;
        if x == 0 || y == 0 || z == 0 {
            return Err(GeometryError::ZeroDim(x, y, z));
        }
        if x.checked_mul(y)
            .and_then(|v| v.checked_mul(z))
            .and_then(|v| v.checked_mul(8))
            .is_none()
        {
            return Err(GeometryError::Overflow(x, y, z));
        }
        if let Some(&d) = dims.iter().find(|&&d| d > MAX_DIM) {
            return Err(GeometryError::TooLarge(d));
        }
        if !(MIN_BRICK..=MAX_BRICK).contains(&brick) {
            return Err(GeometryError::BrickSize(brick));
        }
        if !(1..=MAX_HALO).contains(&halo) {
            return Err(GeometryError::Halo(halo));
        }
        let k = brick as u64;
        let counts = [x.div_ceil(k), y.div_ceil(k), z.div_ceil(k)];
        Ok(BrickGrid {
            dims,
            brick,
            halo,
            counts,
        })
    }

    /// Number of bricks.
    pub fn brick_count(&self) -> u64 {
        self.counts[0] * self.counts[1] * self.counts[2]
    }

    /// Number of voxels in the volume.
    pub fn voxel_count(&self) -> u64 {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Linear index of brick `(bx,by,bz)`.
    #[inline]
    pub fn index(&self, coord: [u64; 3]) -> u64 {
        (coord[2] * self.counts[1] + coord[1]) * self.counts[0] + coord[0]
    }

    /// Brick coordinates of linear index `i`.
    #[inline]
    pub fn coord(&self, i: u64) -> [u64; 3] {
        let bx = i % self.counts[0];
        let r = i / self.counts[0];
        [bx, r % self.counts[1], r / self.counts[1]]
    }

    /// The brick that owns voxel `v` (the brick whose core contains it).
    #[inline]
    pub fn owner(&self, v: [u64; 3]) -> [u64; 3] {
        let k = self.brick as u64;
        [v[0] / k, v[1] / k, v[2] / k]
    }

    /// Geometry of brick `i`.
    pub fn brick_box(&self, i: u64) -> BrickBox {
        let coord = self.coord(i);
        let k = self.brick as u64;
        let h = self.halo as u64;
        let mut core_origin = [0; 3];
        let mut core = [0; 3];
        let mut padded = [0; 3];
        for a in 0..3 {
            core_origin[a] = coord[a] * k;
            core[a] = k.min(self.dims[a] - core_origin[a]);
            padded[a] = core[a] + 2 * h;
        }
        BrickBox {
            coord,
            core_origin,
            core,
            padded,
        }
    }

    /// Bytes that brick `i` occupies on disk.
    pub fn brick_bytes(&self, i: u64, ty: VoxelType) -> u64 {
        self.brick_box(i).voxel_count() * ty.size() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_edge_bricks() {
        let g = BrickGrid::new([10, 4, 1], 4, 1).unwrap();
        assert_eq!(g.counts, [3, 1, 1]);
        let last = g.brick_box(2);
        assert_eq!(last.core_origin, [8, 0, 0]);
        assert_eq!(last.core, [2, 4, 1]);
        assert_eq!(last.padded, [4, 6, 3]);
        for i in 0..g.brick_count() {
            assert_eq!(g.index(g.coord(i)), i);
        }
    }

    #[test]
    fn rejects_bad_geometry() {
        assert_eq!(
            BrickGrid::new([0, 1, 1], 8, 1),
            Err(GeometryError::ZeroDim(0, 1, 1))
        );
        assert!(matches!(
            BrickGrid::new([u64::MAX / 2, 4, 4], 8, 1),
            Err(GeometryError::Overflow(..))
        ));
        assert_eq!(
            BrickGrid::new([8, 8, 8], 3, 1),
            Err(GeometryError::BrickSize(3))
        );
        assert_eq!(
            BrickGrid::new([8, 8, 8], 257, 1),
            Err(GeometryError::BrickSize(257))
        );
        assert_eq!(BrickGrid::new([8, 8, 8], 8, 0), Err(GeometryError::Halo(0)));
    }
}
