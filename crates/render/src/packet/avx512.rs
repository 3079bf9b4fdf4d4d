//! The packet kernel on AVX-512F: 16 lanes; masks are `__mmask16`.

use super::*;
use std::arch::x86_64::*;

const N: usize = 16;
type F = __m512;
type I = __m512i;
type M = __mmask16;

// Register primitives: safe functions compiled for the target feature; the kernel, compiled
// for the same feature, calls them without `unsafe`. Loads, stores and gathers follow.
macro_rules! prim {
    ($($name:ident($($a:ident: $t:ty),*) -> $r:ty $body:block)*) => {$(
        #[inline]
        #[target_feature(enable = "avx512f")]
        fn $name($($a: $t),*) -> $r $body
    )*};
}
prim! {
    fsplat(x: f32) -> F { _mm512_set1_ps(x) }
    isplat(x: i32) -> I { _mm512_set1_epi32(x) }
    fadd(a: F, b: F) -> F { _mm512_add_ps(a, b) }
    fsub(a: F, b: F) -> F { _mm512_sub_ps(a, b) }
    fmul(a: F, b: F) -> F { _mm512_mul_ps(a, b) }
    fmax(a: F, b: F) -> F { _mm512_max_ps(a, b) }
    fmin(a: F, b: F) -> F { _mm512_min_ps(a, b) }
    cvtt(a: F) -> I { _mm512_cvttps_epi32(a) }
    cvt(a: I) -> F { _mm512_cvtepi32_ps(a) }
    // Rounds to nearest, ties to even (MXCSR's default, which Rust never changes).
    cvtr(a: F) -> I { _mm512_cvtps_epi32(a) }
    slli23(a: I) -> I { _mm512_slli_epi32::<23>(a) }
    fbits(a: I) -> F { _mm512_castsi512_ps(a) }
    iadd(a: I, b: I) -> I { _mm512_add_epi32(a, b) }
    isub(a: I, b: I) -> I { _mm512_sub_epi32(a, b) }
    imul(a: I, b: I) -> I { _mm512_mullo_epi32(a, b) }
    iand(a: I, b: I) -> I { _mm512_and_si512(a, b) }
    imax(a: I, b: I) -> I { _mm512_max_epi32(a, b) }
    imin(a: I, b: I) -> I { _mm512_min_epi32(a, b) }
    srai2(a: I) -> I { _mm512_srai_epi32::<2>(a) }
    srai8(a: I) -> I { _mm512_srai_epi32::<8>(a) }
    srai16(a: I) -> I { _mm512_srai_epi32::<16>(a) }
    slli6(a: I) -> I { _mm512_slli_epi32::<6>(a) }
    slli8(a: I) -> I { _mm512_slli_epi32::<8>(a) }
    slli16(a: I) -> I { _mm512_slli_epi32::<16>(a) }
    srli16(a: I) -> I { _mm512_srli_epi32::<16>(a) }
    srli24(a: I) -> I { _mm512_srli_epi32::<24>(a) }
    srli3(a: I) -> I { _mm512_srli_epi32::<3>(a) }
    slli3(a: I) -> I { _mm512_slli_epi32::<3>(a) }
    fdiv(a: F, b: F) -> F { _mm512_div_ps(a, b) }
    fabs(a: F) -> F { _mm512_abs_ps(a) }
    srli5(a: I) -> I { _mm512_srli_epi32::<5>(a) }
    srlv(a: I, n: I) -> I { _mm512_srlv_epi32(a, n) }
    permute(table: I, i: I) -> I { _mm512_permutexvar_epi32(i, table) }
    ieq(a: I, b: I) -> M { _mm512_cmpeq_epi32_mask(a, b) }
    ltu(a: I, b: I) -> M { _mm512_cmplt_epu32_mask(a, b) }
    lti(a: I, b: I) -> M { _mm512_cmplt_epi32_mask(a, b) }
    igt(a: I, b: I) -> M { _mm512_cmpgt_epi32_mask(a, b) }
    fgt(a: F, b: F) -> M { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) }
    mand(a: M, b: M) -> M { a & b }
    mandn(a: M, b: M) -> M { a & !b }
    mbits(m: M) -> u32 { m as u32 }
    mfrom(bits: u32) -> M { bits as M }
    iblend(m: M, a: I, b: I) -> I { _mm512_mask_blend_epi32(m, a, b) }
    fblend(m: M, a: F, b: F) -> F { _mm512_mask_blend_ps(m, a, b) }
}
/// Stores one vector into an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx512f")]
fn fstore(p: &mut [f32; N], v: F) {
    // SAFETY: the reference is to a whole array of one vector's width, written unaligned.
    unsafe { _mm512_storeu_ps(p.as_mut_ptr(), v) }
}
/// Stores one vector into an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx512f")]
fn istore(p: &mut [i32; N], v: I) {
    // SAFETY: the reference is to a whole array of one vector's width, written unaligned.
    unsafe { _mm512_storeu_si512(p.as_mut_ptr().cast(), v) }
}

/// One vector from an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx512f")]
fn fload(p: &[f32; N]) -> F {
    // SAFETY: the reference is to a whole array of one vector's width, read unaligned.
    unsafe { _mm512_loadu_ps(p.as_ptr()) }
}
/// One vector from an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx512f")]
fn iload(p: &[i32; N]) -> I {
    // SAFETY: the reference is to a whole array of one vector's width, read unaligned.
    unsafe { _mm512_loadu_si512(p.as_ptr().cast()) }
}
/// One vector from an array of exactly one vector's lanes.
#[inline]
#[target_feature(enable = "avx512f")]
fn wload(w: &[u32; 16]) -> I {
    // SAFETY: the array holds at least one vector's width (16 words), read unaligned.
    unsafe { _mm512_loadu_si512(w.as_ptr().cast()) }
}
/// # Safety
/// Every lane reads four bytes at `p` plus its index times the scale; all must lie in the
/// allocation `p` points into.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn gather1(p: *const u8, i: I) -> I {
    // SAFETY: forwarded to the caller.
    unsafe { _mm512_i32gather_epi32::<1>(i, p.cast()) }
}
/// # Safety
/// Every lane reads four bytes at `p` plus its index times the scale; all must lie in the
/// allocation `p` points into.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn gather2(p: *const u8, i: I) -> I {
    // SAFETY: forwarded to the caller.
    unsafe { _mm512_i32gather_epi32::<2>(i, p.cast()) }
}
/// # Safety
/// Every lane reads four bytes at `p` plus its index times the scale; all must lie in the
/// allocation `p` points into.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn fgather(p: *const f32, i: I) -> F {
    // SAFETY: forwarded to the caller.
    unsafe { _mm512_i32gather_ps::<4>(i, p) }
}

packet_kernel!("avx512f", reuse: false);
