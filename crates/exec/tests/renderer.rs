//! The long-lived renderer (`brickcast_exec::Renderer`, semantics in `renderer/mod.rs`):
//!
//! * a sequence of different frames (views, transfer functions, compositing, shading, levels,
//!   crops, backgrounds, modes, prefetch orders) through ONE renderer gives images
//!   bit-identical to the one-shot `brickcast_exec::render` of each, with the session unbounded
//!   and with budgets from the minimum up (so the cache evicts), twice over (the second time
//!   from a warm cache);
//! * a repeated frame with an unbounded session reads nothing and reports its cache hits;
//! * the memory budget: what each frame's stats and the renderer report stays within it (see
//!   `budgets_hold` for exactly what the renderer guarantees);
//! * progressive rendering: one pass per level from the coarsest to the target, each the
//!   image of that level, the last identical to `render`, `first_image_s ≤ total_s`;
//! * cancellation from another thread at random moments: `Interrupted`, never an `Ok` with a
//!   partial image, and the next frame on the same renderer is exact; the latency from
//!   `cancel()` to the return is measured and printed (median and max);
//! * supersede: the older of two frames submitted from two threads returns `Interrupted` or
//!   completes exactly, the newer is exact; without supersede both complete exactly.
//!
//! Every render runs on a watchdog thread, so a hang fails the test instead of hanging the
//! suite.

mod modes_common;

use std::sync::mpsc;
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use brickcast_exec::{
    minimum_budget, CancelToken, ExecError, FrameRequest, LevelChoice, Mode, PrefetchOrder,
    RenderOptions, RenderStats, Renderer, SessionOptions,
};
use brickcast_render::{
    BlinnPhong, Camera, Compositing, Image, Projection, TransferFunction, ValueRange,
};
use brickcast_store::{
    Levels, MemStorage, Phantom, Storage, Store, ThrottledStorage, VoxelType, WriteOptions,
};
use brickcast_testkit::{Content, RawVolume, Rng};
use modes_common::bit_difference;

/// Longest any render of these tests may take before it counts as a hang.
const WATCHDOG: Duration = Duration::from_secs(30);

// ---------------------------------------------------------------------------------------------
// Stores, frames, watchdog
// ---------------------------------------------------------------------------------------------

/// A 60×44×36 u16 volume of random shapes with two coarser levels, bricks of 8 with a halo of
/// 2 (shading): 8×6×5 bricks at level 0, 4×3×3 (partial ones too) at level 1, 2×2×2 at 2.
fn volume() -> RawVolume {
    RawVolume::random([60, 44, 36], VoxelType::U16, Content::Shapes, 21)
        .with_spacing([1.0, 1.0, 1.2])
}

fn mem_store() -> Store<MemStorage> {
    volume().store_named(
        "renderer-test",
        WriteOptions {
            brick: 8,
            halo: 2,
            levels: Levels::Count(2),
            ..WriteOptions::default()
        },
    )
}

fn camera(view: [f64; 3], w: u32, h: u32) -> Camera {
    Camera {
        view,
        width: w,
        height: h,
        ..Camera::default()
    }
}

/// A sequence of different frames: every kind of change a viewer makes between two frames.
fn frames() -> Vec<(&'static str, FrameRequest)> {
    let base = FrameRequest {
        camera: camera([0.3, -0.4, 1.0], 40, 32),
        // Faint enough that rays cross most of the volume.
        range: Some(ValueRange {
            lo: 0.0,
            hi: 6000.0,
        }),
        ..FrameRequest::default()
    };
    let f = |what, set: &dyn Fn(&mut FrameRequest)| {
        let mut frame = base.clone();
        set(&mut frame);
        (what, frame)
    };
    vec![
        f("base", &|_| {}),
        f("another view", &|f| f.camera.view = [1.0, 1.0, 1.0]),
        f("program mode, rays order", &|f| {
            f.mode = Mode::Program;
            f.prefetch = PrefetchOrder::Rays;
            f.camera.view = [-1.0, 0.2, 0.1];
        }),
        f("conventional, viridis", &|f| {
            f.mode = Mode::Conventional;
            f.transfer = TransferFunction::named("viridis").unwrap();
        }),
        f("level 1", &|f| f.level = LevelChoice::Fixed(1)),
        f("mip, level 2", &|f| {
            f.compositing = Compositing::Mip;
            f.level = LevelChoice::Fixed(2);
        }),
        f("shaded, opaque", &|f| {
            f.shading = Some(BlinnPhong::default());
            f.range = Some(ValueRange {
                lo: 0.0,
                hi: 1500.0,
            });
            f.transfer = TransferFunction::named("bone").unwrap();
        }),
        f("crop, zoom, background", &|f| {
            f.camera.crop = Some([4.0, 40.0, 0.0, 30.0, 5.0, 1e3]);
            f.camera.zoom = 1.6;
            f.background = Some([0.1, 0.2, 0.3]);
        }),
        f("perspective, turned, level auto", &|f| {
            f.camera.projection = Projection::Perspective { fov_degrees: 40.0 };
            f.camera.azimuth = 40.0;
            f.camera.elevation = 20.0;
            f.level = LevelChoice::Auto { bias: 1.5 };
        }),
        f("conventional level 1 shaded", &|f| {
            f.mode = Mode::Conventional;
            f.level = LevelChoice::Fixed(1);
            f.shading = Some(BlinnPhong::default());
        }),
        f("program, groups, focus", &|f| {
            f.mode = Mode::Program;
            f.group = 3;
            f.camera.focus = Some([10.0, 30.0, 20.0]);
        }),
        f("data, no skipping, step 0.7", &|f| {
            f.skip_empty = false;
            f.skip_occluded = false;
            f.camera.step = 0.7;
        }),
        f("base again", &|_| {}),
        f("level 2 again, data", &|f| f.level = LevelChoice::Fixed(2)),
    ]
}

/// Runs `f` on its own thread, failing the test if it takes longer than [`WATCHDOG`].
fn watched<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("watched".into())
        .spawn(move || {
            let _ = tx.send(f());
        })
        .expect("spawn");
    match rx.recv_timeout(WATCHDOG) {
        Ok(v) => v,
        Err(mpsc::RecvTimeoutError::Timeout) => {
            modes_common::dump_threads();
            panic!("{what}: did not finish within {WATCHDOG:?} (hang?)")
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("{what}: panicked"),
    }
}

type Result2 = Result<(Image, RenderStats), ExecError>;

fn render_on<S: Storage + 'static>(
    r: &Arc<Renderer<S>>,
    frame: &FrameRequest,
    cancel: &CancelToken,
) -> Result2 {
    let (r, frame, cancel) = (Arc::clone(r), frame.clone(), cancel.clone());
    watched("renderer frame", move || r.render(&frame, &cancel))
}

/// The one-shot image of `frame` (a fresh renderer, unbounded).
fn one_shot<S: Storage>(store: &Store<S>, frame: &FrameRequest) -> Image {
    let opts = RenderOptions {
        frame: frame.clone(),
        session: SessionOptions {
            threads: 2,
            ..SessionOptions::default()
        },
    };
    brickcast_exec::render(store, &opts, Instant::now())
        .unwrap_or_else(|e| panic!("one-shot render of {frame:?}: {e}"))
        .0
}

fn session(memory: Option<u64>) -> SessionOptions {
    SessionOptions {
        memory,
        threads: 2,
        readers: 3,
        ..SessionOptions::default()
    }
}

// ---------------------------------------------------------------------------------------------
// Frame sequences
// ---------------------------------------------------------------------------------------------

/// The frame sequence, twice, through one renderer per session (unbounded, and budgets from
/// the minimum up): every image bit-identical to the one-shot render of its frame.
#[test]
fn a_sequence_of_frames_through_one_renderer_is_exact() {
    let store = mem_store();
    let frames = frames();
    let expected: Vec<Image> = frames.iter().map(|(_, f)| one_shot(&store, f)).collect();
    for img in &expected {
        assert!(img.data.iter().any(|&v| v > 0.02), "a black frame");
    }
    let min = minimum_budget(&store);
    let total: u64 = store.index().iter().map(|e| e.length).sum();
    let mut failures = Vec::new();
    for memory in [
        None,
        Some(min),
        Some(2 * min),
        Some(5 * min),
        Some(total / 3),
    ] {
        let r = Arc::new(Renderer::new(store.clone(), session(memory)).unwrap());
        for round in 0..2 {
            for ((what, frame), want) in frames.iter().zip(&expected) {
                let label = format!("memory {memory:?} round {round}: {what}");
                match render_on(&r, frame, &CancelToken::new()) {
                    Err(e) => failures.push(format!("{label}: {e}")),
                    Ok((img, _)) => {
                        if let Some(d) = bit_difference(want, &img) {
                            failures.push(format!("{label}: differs from one-shot: {d}"));
                        }
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} frame(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Minimal case of what the sequence test found: with a budget of the minimum (the largest
/// level-0 brick), a frame of level 1 leaves a small brick of level 1 in the cache; the next
/// level-0 frame keeps it (the cache keeps other levels' bricks up to half the budget), so
/// that frame is planned with the budget less that brick — below the largest brick — and
/// fails, although the renderer accepted the budget and the same frame renders on a fresh one.
#[test]
fn a_level_change_at_the_minimum_budget_still_renders() {
    // 40³ with bricks of 32: level 0's largest brick is 34³ voxels, level 1 (20³) one brick of
    // 22³.
    let vol = RawVolume::random([40, 40, 40], VoxelType::U8, Content::Shapes, 3);
    let store = vol.store_named(
        "budget-levels",
        WriteOptions {
            brick: 32,
            halo: 1,
            levels: Levels::Count(1),
            ..WriteOptions::default()
        },
    );
    let min = minimum_budget(&store);
    for mode in [Mode::Data, Mode::Program] {
        let r = Arc::new(Renderer::new(store.clone(), session(Some(min))).unwrap());
        let mut frame = FrameRequest {
            camera: camera([0.2, 0.5, 1.0], 24, 24),
            mode,
            level: LevelChoice::Fixed(1),
            ..FrameRequest::default()
        };
        render_on(&r, &frame, &CancelToken::new()).unwrap();
        assert!(r.cache_bytes() > 0, "level 1's brick stays cached");
        frame.level = LevelChoice::Fixed(0);
        let want = one_shot(&store, &frame);
        let (img, _) = render_on(&r, &frame, &CancelToken::new()).unwrap_or_else(|e| {
            panic!("{mode:?}: level 0 after level 1 at the minimum budget: {e}")
        });
        assert!(bit_difference(&want, &img).is_none(), "{mode:?}");
    }
}

/// A repeated frame, unbounded, without occlusion skipping: the second reads nothing and
/// finds every brick the first read in the cache, in every mode and at every level.
///
/// With occlusion skipping (the default) the second frame may read bricks the first skipped
/// as occluded: it starts with every brick it needs resident, renders in one batch, and before
/// that batch ends and marks them unreachable, the readers go down the prefetch order to the
/// bricks the first frame never read (nothing else is left in it). That is speculative reading
/// (the image is exact; the bricks read may not even reach the cache, when they are still on
/// their way to the scheduler as the frame ends), but it means "a repeated frame reads
/// nothing" holds only when the first frame read every brick of the order: checked here
/// exactly (no more than the first frame's occluded bricks are read) and printed when it
/// happens.
#[test]
fn a_repeated_frame_reads_nothing() {
    let store = mem_store();
    let mut speculative = Vec::new();
    for (what, frame) in frames() {
        for skip_occluded in [false, true] {
            let frame = FrameRequest {
                skip_occluded,
                ..frame.clone()
            };
            let what = format!("{what}, skip_occluded {skip_occluded}");
            let r = Arc::new(Renderer::new(store.clone(), session(None)).unwrap());
            let (a, first) = render_on(&r, &frame, &CancelToken::new()).unwrap();
            assert!(
                first.bricks_read > 0,
                "{what}: the first frame read nothing"
            );
            assert_eq!(first.cache_hits, 0, "{what}: hits on an empty cache");
            assert_eq!(
                first.cache_bytes, first.bytes_read,
                "{what}: unbounded keeps all"
            );
            let (b, second) = render_on(&r, &frame, &CancelToken::new()).unwrap();
            assert!(bit_difference(&a, &b).is_none(), "{what}");
            assert_eq!(
                second.cache_hits, first.bricks_read,
                "{what}: the repeated frame should find every brick the first read"
            );
            if !skip_occluded || first.bricks_occluded == 0 {
                assert_eq!(
                    (second.bricks_read, second.bytes_read),
                    (0, 0),
                    "{what}: the repeated frame read bricks"
                );
            } else {
                assert!(
                    second.bricks_read <= first.bricks_occluded,
                    "{what}: the repeated frame read {} bricks, the first skipped only {}",
                    second.bricks_read,
                    first.bricks_occluded
                );
                if second.bricks_read > 0 {
                    speculative.push(format!(
                        "{what}: {} of the {} occluded bricks read",
                        second.bricks_read, first.bricks_occluded
                    ));
                }
            }
            // Unbounded, the cache never loses a brick; what the speculative reads fetched may
            // or may not be kept (a brick still on its way to the scheduler when the frame
            // ends is dropped).
            assert!(
                second.cache_bytes >= first.cache_bytes
                    && second.cache_bytes <= first.cache_bytes + second.bytes_read,
                "{what}: cache {} after the first frame, {} after the second, which read {}",
                first.cache_bytes,
                second.cache_bytes,
                second.bytes_read
            );
            assert_eq!(r.cache_bytes(), second.cache_bytes, "{what}");
        }
    }
    for s in &speculative {
        eprintln!("repeated frame, speculative reads: {s}");
    }
}

/// What the renderer guarantees about memory (read from `renderer/mod.rs`, `cache.rs` and the
/// fetcher's protocol), checked on the frame sequence at budgets from the minimum up:
///
/// * after every frame the cache holds at most the budget (`stats.cache_bytes`,
///   `Renderer::cache_bytes`), in every mode;
/// * in the data- and program-driven modes, at every moment of a frame the bricks of the
///   frame's level — carried over from the cache, read, or being read — take at most the
///   budget less what other levels keep cached meanwhile (the cache evicts other levels down
///   to half the budget first), so the two together never exceed the budget;
///   `stats.peak_brick_bytes` reports the first part, so `peak_brick_bytes ≤ budget`, and for
///   a sequence of frames of one level (nothing else cached) `peak_brick_bytes` is the whole;
/// * the conventional mode holds every brick its frame needs at once, whatever the budget (so
///   its peak may exceed it), and the cache is trimmed to the budget afterwards.
#[test]
fn budgets_hold() {
    let store = mem_store();
    let min = minimum_budget(&store);
    let frames = frames();
    let mut conventional_over = 0;
    for memory in [min, 2 * min, 3 * min, 8 * min] {
        let r = Arc::new(Renderer::new(store.clone(), session(Some(memory))).unwrap());
        for (what, frame) in &frames {
            let label = format!(
                "budget {memory} ({:.1}× min): {what}",
                memory as f64 / min as f64
            );
            let (_, stats) = render_on(&r, frame, &CancelToken::new())
                .unwrap_or_else(|e| panic!("{label}: {e}"));
            assert!(
                stats.cache_bytes <= memory,
                "{label}: cache {}",
                stats.cache_bytes
            );
            assert_eq!(r.cache_bytes(), stats.cache_bytes, "{label}");
            assert_eq!(stats.memory_budget, memory, "{label}");
            if frame.mode == Mode::Conventional {
                conventional_over += (stats.peak_brick_bytes > memory) as u32;
            } else {
                assert!(
                    stats.peak_brick_bytes <= memory,
                    "{label}: peak {} over the budget",
                    stats.peak_brick_bytes
                );
            }
        }
        // One level only: the frame's peak is everything held.
        let r = Arc::new(Renderer::new(store.clone(), session(Some(memory))).unwrap());
        for (what, frame) in frames.iter().filter(|(_, f)| f.mode != Mode::Conventional) {
            let frame = FrameRequest {
                level: LevelChoice::Fixed(0),
                ..frame.clone()
            };
            let (_, stats) = render_on(&r, &frame, &CancelToken::new()).unwrap();
            assert!(
                stats.peak_brick_bytes <= memory && stats.cache_bytes <= memory,
                "budget {memory}, level 0 only: {what}: peak {} cache {}",
                stats.peak_brick_bytes,
                stats.cache_bytes
            );
        }
    }
    // The smallest budgets are below what a conventional frame needs: the documented exception.
    assert!(
        conventional_over > 0,
        "no conventional frame exceeded a budget"
    );
}

// ---------------------------------------------------------------------------------------------
// Progressive rendering
// ---------------------------------------------------------------------------------------------

/// One pass per level from the coarsest down to the target (fixed or automatic), each the image
/// of that level, the last bit-identical to `render`; the stats list the passes and the time
/// to the first image.
#[test]
fn progressive_passes_coarsest_first_the_last_exact() {
    let store = mem_store();
    let coarsest = store.level_count() - 1;
    assert_eq!(coarsest, 2);
    let r =
        Arc::new(Renderer::new(store.clone(), session(Some(6 * minimum_budget(&store)))).unwrap());
    for (what, frame) in frames() {
        let target = r.resolve_level(&frame).unwrap();
        let (r2, f2) = (Arc::clone(&r), frame.clone());
        let (result, passes) = watched("progressive", move || {
            let mut seen: Vec<(u32, Image, u32)> = Vec::new();
            let res = r2.render_progressive(&f2, &CancelToken::new(), |level, img, stats| {
                seen.push((level, img.clone(), stats.level));
            });
            (res, seen)
        });
        let (img, stats) = result.unwrap_or_else(|e| panic!("{what}: {e}"));
        let levels: Vec<u32> = passes.iter().map(|p| p.0).collect();
        let want: Vec<u32> = (target..=coarsest).rev().collect();
        assert_eq!(levels, want, "{what}: pass levels");
        for (level, pass, stats_level) in &passes {
            assert_eq!(*stats_level, *level, "{what}: pass stats");
            let fixed = FrameRequest {
                level: LevelChoice::Fixed(*level),
                ..frame.clone()
            };
            let d = bit_difference(&one_shot(&store, &fixed), pass);
            assert!(d.is_none(), "{what}: pass at level {level}: {}", d.unwrap());
        }
        let d = bit_difference(&one_shot(&store, &frame), &img);
        assert!(d.is_none(), "{what}: the final image: {}", d.unwrap());
        assert!(bit_difference(&passes.last().unwrap().1, &img).is_none());
        assert_eq!(stats.level, target);
        let first = stats
            .first_image_s
            .expect("first_image_s of a progressive render");
        assert!(
            first > 0.0 && first <= stats.total_s,
            "{what}: first image at {first} s, total {} s",
            stats.total_s
        );
        let listed: Vec<u32> = stats.passes.iter().map(|p| p.level).collect();
        assert_eq!(listed, want, "{what}: stats.passes");
        assert!(
            stats.passes.windows(2).all(|w| w[0].s <= w[1].s),
            "{what}: pass times not increasing"
        );
        assert!((stats.passes[0].s - first).abs() < 1e-12);
    }
}

// ---------------------------------------------------------------------------------------------
// Cancellation
// ---------------------------------------------------------------------------------------------

/// A 112³ u16 phantom (about 3 MB of bricks of 16, two coarser levels): the same store behind
/// a device of `rate` bytes per second, and in plain memory (for the expected images).
fn slow_store(rate: u64) -> (Store<ThrottledStorage<MemStorage>>, Store<MemStorage>) {
    let raw = {
        let mut p = Phantom::new([112, 112, 112], VoxelType::U16, 4);
        let meta = brickcast_store::VolumeSource::meta(&p).clone();
        let mut bytes = vec![0u8; meta.slice_bytes() * 112];
        for s in bytes.chunks_exact_mut(meta.slice_bytes()) {
            brickcast_store::VolumeSource::read_slice(&mut p, s).unwrap();
        }
        RawVolume::new(meta, bytes)
    };
    let fast = raw.store_named(
        "slow",
        WriteOptions {
            brick: 16,
            halo: 1,
            levels: Levels::Count(2),
            ..WriteOptions::default()
        },
    );
    let bytes = fast.storage().bytes().to_vec();
    let storage = ThrottledStorage::new(MemStorage::new("slow", bytes)).with_rate(rate);
    (Store::from_storage(storage).unwrap(), fast)
}

fn slow_frame(mode: Mode) -> FrameRequest {
    FrameRequest {
        camera: camera([0.4, 0.3, 1.0], 64, 64),
        range: Some(ValueRange {
            lo: 0.0,
            hi: 20000.0,
        }),
        mode,
        ..FrameRequest::default()
    }
}

/// Cancels `frame` on `r` after `after` from another thread; returns the result, and how long
/// after `cancel()` the render returned (`None` when it returned before the cancel).
fn cancel_after<S: Storage + 'static>(
    r: &Arc<Renderer<S>>,
    frame: &FrameRequest,
    after: Duration,
) -> (Result2, Option<Duration>) {
    let cancel = CancelToken::new();
    let (r2, f2, c2) = (Arc::clone(r), frame.clone(), cancel.clone());
    let start = Arc::new(Barrier::new(2));
    let s2 = Arc::clone(&start);
    let setter = std::thread::spawn(move || {
        s2.wait();
        std::thread::sleep(after);
        cancel.cancel();
        Instant::now()
    });
    let result = watched("cancelled frame", move || {
        start.wait();
        let res = r2.render(&f2, &c2);
        (res, Instant::now())
    });
    let (res, returned) = result;
    let set_at = setter.join().unwrap();
    let latency = (returned > set_at).then(|| returned - set_at);
    (res, latency)
}

/// Cancelled at random moments: `Interrupted`, or (when the frame finished first) the exact
/// image — never an image from a cancelled frame that differs — and the next frame on the same
/// renderer is exact (the same frame every fourth trial, else a cheap level-2 frame, to keep
/// the test short). Every mode, every level, unbounded and bounded sessions; a new renderer per
/// trial, or (every third trial) the previous one, whose cache is warm.
#[test]
fn cancelling_at_random_moments_never_gives_a_partial_image() {
    let (store, fast) = slow_store(12_000_000);
    let min = minimum_budget(&store);
    let mut rng = Rng::new(0xcace1);
    let mut interrupted = 0;
    let mut completed = 0;
    for memory in [None, Some(4 * min)] {
        let mut r = Arc::new(Renderer::new(store.clone(), session(memory)).unwrap());
        for trial in 0..10 {
            if trial % 3 != 2 {
                r = Arc::new(Renderer::new(store.clone(), session(memory)).unwrap());
            }
            let mode = [Mode::Data, Mode::Program, Mode::Conventional][trial % 3];
            let mut frame = slow_frame(mode);
            frame.camera.view = [rng.unit() - 0.5, rng.unit() - 0.5, 1.0];
            frame.level = LevelChoice::Fixed([0, 0, 1, 2][rng.below(4) as usize]);
            let want = one_shot(&fast, &frame);
            let after = Duration::from_micros(rng.below(150_000));
            let label = format!(
                "memory {memory:?} trial {trial} {mode:?} {:?} cancel after {after:?}",
                frame.level
            );
            match cancel_after(&r, &frame, after) {
                (Err(ExecError::Interrupted), _) => interrupted += 1,
                (Err(e), _) => panic!("{label}: {e}"),
                (Ok((img, _)), _) => {
                    completed += 1;
                    if let Some(d) = bit_difference(&want, &img) {
                        panic!("{label}: Ok with an image that is not the frame's: {d}");
                    }
                }
            }
            // The next frame on the same renderer is exact.
            let next = if trial % 4 == 0 {
                frame.clone()
            } else {
                FrameRequest {
                    level: LevelChoice::Fixed(2),
                    camera: camera([1.0, -0.2, 0.3], 48, 40),
                    ..frame.clone()
                }
            };
            let (img, _) = render_on(&r, &next, &CancelToken::new())
                .unwrap_or_else(|e| panic!("{label}: the frame after: {e}"));
            assert!(
                bit_difference(&one_shot(&fast, &next), &img).is_none(),
                "{label}: the frame after a cancelled one differs"
            );
        }
    }
    eprintln!("random cancels: {interrupted} interrupted, {completed} completed first");
    assert!(
        interrupted >= 5,
        "only {interrupted} of 20 cancels interrupted a frame"
    );
}

/// A token cancelled before the frame is submitted stops it at once; it stays cancelled (a
/// second frame with it stops too), and a fresh token renders.
#[test]
fn a_cancelled_token_stops_every_frame_with_it() {
    let (store, fast) = slow_store(12_000_000);
    let r = Arc::new(Renderer::new(store.clone(), session(None)).unwrap());
    let cancel = CancelToken::new();
    cancel.cancel();
    for mode in [Mode::Data, Mode::Program, Mode::Conventional] {
        let frame = slow_frame(mode);
        let t = Instant::now();
        let res = render_on(&r, &frame, &cancel);
        assert!(
            matches!(res, Err(ExecError::Interrupted)),
            "{mode:?}: {:?}",
            res.map(|_| ())
        );
        assert!(
            t.elapsed() < Duration::from_secs(1),
            "{mode:?}: took {:?}",
            t.elapsed()
        );
        let frame = FrameRequest {
            level: LevelChoice::Fixed(2),
            ..frame
        };
        let res = r.render_progressive(&frame, &cancel, |_, _, _| {
            panic!("a pass of a cancelled progressive frame")
        });
        assert!(
            matches!(res, Err(ExecError::Interrupted)),
            "{mode:?} progressive"
        );
    }
    assert!(cancel.is_cancelled());
    let frame = FrameRequest {
        level: LevelChoice::Fixed(2),
        ..slow_frame(Mode::Data)
    };
    let (img, _) = render_on(&r, &frame, &CancelToken::new()).unwrap();
    assert!(bit_difference(&one_shot(&fast, &frame), &img).is_none());
}

/// A progressive frame cancelled at random moments: `Interrupted` (after some passes, or none)
/// or the exact final image; every pass handed out before is the exact image of its level.
#[test]
fn cancelling_a_progressive_frame() {
    let (store, fast) = slow_store(12_000_000);
    let mut rng = Rng::new(77);
    let frame = slow_frame(Mode::Data);
    let exact: Vec<Image> = (0..3)
        .map(|l| {
            one_shot(
                &fast,
                &FrameRequest {
                    level: LevelChoice::Fixed(l),
                    ..frame.clone()
                },
            )
        })
        .collect();
    let mut interrupted = 0;
    for trial in 0..6 {
        // A new renderer per trial: every trial starts cold (a warm cache makes passes instant).
        let r = Arc::new(Renderer::new(store.clone(), session(None)).unwrap());
        let cancel = CancelToken::new();
        let (r2, f2, c2) = (Arc::clone(&r), frame.clone(), cancel.clone());
        let after = Duration::from_micros(rng.below(200_000));
        let setter = std::thread::spawn(move || {
            std::thread::sleep(after);
            cancel.cancel();
        });
        let (res, passes) = watched("progressive cancelled", move || {
            let mut passes = Vec::new();
            let res = r2.render_progressive(&f2, &c2, |l, img, _| passes.push((l, img.clone())));
            (res, passes)
        });
        setter.join().unwrap();
        for (l, img) in &passes {
            assert!(
                bit_difference(&exact[*l as usize], img).is_none(),
                "trial {trial}: pass {l} handed out inexact"
            );
        }
        match res {
            Err(ExecError::Interrupted) => interrupted += 1,
            Err(e) => panic!("trial {trial}: {e}"),
            Ok((img, _)) => {
                assert_eq!(passes.len(), 3, "trial {trial}");
                assert!(bit_difference(&exact[0], &img).is_none(), "trial {trial}");
            }
        }
    }
    assert!(interrupted > 0, "no progressive frame was interrupted");
}

/// How long after `cancel()` a frame returns, over random cancel points in the first 80 % of a
/// frame, printed as median and max: on a throttled store (reads dominate: 112³ u16 at 9 MB/s,
/// over 200 ms per cold frame), in each mode, a fresh renderer per cancel; and with every brick
/// cached and a large image (ray casting dominates). A frame that completes although it was
/// cancelled counts too (its caller waited that long), and is reported. The target is 20 ms;
/// the test asserts only a generous 1 s, so that a loaded CI machine passes.
#[test]
fn cancel_latency() {
    let mut report = Vec::new();
    let mut rng = Rng::new(0x1a7e);
    let (store, _) = slow_store(9_000_000);
    for (mode, cancels) in [
        (Mode::Data, 20),
        (Mode::Program, 10),
        (Mode::Conventional, 10),
    ] {
        let frame = slow_frame(mode);
        let full = {
            let r = Arc::new(Renderer::new(store.clone(), session(None)).unwrap());
            let t = Instant::now();
            render_on(&r, &frame, &CancelToken::new()).unwrap();
            t.elapsed()
        };
        assert!(
            full > Duration::from_millis(200),
            "{mode:?}: a cold frame took only {full:?}"
        );
        let mut lat = Latencies::default();
        for _ in 0..cancels {
            let r = Arc::new(Renderer::new(store.clone(), session(None)).unwrap());
            let after = Duration::from_micros(rng.below(full.as_micros() as u64 * 8 / 10));
            lat.add(&format!("{mode:?}"), cancel_after(&r, &frame, after));
        }
        report.push(lat.summary(&format!("{mode:?}, cold reads ({full:?} per frame)")));
    }
    // Every brick cached, a large image: the frame is all ray casting.
    let store = mem_store();
    for mode in [Mode::Data, Mode::Program, Mode::Conventional] {
        let r = Arc::new(Renderer::new(store.clone(), session(None)).unwrap());
        let frame = FrameRequest {
            camera: camera([0.4, 0.3, 1.0], 800, 800),
            range: Some(ValueRange {
                lo: 0.0,
                hi: 20000.0,
            }),
            skip_empty: false,
            mode,
            ..FrameRequest::default()
        };
        render_on(&r, &frame, &CancelToken::new()).unwrap();
        let t = Instant::now();
        render_on(&r, &frame, &CancelToken::new()).unwrap();
        let full = t.elapsed();
        let mut lat = Latencies::default();
        for _ in 0..8 {
            let after = Duration::from_micros(rng.below(full.as_micros() as u64 * 8 / 10));
            lat.add(&format!("{mode:?} cached"), cancel_after(&r, &frame, after));
        }
        report.push(lat.summary(&format!(
            "{mode:?}, cached bricks, 800x800 ({full:?} per frame)"
        )));
    }
    eprintln!("cancel latency (cancel() to return), target 20 ms:");
    for (line, _) in &report {
        eprintln!("  {line}");
    }
    for (line, max) in &report {
        assert!(
            *max <= Duration::from_secs(1),
            "cancel latency over 1 s: {line}"
        );
    }
}

/// Latencies from `cancel()` to the return, and how the frames ended.
#[derive(Default)]
struct Latencies {
    all: Vec<Duration>,
    interrupted: usize,
    completed: usize,
}

impl Latencies {
    fn add(&mut self, what: &str, (res, latency): (Result2, Option<Duration>)) {
        match res {
            Err(ExecError::Interrupted) => self.interrupted += 1,
            Ok(_) => self.completed += 1,
            Err(e) => panic!("{what}: {e}"),
        }
        // `None`: the frame returned before the cancel (nothing to measure).
        self.all.extend(latency);
    }

    /// `label: …, median …, max …`, and the max.
    fn summary(&mut self, label: &str) -> (String, Duration) {
        assert!(
            !self.all.is_empty(),
            "{label}: every frame returned before its cancel"
        );
        self.all.sort();
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let max = *self.all.last().unwrap();
        (
            format!(
                "{label}: {} cancels ({} interrupted, {} completed anyway), median {:.1} ms, \
                 max {:.1} ms",
                self.all.len(),
                self.interrupted,
                self.completed,
                ms(self.all[self.all.len() / 2]),
                ms(max)
            ),
            max,
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Supersede
// ---------------------------------------------------------------------------------------------

/// Two threads submit frames to one renderer, the second after a random delay. With supersede,
/// the older returns `Interrupted` (only if the newer was submitted before it returned) or its
/// exact image, and the newer its exact image; without, both complete exactly. Whatever the
/// scheduling: nothing here asserts how the threads interleave.
#[test]
fn supersede_the_newest_frame_wins() {
    let (store, fast) = slow_store(12_000_000);
    let mut rng = Rng::new(0x5e5e);
    for (supersede, trials) in [(true, 8), (false, 4)] {
        let mut superseded = 0;
        for trial in 0..trials {
            let r = Arc::new(
                Renderer::new(
                    store.clone(),
                    SessionOptions {
                        supersede,
                        ..session(None)
                    },
                )
                .unwrap(),
            );
            // The older frame at level 0 (cold reads of about 3 MB at 12 MB/s: well over the
            // delay), the newer at any level.
            let older = slow_frame([Mode::Data, Mode::Program, Mode::Conventional][trial % 3]);
            let mut newer = slow_frame([Mode::Data, Mode::Conventional][trial % 2]);
            newer.camera.view = [-0.5, 0.2, 1.0];
            newer.level = LevelChoice::Fixed([0, 1, 2, 2][rng.below(4) as usize]);
            let (want_old, want_new) = (one_shot(&fast, &older), one_shot(&fast, &newer));
            let delay = Duration::from_micros(20_000 + rng.below(60_000));
            let (ra, rb) = (Arc::clone(&r), Arc::clone(&r));
            let go = Arc::new(Barrier::new(2));
            let go2 = Arc::clone(&go);
            let a = std::thread::spawn(move || {
                go.wait();
                let res = ra.render(&older, &CancelToken::new());
                (res, Instant::now())
            });
            let b = std::thread::spawn(move || {
                go2.wait();
                std::thread::sleep(delay);
                let submitted = Instant::now();
                (rb.render(&newer, &CancelToken::new()), submitted)
            });
            let (ra, a_returned) = watched("older frame", move || a.join().unwrap());
            let (rb, b_submitted) = watched("newer frame", move || b.join().unwrap());
            let label = format!("supersede {supersede} trial {trial} (delay {delay:?})");
            match ra {
                Ok((img, _)) => {
                    let d = bit_difference(&want_old, &img);
                    assert!(d.is_none(), "{label}: older frame inexact: {}", d.unwrap());
                }
                Err(ExecError::Interrupted) if supersede => {
                    assert!(
                        b_submitted <= a_returned,
                        "{label}: the older frame was interrupted before the newer was submitted"
                    );
                    superseded += 1;
                }
                Err(e) => panic!("{label}: older frame: {e}"),
            }
            let (img, _) = rb.unwrap_or_else(|e| panic!("{label}: newer frame: {e}"));
            let d = bit_difference(&want_new, &img);
            assert!(d.is_none(), "{label}: newer frame inexact: {}", d.unwrap());
        }
        if supersede {
            // How many were superseded depends on the scheduling (the older frame usually
            // takes well over the delay); that a running frame is superseded at all is
            // asserted without timing in `supersede_cancels_waiting_frames_too`.
            println!("supersede: {superseded} of {trials} older frames were superseded");
        }
    }
}

/// Reads pass through until the gate is closed; then each read blocks until it opens again.
/// Lets a test hold a frame inside its reads (and so holding the renderer) for as long as it
/// needs, without timing anything.
struct GatedStorage {
    inner: MemStorage,
    state: Arc<(std::sync::Mutex<Gate>, std::sync::Condvar)>,
}

#[derive(Default)]
struct Gate {
    closed: bool,
    /// Reads now waiting at the closed gate.
    waiting: usize,
}

impl GatedStorage {
    fn set(&self, closed: bool) {
        let (m, cv) = &*self.state;
        m.lock().unwrap().closed = closed;
        cv.notify_all();
    }

    /// Blocks until some read waits at the closed gate.
    fn wait_for_a_blocked_read(&self) {
        let (m, cv) = &*self.state;
        let _g = cv
            .wait_while(m.lock().unwrap(), |g| g.waiting == 0)
            .unwrap();
    }
}

impl Storage for GatedStorage {
    fn name(&self) -> &std::path::Path {
        self.inner.name()
    }
    fn len(&self) -> std::io::Result<u64> {
        self.inner.len()
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        let (m, cv) = &*self.state;
        let mut g = m.lock().unwrap();
        if g.closed {
            g.waiting += 1;
            cv.notify_all();
            g = cv.wait_while(g, |g| g.closed).unwrap();
            g.waiting -= 1;
        }
        drop(g);
        self.inner.read_exact_at(offset, buf)
    }
}

/// Spins (yielding, no sleeps) until `r` has taken `n` frames in line.
fn wait_until_submitted<S: Storage>(r: &Renderer<S>, n: u64) {
    while r.frames_submitted() < n {
        std::thread::yield_now();
    }
}

/// Three frames from three threads, submitted in a known order without timing anything: the
/// first (conventional) is held inside its reads by a closed gate, so it is running and holds
/// the renderer; the second is submitted then (it waits for the renderer, or is just about to),
/// and the third after it; only then does the gate open. With supersede the third cancels both
/// — the running one and the waiting one — and is exact.
#[test]
fn supersede_cancels_waiting_frames_too() {
    let (_, fast) = slow_store(12_000_000);
    let state = Arc::new(Default::default());
    let gated = GatedStorage {
        inner: MemStorage::new("gated", fast.storage().bytes().to_vec()),
        state: Arc::clone(&state),
    };
    let store = Store::from_storage(gated).unwrap();
    let r = Arc::new(Renderer::new(store, session(None)).unwrap());
    let frame = |view: [f64; 3], mode| FrameRequest {
        camera: camera(view, 48, 48),
        ..slow_frame(mode)
    };
    let frames = [
        frame([0.0, 0.0, 1.0], Mode::Conventional),
        frame([1.0, 0.0, 0.2], Mode::Data),
        frame([0.0, 1.0, 0.3], Mode::Data),
    ];
    let want = one_shot(&fast, &frames[2]);
    r.store().storage().set(true);
    let mut handles = Vec::new();
    let rr = Arc::clone(&r);
    let results: Vec<Result2> = watched("three frames", move || {
        for (i, f) in frames.into_iter().enumerate() {
            let r2 = Arc::clone(&rr);
            handles.push(std::thread::spawn(move || {
                r2.render(&f, &CancelToken::new())
            }));
            wait_until_submitted(&rr, i as u64 + 1);
            if i == 0 {
                // The first frame is rendering: it holds the renderer, blocked in a read.
                rr.store().storage().wait_for_a_blocked_read();
            }
        }
        rr.store().storage().set(false);
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, res) in results.iter().take(2).enumerate() {
        assert!(
            matches!(res, Err(ExecError::Interrupted)),
            "frame {i}: expected Interrupted, got {:?}",
            res.as_ref().map(|_| ())
        );
    }
    let (img, _) = results[2].as_ref().unwrap();
    assert!(bit_difference(&want, img).is_none());
    assert_eq!(r.frames_submitted(), 3);
}
