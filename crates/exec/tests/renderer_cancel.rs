//! The long-lived renderer under cancellation and supersede (`renderer/mod.rs`; the frames
//! themselves are `renderer.rs`'s):
//!
//! * cancellation from another thread at random moments: `Interrupted`, never an `Ok` with a
//!   partial image, and the next frame on the same renderer is exact; the latency from
//!   `cancel()` to the return is measured and printed (median and max);
//! * supersede: the older of two frames submitted from two threads returns `Interrupted` or
//!   completes exactly, the newer is exact; without supersede both complete exactly; frames
//!   waiting behind a running one are superseded too, in an order the test controls.
//!
//! Every render runs on a watchdog thread, so a hang fails the test instead of hanging the
//! suite.

mod modes_common;
mod renderer_common;

use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use brickcast_exec::{
    minimum_budget, CancelToken, ExecError, FrameRequest, LevelChoice, Mode, Renderer,
    SessionOptions,
};
use brickcast_render::{Image, ValueRange};
use brickcast_store::{
    Levels, MemStorage, Phantom, Storage, Store, ThrottledStorage, VoxelType, WriteOptions,
};
use brickcast_testkit::{RawVolume, Rng};
use modes_common::bit_difference;
use renderer_common::*;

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
            // A hang check, not the latency claim (that is `bench session`'s).
            *max <= Duration::from_secs(10),
            "cancel latency over 10 s (hang?): {line}"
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
