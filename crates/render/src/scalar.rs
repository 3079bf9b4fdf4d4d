//! The scalar kernel: advances one ray through one resident brick.
//!
//! Per sample: fixed-point position (see [`crate::ray`]), a bounds check against the brick's
//! core (the ray leaves the brick when its base voxel does), fixed-point trilinear
//! interpolation whose eight neighbour addresses are fixed offsets from the base address
//! (`+1`, `+sy`, `+sz`, …; paper §3.1), then classification and compositing. Everything is
//! monomorphised on voxel type and classification case, so the inner loop has no dispatch.
//!
//! The kernel never does I/O and never looks outside the brick it is given: the halo makes
//! every sample whose base voxel lies in the core interpolable from this brick alone.
//!
//! With gradient shading ([`Classifier::shading`]) the kernel also interpolates
//! central-difference gradients (from the 4×4×4 voxels around the sample, so the brick's halo
//! must be at least 2) and shades each sample that has opacity. Shading is a separate
//! monomorphisation (`LIT`), so the unshaded inner loop is unchanged.
//!
//! The scalar kernel is the reference the packet kernels ([`crate::packet`]) match bit for
//! bit, and the only kernel for `f32` volumes and for gradient shading.

use brickcast_store::{Brick, BrickData};

use crate::classifier::{Classification, Classifier};
use crate::composite::{
    AdditiveGreyOp, AdditiveRgbOp, AttenuatedMipOp, AverageOp, Composite, LinearGreyOp, MinIpOp,
    MipOp, TableGreyOp, TableRgbOp,
};
use crate::geometry::Geo;
use crate::interp::{gradient, Interp, InterpF32, InterpI16, InterpU16, InterpU8, LightCtx};
use crate::iso::march_iso;
pub use crate::ray::Exit;
use crate::ray::{Ray, RayState, POS_BITS};

/// Advances `st` along `ray` through brick `b` for as long as its samples' base voxels lie in
/// the brick's core.
///
/// # Panics
/// If the classifier shades ([`Classifier::shading`]) and the brick's halo is below 2:
/// callers check the store's halo first and report it as an error.
pub fn march(ray: &Ray, st: &mut RayState, b: &Brick, c: &Classifier) -> Exit {
    let g = Geo::of(b);
    macro_rules! by_case {
        ($data:expr, $interp:ident, $lit:expr, $lc:expr) => {
            match &c.classification {
                Classification::LinearGrey => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &LinearGreyOp, $lc)
                }
                Classification::TableGrey(l) => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &TableGreyOp(l), $lc)
                }
                Classification::TableRgb(l) => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &TableRgbOp(l), $lc)
                }
                Classification::Mip => run::<$interp, _, $lit>(ray, st, $data, &g, c, &MipOp, $lc),
                Classification::MinIp => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &MinIpOp, $lc)
                }
                Classification::Average => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &AverageOp, $lc)
                }
                Classification::AttenuatedMip => {
                    let op = AttenuatedMipOp {
                        step: c.att_step,
                        neg_attenuation: c.neg_attenuation,
                    };
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &op, $lc)
                }
                Classification::AdditiveGrey(l) => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &AdditiveGreyOp(l), $lc)
                }
                Classification::AdditiveRgb(l) => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, c, &AdditiveRgbOp(l), $lc)
                }
                Classification::Iso(iso) => {
                    march_iso::<$interp, $lit>(ray, st, $data, &g, iso, c.zero_max, $lc)
                }
            }
        };
    }
    macro_rules! by_type {
        ($lit:expr, $lc:expr) => {
            match b.data() {
                BrickData::U8(d) => by_case!(d, InterpU8, $lit, $lc),
                BrickData::U16(d) => by_case!(d, InterpU16, $lit, $lc),
                BrickData::I16(d) => by_case!(d, InterpI16, $lit, $lc),
                BrickData::F32(d) => by_case!(d, InterpF32, $lit, $lc),
            }
        };
    }
    match &c.shading {
        None => by_type!(false, &LightCtx::NONE),
        Some(l) => {
            assert!(
                g.halo >= 2,
                "gradient shading needs bricks with a halo of at least 2 (this one has {})",
                g.halo
            );
            let lc = LightCtx {
                shading: *l,
                dir: l.light_dir(ray.d),
            };
            by_type!(true, &lc)
        }
    }
}

/// The kernel's inner loop; `LIT` adds gradient shading with `lc` (unread otherwise).
#[inline(always)]
fn run<I: Interp, C: Composite, const LIT: bool>(
    ray: &Ray,
    st: &mut RayState,
    data: &[I::T],
    g: &Geo,
    c: &Classifier,
    op: &C,
    lc: &LightCtx,
) -> Exit {
    // Brick guarantees this; the addressing below relies on it, so it is checked, not assumed.
    assert!(
        data.len() >= g.len,
        "brick data shorter than its padded box"
    );
    const MASK: i32 = (1 << POS_BITS) - 1;
    let (scale, bias, zero_max) = (c.scale, c.bias, c.zero_max);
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
        let w = [p[0] & MASK, p[1] & MASK, p[2] & MASK];
        // Counts every sample visited, interpolated or skipped.
        local.samples += 1;
        // SAFETY: b lies in the core, so each local coordinate is at most halo + core − 1 and
        // i + sz + sy + 1 ≤ (px−1) + (py−1)·px + (pz−1)·px·py < px·py·pz ≤ data.len() (Geo).
        let Some(q) = (unsafe { I::at(data, i, g.sy, g.sz, w, zero_max) }) else {
            // Exactly transparent: adding it would change no bit of the ray's state.
            k += 1;
            continue;
        };
        // max/min rather than clamp: a NaN value must become 0, not NaN.
        #[allow(clippy::manual_clamp)]
        let s = (q * scale + bias).max(0.0).min(1.0);
        k += 1;
        let done = if LIT {
            op.add_lit(&mut local, s, || {
                // SAFETY: the halo is at least 2 (checked in `march`) and b lies in the core,
                // so each local coordinate of b is in halo..halo+core, i.e. in
                // 2..=padded−3, and every address `gradient` reads is in the padded box.
                let grad = unsafe { gradient(data, i, g.sy, g.sz, w) };
                lc.shading.factors(grad, lc.dir)
            })
        } else {
            op.add(&mut local, s)
        };
        if done {
            k = ray.k_end;
            break;
        }
    }
    local.k = k;
    *st = local;
    exit
}
