//! Occlusion that skips I/O: bricks that no live ray can reach (every ray whose path enters
//! them terminated in front of them) are not read — counted at the storage layer — and skipping
//! them changes no bit of the image, in either overlapped mode, across prefetch orders, budgets
//! down to the minimum, ray groups, readers and threads; and the renders always finish
//! (watchdog).

mod modes_common;

use std::sync::Arc;
use std::time::Duration;

use brickcast_exec::{
    minimum_budget, FrameRequest, Mode, PrefetchOrder, RenderOptions, RenderStats, SessionOptions,
};
use brickcast_render::{Camera, Image, Projection, TransferFunction};
use brickcast_store::{FaultyStorage, MemStorage, VoxelType};
use brickcast_testkit::{Content, RawVolume, Rng};
use modes_common::*;

const WATCHDOG: Duration = Duration::from_secs(30);

/// `nx × ny × nz` u8 voxels: an opaque slab (255) at `z < slab` and `x < slab_x`, faint noise
/// in `1..=max` elsewhere (never transparent).
fn slab_volume(dims: [u64; 3], slab: u64, slab_x: u64, max: u64, seed: u64) -> RawVolume {
    let mut rng = Rng::new(seed);
    RawVolume::from_fn(dims, |[x, _, z]| {
        if z < slab && x < slab_x {
            255
        } else {
            1 + rng.below(max) as u8
        }
    })
}

fn run(store: &Arc<brickcast_exec::AnyStore>, opts: &RenderOptions) -> (Image, RenderStats) {
    match render_with_timeout(store, opts, None, WATCHDOG) {
        Ok((Ok(r), _)) => r,
        Ok((Err(e), _)) => panic!("render failed: {e}\n  ({})", describe(store, opts)),
        Err(e) => panic!("{e}"),
    }
}

/// Behind an opaque slab that covers half the image, the bricks are not read: with reads slow
/// enough that the renderer keeps up (2 ms per brick, one reader), the storage sees (almost)
/// none of them, while the rays of the other half, through faint noise, keep the render going
/// to the back of the volume; without occlusion skipping the storage sees every brick. Images
/// are identical.
#[test]
fn bricks_behind_an_opaque_slab_are_not_read() {
    let dims = [32, 32, 64];
    let bytes = slab_volume(dims, 8, 16, 8, 3).store_bytes(8, 1);
    let plain = mem_store("slab", &bytes);
    let index = plain.index().to_vec();
    let grid = plain.grid().clone();
    let n = grid.brick_count();
    // Behind the slab: brick x < 2 (x < 16), z > 0.
    let hidden = |b: u64| grid.coord(b)[0] < 2 && grid.coord(b)[2] > 0;
    let hidden_count = (0..n).filter(|&b| hidden(b)).count() as u64;
    assert_eq!((n, hidden_count), (128, 56));
    let brick_of = |offset: u64| index.iter().position(|e| e.offset == offset);
    for mode in [Mode::Data, Mode::Program] {
        let mut results = Vec::new();
        for occlusion in [true, false] {
            let mut storage = FaultyStorage::new(MemStorage::new("slab", bytes.clone()));
            for e in &index {
                storage =
                    storage.delay_range(e.offset..e.offset + e.length, Duration::from_millis(2));
            }
            let storage = Arc::new(storage.record_reads());
            let store = open(Arc::clone(&storage));
            let opts = RenderOptions {
                frame: FrameRequest {
                    camera: Camera {
                        view: [0.0, 0.0, 1.0],
                        width: 48,
                        height: 48,
                        ..Camera::default()
                    },
                    mode,
                    skip_occluded: occlusion,
                    ..FrameRequest::default()
                },
                session: SessionOptions {
                    readers: 1,
                    ..SessionOptions::default()
                },
            };
            let (image, stats) = run(&store, &opts);
            // Count the brick reads the storage saw (the header and index reads match no brick).
            let read: Vec<usize> = storage
                .recorded_reads()
                .iter()
                .filter_map(|&(o, _)| brick_of(o))
                .collect();
            let behind = read.iter().filter(|&&b| hidden(b as u64)).count() as u64;
            assert_eq!(
                read.len() as u64,
                stats.bricks_read,
                "{mode:?}: stats vs storage"
            );
            assert_eq!(stats.occlusion_misses, 0, "{mode:?}");
            if occlusion {
                assert!(
                    behind <= 8 && stats.bricks_occluded >= 40,
                    "{mode:?}: {behind} of {hidden_count} bricks behind the opaque slab were \
                     read, {} reported occluded",
                    stats.bricks_occluded
                );
                assert!(stats.bricks_occluded + behind <= hidden_count, "{mode:?}");
            } else {
                assert_eq!(read.len() as u64, n, "{mode:?}: without occlusion skipping");
                assert_eq!(stats.bricks_occluded, 0);
            }
            results.push(image);
        }
        if let Some(d) = bit_difference(&results[0], &results[1]) {
            panic!("{mode:?}: occlusion skipping changed the image: {d}");
        }
    }
}

/// An isosurface stops its rays at the hit, so occlusion skipping marks the bricks behind the
/// slab unreachable and at most a few of them are read (the slab at 255 crosses a threshold of
/// 128; the noise behind it, up to 200, would too, so those bricks are not transparent); the
/// image is the same with and without occlusion skipping.
#[test]
fn bricks_behind_an_isosurface_are_not_read() {
    let dims = [32, 32, 64];
    let bytes = slab_volume(dims, 8, 16, 200, 3).store_bytes(8, 2);
    let plain = mem_store("slab", &bytes);
    let index = plain.index().to_vec();
    let grid = plain.grid().clone();
    let hidden = |b: u64| grid.coord(b)[0] < 2 && grid.coord(b)[2] > 0;
    let hidden_count = (0..grid.brick_count()).filter(|&b| hidden(b)).count() as u64;
    let brick_of = |offset: u64| index.iter().position(|e| e.offset == offset);
    let mut results = Vec::new();
    for occlusion in [true, false] {
        let mut storage = FaultyStorage::new(MemStorage::new("slab", bytes.clone()));
        for e in &index {
            storage = storage.delay_range(e.offset..e.offset + e.length, Duration::from_millis(2));
        }
        let storage = Arc::new(storage.record_reads());
        let store = open(Arc::clone(&storage));
        let opts = RenderOptions {
            frame: FrameRequest {
                camera: Camera {
                    view: [0.0, 0.0, 1.0],
                    width: 48,
                    height: 48,
                    ..Camera::default()
                },
                compositing: brickcast_render::Compositing::Iso,
                iso_threshold: Some(128.0),
                skip_occluded: occlusion,
                ..FrameRequest::default()
            },
            session: SessionOptions {
                readers: 1,
                ..SessionOptions::default()
            },
        };
        let (image, stats) = run(&store, &opts);
        let behind = storage
            .recorded_reads()
            .iter()
            .filter_map(|&(o, _)| brick_of(o))
            .filter(|&b| hidden(b as u64))
            .count() as u64;
        assert_eq!(stats.occlusion_misses, 0);
        if occlusion {
            assert!(
                // Every ray ends at the slab or in the noise in front of the hidden bricks, so
                // the render can end before the readers reach them: not all are reported.
                behind <= 8 && stats.bricks_occluded > 0,
                "{behind} of {hidden_count} bricks behind the surface were read, {} reported \
                 occluded",
                stats.bricks_occluded
            );
        } else {
            // How many the readers reach before every ray has ended depends on their pace.
            assert_eq!(stats.bricks_occluded, 0);
        }
        results.push(image);
    }
    assert!(results[0].data.iter().any(|&v| v > 0.1), "no surface");
    if let Some(d) = bit_difference(&results[0], &results[1]) {
        panic!("occlusion skipping changed the isosurface: {d}");
    }
}

/// Occlusion skipping is exact and live everywhere: opaque and translucent scenes, every
/// prefetch order, ray groups, readers and threads, budgets from unbounded down to the
/// minimum, reads delayed at random; images bit-identical to the conventional mode and to
/// rendering without occlusion skipping, and no skipped brick needed after all.
#[test]
fn occlusion_skipping_is_exact_and_finishes_at_every_budget() {
    let opaque = TransferFunction::parse("0 0 0\n0.3 0 0.5\n0.35 1 1\n1 1 1\n")
        .unwrap()
        .0;
    let volumes = [
        ("slab-u8", slab_volume([24, 20, 30], 5, 14, 20, 9)),
        (
            "shapes-u16",
            RawVolume::random([26, 22, 28], VoxelType::U16, Content::Shapes, 4)
                .with_spacing([1.0, 1.2, 0.8]),
        ),
        (
            "noise-u8",
            RawVolume::random([20, 20, 20], VoxelType::U8, Content::Noise, 8),
        ),
    ];
    let cams = [
        ([0.0, 0.0, 1.0], Projection::Orthographic),
        ([1.0, 1.0, 1.0], Projection::Orthographic),
        (
            [-0.3, 0.5, -1.0],
            Projection::Perspective { fov_degrees: 50.0 },
        ),
    ];
    let mut occluded = 0;
    let mut failures = Vec::new();
    for (vi, (name, vol)) in volumes.iter().enumerate() {
        let bytes = vol.store_bytes(4 + vi as u32 * 2, 1);
        let plain = mem_store(name, &bytes);
        let min = minimum_budget(&*plain);
        let delayed = {
            let mut s = FaultyStorage::new(MemStorage::new(*name, bytes.clone()));
            let mut rng = Rng::new(vi as u64);
            for e in plain.index() {
                if rng.below(4) == 0 {
                    let d = Duration::from_micros(100 + rng.below(900));
                    s = s.delay_range(e.offset..e.offset + e.length, d);
                }
            }
            open(s)
        };
        for (ci, &(view, projection)) in cams.iter().enumerate() {
            for tf in [opaque.clone(), TransferFunction::Linear] {
                let base = RenderOptions {
                    frame: FrameRequest {
                        camera: Camera {
                            view,
                            projection,
                            width: 24,
                            height: 20,
                            ..Camera::default()
                        },
                        transfer: tf,
                        mode: Mode::Conventional,
                        ..FrameRequest::default()
                    },
                    session: SessionOptions::default(),
                };
                let (reference, _) = run(&plain, &base);
                for (k, prefetch) in PrefetchOrder::ALL.into_iter().enumerate() {
                    for (memory, group, readers, threads) in [
                        (Some(min), 1, 1, 1),
                        (Some(min), 3, 3, 2),
                        (Some(3 * min), 2, 2, 1),
                        (None, 1, 4, 2),
                    ] {
                        for mode in [Mode::Data, Mode::Program] {
                            for occlusion in [true, false] {
                                let store = if (ci + k) % 2 == 0 { &plain } else { &delayed };
                                let o = RenderOptions {
                                    frame: FrameRequest {
                                        mode,
                                        prefetch,
                                        group,
                                        skip_occluded: occlusion,
                                        ..base.frame.clone()
                                    },
                                    session: SessionOptions {
                                        memory,
                                        readers,
                                        threads,
                                        ..base.session.clone()
                                    },
                                };
                                let (img, stats) = run(store, &o);
                                let ctx =
                                    || format!("occlusion {occlusion}: {}", describe(store, &o));
                                if let Some(d) = bit_difference(&img, &reference) {
                                    failures.push(format!(
                                        "{mode:?} vs Conventional: {d}\n  ({})",
                                        ctx()
                                    ));
                                }
                                if stats.occlusion_misses != 0 {
                                    failures.push(format!(
                                        "{} skipped bricks needed after all\n  ({})",
                                        stats.occlusion_misses,
                                        ctx()
                                    ));
                                }
                                if let Some(m) = memory {
                                    if stats.peak_brick_bytes > m {
                                        failures
                                            .push(format!("peak above the budget\n  ({})", ctx()));
                                    }
                                }
                                occluded += stats.bricks_occluded;
                            }
                        }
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
    assert!(
        occluded > 0,
        "no brick was ever occluded: the test checks nothing"
    );
}
