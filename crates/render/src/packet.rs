//! The SIMD packet kernel: many rays through one brick at once, one ray per vector lane.
//!
//! A brick is marched by a packet of 8 (AVX2) or 16 (AVX-512) lanes. Each lane holds its own
//! ray and its own sample index, so lanes never need to stay in lockstep: when a lane's ray
//! leaves the brick, finishes or becomes opaque, the lane is written back and refilled with the
//! next ray waiting on the brick. Rays therefore travel brick by brick ([`advance_all`]), which
//! is how the data-driven mode already schedules them.
//!
//! **Exactness.** Every lane performs, in order, the same IEEE-754 single-precision and 32-bit
//! integer operations as the scalar kernel ([`crate::march`]): the position `o + k·d` (no fused
//! multiply-add), the 24.8 conversion, the fixed-point trilinear interpolation, `s`, the table
//! lookup and the compositing step. Vector `add/mul/max/min` round exactly like scalar ones, so
//! images are bit-identical to the scalar kernel. Lanes whose eight corners are all at most
//! [`Shader::zero_max`] are composited anyway when other lanes need the packet: such a sample
//! adds exactly zero (that is what `zero_max` means), so the state is unchanged bit for bit.
//!
//! **Loads.** Neighbours come from 32-bit gathers that fetch two x-adjacent voxels at once: for
//! 16-bit voxels the four bytes at voxel `i` hold `v[i]` and `v[i+1]`; for 8-bit voxels the
//! gather starts two bytes early (`i − 2`, so it never reads past the brick's last voxel) and
//! `v[i]`, `v[i+1]` are its upper two bytes. Four gathers give the eight corners. Bricks without
//! a halo (`i − 2` could precede the data) and `f32` volumes use the scalar kernel.
//!
//! **Empty cells.** Bricks whose index minimum is exactly transparent get per-8³-cell maxima
//! ([`Brick::cell_max`]). A packet looks each lane's cell up in a bit table; when every live
//! lane is in an empty cell it loads nothing, and a lane in an empty cell leaps ahead by an f32
//! estimate of the samples left in its cell (less one of margin). The landing is checked
//! exactly on the next iteration — same cell, so by monotonicity every sample passed over was
//! in it — and a lane that landed elsewhere goes back and steps. The scalar kernel leaps with
//! the exact [`Ray::leave_box`] instead (see `route`).
//!
//! **Lane protocol.** `valid`: lanes holding a ray; `act`: lanes whose ray is still inside the
//! brick and has samples left; `term_bits`: lanes that became opaque (they keep stepping but
//! composite nothing, so opacity never feeds the positions and loads of the next iteration).
//! The inner loop runs until every valid lane has stopped, or while rays wait, until
//! `REFILL_AT` have; then stopped lanes are written back and refilled in one pass.

use brickcast_store::{Brick, BrickData, BrickGrid, CELL};

use crate::kernel::{march, Exit, Geo};
use crate::ray::{Ray, RayState, POS_BITS};
use crate::resident::{owner_index, skip_brick, BrickSet};
use crate::shader::{Shade, Shader};

/// Which kernel marches rays: the closed set of instruction sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Simd {
    /// The best this CPU supports.
    #[default]
    Auto,
    /// One ray at a time ([`crate::march`]); the reference for the others.
    Scalar,
    /// Packets of 8 rays (x86-64 AVX2).
    Avx2,
    /// Packets of 16 rays (x86-64 AVX-512F).
    Avx512,
}

impl Simd {
    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Simd::Auto | Simd::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The kernel that actually runs: `Auto` becomes the widest available one; an explicit
    /// choice this CPU cannot run falls back to `Scalar` (never to undefined behaviour).
    pub fn resolve(self) -> Simd {
        match self {
            Simd::Auto => [Simd::Avx512, Simd::Avx2]
                .into_iter()
                .find(|s| s.available())
                .unwrap_or(Simd::Scalar),
            s if s.available() => s,
            _ => Simd::Scalar,
        }
    }

    /// Rays per packet.
    pub fn lanes(self) -> usize {
        match self.resolve() {
            Simd::Avx512 => 16,
            Simd::Avx2 => 8,
            _ => 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Simd::Auto => "auto",
            Simd::Scalar => "scalar",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }
}

impl std::str::FromStr for Simd {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Simd::Auto),
            "scalar" => Ok(Simd::Scalar),
            "avx2" => Ok(Simd::Avx2),
            "avx512" => Ok(Simd::Avx512),
            o => Err(format!(
                "unknown kernel `{o}` (expected auto, scalar, avx2 or avx512)"
            )),
        }
    }
}

impl Shader {
    /// The kernel that marches rays of a volume of type `ty` with this shader: the packet
    /// kernel of [`Shader::simd`] (resolved against this CPU), or scalar for gradient shading
    /// and `f32` volumes, which only the scalar kernel implements.
    pub fn kernel(&self, ty: brickcast_store::VoxelType) -> Simd {
        if ty == brickcast_store::VoxelType::F32 {
            Simd::Scalar
        } else {
            self.packet_kernel()
        }
    }

    /// The packet kernel for integer voxels, or `Scalar` when none runs (no SIMD on this CPU,
    /// or gradient shading).
    fn packet_kernel(&self) -> Simd {
        if self.lighting.is_some() {
            Simd::Scalar
        } else {
            self.simd.resolve()
        }
    }
}

/// What [`route`] does with the empty cells of resident bricks, decided once per call of
/// [`advance_all`].
#[derive(Clone, Copy, PartialEq, Eq)]
enum Cells {
    /// No cell skipping (switched off, or no value classifies as exactly transparent).
    Off,
    /// Compute the cell maxima the packet kernel uses; packets skip loads and leap per lane.
    Mark,
    /// Compute them and leap from cell to cell (the scalar kernel).
    Leap,
}

impl Cells {
    fn of(shader: &Shader) -> Cells {
        if !shader.skip_cells || shader.zero_max == i32::MIN {
            Cells::Off
        } else if shader.packet_kernel() == Simd::Scalar {
            Cells::Leap
        } else {
            Cells::Mark
        }
    }
}

/// A ray being advanced by [`advance_all`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tracked {
    pub ray: Ray,
    pub st: RayState,
    /// After [`advance_all`]: the non-resident brick the ray needs next, or `None` when it has
    /// finished.
    pub next: Option<u64>,
}

impl Tracked {
    /// A ray about to take its first sample.
    pub fn new(ray: Ray) -> Tracked {
        Tracked::resume(ray, RayState::new(&ray))
    }

    /// A ray that continues from `st`.
    pub fn resume(ray: Ray, st: RayState) -> Tracked {
        Tracked {
            ray,
            st,
            next: None,
        }
    }
}

/// Reusable buffers of [`advance_all`] (so a hot loop allocates nothing).
#[derive(Debug, Default)]
pub struct Scratch {
    pending: Vec<u32>,
    rest: Vec<u32>,
    group: Vec<u32>,
    exits: Vec<(u32, Exit)>,
}

/// The brick a ray needs from brick `b` on, moving it past transparent bricks; `None` when it
/// has no samples left.
fn resolve(
    t: &mut Tracked,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    mut b: u64,
) -> Option<u64> {
    while bricks.transparent(b) {
        b = skip_brick(&t.ray, &mut t.st, grid, b)?;
    }
    Some(b)
}

/// Moves a ray that is at a sample in brick `b` past the brick's empty cells (cells whose
/// every sample is exactly transparent: [`Brick::cell_max`] at most [`Shader::zero_max`]),
/// leaping from cell to cell with [`Ray::leave_box`]; the scalar kernel's empty-space
/// skipping. Returns the brick the ray is in afterwards (`b` itself when it stopped at a
/// sample that may contribute), or `None` when it has no samples left.
fn leap_cells(t: &mut Tracked, grid: &BrickGrid, b: &Brick, zero_max: i32) -> Option<u64> {
    let lo = b.bbox.core_origin.map(|v| v as i32);
    let hi: [i32; 3] = std::array::from_fn(|a| (b.bbox.core_origin[a] + b.bbox.core[a]) as i32);
    let n = b.cell_counts();
    let cells = b.cell_max();
    loop {
        if t.st.k >= t.ray.k_end {
            return None;
        }
        let p = t.ray.fixed(t.st.k);
        let v = [p[0] >> POS_BITS, p[1] >> POS_BITS, p[2] >> POS_BITS];
        if (0..3).any(|a| v[a] < lo[a] || v[a] >= hi[a]) {
            return Some(owner_index(grid, v));
        }
        let c: [u64; 3] = std::array::from_fn(|a| (v[a] - lo[a]) as u64 / CELL);
        match cells.get(((c[2] * n[1] + c[1]) * n[0] + c[0]) as usize) {
            Some(&m) if m <= zero_max => {}
            _ => return Some(b.index),
        }
        let clo: [i32; 3] = std::array::from_fn(|a| lo[a] + (c[a] * CELL) as i32);
        let chi: [i32; 3] = std::array::from_fn(|a| (clo[a] + CELL as i32).min(hi[a]));
        let k = t.ray.leave_box(t.st.k, clo, chi);
        // Leapt samples count as visited, like the samples packets step through.
        t.st.samples += k - t.st.k;
        t.st.k = k;
    }
}

/// The brick a ray needs from brick `b` on: past transparent bricks and, for the scalar
/// kernel, past the empty cells of resident bricks; `None` when it has no samples left.
///
/// Cell maxima cost a pass over the brick (about 20 µs for 34³ voxels), so they are computed
/// only for bricks whose minimum (from the index) is exactly transparent: bricks inside the
/// object pay nothing. The packet kernel uses the maxima to skip loads and leap per lane.
fn route(
    t: &mut Tracked,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    cells: Cells,
    zero_max: i32,
    mut b: u64,
) -> Option<u64> {
    loop {
        b = resolve(t, grid, bricks, b)?;
        let Some(brick) = bricks.brick(b) else {
            return Some(b);
        };
        // Only bricks holding some exactly transparent value can have empty cells.
        if cells == Cells::Off || brick.min > zero_max as f64 {
            return Some(b);
        }
        brick.cell_max();
        // Packets step through empty cells cheaply (loads skipped); leaping pays only for the
        // scalar kernel.
        if cells == Cells::Mark {
            return Some(b);
        }
        let nb = leap_cells(t, grid, brick, zero_max)?;
        if nb == b {
            return Some(b);
        }
        b = nb;
    }
}

/// Advances every ray in `items` through resident bricks until it finishes or needs a brick
/// that is not resident, like [`crate::advance`] on each ray (and with bit-identical results),
/// but brick by brick so that each brick is marched by packets of rays.
pub fn advance_all(
    items: &mut [Tracked],
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    shader: &Shader,
    scratch: &mut Scratch,
) {
    let Scratch {
        pending,
        rest,
        group,
        exits,
    } = scratch;
    pending.clear();
    let cells = Cells::of(shader);
    for (i, t) in items.iter_mut().enumerate() {
        t.next = if t.st.finished(&t.ray) {
            None
        } else {
            let p = t.ray.fixed(t.st.k);
            let b = owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8]);
            route(t, grid, bricks, cells, shader.zero_max, b)
        };
        if let Some(b) = t.next {
            if bricks.brick(b).is_some() {
                pending.push(i as u32);
            }
        }
    }
    while let Some(&first) = pending.first() {
        let Some(b) = items[first as usize].next else {
            unreachable!("pending rays need a brick")
        };
        group.clear();
        rest.clear();
        for &i in pending.iter() {
            if items[i as usize].next == Some(b) {
                group.push(i);
            } else {
                rest.push(i);
            }
        }
        let Some(brick) = bricks.brick(b) else {
            unreachable!("pending rays need a resident brick")
        };
        exits.clear();
        march_group(items, group, brick, shader, exits);
        for &(i, e) in exits.iter() {
            let t = &mut items[i as usize];
            t.next = match e {
                Exit::Finished => None,
                Exit::Leave(v) => route(
                    t,
                    grid,
                    bricks,
                    cells,
                    shader.zero_max,
                    owner_index(grid, v),
                ),
            };
            if let Some(nb) = t.next {
                if bricks.brick(nb).is_some() {
                    rest.push(i);
                }
            }
        }
        std::mem::swap(pending, rest);
    }
}

/// Marches the rays `ids` through brick `b`, pushing `(id, exit)` for each as it leaves.
pub fn march_group(
    items: &mut [Tracked],
    ids: &[u32],
    b: &Brick,
    shader: &Shader,
    exits: &mut Vec<(u32, Exit)>,
) {
    // The 8-bit gather reads from two bytes before the base voxel, which a halo provides.
    #[cfg(target_arch = "x86_64")]
    {
        let simd = shader.packet_kernel();
        if simd != Simd::Scalar && b.halo >= 1 && ids.len() > 1 {
            if let Some(()) = x86::march(simd, items, ids, b, shader, exits) {
                return;
            }
        }
    }
    for &i in ids {
        let t = &mut items[i as usize];
        let e = march(&t.ray, &mut t.st, b, shader);
        exits.push((i, e));
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    /// Voxel type codes of the packet kernels' const parameter.
    const U8: u8 = 0;
    const U16: u8 = 1;
    const I16: u8 = 2;
    /// Shade codes.
    const LINEAR: u8 = 0;
    const TGREY: u8 = 1;
    const TRGB: u8 = 2;
    const MIP: u8 = 3;

    /// Runs the packet kernel for `simd` (which the CPU supports); `None` when the brick's
    /// voxel type has no packet kernel.
    pub(super) fn march(
        simd: Simd,
        items: &mut [Tracked],
        ids: &[u32],
        b: &Brick,
        shader: &Shader,
        exits: &mut Vec<(u32, Exit)>,
    ) -> Option<()> {
        let g = Geo::of(b);
        let (ptr, len, ty) = match &b.data {
            BrickData::U8(d) => (d.as_ptr(), d.len(), U8),
            BrickData::U16(d) => (d.as_ptr().cast::<u8>(), d.len(), U16),
            BrickData::I16(d) => (d.as_ptr().cast::<u8>(), d.len(), I16),
            BrickData::F32(_) => return None,
        };
        // The addressing stays inside the padded box only if the data fills it.
        assert!(len >= g.len, "brick data shorter than its padded box");
        let (sh, lut) = match &shader.shade {
            Shade::LinearGrey => (LINEAR, std::ptr::null()),
            Shade::TableGrey(l) => (TGREY, l.entries.as_ptr().cast::<f32>()),
            Shade::TableRgb(l) => (TRGB, l.entries.as_ptr().cast::<f32>()),
            Shade::Mip => (MIP, std::ptr::null()),
        };
        let mut k = Kernel {
            data: ptr,
            g,
            scale: shader.scale,
            bias: shader.bias,
            zero_max: shader.zero_max,
            lut,
            cells: [0; 16],
            cell_n: [0; 2],
            use_cells: false,
        };
        // Empty cells of bricks whose maxima exist (see `route`), if they fit the packet's
        // table: 32 cells per lane.
        if let (true, Some(cm)) = (
            shader.skip_cells && shader.zero_max != i32::MIN,
            b.cells.get(),
        ) {
            if cm.len() <= 32 * simd.lanes() {
                for (c, &m) in cm.iter().enumerate() {
                    if m <= shader.zero_max {
                        k.cells[c / 32] |= 1 << (c % 32);
                    }
                }
                let n = b.cell_counts();
                k.cell_n = [n[0] as i32, (n[0] * n[1]) as i32];
                k.use_cells = k.cells.iter().any(|&w| w != 0);
            }
        }
        macro_rules! go {
            ($m:ident) => {
                match (ty, sh) {
                    (U8, LINEAR) => $m::run::<U8, LINEAR>(&k, items, ids, exits),
                    (U8, TGREY) => $m::run::<U8, TGREY>(&k, items, ids, exits),
                    (U8, TRGB) => $m::run::<U8, TRGB>(&k, items, ids, exits),
                    (U8, _) => $m::run::<U8, MIP>(&k, items, ids, exits),
                    (U16, LINEAR) => $m::run::<U16, LINEAR>(&k, items, ids, exits),
                    (U16, TGREY) => $m::run::<U16, TGREY>(&k, items, ids, exits),
                    (U16, TRGB) => $m::run::<U16, TRGB>(&k, items, ids, exits),
                    (U16, _) => $m::run::<U16, MIP>(&k, items, ids, exits),
                    (_, LINEAR) => $m::run::<I16, LINEAR>(&k, items, ids, exits),
                    (_, TGREY) => $m::run::<I16, TGREY>(&k, items, ids, exits),
                    (_, TRGB) => $m::run::<I16, TRGB>(&k, items, ids, exits),
                    (_, _) => $m::run::<I16, MIP>(&k, items, ids, exits),
                }
            };
        }
        // SAFETY: `simd` was resolved against the running CPU (Simd::resolve), so the target
        // features the kernels are compiled for are present; `k` describes a brick whose data
        // fills its padded box (asserted above) and whose halo is at least 1 (checked by the
        // caller), and `lut` points at the shader's table (LUT_SIZE + 1 entries) when a table
        // shade is used.
        unsafe {
            match simd {
                Simd::Avx512 => go!(avx512),
                _ => go!(avx2),
            }
        }
        Some(())
    }

    /// What the packet kernels need from the brick and the shader.
    pub(super) struct Kernel {
        pub data: *const u8,
        pub g: Geo,
        pub scale: f32,
        pub bias: f32,
        pub zero_max: i32,
        pub lut: *const f32,
        /// Bit c of word c / 32: cell c is empty (`use_cells` only).
        pub cells: [u32; 16],
        /// Cells per x row and per z layer.
        pub cell_n: [i32; 2],
        pub use_cells: bool,
    }

    /// The packet kernel, written once over a small set of lane primitives (`F` f32 lanes, `I`
    /// i32 lanes, `M` lane masks) that each instruction-set module defines.
    macro_rules! packet_kernel {
        ($feat:literal) => {
            /// # Safety
            /// The CPU supports the module's target features; `k.data` holds the brick's padded
            /// box (at least `k.g.len` voxels) and the brick has a halo ≥ 1; `k.lut` points at
            /// `LUT_SIZE + 1` entries of four f32 for the table shades.
            #[target_feature(enable = $feat)]
            pub(super) unsafe fn run<const TY: u8, const SH: u8>(
                k: &Kernel,
                items: &mut [Tracked],
                ids: &[u32],
                exits: &mut Vec<(u32, Exit)>,
            ) {
                use crate::ray::TERMINATION_ALPHA;
                use crate::shader::LUT_SIZE;
                let g = &k.g;
                // Lane state between runs of the inner loop.
                let mut ox = [0f32; N];
                let mut oy = [0f32; N];
                let mut oz = [0f32; N];
                let mut dx = [0f32; N];
                let mut dy = [0f32; N];
                let mut dz = [0f32; N];
                let mut kk = [0i32; N];
                let mut ke = [0i32; N];
                let mut k0 = [0i32; N];
                let mut c0 = [0f32; N];
                let mut c1 = [0f32; N];
                let mut c2 = [0f32; N];
                let mut al = [0f32; N];
                let mut mx = [0f32; N];
                let mut bx = [0i32; N];
                let mut by = [0i32; N];
                let mut bz = [0i32; N];
                let mut kt = [0i32; N];
                let mut id = [0u32; N];
                let mut valid: u32 = 0;
                let mut next = 0usize;
                macro_rules! fill {
                    ($j:expr) => {
                        let j = $j;
                        if next < ids.len() {
                            let t = &items[ids[next] as usize];
                            id[j] = ids[next];
                            next += 1;
                            ox[j] = t.ray.o[0];
                            oy[j] = t.ray.o[1];
                            oz[j] = t.ray.o[2];
                            dx[j] = t.ray.d[0];
                            dy[j] = t.ray.d[1];
                            dz[j] = t.ray.d[2];
                            kk[j] = t.st.k as i32;
                            ke[j] = t.ray.k_end as i32;
                            k0[j] = t.st.k as i32;
                            c0[j] = t.st.c[0];
                            c1[j] = t.st.c[1];
                            c2[j] = t.st.c[2];
                            al[j] = t.st.a;
                            mx[j] = t.st.max;
                            valid |= 1 << j;
                        } else {
                            kk[j] = 0;
                            ke[j] = 0;
                            valid &= !(1u32 << j);
                        }
                    };
                }
                for j in 0..N {
                    fill!(j);
                }
                let lo = [isplat(g.lo[0]), isplat(g.lo[1]), isplat(g.lo[2])];
                let core = [
                    isplat(g.core[0] as i32),
                    isplat(g.core[1] as i32),
                    isplat(g.core[2] as i32),
                ];
                let (sy, sz) = (isplat(g.sy as i32), isplat(g.sz as i32));
                let base = isplat(g.base as i32);
                // Gather offsets of the rows (y, z) = 00, 10, 01, 11, in elements of the gather
                // scale: bytes for u8 (starting two bytes early), voxels for 16-bit types.
                let early = if TY == U8 { -2 } else { 0 };
                let off = [
                    isplat(early),
                    isplat(g.sy as i32 + early),
                    isplat(g.sz as i32 + early),
                    isplat((g.sy + g.sz) as i32 + early),
                ];
                let f256 = fsplat(256.0);
                let half = fsplat(0.5);
                let wmask = isplat(255);
                let scale = fsplat(k.scale);
                let bias = fsplat(k.bias);
                let zero = fsplat(0.0);
                let one = fsplat(1.0);
                let ta = fsplat(TERMINATION_ALPHA);
                let one_i = isplat(1);
                let zmax = isplat(k.zero_max);
                let lut_n = fsplat(LUT_SIZE as f32);
                let lut_last = isplat(LUT_SIZE as i32 - 1);
                let data = k.data;
                let use_cells = k.use_cells;
                let cwords = wload(&k.cells);
                let (cnx, cnxy) = (isplat(k.cell_n[0]), isplat(k.cell_n[1]));
                let i31 = isplat(31);
                let zero_i = isplat(0);
                let eight = isplat(CELL as i32);
                let m512 = fsplat(0.5 / 256.0);
                let big = fsplat(1.0e9);
                let hi = [
                    iadd(lo[0], core[0]),
                    iadd(lo[1], core[1]),
                    iadd(lo[2], core[2]),
                ];
                const REFILL_AT: usize = N / 2;
                while valid != 0 {
                    let (vox, voy, voz) = (fload(&ox), fload(&oy), fload(&oz));
                    let (vdx, vdy, vdz) = (fload(&dx), fload(&dy), fload(&dz));
                    let mut vk = iload(&kk);
                    let vke = iload(&ke);
                    let (mut v0, mut v1, mut v2) = (fload(&c0), fload(&c1), fload(&c2));
                    let (mut va, mut vmx) = (fload(&al), fload(&mx));
                    // Lanes still inside the brick; lanes that became opaque, and the sample
                    // index after their last sample; where leaving lanes left. Opacity never
                    // feeds `act`: the next iteration's positions and loads then depend on the
                    // sample index alone, not on this iteration's loads and compositing, so
                    // iterations overlap in the CPU. An opaque lane composites nothing more
                    // and is retired at the next refill.
                    let mut act = valid;
                    let mut term_bits = 0u32;
                    let mut vkt = vk;
                    let (mut vbx, mut vby, mut vbz) = (isplat(0), isplat(0), isplat(0));
                    // Refilling costs a round trip through memory, so while rays are waiting
                    // the packet runs on until REFILL_AT of its lanes have stopped.
                    let waiting = next < ids.len();
                    // Leaping through empty cells: |1/d| per lane; lanes whose sample index came
                    // from a leap, with the index and cell they leapt from.
                    let inv = if use_cells {
                        [
                            fabs(fdiv(one, vdx)),
                            fabs(fdiv(one, vdy)),
                            fabs(fdiv(one, vdz)),
                        ]
                    } else {
                        [zero; 3]
                    };
                    let dpos = [fgt(vdx, zero), fgt(vdy, zero), fgt(vdz, zero)];
                    let mut jumped = 0u32;
                    let (mut vk_prev, mut vci_prev) = (vk, zero_i);
                    loop {
                        let vm = mfrom(act);
                        let kf = cvt(vk);
                        let px = fadd(vox, fmul(kf, vdx));
                        let py = fadd(voy, fmul(kf, vdy));
                        let pz = fadd(voz, fmul(kf, vdz));
                        let qx = cvtt(fadd(fmul(px, f256), half));
                        let qy = cvtt(fadd(fmul(py, f256), half));
                        let qz = cvtt(fadd(fmul(pz, f256), half));
                        let (ex, ey, ez) = (srai8(qx), srai8(qy), srai8(qz));
                        let rx = isub(ex, lo[0]);
                        let ry = isub(ey, lo[1]);
                        let rz = isub(ez, lo[2]);
                        let inside =
                            mand(mand(ltu(rx, core[0]), ltu(ry, core[1])), ltu(rz, core[2]));
                        let mut live = mand(mand(inside, lti(vk, vke)), vm);
                        let mut lb = mbits(live);
                        let mut term = 0u32;
                        // Cells: `emp` = lanes whose sample lies in an empty cell.
                        let (mut ci, mut emp, mut bad) = (zero_i, 0u32, 0u32);
                        if use_cells {
                            ci = iadd(iadd(srli3(rx), imul(srli3(ry), cnx)), imul(srli3(rz), cnxy));
                            let w = permute(cwords, srli5(ci));
                            emp = mbits(ieq(iand(srlv(w, iand(ci, i31)), one_i), one_i));
                            if jumped != 0 {
                                // A lane that leapt must have landed in the cell it leapt from:
                                // then, coordinates being monotone in k, every sample it passed
                                // over was in that empty cell too. Otherwise it goes back to the
                                // sample after the one it leapt from.
                                bad = jumped & !(lb & mbits(ieq(ci, vci_prev)));
                                if bad != 0 {
                                    vk = iblend(mfrom(bad), vk, iadd(vk_prev, one_i));
                                    lb &= !bad;
                                    live = mfrom(lb);
                                }
                                jumped = 0;
                            }
                        }
                        // Packets whose samples all lie in empty cells skip the loads: their
                        // samples add exactly nothing.
                        let all_empty = use_cells && lb != 0 && emp & lb == lb;
                        if all_empty {
                            // Nothing to composite.
                        } else if lb != 0 {
                            let i = iadd(iadd(rx, imul(ry, sy)), iadd(imul(rz, sz), base));
                            // Lanes without a sample read the brick's first core voxel.
                            let i = iblend(live, base, i);
                            let (wx, wy, wz) = (iand(qx, wmask), iand(qy, wmask), iand(qz, wmask));
                            let g0 = gather::<TY>(data, iadd(i, off[0]));
                            let g1 = gather::<TY>(data, iadd(i, off[1]));
                            let g2 = gather::<TY>(data, iadd(i, off[2]));
                            let g3 = gather::<TY>(data, iadd(i, off[3]));
                            let (n0, n1) = split::<TY>(g0);
                            let (n2, n3) = split::<TY>(g1);
                            let (n4, n5) = split::<TY>(g2);
                            let (n6, n7) = split::<TY>(g3);
                            let m = imax(
                                imax(imax(n0, n1), imax(n2, n3)),
                                imax(imax(n4, n5), imax(n6, n7)),
                            );
                            // Only when some lane's sample can contribute (see the module doc).
                            if mbits(mand(live, igt(m, zmax))) != 0 {
                                // Lanes that take this sample: live and not yet opaque (MIP
                                // lanes never become opaque).
                                let comp = if SH == MIP {
                                    live
                                } else {
                                    mandn(live, fgt(va, ta))
                                };
                                let (c00, c10, c01, c11) = if TY == U8 {
                                    (
                                        iadd(slli8(n0), imul(isub(n1, n0), wx)),
                                        iadd(slli8(n2), imul(isub(n3, n2), wx)),
                                        iadd(slli8(n4), imul(isub(n5, n4), wx)),
                                        iadd(slli8(n6), imul(isub(n7, n6), wx)),
                                    )
                                } else {
                                    (
                                        iadd(slli6(n0), srai2(imul(isub(n1, n0), wx))),
                                        iadd(slli6(n2), srai2(imul(isub(n3, n2), wx))),
                                        iadd(slli6(n4), srai2(imul(isub(n5, n4), wx))),
                                        iadd(slli6(n6), srai2(imul(isub(n7, n6), wx))),
                                    )
                                };
                                let cy0 = iadd(c00, srai8(imul(isub(c10, c00), wy)));
                                let cy1 = iadd(c01, srai8(imul(isub(c11, c01), wy)));
                                let q = iadd(cy0, srai8(imul(isub(cy1, cy0), wz)));
                                let s = fmin(fmax(fadd(fmul(cvt(q), scale), bias), zero), one);
                                if SH == MIP {
                                    vmx = fblend(comp, vmx, fmax(vmx, s));
                                } else if SH == LINEAR {
                                    let t = fmul(fsub(one, va), s);
                                    v0 = fblend(comp, v0, fadd(v0, fmul(t, s)));
                                    va = fblend(comp, va, fadd(va, t));
                                } else {
                                    let t = fmul(s, lut_n);
                                    let li = imin(cvtt(t), lut_last);
                                    let f = fsub(t, cvt(li));
                                    let e4 = iadd(iadd(li, li), iadd(li, li));
                                    let lut = k.lut;
                                    macro_rules! entry {
                                        ($c:expr) => {{
                                            let a = fgather(lut.add($c), e4);
                                            let b = fgather(lut.add(4 + $c), e4);
                                            fadd(a, fmul(fsub(b, a), f))
                                        }};
                                    }
                                    let t = fsub(one, va);
                                    let e0 = entry!(0);
                                    v0 = fblend(comp, v0, fadd(v0, fmul(t, entry!(1))));
                                    if SH == TRGB {
                                        v1 = fblend(comp, v1, fadd(v1, fmul(t, entry!(2))));
                                        v2 = fblend(comp, v2, fadd(v2, fmul(t, entry!(3))));
                                    }
                                    va = fblend(comp, va, fadd(va, fmul(t, e0)));
                                }
                                if SH != MIP {
                                    let newly = mand(comp, fgt(va, ta));
                                    vkt = iblend(newly, vkt, iadd(vk, one_i));
                                    term = mbits(newly);
                                }
                            }
                        }
                        if lb != 0 {
                            let step = iadd(vk, one_i);
                            let leap = lb & emp;
                            if leap != 0 {
                                // Samples until the base voxel leaves the cell, per axis:
                                // (face − 1/512 − p)/d, less one sample of margin; the landing
                                // is checked exactly on the next iteration.
                                macro_rules! t {
                                    ($r:expr, $a:expr, $p:expr) => {{
                                        let clo = iadd(lo[$a], slli3(srli3($r)));
                                        let chi = imin(iadd(clo, eight), hi[$a]);
                                        let face = fsub(cvt(iblend(dpos[$a], clo, chi)), m512);
                                        fmin(fmul(fabs(fsub(face, $p)), inv[$a]), big)
                                    }};
                                }
                                let tx = t!(rx, 0, px);
                                let ty = t!(ry, 1, py);
                                let tz = t!(rz, 2, pz);
                                let jump = isub(cvtt(fmin(fmin(tx, ty), tz)), one_i);
                                let target = imin(iadd(vk, jump), isub(vke, one_i));
                                let jm = leap & mbits(igt(target, step));
                                if jm != 0 {
                                    let m = mfrom(jm);
                                    vk_prev = iblend(m, vk_prev, vk);
                                    vci_prev = iblend(m, vci_prev, ci);
                                    jumped = jm;
                                    vk = iblend(live, vk, step);
                                    vk = iblend(m, vk, target);
                                } else {
                                    vk = iblend(live, vk, step);
                                }
                            } else {
                                vk = iblend(live, vk, step);
                            }
                        }
                        let left = mfrom(act & !lb & !bad);
                        vbx = iblend(left, vbx, ex);
                        vby = iblend(left, vby, ey);
                        vbz = iblend(left, vbz, ez);
                        term_bits |= term;
                        act &= lb | bad;
                        let stopped = (valid & !act) | term_bits;
                        if stopped == valid
                            || (waiting && stopped.count_ones() as usize >= REFILL_AT)
                        {
                            break;
                        }
                    }
                    istore(&mut kt, vkt);
                    istore(&mut bx, vbx);
                    istore(&mut by, vby);
                    istore(&mut bz, vbz);
                    let events = (valid & !act) | term_bits;
                    istore(&mut kk, vk);
                    fstore(&mut c0, v0);
                    fstore(&mut c1, v1);
                    fstore(&mut c2, v2);
                    fstore(&mut al, va);
                    fstore(&mut mx, vmx);
                    // Lanes still marching keep their place: their state is reloaded as stored.
                    let mut ev = events;
                    while ev != 0 {
                        let j = ev.trailing_zeros() as usize;
                        ev &= ev - 1;
                        let t = &mut items[id[j] as usize];
                        let opaque = term_bits & (1 << j) != 0;
                        let k_now = if opaque { kt[j] } else { kk[j] } as u32;
                        t.st.samples += k_now - k0[j] as u32;
                        t.st.c = [c0[j], c1[j], c2[j]];
                        t.st.a = al[j];
                        t.st.max = mx[j];
                        let e = if opaque {
                            t.st.k = t.ray.k_end;
                            Exit::Finished
                        } else {
                            t.st.k = k_now;
                            if k_now >= t.ray.k_end {
                                Exit::Finished
                            } else {
                                Exit::Leave([bx[j], by[j], bz[j]])
                            }
                        };
                        exits.push((id[j], e));
                        fill!(j);
                    }
                }
            }

            /// Four bytes at element `i` of the gather's scale (bytes for u8, voxels otherwise).
            #[inline]
            #[target_feature(enable = $feat)]
            unsafe fn gather<const TY: u8>(data: *const u8, i: I) -> I {
                if TY == U8 {
                    gather1(data, i)
                } else {
                    gather2(data, i)
                }
            }

            /// The two x-adjacent voxels of a gathered word, as i32.
            #[inline]
            #[target_feature(enable = $feat)]
            unsafe fn split<const TY: u8>(w: I) -> (I, I) {
                match TY {
                    U8 => (iand(srli16(w), isplat(0xff)), srli24(w)),
                    U16 => (iand(w, isplat(0xffff)), srli16(w)),
                    _ => (srai16(slli16(w)), srai16(w)),
                }
            }
        };
    }

    /// AVX2: 8 lanes; masks are all-ones lanes.
    pub(super) mod avx2 {
        use super::*;
        use std::arch::x86_64::*;

        const N: usize = 8;
        type F = __m256;
        type I = __m256i;
        type M = __m256i;

        // SAFETY (every primitive): pure register operations, or unaligned loads/stores of
        // exactly N lanes from arrays of N elements; gathers read where the kernel's caller
        // guarantees the data is (see `run`).
        macro_rules! prim {
            ($($name:ident($($a:ident: $t:ty),*) -> $r:ty $body:block)*) => {$(
                #[inline]
                #[target_feature(enable = "avx2")]
                unsafe fn $name($($a: $t),*) -> $r $body
            )*};
        }
        prim! {
            fsplat(x: f32) -> F { _mm256_set1_ps(x) }
            isplat(x: i32) -> I { _mm256_set1_epi32(x) }
            fload(p: &[f32; N]) -> F { _mm256_loadu_ps(p.as_ptr()) }
            iload(p: &[i32; N]) -> I { _mm256_loadu_si256(p.as_ptr().cast()) }
            fadd(a: F, b: F) -> F { _mm256_add_ps(a, b) }
            fsub(a: F, b: F) -> F { _mm256_sub_ps(a, b) }
            fmul(a: F, b: F) -> F { _mm256_mul_ps(a, b) }
            fmax(a: F, b: F) -> F { _mm256_max_ps(a, b) }
            fmin(a: F, b: F) -> F { _mm256_min_ps(a, b) }
            cvtt(a: F) -> I { _mm256_cvttps_epi32(a) }
            cvt(a: I) -> F { _mm256_cvtepi32_ps(a) }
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
            wload(w: &[u32; 16]) -> I { _mm256_loadu_si256(w.as_ptr().cast()) }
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
            gather1(p: *const u8, i: I) -> I { _mm256_i32gather_epi32::<1>(p.cast(), i) }
            gather2(p: *const u8, i: I) -> I { _mm256_i32gather_epi32::<2>(p.cast(), i) }
            fgather(p: *const f32, i: I) -> F { _mm256_i32gather_ps::<4>(p, i) }
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn fstore(p: &mut [f32; N], v: F) {
            _mm256_storeu_ps(p.as_mut_ptr(), v)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn istore(p: &mut [i32; N], v: I) {
            _mm256_storeu_si256(p.as_mut_ptr().cast(), v)
        }

        packet_kernel!("avx2");
    }

    /// AVX-512F: 16 lanes; masks are `__mmask16`.
    pub(super) mod avx512 {
        use super::*;
        use std::arch::x86_64::*;

        const N: usize = 16;
        type F = __m512;
        type I = __m512i;
        type M = __mmask16;

        // SAFETY (every primitive): as for AVX2.
        macro_rules! prim {
            ($($name:ident($($a:ident: $t:ty),*) -> $r:ty $body:block)*) => {$(
                #[inline]
                #[target_feature(enable = "avx512f")]
                unsafe fn $name($($a: $t),*) -> $r $body
            )*};
        }
        prim! {
            fsplat(x: f32) -> F { _mm512_set1_ps(x) }
            isplat(x: i32) -> I { _mm512_set1_epi32(x) }
            fload(p: &[f32; N]) -> F { _mm512_loadu_ps(p.as_ptr()) }
            iload(p: &[i32; N]) -> I { _mm512_loadu_si512(p.as_ptr().cast()) }
            fadd(a: F, b: F) -> F { _mm512_add_ps(a, b) }
            fsub(a: F, b: F) -> F { _mm512_sub_ps(a, b) }
            fmul(a: F, b: F) -> F { _mm512_mul_ps(a, b) }
            fmax(a: F, b: F) -> F { _mm512_max_ps(a, b) }
            fmin(a: F, b: F) -> F { _mm512_min_ps(a, b) }
            cvtt(a: F) -> I { _mm512_cvttps_epi32(a) }
            cvt(a: I) -> F { _mm512_cvtepi32_ps(a) }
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
            wload(w: &[u32; 16]) -> I { _mm512_loadu_si512(w.as_ptr().cast()) }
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
            gather1(p: *const u8, i: I) -> I { _mm512_i32gather_epi32::<1>(i, p.cast()) }
            gather2(p: *const u8, i: I) -> I { _mm512_i32gather_epi32::<2>(i, p.cast()) }
            fgather(p: *const f32, i: I) -> F { _mm512_i32gather_ps::<4>(i, p) }
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn fstore(p: &mut [f32; N], v: F) {
            _mm512_storeu_ps(p.as_mut_ptr(), v)
        }
        #[inline]
        #[target_feature(enable = "avx512f")]
        unsafe fn istore(p: &mut [i32; N], v: I) {
            _mm512_storeu_si512(p.as_mut_ptr().cast(), v)
        }

        packet_kernel!("avx512f");
    }
}
