//! A float64 reference renderer, written from `docs/rendering.md` alone (not from the kernel):
//! every quantity of the rendering model is computed in f64, exactly as the page states it —
//! no fixed point, no tables, no per-brick logic. It is deliberately slow and short.
//! One diagnostic switch, `Scene::kernel_positions`, takes sample positions as the page says
//! the kernel computes them (f32 ray, 1/256 rounding), to tell those documented
//! approximations apart from bugs.
//!
//! Also: dense volumes as f64 values (from the testkit's volumes, functions, sources or the
//! shared data sets), in-memory stores of them, and the image comparison the accuracy tests
//! report.

use std::time::Instant;

use brickcast_exec::{FrameRequest, RenderOptions, SessionOptions};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, Image, Projection, TransferFunction, ValueRange,
};
use brickcast_store::{MemStorage, Store, VolumeSource, VoxelType};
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
    /// Off (the model): exact f64 sample positions. On: sample positions as the kernel's
    /// documented approximation computes them (`docs/rendering.md`, "How the kernel computes
    /// this", steps 1–2): an f32 voxel-space ray `p'_k = o' + k·w'`, the inside-box test on
    /// `p'_k` in f32, and each coordinate rounded to the nearest 1/256 — interpolation,
    /// classification and compositing stay f64. Used only to tell those approximations apart
    /// from bugs (steep data, NaN voxels, samples within f32 rounding of a face).
    pub kernel_positions: bool,
    /// Gradient shading (`docs/rendering.md` § BlinnPhong), or `None`.
    pub shading: Option<BlinnPhong>,
}

impl Scene {
    /// The default scene (linear TF, default range, emission–absorption) for `camera`.
    pub fn new(vol: &Volume, camera: Camera) -> Scene {
        Scene {
            camera,
            tf: TransferFunction::Linear,
            range: vol.default_range(),
            compositing: Compositing::EmissionAbsorption,
            kernel_positions: false,
            shading: None,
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
                shading: self.shading,
                ..FrameRequest::default()
            },
            session: SessionOptions {
                threads,
                ..SessionOptions::default()
            },
        }
    }
}

/// The rays of an image (the Camera section of the model).
struct Rays {
    /// Perspective eye, or `None` for orthographic.
    eye: Option<V3>,
    centre: V3,
    radius: f64,
    d: V3,
    r: V3,
    u: V3,
    /// Pixel size h (orthographic) or tangent step t (perspective).
    pixel: f64,
    /// Sample distance Δ and the largest sample index floor(L/Δ).
    delta: f64,
    k_max: u64,
    width: u32,
    height: u32,
}

impl Rays {
    fn new(vol: &Volume, cam: &Camera) -> Rays {
        let s = vol.spacing;
        let n = vol.dims;
        let d = normalize(cam.view);
        let mut up = normalize(cam.up);
        if dot(d, up).abs() > 0.999 {
            up = [0.0, 0.0, 1.0];
            if dot(d, up).abs() > 0.999 {
                up = [0.0, 1.0, 0.0];
            }
        }
        let r = normalize(cross(d, up));
        let u = cross(r, d);
        let extent = [0, 1, 2].map(|a| (n[a] - 1) as f64 * s[a]);
        let centre = extent.map(|e| e / 2.0);
        let min_s = s[0].min(s[1]).min(s[2]);
        let radius = if n == [1, 1, 1] {
            min_s / 2.0
        } else {
            dot(extent, extent).sqrt() / 2.0
        };
        let side = cam.width.max(cam.height) as f64;
        let delta = cam.step * min_s;
        let (eye, pixel, length) = match cam.projection {
            Projection::Orthographic => (None, 2.0 * radius / side, 2.0 * radius),
            Projection::Perspective { fov_degrees } => {
                let half = fov_degrees.to_radians() / 2.0;
                let dist = radius / half.sin();
                let eye = [0, 1, 2].map(|a| centre[a] - dist * d[a]);
                (Some(eye), 2.0 * half.tan() / side, dist + radius)
            }
        };
        Rays {
            eye,
            centre,
            radius,
            d,
            r,
            u,
            pixel,
            delta,
            k_max: (length / delta).floor() as u64,
            width: cam.width,
            height: cam.height,
        }
    }

    /// World origin and unit direction of pixel (px, py).
    fn ray(&self, px: u32, py: u32) -> (V3, V3) {
        let a = (px as f64 + 0.5) - self.width as f64 / 2.0;
        let b = self.height as f64 / 2.0 - (py as f64 + 0.5);
        let (h, r, u, d) = (self.pixel, self.r, self.u, self.d);
        match self.eye {
            None => {
                let o = [0, 1, 2]
                    .map(|i| self.centre[i] + a * h * r[i] + b * h * u[i] - self.radius * d[i]);
                (o, d)
            }
            Some(e) => (
                e,
                normalize([0, 1, 2].map(|i| d[i] + a * h * r[i] + b * h * u[i])),
            ),
        }
    }
}

/// Trilinear interpolation at voxel-space position `q` (inside the closed box).
fn trilinear(vol: &Volume, q: V3) -> f64 {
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

/// Renders one pixel: grey `[C]`/`[max s]` or `[C_r, C_g, C_b, A]`.
fn pixel(vol: &Volume, scene: &Scene, rays: &Rays, px: u32, py: u32, out: &mut [f64]) {
    let (o, w) = rays.ray(px, py);
    let s = vol.spacing;
    let n = vol.dims;
    let min_s = s[0].min(s[1]).min(s[2]);
    let exponent = rays.delta / min_s;
    let grey = out.len() == 1;
    let (mut c, mut a, mut max_s) = ([0.0f64; 3], 0.0f64, 0.0f64);
    for k in 0..=rays.k_max {
        let q = if scene.kernel_positions {
            let p = [0, 1, 2].map(|i| {
                let (o32, w32) = ((o[i] / s[i]) as f32, (rays.delta * w[i] / s[i]) as f32);
                o32 + k as f32 * w32
            });
            if !(0..3).all(|i| p[i] >= 0.0 && p[i] <= (n[i] - 1) as f32) {
                continue;
            }
            p.map(|x| (x * 256.0 + 0.5) as i32 as f64 / 256.0)
        } else {
            let t = k as f64 * rays.delta;
            let q = [0, 1, 2].map(|i| (o[i] + t * w[i]) / s[i]);
            if !(0..3).all(|i| q[i] >= 0.0 && q[i] <= (n[i] - 1) as f64) {
                continue;
            }
            q
        };
        let v = trilinear(vol, q);
        // A sample that reads a non-finite voxel is transparent (docs/rendering.md).
        if !v.is_finite() {
            continue;
        }
        let sv = scene.range.normalise(v);
        match scene.compositing {
            Compositing::Mip => max_s = max_s.max(sv),
            Compositing::EmissionAbsorption => {
                let (alpha, colour) = scene.tf.eval(sv);
                let alpha = 1.0 - (1.0 - alpha).powf(exponent);
                let (m, highlight) = match &scene.shading {
                    Some(sh) if alpha > 0.0 => phong(sh, gradient(vol, q), w),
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
    match (scene.compositing, grey) {
        (Compositing::Mip, _) => out[0] = max_s,
        (_, true) => out[0] = c[0],
        (_, false) => out.copy_from_slice(&[c[0], c[1], c[2], a]),
    }
}

/// The reference image of `vol` under `scene`, rows in parallel on every core.
pub fn render_reference(vol: &Volume, scene: &Scene) -> RefImage {
    let rays = Rays::new(vol, &scene.camera);
    let (w, h) = (scene.camera.width, scene.camera.height);
    let channels = if scene.compositing == Compositing::Mip || scene.tf.is_grey() {
        1
    } else {
        4
    };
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
                        pixel(vol, scene, rays, px as u32, py, out);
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
