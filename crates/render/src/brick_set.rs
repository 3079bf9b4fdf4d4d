//! The bricks a render can read, and the rule for passing over transparent ones.

use std::borrow::Cow;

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
    /// A box of base voxels `lo ≤ b < hi` that contains brick `index`'s core and lies in
    /// bricks that are all [`BrickSet::transparent`], or `None` when brick `index` is not
    /// transparent. A ray with per-sample step `dir` passes over all of the box's samples in
    /// one step ([`skip_box`]); by default the box is the brick's own core.
    #[inline]
    fn transparent_box(
        &self,
        grid: &BrickGrid,
        index: u64,
        _dir: &[f32; 3],
    ) -> Option<([i32; 3], [i32; 3])> {
        self.transparent(index).then(|| core_box(grid, index))
    }
}

/// The core of brick `index` as a box of base voxels `lo ≤ b < hi`.
#[inline]
pub(crate) fn core_box(grid: &BrickGrid, index: u64) -> ([i32; 3], [i32; 3]) {
    let bb = grid.brick_box(index);
    let lo = bb.core_origin.map(|v| v as i32);
    let hi: [i32; 3] = std::array::from_fn(|a| (bb.core_origin[a] + bb.core[a]) as i32);
    (lo, hi)
}

/// The largest reach [`Leaping`] records (bricks).
const MAX_REACH: u8 = u8::MAX;

/// A brick set whose runs of transparent bricks a ray crosses in one step. A ray's base voxel
/// coordinates are monotone in `k` (each moves only in the sign of the ray's step on its axis,
/// [`Ray::leave_box`]), so from a transparent brick it can only go on into the octant ahead of
/// it. Per octant of directions, every brick's **reach** is the edge (in bricks) of the
/// largest cube of transparent bricks that starts at the brick and extends ahead of it
/// (clipped to the grid, where no sample is based): `1 + min` of the reaches of its seven
/// neighbours ahead, 0 for a brick that is not transparent. [`BrickSet::transparent_box`] is
/// that cube; a ray in it passes over every sample based in it with one [`Ray::leave_box`].
/// That is exact for the same reason as passing over one transparent brick — every skipped
/// sample's base voxel lies in a transparent brick, so it would have added exactly zero — and
/// lands on the sample that crossing the cube brick by brick reaches (the samples based in a
/// box are one run of `k`). The reaches of an octant are computed on its first use.
pub struct Leaping<'a, B: BrickSet + ?Sized> {
    bricks: &'a B,
    runs: Cow<'a, TransparentRuns>,
}

/// The reach tables of [`Leaping`] for one set of transparent bricks, apart from the bricks
/// themselves: a scheduler whose resident set changes between batches (the data- and
/// program-driven modes) builds them once per frame and pairs them with the resident set of
/// each batch ([`Leaping::with_runs`]). Thread-safe; the reaches of an octant are computed on
/// its first use, by whichever thread asks first.
#[derive(Clone, Debug)]
pub struct TransparentRuns {
    grid: BrickGrid,
    transparent: Vec<bool>,
    /// Per octant (bit a set: the ray steps towards lower coordinates on axis a), per brick:
    /// the reach.
    reach: [std::sync::OnceLock<Vec<u8>>; 8],
    /// Per octant, per brick: the box of its cube (empty for bricks that are not transparent).
    boxes: [std::sync::OnceLock<Vec<VoxelBox>>; 8],
}

/// A box of base voxels `lo ≤ b < hi`.
type VoxelBox = ([i32; 3], [i32; 3]);

impl<'a, B: BrickSet + ?Sized> Leaping<'a, B> {
    /// `bricks` on `grid`, whose transparent bricks ([`BrickSet::transparent`]) are asked for
    /// once each, here.
    pub fn new(grid: &BrickGrid, bricks: &'a B) -> Leaping<'a, B> {
        Leaping {
            bricks,
            runs: Cow::Owned(TransparentRuns::of(grid, bricks)),
        }
    }

    /// `bricks` with reach tables built before (`runs` must describe exactly the bricks that
    /// `bricks` reports transparent, on the grid the rays use).
    pub fn with_runs(bricks: &'a B, runs: &'a TransparentRuns) -> Leaping<'a, B> {
        Leaping {
            bricks,
            runs: Cow::Borrowed(runs),
        }
    }

    /// Brick `index`'s reach for rays whose step is `dir` (0: it is not transparent).
    pub fn reach(&self, index: u64, dir: &[f32; 3]) -> u8 {
        self.runs.reach(index, dir)
    }
}

impl TransparentRuns {
    /// The tables for the bricks of `grid` that `transparent` marks (one flag per brick).
    ///
    /// # Panics
    /// If `transparent` does not hold one flag per brick of `grid`.
    pub fn new(grid: &BrickGrid, transparent: Vec<bool>) -> TransparentRuns {
        assert_eq!(transparent.len() as u64, grid.brick_count());
        TransparentRuns {
            grid: grid.clone(),
            transparent,
            reach: Default::default(),
            boxes: Default::default(),
        }
    }

    /// The tables for the transparent bricks of `bricks` ([`BrickSet::transparent`]).
    pub fn of(grid: &BrickGrid, bricks: &(impl BrickSet + ?Sized)) -> TransparentRuns {
        TransparentRuns::new(
            grid,
            (0..grid.brick_count())
                .map(|i| bricks.transparent(i))
                .collect(),
        )
    }

    /// The octant of a per-sample step: bit a set when it decreases coordinate a.
    #[inline]
    fn octant(dir: &[f32; 3]) -> usize {
        (dir[0] < 0.0) as usize | ((dir[1] < 0.0) as usize) << 1 | ((dir[2] < 0.0) as usize) << 2
    }
    /// The reaches of octant `o`: one pass over the bricks from the far corner back.
    fn reaches(&self, o: usize) -> &[u8] {
        self.reach[o].get_or_init(|| {
            let n = self.grid.counts;
            let mut reach = vec![0u8; self.transparent.len()];
            let neg: [bool; 3] = std::array::from_fn(|a| o & (1 << a) != 0);
            // Visited so that every brick's neighbours ahead come first.
            let along = |a: usize, i: u64| if neg[a] { i } else { n[a] - 1 - i };
            let ahead = |a: usize, c: u64| -> Option<u64> {
                if neg[a] {
                    c.checked_sub(1)
                } else {
                    (c + 1 < n[a]).then_some(c + 1)
                }
            };
            for iz in 0..n[2] {
                for iy in 0..n[1] {
                    for ix in 0..n[0] {
                        let c = [along(0, ix), along(1, iy), along(2, iz)];
                        let at = ((c[2] * n[1] + c[1]) * n[0] + c[0]) as usize;
                        if !self.transparent[at] {
                            continue;
                        }
                        let mut best = MAX_REACH;
                        for e in 1..8usize {
                            let mut q = c;
                            let mut beyond = false;
                            for a in 0..3 {
                                if e & (1 << a) != 0 {
                                    match ahead(a, c[a]) {
                                        Some(v) => q[a] = v,
                                        None => beyond = true,
                                    }
                                }
                            }
                            // Beyond the grid no sample is based: no obstacle there.
                            if !beyond {
                                let j = ((q[2] * n[1] + q[1]) * n[0] + q[0]) as usize;
                                best = best.min(reach[j]);
                            }
                        }
                        reach[at] = best.saturating_add(1);
                    }
                }
            }
            reach
        })
    }

    /// The cubes of octant `o` as boxes of base voxels (see [`BrickSet::transparent_box`]).
    fn boxes(&self, o: usize) -> &[VoxelBox] {
        self.boxes[o].get_or_init(|| {
            let grid = &self.grid;
            let reach = self.reaches(o);
            let k = grid.brick as u64;
            (0..grid.brick_count())
                .map(|i| {
                    let r = reach[i as usize] as u64;
                    if r == 0 {
                        return ([0; 3], [0; 3]);
                    }
                    let c = grid.coord(i);
                    let mut lo = [0i32; 3];
                    let mut hi = [0i32; 3];
                    for a in 0..3 {
                        let (first, last) = if o & (1 << a) != 0 {
                            (c[a] + 1 - r.min(c[a] + 1), c[a])
                        } else {
                            (c[a], (c[a] + r - 1).min(grid.counts[a] - 1))
                        };
                        lo[a] = (first * k) as i32;
                        hi[a] = ((last + 1) * k).min(grid.dims[a]) as i32;
                    }
                    (lo, hi)
                })
                .collect()
        })
    }

    /// Brick `index`'s reach for rays whose step is `dir` (0: it is not transparent).
    pub fn reach(&self, index: u64, dir: &[f32; 3]) -> u8 {
        self.reaches(Self::octant(dir))[index as usize]
    }

    /// Whether brick `index` is transparent.
    #[inline]
    pub fn transparent(&self, index: u64) -> bool {
        self.transparent[index as usize]
    }

    /// Brick `index`'s cube for rays whose step is `dir`, or `None` when it is not transparent.
    #[inline]
    pub fn transparent_box(&self, index: u64, dir: &[f32; 3]) -> Option<VoxelBox> {
        if !self.transparent[index as usize] {
            return None;
        }
        Some(self.boxes(Self::octant(dir))[index as usize])
    }
}

impl<B: BrickSet + ?Sized> BrickSet for Leaping<'_, B> {
    #[inline]
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.bricks.brick(index)
    }
    #[inline]
    fn transparent(&self, index: u64) -> bool {
        self.runs.transparent(index)
    }
    #[inline]
    fn transparent_box(
        &self,
        grid: &BrickGrid,
        index: u64,
        dir: &[f32; 3],
    ) -> Option<([i32; 3], [i32; 3])> {
        debug_assert_eq!(grid.counts, self.runs.grid.counts);
        self.runs.transparent_box(index, dir)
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
    let (lo, hi) = core_box(grid, index);
    skip_box(ray, st, grid, lo, hi)
}

/// Moves `st` past the samples whose base voxel lies in the box `lo ≤ b < hi` (which must
/// contain the base voxel of sample `st.k` when the ray has samples left), without taking
/// them; exact when every brick the box meets is transparent. Returns the brick the ray
/// needs next, or `None` if it has no samples left.
#[inline]
pub fn skip_box(
    ray: &Ray,
    st: &mut RayState,
    grid: &BrickGrid,
    lo: [i32; 3],
    hi: [i32; 3],
) -> Option<u64> {
    if st.k >= ray.k_end {
        return None;
    }
    st.k = ray.leave_box(st.k, lo, hi);
    (st.k < ray.k_end).then(|| next_owner(ray, st, grid))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every brick's reach, in every octant, against brute force (the largest cube ahead of
    /// the brick, clipped to the grid, whose bricks are all transparent), on random grids;
    /// and the box it gives contains the brick and meets only transparent bricks.
    #[test]
    fn reach_is_the_largest_transparent_cube_ahead() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            state >> 33
        };
        let mut beyond = 0;
        for case in 0..120 {
            let brick = 4 + (next() % 5) as u32;
            let dims: [u64; 3] = std::array::from_fn(|_| 1 + next() % 60);
            let grid = BrickGrid::new(dims, brick, 1).unwrap();
            let n = grid.brick_count();
            let density = next() % 40;
            let transparent: Vec<bool> = (0..n).map(|_| next() % 100 >= density).collect();
            let none: Vec<Option<Brick>> = (0..n).map(|_| None).collect();
            let set = Skipping {
                bricks: &none,
                transparent: &transparent,
            };
            let leap = Leaping::new(&grid, &set);
            for o in 0..8usize {
                let dir: [f32; 3] =
                    std::array::from_fn(|a| if o & (1 << a) != 0 { -0.5 } else { 0.5 });
                for i in 0..n {
                    let c = grid.coord(i);
                    // Brute force: grow the cube ahead while every brick in it is transparent.
                    let cube_ok = |m: u64| {
                        (0..n).all(|j| {
                            let q = grid.coord(j);
                            let inside = (0..3).all(|a| {
                                if o & (1 << a) != 0 {
                                    q[a] <= c[a] && c[a] - q[a] < m
                                } else {
                                    q[a] >= c[a] && q[a] - c[a] < m
                                }
                            });
                            !inside || transparent[j as usize]
                        })
                    };
                    let mut want = 0u64;
                    while want < MAX_REACH as u64 && cube_ok(want + 1) {
                        want += 1;
                    }
                    assert_eq!(
                        leap.reach(i, &dir) as u64,
                        want,
                        "case {case}: octant {o}, brick {i} of {:?}",
                        grid.counts
                    );
                    let Some((lo, hi)) = leap.transparent_box(&grid, i, &dir) else {
                        assert_eq!(want, 0);
                        continue;
                    };
                    if want > 1 {
                        beyond += 1;
                    }
                    let (clo, chi) = core_box(&grid, i);
                    assert!((0..3).all(|a| lo[a] <= clo[a] && chi[a] <= hi[a]));
                    for j in 0..n {
                        let (blo, bhi) = core_box(&grid, j);
                        if (0..3).all(|a| blo[a] < hi[a] && lo[a] < bhi[a]) {
                            assert!(transparent[j as usize], "case {case}: box of {i} meets {j}");
                        }
                    }
                }
            }
        }
        assert!(beyond > 100, "too few runs of transparent bricks: {beyond}");
    }
}
