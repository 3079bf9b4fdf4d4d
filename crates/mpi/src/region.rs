//! Regions: boxes of whole bricks, and the exact box of sample positions a region owns.
//!
//! A sample belongs to the brick whose core holds its base voxel `trunc(p·256 + 0.5) >> 8`
//! (`docs/rendering.md` § How the kernel computes this, steps 1–2), evaluated in f32. A region
//! of bricks `[b0, b1)` on an axis therefore owns the samples whose f32 coordinate `p` has
//! `base(p) ∈ [b0·K, b1·K)`. `base` is monotone in `p`, so that set is the closed f32 interval
//! `[threshold(b0·K), prev(threshold(b1·K))]`, where [`threshold`] is the smallest f32 whose
//! base voxel is at least `v`. Rendered as a crop (`Camera::crop`, compared in f32 as the
//! kernel's box test is), neighbouring regions take disjoint sets of samples whose union is
//! every sample of the frame: each sample is taken by exactly one rank, at exactly the
//! position and with exactly the value it has in one process.

use brickcast_store::BrickGrid;

/// A box of bricks `lo ≤ b < hi` per axis (brick coordinates of one level's grid); empty when
/// any axis has `lo ≥ hi`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Region {
    pub lo: [u64; 3],
    pub hi: [u64; 3],
}

impl Region {
    /// Every brick of `grid`.
    pub fn whole(grid: &BrickGrid) -> Region {
        Region {
            lo: [0; 3],
            hi: grid.counts,
        }
    }

    /// A region without bricks.
    pub const EMPTY: Region = Region {
        lo: [0; 3],
        hi: [0; 3],
    };

    pub fn is_empty(&self) -> bool {
        (0..3).any(|a| self.lo[a] >= self.hi[a])
    }

    /// Bricks in the region.
    pub fn brick_count(&self) -> u64 {
        if self.is_empty() {
            return 0;
        }
        (0..3).map(|a| self.hi[a] - self.lo[a]).product()
    }

    /// Whether brick coordinate `c` lies in the region.
    pub fn contains(&self, c: [u64; 3]) -> bool {
        (0..3).all(|a| c[a] >= self.lo[a] && c[a] < self.hi[a])
    }

    /// The closed f32 box of sample positions (the grid's voxel coordinates) whose base voxels
    /// lie in the region's bricks: unbounded (±∞) on the volume's outer faces, where the
    /// view's own sample box bounds it. `None` for an empty region.
    pub fn sample_box(&self, grid: &BrickGrid) -> Option<([f32; 3], [f32; 3])> {
        if self.is_empty() {
            return None;
        }
        let k = grid.brick as u64;
        let mut lo = [f32::NEG_INFINITY; 3];
        let mut hi = [f32::INFINITY; 3];
        for a in 0..3 {
            if self.lo[a] > 0 {
                lo[a] = threshold(self.lo[a] * k);
            }
            if self.hi[a] < grid.counts[a] {
                hi[a] = threshold(self.hi[a] * k).next_down();
            }
        }
        Some((lo, hi))
    }
}

/// The base voxel of a sample at f32 coordinate `p ≥ 0`: `trunc(p·256 + 0.5) >> 8`, the same
/// IEEE operations as `Ray::fixed` (no fused multiply-add; Rust never contracts).
pub fn base_voxel(p: f32) -> i64 {
    let q = p * 256.0f32 + 0.5f32;
    (q as i64) >> 8
}

/// The smallest f32 `p` whose base voxel ([`base_voxel`]) is at least `v` (`v ≥ 1`): the
/// lower face of voxel `v`'s samples. Found from `v − 1/512` and corrected with the exact
/// predicate (it moves by a few ulps at most).
pub fn threshold(v: u64) -> f32 {
    let mut p = (v as f64 - 0.5 / 256.0) as f32;
    let at_least = |p: f32| base_voxel(p) >= v as i64;
    if at_least(p) {
        while at_least(p.next_down()) {
            p = p.next_down();
        }
    } else {
        while !at_least(p) {
            p = p.next_up();
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_is_the_exact_lower_face_of_a_voxel() {
        for v in [
            1u64,
            2,
            8,
            31,
            32,
            64,
            100,
            1000,
            4096,
            65_536,
            1 << 19,
            (1 << 20) - 1,
        ] {
            let t = threshold(v);
            assert!(base_voxel(t) >= v as i64, "v {v}: t {t} is below");
            assert!(
                base_voxel(t.next_down()) < v as i64,
                "v {v}: not the smallest"
            );
            assert!((t as f64 - v as f64).abs() < 0.01, "v {v}: t {t}");
        }
    }

    #[test]
    fn neighbouring_regions_partition_every_f32_position() {
        let grid = BrickGrid::new([100, 40, 33], 16, 1).unwrap();
        let a = Region {
            lo: [0, 0, 0],
            hi: [3, 3, 3],
        };
        let b = Region {
            lo: [3, 0, 0],
            hi: [7, 3, 3],
        };
        let (alo, ahi) = a.sample_box(&grid).unwrap();
        let (blo, bhi) = b.sample_box(&grid).unwrap();
        assert_eq!(ahi[0].next_up(), blo[0]);
        assert_eq!(alo[0], f32::NEG_INFINITY);
        assert_eq!(bhi[0], f32::INFINITY);
        // Every f32 around the boundary: in exactly one box, and in the one whose bricks hold
        // its base voxel.
        let mut p = 47.9f32;
        while p < 48.1 {
            let in_a = p >= alo[0] && p <= ahi[0];
            let in_b = p >= blo[0] && p <= bhi[0];
            assert!(in_a != in_b, "{p}");
            assert_eq!(in_b, base_voxel(p) >= 48, "{p}");
            p = p.next_up();
        }
    }

    #[test]
    fn empty_regions_have_no_samples() {
        let grid = BrickGrid::new([10, 10, 10], 4, 1).unwrap();
        assert!(Region::EMPTY.sample_box(&grid).is_none());
        assert_eq!(Region::EMPTY.brick_count(), 0);
        assert_eq!(Region::whole(&grid).brick_count(), 27);
    }
}
