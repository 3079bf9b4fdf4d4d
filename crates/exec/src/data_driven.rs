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

use brickcast_render::{advance_all, Image, Ray, RayState, Scratch, Tracked};
use brickcast_store::{Brick, Storage};
use crossbeam_channel::Receiver;
use rayon::prelude::*;

use crate::error::ExecError;
use crate::fetcher::{FetchHandle, Msg};
use crate::frame_context::{FrameContext, FrameOutcome};
use crate::occlusion::Occlusion;
use crate::options::Mode;
use crate::overlapped::{finish_pixel, take_arrivals, Plan, SchedulerTimes};
use crate::residency::Residency;

/// One ray of the current group and where it stands. Queues hold indices into the group's
/// slots, so moving a ray between queues copies four bytes.
struct Slot {
    pixel: u32,
    ray: Ray,
    st: RayState,
}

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
        schedule(&plan, h, rx, res, image, times, ctx.cancel)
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

fn schedule<S: Storage>(
    plan: &Plan<'_, S>,
    h: &FetchHandle<'_>,
    rx: &Receiver<Msg>,
    res: &mut Residency,
    image: &mut Image,
    times: &mut SchedulerTimes,
    cancel: &AtomicBool,
) -> Result<(), ExecError> {
    let n = plan.store.grid().brick_count() as usize;
    let mut queues: Vec<Vec<u32>> = (0..n).map(|_| Vec::new()).collect();
    let mut work: Vec<u32> = Vec::new();
    let mut items: Vec<Tracked> = Vec::new();
    let mut newly_waited: Vec<u64> = Vec::new();
    let mut batch = 0u64;
    let mut occ = Occlusion::new(plan);

    for group in &plan.groups {
        let mut t = Instant::now();
        let mut slots: Vec<Slot> = group
            .par_iter()
            .map(|&pixel| {
                let ray = plan.ray(pixel);
                let st = RayState::new(&ray);
                Slot { pixel, ray, st }
            })
            .collect();
        times.rays += group.len() as u64;
        let mut remaining = group.len();
        work.clear();
        work.extend(0..group.len() as u32);
        loop {
            remaining -= step(
                plan,
                res,
                &mut slots,
                &mut work,
                &mut items,
                &mut queues,
                image,
                times,
                &mut newly_waited,
                &mut occ,
            );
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
        }
    }
    times.reach = occ.time;
    Ok(())
}

/// Advances the rays in `work` (in parallel), then routes each to the queue of the brick it
/// now waits on, or finishes it. Returns how many finished.
///
/// The rays are copied into `items` (reused across batches), advanced there chunk by chunk
/// on all render threads, and their states copied back in the sequential pass that queues
/// them: the parallel part only reads the slots, so no slot is ever shared mutably.
#[allow(clippy::too_many_arguments)]
fn step<S: Storage>(
    plan: &Plan<'_, S>,
    res: &Residency,
    slots: &mut [Slot],
    work: &mut Vec<u32>,
    items: &mut Vec<Tracked>,
    queues: &mut [Vec<u32>],
    image: &mut Image,
    times: &mut SchedulerTimes,
    newly_waited: &mut Vec<u64>,
    occ: &mut Occlusion,
) -> usize {
    let grid = plan.store.grid();
    let classifier = &plan.classifier;
    // The work list holds each arrived brick's queue contiguously, so chunks are runs of rays
    // that share bricks: what the packet kernel wants.
    let chunk = (work.len() / (rayon::current_num_threads() * 4)).clamp(64, 1024);
    if items.len() < work.len() {
        // Grown once to the largest batch and reused: fresh memory is slow to touch.
        let filler = Tracked::new(slots[0].ray);
        items.resize(work.len(), filler);
    }
    let batch = &mut items[..work.len()];
    {
        let slots: &[Slot] = slots;
        batch
            .par_chunks_mut(chunk)
            .zip(work.par_chunks(chunk))
            .for_each(|(chunk_items, ids)| {
                for (t, &i) in chunk_items.iter_mut().zip(ids) {
                    let s = &slots[i as usize];
                    *t = Tracked::resume(s.ray, s.st);
                }
                advance_all(
                    chunk_items,
                    grid,
                    res,
                    classifier,
                    &plan.kernel,
                    &mut Scratch::default(),
                );
            });
    }
    let mut finished = 0;
    for (&i, t) in work.iter().zip(batch.iter()) {
        let s = &mut slots[i as usize];
        s.st = t.st;
        match t.next {
            None => {
                finished += 1;
                times.samples += t.st.samples as u64;
                finish_pixel(image, s.pixel, &t.st, classifier);
                occ.finished(&t.ray, &t.st);
            }
            Some(b) => {
                let q = &mut queues[b as usize];
                if q.is_empty() {
                    newly_waited.push(b);
                }
                q.push(i);
            }
        }
    }
    work.clear();
    finished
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
