//! The SIMD packet kernel: many rays through one brick at once, one ray per vector lane.
//!
//! A brick is marched by a packet of 8 (AVX2) or 16 (AVX-512) lanes. Each lane holds its own
//! ray and its own sample index, so lanes never need to stay in lockstep: when a lane's ray
//! leaves the brick, finishes or becomes opaque, the lane is written back and refilled with the
//! next ray waiting on the brick. Rays therefore travel brick by brick ([`crate::advance_all`]), which
//! is how the data-driven mode already schedules them.
//!
//! **Exactness.** Every lane performs, in order, the same IEEE-754 single-precision and 32-bit
//! integer operations as the scalar kernel ([`crate::march`]): the position `o + k·d` (no fused
//! multiply-add), the 24.8 conversion, the fixed-point trilinear interpolation, `s`, the table
//! lookup and the compositing step. Vector `add/mul/max/min` round exactly like scalar ones, so
//! images are bit-identical to the scalar kernel. Lanes whose eight corners are all at most
//! [`Classifier::zero_max`] are composited anyway when other lanes need the packet: such a sample
//! adds exactly zero (that is what `zero_max` means), so the state is unchanged bit for bit.
//!
//! **Loads.** Neighbours come from 32-bit gathers that fetch two x-adjacent voxels at once: for
//! 16-bit voxels the four bytes at voxel `i` hold `v[i]` and `v[i+1]`; for 8-bit voxels the
//! gather starts two bytes early (`i − 2`, so it never reads past the brick's last voxel) and
//! `v[i]`, `v[i+1]` are its upper two bytes. Four gathers give the eight corners. Bricks without
//! a halo (`i − 2` could precede the data) and `f32` volumes use the scalar kernel. The AVX2
//! kernel comes twice: with `vpgatherdd` (`avx2.rs`, [`Simd::Avx2`]) and with the same words
//! fetched by scalar loads (`avx2_loads.rs`, [`Simd::Avx2Loads`]), faster where gathers are
//! slow.
//!
//! **Corner reuse.** When every ray of a call runs along the z or the y axis (orthographic views
//! along an axis: the other two step components are exactly 0), a ray's base voxel moves along
//! that axis only, so a step's four row words are the last step's (same cell) or half of them
//! (the next or previous cell along the axis). The AVX2 kernels then keep each lane's four words
//! and the element `pi` they were read at; a pair of rows is loaded only when some live lane
//! needs it, the others are blended from the last step's words. The same words, so the same
//! images; a lane whose words are not known (`pi` = `NOWHERE`: no sample last step, refilled,
//! leapt) makes the packet load. Other calls run a copy of the kernel without it, so their code
//! is unchanged; the AVX-512 kernel has no reuse (this project's machines cannot test it).
//!
//! **Empty cells.** Bricks whose index minimum is exactly transparent get per-8³-cell maxima
//! ([`Brick::cell_max`]). A packet looks each lane's cell up in a bit table; when every live
//! lane is in an empty cell it loads nothing, and a lane in an empty cell leaps ahead by an f32
//! estimate of the samples left in its cell (less one of margin). The landing is checked
//! exactly on the next iteration — same cell, so by monotonicity every sample passed over was
//! in it — and a lane that landed elsewhere goes back and steps. The scalar kernel leaps with
//! the exact [`crate::Ray::leave_box`] instead (see `traversal.rs`).
//!
//! **Lane protocol.** `valid`: lanes holding a ray; `act`: lanes whose ray is still inside the
//! brick and has samples left; `term_bits`: lanes that became opaque (or whose MIP reached 1,
//! minimum intensity projection 0) (they keep stepping but
//! composite nothing, so opacity never feeds the positions and loads of the next iteration).
//! The inner loop runs until every valid lane has stopped, or while rays wait, until
//! `REFILL_AT` have; then stopped lanes are written back and refilled in one pass.

use brickcast_store::Brick;
#[cfg(target_arch = "x86_64")]
use brickcast_store::{BrickData, CELL};

#[cfg(target_arch = "x86_64")]
use crate::classifier::Classification;
use crate::classifier::Classifier;
#[cfg(target_arch = "x86_64")]
use crate::exp::{EXP_C, EXP_HI, EXP_LO, LN2_HI, LN2_LO, LOG2E};
#[cfg(target_arch = "x86_64")]
use crate::geometry::Geo;
use crate::kernel_options::KernelOptions;
use crate::ray::Exit;
use crate::ray::Tracked;
use crate::scalar::march;
#[cfg(target_arch = "x86_64")]
use crate::simd::Simd;

#[cfg(target_arch = "x86_64")]
#[macro_use]
mod lanes;
#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx2_loads;
#[cfg(target_arch = "x86_64")]
mod avx512;

/// Marches the rays `ids` through brick `b`, pushing `(id, exit)` for each as it leaves: by
/// packets with the packet kernel of `opts` where one applies, else ray by ray with the
/// scalar kernel (bit-identical either way).
pub fn march_group(
    items: &mut [Tracked],
    ids: &[u32],
    b: &Brick,
    c: &Classifier,
    opts: &KernelOptions,
    exits: &mut Vec<(u32, Exit)>,
) {
    // The 8-bit gather reads from two bytes before the base voxel, which a halo provides.
    #[cfg(target_arch = "x86_64")]
    {
        let simd = opts.packet_kernel(c);
        if simd != Simd::Scalar && b.halo() >= 1 && ids.len() > 1 {
            if let Some(()) = march_packets(simd, items, ids, b, c, opts, exits) {
                return;
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = opts;
    for &i in ids {
        let t = &mut items[i as usize];
        let e = march(&t.ray, &mut t.st, b, c);
        exits.push((i, e));
    }
}

/// Voxel type codes of the packet kernels' const parameter.
#[cfg(target_arch = "x86_64")]
const U8: u8 = 0;
#[cfg(target_arch = "x86_64")]
const U16: u8 = 1;
#[cfg(target_arch = "x86_64")]
const I16: u8 = 2;
/// Classification codes.
#[cfg(target_arch = "x86_64")]
const LINEAR: u8 = 0;
#[cfg(target_arch = "x86_64")]
const TGREY: u8 = 1;
#[cfg(target_arch = "x86_64")]
const TRGB: u8 = 2;
#[cfg(target_arch = "x86_64")]
const MIP: u8 = 3;
#[cfg(target_arch = "x86_64")]
const MINIP: u8 = 4;
#[cfg(target_arch = "x86_64")]
const AVERAGE: u8 = 5;
#[cfg(target_arch = "x86_64")]
const AMIP: u8 = 6;
#[cfg(target_arch = "x86_64")]
const ADD_GREY: u8 = 7;
#[cfg(target_arch = "x86_64")]
const ADD_RGB: u8 = 8;

#[cfg(target_arch = "x86_64")]
/// Runs the packet kernel for `simd` (which the CPU supports); `None` when the brick's
/// voxel type has no packet kernel.
#[allow(clippy::too_many_arguments)]
fn march_packets(
    simd: Simd,
    items: &mut [Tracked],
    ids: &[u32],
    b: &Brick,
    c: &Classifier,
    opts: &KernelOptions,
    exits: &mut Vec<(u32, Exit)>,
) -> Option<()> {
    let g = Geo::of(b);
    let (ptr, len, ty) = match b.data() {
        BrickData::U8(d) => (d.as_ptr(), d.len(), U8),
        BrickData::U16(d) => (d.as_ptr().cast::<u8>(), d.len(), U16),
        BrickData::I16(d) => (d.as_ptr().cast::<u8>(), d.len(), I16),
        BrickData::F32(_) => return None,
    };
    // The addressing stays inside the padded box only if the data fills it.
    assert!(len >= g.len, "brick data shorter than its padded box");
    let (sh, lut) = match &c.classification {
        Classification::LinearGrey => (LINEAR, std::ptr::null()),
        Classification::TableGrey(l) => (TGREY, l.entries().as_ptr().cast::<f32>()),
        Classification::TableRgb(l) => (TRGB, l.entries().as_ptr().cast::<f32>()),
        Classification::Mip => (MIP, std::ptr::null()),
        Classification::MinIp => (MINIP, std::ptr::null()),
        Classification::Average => (AVERAGE, std::ptr::null()),
        Classification::AttenuatedMip => (AMIP, std::ptr::null()),
        Classification::AdditiveGrey(l) => (ADD_GREY, l.entries().as_ptr().cast::<f32>()),
        Classification::AdditiveRgb(l) => (ADD_RGB, l.entries().as_ptr().cast::<f32>()),
        // Isosurfaces are shaded (or stop at one sample per ray): the scalar kernel.
        Classification::Iso(_) => return None,
    };
    let mut k = Kernel {
        data: ptr,
        g,
        scale: c.scale,
        bias: c.bias,
        zero_max: c.zero_max,
        att_step: c.att_step,
        neg_attenuation: c.neg_attenuation,
        lut,
        cells: [0; 16],
        cell_n: [0; 2],
        use_cells: false,
    };
    // Empty cells of bricks holding some exactly transparent value (the others have none:
    // see `traversal.rs`), if they fit the packet's table: 32 cells per lane. The maxima are
    // computed on the first visit of a brick (once, whichever thread asks first).
    if opts.skip_cells && c.zero_max != i32::MIN && b.min() <= c.zero_max as f64 {
        let cm = b.cell_max();
        if cm.len() <= 32 * simd.lanes() {
            for (i, &m) in cm.iter().enumerate() {
                if m <= c.zero_max {
                    k.cells[i / 32] |= 1 << (i % 32);
                }
            }
            let n = b.cell_counts();
            k.cell_n = [n[0] as i32, (n[0] * n[1]) as i32];
            k.use_cells = k.cells.iter().any(|&w| w != 0);
        }
    }
    macro_rules! by_shade {
        ($m:ident, $ty:ident) => {
            match sh {
                LINEAR => $m::run::<$ty, LINEAR>(&k, items, ids, exits),
                TGREY => $m::run::<$ty, TGREY>(&k, items, ids, exits),
                TRGB => $m::run::<$ty, TRGB>(&k, items, ids, exits),
                MIP => $m::run::<$ty, MIP>(&k, items, ids, exits),
                MINIP => $m::run::<$ty, MINIP>(&k, items, ids, exits),
                AVERAGE => $m::run::<$ty, AVERAGE>(&k, items, ids, exits),
                AMIP => $m::run::<$ty, AMIP>(&k, items, ids, exits),
                ADD_GREY => $m::run::<$ty, ADD_GREY>(&k, items, ids, exits),
                _ => $m::run::<$ty, ADD_RGB>(&k, items, ids, exits),
            }
        };
    }
    macro_rules! go {
        ($m:ident) => {
            match ty {
                U8 => by_shade!($m, U8),
                U16 => by_shade!($m, U16),
                _ => by_shade!($m, I16),
            }
        };
    }
    // SAFETY: `simd` was resolved against the running CPU (Simd::resolve), so the target
    // features the kernels are compiled for are present; `k` describes a brick whose data
    // fills its padded box (asserted above) and whose halo is at least 1 (checked by the
    // caller), and `lut` points at the classifier's table (LUT_SIZE + 1 entries) when a table
    // shade is used.
    unsafe {
        match simd {
            Simd::Avx512 => go!(avx512),
            Simd::Avx2Loads => go!(avx2_loads),
            _ => go!(avx2),
        }
    }
    Some(())
}

#[cfg(target_arch = "x86_64")]
/// What the packet kernels need from the brick and the classifier.
struct Kernel {
    pub data: *const u8,
    pub g: Geo,
    pub scale: f32,
    pub bias: f32,
    pub zero_max: i32,
    /// Attenuated MIP's step and minus its attenuation ([`Classifier`]).
    pub att_step: f32,
    pub neg_attenuation: f32,
    pub lut: *const f32,
    /// Bit c of word c / 32: cell c is empty (`use_cells` only).
    pub cells: [u32; 16],
    /// Cells per x row and per z layer.
    pub cell_n: [i32; 2],
    pub use_cells: bool,
}
