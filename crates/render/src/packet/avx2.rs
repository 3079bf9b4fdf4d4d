//! The packet kernel on AVX2: 8 lanes; masks are all-ones lanes. Its primitives are shared
//! with `avx2_loads.rs`, the same kernel fetching voxels by scalar loads.

use super::*;
use std::arch::x86_64::*;

pub(super) const N: usize = 8;
pub(super) type F = __m256;
pub(super) type I = __m256i;
pub(super) type M = __m256i;

// Register primitives: safe functions compiled for the target feature; the kernel, compiled
// for the same feature, calls them without `unsafe`. Loads, stores and gathers follow.
macro_rules! prim {
    ($($name:ident($($a:ident: $t:ty),*) -> $r:ty $body:block)*) => {$(
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(super) fn $name($($a: $t),*) -> $r $body
    )*};
}
prim! {
    fsplat(x: f32) -> F { _mm256_set1_ps(x) }
    isplat(x: i32) -> I { _mm256_set1_epi32(x) }
    fadd(a: F, b: F) -> F { _mm256_add_ps(a, b) }
    fsub(a: F, b: F) -> F { _mm256_sub_ps(a, b) }
    fmul(a: F, b: F) -> F { _mm256_mul_ps(a, b) }
    fmax(a: F, b: F) -> F { _mm256_max_ps(a, b) }
    fmin(a: F, b: F) -> F { _mm256_min_ps(a, b) }
    cvtt(a: F) -> I { _mm256_cvttps_epi32(a) }
    cvt(a: I) -> F { _mm256_cvtepi32_ps(a) }
    // Rounds to nearest, ties to even (MXCSR's default, which Rust never changes).
    cvtr(a: F) -> I { _mm256_cvtps_epi32(a) }
    slli23(a: I) -> I { _mm256_slli_epi32::<23>(a) }
    fbits(a: I) -> F { _mm256_castsi256_ps(a) }
    iadd(a: I, b: I) -> I { _mm256_add_epi32(a, b) }
    isub(a: I, b: I) -> I { _mm256_sub_epi32(a, b) }
    imul(a: I, b: I) -> I { _mm256_mullo_epi32(a, b) }
    iand(a: I, b: I) -> I { _mm256_and_si256(a, b) }
    imax(a: I, b: I) -> I { _mm256_max_epi32(a, b) }
    imin(a: I, b: I) -> I { _mm256_min_epi32(a, b) }
    srai2(a: I) -> I { _mm256_srai_epi32::<2>(a) }
    srai8(a: I) -> I { _mm256_srai_epi32::<8>(a) }
    srai16(a: I) -> I { _mm256_srai_epi32::<16>(a) }
    slli6(a: I) -> I { _mm256_slli_epi32::<6>(a) }
    slli8(a: I) -> I { _mm256_slli_epi32::<8>(a) }
    slli16(a: I) -> I { _mm256_slli_epi32::<16>(a) }
    srli16(a: I) -> I { _mm256_srli_epi32::<16>(a) }
    srli24(a: I) -> I { _mm256_srli_epi32::<24>(a) }
    srli3(a: I) -> I { _mm256_srli_epi32::<3>(a) }
    slli3(a: I) -> I { _mm256_slli_epi32::<3>(a) }
    fdiv(a: F, b: F) -> F { _mm256_div_ps(a, b) }
    fabs(a: F) -> F { _mm256_and_ps(a, _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX))) }
    srli5(a: I) -> I { _mm256_srli_epi32::<5>(a) }
    srlv(a: I, n: I) -> I { _mm256_srlv_epi32(a, n) }
    permute(table: I, i: I) -> I { _mm256_permutevar8x32_epi32(table, i) }
    ieq(a: I, b: I) -> M { _mm256_cmpeq_epi32(a, b) }
    ltu(a: I, b: I) -> M {
        let s = _mm256_set1_epi32(i32::MIN);
        _mm256_cmpgt_epi32(_mm256_xor_si256(b, s), _mm256_xor_si256(a, s))
    }
    lti(a: I, b: I) -> M { _mm256_cmpgt_epi32(b, a) }
    igt(a: I, b: I) -> M { _mm256_cmpgt_epi32(a, b) }
    fgt(a: F, b: F) -> M { _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(a, b)) }
    mand(a: M, b: M) -> M { _mm256_and_si256(a, b) }
    mandn(a: M, b: M) -> M { _mm256_andnot_si256(b, a) }
    mbits(m: M) -> u32 { _mm256_movemask_ps(_mm256_castsi256_ps(m)) as u32 }
    mfrom(bits: u32) -> M {
        let lanes = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
        _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(bits as i32), lanes), lanes)
    }
    iblend(m: M, a: I, b: I) -> I {
        _mm256_castps_si256(_mm256_blendv_ps(
            _mm256_castsi256_ps(a),
            _mm256_castsi256_ps(b),
            _mm256_castsi256_ps(m),
        ))
    }
    fblend(m: M, a: F, b: F) -> F { _mm256_blendv_ps(a, b, _mm256_castsi256_ps(m)) }
}
/// Stores one vector into an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn fstore(p: &mut [f32; N], v: F) {
    // SAFETY: the reference is to a whole array of one vector's width, written unaligned.
    unsafe { _mm256_storeu_ps(p.as_mut_ptr(), v) }
}
/// Stores one vector into an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn istore(p: &mut [i32; N], v: I) {
    // SAFETY: the reference is to a whole array of one vector's width, written unaligned.
    unsafe { _mm256_storeu_si256(p.as_mut_ptr().cast(), v) }
}

/// One vector from an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn fload(p: &[f32; N]) -> F {
    // SAFETY: the reference is to a whole array of one vector's width, read unaligned.
    unsafe { _mm256_loadu_ps(p.as_ptr()) }
}
/// One vector from an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn iload(p: &[i32; N]) -> I {
    // SAFETY: the reference is to a whole array of one vector's width, read unaligned.
    unsafe { _mm256_loadu_si256(p.as_ptr().cast()) }
}
/// One vector from an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn wload(w: &[u32; 16]) -> I {
    // SAFETY: the array holds at least one vector's width (16 words), read unaligned.
    unsafe { _mm256_loadu_si256(w.as_ptr().cast()) }
}
/// # Safety
/// Every lane reads four bytes at `p` plus its index times the scale; all must lie in the
/// allocation `p` points into.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn gather1(p: *const u8, i: I) -> I {
    // SAFETY: forwarded to the caller.
    unsafe { _mm256_i32gather_epi32::<1>(p.cast(), i) }
}
/// # Safety
/// Every lane reads four bytes at `p` plus its index times the scale; all must lie in the
/// allocation `p` points into.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn gather2(p: *const u8, i: I) -> I {
    // SAFETY: forwarded to the caller.
    unsafe { _mm256_i32gather_epi32::<2>(p.cast(), i) }
}
/// # Safety
/// Every lane reads four bytes at `p` plus its index times the scale; all must lie in the
/// allocation `p` points into.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn fgather(p: *const f32, i: I) -> F {
    // SAFETY: forwarded to the caller.
    unsafe { _mm256_i32gather_ps::<4>(p, i) }
}

packet_kernel!("avx2", reuse: true);
