//! Benchmark-only kernel variants: the ablations of the paper's Table 1 (§3.1), compiled only
//! with the `variants` feature. The default kernel is untouched: [`march_variant`] with the
//! default [`KernelVariant`] calls [`crate::march`] itself.

use brickcast_store::{Brick, BrickData, BrickGrid};
use rayon::prelude::*;

use crate::brick_set::{next_owner, owner_index, BrickSet};
use crate::camera::View;
use crate::classifier::{Classification, Classifier};
use crate::composite::{Composite, LinearGreyOp, MipOp, TableGreyOp, TableRgbOp};
use crate::fixed_point::{tri_fixed, tri_float};
use crate::geometry::Geo;
use crate::image::Image;
use crate::interp::{neighbours, InterpF32, InterpI16, InterpU16, InterpU8};
use crate::ray::Exit;
use crate::ray::{Ray, RayState, POS_BITS};
use crate::resident::{assemble, store_pixel, tiles, RenderCounters, TILE};
use crate::scalar::march;

/// Switches for the paper's Table 1 ablations. The default (all `false`) is the production
/// kernel: fixed-point interpolation, fixed-offset neighbour addresses, 16×16 ray tiles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct KernelVariant {
    /// Interpolate integer voxels in `f32` (weights `w/256` as floats) instead of fixed point.
    /// The result is scaled by `2^value_shift` so the classifier is unchanged; f32 volumes are
    /// interpolated in float either way.
    pub float_interp: bool,
    /// Compute each of the eight neighbour addresses from its own (x, y, z) with the full
    /// `x + y·sy + z·sz` formula and bounds-checked indexing, instead of fixed offsets from
    /// the base address with unchecked loads.
    pub generic_addressing: bool,
    /// [`render_resident_variant`] only: hand out whole image rows (rays in row order), not
    /// 16×16 ray tiles.
    pub row_order: bool,
}

impl KernelVariant {
    /// Whether the per-sample kernel is the default one.
    pub fn is_default_kernel(&self) -> bool {
        !self.float_interp && !self.generic_addressing
    }
}

/// Interpolation from the eight neighbour values, in fixed point or in float.
trait VariantInterp {
    type T: Copy;
    fn fixed(n: [Self::T; 8], w: [i32; 3]) -> f32;
    fn float(n: [Self::T; 8], w: [i32; 3]) -> f32;
}

macro_rules! variant_int {
    ($name:ident, $t:ty, $shift:expr) => {
        impl VariantInterp for $name {
            type T = $t;
            #[inline(always)]
            fn fixed(n: [$t; 8], w: [i32; 3]) -> f32 {
                tri_fixed::<$shift>(n.map(|v| v as i32), w) as f32
            }
            #[inline(always)]
            fn float(n: [$t; 8], w: [i32; 3]) -> f32 {
                tri_float(n.map(|v| v as f32), w) * (1u32 << $shift) as f32
            }
        }
    };
}
variant_int!(InterpU8, u8, 8);
variant_int!(InterpU16, u16, 6);
variant_int!(InterpI16, i16, 6);

impl VariantInterp for InterpF32 {
    type T = f32;
    #[inline(always)]
    fn fixed(n: [f32; 8], w: [i32; 3]) -> f32 {
        tri_float(n, w)
    }
    #[inline(always)]
    fn float(n: [f32; 8], w: [i32; 3]) -> f32 {
        tri_float(n, w)
    }
}

/// The eight neighbours of local voxel `l`, each address computed from its own coordinates,
/// with bounds-checked loads (what a straightforward generic implementation does).
#[inline(always)]
fn neighbours_generic<T: Copy>(d: &[T], l: [usize; 3], sy: usize, sz: usize) -> [T; 8] {
    let at = |x: usize, y: usize, z: usize| d[x + y * sy + z * sz];
    let [x, y, z] = l;
    [
        at(x, y, z),
        at(x + 1, y, z),
        at(x, y + 1, z),
        at(x + 1, y + 1, z),
        at(x, y, z + 1),
        at(x + 1, y, z + 1),
        at(x, y + 1, z + 1),
        at(x + 1, y + 1, z + 1),
    ]
}

/// [`march`] with the switches of `variant`; the default variant is [`march`] itself. The
/// other variants are unshaded (they ignore [`Classifier::shading`]) and take every sample
/// (no skipping of exactly transparent ones).
pub fn march_variant(
    ray: &Ray,
    st: &mut RayState,
    b: &Brick,
    c: &Classifier,
    variant: KernelVariant,
) -> Exit {
    if variant.is_default_kernel() {
        return march(ray, st, b, c);
    }
    let g = Geo::of(b);
    macro_rules! by_case {
        ($data:expr, $interp:ident, $fl:expr, $ga:expr) => {
            match &c.classification {
                Classification::LinearGrey => {
                    run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, c, &LinearGreyOp)
                }
                Classification::TableGrey(l) => {
                    run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, c, &TableGreyOp(l))
                }
                Classification::TableRgb(l) => {
                    run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, c, &TableRgbOp(l))
                }
                Classification::Mip => run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, c, &MipOp),
                // The paper's ablations cover its two modes; the others run the default kernel.
                _ => march(ray, st, b, c),
            }
        };
    }
    macro_rules! by_switch {
        ($data:expr, $interp:ident) => {
            match (variant.float_interp, variant.generic_addressing) {
                (true, true) => by_case!($data, $interp, true, true),
                (true, false) => by_case!($data, $interp, true, false),
                (false, true) => by_case!($data, $interp, false, true),
                (false, false) => by_case!($data, $interp, false, false),
            }
        };
    }
    match b.data() {
        BrickData::U8(d) => by_switch!(d, InterpU8),
        BrickData::U16(d) => by_switch!(d, InterpU16),
        BrickData::I16(d) => by_switch!(d, InterpI16),
        BrickData::F32(d) => by_switch!(d, InterpF32),
    }
}

/// The scalar kernel's loop with the interpolation and addressing switches as const
/// parameters.
#[inline(always)]
fn run_v<I: VariantInterp, C: Composite, const FL: bool, const GA: bool>(
    ray: &Ray,
    st: &mut RayState,
    data: &[I::T],
    g: &Geo,
    c: &Classifier,
    op: &C,
) -> Exit {
    assert!(
        data.len() >= g.len,
        "brick data shorter than its padded box"
    );
    const MASK: i32 = (1 << POS_BITS) - 1;
    let halo = g.halo as usize;
    let (scale, bias) = (c.scale, c.bias);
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
        let n = if GA {
            neighbours_generic(
                data,
                [
                    r[0] as usize + halo,
                    r[1] as usize + halo,
                    r[2] as usize + halo,
                ],
                g.sy,
                g.sz,
            )
        } else {
            let i = r[0] as usize + r[1] as usize * g.sy + r[2] as usize * g.sz + g.base;
            // SAFETY: as in the scalar kernel: b lies in the core, so i + sz + sy + 1 <
            // data.len() (Geo).
            unsafe { neighbours(data, i, g.sy, g.sz) }
        };
        let w = [p[0] & MASK, p[1] & MASK, p[2] & MASK];
        let q = if FL { I::float(n, w) } else { I::fixed(n, w) };
        #[allow(clippy::manual_clamp)]
        let s = (q * scale + bias).max(0.0).min(1.0);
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

/// [`crate::advance`] through [`march_variant`].
pub fn advance_variant(
    ray: &Ray,
    st: &mut RayState,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    c: &Classifier,
    variant: KernelVariant,
) -> Option<u64> {
    if st.finished(ray) {
        return None;
    }
    let mut next = next_owner(ray, st, grid);
    loop {
        let Some(b) = bricks.brick(next) else {
            return Some(next);
        };
        match march_variant(ray, st, b, c, variant) {
            Exit::Finished => return None,
            Exit::Leave(v) => next = owner_index(grid, v),
        }
    }
}

/// [`crate::render_resident`] with the switches of `variant`, one ray at a time (no packets,
/// no skipping). Work is handed to the threads of the current rayon pool in 16×16 tiles, or
/// in whole rows with `row_order`. Returns the image, the counters, and the missing bricks
/// (sorted, deduplicated).
pub fn render_resident_variant(
    view: &View,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    c: &Classifier,
    variant: KernelVariant,
) -> (Image, RenderCounters, Vec<u64>) {
    let ch = c.channels();
    let (w, h) = (view.width, view.height);
    let units = if variant.row_order {
        (0..h).map(|y| (0, y, w, 1)).collect()
    } else {
        tiles(w, h, TILE)
    };
    let results: Vec<(Vec<f32>, RenderCounters, Vec<u64>)> = units
        .par_iter()
        .map(|&(x0, y0, tw, th)| {
            let mut buf = vec![0.0f32; (tw * th) as usize * ch];
            let mut counters = RenderCounters::default();
            let mut missing = Vec::new();
            for py in 0..th {
                for px in 0..tw {
                    let ray = view.ray(x0 + px, y0 + py);
                    let mut st = RayState::new(&ray);
                    if let Some(m) = advance_variant(&ray, &mut st, grid, bricks, c, variant) {
                        missing.push(m);
                    }
                    counters.rays += 1;
                    counters.samples += st.samples as u64;
                    let o = (py * tw + px) as usize * ch;
                    store_pixel(&mut buf[o..o + ch], &st, c);
                }
            }
            (buf, counters, missing)
        })
        .collect();
    assemble(w, h, ch, &units, results)
}

#[cfg(test)]
mod tests {
    use brickcast_store::{store_in_memory, Phantom, VoxelType, WriteOptions};

    use super::KernelVariant;
    use crate::*;

    fn render_all(ty: VoxelType, view: [f64; 3]) -> Vec<(KernelVariant, Image, Image)> {
        let store = store_in_memory(
            "p".as_ref(),
            &mut Phantom::new([48, 40, 36], ty, 3),
            WriteOptions {
                brick: 8,
                halo: 1,
                ..WriteOptions::default()
            },
        )
        .unwrap();
        let bricks: Vec<Option<brickcast_store::Brick>> = (0..store.grid().brick_count())
            .map(|i| store.read_brick(i).ok())
            .collect();
        let h = store.header();
        let cam = Camera {
            width: 61,
            height: 47,
            view,
            ..Camera::default()
        };
        let v = cam.view(h.dims, h.spacing).unwrap();
        let range = ValueRange::default_for(h.value_min, h.value_max);
        let mut results = Vec::new();
        for comp in [Compositing::EmissionAbsorption, Compositing::Mip] {
            let c =
                Classifier::new(&TransferFunction::Linear, range, comp, 1.0, h.voxel_type).unwrap();
            let opts = KernelOptions::default();
            let (base, _, m) = render_resident(&v, store.grid(), &bricks, &c, &opts);
            assert!(m.is_empty());
            for float_interp in [false, true] {
                for generic_addressing in [false, true] {
                    for row_order in [false, true] {
                        let var = KernelVariant {
                            float_interp,
                            generic_addressing,
                            row_order,
                        };
                        let (img, _, m) =
                            render_resident_variant(&v, store.grid(), &bricks, &c, var);
                        assert!(m.is_empty());
                        results.push((var, base.clone(), img));
                    }
                }
            }
        }
        results
    }

    #[test]
    fn variants_match_the_default_kernel() {
        for ty in [VoxelType::U8, VoxelType::U16] {
            for view in [[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.3, -0.8, 0.4]] {
                for (var, base, img) in render_all(ty, view) {
                    assert_eq!(base.data.len(), img.data.len());
                    if var.float_interp {
                        // Within one grey level (of 255) of the fixed-point kernel.
                        let worst = base
                            .data
                            .iter()
                            .zip(&img.data)
                            .map(|(a, b)| (a - b).abs() * 255.0)
                            .fold(0.0f32, f32::max);
                        assert!(worst <= 1.0, "{ty:?} {view:?} {var:?}: {worst} grey levels");
                    } else {
                        // Addressing and work order do not change a single bit.
                        assert!(
                            base.data
                                .iter()
                                .zip(&img.data)
                                .all(|(a, b)| a.to_bits() == b.to_bits()),
                            "{ty:?} {view:?} {var:?}: not bit-identical"
                        );
                    }
                }
            }
        }
    }
}
