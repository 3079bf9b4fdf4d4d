//! The conventional mode: load the whole store with large sequential reads, then render.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use brickcast_render::{render_resident_cancellable, Image, Skipping};
use brickcast_store::{Brick, ReadStages, Storage, Store, StoreError, CODEC_NONE};

use crate::error::ExecError;
use crate::frame_context::{FrameContext, FrameOutcome};
use crate::mode::Mode;
use crate::stats::RenderStats;

/// Bytes per sequential read when loading a whole store: 1 MiB requests already reach the
/// device's sequential bandwidth here (larger ones were no faster), and keep Ctrl-C prompt.
pub const LOAD_CHUNK: u64 = 1 << 20;

/// Reads and decodes every brick in file order, in reads of about [`LOAD_CHUNK`] bytes.
/// Returns the bricks and the bytes read.
pub fn load_all<S: Storage>(store: &Store<S>) -> Result<(Vec<Option<Brick>>, u64), StoreError> {
    load_all_timed(store, None, &AtomicBool::new(false)).map_err(|e| match e {
        ExecError::Store(s) => s,
        _ => unreachable!("only cancellation gives another error, and nothing cancels"),
    })
}

/// [`load_all`], noting in `first` when the first brick was decoded.
pub fn load_all_timed<S: Storage>(
    store: &Store<S>,
    first: Option<(&Instant, &mut Option<f64>)>,
    cancel: &AtomicBool,
) -> Result<(Vec<Option<Brick>>, u64), ExecError> {
    load_wanted(store, first, cancel, |_| true)
}

/// Reads and decodes the bricks `want` selects, in file order, in reads of about
/// [`LOAD_CHUNK`] bytes over runs of wanted bricks (an unwanted brick ends a run); the others
/// are `None`. Returns the bricks and the bytes read.
pub fn load_wanted<S: Storage>(
    store: &Store<S>,
    first: Option<(&Instant, &mut Option<f64>)>,
    cancel: &AtomicBool,
    want: impl Fn(u64) -> bool,
) -> Result<(Vec<Option<Brick>>, u64), ExecError> {
    load_wanted_staged(store, first, cancel, want, &mut ReadStages::default())
}

/// [`load_wanted`] adding the time of each stage of the reads to `stages` (summed over the
/// threads that decode).
pub fn load_wanted_staged<S: Storage>(
    store: &Store<S>,
    mut first: Option<(&Instant, &mut Option<f64>)>,
    cancel: &AtomicBool,
    want: impl Fn(u64) -> bool,
    stages: &mut ReadStages,
) -> Result<(Vec<Option<Brick>>, u64), ExecError> {
    if store.source().is_some() {
        return load_from_source(store, first, cancel, want, stages);
    }
    let index = store.index();
    let mut bricks: Vec<Option<Brick>> = Vec::with_capacity(index.len());
    let mut buf = Vec::new();
    let mut bytes = 0u64;
    let mapped = store.is_mapped();
    let mut i = 0usize;
    while i < index.len() {
        if cancel.load(Ordering::Relaxed) {
            return Err(ExecError::Interrupted);
        }
        if !want(i as u64) {
            bricks.push(None);
            i += 1;
            continue;
        }
        let start = index[i].offset;
        let mut j = i;
        let mut end = start;
        while j < index.len()
            && (j == i
                || (want(j as u64)
                    && index[j].offset == end
                    && end - start + index[j].length <= LOAD_CHUNK))
        {
            end = index[j].offset + index[j].length;
            j += 1;
        }
        // A mapped store is not read: each brick is verified (and, uncompressed, viewed) in
        // the mapping.
        if !mapped {
            let t = Instant::now();
            buf.resize((end - start) as usize, 0);
            store
                .storage()
                .read_exact_at(start, &mut buf)
                .map_err(|source| StoreError::BrickRead {
                    path: store.path().to_path_buf(),
                    brick: i as u64,
                    offset: start,
                    source,
                })?;
            stages.read += t.elapsed();
        }
        bytes += end - start;
        let decode = |b: usize, st: &mut ReadStages| {
            if mapped {
                return store.read_brick_staged(b as u64, &mut Vec::new(), None, st);
            }
            let e = &index[b];
            let o = (e.offset - start) as usize;
            store.decode_brick_staged(b as u64, &buf[o..o + e.length as usize], None, st)
        };
        if index[i..j].iter().any(|e| e.codec() != CODEC_NONE) {
            // Compressed bricks: decompress the run's bricks on the pool's threads (the
            // frame's render pool), in parallel.
            use rayon::prelude::*;
            let run: Vec<(Result<Brick, StoreError>, ReadStages)> = (i..j)
                .into_par_iter()
                .map(|b| {
                    let mut st = ReadStages::default();
                    (decode(b, &mut st), st)
                })
                .collect();
            for (b, st) in run {
                stages.add(&st);
                bricks.push(Some(b?));
            }
            if let Some((t0, f)) = first.as_mut() {
                f.get_or_insert_with(|| t0.elapsed().as_secs_f64());
            }
        } else {
            for b in i..j {
                bricks.push(Some(decode(b, stages)?));
                if let Some((t0, f)) = first.as_mut() {
                    f.get_or_insert_with(|| t0.elapsed().as_secs_f64());
                }
            }
        }
        i = j;
    }
    Ok((bricks, bytes))
}

/// [`load_wanted_staged`] for an image read in place: no file to read in order, so the wanted
/// bricks are assembled by the source in brick order, a z-slab of bricks at a time in
/// parallel on the frame's render pool (neighbouring bricks share chunks, which the source's
/// cache then decodes once). The bytes are the bricks' decoded bytes.
fn load_from_source<S: Storage>(
    store: &Store<S>,
    mut first: Option<(&Instant, &mut Option<f64>)>,
    cancel: &AtomicBool,
    want: impl Fn(u64) -> bool,
    stages: &mut ReadStages,
) -> Result<(Vec<Option<Brick>>, u64), ExecError> {
    use rayon::prelude::*;
    let n = store.index().len() as u64;
    let counts = store.grid().counts;
    let slab = (counts[0] * counts[1]).max(1);
    let mut bricks: Vec<Option<Brick>> = Vec::with_capacity(n as usize);
    let mut bytes = 0u64;
    let mut i = 0u64;
    while i < n {
        if cancel.load(Ordering::Relaxed) {
            return Err(ExecError::Interrupted);
        }
        let j = (i + slab).min(n);
        let wanted: Vec<bool> = (i..j).map(&want).collect();
        let run: Vec<(Option<Result<Brick, StoreError>>, ReadStages)> = (i..j)
            .into_par_iter()
            .map_init(Vec::new, |buf, b| {
                let mut st = ReadStages::default();
                if !wanted[(b - i) as usize] || cancel.load(Ordering::Relaxed) {
                    return (None, st);
                }
                let r = store.read_brick_staged(b, buf, None, &mut st);
                (Some(r), st)
            })
            .collect();
        if cancel.load(Ordering::Relaxed) {
            return Err(ExecError::Interrupted);
        }
        for (b, st) in run {
            stages.add(&st);
            match b {
                Some(r) => {
                    let b = r?;
                    bytes += store.decoded_bytes(b.index());
                    bricks.push(Some(b));
                    if let Some((t0, f)) = first.as_mut() {
                        f.get_or_insert_with(|| t0.elapsed().as_secs_f64());
                    }
                }
                None => bricks.push(None),
            }
        }
        i = j;
    }
    Ok((bricks, bytes))
}

/// Renders the frame conventionally: loads every brick it may need that `seed` (carried
/// over from earlier frames) lacks, then renders from memory. Every brick stays resident for
/// the frame, whatever the budget (the renderer trims its cache afterwards).
pub(crate) fn render<S: Storage>(
    ctx: &FrameContext<'_, S>,
    seed: Vec<Option<Arc<Brick>>>,
) -> FrameOutcome {
    let mut bricks = seed;
    let result = render_into(ctx, &mut bricks);
    FrameOutcome { result, bricks }
}

fn render_into<S: Storage>(
    ctx: &FrameContext<'_, S>,
    bricks: &mut [Option<Arc<Brick>>],
) -> Result<(Image, RenderStats), ExecError> {
    let store = ctx.store;
    let (view, classifier, kernel) = (&ctx.view, &ctx.classifier, &ctx.kernel);
    let started = ctx.started;
    let cancel = ctx.cancel;
    let h = store.header();
    let mut first = None;
    // Every brick not carried over, but those outside a crop (which no sample can need).
    let outside = crate::frame::outside_sample_box(store.grid(), view);
    let mut stages = ReadStages::default();
    let cpu = brickcast_store::thread_cpu_time();
    let loaded = load_wanted_staged(
        store,
        Some((&started, &mut first)),
        cancel,
        |b| bricks[b as usize].is_none() && outside.as_ref().is_none_or(|o| !o[b as usize]),
        &mut stages,
    );
    // The loading thread's CPU (compressed runs also decode on the other render threads,
    // whose time the stages count but this does not).
    stages.cpu += brickcast_store::thread_cpu_time().saturating_sub(cpu);
    let (loaded, bytes_read) = loaded?;
    let mut read = 0u64;
    for (slot, b) in bricks.iter_mut().zip(loaded) {
        if let Some(b) = b {
            *slot = Some(Arc::new(b));
            read += 1;
        }
    }
    let load_s = started.elapsed().as_secs_f64();
    let first_brick_s = first.unwrap_or(load_s);
    let t = Instant::now();
    let transparent = ctx.frame.skipped_bricks(store, classifier, view);
    let set = Skipping {
        bricks: &*bricks,
        transparent: &transparent,
    };
    let (image, counters, missing) =
        render_resident_cancellable(view, store.grid(), &set, classifier, kernel, cancel);
    if cancel.load(Ordering::Relaxed) {
        return Err(ExecError::Interrupted);
    }
    let render_s = t.elapsed().as_secs_f64();
    if !missing.is_empty() {
        return Err(ExecError::Incomplete(missing));
    }
    let peak: u64 = bricks
        .iter()
        .flatten()
        .map(|b| b.data().bytes() as u64)
        .sum();
    Ok((
        image,
        RenderStats {
            mode: Mode::Conventional.name().into(),
            kernel: kernel.kernel(classifier, h.voxel_type).name().into(),
            threads: ctx.threads,
            width: view.width,
            height: view.height,
            total_s: started.elapsed().as_secs_f64(),
            load_s,
            render_s,
            rays: counters.rays,
            samples: counters.samples,
            samples_per_s: counters.samples as f64 / render_s.max(1e-9),
            bricks: store.grid().brick_count(),
            bricks_read: read,
            bytes_read,
            peak_brick_bytes: peak,
            first_brick_s,
            io_busy_s: load_s,
            render_busy_s: render_s,
            stall_s: 0.0,
            first_read_s: first_brick_s,
            bound_s: first_brick_s + render_s.max(load_s - first_brick_s),
            bricks_reread: 0,
            bricks_skipped: transparent.iter().filter(|&&t| t).count() as u64,
            bricks_occluded: 0,
            occlusion_misses: 0,
            reach_s: 0.0,
            io_read_s: stages.read.as_secs_f64(),
            io_verify_s: stages.verify.as_secs_f64(),
            io_decode_s: stages.decode.as_secs_f64(),
            io_insert_s: 0.0,
            io_cpu_s: stages.cpu.as_secs_f64(),
            batches: 0,
            prefetch: "sequential".into(),
            group: 1,
            memory_budget: ctx.memory.unwrap_or(0),
            level: ctx.level,
            ..RenderStats::default()
        },
    ))
}
