//! Multiresolution levels (format version 2): the rule that makes level l from level l−1, the
//! 64-byte level-table entry, and which levels a writer adds (`docs/format.md` § Levels).
//!
//! Level 0 is the volume. Level l ≥ 1 has `ceil(n/2)` voxels per axis of level l−1 (an axis of
//! 1 stays 1); its voxel `i` is the mean of the 2×2×2 block `{2i, min(2i+1, n−1)}` per axis of
//! level l−1 (edge replication: 8 members, the last voxel counted twice at an odd edge). The
//! mean of integer voxels is `floor((Σ + 4) / 8)`; of f32 voxels, the mean of the block's
//! finite voxels in f64 rounded to f32 (NaN when none is finite).

use std::fmt;
use std::str::FromStr;

use crate::error::GeometryError;
use crate::grid::{BrickGrid, MAX_DIM};

/// Size of one level-table entry in bytes.
pub const LEVEL_ENTRY_BYTES: usize = 64;
/// Most levels a store may have: level 0 and one coarser level per halving of the largest
/// axis ([`MAX_DIM`] = 2²⁰ voxels halve 20 times to 1).
pub const MAX_LEVELS: u32 = MAX_DIM.trailing_zeros() + 1;

/// Which coarser levels a writer adds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Levels {
    /// Coarser levels until one fits in a single brick (every dimension ≤ K); a volume that
    /// already fits gets none.
    #[default]
    Auto,
    /// Exactly this many coarser levels (0: level 0 only). More than the volume has (past a
    /// 1×1×1 level) is refused.
    Count(u32),
}

impl Levels {
    /// The number of coarser levels for a volume of `dims` cut into bricks of `brick` voxels.
    pub fn resolve(self, dims: [u64; 3], brick: u32) -> Result<u32, GeometryError> {
        let max = max_coarser_levels(dims);
        match self {
            Levels::Auto => {
                let mut d = dims;
                let mut n = 0;
                while d.iter().any(|&v| v > brick as u64) {
                    d = coarser(d);
                    n += 1;
                }
                Ok(n)
            }
            Levels::Count(n) if n <= max => Ok(n),
            Levels::Count(n) => Err(GeometryError::Levels {
                requested: n,
                dims,
                max,
            }),
        }
    }
}

impl fmt::Display for Levels {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Levels::Auto => f.write_str("auto"),
            Levels::Count(n) => write!(f, "{n}"),
        }
    }
}

impl FromStr for Levels {
    type Err = String;
    /// `auto` or a whole number of coarser levels.
    fn from_str(s: &str) -> Result<Levels, String> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("auto") {
            return Ok(Levels::Auto);
        }
        t.parse::<u32>().map(Levels::Count).map_err(|_| {
            "expected `auto` or a whole number of coarser levels (0: none)".to_string()
        })
    }
}

/// The dimensions of the level below: `ceil(n/2)` per axis (an axis of 1 stays 1).
pub fn coarser(dims: [u64; 3]) -> [u64; 3] {
    dims.map(|n| n.div_ceil(2))
}

/// The dimensions of level `level` of a volume of `dims`.
pub fn level_dims(dims: [u64; 3], level: u32) -> [u64; 3] {
    (0..level).fold(dims, |d, _| coarser(d))
}

/// How many coarser levels a volume of `dims` can have: halvings until it is 1×1×1.
pub fn max_coarser_levels(dims: [u64; 3]) -> u32 {
    let mut d = dims;
    let mut n = 0;
    while d.iter().any(|&v| v > 1) {
        d = coarser(d);
        n += 1;
    }
    n
}

/// Spacing of level `level`: `2^level · s₀` (exact, unless it overflows to infinity).
pub fn level_spacing(spacing: [f64; 3], level: u32) -> [f64; 3] {
    let f = (1u64 << level) as f64;
    spacing.map(|s| s * f)
}

/// World position of level `level`'s voxel 0 per axis: `(2^level − 1)/2 · s₀`, the mean of the
/// positions of the level-0 voxels it averages (0 for level 0).
pub fn level_offset(spacing: [f64; 3], level: u32) -> [f64; 3] {
    let f = ((1u64 << level) - 1) as f64 / 2.0;
    spacing.map(|s| f * s)
}

/// One entry of the level table as stored (64 bytes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelEntry {
    /// Voxels per axis.
    pub dims: [u64; 3],
    /// Voxel spacing, `2^l · s₀`.
    pub spacing: [f64; 3],
    /// Index of the level's first entry in the brick index.
    pub first_brick: u64,
    /// Number of the level's bricks.
    pub brick_count: u64,
}

fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"))
}

impl LevelEntry {
    pub fn encode(&self, out: &mut [u8]) {
        for a in 0..3 {
            out[8 * a..8 * a + 8].copy_from_slice(&self.dims[a].to_le_bytes());
            out[24 + 8 * a..32 + 8 * a].copy_from_slice(&self.spacing[a].to_le_bytes());
        }
        out[48..56].copy_from_slice(&self.first_brick.to_le_bytes());
        out[56..64].copy_from_slice(&self.brick_count.to_le_bytes());
    }

    pub fn decode(b: &[u8]) -> LevelEntry {
        LevelEntry {
            dims: [u64_at(b, 0), u64_at(b, 8), u64_at(b, 16)],
            spacing: [0, 1, 2].map(|a| {
                f64::from_le_bytes(b[24 + 8 * a..32 + 8 * a].try_into().expect("8 bytes"))
            }),
            first_brick: u64_at(b, 48),
            brick_count: u64_at(b, 56),
        }
    }
}

/// What the level table of a store with these header fields must hold, entry by entry, with
/// each level's brick grid.
pub fn level_table(
    dims: [u64; 3],
    spacing: [f64; 3],
    brick: u32,
    halo: u32,
    level_count: u32,
) -> Result<Vec<(LevelEntry, BrickGrid)>, GeometryError> {
    let mut out = Vec::with_capacity(level_count as usize);
    let mut d = dims;
    let mut first = 0u64;
    for l in 0..level_count {
        if l > 0 {
            d = coarser(d);
        }
        let grid = BrickGrid::new(d, brick, halo)?;
        let s = level_spacing(spacing, l);
        if s.iter().any(|v| !v.is_finite()) {
            return Err(GeometryError::LevelSpacing { level: l, spacing });
        }
        let count = grid.brick_count();
        out.push((
            LevelEntry {
                dims: d,
                spacing: s,
                first_brick: first,
                brick_count: count,
            },
            grid,
        ));
        first = first
            .checked_add(count)
            .ok_or(GeometryError::Overflow(d[0], d[1], d[2]))?;
    }
    Ok(out)
}

/// One level of an open store.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelInfo {
    /// 0 for the volume, l for the l-th coarser level.
    pub level: u32,
    /// Voxels per axis.
    pub dims: [u64; 3],
    /// Voxel spacing, `2^level · s₀`.
    pub spacing: [f64; 3],
    /// World position of the level's voxel 0, `(2^level − 1)/2 · s₀` per axis: voxel `i` sits
    /// at `offset + i·spacing`.
    pub offset: [f64; 3],
    /// The level's brick grid (same K and halo as level 0).
    pub grid: BrickGrid,
    /// Index of the level's first brick in the file's index.
    pub first_brick: u64,
    /// Number of the level's bricks.
    pub brick_count: u64,
    /// Stored bytes of the level's bricks.
    pub bytes: u64,
}

/// Voxel types as the level rule reads and writes them: little-endian bytes in, the block's
/// mean out.
pub(crate) mod rule {
    use crate::voxel::VoxelType;

    /// Writes into `out` (the coarser slice, `ceil(nx/2)·ceil(ny/2)` voxels) the means of the
    /// blocks whose two fine z-slices are `a` and `b` (the same slice at an odd upper edge),
    /// each `nx·ny` little-endian voxels of `ty`. `scratch` is reused between calls.
    pub fn downsample(
        ty: VoxelType,
        nx: usize,
        ny: usize,
        a: &[u8],
        b: &[u8],
        out: &mut [u8],
        scratch: &mut Vec<i32>,
    ) {
        match ty {
            VoxelType::U8 => ints(
                nx,
                ny,
                a,
                b,
                out,
                scratch,
                1,
                |c| c[0] as i32,
                |v, o| o[0] = v as u8,
            ),
            VoxelType::U16 => ints(
                nx,
                ny,
                a,
                b,
                out,
                scratch,
                2,
                |c| u16::from_le_bytes([c[0], c[1]]) as i32,
                |v, o| o.copy_from_slice(&(v as u16).to_le_bytes()),
            ),
            VoxelType::I16 => ints(
                nx,
                ny,
                a,
                b,
                out,
                scratch,
                2,
                |c| i16::from_le_bytes([c[0], c[1]]) as i32,
                |v, o| o.copy_from_slice(&(v as i16).to_le_bytes()),
            ),
            VoxelType::F32 => floats(nx, ny, a, b, out),
        }
    }

    /// Integer voxels: per coarse row, the sums of the four fine rows per x (`scratch`), then
    /// of pairs of x, then `floor((Σ + 4) / 8)` (an arithmetic shift). Sums of 8 voxels of at
    /// most 16 bits fit an `i32`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn ints(
        nx: usize,
        ny: usize,
        a: &[u8],
        b: &[u8],
        out: &mut [u8],
        scratch: &mut Vec<i32>,
        vs: usize,
        dec: impl Fn(&[u8]) -> i32 + Copy,
        enc: impl Fn(i32, &mut [u8]) + Copy,
    ) {
        let cx = nx.div_ceil(2);
        let cy = ny.div_ceil(2);
        let row = nx * vs;
        scratch.resize(nx, 0);
        for j in 0..cy {
            let (y0, y1) = (2 * j, (2 * j + 1).min(ny - 1));
            let rows = [
                &a[y0 * row..(y0 + 1) * row],
                &a[y1 * row..(y1 + 1) * row],
                &b[y0 * row..(y0 + 1) * row],
                &b[y1 * row..(y1 + 1) * row],
            ];
            for ((((s, p), q), r), t) in scratch
                .iter_mut()
                .zip(rows[0].chunks_exact(vs))
                .zip(rows[1].chunks_exact(vs))
                .zip(rows[2].chunks_exact(vs))
                .zip(rows[3].chunks_exact(vs))
            {
                *s = dec(p) + dec(q) + dec(r) + dec(t);
            }
            let dst = &mut out[j * cx * vs..(j + 1) * cx * vs];
            for (pair, o) in scratch.chunks_exact(2).zip(dst.chunks_exact_mut(vs)) {
                enc((pair[0] + pair[1] + 4) >> 3, o);
            }
            if nx % 2 == 1 {
                let last = scratch[nx - 1];
                enc((2 * last + 4) >> 3, &mut dst[(cx - 1) * vs..]);
            }
        }
    }

    /// f32 voxels: the finite members of each block summed in f64 in block order (z, then y,
    /// then x, the lower index first), divided by their count and rounded to f32; NaN when
    /// none is finite.
    fn floats(nx: usize, ny: usize, a: &[u8], b: &[u8], out: &mut [u8]) {
        let cx = nx.div_ceil(2);
        let cy = ny.div_ceil(2);
        let at = |s: &[u8], x: usize, y: usize| {
            let i = 4 * (y * nx + x);
            f32::from_le_bytes([s[i], s[i + 1], s[i + 2], s[i + 3]])
        };
        for j in 0..cy {
            let (y0, y1) = (2 * j, (2 * j + 1).min(ny - 1));
            for i in 0..cx {
                let (x0, x1) = (2 * i, (2 * i + 1).min(nx - 1));
                let mut sum = 0.0f64;
                let mut n = 0u32;
                for s in [a, b] {
                    for y in [y0, y1] {
                        for x in [x0, x1] {
                            let v = at(s, x, y);
                            if v.is_finite() {
                                sum += v as f64;
                                n += 1;
                            }
                        }
                    }
                }
                let m = if n == 0 {
                    f32::NAN
                } else {
                    (sum / n as f64) as f32
                };
                let o = 4 * (j * cx + i);
                out[o..o + 4].copy_from_slice(&m.to_le_bytes());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_stops_at_one_brick_and_counts_are_bounded() {
        assert_eq!(Levels::Auto.resolve([32, 32, 32], 32), Ok(0));
        assert_eq!(Levels::Auto.resolve([33, 1, 1], 32), Ok(1));
        assert_eq!(Levels::Auto.resolve([256, 256, 113], 32), Ok(3));
        assert_eq!(max_coarser_levels([256, 256, 113]), 8);
        assert_eq!(max_coarser_levels([1, 1, 1]), 0);
        assert_eq!(max_coarser_levels([1 << 20, 1, 1]), MAX_LEVELS - 1);
        assert_eq!(Levels::Count(8).resolve([256, 256, 113], 32), Ok(8));
        assert!(matches!(
            Levels::Count(9).resolve([256, 256, 113], 32),
            Err(GeometryError::Levels {
                requested: 9,
                max: 8,
                ..
            })
        ));
        assert_eq!(level_dims([5, 1, 8], 1), [3, 1, 4]);
        assert_eq!(level_dims([5, 1, 8], 3), [1, 1, 1]);
        assert_eq!("auto".parse(), Ok(Levels::Auto));
        assert_eq!(" 3".parse(), Ok(Levels::Count(3)));
        assert!("-1".parse::<Levels>().is_err());
    }

    #[test]
    fn offsets_are_the_mean_positions() {
        assert_eq!(level_offset([2.0, 1.0, 0.5], 0), [0.0; 3]);
        assert_eq!(level_offset([2.0, 1.0, 0.5], 1), [1.0, 0.5, 0.25]);
        // Level 2 voxel 0 averages level-0 voxels 0..4: mean position 1.5·s₀.
        assert_eq!(level_offset([2.0, 1.0, 0.5], 2), [3.0, 1.5, 0.75]);
        assert_eq!(level_spacing([2.0, 1.0, 0.5], 3), [16.0, 8.0, 4.0]);
    }

    #[test]
    fn level_entry_round_trips() {
        let e = LevelEntry {
            dims: [1, 2, 3],
            spacing: [0.5, 1.5, -2.0],
            first_brick: 7,
            brick_count: u64::MAX,
        };
        let mut b = [0u8; LEVEL_ENTRY_BYTES];
        e.encode(&mut b);
        assert_eq!(LevelEntry::decode(&b), e);
    }
}
