//! A float64 reference renderer, written from `docs/rendering.md` alone (not from the kernel):
//! every quantity of the rendering model is computed in f64, exactly as the page states it —
//! no fixed point, no tables, no per-brick logic. It is deliberately slow and short.
//! One diagnostic switch, `Scene::kernel_positions`, takes sample positions as the page says
//! the kernel computes them (f32 ray, 1/256 rounding), to tell those documented
//! approximations apart from bugs.
//!
//! It covers the camera options (zoom, focus, azimuth and elevation, crop), the background, and
//! the rendering of a coarser level (`Scene::level`): the level's voxels are recomputed from
//! level 0 with the testkit's independent implementation of the level rule
//! (`brickcast_testkit::levels`, written from `docs/format.md` § Levels), and rendered with the
//! level-0 camera, as `docs/rendering.md` § Rendering a level says. (That subsection was
//! written with this reference: until then the page said nothing about rendering a level, so
//! the model was taken from the level feature's description — the level-0 camera, samples
//! `2^L·Δ` apart from the same origins in level L's grid, opacity corrected for `2^L·step` —
//! and the points it left open are marked in `Rays` below.)
//!
//! Also: dense volumes as f64 values (from the testkit's volumes, functions, sources or the
//! shared data sets), in-memory stores of them, and the image comparison the accuracy tests
//! report.

use std::time::Instant;

use brickcast_exec::{FrameRequest, LevelChoice, RenderOptions, SessionOptions};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, Image, Projection, TransferFunction, ValueRange,
};
use brickcast_store::{Levels, MemStorage, Store, VolumeSource, VoxelType, WriteOptions};
use brickcast_testkit::levels::RefVolume;
use brickcast_testkit::{Dataset, RawVolume};

// ---------------------------------------------------------------------------------------------
// Dense volumes
// ---------------------------------------------------------------------------------------------

/// A dense volume: voxel (i, j, k) is `values[(k·ny + j)·nx + i]`.
#[derive(Clone, Debug)]
pub struct Volume {
    pub dims: [usize; 3],
    pub spacing: [f64; 3],
    pub voxel_type: VoxelType,
    /// Voxel values as f64 (each exactly representable in `voxel_type`).
    pub values: Vec<f64>,
}

impl Volume {
    /// The values of a volume built with the testkit (so each is exactly its stored voxel).
    pub fn from_raw(raw: &RawVolume) -> Volume {
        Volume {
            dims: raw.dims().map(|d| d as usize),
            spacing: raw.meta.spacing,
            voxel_type: raw.voxel_type(),
            values: raw.values(),
        }
    }

    /// Voxels of `ty` from `f([i, j, k])`, converted to the type as the testkit's
    /// `put_value` says (integers rounded and clamped).
    pub fn from_fn(
        dims: [usize; 3],
        ty: VoxelType,
        spacing: [f64; 3],
        mut f: impl FnMut([usize; 3]) -> f64,
    ) -> Volume {
        let raw = RawVolume::from_f64(dims.map(|d| d as u64), ty, |p| f(p.map(|c| c as usize)));
        Volume::from_raw(&raw.with_spacing(spacing))
    }

    /// Reads every slice of a source (e.g. a `Phantom`).
    pub fn from_source(src: &mut dyn VolumeSource) -> Volume {
        let meta = src.meta().clone();
        let mut bytes = vec![0u8; meta.slice_bytes() * meta.dims[2] as usize];
        for slice in bytes.chunks_exact_mut(meta.slice_bytes()) {
            src.read_slice(slice).expect("read slice");
        }
        Volume::from_raw(&RawVolume::new(meta, bytes))
    }

    /// A shared data set.
    pub fn load(d: &Dataset) -> Volume {
        Volume::from_raw(&d.load())
    }

    /// The voxels as a testkit volume (values converted to `voxel_type`).
    pub fn raw(&self) -> RawVolume {
        RawVolume::from_values(self.dims.map(|d| d as u64), self.voxel_type, &self.values)
            .with_spacing(self.spacing)
    }

    pub fn voxel(&self, i: usize, j: usize, k: usize) -> f64 {
        self.values[(k * self.dims[1] + j) * self.dims[0] + i]
    }

    /// Smallest and largest finite voxel values (non-finite voxels are "no data").
    pub fn min_max(&self) -> (f64, f64) {
        self.values
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    }

    /// The default range of the model: `[min(0, vmin), vmax]`.
    pub fn default_range(&self) -> ValueRange {
        let (lo, hi) = self.min_max();
        ValueRange {
            lo: lo.min(0.0),
            hi,
        }
    }

    /// Bricks the volume into an in-memory store.
    pub fn store(&self, brick: u32, halo: u32) -> Store<MemStorage> {
        self.raw().store(brick, halo)
    }

    /// Bricks the volume into an in-memory store with these coarser levels.
    pub fn store_with_levels(&self, brick: u32, halo: u32, levels: Levels) -> Store<MemStorage> {
        self.raw().store_named(
            "test-volume",
            WriteOptions {
                brick,
                halo,
                levels,
                ..WriteOptions::default()
            },
        )
    }

    /// Level `l` of this volume (level 0), recomputed voxel by voxel with the testkit's
    /// independent implementation of the level rule (`docs/format.md` § Levels): dims
    /// `ceil(n/2)` per halving, each voxel the rounded mean of a 2×2×2 block, spacing `2^l·s₀`.
    /// (Where its voxels sit, `(2^l − 1)/2·s₀`, is [`level_offset`].)
    pub fn level(&self, l: u32) -> Volume {
        let mut v = RefVolume {
            dims: self.dims.map(|d| d as u64),
            ty: self.voxel_type,
            vals: self.values.clone(),
        };
        for _ in 0..l {
            v = v.coarser();
        }
        let f = (1u64 << l) as f64;
        Volume {
            dims: v.dims.map(|d| d as usize),
            spacing: self.spacing.map(|s| s * f),
            voxel_type: self.voxel_type,
            values: v.vals,
        }
    }
}

/// World position of level `l`'s voxel 0 for level-0 spacing `s0`: `(2^l − 1)/2 · s₀` per axis
/// (`docs/rendering.md` § Levels).
pub fn level_offset(s0: [f64; 3], l: u32) -> [f64; 3] {
    let f = ((1u64 << l) - 1) as f64 / 2.0;
    s0.map(|s| f * s)
}

/// Renders a store with brickcast.
pub fn render_store(store: &Store<MemStorage>, opts: &RenderOptions) -> Image {
    brickcast_exec::render(store, opts, Instant::now())
        .expect("brickcast render")
        .0
}

// ---------------------------------------------------------------------------------------------
// The reference renderer
// ---------------------------------------------------------------------------------------------

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn normalize(a: V3) -> V3 {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// A float image: grey (C, or max s for MIP) or RGBA premultiplied `[C_r, C_g, C_b, A]`.
#[derive(Clone, Debug)]
pub struct RefImage {
    pub width: u32,
    pub height: u32,
    pub channels: usize,
    pub data: Vec<f64>,
}

/// What to render, as in `RenderOptions` but with an explicit range.
#[derive(Clone, Debug)]
pub struct Scene {
    pub camera: Camera,
    pub tf: TransferFunction,
    pub range: ValueRange,
    pub compositing: Compositing,
    /// Attenuated MIP's attenuation.
    pub attenuation: f64,
    /// The isosurface's threshold in data units (`None`: the middle of `range`).
    pub iso_threshold: Option<f64>,
    /// Off (the model): exact f64 sample positions. On: sample positions as the kernel's
    /// documented approximation computes them (`docs/rendering.md`, "How the kernel computes
    /// this", steps 1–2): an f32 voxel-space ray `p'_k = o' + k·w'`, the inside-box test on
    /// `p'_k` in f32, and each coordinate rounded to the nearest 1/256 — interpolation,
    /// classification and compositing stay f64. Used only to tell those approximations apart
    /// from bugs (steep data, NaN voxels, samples within f32 rounding of a face).
    pub kernel_positions: bool,
    /// Gradient shading (`docs/rendering.md` § BlinnPhong), or `None`.
    pub shading: Option<BlinnPhong>,
    /// Composite over this colour (`docs/rendering.md` § Output), or `None`.
    pub background: Option<[f64; 3]>,
    /// The level rendered (0: the volume itself).
    pub level: u32,
    /// Where the level's voxel 0 sits and how many steps apart its samples are, when the
    /// level is not one of the store's halvings (an image's own level read in place); `None`:
    /// `level_offset(s0, level)` and `2^level`.
    pub level_grid: Option<([f64; 3], u32)>,
}

impl Scene {
    /// The default scene (linear TF, default range, emission–absorption) for `camera`.
    pub fn new(vol: &Volume, camera: Camera) -> Scene {
        Scene {
            camera,
            tf: TransferFunction::Linear,
            range: vol.default_range(),
            compositing: Compositing::EmissionAbsorption,
            attenuation: brickcast_render::DEFAULT_ATTENUATION,
            iso_threshold: None,
            kernel_positions: false,
            shading: None,
            background: None,
            level: 0,
            level_grid: None,
        }
    }

    /// The same request for brickcast.
    pub fn options(&self, threads: usize) -> RenderOptions {
        RenderOptions {
            frame: FrameRequest {
                camera: self.camera.clone(),
                transfer: self.tf.clone(),
                range: Some(self.range),
                compositing: self.compositing,
                attenuation: self.attenuation,
                iso_threshold: self.iso_threshold,
                shading: self.shading,
                background: self.background,
                level: LevelChoice::Fixed(self.level),
                ..FrameRequest::default()
            },
            session: SessionOptions {
                threads,
                ..SessionOptions::default()
            },
        }
    }
}

/// The rays of an image (the Camera and Samples sections of the model), and the grid their
/// samples are looked up in.
pub struct Rays {
    /// Perspective eye, or `None` for orthographic.
    eye: Option<V3>,
    /// The focus f.
    focus: V3,
    /// `R' = R + |f − c|`: how far behind the focus orthographic rays start.
    reach: f64,
    d: V3,
    r: V3,
    u: V3,
    /// Pixel size h (orthographic) or tangent step t (perspective), zoom applied.
    pixel: f64,
    /// Sample distance (`2^level · Δ`) and the largest sample index floor(L/that).
    pub delta: f64,
    pub k_max: u64,
    /// The opacity correction's exponent: the sample distance over level 0's smallest spacing.
    pub exponent: f64,
    width: u32,
    height: u32,
    /// World position of the grid's voxel 0 (the level offset).
    pub origin: V3,
    /// The crop box in level-0 voxel coordinates (closed), or `None`.
    crop: Option<[f64; 6]>,
    /// Level 0's spacing (crop coordinates are level-0 voxel coordinates).
    s0: V3,
}

/// `v` turned by `angle` degrees about the unit axis `k`, right-handed (Rodrigues, as
/// `docs/rendering.md` § Camera writes it): `v·cos θ + (k × v)·sin θ + k·(k·v)·(1 − cos θ)`.
fn rot(k: V3, angle_deg: f64, v: V3) -> V3 {
    let t = angle_deg.to_radians();
    let (sn, cs) = (t.sin(), t.cos());
    let kv = cross(k, v);
    let kd = dot(k, v);
    [0, 1, 2].map(|i| v[i] * cs + kv[i] * sn + k[i] * kd * (1.0 - cs))
}

impl Rays {
    /// The rays of `cam` for a volume of `dims` voxels with spacing `s0` (level 0, which places
    /// the camera), sampling a level whose voxel 0 sits at `origin` every `factor·Δ`
    /// (`level_offset(s0, l)` and `2^l` for a store's level l).
    pub fn new(dims: [usize; 3], s0: V3, cam: &Camera, origin: V3, factor: u32) -> Rays {
        let n = dims;
        let mut d = normalize(cam.view);
        let mut up = normalize(cam.up);
        if dot(d, up).abs() > 0.999 {
            up = [0.0, 0.0, 1.0];
            if dot(d, up).abs() > 0.999 {
                up = [0.0, 1.0, 0.0];
            }
        }
        let mut r = normalize(cross(d, up));
        let mut u = cross(r, d);
        // Turning the view: azimuth about u, then elevation about the new right vector. "With
        // both 0 nothing is computed".
        if cam.azimuth != 0.0 || cam.elevation != 0.0 {
            let d1 = rot(u, cam.azimuth, d);
            let r1 = normalize(cross(d1, u));
            d = rot(r1, cam.elevation, d1);
            u = rot(r1, cam.elevation, u);
            r = normalize(cross(d, u));
            u = cross(r, d);
        }
        let extent = [0, 1, 2].map(|a| (n[a] - 1) as f64 * s0[a]);
        let centre = extent.map(|e| e / 2.0);
        let min_s = s0[0].min(s0[1]).min(s0[2]);
        let radius = if n == [1, 1, 1] {
            min_s / 2.0
        } else {
            dot(extent, extent).sqrt() / 2.0
        };
        let focus = cam.focus.unwrap_or(centre);
        let fc = [0, 1, 2].map(|a| focus[a] - centre[a]);
        let reach = radius + dot(fc, fc).sqrt();
        let side = cam.width.max(cam.height) as f64;
        let zoom = cam.zoom;
        // Level l samples every 2^l·Δ along the same rays (the camera is level 0's), and
        // corrects opacity for that distance in level 0's unit, so that every level shows
        // level 0's optical depth.
        let factor = factor as f64;
        let delta = cam.step * min_s * factor;
        let (eye, pixel, length) = match cam.projection {
            Projection::Orthographic => (None, 2.0 * radius / side / zoom, 2.0 * reach),
            Projection::Perspective { fov_degrees } => {
                let half = fov_degrees.to_radians() / 2.0;
                // D from R (not R'): the bounding sphere fills the field of view at zoom 1.
                let dist = radius / half.sin();
                let eye = [0, 1, 2].map(|a| focus[a] - dist * d[a]);
                (Some(eye), 2.0 * half.tan() / side / zoom, dist + reach)
            }
        };
        Rays {
            eye,
            focus,
            reach,
            d,
            r,
            u,
            pixel,
            delta,
            k_max: (length / delta).floor() as u64,
            exponent: delta / min_s,
            width: cam.width,
            height: cam.height,
            origin,
            crop: cam.crop,
            s0,
        }
    }

    /// World origin and unit direction of pixel (px, py).
    pub fn ray(&self, px: u32, py: u32) -> (V3, V3) {
        let a = (px as f64 + 0.5) - self.width as f64 / 2.0;
        let b = self.height as f64 / 2.0 - (py as f64 + 0.5);
        let (h, r, u, d) = (self.pixel, self.r, self.u, self.d);
        match self.eye {
            None => {
                let o = [0, 1, 2]
                    .map(|i| self.focus[i] + a * h * r[i] + b * h * u[i] - self.reach * d[i]);
                (o, d)
            }
            Some(e) => (
                e,
                normalize([0, 1, 2].map(|i| d[i] + a * h * r[i] + b * h * u[i])),
            ),
        }
    }

    /// Whether world point `p` passes the crop (level-0 voxel coordinates, closed). The volume
    /// box is tested separately, in the sampled grid: for level 0 the two give the model's
    /// `max(0, X0) ≤ p/s ≤ min(n−1, X1)`. For a coarser level, which box the crop is
    /// intersected with was left open (level 0's box differs from level L's by up to `o_L` at
    /// each face); this takes the level's own box (the grid the samples are looked up in) and
    /// the crop as given, as the renderer does and `docs/rendering.md` § Rendering a level now
    /// says.
    pub fn in_crop(&self, p: V3) -> bool {
        let Some(c) = self.crop else { return true };
        (0..3).all(|a| {
            let x = p[a] / self.s0[a];
            x >= c[2 * a] && x <= c[2 * a + 1]
        })
    }

    /// The crop bounds in the sampled grid's voxel coordinates, as f32 (the kernel-positions
    /// form of the crop test: "bounds converted to f32, as the box test is evaluated").
    fn crop_f32(&self, grid_spacing: V3) -> Option<[f32; 6]> {
        let c = self.crop?;
        Some(std::array::from_fn(|i| {
            let a = i / 2;
            ((c[i] * self.s0[a] - self.origin[a]) / grid_spacing[a]) as f32
        }))
    }
}

/// Trilinear interpolation at voxel-space position `q` (inside the closed box).
pub fn trilinear(vol: &Volume, q: V3) -> f64 {
    let n = vol.dims;
    let b = q.map(|x| x.floor());
    let f = [q[0] - b[0], q[1] - b[1], q[2] - b[2]];
    let b = b.map(|x| x as usize);
    let mut v = 0.0;
    for corner in 0..8usize {
        let c = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let mut w = 1.0;
        let mut idx = [0usize; 3];
        for a in 0..3 {
            w *= if c[a] == 1 { f[a] } else { 1.0 - f[a] };
            // Out-of-volume corners (zero weight, on the upper faces) read the nearest voxel.
            idx[a] = (b[a] + c[a]).min(n[a] - 1);
        }
        v += vol.voxel(idx[0], idx[1], idx[2]) * w;
    }
    v
}

/// The world-space gradient at voxel `v` (§ BlinnPhong): per axis the central difference
/// `(V[v + e] − V[v − e]) / (2·s)`, indices outside the volume reading the nearest voxel.
fn voxel_gradient(vol: &Volume, v: [usize; 3]) -> V3 {
    let n = vol.dims;
    let at = |p: [usize; 3]| vol.voxel(p[0], p[1], p[2]);
    [0, 1, 2].map(|a| {
        let (mut lo, mut hi) = (v, v);
        lo[a] = v[a].saturating_sub(1);
        hi[a] = (v[a] + 1).min(n[a] - 1);
        (at(hi) - at(lo)) / (2.0 * vol.spacing[a])
    })
}

/// The gradient at voxel-space position `q`: the voxel gradients interpolated trilinearly,
/// exactly as values are (`trilinear`).
fn gradient(vol: &Volume, q: V3) -> V3 {
    let n = vol.dims;
    let b = q.map(|x| x.floor());
    let f = [q[0] - b[0], q[1] - b[1], q[2] - b[2]];
    let b = b.map(|x| x as usize);
    let mut g = [0.0; 3];
    for corner in 0..8usize {
        let c = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1];
        let mut w = 1.0;
        let mut idx = [0usize; 3];
        for a in 0..3 {
            w *= if c[a] == 1 { f[a] } else { 1.0 - f[a] };
            idx[a] = (b[a] + c[a]).min(n[a] - 1);
        }
        let gv = voxel_gradient(vol, idx);
        for a in 0..3 {
            g[a] += gv[a] * w;
        }
    }
    g
}

/// Blinn–Phong with a headlight (§ BlinnPhong): the colour factor `ka + kd·c` and the highlight
/// `ks·c^shininess`, `c = |n·L|` with `n = G/|G|` and `L` the ray direction; no normal (zero
/// or non-finite `|G|`) gives `ka` and no highlight.
fn phong(sh: &BlinnPhong, g: V3, l: V3) -> (f64, f64) {
    let len = dot(g, g).sqrt();
    if !(len > 0.0 && len.is_finite()) {
        return (sh.ka, 0.0);
    }
    let c = (dot(g, l).abs() / len).min(1.0);
    (sh.ka + sh.kd * c, sh.ks * c.powf(sh.shininess))
}

/// Renders one pixel of `grid` (the sampled level's voxels, with their spacing): grey
/// `[C]`/`[max s]`, `[C_r, C_g, C_b, A]`, or over a background `[out]` / `[out_r, out_g, out_b]`.
fn pixel(grid: &Volume, scene: &Scene, rays: &Rays, px: u32, py: u32, out: &mut [f64]) {
    let (o, w) = rays.ray(px, py);
    let s = grid.spacing;
    let n = grid.dims;
    let og = rays.origin;
    let crop32 = rays.crop_f32(s);
    let (mut c, mut a, mut max_s) = ([0.0f64; 3], 0.0f64, 0.0f64);
    // Minimum intensity projection: 1 until a finite sample says less; 0 without samples.
    let (mut min_s, mut any) = (1.0f64, false);
    // Average: the sum and number of the finite samples.
    let (mut sum_s, mut count) = (0.0f64, 0u64);
    // Attenuated MIP: the sum of s·step (the step in level 0's smallest spacing) and the
    // largest attenuated value.
    let (mut att_sum, mut att_max) = (0.0f64, 0.0f64);
    // Additive accumulates in `c` and `a`.
    // Isosurface: the threshold, and the previous sample (position, value) while it was
    // inside the box and finite.
    let iso_t = scene
        .iso_threshold
        .unwrap_or(0.5 * (scene.range.lo + scene.range.hi));
    let mut prev: Option<(V3, f64)> = None;
    for k in 0..=rays.k_max {
        let q = if scene.kernel_positions {
            let p = [0, 1, 2].map(|i| {
                let o32 = ((o[i] - og[i]) / s[i]) as f32;
                let w32 = (rays.delta * w[i] / s[i]) as f32;
                o32 + k as f32 * w32
            });
            if !(0..3).all(|i| p[i] >= 0.0 && p[i] <= (n[i] - 1) as f32) {
                prev = None;
                continue;
            }
            if let Some(cb) = crop32 {
                if !(0..3).all(|i| p[i] >= cb[2 * i] && p[i] <= cb[2 * i + 1]) {
                    prev = None;
                    continue;
                }
            }
            p.map(|x| (x * 256.0 + 0.5) as i32 as f64 / 256.0)
        } else {
            let t = k as f64 * rays.delta;
            let p = [0, 1, 2].map(|i| o[i] + t * w[i]);
            let q = [0, 1, 2].map(|i| (p[i] - og[i]) / s[i]);
            if !(0..3).all(|i| q[i] >= 0.0 && q[i] <= (n[i] - 1) as f64) || !rays.in_crop(p) {
                prev = None;
                continue;
            }
            q
        };
        any = true;
        let v = trilinear(grid, q);
        // A sample that reads a non-finite voxel is transparent (docs/rendering.md).
        if !v.is_finite() {
            prev = None;
            continue;
        }
        if scene.compositing == Compositing::Iso {
            if v < iso_t {
                prev = Some((q, v));
                continue;
            }
            // The crossing between the bracketing samples (or this one, without one before).
            let hit = match prev {
                Some((qp, vp)) => {
                    let f = (iso_t - vp) / (v - vp);
                    [0, 1, 2].map(|i| qp[i] + f * (q[i] - qp[i]))
                }
                None => q,
            };
            let sh = scene.shading.unwrap_or_default();
            let (m, highlight) = phong(&sh, gradient(grid, hit), w);
            let colour = if scene.tf.is_grey() {
                [1.0; 3]
            } else {
                scene.tf.eval(scene.range.normalise(iso_t)).1
            };
            for ch in 0..3 {
                c[ch] = colour[ch] * m + highlight;
            }
            a = 1.0;
            break;
        }
        let sv = scene.range.normalise(v);
        match scene.compositing {
            Compositing::Mip => max_s = max_s.max(sv),
            Compositing::MinIp => min_s = min_s.min(sv),
            Compositing::Average => {
                sum_s += sv;
                count += 1;
            }
            Compositing::Additive => {
                let (alpha, colour) = scene.tf.eval(sv);
                let alpha = 1.0 - (1.0 - alpha).powf(rays.exponent);
                for ch in 0..3 {
                    c[ch] += (1.0 - c[ch]) * alpha * colour[ch];
                }
                a += (1.0 - a) * alpha;
            }
            Compositing::AttenuatedMip => {
                att_sum += sv * rays.exponent;
                let scale = (-scene.attenuation * (att_sum - 1.0)).exp();
                att_max = att_max.max(sv * scale);
            }
            Compositing::Iso => unreachable!("handled above"),
            Compositing::EmissionAbsorption => {
                let (alpha, colour) = scene.tf.eval(sv);
                let alpha = 1.0 - (1.0 - alpha).powf(rays.exponent);
                let (m, highlight) = match &scene.shading {
                    Some(sh) if alpha > 0.0 => phong(sh, gradient(grid, q), w),
                    _ => (1.0, 0.0),
                };
                for ch in 0..3 {
                    c[ch] += (1.0 - a) * alpha * (m * colour[ch] + highlight);
                }
                a += (1.0 - a) * alpha;
                if a > 1.0 - 1.0 / 512.0 {
                    break;
                }
            }
        }
    }
    match (scene.compositing, scene.background, out.len()) {
        (Compositing::Mip, _, _) => out[0] = max_s,
        (Compositing::AttenuatedMip, _, _) => out[0] = att_max,
        (Compositing::MinIp, _, _) => out[0] = if any { min_s } else { 0.0 },
        (Compositing::Average, _, _) => out[0] = if count > 0 { sum_s / count as f64 } else { 0.0 },
        // Over the background: out = C + (1 − A)·bg per channel (grey: C for every channel).
        (_, Some(bg), ch) => {
            for (i, o) in out.iter_mut().enumerate().take(ch) {
                *o = c[i] + (1.0 - a) * bg[i];
            }
        }
        (_, None, 1) => out[0] = c[0],
        (_, None, _) => out.copy_from_slice(&[c[0], c[1], c[2], a]),
    }
}

/// Channels of the reference image (§ Classification, § Output): MIP and grey transfer
/// functions 1, colour 4; over a background 1 if colours and background are grey, else 3.
pub fn reference_channels(scene: &Scene) -> usize {
    let grey = scene.compositing.always_grey() || scene.tf.is_grey();
    match scene.background {
        _ if scene.compositing.always_grey() => 1,
        None if grey => 1,
        None => 4,
        Some(b) if grey && b[0] == b[1] && b[1] == b[2] => 1,
        Some(_) => 3,
    }
}

/// The reference image of `vol` (level 0) under `scene`, rows in parallel on every core. A
/// scene at a coarser level recomputes that level's voxels from `vol` first
/// ([`Volume::level`]).
pub fn render_reference(vol: &Volume, scene: &Scene) -> RefImage {
    let coarse;
    let grid = if scene.level == 0 {
        vol
    } else {
        coarse = vol.level(scene.level);
        &coarse
    };
    render_reference_grid(vol, grid, scene)
}

/// [`render_reference`] with level `scene.level`'s voxels already computed (`grid`).
pub fn render_reference_grid(vol: &Volume, grid: &Volume, scene: &Scene) -> RefImage {
    let (origin, factor) = scene
        .level_grid
        .unwrap_or((level_offset(vol.spacing, scene.level), 1 << scene.level));
    let rays = Rays::new(vol.dims, vol.spacing, &scene.camera, origin, factor);
    let (w, h) = (scene.camera.width, scene.camera.height);
    let channels = reference_channels(scene);
    let mut data = vec![0.0; w as usize * h as usize * channels];
    let row_len = w as usize * channels;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let rows_per = (h as usize).div_ceil(threads).max(1);
    std::thread::scope(|sc| {
        for (chunk_i, chunk) in data.chunks_mut(rows_per * row_len).enumerate() {
            let rays = &rays;
            sc.spawn(move || {
                for (r, row) in chunk.chunks_mut(row_len).enumerate() {
                    let py = (chunk_i * rows_per + r) as u32;
                    for (px, out) in row.chunks_mut(channels).enumerate() {
                        pixel(grid, scene, rays, px as u32, py, out);
                    }
                }
            });
        }
    });
    RefImage {
        width: w,
        height: h,
        channels,
        data,
    }
}

/// The level `LevelChoice::Auto { bias }` picks, from its documented rule (`--lod auto[:BIAS]`:
/// "the finest level whose voxels are not smaller on screen than BIAS pixels";
/// `docs/rendering.md` § Rendering a level): a pixel's world size at the focus is the
/// orthographic pixel `h`, or for a perspective view the tangent step `t` times the eye's
/// distance `D` from the focus; a level's voxels are `min(s_l)` wide (the CLI's wording does not
/// say which side of an anisotropic voxel counts; the renderer, and now the page, take the
/// smallest); the first level with `min(s_l) ≥ bias · footprint`, or the coarsest when none is.
/// Compared exactly (the renderer allows a relative 10⁻⁹; tests avoid the thresholds).
pub fn reference_auto_level(
    dims: [usize; 3],
    s0: V3,
    cam: &Camera,
    bias: f64,
    level_count: u32,
) -> u32 {
    let rays = Rays::new(dims, s0, cam, [0.0; 3], 1);
    let footprint = match rays.eye {
        None => rays.pixel,
        Some(e) => {
            let v = [0, 1, 2].map(|a| rays.focus[a] - e[a]);
            rays.pixel * dot(v, v).sqrt()
        }
    };
    let min0 = s0[0].min(s0[1]).min(s0[2]);
    (0..level_count)
        .find(|&l| min0 * (1u64 << l) as f64 >= bias * footprint)
        .unwrap_or(level_count - 1)
}

// ---------------------------------------------------------------------------------------------
// Comparison
// ---------------------------------------------------------------------------------------------

/// The 8-bit level of a float channel: `round(255·x)`, x clamped to [0,1].
pub fn level(x: f64) -> i32 {
    (x.clamp(0.0, 1.0) * 255.0).round() as i32
}

/// How a brickcast image differs from the reference, in 8-bit levels over every channel.
#[derive(Clone, Debug)]
pub struct Comparison {
    pub values: usize,
    pub max_diff: i32,
    pub within1: f64,
    pub within2: f64,
    pub mean_abs: f64,
    pub mean_signed: f64,
    /// Worst value: (x, y, channel), brickcast's value, the reference's.
    pub worst: (u32, u32, usize),
    pub worst_values: (f32, f64),
}

pub fn compare(image: &Image, reference: &RefImage) -> Comparison {
    assert_eq!(
        (image.width, image.height, image.channels),
        (reference.width, reference.height, reference.channels),
        "image shapes differ"
    );
    let ch = image.channels;
    let (mut max_diff, mut w1, mut w2, mut sum, mut signed) = (0, 0usize, 0usize, 0i64, 0i64);
    let mut worst = (0, 0, 0);
    let mut worst_values = (0.0, 0.0);
    for (i, (&a, &b)) in image.data.iter().zip(&reference.data).enumerate() {
        let d = level(a as f64) - level(b);
        let ad = d.abs();
        if ad > max_diff {
            max_diff = ad;
            let p = i / ch;
            worst = (
                (p % image.width as usize) as u32,
                (p / image.width as usize) as u32,
                i % ch,
            );
            worst_values = (a, b);
        }
        w1 += (ad <= 1) as usize;
        w2 += (ad <= 2) as usize;
        sum += ad as i64;
        signed += d as i64;
    }
    let n = image.data.len().max(1) as f64;
    Comparison {
        values: image.data.len(),
        max_diff,
        within1: w1 as f64 / n,
        within2: w2 as f64 / n,
        mean_abs: sum as f64 / n,
        mean_signed: signed as f64 / n,
        worst,
        worst_values,
    }
}

impl Comparison {
    /// One table line: `label | max | % ±1 | % ±2 | mean |err| | mean signed`.
    pub fn line(&self, label: &str) -> String {
        format!(
            "| {label:<52} | {:>3} | {:>8.4} | {:>8.4} | {:.4} | {:+.4} |",
            self.max_diff,
            100.0 * self.within1,
            100.0 * self.within2,
            self.mean_abs,
            self.mean_signed
        )
    }

    /// Checks the accuracy contract: `|diff| ≤ 2` on at least `min_within2` of the values and
    /// `|diff| ≤ max` everywhere.
    pub fn check(&self, label: &str, min_within2: f64, max: i32) -> Result<(), String> {
        if self.within2 >= min_within2 && self.max_diff <= max {
            return Ok(());
        }
        let (x, y, c) = self.worst;
        Err(format!(
            "{label}: accuracy contract broken: {:.4}% of {} values within ±2 levels (need \
             {:.4}%), max error {} levels (allowed {max}); worst at pixel (x={x}, y={y}) \
             channel {c}: brickcast {} (level {}), reference {} (level {}); mean |err| {:.4}",
            100.0 * self.within2,
            self.values,
            100.0 * min_within2,
            self.max_diff,
            self.worst_values.0,
            level(self.worst_values.0 as f64),
            self.worst_values.1,
            level(self.worst_values.1),
            self.mean_abs,
        ))
    }

    /// The contract for an image of `pixels` pixels: ±2 on 99.9 % and ±6 everywhere; images of
    /// under 1000 pixels (where 99.9 % would mean every pixel) need ±2 on 99 %.
    pub fn check_contract(&self, label: &str, pixels: usize) -> Result<(), String> {
        let frac = if pixels < 1000 { 0.99 } else { 0.999 };
        self.check(label, frac, 6)
    }
}
