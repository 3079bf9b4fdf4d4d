//! The data-driven mode (paper §3.2): every ray waits on the queue of the brick it needs next;
//! when bricks arrive, the rays waiting on them are advanced — in parallel on all render
//! threads — as far as resident bricks allow, then join the queue of the next missing brick
//! or finish.
//!
//! Images are bit-identical to the other modes: a ray's samples, and the order in which they
//! are composited, depend on the ray alone; scheduling only decides *when* each ray advances.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use brickcast_render::{advance_all, store_pixel, Image, Leaping, RayState, Scratch, Tracked};
use brickcast_store::{Brick, Storage};
use crossbeam_channel::Receiver;
use rayon::prelude::*;

use crate::error::ExecError;
use crate::fetcher::{FetchHandle, Msg};
use crate::frame_context::{DataScratch, FrameContext, FrameOutcome};
use crate::mode::Mode;
use crate::occlusion::Occlusion;
use crate::overlapped::{take_arrivals, Plan, SchedulerTimes};
use crate::residency::Residency;

/// Renders the frame data-driven, starting with the carried-over bricks `seed`.
pub(crate) fn render<S: Storage>(
    ctx: &FrameContext<'_, S>,
    seed: Vec<Option<Arc<Brick>>>,
) -> FrameOutcome {
    let seeded = seeded_indices(&seed);
    let plan = match Plan::new(ctx, seeded) {
        Ok(p) => p,
        Err(e) => {
            return FrameOutcome {
                result: Err(e),
                bricks: seed,
            }
        }
    };
    plan.run(Mode::Data, seed, |h, rx, res, image, times| {
        let mut scratch = ctx.scratch.lock().unwrap_or_else(|p| p.into_inner());
        schedule(&plan, h, rx, res, image, times, ctx.cancel, &mut scratch)
    })
}

/// The indices of the bricks in `seed`.
pub(crate) fn seeded_indices(seed: &[Option<Arc<Brick>>]) -> Vec<u64> {
    seed.iter()
        .enumerate()
        .filter(|(_, b)| b.is_some())
        .map(|(i, _)| i as u64)
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn schedule<S: Storage>(
    plan: &Plan<'_, S>,
    h: &FetchHandle<'_>,
    rx: &Receiver<Msg>,
    res: &mut Residency,
    image: &mut Image,
    times: &mut SchedulerTimes,
    cancel: &AtomicBool,
    scratch: &mut DataScratch,
) -> Result<(), ExecError> {
    let n = plan.store.grid().brick_count() as usize;
    let DataScratch {
        slots,
        queues,
        slot_of,
    } = scratch;
    queues.truncate(n);
    queues.iter_mut().for_each(Vec::clear);
    queues.resize_with(n, Vec::new);
    let mut work: Vec<u32> = Vec::new();
    let mut newly_waited: Vec<u64> = Vec::new();
    let mut batch = 0u64;
    let mut occ = Occlusion::new(plan);

    // Only the rays that may take a sample get a slot (the groups list no others): the others
    // would finish at once as `RayState::UNTOUCHED`, so the image starts as such. On a one-shot
    // frame most of the cost of a slot is the first touch of its fresh memory, and from the
    // usual views a third to two thirds of the image lies outside the volume's projection.
    let t = Instant::now();
    if plan.covered.is_some() {
        fill_untouched(image, plan.classifier);
    }
    times.render_busy += t.elapsed();
    // Every pixel is in one group.
    times.rays += u64::from(plan.view.width) * u64::from(plan.view.height);
    for group in &plan.groups {
        let mut t = Instant::now();
        // Reused from frame to frame: no fresh memory to touch after the first.
        slots.clear();
        slots.par_extend(group.par_iter().map(|&pixel| Tracked::new(plan.ray(pixel))));
        if cancel.load(Ordering::Relaxed) {
            return Err(ExecError::Interrupted);
        }
        // The first batch: every ray, in place, as far as resident bricks allow.
        let mut remaining = group.len()
            - advance_first(
                plan,
                h,
                res,
                slots,
                queues,
                &mut newly_waited,
                &mut occ,
                cancel,
            );
        loop {
            times.render_busy += t.elapsed();
            occ.update(plan, h);
            sync(h, res, &mut newly_waited, &mut occ);
            if remaining == 0 {
                break;
            }
            if cancel.load(Ordering::Relaxed) {
                return Err(ExecError::Interrupted);
            }
            // Wait for bricks; take everything that has arrived, and the rays waiting on it.
            batch += 1;
            times.batches += 1;
            let arrived = take_arrivals(rx, h, res, batch, times, cancel)?;
            t = Instant::now();
            work.clear();
            for &b in &arrived {
                work.append(&mut queues[b as usize]);
            }
            remaining -= step(
                plan,
                res,
                slots,
                &mut work,
                queues,
                &mut newly_waited,
                &mut occ,
                cancel,
            );
        }
        // Work a cancel skipped looks finished: never write a partial image.
        if cancel.load(Ordering::Relaxed) {
            return Err(ExecError::Interrupted);
        }
        let t = Instant::now();
        times.samples += slots.par_iter().map(|s| s.st.samples as u64).sum::<u64>();
        write_pixels(image, group, slots, slot_of, plan.classifier);
        times.render_busy += t.elapsed();
    }
    times.reach = occ.time;
    Ok(())
}

/// Rays per chunk of parallel work: a few chunks per thread, each a run of rays that share
/// bricks (what the packet kernel wants), and small enough that a cancel is seen quickly.
///
/// Each chunk is a task of its own (`with_max_len(1)`): rayon's adaptive splitting otherwise
/// stops at a few leaves per thread, and rays' work is uneven (a window transfer function puts
/// it in a few regions), so one thread could be left with a leaf while the other idles.
fn chunk_len(rays: usize) -> usize {
    (rays / (rayon::current_num_threads() * 4)).clamp(64, 256)
}

/// The first batch of a group: advances every slot in place, in parallel, then queues each
/// unfinished ray on the brick it waits on. Returns how many finished.
#[allow(clippy::too_many_arguments)]
fn advance_first<S: Storage>(
    plan: &Plan<'_, S>,
    h: &FetchHandle<'_>,
    res: &Residency,
    slots: &mut [Tracked],
    queues: &mut [Vec<u32>],
    newly_waited: &mut Vec<u64>,
    occ: &mut Occlusion,
    cancel: &AtomicBool,
) -> usize {
    let (grid, classifier) = (plan.store.grid(), plan.classifier);
    slots
        .par_chunks_mut(chunk_len(slots.len()))
        .with_max_len(1)
        .for_each(|chunk| {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            // Runs of transparent bricks are crossed in one step (exact, see `Leaping`).
            advance_all(
                chunk,
                grid,
                &Leaping::with_runs(res, &plan.runs),
                classifier,
                &plan.kernel,
                &mut Scratch::default(),
            );
        });
    occ.check_order(h);
    let mut finished = 0;
    for (i, t) in slots.iter().enumerate() {
        match t.next {
            None => {
                finished += 1;
                occ.finished(&t.ray, &t.st);
            }
            Some(b) => queue(queues, newly_waited, b, i as u32),
        }
    }
    finished
}

/// Puts slot `i` on brick `b`'s queue (noting bricks that had no waiting ray).
#[inline]
fn queue(queues: &mut [Vec<u32>], newly_waited: &mut Vec<u64>, b: u64, i: u32) {
    let q = &mut queues[b as usize];
    if q.is_empty() {
        newly_waited.push(b);
    }
    q.push(i);
}

/// A later batch: advances the rays in `work` (in parallel), then routes each to the queue of
/// the brick it now waits on. Returns how many finished.
///
/// Each chunk of `work` copies its rays from their slots into a small buffer of its thread
/// (what the packet kernel wants: rays next to each other), advances them there and writes
/// them back into their slots. No ray is copied into a buffer as long as the batch: on a
/// one-shot frame that buffer was fresh memory (tens of MiB at 512²), and copying its rays back
/// was part of the sequential pass.
#[allow(clippy::too_many_arguments)]
fn step<S: Storage>(
    plan: &Plan<'_, S>,
    res: &Residency,
    slots: &mut [Tracked],
    work: &mut Vec<u32>,
    queues: &mut [Vec<u32>],
    newly_waited: &mut Vec<u64>,
    occ: &mut Occlusion,
    cancel: &AtomicBool,
) -> usize {
    let (grid, classifier) = (plan.store.grid(), plan.classifier);
    let chunk = chunk_len(work.len());
    {
        let shared = SharedSlots::new(slots);
        work.par_chunks(chunk).with_max_len(1).for_each_init(
            Vec::new,
            |buf: &mut Vec<Tracked>, ids| {
                if cancel.load(Ordering::Relaxed) {
                    return;
                }
                buf.clear();
                // Distinct slots (`SharedSlots`): `work` holds each waiting ray once.
                buf.extend(ids.iter().map(|&i| shared.get(i)));
                advance_all(
                    buf,
                    grid,
                    &Leaping::with_runs(res, &plan.runs),
                    classifier,
                    &plan.kernel,
                    &mut Scratch::default(),
                );
                for (&i, t) in ids.iter().zip(buf.iter()) {
                    shared.set(i, *t);
                }
            },
        );
    }
    let mut finished = 0;
    for &i in work.iter() {
        let t = &slots[i as usize];
        match t.next {
            None => {
                finished += 1;
                occ.finished(&t.ray, &t.st);
            }
            Some(b) => queue(queues, newly_waited, b, i),
        }
    }
    work.clear();
    finished
}

/// The slots of a frame, read and written by the chunks of a batch in parallel, each at its
/// own indices.
///
/// A batch's `work` lists each waiting ray's slot at most once: a ray is put on exactly one
/// brick's queue each time it stops (`queue`), and a batch takes each arrived brick's queue
/// whole (a brick arriving twice finds its queue empty the second time). So no two chunks
/// touch the same slot, and nothing else touches the slots until the batch's parallel part
/// has returned.
struct SharedSlots<'a> {
    ptr: *mut Tracked,
    len: usize,
    _slots: std::marker::PhantomData<&'a mut [Tracked]>,
}

// SAFETY: the pointer comes from a `&mut [Tracked]` borrowed for `'a`, so the slots outlive
// the value and nothing else uses them meanwhile; `Tracked` is plain data (`Copy`); threads
// share the value only to read and write distinct indices (the type's documentation).
unsafe impl Sync for SharedSlots<'_> {}

impl<'a> SharedSlots<'a> {
    fn new(slots: &'a mut [Tracked]) -> SharedSlots<'a> {
        SharedSlots {
            ptr: slots.as_mut_ptr(),
            len: slots.len(),
            _slots: std::marker::PhantomData,
        }
    }

    /// Slot `i`'s ray. Only the chunk that owns slot `i` in this batch calls it.
    #[inline]
    fn get(&self, i: u32) -> Tracked {
        let i = i as usize;
        assert!(i < self.len, "slot {i} of {}", self.len);
        // SAFETY: `i` is in bounds (checked), and no other thread writes slot `i` during the
        // batch (the type's documentation), so the read does not race.
        unsafe { self.ptr.add(i).read() }
    }

    /// Writes slot `i`'s ray. Only the chunk that owns slot `i` in this batch calls it.
    #[inline]
    fn set(&self, i: u32, t: Tracked) {
        let i = i as usize;
        assert!(i < self.len, "slot {i} of {}", self.len);
        // SAFETY: `i` is in bounds (checked), and no other thread reads or writes slot `i`
        // during the batch (the type's documentation), so the write does not race.
        unsafe { self.ptr.add(i).write(t) }
    }
}

/// Writes every pixel as a ray that took no sample shows it, image row by image row in
/// parallel.
fn fill_untouched(image: &mut Image, c: &brickcast_render::Classifier) {
    let (w, ch) = (image.width as usize, image.channels);
    image.data.par_chunks_mut(w * ch).for_each(|row| {
        for px in row.chunks_exact_mut(ch) {
            store_pixel(px, &RayState::UNTOUCHED, c);
        }
    });
}

/// Writes the pixels of a finished group, image row by image row in parallel: `slot_of`
/// (reused) maps each pixel to its slot (`group[s]` is slot `s`'s pixel).
fn write_pixels(
    image: &mut Image,
    group: &[u32],
    slots: &[Tracked],
    slot_of: &mut Vec<u32>,
    c: &brickcast_render::Classifier,
) {
    let (w, ch) = (image.width as usize, image.channels);
    slot_of.clear();
    slot_of.resize(image.data.len() / ch, u32::MAX);
    for (s, &p) in group.iter().enumerate() {
        slot_of[p as usize] = s as u32;
    }
    let slot_of: &[u32] = slot_of;
    image
        .data
        .par_chunks_mut(w * ch)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.chunks_exact_mut(ch).enumerate() {
                let s = slot_of[y * w + x];
                if s != u32::MAX {
                    store_pixel(px, &slots[s as usize].st, c);
                }
            }
        });
}

/// Between batches: bricks no live ray can reach marked and released (occlusion), FIFO
/// release, release under pressure, and demand requests for bricks that rays now wait on but
/// that were released earlier.
fn sync(
    h: &FetchHandle<'_>,
    res: &mut Residency,
    newly_waited: &mut Vec<u64>,
    occ: &mut Occlusion,
) {
    {
        let mut st = h.lock();
        occ.sync(h, &mut st, res);
        res.release_fifo(h, &mut st);
        for b in newly_waited.drain(..) {
            h.request(&mut st, b);
        }
        let (need, retired_only) = h.pressure(&st);
        if need > 0 {
            // Every resident brick is idle here: rays never wait on a resident brick.
            res.release_for(h, &mut st, need, retired_only, |_| false);
        }
    }
    h.notify();
}
