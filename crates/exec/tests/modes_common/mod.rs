//! Helpers of the mode-equivalence, liveness and fault tests: in-memory stores (optionally behind a `FaultyStorage` or `ThrottledStorage`), renders run on
//! a watchdog thread (a hang fails the test instead of the suite), the bricks an image needs,
//! and bit-exact image comparison.

#![allow(dead_code)]

use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use brickcast_exec::{
    render_cancellable, AnyStore, CancelToken, ExecError, RenderOptions, RenderStats,
};
use brickcast_render::{advance, BrickSet, Image, RayState};
use brickcast_store::{Brick, MemStorage, Storage, Store};

// ---------------------------------------------------------------------------------------------
// Stores (random volumes are the testkit's `RawVolume::random`)
// ---------------------------------------------------------------------------------------------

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
    cancel: Option<CancelToken>,
    timeout: Duration,
) -> Result<(RenderResult, Duration), String> {
    let (tx, rx) = mpsc::channel();
    let store2 = Arc::clone(store);
    let opts2 = opts.clone();
    let cancel = cancel.unwrap_or_default();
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
    let c = &opts.frame.camera;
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
        opts.frame.mode,
        opts.frame.prefetch,
        opts.frame.group,
        opts.session.memory,
        opts.session.readers,
        opts.session.threads,
        c.projection,
        c.view,
        c.up,
        c.width,
        c.height,
        c.step,
        opts.frame.transfer,
        opts.frame.compositing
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
    let view = opts.frame.camera.view(h.dims, h.spacing).expect("view");
    let classifier = opts.frame.classifier_for(h, 1).expect("classifier");
    let grid = store.grid();
    let all: Vec<Brick> = (0..grid.brick_count())
        .map(|i| store.read_brick(i).expect("read brick"))
        .collect();
    let mut shown = vec![false; all.len()];
    // Bricks the request skips as transparent are never needed.
    let transparent = opts.frame.transparent_bricks(store, &classifier);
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
