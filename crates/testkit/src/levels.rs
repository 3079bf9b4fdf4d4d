//! An independent implementation of the level rule of `docs/format.md` § Levels, written from
//! the document (not from the writer, whose code it does not use): one voxel at a time, with
//! 64-bit integer sums and Euclidean division, and for f32 a numpy-style masked sum in block
//! order. The store's tests compare every voxel the writer stored, at every level, with it; the
//! exec crate's float64 reference renderer renders the levels it computes.

use brickcast_store::VoxelType;

/// A volume held as f64 values (exact for every voxel type), x fastest.
#[derive(Clone, Debug)]
pub struct RefVolume {
    pub dims: [u64; 3],
    pub ty: VoxelType,
    pub vals: Vec<f64>,
}

impl RefVolume {
    /// From little-endian voxel bytes.
    pub fn from_le(dims: [u64; 3], ty: VoxelType, le: &[u8]) -> RefVolume {
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let vals = (0..n).map(|i| ty.value_at(le, i)).collect();
        RefVolume { dims, ty, vals }
    }

    /// The voxel at `v`, coordinates clamped into the volume (edge replication).
    pub fn at(&self, v: [i64; 3]) -> f64 {
        let c = |x: i64, n: u64| x.clamp(0, n as i64 - 1) as u64;
        let [nx, ny, nz] = self.dims;
        self.vals[((c(v[2], nz) * ny + c(v[1], ny)) * nx + c(v[0], nx)) as usize]
    }

    /// The next coarser level.
    pub fn coarser(&self) -> RefVolume {
        let d = self.dims.map(|n| n.div_ceil(2));
        let members = |i: u64, n: u64| [2 * i, (2 * i + 1).min(n - 1)];
        let mut vals = Vec::with_capacity((d[0] * d[1] * d[2]) as usize);
        for k in 0..d[2] {
            for j in 0..d[1] {
                for i in 0..d[0] {
                    // Block order: z, then y, then x, lower index first.
                    let mut block = Vec::with_capacity(8);
                    for z in members(k, self.dims[2]) {
                        for y in members(j, self.dims[1]) {
                            for x in members(i, self.dims[0]) {
                                block.push(self.at([x as i64, y as i64, z as i64]));
                            }
                        }
                    }
                    vals.push(mean(self.ty, &block));
                }
            }
        }
        RefVolume {
            dims: d,
            ty: self.ty,
            vals,
        }
    }
}

/// The mean of one block of 8 as the rule defines it.
fn mean(ty: VoxelType, block: &[f64]) -> f64 {
    assert_eq!(block.len(), 8);
    if ty == VoxelType::F32 {
        // numpy: s = sum of where(isfinite(c), c, 0.0) in float64, n = count of finite.
        let mut s = 0.0f64;
        let mut n = 0.0f64;
        for &c in block {
            let f = c.is_finite();
            s += if f { c } else { 0.0 };
            n += f as u8 as f64;
        }
        if n == 0.0 {
            f32::NAN as f64
        } else {
            (s / n) as f32 as f64
        }
    } else {
        let s: i64 = block.iter().map(|&v| v as i64).sum();
        (s + 4).div_euclid(8) as f64
    }
}

/// Level 0 and `coarser` levels below it.
pub fn levels_of(level0: RefVolume, coarser: usize) -> Vec<RefVolume> {
    let mut out = vec![level0];
    for _ in 0..coarser {
        let next = out.last().unwrap().coarser();
        out.push(next);
    }
    out
}

/// Whether two stored voxel values are the same, bit for bit as voxels of `ty` (any NaN is
/// compared by its f32 bits).
pub fn same_voxel(ty: VoxelType, a: f64, b: f64) -> bool {
    if ty == VoxelType::F32 {
        (a as f32).to_bits() == (b as f32).to_bits()
    } else {
        a == b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_by_hand() {
        // 5×1×1 u8: blocks {0,1}, {2,3}, {4,4}; each member counted 4 times (y and z of 1).
        let v = RefVolume {
            dims: [5, 1, 1],
            ty: VoxelType::U8,
            vals: vec![0.0, 3.0, 10.0, 11.0, 255.0],
        };
        let l = levels_of(v, 2);
        assert_eq!(l[1].dims, [3, 1, 1]);
        // (0+3)·4 = 12 → (12+4)/8 = 2; (10+11)·4 = 84 → 11; 255·8 → 255.
        assert_eq!(l[1].vals, [2.0, 11.0, 255.0]);
        // (2+11)·4 = 52 → 7; 255·8 → 255.
        assert_eq!((l[2].dims, &l[2].vals[..]), ([2, 1, 1], &[7.0, 255.0][..]));
        // i16: floor((Σ + 4)/8), a floor also below zero: (−24 + 4)/8 = −2.5 → −3.
        let v = RefVolume {
            dims: [2, 2, 2],
            ty: VoxelType::I16,
            vals: vec![-3.0; 8],
        };
        assert_eq!(v.coarser().vals, [-3.0]);
        let mut vals = vec![0.0; 8];
        vals[0] = -5.0;
        let v = RefVolume {
            dims: [2, 2, 2],
            ty: VoxelType::I16,
            vals,
        };
        // (−5 + 4) / 8 = −0.125 → floor −1.
        assert_eq!(v.coarser().vals, [-1.0]);
        // f32: the mean of the finite members; NaN when none is.
        let v = RefVolume {
            dims: [2, 1, 1],
            ty: VoxelType::F32,
            vals: vec![f64::NAN, 1.5],
        };
        assert_eq!(v.coarser().vals, [1.5]);
        let v = RefVolume {
            dims: [2, 1, 1],
            ty: VoxelType::F32,
            vals: vec![f64::NAN, f64::INFINITY],
        };
        assert!(v.coarser().vals[0].is_nan());
    }
}
