//! The ray-casting kernel: advances one ray through one resident brick.
//!
//! Per sample: fixed-point position (see [`crate::ray`]), a bounds check against the brick's
//! core (the ray leaves the brick when its base voxel does), fixed-point trilinear
//! interpolation whose eight neighbour addresses are fixed offsets from the base address
//! (`+1`, `+sy`, `+sz`, …; paper §3.1), then the shader. Everything is monomorphised on voxel
//! type and shading case, so the inner loop has no dispatch.
//!
//! The kernel never does I/O and never looks outside the brick it is given: the halo makes
//! every sample whose base voxel lies in the core interpolable from this brick alone.

use brickcast_store::{Brick, BrickData, VoxelType};

use crate::ray::{Ray, RayState, POS_BITS};
use crate::shader::{Composite, LinearGreyOp, MipOp, Shade, Shader, TableGreyOp, TableRgbOp};

/// Fractional bits of interpolated values: voxel value v is held as `v << value_shift`.
/// 8 for u8; 6 for 16-bit types (so differences times weights stay below 2³¹); 0 for f32
/// (interpolated in float).
pub const fn value_shift(ty: VoxelType) -> u32 {
    match ty {
        VoxelType::U8 => 8,
        VoxelType::U16 | VoxelType::I16 => 6,
        VoxelType::F32 => 0,
    }
}

/// Why [`march`] returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// The ray has no samples left (it left the volume or became opaque).
    Finished,
    /// The next sample's base voxel lies outside this brick: the voxel it needs.
    Leave([i32; 3]),
}

/// Brick geometry in the kernel's terms.
#[derive(Clone, Copy, Debug)]
struct Geo {
    lo: [i32; 3],
    core: [u32; 3],
    /// Address of the first core voxel: `halo·(1 + sy + sz)`.
    base: usize,
    sy: usize,
    sz: usize,
    len: usize,
}

impl Geo {
    fn of(b: &Brick) -> Geo {
        let sy = b.bbox.padded[0] as usize;
        let sz = (b.bbox.padded[0] * b.bbox.padded[1]) as usize;
        Geo {
            lo: b.bbox.core_origin.map(|v| v as i32),
            core: b.bbox.core.map(|v| v as u32),
            base: b.halo as usize * (1 + sy + sz),
            sy,
            sz,
            len: b.bbox.voxel_count() as usize,
        }
    }
}

/// Advances `st` along `ray` through brick `b` for as long as its samples' base voxels lie in
/// the brick's core.
pub fn march(ray: &Ray, st: &mut RayState, b: &Brick, shader: &Shader) -> Exit {
    let g = Geo::of(b);
    macro_rules! by_shade {
        ($data:expr, $interp:ident) => {
            match &shader.shade {
                Shade::LinearGrey => run::<$interp, _>(ray, st, $data, &g, shader, &LinearGreyOp),
                Shade::TableGrey(l) => {
                    run::<$interp, _>(ray, st, $data, &g, shader, &TableGreyOp(l))
                }
                Shade::TableRgb(l) => run::<$interp, _>(ray, st, $data, &g, shader, &TableRgbOp(l)),
                Shade::Mip => run::<$interp, _>(ray, st, $data, &g, shader, &MipOp),
            }
        };
    }
    match &b.data {
        BrickData::U8(d) => by_shade!(d, InterpU8),
        BrickData::U16(d) => by_shade!(d, InterpU16),
        BrickData::I16(d) => by_shade!(d, InterpI16),
        BrickData::F32(d) => by_shade!(d, InterpF32),
    }
}

#[inline(always)]
fn lerp(a: i32, b: i32, w: i32) -> i32 {
    a + (((b - a) * w) >> POS_BITS)
}

/// `lerp(a << F, b << F, w)` computed without shifting the inputs first: since
/// `((b−a)·w << F) >> 8 = ((b−a)·w) >> (8−F)` exactly, this is bit-identical and cheaper.
#[inline(always)]
fn lerp_shifted<const F: u32>(a: i32, b: i32, w: i32) -> i32 {
    (a << F) + (((b - a) * w) >> (POS_BITS - F))
}

/// Trilinear interpolation of raw voxel values `v` in fixed point: the result is the value
/// times `2^F`.
#[inline(always)]
fn tri_fixed<const F: u32>(v: [i32; 8], w: [i32; 3]) -> i32 {
    let c00 = lerp_shifted::<F>(v[0], v[1], w[0]);
    let c10 = lerp_shifted::<F>(v[2], v[3], w[0]);
    let c01 = lerp_shifted::<F>(v[4], v[5], w[0]);
    let c11 = lerp_shifted::<F>(v[6], v[7], w[0]);
    let c0 = lerp(c00, c10, w[1]);
    let c1 = lerp(c01, c11, w[1]);
    lerp(c0, c1, w[2])
}

/// The eight neighbours of base address `i`, in the order (x,y,z) = 000, 100, 010, 110, 001,
/// 101, 011, 111: fixed offsets from the base.
///
/// # Safety
/// `i + sz + sy + 1 < d.len()`.
#[inline(always)]
unsafe fn neighbours<T: Copy>(d: &[T], i: usize, sy: usize, sz: usize) -> [T; 8] {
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
trait Interp {
    type T: Copy;
    /// Interpolated value at base address `i` with weights `w` (in 1/256).
    ///
    /// # Safety
    /// `i + sz + sy + 1 < d.len()`.
    unsafe fn at(d: &[Self::T], i: usize, sy: usize, sz: usize, w: [i32; 3]) -> f32;
}

macro_rules! interp_int {
    ($name:ident, $t:ty, $shift:expr) => {
        struct $name;
        impl Interp for $name {
            type T = $t;
            #[inline(always)]
            unsafe fn at(d: &[$t], i: usize, sy: usize, sz: usize, w: [i32; 3]) -> f32 {
                // SAFETY: forwarded from the caller.
                let n = unsafe { neighbours(d, i, sy, sz) };
                tri_fixed::<$shift>(n.map(|v| v as i32), w) as f32
            }
        }
    };
}
interp_int!(InterpU8, u8, 8);
interp_int!(InterpU16, u16, 6);
interp_int!(InterpI16, i16, 6);

struct InterpF32;
impl Interp for InterpF32 {
    type T = f32;
    #[inline(always)]
    unsafe fn at(d: &[f32], i: usize, sy: usize, sz: usize, w: [i32; 3]) -> f32 {
        // SAFETY: forwarded from the caller.
        let n = unsafe { neighbours(d, i, sy, sz) };
        let inv = 1.0 / (1 << POS_BITS) as f32;
        let (wx, wy, wz) = (w[0] as f32 * inv, w[1] as f32 * inv, w[2] as f32 * inv);
        let l = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let c0 = l(l(n[0], n[1], wx), l(n[2], n[3], wx), wy);
        let c1 = l(l(n[4], n[5], wx), l(n[6], n[7], wx), wy);
        l(c0, c1, wz)
    }
}

#[inline(always)]
fn run<I: Interp, C: Composite>(
    ray: &Ray,
    st: &mut RayState,
    data: &[I::T],
    g: &Geo,
    shader: &Shader,
    op: &C,
) -> Exit {
    // The addressing below stays inside the padded box only if the data fills it.
    assert!(
        data.len() >= g.len,
        "brick data shorter than its padded box"
    );
    const MASK: i32 = (1 << POS_BITS) - 1;
    let (scale, bias) = (shader.scale, shader.bias);
    let mut local = *st;
    let mut k = local.k;
    let mut exit = Exit::Finished;
    while k < ray.k_end {
        let p = ray.fixed(k);
        let b = [p[0] >> POS_BITS, p[1] >> POS_BITS, p[2] >> POS_BITS];
        // Core-relative coordinates; one unsigned compare per axis tests lo ≤ b < hi.
        let r = [
            b[0].wrapping_sub(g.lo[0]) as u32,
            b[1].wrapping_sub(g.lo[1]) as u32,
            b[2].wrapping_sub(g.lo[2]) as u32,
        ];
        if r[0] >= g.core[0] || r[1] >= g.core[1] || r[2] >= g.core[2] {
            exit = Exit::Leave(b);
            break;
        }
        let i = r[0] as usize + r[1] as usize * g.sy + r[2] as usize * g.sz + g.base;
        // SAFETY: b lies in the core, so each local coordinate is at most halo + core − 1 and
        // i + sz + sy + 1 ≤ (px−1) + (py−1)·px + (pz−1)·px·py < px·py·pz ≤ data.len().
        let q = unsafe { I::at(data, i, g.sy, g.sz, [p[0] & MASK, p[1] & MASK, p[2] & MASK]) };
        // max/min rather than clamp: a NaN value (f32 volumes) must become 0, not NaN.
        #[allow(clippy::manual_clamp)]
        let s = (q * scale + bias).max(0.0).min(1.0);
        local.samples += 1;
        k += 1;
        if op.add(&mut local, s) {
            k = ray.k_end;
            break;
        }
    }
    local.k = k;
    *st = local;
    exit
}
