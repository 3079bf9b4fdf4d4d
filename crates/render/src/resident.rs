//! Rendering when the bricks a ray needs are resident: rays traced to completion, tile by
//! tile, spread over the threads of the current rayon pool.

use std::sync::atomic::{AtomicBool, Ordering};

use brickcast_store::BrickGrid;
use rayon::prelude::*;

use crate::brick_set::{BrickSet, Leaping};
use crate::camera::View;
use crate::classifier::{ChannelProjection, Classification, Classifier};
use crate::image::Image;
use crate::kernel_options::KernelOptions;
use crate::multi_channel::projection_slots;
use crate::ray::RayState;
use crate::ray::Tracked;
use crate::traversal::{advance_all, Scratch};

/// Side of a square tile of rays handed to one thread at a time.
pub const TILE: u32 = 16;

/// Counters of one render.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderCounters {
    pub rays: u64,
    pub samples: u64,
}

/// Writes a finished ray's pixel: `out` has the classifier's channel count
/// ([`Classifier::channels`]).
#[inline]
pub fn store_pixel(out: &mut [f32], st: &RayState, c: &Classifier) {
    if let Some((set, proj)) = c
        .channel_set()
        .and_then(|set| set.projection().map(|p| (set, p)))
    {
        // A ray without samples shows nothing (`min` is 0 only for such a ray).
        let px = if st.min == 0.0 && proj == ChannelProjection::Min {
            [0.0; 4]
        } else {
            set.projected_pixel(&projection_slots(st, proj))
        };
        match c.background {
            // Premultiplied over the background: C + (1 − A)·bg, opaque RGB.
            Some(bg) => {
                for (ch, o) in out.iter_mut().enumerate() {
                    *o = px[ch] + (1.0 - px[3]) * bg[ch];
                }
            }
            None => out.copy_from_slice(&px),
        }
        return;
    }
    if let Some(bg) = c.background {
        // Over the background: C + (1 − A)·bg, opaque. Grey colours keep C in c[0].
        let t = 1.0 - st.a;
        let grey = c.grey();
        for (ch, o) in out.iter_mut().enumerate() {
            let col = if grey { st.c[0] } else { st.c[ch] };
            *o = col + t * bg[ch];
        }
        return;
    }
    match (&c.classification, out.len()) {
        (Classification::Mip | Classification::AttenuatedMip, _) => out[0] = st.max,
        (Classification::MinIp, _) => out[0] = st.min,
        (Classification::Average, _) => out[0] = if st.a > 0.0 { st.c[0] / st.a } else { 0.0 },
        (_, 1) => out[0] = st.c[0],
        _ => {
            out[0] = st.c[0];
            out[1] = st.c[1];
            out[2] = st.c[2];
            out[3] = st.a;
        }
    }
}

/// The tiles of a `w`×`h` image, row by row: `(x0, y0, width, height)`.
pub(crate) fn tiles(w: u32, h: u32, tile: u32) -> Vec<(u32, u32, u32, u32)> {
    (0..h.div_ceil(tile))
        .flat_map(|ty| {
            (0..w.div_ceil(tile)).map(move |tx| {
                let (x0, y0) = (tx * tile, ty * tile);
                (x0, y0, tile.min(w - x0), tile.min(h - y0))
            })
        })
        .collect()
}

/// Assembles per-rectangle results into one image; returns the image, the summed counters and
/// the missing bricks (sorted, deduplicated). `units` are [`tiles`]: rows of rectangles, each
/// row one band of image rows. The bands are copied in parallel (the image is fresh memory,
/// whose first touch is slow: done by one thread it was the largest serial part of a frame).
pub(crate) fn assemble(
    w: u32,
    h: u32,
    ch: usize,
    units: &[(u32, u32, u32, u32)],
    results: Vec<(Vec<f32>, RenderCounters, Vec<u64>)>,
) -> (Image, RenderCounters, Vec<u64>) {
    let mut image = Image::new(w, h, ch);
    let mut total = RenderCounters::default();
    let mut missing = Vec::new();
    for (_, c, m) in &results {
        total.rays += c.rays;
        total.samples += c.samples;
        missing.extend_from_slice(m);
    }
    // Split the image into the bands of rows the units' rows cover, in order.
    let mut bands: Vec<(&mut [f32], usize, usize)> = Vec::new();
    let mut rest: &mut [f32] = &mut image.data;
    let mut u = 0;
    while u < units.len() {
        let (y0, th) = (units[u].1, units[u].3);
        let mut e = u;
        while e < units.len() && units[e].1 == y0 {
            e += 1;
        }
        let (band, tail) = std::mem::take(&mut rest).split_at_mut((th * w) as usize * ch);
        bands.push((band, u, e));
        rest = tail;
        u = e;
    }
    bands.into_par_iter().for_each(|(band, u0, u1)| {
        for (&(x0, _, tw, th), (buf, _, _)) in units[u0..u1].iter().zip(&results[u0..u1]) {
            for py in 0..th {
                let src = &buf[(py * tw) as usize * ch..((py + 1) * tw) as usize * ch];
                let dst = (py * w + x0) as usize * ch;
                band[dst..dst + src.len()].copy_from_slice(src);
            }
        }
    });
    missing.sort_unstable();
    missing.dedup();
    (image, total, missing)
}

/// Renders an image from resident bricks. Every brick a ray reaches must be resident; a missing
/// brick leaves that ray where it stopped (its pixel holds what it had accumulated) and is
/// counted in the returned list of missing brick indices (empty for a complete render).
pub fn render_resident(
    view: &View,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    c: &Classifier,
    opts: &KernelOptions,
) -> (Image, RenderCounters, Vec<u64>) {
    render_resident_cancellable(view, grid, bricks, c, opts, &AtomicBool::new(false))
}

/// [`render_resident`] that skips the remaining tiles once `cancel` is set (the image is then
/// incomplete and must be discarded by the caller).
pub fn render_resident_cancellable(
    view: &View,
    grid: &BrickGrid,
    bricks: &(impl BrickSet + ?Sized),
    c: &Classifier,
    opts: &KernelOptions,
    cancel: &AtomicBool,
) -> (Image, RenderCounters, Vec<u64>) {
    let ch = c.channels();
    let (w, h) = (view.width, view.height);
    let units = tiles(w, h, TILE);
    // Every brick is resident or never will be: rays cross runs of transparent bricks in one
    // step (exact, see `Leaping`).
    let bricks = &Leaping::new(grid, bricks);
    let covered = covered_tiles(view, grid, |i| {
        c.untouched_if_transparent() && bricks.transparent(i)
    });
    debug_assert!(covered.as_ref().is_none_or(|c| c.len() == units.len()));
    let results: Vec<(Vec<f32>, RenderCounters, Vec<u64>)> = units
        .par_iter()
        // Tasks of at most four tiles: rayon's adaptive splitting otherwise stops at a few
        // leaves of hundreds of tiles per thread, and with a window transfer function the
        // tiles' work is uneven enough to leave one thread idle for milliseconds at the end
        // (docs/performance.md § 1 → 2 threads).
        .with_max_len(4)
        .enumerate()
        .map(|(u, &(x0, y0, tw, th))| {
            let mut buf = vec![0.0f32; (tw * th) as usize * ch];
            let mut counters = RenderCounters::default();
            let mut missing = Vec::new();
            if cancel.load(Ordering::Relaxed) {
                return (buf, counters, missing);
            }
            if covered.as_ref().is_some_and(|c| !c[u]) {
                // No ray of the tile has a sample based in a brick that is not transparent:
                // each would finish with nothing accumulated and no sample taken.
                for o in 0..(tw * th) as usize {
                    store_pixel(&mut buf[o * ch..(o + 1) * ch], &RayState::UNTOUCHED, c);
                }
                counters.rays = (tw * th) as u64;
                return (buf, counters, missing);
            }
            let mut items: Vec<Tracked> = (0..th)
                .flat_map(|py| (0..tw).map(move |px| (px, py)))
                .map(|(px, py)| Tracked::new(view.ray(x0 + px, y0 + py)))
                .collect();
            advance_all(&mut items, grid, bricks, c, opts, &mut Scratch::default());
            for (o, t) in items.iter().enumerate() {
                missing.extend(t.next);
                counters.rays += 1;
                counters.samples += t.st.samples as u64;
                store_pixel(&mut buf[o * ch..(o + 1) * ch], &t.st, c);
            }
            (buf, counters, missing)
        })
        .collect();
    assemble(w, h, ch, &units, results)
}

/// For an orthographic view, per tile of `units`: whether some ray of it may take a sample
/// based in a brick that is not transparent (conservatively: every such brick's core, one voxel
/// wider on each side, projected onto the image plane, one pixel wider). A ray of a tile that
/// is not covered meets only transparent bricks, so it finishes with nothing accumulated and
/// no sample counted, exactly as tracing it would. `None` (every tile covered) for
/// perspective views, when no brick is transparent, or when the projection is not finite.
///
/// Tiles are [`TILE`]×[`TILE`] pixels, row by row (`ty · ⌈W/TILE⌉ + tx`); `transparent(i)` tells
/// whether brick `i` is transparent.
pub fn covered_tiles(
    view: &View,
    grid: &BrickGrid,
    transparent: impl Fn(u64) -> bool,
) -> Option<Vec<bool>> {
    if !(0..grid.brick_count()).any(&transparent) {
        return None;
    }
    projected_tiles(view, grid, transparent)
}

/// [`covered_tiles`], also when no brick is transparent: then the tiles onto which the volume
/// box projects (a ray of any other tile has no sample in the box, so it finishes as
/// `RayState::UNTOUCHED`, whatever the compositing). `None` only for perspective views or a
/// projection that is not finite. For the data-driven mode, whose one-shot frames pay for every
/// ray's slot; the memory-resident render keeps [`covered_tiles`] (its figures measure the
/// kernel over every ray when nothing is skipped).
pub fn projected_tiles(
    view: &View,
    grid: &BrickGrid,
    transparent: impl Fn(u64) -> bool,
) -> Option<Vec<bool>> {
    if view.eye.is_some() {
        return None;
    }
    let (w, h) = (view.width as f64, view.height as f64);
    let tiles_x = view.width.div_ceil(TILE) as usize;
    let tiles_y = view.height.div_ceil(TILE) as usize;
    let mut covered = vec![false; tiles_x * tiles_y];
    for i in 0..grid.brick_count() {
        if transparent(i) {
            continue;
        }
        let bb = grid.brick_box(i);
        // Image-plane coordinates (pixels) of the box's corners: a = (P − f)·r / h + W/2 − ½
        // is the column whose ray passes through P (likewise rows with u, downwards).
        let (mut cx, mut cy) = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        for corner in 0..8 {
            let p: [f64; 3] = std::array::from_fn(|a| {
                let v = if corner & (1 << a) == 0 {
                    bb.core_origin[a] as f64 - 1.0
                } else {
                    (bb.core_origin[a] + bb.core[a]) as f64 + 1.0
                };
                view.origin[a] + v * view.spacing[a] - view.centre[a]
            });
            let dot = |e: &[f64; 3]| p[0] * e[0] + p[1] * e[1] + p[2] * e[2];
            let x = dot(&view.r) / view.pixel + w / 2.0 - 0.5;
            let y = h / 2.0 - 0.5 - dot(&view.u) / view.pixel;
            cx = (cx.0.min(x), cx.1.max(x));
            cy = (cy.0.min(y), cy.1.max(y));
        }
        if ![cx.0, cx.1, cy.0, cy.1].iter().all(|v| v.is_finite()) {
            return None;
        }
        // One pixel of margin, then the tiles the columns and rows fall in.
        let tile = |v: f64, n: usize| ((v / TILE as f64).floor().max(0.0) as usize).min(n);
        let (tx0, tx1) = (tile(cx.0 - 1.0, tiles_x), tile(cx.1 + 1.0, tiles_x - 1));
        let (ty0, ty1) = (tile(cy.0 - 1.0, tiles_y), tile(cy.1 + 1.0, tiles_y - 1));
        if cx.1 + 1.0 < 0.0 || cy.1 + 1.0 < 0.0 {
            continue;
        }
        for ty in ty0..=ty1 {
            for tx in tx0..=tx1 {
                covered[ty * tiles_x + tx] = true;
            }
        }
    }
    Some(covered)
}
