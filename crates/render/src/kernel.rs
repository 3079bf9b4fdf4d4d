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
//!
//! With [`Shader::lighting`] the kernel also interpolates central-difference gradients (from
//! the 4×4×4 voxels around the sample, so the brick's halo must be at least 2) and shades
//! each sample that has opacity. Shading is a separate monomorphisation (`LIT`), so the
//! unshaded inner loop is unchanged.

use brickcast_store::{Brick, BrickData, VoxelType};

use crate::ray::{Ray, RayState, POS_BITS};
use crate::shader::{
    Composite, Lighting, LinearGreyOp, MipOp, Shade, Shader, TableGreyOp, TableRgbOp,
};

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
pub(crate) struct Geo {
    pub(crate) lo: [i32; 3],
    pub(crate) core: [u32; 3],
    /// Address of the first core voxel: `halo·(1 + sy + sz)`.
    pub(crate) base: usize,
    pub(crate) sy: usize,
    pub(crate) sz: usize,
    pub(crate) len: usize,
}

impl Geo {
    pub(crate) fn of(b: &Brick) -> Geo {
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
///
/// # Panics
/// If the shader has [`Shader::lighting`] and the brick's halo is below 2 (callers check the
/// store's halo first and report it).
pub fn march(ray: &Ray, st: &mut RayState, b: &Brick, shader: &Shader) -> Exit {
    let g = Geo::of(b);
    macro_rules! by_shade {
        ($data:expr, $interp:ident, $lit:expr, $lc:expr) => {
            match &shader.shade {
                Shade::LinearGrey => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, shader, &LinearGreyOp, $lc)
                }
                Shade::TableGrey(l) => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, shader, &TableGreyOp(l), $lc)
                }
                Shade::TableRgb(l) => {
                    run::<$interp, _, $lit>(ray, st, $data, &g, shader, &TableRgbOp(l), $lc)
                }
                Shade::Mip => run::<$interp, _, $lit>(ray, st, $data, &g, shader, &MipOp, $lc),
            }
        };
    }
    macro_rules! by_type {
        ($lit:expr, $lc:expr) => {
            match &b.data {
                BrickData::U8(d) => by_shade!(d, InterpU8, $lit, $lc),
                BrickData::U16(d) => by_shade!(d, InterpU16, $lit, $lc),
                BrickData::I16(d) => by_shade!(d, InterpI16, $lit, $lc),
                BrickData::F32(d) => by_shade!(d, InterpF32, $lit, $lc),
            }
        };
    }
    match &shader.lighting {
        None => by_type!(false, &LightCtx::NONE),
        Some(l) => {
            assert!(
                b.halo >= 2,
                "gradient shading needs bricks with a halo of at least 2 (this one has {})",
                b.halo
            );
            let lc = LightCtx {
                lighting: *l,
                dir: l.light_dir(ray.d),
            };
            by_type!(true, &lc)
        }
    }
}

/// What the shaded kernel needs per ray: the lighting and the ray's unit world direction.
#[derive(Clone, Copy, Debug)]
struct LightCtx {
    lighting: Lighting,
    dir: [f32; 3],
}

impl LightCtx {
    /// Passed to the unshaded kernel, which never reads it.
    const NONE: LightCtx = LightCtx {
        lighting: Lighting {
            ka: 0.0,
            kd: 0.0,
            ks: 0.0,
            shininess: 1.0,
            gradient_scale: [0.0; 3],
            spacing: [0.0; 3],
        },
        dir: [0.0; 3],
    };
}

/// A voxel value as f32, for gradients (exact for the integer types).
trait Voxel: Copy {
    fn f(self) -> f32;
}
impl Voxel for u8 {
    #[inline(always)]
    fn f(self) -> f32 {
        self as f32
    }
}
impl Voxel for u16 {
    #[inline(always)]
    fn f(self) -> f32 {
        self as f32
    }
}
impl Voxel for i16 {
    #[inline(always)]
    fn f(self) -> f32 {
        self as f32
    }
}
impl Voxel for f32 {
    #[inline(always)]
    fn f(self) -> f32 {
        self
    }
}

/// The voxel-space gradient at a sample: at each of the eight corners (order as in
/// [`neighbours`]) the central differences `V[+1] − V[−1]` along x, y and z, in f32, then
/// each component interpolated trilinearly in f32 with weights `w/256` (as f32 voxels are).
///
/// # Safety
/// The base voxel at address `i` has local coordinates in `1..=padded−3` on every axis, so
/// that every address `i + ox + oy·sy + oz·sz` with each offset in `−1..=2` lies in `d`. A
/// halo of at least 2 and a base voxel in the core guarantee this.
#[inline(always)]
unsafe fn gradient<T: Voxel>(d: &[T], i: usize, sy: usize, sz: usize, w: [i32; 3]) -> [f32; 3] {
    // SAFETY: every address below is i + ox + oy·sy + oz·sz with each o in −1..=2, in bounds
    // by the caller's guarantee.
    let v = |a: usize| unsafe { d.get_unchecked(a) }.f();
    let mut g = [[0.0f32; 8]; 3];
    #[allow(clippy::needless_range_loop)] // c is a corner's bit pattern, not just an index
    for c in 0..8 {
        let a = i + (c & 1) + ((c >> 1) & 1) * sy + ((c >> 2) & 1) * sz;
        g[0][c] = v(a + 1) - v(a - 1);
        g[1][c] = v(a + sy) - v(a - sy);
        g[2][c] = v(a + sz) - v(a - sz);
    }
    [tri_float(g[0], w), tri_float(g[1], w), tri_float(g[2], w)]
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
    type T: Voxel;
    /// Interpolated value at base address `i` with weights `w` (in 1/256), or `None` when all
    /// eight corners are at most `zero_max` — the sample is then exactly transparent
    /// ([`Shader::zero_max`]) and need not be interpolated.
    ///
    /// # Safety
    /// `i + sz + sy + 1 < d.len()`.
    unsafe fn at(
        d: &[Self::T],
        i: usize,
        sy: usize,
        sz: usize,
        w: [i32; 3],
        zero_max: i32,
    ) -> Option<f32>;
}

macro_rules! interp_int {
    ($name:ident, $t:ty, $shift:expr) => {
        struct $name;
        impl Interp for $name {
            type T = $t;
            #[inline(always)]
            unsafe fn at(
                d: &[$t],
                i: usize,
                sy: usize,
                sz: usize,
                w: [i32; 3],
                zero_max: i32,
            ) -> Option<f32> {
                // SAFETY: forwarded from the caller.
                let n = unsafe { neighbours(d, i, sy, sz) }.map(|v| v as i32);
                let m = n[0]
                    .max(n[1])
                    .max(n[2])
                    .max(n[3])
                    .max(n[4].max(n[5]).max(n[6].max(n[7])));
                if m <= zero_max {
                    return None;
                }
                Some(tri_fixed::<$shift>(n, w) as f32)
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
    unsafe fn at(
        d: &[f32],
        i: usize,
        sy: usize,
        sz: usize,
        w: [i32; 3],
        _zero_max: i32,
    ) -> Option<f32> {
        // SAFETY: forwarded from the caller.
        let n = unsafe { neighbours(d, i, sy, sz) };
        let inv = 1.0 / (1 << POS_BITS) as f32;
        let (wx, wy, wz) = (w[0] as f32 * inv, w[1] as f32 * inv, w[2] as f32 * inv);
        let l = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let c0 = l(l(n[0], n[1], wx), l(n[2], n[3], wx), wy);
        let c1 = l(l(n[4], n[5], wx), l(n[6], n[7], wx), wy);
        Some(l(c0, c1, wz))
    }
}

/// The kernel's inner loop; `LIT` adds gradient shading with `lc` (unread otherwise).
#[inline(always)]
fn run<I: Interp, C: Composite, const LIT: bool>(
    ray: &Ray,
    st: &mut RayState,
    data: &[I::T],
    g: &Geo,
    shader: &Shader,
    op: &C,
    lc: &LightCtx,
) -> Exit {
    // The addressing below stays inside the padded box only if the data fills it.
    assert!(
        data.len() >= g.len,
        "brick data shorter than its padded box"
    );
    const MASK: i32 = (1 << POS_BITS) - 1;
    let (scale, bias, zero_max) = (shader.scale, shader.bias, shader.zero_max);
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
        let w = [p[0] & MASK, p[1] & MASK, p[2] & MASK];
        // Counts every sample visited, interpolated or skipped.
        local.samples += 1;
        let Some(q) = (unsafe { I::at(data, i, g.sy, g.sz, w, zero_max) }) else {
            // Exactly transparent: adding it would change no bit of the ray's state.
            k += 1;
            continue;
        };
        // max/min rather than clamp: a NaN value (f32 volumes) must become 0, not NaN.
        #[allow(clippy::manual_clamp)]
        let s = (q * scale + bias).max(0.0).min(1.0);
        k += 1;
        let done = if LIT {
            op.add_lit(&mut local, s, || {
                // SAFETY: the halo is at least 2 (checked in `march`) and b lies in the core,
                // so each local coordinate of b is in halo..halo+core, i.e. in
                // 2..=padded−3, and every address `gradient` reads is in the padded box.
                let grad = unsafe { gradient(data, i, g.sy, g.sz, w) };
                lc.lighting.factors(grad, lc.dir)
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

// ---------------------------------------------------------------------------------------------
// Benchmark-only kernel variants (paper §3.1, Table 1). The default kernel above is untouched:
// [`march_variant`] with the default [`KernelVariant`] calls [`march`] itself.

/// Switches for the paper's Table 1 ablations. The default (all `false`) is the production
/// kernel: fixed-point interpolation, fixed-offset neighbour addresses, 16×16 ray tiles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct KernelVariant {
    /// Interpolate integer voxels in `f32` (weights `w/256` as floats) instead of fixed point.
    /// The result is scaled by `2^value_shift` so the shader is unchanged; f32 volumes are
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

#[inline(always)]
fn tri_float(n: [f32; 8], w: [i32; 3]) -> f32 {
    let inv = 1.0 / (1 << POS_BITS) as f32;
    let (wx, wy, wz) = (w[0] as f32 * inv, w[1] as f32 * inv, w[2] as f32 * inv);
    let l = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let c0 = l(l(n[0], n[1], wx), l(n[2], n[3], wx), wy);
    let c1 = l(l(n[4], n[5], wx), l(n[6], n[7], wx), wy);
    l(c0, c1, wz)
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
/// other variants are unshaded: they ignore [`Shader::lighting`].
pub fn march_variant(
    ray: &Ray,
    st: &mut RayState,
    b: &Brick,
    shader: &Shader,
    variant: KernelVariant,
) -> Exit {
    if variant.is_default_kernel() {
        return march(ray, st, b, shader);
    }
    let g = Geo::of(b);
    let halo = b.halo as usize;
    macro_rules! by_shade {
        ($data:expr, $interp:ident, $fl:expr, $ga:expr) => {
            match &shader.shade {
                Shade::LinearGrey => {
                    run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, halo, shader, &LinearGreyOp)
                }
                Shade::TableGrey(l) => {
                    run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, halo, shader, &TableGreyOp(l))
                }
                Shade::TableRgb(l) => {
                    run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, halo, shader, &TableRgbOp(l))
                }
                Shade::Mip => {
                    run_v::<$interp, _, $fl, $ga>(ray, st, $data, &g, halo, shader, &MipOp)
                }
            }
        };
    }
    macro_rules! by_switch {
        ($data:expr, $interp:ident) => {
            match (variant.float_interp, variant.generic_addressing) {
                (true, true) => by_shade!($data, $interp, true, true),
                (true, false) => by_shade!($data, $interp, true, false),
                (false, true) => by_shade!($data, $interp, false, true),
                (false, false) => by_shade!($data, $interp, false, false),
            }
        };
    }
    match &b.data {
        BrickData::U8(d) => by_switch!(d, InterpU8),
        BrickData::U16(d) => by_switch!(d, InterpU16),
        BrickData::I16(d) => by_switch!(d, InterpI16),
        BrickData::F32(d) => by_switch!(d, InterpF32),
    }
}

/// [`run`] with the interpolation and addressing switches as const parameters.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_v<I: VariantInterp, C: Composite, const FL: bool, const GA: bool>(
    ray: &Ray,
    st: &mut RayState,
    data: &[I::T],
    g: &Geo,
    halo: usize,
    shader: &Shader,
    op: &C,
) -> Exit {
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
            // SAFETY: as in `run`: b lies in the core, so i + sz + sy + 1 < data.len().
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
    grid: &brickcast_store::BrickGrid,
    bricks: &(impl crate::BrickSet + ?Sized),
    shader: &Shader,
    variant: KernelVariant,
) -> Option<u64> {
    if st.finished(ray) {
        return None;
    }
    let mut next = {
        let p = ray.fixed(st.k);
        crate::owner_index(grid, [p[0] >> POS_BITS, p[1] >> POS_BITS, p[2] >> POS_BITS])
    };
    loop {
        let b = bricks.brick(next)?;
        match march_variant(ray, st, b, shader, variant) {
            Exit::Finished => return None,
            Exit::Leave(v) => next = crate::owner_index(grid, v),
        }
    }
}

/// [`crate::render_resident`] with the switches of `variant` (benchmark only). Work is handed
/// to the threads of the current rayon pool in 16×16 tiles, or in whole rows with
/// `row_order`. Returns the image, the counters, and the missing bricks (sorted, deduplicated).
pub fn render_resident_variant(
    view: &crate::View,
    grid: &brickcast_store::BrickGrid,
    bricks: &(impl crate::BrickSet + ?Sized),
    shader: &Shader,
    variant: KernelVariant,
) -> (crate::Image, crate::RenderCounters, Vec<u64>) {
    use rayon::prelude::*;
    let ch = shader.channels();
    let (w, h) = (view.width, view.height);
    let tile = crate::TILE;
    // Work units: rectangles (x0, y0, width, height).
    let units: Vec<(u32, u32, u32, u32)> = if variant.row_order {
        (0..h).map(|y| (0, y, w, 1)).collect()
    } else {
        (0..h.div_ceil(tile))
            .flat_map(|ty| {
                (0..w.div_ceil(tile)).map(move |tx| {
                    let (x0, y0) = (tx * tile, ty * tile);
                    (x0, y0, tile.min(w - x0), tile.min(h - y0))
                })
            })
            .collect()
    };
    let results: Vec<(Vec<f32>, crate::RenderCounters, Vec<u64>)> = units
        .par_iter()
        .map(|&(x0, y0, tw, th)| {
            let mut buf = vec![0.0f32; (tw * th) as usize * ch];
            let mut counters = crate::RenderCounters::default();
            let mut missing = Vec::new();
            for py in 0..th {
                for px in 0..tw {
                    let ray = view.ray(x0 + px, y0 + py);
                    let mut st = RayState::new(&ray);
                    if let Some(m) = advance_variant(&ray, &mut st, grid, bricks, shader, variant) {
                        missing.push(m);
                    }
                    counters.rays += 1;
                    counters.samples += st.samples as u64;
                    let o = (py * tw + px) as usize * ch;
                    crate::store_pixel(&mut buf[o..o + ch], &st, shader);
                }
            }
            (buf, counters, missing)
        })
        .collect();
    let mut image = crate::Image::new(w, h, ch);
    let mut total = crate::RenderCounters::default();
    let mut missing = Vec::new();
    for (&(x0, y0, tw, th), (buf, c, m)) in units.iter().zip(results) {
        for py in 0..th {
            let src = &buf[(py * tw) as usize * ch..((py + 1) * tw) as usize * ch];
            let dst = ((y0 + py) * w + x0) as usize * ch;
            image.data[dst..dst + src.len()].copy_from_slice(src);
        }
        total.rays += c.rays;
        total.samples += c.samples;
        missing.extend(m);
    }
    missing.sort_unstable();
    missing.dedup();
    (image, total, missing)
}

#[cfg(test)]
mod variant_tests {
    use std::sync::atomic::AtomicBool;

    use brickcast_store::{write_store, MemStorage, Phantom, Store, VoxelType, WriteOptions};

    use super::KernelVariant;
    use crate::*;

    fn render_all(ty: VoxelType, view: [f64; 3]) -> Vec<(KernelVariant, Image, Image)> {
        let mut out = std::io::Cursor::new(Vec::new());
        write_store(
            &mut out,
            "p".as_ref(),
            &mut Phantom::new([48, 40, 36], ty, 3),
            WriteOptions { brick: 8, halo: 1 },
            &mut |_, _| {},
            &AtomicBool::new(false),
        )
        .unwrap();
        let store = Store::from_storage(MemStorage::new("p", out.into_inner())).unwrap();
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
            let shader =
                Shader::new(&TransferFunction::Linear, range, comp, 1.0, h.voxel_type).unwrap();
            let (base, _, m) = render_resident(&v, store.grid(), &bricks, &shader);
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
                            render_resident_variant(&v, store.grid(), &bricks, &shader, var);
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
