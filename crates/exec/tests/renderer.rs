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
//!   image of that level, the last identical to `render`, `first_image_s ≤ total_s`.
//!
//! Cancellation and supersede are tested in `renderer_cancel.rs`.
//!
//! Every render runs on a watchdog thread, so a hang fails the test instead of hanging the
//! suite.

mod modes_common;
mod renderer_common;

use std::sync::Arc;

use brickcast_exec::{minimum_budget, CancelToken, FrameRequest, LevelChoice, Mode, Renderer};
use brickcast_render::Image;
use brickcast_store::{Levels, VoxelType, WriteOptions};
use brickcast_testkit::{Content, RawVolume};
use modes_common::bit_difference;
use renderer_common::*;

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
