//! A brick in memory: its geometry and its typed voxels (core plus halo).

use crate::grid::BrickBox;
use crate::voxel::VoxelType;

/// Typed voxels of one brick, x fastest, then y, then z, over the stored (padded) box.
#[derive(Clone, Debug, PartialEq)]
pub enum BrickData {
    U8(Vec<u8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    F32(Vec<f32>),
}

impl BrickData {
    /// Decodes little-endian bytes into typed voxels.
    pub fn from_le_bytes(ty: VoxelType, bytes: &[u8]) -> BrickData {
        match ty {
            VoxelType::U8 => BrickData::U8(bytes.to_vec()),
            VoxelType::U16 => BrickData::U16(
                bytes
                    .chunks_exact(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]))
                    .collect(),
            ),
            VoxelType::I16 => BrickData::I16(
                bytes
                    .chunks_exact(2)
                    .map(|c| i16::from_le_bytes([c[0], c[1]]))
                    .collect(),
            ),
            VoxelType::F32 => BrickData::F32(
                bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect(),
            ),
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

/// One decoded brick.
#[derive(Clone, Debug, PartialEq)]
pub struct Brick {
    /// Linear brick index in the store.
    pub index: u64,
    pub bbox: BrickBox,
    pub halo: u32,
    pub data: BrickData,
    /// Per-cell maxima, computed on first use ([`Brick::cell_max`]).
    pub cells: std::sync::OnceLock<Vec<i32>>,
}

impl Brick {
    /// A brick from its parts.
    pub fn new(index: u64, bbox: BrickBox, halo: u32, data: BrickData) -> Brick {
        Brick {
            index,
            bbox,
            halo,
            data,
            cells: std::sync::OnceLock::new(),
        }
    }

    /// Cells per axis: the core split into cubes of [`CELL`] voxels (the last ones smaller).
    pub fn cell_counts(&self) -> [u64; 3] {
        self.bbox.core.map(|c| c.div_ceil(CELL))
    }

    /// For integer voxels, per cell (x fastest): the largest voxel value any sample whose base
    /// voxel lies in the cell can read — the cell's voxels plus one more layer on the high
    /// side of each axis (the trilinear neighbours), clipped to the stored box. Empty for
    /// `f32` voxels. Computed once, on first use, by whichever thread asks first.
    pub fn cell_max(&self) -> &[i32] {
        self.cells.get_or_init(|| self.compute_cell_max())
    }

    fn compute_cell_max(&self) -> Vec<i32> {
        match &self.data {
            BrickData::U8(v) => self.cell_max_of(v),
            BrickData::U16(v) => self.cell_max_of(v),
            BrickData::I16(v) => self.cell_max_of(v),
            BrickData::F32(_) => Vec::new(),
        }
    }

    fn cell_max_of<T: Copy + Ord + Into<i32>>(&self, d: &[T]) -> Vec<i32> {
        let n = self.cell_counts();
        let p = self.bbox.padded;
        let h = self.halo as u64;
        // Stored coordinate c (core-relative r = c − h) is read by samples based in cell
        // r / CELL, and — as their +1 neighbour — by those based in cell (r − 1) / CELL.
        let cells_of = |c: u64, axis: usize| {
            let r = c - h;
            let a = r / CELL;
            let below = (r > 0 && r.is_multiple_of(CELL)).then(|| a - 1);
            [(a < n[axis]).then_some(a), below]
        };
        let last = |axis: usize| (h + self.bbox.core[axis]).min(p[axis] - 1);
        let mut out = vec![i32::MIN; (n[0] * n[1] * n[2]) as usize];
        // Per row, the maximum over each cell's x range (its voxels and the +1 layer).
        let ranges: Vec<(usize, usize)> = (0..n[0])
            .map(|cx| {
                let x0 = h + cx * CELL;
                (x0 as usize, (x0 + CELL).min(last(0)) as usize)
            })
            .collect();
        let mut row_max = vec![i32::MIN; n[0] as usize];
        for z in h..=last(2) {
            let zs = cells_of(z, 2);
            for y in h..=last(1) {
                let ys = cells_of(y, 1);
                let row = ((z * p[1] + y) * p[0]) as usize;
                let row = &d[row..row + p[0] as usize];
                for (m, &(x0, x1)) in row_max.iter_mut().zip(&ranges) {
                    *m = row[x0..=x1]
                        .iter()
                        .copied()
                        .max()
                        .map_or(i32::MIN, Into::into);
                }
                for cz in zs.into_iter().flatten() {
                    for cy in ys.into_iter().flatten() {
                        let c0 = ((cz * n[1] + cy) * n[0]) as usize;
                        for (o, &m) in out[c0..c0 + n[0] as usize].iter_mut().zip(&row_max) {
                            *o = (*o).max(m);
                        }
                    }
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
            let b = Brick::new(i, bbox, halo, BrickData::U16(data.clone()));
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
