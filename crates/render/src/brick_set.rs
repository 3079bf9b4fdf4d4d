//! The bricks a render can read, and the rule for passing over transparent ones.

use brickcast_store::{Brick, BrickGrid};

use crate::ray::{Ray, RayState, POS_BITS};

/// Resident bricks, by linear brick index.
pub trait BrickSet: Sync {
    /// The brick, if resident.
    fn brick(&self, index: u64) -> Option<&Brick>;
    /// Whether every sample in brick `index` is fully transparent under the current
    /// classifier ([`crate::Classifier::transparent`]): rays then move past it without
    /// reading it.
    fn transparent(&self, _index: u64) -> bool {
        false
    }
}

/// Resident bricks plus the set of transparent ones to skip (`transparent[i]` for brick i;
/// an index beyond the slice panics).
pub struct Skipping<'a, B: BrickSet + ?Sized> {
    pub bricks: &'a B,
    pub transparent: &'a [bool],
}

impl<B: BrickSet + ?Sized> BrickSet for Skipping<'_, B> {
    #[inline]
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.bricks.brick(index)
    }
    #[inline]
    fn transparent(&self, index: u64) -> bool {
        self.transparent[index as usize]
    }
}

impl BrickSet for [Option<Brick>] {
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.get(index as usize).and_then(|b| b.as_ref())
    }
}

impl BrickSet for Vec<Option<Brick>> {
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.as_slice().brick(index)
    }
}

impl BrickSet for [Option<std::sync::Arc<Brick>>] {
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.get(index as usize).and_then(|b| b.as_deref())
    }
}

impl BrickSet for Vec<Option<std::sync::Arc<Brick>>> {
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.as_slice().brick(index)
    }
}

/// Brick index owning base voxel `b` (which lies inside the volume).
#[inline]
pub fn owner_index(grid: &BrickGrid, b: [i32; 3]) -> u64 {
    grid.index(grid.owner([b[0] as u64, b[1] as u64, b[2] as u64]))
}

/// The brick owning the base voxel of the ray's next sample `st.k` (which must be inside the
/// volume: `st.k < ray.k_end`).
#[inline]
pub(crate) fn next_owner(ray: &Ray, st: &RayState, grid: &BrickGrid) -> u64 {
    let p = ray.fixed(st.k);
    owner_index(grid, [p[0] >> POS_BITS, p[1] >> POS_BITS, p[2] >> POS_BITS])
}

/// Moves `st` past the samples whose base voxel lies in brick `index`, without taking them
/// (exact when the brick is transparent: such samples add exactly zero). Returns the brick the
/// ray needs next, or `None` if it has no samples left.
pub fn skip_brick(ray: &Ray, st: &mut RayState, grid: &BrickGrid, index: u64) -> Option<u64> {
    let bb = grid.brick_box(index);
    let lo = bb.core_origin.map(|v| v as i32);
    let hi: [i32; 3] = std::array::from_fn(|a| (bb.core_origin[a] + bb.core[a]) as i32);
    if st.k >= ray.k_end {
        return None;
    }
    st.k = ray.leave_box(st.k, lo, hi);
    (st.k < ray.k_end).then(|| next_owner(ray, st, grid))
}
