//! Several channels in one image (`docs/rendering.md` § Channels): the scalar kernel of a
//! brick that carries C planes, one per channel of the store, each shown channel classified by
//! its own transfer function and range.
//!
//! At each sample, every shown channel `c` is interpolated from its own plane exactly as the
//! one-channel kernel interpolates ([`crate::scalar`]: fixed-point positions, the same
//! trilinear arithmetic, the same exactly-transparent test), classified into a step-corrected
//! opacity `α_c` and premultiplied colour `α_c·rgb_c` by its table, and the channels are
//! combined into one sample of opacity `α = 1 − Π_c (1 − α_c)` and premultiplied colour
//! `α · Σ_c α_c·rgb_c / Σ_c α_c` (nothing where every `α_c` is zero), composited front to back
//! as one channel's samples are. With one shown channel the sample is that channel's, through
//! the one-channel compositing operations, so the image equals the one-channel store's bit for
//! bit.
//!
//! A projection (MIP or minimum intensity) keeps each shown channel's extremum of `s` along
//! the ray instead ([`ChannelSet::projected_pixel`] colours the pixel from them). The extrema
//! live in five slots of the ray's state ([`projection_slots`]): MIP keeps `max s_c`, minimum
//! intensity keeps `max (1 − s_c)` so that both start at 0 as a fresh state does; a ray stops
//! once every slot is 1 (nothing later can change it). Packet kernels do not serve several
//! channels: this kernel is the only one.

use brickcast_store::{Brick, BrickData, CELL};

use crate::classifier::{
    ChannelProjection, ChannelSet, Classification, Classifier, MAX_PROJECTED, MAX_SHOWN,
};
use crate::composite::{Composite, LinearGreyOp, TableGreyOp, TableRgbOp};
use crate::geometry::Geo;
use crate::interp::{Interp, InterpF32, InterpI16, InterpU16, InterpU8};
use crate::ray::Exit;
use crate::ray::{Ray, RayState, POS_BITS, TERMINATION_ALPHA};
use crate::transfer::{ControlPoint, TransferFunction};

/// Colour names a channel may be given (`--channel-tf 0:green:…`), and the default colours of
/// channels 0, 1, 2, … in this order (repeating after the last).
pub const CHANNEL_COLOURS: [(&str, [f64; 3]); 7] = [
    ("green", [0.0, 1.0, 0.0]),
    ("magenta", [1.0, 0.0, 1.0]),
    ("cyan", [0.0, 1.0, 1.0]),
    ("yellow", [1.0, 1.0, 0.0]),
    ("red", [1.0, 0.0, 0.0]),
    ("blue", [0.0, 0.0, 1.0]),
    ("white", [1.0, 1.0, 1.0]),
];

/// The transfer function of a channel shown in colour `rgb`: opacity `α(s) = s` and the
/// colour `rgb` at every `s` (black at `s = 0`, where the opacity is zero anyway).
pub fn colour_ramp(rgb: [f64; 3]) -> TransferFunction {
    TransferFunction::from_points(vec![
        ControlPoint {
            s: 0.0,
            opacity: 0.0,
            rgb,
        },
        ControlPoint {
            s: 1.0,
            opacity: 1.0,
            rgb,
        },
    ])
    .expect("a valid ramp")
}

/// A channel's transfer function by name: a colour of [`CHANNEL_COLOURS`] (a [`colour_ramp`])
/// or a named map ([`TransferFunction::named`]).
pub fn channel_transfer(name: &str) -> Option<TransferFunction> {
    CHANNEL_COLOURS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, rgb)| colour_ramp(*rgb))
        .or_else(|| TransferFunction::named(name))
}

/// The default colour name of channel `c`.
pub fn default_channel_colour(c: u32) -> &'static str {
    CHANNEL_COLOURS[c as usize % CHANNEL_COLOURS.len()].0
}

/// Marches with the multi-channel kernel where the classifier shows channels of a store of
/// several ([`Classifier::for_channels`]), else with the scalar kernel.
pub fn march_any(ray: &Ray, st: &mut RayState, b: &Brick, c: &Classifier) -> Exit {
    match c.channel_set() {
        Some(set) => march_channels(ray, st, b, set),
        None => crate::scalar::march(ray, st, b, c),
    }
}

/// Advances `st` along `ray` through brick `b` (of `set.planes` planes) for as long as its
/// samples' base voxels lie in the brick's core, combining the shown channels per sample.
///
/// # Panics
/// If the brick does not hold the set's planes (the renderer checks the store's channels).
pub fn march_channels(ray: &Ray, st: &mut RayState, b: &Brick, set: &ChannelSet) -> Exit {
    assert_eq!(
        b.channels(),
        set.planes,
        "brick of {} planes for a frame of {}",
        b.channels(),
        set.planes
    );
    let g = Geo::of(b);
    let plane = b.plane_len();
    // Cells are leapt where some shown channel has exactly transparent values (integers).
    let leap = set.shown.iter().any(|(_, c)| c.zero_max != i32::MIN);
    let cells = (leap && b.data().voxel_type() != brickcast_store::VoxelType::F32)
        .then(|| (b.cell_max(), b.cell_counts()));
    match b.data() {
        BrickData::U8(d) => run::<InterpU8>(ray, st, d, plane, &g, set, cells),
        BrickData::U16(d) => run::<InterpU16>(ray, st, d, plane, &g, set, cells),
        BrickData::I16(d) => run::<InterpI16>(ray, st, d, plane, &g, set, cells),
        BrickData::F32(d) => run::<InterpF32>(ray, st, d, plane, &g, set, cells),
    }
}

/// The extrema a projection of several channels has kept in `st`, as `s` values, one slot per
/// shown channel in the order shown (the first `n ≤ MAX_PROJECTED` count): the slots are
/// `c[0]`, `c[1]`, `c[2]`, `a`, `max` (`min` keeps its meaning: whether the ray has samples at
/// all). An array, not a list: it is made once per pixel.
pub fn projection_slots(st: &RayState, projection: ChannelProjection) -> [f32; MAX_PROJECTED] {
    [st.c[0], st.c[1], st.c[2], st.a, st.max].map(|t| match projection {
        ChannelProjection::Max => t,
        ChannelProjection::Min => 1.0 - t,
    })
}

/// The slot `j` of a projection (see [`projection_slots`]).
#[inline(always)]
fn slot(st: &mut RayState, j: usize) -> &mut f32 {
    match j {
        0 => &mut st.c[0],
        1 => &mut st.c[1],
        2 => &mut st.c[2],
        3 => &mut st.a,
        _ => &mut st.max,
    }
}

/// Adds one sample of a single shown channel with the one-channel compositing operation.
#[inline(always)]
fn add_one(c: &Classifier, st: &mut RayState, s: f32) -> bool {
    match &c.classification {
        Classification::LinearGrey => LinearGreyOp.add(st, s),
        Classification::TableGrey(l) => TableGreyOp(l).add(st, s),
        Classification::TableRgb(l) => TableRgbOp(l).add(st, s),
        _ => false,
    }
}

/// The kernel's inner loop over every plane of `data`: per sample, the shown channels
/// combined; samples in cells that are empty in every shown channel (their cell maxima at most
/// each channel's `zero_max`, [`Brick::cell_max`]) are leapt over, exactly as the one-channel
/// traversal leaps them (they would add nothing).
fn run<I: Interp>(
    ray: &Ray,
    st: &mut RayState,
    data: &[I::T],
    plane: usize,
    g: &Geo,
    set: &ChannelSet,
    cells: Option<(&[i32], [u64; 3])>,
) -> Exit {
    // Brick guarantees this; the addressing below relies on it, so it is checked, not assumed.
    assert!(
        plane >= g.len && data.len() >= plane * set.planes as usize,
        "brick data shorter than its planes"
    );
    const MASK: i32 = (1 << POS_BITS) - 1;
    let shown = set.shown.as_slice();
    let mut offset = [0usize; MAX_SHOWN];
    for (o, (ch, _)) in offset.iter_mut().zip(shown) {
        *o = *ch as usize * plane;
    }
    let ncells = cells.map_or(0, |(_, n)| (n[0] * n[1] * n[2]) as usize);
    let mut full_cell = usize::MAX;
    // Bit j: shown channel j may have opacity in the current cell (all set without cells).
    let mut active: u32 = (1u32 << shown.len()) - 1;
    let mut local = *st;
    let mut k = local.k;
    let mut exit = Exit::Finished;
    while k < ray.k_end {
        let p = ray.fixed(k);
        let b = [p[0] >> POS_BITS, p[1] >> POS_BITS, p[2] >> POS_BITS];
        let r = [
            b[0].wrapping_sub(g.lo[0]) as u32,
            b[1].wrapping_sub(g.lo[1]) as u32,
            b[2].wrapping_sub(g.lo[2]) as u32,
        ];
        if r[0] >= g.core[0] || r[1] >= g.core[1] || r[2] >= g.core[2] {
            exit = Exit::Leave(b);
            break;
        }
        if let Some((cm, n)) = cells {
            let c = r.map(|v| (v as u64 / CELL) as usize);
            let ci = (c[2] * n[1] as usize + c[1]) * n[0] as usize + c[0];
            if ci != full_cell {
                let mut mask = 0u32;
                for (j, (ch, cl)) in shown.iter().enumerate() {
                    let empty = cm
                        .get(*ch as usize * ncells + ci)
                        .is_some_and(|&m| m <= cl.zero_max);
                    mask |= (!empty as u32) << j;
                }
                if mask == 0 {
                    let clo: [i32; 3] =
                        std::array::from_fn(|a| g.lo[a] + (c[a] as u64 * CELL) as i32);
                    let chi: [i32; 3] = std::array::from_fn(|a| {
                        (clo[a] + CELL as i32).min(g.lo[a] + g.core[a] as i32)
                    });
                    let next = ray.leave_box(k, clo, chi);
                    local.samples += next - k;
                    k = next;
                    continue;
                }
                full_cell = ci;
                active = mask;
            }
        }
        let i = r[0] as usize + r[1] as usize * g.sy + r[2] as usize * g.sz + g.base;
        let w = [p[0] & MASK, p[1] & MASK, p[2] & MASK];
        local.samples += 1;
        k += 1;
        let done = if let Some(proj) = set.projection {
            let mut all = true;
            for (j, c) in set.tables.iter().enumerate() {
                // A channel empty in this cell (s = 0 throughout) cannot raise its maximum;
                // minimum projections never leap cells (their `zero_max` is `i32::MIN`).
                if active & (1 << j) != 0 {
                    // SAFETY: as for emission–absorption below: offset[j] = channel·plane and
                    // i + sz + sy + 1 < plane ≤ the plane's length.
                    let d = unsafe { data.get_unchecked(offset[j]..) };
                    // SAFETY: as above.
                    if let Some(q) = unsafe { I::at(d, i, g.sy, g.sz, w, c.zero_max) } {
                        #[allow(clippy::manual_clamp)]
                        let s = (q * c.scale + c.bias).max(0.0).min(1.0);
                        let t = match proj {
                            ChannelProjection::Max => s,
                            ChannelProjection::Min => 1.0 - s,
                        };
                        let v = slot(&mut local, j);
                        *v = v.max(t);
                    }
                }
                all &= *slot(&mut local, j) >= 1.0;
            }
            all
        } else if let [(_, c)] = shown {
            // SAFETY: b lies in the core, so i + sz + sy + 1 < g.len ≤ plane, and the plane
            // starts at offset[0] with offset[0] + plane ≤ data.len() (as in the scalar
            // kernel; every plane has the padded box's voxels).
            let Some(q) = (unsafe { I::at(&data[offset[0]..], i, g.sy, g.sz, w, c.zero_max) })
            else {
                continue;
            };
            #[allow(clippy::manual_clamp)]
            let s = (q * c.scale + c.bias).max(0.0).min(1.0);
            add_one(c, &mut local, s)
        } else {
            let mut keep = 1.0f32;
            let mut sum_a = 0.0f32;
            let mut sum_c = [0.0f32; 3];
            for (j, c) in set.tables.iter().enumerate() {
                // A channel empty in this cell adds exactly nothing.
                if active & (1 << j) == 0 {
                    continue;
                }
                // SAFETY: offset[j] = channel·plane < data.len() (the channel is below the
                // brick's planes, checked by `for_channels` and `march_channels`).
                let d = unsafe { data.get_unchecked(offset[j]..) };
                // SAFETY: as above, for the plane at offset[j]: i + sz + sy + 1 < plane ≤ d.len().
                let Some(q) = (unsafe { I::at(d, i, g.sy, g.sz, w, c.zero_max) }) else {
                    continue;
                };
                #[allow(clippy::manual_clamp)]
                let s = (q * c.scale + c.bias).max(0.0).min(1.0);
                let e = c.lut.lookup(s);
                keep *= 1.0 - e[0];
                sum_a += e[0];
                sum_c[0] += e[1];
                sum_c[1] += e[2];
                sum_c[2] += e[3];
            }
            if sum_a == 0.0 {
                continue;
            }
            let alpha = 1.0 - keep;
            let f = alpha / sum_a;
            let t = 1.0 - local.a;
            local.c[0] += t * (sum_c[0] * f);
            local.c[1] += t * (sum_c[1] * f);
            local.c[2] += t * (sum_c[2] * f);
            local.a += t * alpha;
            local.a > TERMINATION_ALPHA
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
