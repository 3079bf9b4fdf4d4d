//! A brick's geometry in the kernels' terms: core bounds and strides of its padded box.

use brickcast_store::Brick;

/// Brick geometry in the kernels' terms.
///
/// Sound by construction: [`Brick`] guarantees that its padded box is its core plus the halo
/// on every side, that its data fills the padded box exactly, and that the box has fewer than
/// 2³¹ voxels. So for a base voxel in the core, every address a kernel forms from `base`, the
/// core-relative coordinates and the strides (plus the interpolation's `+1` neighbours, and
/// the gradient's `−1..=+2` when the halo is at least 2) lies inside the data.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geo {
    pub(crate) lo: [i32; 3],
    pub(crate) core: [u32; 3],
    /// Address of the first core voxel: `halo·(1 + sy + sz)`.
    pub(crate) base: usize,
    pub(crate) sy: usize,
    pub(crate) sz: usize,
    /// Voxels in the padded box (the data's length).
    pub(crate) len: usize,
    pub(crate) halo: u32,
}

impl Geo {
    pub(crate) fn of(b: &Brick) -> Geo {
        let bb = b.bbox();
        let sy = bb.padded[0] as usize;
        let sz = (bb.padded[0] * bb.padded[1]) as usize;
        Geo {
            // Wrapping for stores beyond 2³¹ voxels per axis: positions are compared
            // core-relative, so the addresses stay in bounds whatever `lo` is.
            lo: bb.core_origin.map(|v| v as i32),
            core: bb.core.map(|v| v as u32),
            base: b.halo() as usize * (1 + sy + sz),
            sy,
            sz,
            len: bb.voxel_count() as usize,
            halo: b.halo(),
        }
    }
}
