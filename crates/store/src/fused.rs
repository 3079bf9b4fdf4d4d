//! Fused bricks: a level's bricks copied into larger ones (`f³` bricks each), for frames
//! rendered from memory, where a ray's segments through larger bricks are fewer and longer.
//!
//! **Exact.** A fused brick holds, at every position of its padded box, the voxel the volume
//! has there, edge-replicated outside it — what every brick's halo holds (`grid.rs`): it is
//! copied from the brick that owns the position clamped into the volume, whose padded box
//! contains the position because the fused halo is the store's. So a sample reads the same
//! eight voxels whichever brick holds its base voxel, and images do not depend on the brick
//! size (`docs/rendering.md` § Bricks).
//!
//! **Cost.** One copy of every voxel, row run by row run; the fused level's voxels are the
//! level's less the halos between the bricks fused (a 256³ u8 level: 23.0 MB in 32³ bricks,
//! 19.8 MB in 128³).

use std::sync::Arc;

use crate::brick::{Brick, BrickData};
use crate::error::GeometryError;
use crate::grid::{BrickGrid, MAX_BRICK};
use crate::voxels::Voxels;

/// A level's bricks fused `factor³` to one: the fused grid and its bricks.
#[derive(Debug)]
pub struct FusedBricks {
    /// The grid of the fused bricks: the level's dims and halo, bricks of `factor·K`.
    pub grid: BrickGrid,
    /// Bricks fused per axis.
    pub factor: u32,
    /// The fused bricks, by fused index.
    pub bricks: Vec<Option<Arc<Brick>>>,
    /// Voxel bytes of the fused bricks.
    pub bytes: u64,
}

/// The grid of `grid`'s bricks fused `factor` per axis, or why not (a fused brick larger than
/// [`MAX_BRICK`]).
pub fn fused_grid(grid: &BrickGrid, factor: u32) -> Result<BrickGrid, GeometryError> {
    let k = grid.brick.saturating_mul(factor.max(1));
    if k > MAX_BRICK {
        return Err(GeometryError::BrickSize(k));
    }
    BrickGrid::new(grid.dims, k, grid.halo)
}

/// The level's bricks indices that fused brick `j` of `fused` covers.
pub fn constituents(grid: &BrickGrid, fused: &BrickGrid, j: u64) -> impl Iterator<Item = u64> {
    let f = (fused.brick / grid.brick) as u64;
    let c = fused.coord(j);
    let (lo, hi): (Vec<u64>, Vec<u64>) = (0..3)
        .map(|a| (c[a] * f, ((c[a] + 1) * f).min(grid.counts[a])))
        .unzip();
    let grid = grid.clone();
    (lo[2]..hi[2]).flat_map(move |z| {
        let (lo, hi, grid) = (lo.clone(), hi.clone(), grid.clone());
        (lo[1]..hi[1]).flat_map(move |y| {
            let grid = grid.clone();
            (lo[0]..hi[0]).map(move |x| grid.index([x, y, z]))
        })
    })
}

/// Fuses every brick of a level (`bricks`, by index of `grid`, all present) `factor³` to one.
/// `None` when a brick is missing, a fused brick would be too large, or the bricks' planes
/// or voxel types disagree.
pub fn fuse_bricks(
    grid: &BrickGrid,
    bricks: &[Option<Arc<Brick>>],
    factor: u32,
) -> Option<FusedBricks> {
    if factor < 2 || bricks.len() as u64 != grid.brick_count() {
        return None;
    }
    let all: Vec<&Brick> = bricks.iter().map(|b| b.as_deref()).collect::<Option<_>>()?;
    let first = all.first()?;
    let (ty, planes) = (first.data().voxel_type(), first.channels());
    if all
        .iter()
        .any(|b| b.data().voxel_type() != ty || b.channels() != planes)
    {
        return None;
    }
    let fgrid = fused_grid(grid, factor).ok()?;
    let mut out = Vec::with_capacity(fgrid.brick_count() as usize);
    let mut bytes = 0u64;
    for j in 0..fgrid.brick_count() {
        let b = fuse_one(grid, &all, &fgrid, j, planes)?;
        bytes += b.data().bytes() as u64;
        out.push(Some(Arc::new(b)));
    }
    Some(FusedBricks {
        grid: fgrid,
        factor,
        bricks: out,
        bytes,
    })
}

/// Fused brick `j` of `fgrid` from the level's bricks `all`.
fn fuse_one(
    grid: &BrickGrid,
    all: &[&Brick],
    fgrid: &BrickGrid,
    j: u64,
    planes: u32,
) -> Option<Brick> {
    let bb = fgrid.brick_box(j);
    let h = grid.halo as i64;
    let k = grid.brick as i64;
    let dims = grid.dims.map(|d| d as i64);
    let [px, py, pz] = bb.padded.map(|p| p as usize);
    let n = px * py * pz;
    // The volume position of the fused padded box's first voxel.
    let o = bb.core_origin.map(|c| c as i64 - h);
    // The level brick that owns a volume coordinate on an axis, clamped into the volume.
    let owner = |a: usize, v: i64| (v.clamp(0, dims[a] - 1) / k) as u64;
    // Row runs along x: [x0, x1) of the fused row, each from one level brick's column.
    let mut runs = Vec::new();
    let mut x = 0usize;
    while x < px {
        let bx = owner(0, o[0] + x as i64);
        let mut e = x + 1;
        while e < px && owner(0, o[0] + e as i64) == bx {
            e += 1;
        }
        runs.push((x, e, bx));
        x = e;
    }
    let min = all.iter().map(|b| b.min()).fold(f64::INFINITY, f64::min);
    macro_rules! copy {
        ($variant:ident, $first:expr) => {{
            let mut v = vec![$first; n * planes as usize];
            for c in 0..planes as usize {
                for z in 0..pz {
                    let vz = o[2] + z as i64;
                    let bz = owner(2, vz);
                    for y in 0..py {
                        let vy = o[1] + y as i64;
                        let by = owner(1, vy);
                        let row = c * n + (z * py + y) * px;
                        for &(x0, x1, bx) in &runs {
                            let src = all[grid.index([bx, by, bz]) as usize];
                            let BrickData::$variant(sv) = src.data() else {
                                return None;
                            };
                            let sb = src.bbox();
                            // The position in the source's padded box: within it, because the
                            // source owns the clamped position and the halos are equal.
                            let l =
                                |a: usize, v: i64| (v - (sb.core_origin[a] as i64 - h)) as usize;
                            let (sx, sy, sz) = (l(0, o[0] + x0 as i64), l(1, vy), l(2, vz));
                            let [spx, spy, _] = sb.padded.map(|p| p as usize);
                            let s = c * src.plane_len() + (sz * spy + sy) * spx + sx;
                            v[row + x0..row + x1].copy_from_slice(&sv[s..s + (x1 - x0)]);
                        }
                    }
                }
            }
            BrickData::$variant(Voxels::from(v))
        }};
    }
    let data = match all[0].data() {
        BrickData::U8(_) => copy!(U8, 0u8),
        BrickData::U16(_) => copy!(U16, 0u16),
        BrickData::I16(_) => copy!(I16, 0i16),
        BrickData::F32(_) => copy!(F32, 0f32),
    };
    let b = Brick::with_planes(j, bb, grid.halo, planes, data).ok()?;
    Some(if min.is_finite() { b.with_min(min) } else { b })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{store_in_memory, Phantom, VoxelType, WriteOptions};

    /// Every fused voxel, halo included, is the volume's voxel at that position clamped into
    /// the volume (read from the core of the brick that owns it).
    #[test]
    fn fused_bricks_hold_the_level_voxels_halo_included() {
        for (ty, dims, brick, halo, factor) in [
            (VoxelType::U8, [37, 20, 29], 8, 1, 2),
            (VoxelType::U16, [17, 33, 9], 4, 2, 3),
            (VoxelType::I16, [16, 16, 16], 8, 1, 2),
            (VoxelType::F32, [10, 21, 12], 4, 1, 4),
        ] {
            let store = store_in_memory(
                "p".as_ref(),
                &mut Phantom::new(dims, ty, 3),
                WriteOptions {
                    brick,
                    halo,
                    ..WriteOptions::default()
                },
            )
            .unwrap();
            let grid = store.grid().clone();
            let bricks: Vec<Option<Arc<Brick>>> = (0..grid.brick_count())
                .map(|i| Some(Arc::new(store.read_brick(i).unwrap())))
                .collect();
            let fused = fuse_bricks(&grid, &bricks, factor).unwrap();
            assert_eq!(fused.grid.brick, brick * factor);
            let h = halo as i64;
            let mut checked = 0;
            for f in fused.bricks.iter().flatten() {
                let bb = f.bbox();
                // Every constituent is inside the fused core.
                for i in constituents(&grid, &fused.grid, f.index()) {
                    let c = grid.brick_box(i);
                    assert!((0..3).all(|a| c.core_origin[a] >= bb.core_origin[a]
                        && c.core_origin[a] + c.core[a] <= bb.core_origin[a] + bb.core[a]));
                }
                let p = bb.padded.map(|p| p as i64);
                for z in 0..p[2] {
                    for y in 0..p[1] {
                        for x in 0..p[0] {
                            let pos = [
                                bb.core_origin[0] as i64 - h + x,
                                bb.core_origin[1] as i64 - h + y,
                                bb.core_origin[2] as i64 - h + z,
                            ];
                            let clamped: [u64; 3] =
                                std::array::from_fn(|a| pos[a].clamp(0, dims[a] as i64 - 1) as u64);
                            let owner = &bricks[grid.index(grid.owner(clamped)) as usize]
                                .as_ref()
                                .unwrap();
                            // The volume's voxel there, edge-replicated: the owner's core.
                            let want = owner.voxel(clamped.map(|c| c as i64)).unwrap();
                            let at = ((z * p[1] + y) * p[0] + x) as usize;
                            assert_eq!(
                                f.data().get(at).to_bits(),
                                want.to_bits(),
                                "{ty:?} fused brick {} at {pos:?}",
                                f.index()
                            );
                            checked += 1;
                        }
                    }
                }
            }
            assert!(checked as u64 >= dims.iter().product::<u64>());
        }
    }

    #[test]
    fn refuses_missing_bricks_and_too_large_fusions() {
        let grid = BrickGrid::new([16, 16, 16], 8, 1).unwrap();
        assert!(fuse_bricks(&grid, &vec![None; 8], 2).is_none());
        assert!(fused_grid(&BrickGrid::new([512, 8, 8], 128, 1).unwrap(), 4).is_err());
    }
}
