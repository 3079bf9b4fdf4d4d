//! The AVX2 packet kernel with its voxels fetched by scalar loads instead of gathers: the same
//! kernel (`lanes.rs`, the same primitives as `avx2.rs`), the same words read, so the images
//! are the same bit for bit; only the instructions that fetch them differ. Each of the four
//! 32-bit gathers of a step becomes eight scalar loads assembled into a vector. On AMD Zen
//! cores (measured on Zen 3, `docs/performance.md` § Gathers or loads) a `vpgatherdd` costs
//! more than the loads it replaces; [`crate::Simd::Auto`] picks this kernel there.

use super::avx2::*;
use super::*;
use std::arch::x86_64::*;

/// The word at byte `p + S·i_j` for every lane `j`, by scalar loads.
///
/// # Safety
/// Every lane's four bytes at `p + S·i_j` lie in the allocation `p` points into (and every
/// `i_j ≥ 0`).
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn loads<const S: usize>(p: *const u8, i: I) -> I {
    let mut at = [0i32; N];
    istore(&mut at, i);
    // SAFETY: forwarded to the caller: each lane's offset is non-negative and its four bytes
    // lie in the allocation; they are read unaligned.
    let w = |j: usize| unsafe { p.add(at[j] as usize * S).cast::<i32>().read_unaligned() };
    _mm256_setr_epi32(w(0), w(1), w(2), w(3), w(4), w(5), w(6), w(7))
}

/// # Safety
/// As `avx2.rs`'s `gather1`: every lane reads four bytes at `p` plus its index, all inside
/// the allocation.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn gather1(p: *const u8, i: I) -> I {
    // SAFETY: forwarded to the caller.
    unsafe { loads::<1>(p, i) }
}

/// # Safety
/// As `avx2.rs`'s `gather2`: every lane reads four bytes at `p` plus twice its index, all
/// inside the allocation.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn gather2(p: *const u8, i: I) -> I {
    // SAFETY: forwarded to the caller.
    unsafe { loads::<2>(p, i) }
}

packet_kernel!("avx2", reuse: true);
