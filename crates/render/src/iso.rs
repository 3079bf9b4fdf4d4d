//! The isosurface kernel: a ray stops at the first sample whose value reaches the threshold,
//! and its pixel is the surface there, located between that sample and the one before.
//!
//! Per ray (`docs/rendering.md` § Isosurface):
//! 1. Samples are placed and interpolated exactly as in the scalar kernel ([`crate::march`]);
//!    sample k **hits** when its value q (the kernel's units) is at least the threshold `t`
//!    in those units rounded to f32. Samples whose eight corners are all at most
//!    [`crate::Classifier::zero_max`] cannot hit and are passed over, as empty cells and
//!    transparent bricks are (their maxima are below the threshold).
//! 2. The crossing lies between sample k − 1 (value q′ < t) and k: at fraction
//!    `f = (t − q′)/(q − q′)` in f32, per axis `P = P′ + floor((P_k − P′)·f + 0.5)` in 24.8
//!    fixed point. q′ is recomputed from the brick that holds sample k (the halo duplicates
//!    every voxel it reads, so it is the value sample k − 1 had wherever it was taken): the
//!    image does not depend on which bricks were skipped. Where there is no sample before k
//!    in the ray, or q′ is not finite, or the sample before lies beyond this brick's halo
//!    (steps over one voxel), the crossing is sample k itself.
//! 3. The pixel is opaque: colour `c·(ka + kd·cos) + ks·cos^n` from the gradient at the
//!    crossing (the scalar kernel's gradient and [`crate::GradientShading::factors`]), or `c`
//!    unshaded; then the ray is finished, so bricks behind the surface are never read. The
//!    gradient's stencil reaches one voxel further than interpolation: a crossing up to one
//!    voxel beyond the core (rays running towards −x, −y or −z) needs a halo of 3, and with a
//!    halo of 2 such a crossing is shaded with the gradient at sample k instead. That depends
//!    on where bricks end, so images with a halo of 2 can differ between brick sizes in those
//!    pixels (never between modes, kernels, budgets or threads); with a halo of 3 they never
//!    do.

use crate::classifier::IsoSurface;
use crate::geometry::Geo;
use crate::interp::{gradient, Interp, LightCtx};
use crate::ray::{Exit, Ray, RayState, POS_BITS};

const MASK: i32 = (1 << POS_BITS) - 1;

/// Address of the base voxel of fixed-point position `p` in the brick, if every voxel
/// `−before..=1 + after` around it on each axis lies in the padded box.
#[inline]
fn address(g: &Geo, p: [i32; 3], before: i32, after: i32) -> Option<usize> {
    let padded = [
        g.core[0] as i32 + 2 * g.halo as i32,
        g.core[1] as i32 + 2 * g.halo as i32,
        g.core[2] as i32 + 2 * g.halo as i32,
    ];
    let mut local = [0usize; 3];
    for a in 0..3 {
        // Padded-box coordinate of the base voxel (wrapping as the kernel's core test does).
        let l = (p[a] >> POS_BITS)
            .wrapping_sub(g.lo[a])
            .wrapping_add(g.halo as i32);
        if l < before || l + 1 + after >= padded[a] {
            return None;
        }
        local[a] = l as usize;
    }
    Some(local[0] + local[1] * g.sy + local[2] * g.sz)
}

/// Marches `st` along `ray` through the brick with voxels `data` until the ray hits the
/// surface `iso` (then it is finished) or leaves the brick. `LIT`: shade with `lc`.
#[inline(always)]
pub(crate) fn march_iso<I: Interp, const LIT: bool>(
    ray: &Ray,
    st: &mut RayState,
    data: &[I::T],
    g: &Geo,
    iso: &IsoSurface,
    zero_max: i32,
    lc: &LightCtx,
) -> Exit {
    assert!(
        data.len() >= g.len,
        "brick data shorter than its padded box"
    );
    // Only bricks with a halo of at least 2 can give a gradient one voxel before the core.
    assert!(
        !LIT || g.halo >= 2,
        "gradient shading needs bricks with a halo of at least 2 (this one has {})",
        g.halo
    );
    let t = iso.threshold_q;
    let mut k = st.k;
    while k < ray.k_end {
        let p = ray.fixed(k);
        let b = [p[0] >> POS_BITS, p[1] >> POS_BITS, p[2] >> POS_BITS];
        let r = [
            b[0].wrapping_sub(g.lo[0]) as u32,
            b[1].wrapping_sub(g.lo[1]) as u32,
            b[2].wrapping_sub(g.lo[2]) as u32,
        ];
        if r[0] >= g.core[0] || r[1] >= g.core[1] || r[2] >= g.core[2] {
            st.k = k;
            return Exit::Leave(b);
        }
        let i = r[0] as usize + r[1] as usize * g.sy + r[2] as usize * g.sz + g.base;
        let w = [p[0] & MASK, p[1] & MASK, p[2] & MASK];
        st.samples += 1;
        // SAFETY: b lies in the core, so i + sz + sy + 1 < data.len() (as in the scalar
        // kernel, `Geo`).
        let q = unsafe { I::at(data, i, g.sy, g.sz, w, zero_max) };
        let kh = k;
        k += 1;
        let Some(q) = q else { continue };
        // `q` is finite (`Interp::at` gives `None` for a non-finite f32 value).
        if q < t {
            continue;
        }
        let hit = crossing::<I>(ray, kh, p, q, t, data, g);
        let (m, sp) = if LIT {
            // The gradient at the crossing, whose base voxel lies between sample k − 1's and
            // k's: up to one voxel before the core, which a halo of 2 covers, or one voxel
            // beyond it (a ray running towards −x, −y or −z), which needs a halo of 3. Where
            // this brick cannot give it, the gradient at sample k (in the core) stands in.
            let (a, wg) = match address(g, hit, 1, 1) {
                Some(a) => (a, [hit[0] & MASK, hit[1] & MASK, hit[2] & MASK]),
                None => (i, w),
            };
            // SAFETY: `address` checked that every voxel −1..=2 around the crossing's base
            // voxel on each axis lies in the padded box; sample k's base voxel lies in the
            // core, whose voxels −1..=2 a halo of at least 2 (asserted above) covers.
            let grad = unsafe { gradient(data, a, g.sy, g.sz, wg) };
            let [m, sp] = lc.shading.factors(grad, lc.dir);
            (m, sp)
        } else {
            (1.0, 0.0)
        };
        st.c = [
            iso.colour[0] * m + sp,
            iso.colour[1] * m + sp,
            iso.colour[2] * m + sp,
        ];
        st.a = 1.0;
        st.k = ray.k_end;
        return Exit::Finished;
    }
    st.k = k;
    Exit::Finished
}

/// The crossing between the sample before hit `kh` and the hit itself, at fixed-point
/// position `p` with value `q ≥ t`, in 24.8 fixed point.
#[inline(never)]
fn crossing<I: Interp>(
    ray: &Ray,
    kh: u32,
    p: [i32; 3],
    q: f32,
    t: f32,
    data: &[I::T],
    g: &Geo,
) -> [i32; 3] {
    if kh <= ray.k_begin {
        return p;
    }
    let pp = ray.fixed(kh - 1);
    let Some(a) = address(g, pp, 0, 0) else {
        return p;
    };
    let wp = [pp[0] & MASK, pp[1] & MASK, pp[2] & MASK];
    // SAFETY: `address` checked that the base voxel and its +1 neighbours lie in the padded
    // box, which `data` fills: a + sz + sy + 1 < data.len().
    let Some(qp) = (unsafe { I::at(data, a, g.sy, g.sz, wp, i32::MIN) }) else {
        return p;
    };
    // Finite, as above; at or above the threshold it would have been the hit itself.
    if qp >= t {
        return p;
    }
    let f = (t - qp) / (q - qp);
    let mut out = [0i32; 3];
    for ax in 0..3 {
        let d = (p[ax] - pp[ax]) as f32;
        out[ax] = pp[ax] + (d * f + 0.5).floor() as i32;
    }
    out
}
