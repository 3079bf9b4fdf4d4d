//! Fixed-point arithmetic of interpolation, shared by every kernel: how voxel values are held
//! (`v · 2^value_shift`) and the trilinear interpolation of eight raw corner values.

use brickcast_store::VoxelType;

use crate::ray::POS_BITS;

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

#[inline(always)]
pub(crate) fn lerp(a: i32, b: i32, w: i32) -> i32 {
    a + (((b - a) * w) >> POS_BITS)
}

/// `lerp(a << F, b << F, w)` computed without shifting the inputs first: since
/// `((b−a)·w << F) >> 8 = ((b−a)·w) >> (8−F)` exactly, this is bit-identical and cheaper.
#[inline(always)]
pub(crate) fn lerp_shifted<const F: u32>(a: i32, b: i32, w: i32) -> i32 {
    (a << F) + (((b - a) * w) >> (POS_BITS - F))
}

/// Trilinear interpolation of raw voxel values `v` (corners in the order (x,y,z) = 000, 100,
/// 010, 110, 001, 101, 011, 111) in fixed point: the result is the value times `2^F`.
#[inline(always)]
pub(crate) fn tri_fixed<const F: u32>(v: [i32; 8], w: [i32; 3]) -> i32 {
    let c00 = lerp_shifted::<F>(v[0], v[1], w[0]);
    let c10 = lerp_shifted::<F>(v[2], v[3], w[0]);
    let c01 = lerp_shifted::<F>(v[4], v[5], w[0]);
    let c11 = lerp_shifted::<F>(v[6], v[7], w[0]);
    let c0 = lerp(c00, c10, w[1]);
    let c1 = lerp(c01, c11, w[1]);
    lerp(c0, c1, w[2])
}

/// Trilinear interpolation in f32 with weights `w/256` (f32 voxels, and gradients).
#[inline(always)]
pub(crate) fn tri_float(n: [f32; 8], w: [i32; 3]) -> f32 {
    let inv = 1.0 / (1 << POS_BITS) as f32;
    let (wx, wy, wz) = (w[0] as f32 * inv, w[1] as f32 * inv, w[2] as f32 * inv);
    let l = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let c0 = l(l(n[0], n[1], wx), l(n[2], n[3], wx), wy);
    let c1 = l(l(n[4], n[5], wx), l(n[6], n[7], wx), wy);
    l(c0, c1, wz)
}
