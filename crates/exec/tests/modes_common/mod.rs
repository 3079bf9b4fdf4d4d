//! Helpers of the mode-equivalence, liveness and fault tests: random structured volumes,
//! in-memory stores (optionally behind a `FaultyStorage` or `ThrottledStorage`), renders run on
//! a watchdog thread (a hang fails the test instead of the suite), the bricks an image needs,
//! and bit-exact image comparison.

#![allow(dead_code)]

use std::io::Cursor;
use std::sync::atomic::AtomicBool;
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use brickcast_exec::{render_cancellable, AnyStore, ExecError, RenderOptions, RenderStats};
use brickcast_render::{advance, BrickSet, Image, RayState};
use brickcast_store::{
    write_store, Brick, MemSource, MemStorage, Storage, Store, VolumeMeta, VoxelType, WriteOptions,
};

// ---------------------------------------------------------------------------------------------
// Random volumes
// ---------------------------------------------------------------------------------------------

/// splitmix64: a case is reproducible from its seed.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in `0..n` (n > 0).
    pub fn below(&mut self, n: u64) -> u64 {
        self.next() % n.max(1)
    }
}

/// How a random volume is filled. Every kind but `Noise` leaves empty (zero) regions, so that
/// many bricks are constant and many rays cross empty space.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Content {
    /// Independent values everywhere.
    Noise,
    /// Zero, with a few random boxes and balls of noisy or constant values.
    Shapes,
    /// Zero on one side of a random plane, a smooth ramp plus noise on the other.
    HalfSpace,
    /// Zero, with ~3 % of voxels set.
    Sparse,
    /// Piecewise constant in 3–7 voxel blocks, half of them zero.
    Blocks,
}

pub const CONTENTS: [Content; 5] = [
    Content::Noise,
    Content::Shapes,
    Content::HalfSpace,
    Content::Sparse,
    Content::Blocks,
];

pub const VOXEL_TYPES: [VoxelType; 4] = [
    VoxelType::U8,
    VoxelType::U16,
    VoxelType::I16,
    VoxelType::F32,
];

/// A dense volume as little-endian voxel bytes.
#[derive(Clone, Debug)]
pub struct Vol {
    pub dims: [u64; 3],
    pub ty: VoxelType,
    pub spacing: [f64; 3],
    pub bytes: Vec<u8>,
}

fn type_range(ty: VoxelType) -> (f64, f64) {
    match ty {
        VoxelType::U8 => (0.0, 255.0),
        VoxelType::U16 => (0.0, 65535.0),
        VoxelType::I16 => (-32768.0, 32767.0),
        VoxelType::F32 => (-1000.0, 1000.0),
    }
}

fn push_value(out: &mut Vec<u8>, ty: VoxelType, v: f64) {
    match ty {
        VoxelType::U8 => out.push(v.round().clamp(0.0, 255.0) as u8),
        VoxelType::U16 => {
            out.extend_from_slice(&(v.round().clamp(0.0, 65535.0) as u16).to_le_bytes())
        }
        VoxelType::I16 => {
            out.extend_from_slice(&(v.round().clamp(-32768.0, 32767.0) as i16).to_le_bytes())
        }
        VoxelType::F32 => out.extend_from_slice(&(v as f32).to_le_bytes()),
    }
}

/// A random volume of `dims` (each ≥ 1) whose content is drawn from `seed`.
pub fn random_volume(
    dims: [u64; 3],
    ty: VoxelType,
    spacing: [f64; 3],
    content: Content,
    seed: u64,
) -> Vol {
    let mut rng = Rng(seed);
    let (lo, hi) = type_range(ty);
    // Values span the type's whole range for u8 and part of it otherwise, so the default value
    // range gives visible, partly translucent images.
    let span_hi = if ty == VoxelType::U8 {
        hi
    } else {
        hi.min(4095.0)
    };
    let val = |t: f64| t.clamp(0.0, 1.0) * span_hi;
    let _ = lo;
    let [nx, ny, nz] = dims;
    let n = (nx * ny * nz) as usize;
    let mut out = Vec::with_capacity(n * ty.size());
    // Shapes: (centre, half-size, ball?, value, noisy?)
    #[allow(clippy::type_complexity)]
    let shapes: Vec<([f64; 3], [f64; 3], bool, f64, bool)> = (0..1 + rng.below(4))
        .map(|_| {
            let c = [
                rng.unit() * nx as f64,
                rng.unit() * ny as f64,
                rng.unit() * nz as f64,
            ];
            let h = [
                1.0 + rng.unit() * nx as f64 / 3.0,
                1.0 + rng.unit() * ny as f64 / 3.0,
                1.0 + rng.unit() * nz as f64 / 3.0,
            ];
            (
                c,
                h,
                rng.unit() < 0.5,
                0.2 + 0.8 * rng.unit(),
                rng.unit() < 0.5,
            )
        })
        .collect();
    let normal = [rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5];
    let offset = rng.unit() - 0.5;
    let block = 3 + rng.below(5);
    let block_vals: Vec<f64> = (0..4096)
        .map(|_| if rng.unit() < 0.5 { 0.0 } else { rng.unit() })
        .collect();
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let p = [i as f64, j as f64, k as f64];
                let t = match content {
                    Content::Noise => rng.unit(),
                    Content::Shapes => {
                        let mut t = 0.0;
                        for (c, h, ball, v, noisy) in &shapes {
                            let q: Vec<f64> = (0..3).map(|a| (p[a] - c[a]) / h[a]).collect();
                            let inside = if *ball {
                                q.iter().map(|x| x * x).sum::<f64>() <= 1.0
                            } else {
                                q.iter().all(|x| x.abs() <= 1.0)
                            };
                            if inside {
                                t = if *noisy {
                                    v * (0.5 + 0.5 * rng.unit())
                                } else {
                                    *v
                                };
                            }
                        }
                        t
                    }
                    Content::HalfSpace => {
                        let s: f64 = (0..3)
                            .map(|a| normal[a] * (p[a] / dims[a].max(2) as f64 - 0.5))
                            .sum();
                        if s > offset * 0.5 {
                            (0.3 + s).clamp(0.0, 1.0) * (0.8 + 0.2 * rng.unit())
                        } else {
                            0.0
                        }
                    }
                    Content::Sparse => {
                        if rng.unit() < 0.03 {
                            rng.unit()
                        } else {
                            0.0
                        }
                    }
                    Content::Blocks => {
                        let b = (i / block) + 16 * (j / block) + 256 * (k / block);
                        block_vals[b as usize % block_vals.len()]
                    }
                };
                push_value(&mut out, ty, val(t));
            }
        }
    }
    assert_eq!(out.len(), n * ty.size());
    Vol {
        dims,
        ty,
        spacing,
        bytes: out,
    }
}

/// The store file of a volume, in memory.
pub fn store_bytes(vol: &Vol, brick: u32, halo: u32) -> Vec<u8> {
    let meta = VolumeMeta {
        dims: vol.dims,
        voxel_type: vol.ty,
        spacing: vol.spacing,
        origin: [0.0; 3],
    };
    let mut src = MemSource::new(meta, vol.bytes.clone());
    let mut out = Cursor::new(Vec::new());
    write_store(
        &mut out,
        "random-volume".as_ref(),
        &mut src,
        WriteOptions {
            brick,
            halo,
            ..WriteOptions::default()
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .expect("write_store");
    out.into_inner()
}

/// A store over any storage, shareable with a watchdog thread.
pub fn open(storage: impl Storage + 'static) -> Arc<AnyStore> {
    let b: Box<dyn Storage> = Box::new(storage);
    Arc::new(Store::from_storage(b).expect("open store"))
}

/// A plain in-memory store named `name`.
pub fn mem_store(name: &str, bytes: &[u8]) -> Arc<AnyStore> {
    open(MemStorage::new(name, bytes.to_vec()))
}

// ---------------------------------------------------------------------------------------------
// Renders on a watchdog thread
// ---------------------------------------------------------------------------------------------

pub type RenderResult = Result<(Image, RenderStats), ExecError>;

/// Runs a render on its own thread and waits at most `timeout`. `Err` (with what was asked)
/// when it did not finish in time: the thread is left behind (it cannot be stopped), so a hang
/// fails the test instead of hanging the suite. A panic in the render is reported as `Err` too.
pub fn render_with_timeout(
    store: &Arc<AnyStore>,
    opts: &RenderOptions,
    cancel: Option<Arc<AtomicBool>>,
    timeout: Duration,
) -> Result<(RenderResult, Duration), String> {
    let (tx, rx) = mpsc::channel();
    let store2 = Arc::clone(store);
    let opts2 = opts.clone();
    let cancel = cancel.unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let t0 = Instant::now();
    std::thread::Builder::new()
        .name("watched-render".into())
        .spawn(move || {
            let r = render_cancellable(&store2, &opts2, Instant::now(), &cancel);
            let _ = tx.send(r);
        })
        .expect("spawn render thread");
    match rx.recv_timeout(timeout) {
        Ok(r) => Ok((r, t0.elapsed())),
        Err(mpsc::RecvTimeoutError::Timeout) => {
            dump_threads();
            // Tell a hang from a machine too loaded to finish in time: wait a while longer
            // (this only delays a failing test).
            let verdict = match rx.recv_timeout(GRACE) {
                Ok(_) => format!(
                    "render took {:?}, over the {timeout:?} limit (but finished: an overloaded \
                     machine, or a livelock that resolved)",
                    t0.elapsed()
                ),
                Err(_) => format!(
                    "render did not finish within {:?} (hang or deadlock; set BRICKCAST_HANG_DUMP=1 \
                     for the threads' stacks)",
                    t0.elapsed()
                ),
            };
            Err(format!("{verdict}: {}", describe(store, opts)))
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            Err(format!("render thread panicked: {}", describe(store, opts)))
        }
    }
}

/// How much longer a render that overran its limit is given, to diagnose it.
pub const GRACE: Duration = Duration::from_secs(40);

/// With `BRICKCAST_HANG_DUMP` set, prints every thread's stack (via gdb) to diagnose a hang.
pub fn dump_threads() {
    if std::env::var_os("BRICKCAST_HANG_DUMP").is_none() {
        return;
    }
    let pid = std::process::id().to_string();
    match std::process::Command::new("gdb")
        .args(["-p", &pid, "-batch", "-ex", "thread apply all bt"])
        .output()
    {
        Ok(o) => eprintln!("{}", String::from_utf8_lossy(&o.stdout)),
        Err(e) => eprintln!("(cannot run gdb: {e})"),
    }
}

/// The render settings that matter for scheduling, in one line.
pub fn describe(store: &AnyStore, opts: &RenderOptions) -> String {
    let h = store.header();
    let c = &opts.camera;
    format!(
        "store {} dims {:?} {} brick {} halo {} ({} bricks, minimum budget {}); mode {:?} \
         prefetch {:?} group {} memory {:?} readers {} threads {}; camera {:?} view {:?} up {:?} \
         {}x{} step {}; transfer {:?} compositing {:?}",
        store.path().display(),
        h.dims,
        h.voxel_type,
        h.brick,
        h.halo,
        store.grid().brick_count(),
        brickcast_exec::minimum_budget(store),
        opts.mode,
        opts.prefetch,
        opts.group,
        opts.memory,
        opts.readers,
        opts.threads,
        c.projection,
        c.view,
        c.up,
        c.width,
        c.height,
        c.step,
        opts.transfer,
        opts.compositing
    )
}

// ---------------------------------------------------------------------------------------------
// Bricks an image needs
// ---------------------------------------------------------------------------------------------

/// A brick set that holds every brick, but reveals only those marked.
struct Revealed<'a> {
    all: &'a [Brick],
    shown: &'a [bool],
}
impl BrickSet for Revealed<'_> {
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.shown[index as usize].then(|| &self.all[index as usize])
    }
}

/// The distinct bricks the rays of `opts` need: each ray is advanced with the kernel, and a
/// brick is revealed whenever a ray asks for it (including early ray termination, so bricks
/// behind opaque material are not counted).
pub fn needed_bricks(store: &AnyStore, opts: &RenderOptions) -> Vec<u64> {
    let h = store.header();
    let view = opts.camera.view(h.dims, h.spacing).expect("view");
    let classifier = opts.classifier_for(h).expect("classifier");
    let grid = store.grid();
    let all: Vec<Brick> = (0..grid.brick_count())
        .map(|i| store.read_brick(i).expect("read brick"))
        .collect();
    let mut shown = vec![false; all.len()];
    // Bricks the request skips as transparent are never needed.
    let transparent = opts.transparent_bricks(store, &classifier);
    for py in 0..view.height {
        for px in 0..view.width {
            let ray = view.ray(px, py);
            let mut st = RayState::new(&ray);
            loop {
                let revealed = Revealed {
                    all: &all,
                    shown: &shown,
                };
                let set = brickcast_render::Skipping {
                    bricks: &revealed,
                    transparent: &transparent,
                };
                match advance(&ray, &mut st, grid, &set, &classifier) {
                    None => break,
                    Some(b) => {
                        assert!(!shown[b as usize], "advance asked for a resident brick {b}");
                        shown[b as usize] = true;
                    }
                }
            }
        }
    }
    (0..all.len() as u64)
        .filter(|&b| shown[b as usize])
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Images
// ---------------------------------------------------------------------------------------------

/// `None` if the images are bit-identical, else a description of the first difference.
pub fn bit_difference(a: &Image, b: &Image) -> Option<String> {
    if (a.width, a.height, a.channels) != (b.width, b.height, b.channels) {
        return Some(format!(
            "shapes differ: {}x{}x{} vs {}x{}x{}",
            a.width, a.height, a.channels, b.width, b.height, b.channels
        ));
    }
    let diffs: Vec<usize> = (0..a.data.len())
        .filter(|&i| a.data[i].to_bits() != b.data[i].to_bits())
        .collect();
    let &i = diffs.first()?;
    let ch = a.channels;
    let p = i / ch;
    Some(format!(
        "{} of {} values differ; first at pixel ({}, {}) channel {}: {} ({:#010x}) vs {} ({:#010x})",
        diffs.len(),
        a.data.len(),
        p as u32 % a.width,
        p as u32 / a.width,
        i % ch,
        a.data[i],
        a.data[i].to_bits(),
        b.data[i],
        b.data[i].to_bits()
    ))
}
