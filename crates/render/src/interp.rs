//! Interpolation, one voxel type at a time, and the gradient of gradient shading: what every
//! scalar kernel ([`crate::march`], the isosurface and the multi-channel kernels) computes a
//! sample from. Fixed offsets from the base voxel's address (paper §3.1), the fixed-point
//! trilinear interpolation of `fixed_point.rs`, and the exactly-transparent test.

use crate::fixed_point::{tri_fixed, tri_float};
use crate::shading::GradientShading;

/// What the shaded kernel needs per ray: the shading and the ray's unit world direction.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LightCtx {
    pub(crate) shading: GradientShading,
    pub(crate) dir: [f32; 3],
}

impl LightCtx {
    /// Passed to the unshaded kernel, which never reads it.
    pub(crate) const NONE: LightCtx = LightCtx {
        shading: GradientShading {
            ka: 0.0,
            kd: 0.0,
            ks: 0.0,
            shininess: 1.0,
            gradient_scale: [0.0; 3],
            spacing: [0.0; 3],
        },
        dir: [0.0; 3],
    };
}

/// A voxel value as f32, for gradients (exact for the integer types).
pub(crate) trait Voxel: Copy {
    fn f(self) -> f32;
}
impl Voxel for u8 {
    #[inline(always)]
    fn f(self) -> f32 {
        self as f32
    }
}
impl Voxel for u16 {
    #[inline(always)]
    fn f(self) -> f32 {
        self as f32
    }
}
impl Voxel for i16 {
    #[inline(always)]
    fn f(self) -> f32 {
        self as f32
    }
}
impl Voxel for f32 {
    #[inline(always)]
    fn f(self) -> f32 {
        self
    }
}

/// The voxel-space gradient at a sample: at each of the eight corners (order as in
/// [`neighbours`]) the central differences `V[+1] − V[−1]` along x, y and z, in f32, then
/// each component interpolated trilinearly in f32 with weights `w/256` (as f32 voxels are).
///
/// # Safety
/// The base voxel at address `i` has local coordinates in `1..=padded−3` on every axis, so
/// that every address `i + ox + oy·sy + oz·sz` with each offset in `−1..=2` lies in `d`. A
/// halo of at least 2 and a base voxel in the core guarantee this.
#[inline(always)]
pub(crate) unsafe fn gradient<T: Voxel>(
    d: &[T],
    i: usize,
    sy: usize,
    sz: usize,
    w: [i32; 3],
) -> [f32; 3] {
    // SAFETY: every address below is i + ox + oy·sy + oz·sz with each o in −1..=2, in bounds
    // by the caller's guarantee.
    let v = |a: usize| unsafe { d.get_unchecked(a) }.f();
    let mut g = [[0.0f32; 8]; 3];
    #[allow(clippy::needless_range_loop)] // c is a corner's bit pattern, not just an index
    for c in 0..8 {
        let a = i + (c & 1) + ((c >> 1) & 1) * sy + ((c >> 2) & 1) * sz;
        g[0][c] = v(a + 1) - v(a - 1);
        g[1][c] = v(a + sy) - v(a - sy);
        g[2][c] = v(a + sz) - v(a - sz);
    }
    [tri_float(g[0], w), tri_float(g[1], w), tri_float(g[2], w)]
}

/// The eight neighbours of base address `i`, in the order (x,y,z) = 000, 100, 010, 110, 001,
/// 101, 011, 111: fixed offsets from the base.
///
/// # Safety
/// `i + sz + sy + 1 < d.len()`.
#[inline(always)]
pub(crate) unsafe fn neighbours<T: Copy>(d: &[T], i: usize, sy: usize, sz: usize) -> [T; 8] {
    // SAFETY: the caller guarantees the largest offset, i + sz + sy + 1, is in bounds.
    unsafe {
        [
            *d.get_unchecked(i),
            *d.get_unchecked(i + 1),
            *d.get_unchecked(i + sy),
            *d.get_unchecked(i + sy + 1),
            *d.get_unchecked(i + sz),
            *d.get_unchecked(i + sz + 1),
            *d.get_unchecked(i + sz + sy),
            *d.get_unchecked(i + sz + sy + 1),
        ]
    }
}

/// Interpolation for one voxel type: the closed set u8, u16, i16 (fixed point) and f32.
pub(crate) trait Interp {
    type T: Voxel;
    /// Interpolated value at base address `i` with weights `w` (in 1/256), or `None` when the
    /// sample is exactly transparent and need not be classified: for integer voxels when all
    /// eight corners are at most `zero_max` ([`Classifier::zero_max`]); for f32 voxels when
    /// the value is not finite (a corner is NaN or infinite: such samples are transparent,
    /// `docs/rendering.md`).
    ///
    /// # Safety
    /// `i + sz + sy + 1 < d.len()`.
    unsafe fn at(
        d: &[Self::T],
        i: usize,
        sy: usize,
        sz: usize,
        w: [i32; 3],
        zero_max: i32,
    ) -> Option<f32>;
}

macro_rules! interp_int {
    ($name:ident, $t:ty, $shift:expr) => {
        pub(crate) struct $name;
        impl Interp for $name {
            type T = $t;
            #[inline(always)]
            unsafe fn at(
                d: &[$t],
                i: usize,
                sy: usize,
                sz: usize,
                w: [i32; 3],
                zero_max: i32,
            ) -> Option<f32> {
                // SAFETY: forwarded from the caller.
                let n = unsafe { neighbours(d, i, sy, sz) }.map(|v| v as i32);
                let m = n[0]
                    .max(n[1])
                    .max(n[2])
                    .max(n[3])
                    .max(n[4].max(n[5]).max(n[6].max(n[7])));
                if m <= zero_max {
                    return None;
                }
                Some(tri_fixed::<$shift>(n, w) as f32)
            }
        }
    };
}
interp_int!(InterpU8, u8, 8);
interp_int!(InterpU16, u16, 6);
interp_int!(InterpI16, i16, 6);

pub(crate) struct InterpF32;
impl Interp for InterpF32 {
    type T = f32;
    #[inline(always)]
    unsafe fn at(
        d: &[f32],
        i: usize,
        sy: usize,
        sz: usize,
        w: [i32; 3],
        _zero_max: i32,
    ) -> Option<f32> {
        // SAFETY: forwarded from the caller.
        let n = unsafe { neighbours(d, i, sy, sz) };
        // A non-finite corner makes the interpolated value non-finite (IEEE arithmetic never
        // turns ±∞ or NaN back into a finite number here), so this tests every corner.
        let q = tri_float(n, w);
        q.is_finite().then_some(q)
    }
}
