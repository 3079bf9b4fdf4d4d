//! I/O faults in the middle of a render, through the library: a failing read, a short read, a
//! flipped data byte and a failing N-th read end the data- and program-driven (and
//! conventional) renders with one error that names the storage, the brick and its offset —
//! never a hang (each render runs on a watchdog thread) and never an image. And cancellation:
//! `render_cancellable` stops soon after its flag is set, even on a slow device.

mod modes_common;

use std::io::ErrorKind;
use std::sync::Arc;
use std::time::{Duration, Instant};

use brickcast_exec::{
    minimum_budget, AnyStore, CancelToken, ExecError, FrameRequest, Mode, PrefetchOrder,
    RenderOptions, SessionOptions,
};
use brickcast_render::{Camera, Projection};
use brickcast_store::{FaultyStorage, MemStorage, StoreError, ThrottledStorage, VoxelType};
use brickcast_testkit::{Content, RawVolume, Rng};
use modes_common::*;

const WATCHDOG: Duration = Duration::from_secs(20);
const NAME: &str = "faulty-store.bcs";

/// How long a cancelled render may take to return before the test calls it a hang. Not a
/// latency claim (the machines are shared): `brickcast bench session` measures how fast a
/// cancel lands (docs/performance.md), and `renderer.rs::cancel_latency` prints it.
const HANG: Duration = Duration::from_secs(10);

/// A 40×36×28 u8 volume in 8³ bricks (5×5×4 = 100 bricks), as store bytes.
fn volume_bytes() -> Vec<u8> {
    let vol = RawVolume::random([40, 36, 28], VoxelType::U8, Content::HalfSpace, 21);
    vol.store_bytes(8, 1)
}

fn base_options() -> RenderOptions {
    RenderOptions {
        frame: FrameRequest {
            camera: Camera {
                projection: Projection::Orthographic,
                view: [0.3, -0.4, 1.0],
                width: 48,
                height: 40,
                ..Camera::default()
            },
            // A faint transfer function, so that rays do not terminate early and need most
            // bricks.
            range: Some(brickcast_render::ValueRange {
                lo: 0.0,
                hi: 4000.0,
            }),
            ..FrameRequest::default()
        },
        session: SessionOptions {
            threads: 2,
            ..SessionOptions::default()
        },
    }
}

/// The settings every fault is tried under: overlapped modes × readers × orders × budgets.
fn settings(min: u64) -> Vec<RenderOptions> {
    let mut out = Vec::new();
    for mode in [Mode::Data, Mode::Program] {
        for readers in [1, 2, 4] {
            for (prefetch, memory, group) in [
                (PrefetchOrder::FrontToBack, None, 1),
                (PrefetchOrder::Rays, Some(2 * min), 2),
                (PrefetchOrder::FrontToBack, Some(min), 1),
            ] {
                out.push(RenderOptions {
                    frame: FrameRequest {
                        mode,
                        prefetch,
                        group,
                        ..base_options().frame.clone()
                    },
                    session: SessionOptions {
                        readers,
                        memory,
                        ..base_options().session.clone()
                    },
                });
            }
        }
    }
    out.push(RenderOptions {
        frame: FrameRequest {
            mode: Mode::Conventional,
            ..base_options().frame.clone()
        },
        session: base_options().session.clone(),
    });
    out
}

#[derive(Clone, Copy, Debug)]
enum Fault {
    /// Reads overlapping the brick fail.
    Fail,
    /// Reads of the brick stop half-way.
    Short,
    /// One byte of the brick comes back inverted.
    Flip,
}

/// A storage with `fault` on brick `b`, and small delays on a few other bricks so that reads
/// complete out of order around it.
fn faulty(
    bytes: &[u8],
    index: &[brickcast_store::IndexEntry],
    b: usize,
    fault: Fault,
    seed: u64,
) -> Arc<AnyStore> {
    let e = index[b];
    let mut s = FaultyStorage::new(MemStorage::new(NAME, bytes.to_vec()));
    s = match fault {
        Fault::Fail => s.fail_range(e.offset..e.offset + e.length, ErrorKind::Other),
        Fault::Short => s.short_read(e.offset + e.length / 2..e.offset + e.length),
        Fault::Flip => s.flip_byte(e.offset + e.length / 3),
    };
    let mut rng = Rng::new(seed);
    for _ in 0..6 {
        let o = rng.below(index.len() as u64) as usize;
        if o != b {
            let d = Duration::from_micros(300 + rng.below(1500));
            s = s.delay_range(index[o].offset..index[o].offset + index[o].length, d);
        }
    }
    open(s)
}

/// The brick and offset an error names, checked against the index; `Err` if the error is not
/// a brick error.
fn brick_of(e: &ExecError, store: &AnyStore) -> Result<(u64, u64), String> {
    let (path, brick, offset) = match e {
        ExecError::Store(StoreError::BrickRead {
            path,
            brick,
            offset,
            ..
        })
        | ExecError::Store(StoreError::BrickChecksum {
            path,
            brick,
            offset,
            ..
        }) => (path, *brick, *offset),
        other => return Err(format!("not a brick error: {other:?}")),
    };
    if path.as_os_str() != NAME {
        return Err(format!("error names {} instead of {NAME}", path.display()));
    }
    let want = store.index()[brick as usize].offset;
    if offset != want {
        return Err(format!(
            "error names brick {brick} at offset {offset}, but the index puts it at {want}"
        ));
    }
    Ok((brick, offset))
}

/// Checks the one-line Display of a brick error.
fn check_display(e: &ExecError, brick: u64, offset: u64) -> Result<(), String> {
    let s = e.to_string();
    if s.contains('\n') {
        return Err(format!("message is not one line: {s:?}"));
    }
    for want in [
        NAME.to_string(),
        format!("brick {brick}"),
        format!("offset {offset}"),
    ] {
        if !s.contains(&want) {
            return Err(format!("message does not contain `{want}`: {s}"));
        }
    }
    Ok(())
}

fn expect_error(
    store: &Arc<AnyStore>,
    o: &RenderOptions,
    what: &str,
) -> Result<(ExecError, Duration), String> {
    let (r, took) =
        render_with_timeout(store, o, None, WATCHDOG).map_err(|e| format!("{what}: {e}"))?;
    match r {
        Ok(_) => Err(format!(
            "{what}: the render succeeded despite the fault\n  ({})",
            describe(store, o)
        )),
        Err(e) => Ok((e, took)),
    }
}

fn brick_faults(fault: Fault) {
    let bytes = volume_bytes();
    let plain = mem_store(NAME, &bytes);
    let index = plain.index().to_vec();
    let min = minimum_budget(&*plain);
    let mut failures = Vec::new();
    for (i, o) in settings(min).into_iter().enumerate() {
        // A brick the image needs, from the middle of those it needs.
        let needed = needed_bricks(&plain, &o);
        assert!(needed.len() >= 20, "only {} bricks needed", needed.len());
        let b = needed[needed.len() / 2] as usize;
        let store = faulty(&bytes, &index, b, fault, i as u64);
        let what = format!("{fault:?} on brick {b}, {:?}", o.frame.mode);
        match expect_error(&store, &o, &what) {
            Err(e) => failures.push(e),
            Ok((e, _)) => {
                let r = brick_of(&e, &store).and_then(|(brick, offset)| {
                    // The conventional mode reads many bricks at once: a failed read names the
                    // first brick of that read; every other error names the faulty brick.
                    let exact = o.frame.mode != Mode::Conventional || matches!(fault, Fault::Flip);
                    if exact && brick != b as u64 {
                        return Err(format!(
                            "error names brick {brick}, the fault is in brick {b}"
                        ));
                    }
                    if !exact && brick > b as u64 {
                        return Err(format!(
                            "error names brick {brick}, after the faulty brick {b}"
                        ));
                    }
                    check_display(&e, brick, offset)
                });
                if let Err(m) = r {
                    failures.push(format!(
                        "{what}: {m}\n  error: {e}\n  ({})",
                        describe(&store, &o)
                    ));
                }
                let checksum = matches!(e, ExecError::Store(StoreError::BrickChecksum { .. }));
                if checksum != matches!(fault, Fault::Flip) {
                    failures.push(format!("{what}: unexpected kind of error: {e}"));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failure(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn a_failing_read_names_the_store_brick_and_offset() {
    brick_faults(Fault::Fail);
}

#[test]
fn a_short_read_names_the_store_brick_and_offset() {
    brick_faults(Fault::Short);
}

#[test]
fn a_flipped_byte_is_a_checksum_error_naming_the_store_brick_and_offset() {
    brick_faults(Fault::Flip);
}

#[test]
fn a_failing_nth_read_stops_the_render() {
    let bytes = volume_bytes();
    let plain = mem_store(NAME, &bytes);
    let index = plain.index().to_vec();
    let min = minimum_budget(&*plain);
    let mut failures = Vec::new();
    for (i, o) in settings(min).into_iter().enumerate() {
        if o.frame.mode == Mode::Conventional {
            continue; // one read for the whole store
        }
        let needed = needed_bricks(&plain, &o).len() as u64;
        // Opening the store takes 2 reads (header, index); fail an early brick read, so that
        // many needed bricks are still unread when it fails.
        for n in [3, 2 + (needed / 4).max(2)] {
            let mut s = FaultyStorage::new(MemStorage::new(NAME, bytes.to_vec()))
                .fail_nth_read(n, ErrorKind::TimedOut);
            let mut rng = Rng::new(100 + i as u64);
            for _ in 0..4 {
                let e = index[rng.below(index.len() as u64) as usize];
                s = s.delay_range(e.offset..e.offset + e.length, Duration::from_micros(500));
            }
            let store = open(s);
            let what = format!("read #{n} fails, {:?}", o.frame.mode);
            match expect_error(&store, &o, &what) {
                Err(e) => failures.push(e),
                Ok((e, _)) => {
                    if let Err(m) =
                        brick_of(&e, &store).and_then(|(b, off)| check_display(&e, b, off))
                    {
                        failures.push(format!(
                            "{what}: {m}\n  error: {e}\n  ({})",
                            describe(&store, &o)
                        ));
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failure(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Cancellation
// ---------------------------------------------------------------------------------------------

/// A 96³ u8 store (about 2 MB) behind a 2 MB/s device: a full render takes about a second.
fn throttled_store() -> Arc<AnyStore> {
    let vol = RawVolume::random([96, 96, 96], VoxelType::U8, Content::Noise, 9);
    let bytes = vol.store_bytes(8, 1);
    open(ThrottledStorage::new(MemStorage::new(NAME, bytes)).with_rate(2_000_000))
}

/// Sets the cancel flag `after` the render started and returns how long the render took to
/// return after that, with its result.
fn cancel_after(
    store: &Arc<AnyStore>,
    o: &RenderOptions,
    after: Duration,
) -> (Result<(), String>, Duration) {
    let cancel = CancelToken::new();
    let flag = cancel.clone();
    let setter = std::thread::spawn(move || {
        std::thread::sleep(after);
        flag.cancel();
        Instant::now()
    });
    let r = render_with_timeout(store, o, Some(cancel), WATCHDOG);
    let returned = Instant::now();
    let set_at = setter.join().unwrap();
    let latency = returned.saturating_duration_since(set_at);
    let outcome = match r {
        Err(e) => Err(e),
        Ok((Err(ExecError::Interrupted), _)) => Ok(()),
        Ok((Err(e), _)) => Err(format!("expected Interrupted, got {e:?}")),
        Ok((Ok(_), took)) if took < after => Err(format!(
            "finished ({took:?}) before the cancel flag was set after {after:?}: make the store slower"
        )),
        Ok((Ok(_), took)) => Err(format!(
            "returned an image {took:?} after it started, although the cancel flag was set after \
             {after:?} (cancellation ignored)"
        )),
    };
    (outcome, latency)
}

#[test]
fn cancelling_an_overlapped_render_returns_interrupted() {
    let store = throttled_store();
    let min = minimum_budget(&*store);
    let mut failures = Vec::new();
    for mode in [Mode::Data, Mode::Program] {
        for (readers, memory, after) in [
            (1, None, 5),
            (4, None, 30),
            (2, Some(min), 15),
            (4, Some(4 * min), 60),
        ] {
            let o = RenderOptions {
                frame: FrameRequest {
                    mode,
                    ..base_options().frame.clone()
                },
                session: SessionOptions {
                    readers,
                    memory,
                    ..base_options().session.clone()
                },
            };
            let (r, latency) = cancel_after(&store, &o, Duration::from_millis(after));
            match r {
                Err(e) => failures.push(format!("{e}\n  ({})", describe(&store, &o))),
                Ok(()) if latency > HANG => failures.push(format!(
                    "returned Interrupted {latency:?} after the flag was set (hang?)\n  ({})",
                    describe(&store, &o)
                )),
                Ok(()) => {}
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failure(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn a_cancel_flag_set_before_the_render_stops_it_at_once() {
    let store = throttled_store();
    for mode in [Mode::Data, Mode::Program, Mode::Conventional] {
        let o = RenderOptions {
            frame: FrameRequest {
                mode,
                ..base_options().frame.clone()
            },
            session: base_options().session.clone(),
        };
        let cancel = CancelToken::new();
        cancel.cancel();
        let (r, took) = render_with_timeout(&store, &o, Some(cancel), WATCHDOG)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(
            matches!(r, Err(ExecError::Interrupted)),
            "{mode:?}: expected Interrupted, got {:?}",
            r.map(|_| ())
        );
        assert!(took < HANG, "{mode:?}: took {took:?} (hang?)");
    }
}

#[test]
fn cancelling_a_conventional_render_returns_interrupted() {
    let store = throttled_store();
    let o = RenderOptions {
        frame: FrameRequest {
            mode: Mode::Conventional,
            ..base_options().frame.clone()
        },
        session: base_options().session.clone(),
    };
    let (r, latency) = cancel_after(&store, &o, Duration::from_millis(30));
    r.unwrap_or_else(|e| panic!("{e}"));
    assert!(
        latency <= HANG,
        "conventional: returned Interrupted {latency:?} after the flag was set (hang?)"
    );
}
