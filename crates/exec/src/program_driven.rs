//! The program-driven mode (paper §3.2), for comparison: the renderer repeatedly sweeps all its
//! rays, advancing those whose next brick is resident; when a whole sweep makes no progress it
//! waits for the next brick. Same kernel, same images; only the control flow differs.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use brickcast_render::{
    advance_all, owner_index, BrickSet, Image, Leaping, Ray, RayState, Scratch, Tracked,
};
use brickcast_store::{Brick, Storage};
use crossbeam_channel::Receiver;
use rayon::prelude::*;

use crate::data_driven::seeded_indices;
use crate::error::ExecError;
use crate::fetcher::{FetchHandle, Msg};
use crate::frame_context::{FrameContext, FrameOutcome};
use crate::mode::Mode;
use crate::occlusion::Occlusion;
use crate::overlapped::{finish_pixel, take_arrivals, Plan, SchedulerTimes};
use crate::residency::Residency;

/// Renders the frame program-driven, starting with the carried-over bricks `seed`.
pub(crate) fn render<S: Storage>(
    ctx: &FrameContext<'_, S>,
    seed: Vec<Option<Arc<Brick>>>,
) -> FrameOutcome {
    let plan = match Plan::new(ctx, seeded_indices(&seed)) {
        Ok(p) => p,
        Err(e) => {
            return FrameOutcome {
                result: Err(e),
                bricks: seed,
            }
        }
    };
    plan.run(Mode::Program, seed, |h, rx, res, image, times| {
        schedule(&plan, h, rx, res, image, times, ctx.cancel)
    })
}

/// One ray and where it stands.
struct Slot {
    pixel: u32,
    ray: Ray,
    st: RayState,
    /// The brick it needs next; `None` once finished.
    next: Option<u64>,
    done: bool,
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
    let grid = plan.store.grid();
    let classifier = plan.classifier;
    let mut batch = 0u64;
    let mut occ = Occlusion::new(plan);
    for group in &plan.groups {
        let mut slots: Vec<Slot> = group
            .par_iter()
            .map(|&pixel| {
                let ray = plan.ray(pixel);
                let st = RayState::new(&ray);
                let next = (!st.finished(&ray)).then(|| {
                    let p = ray.fixed(st.k);
                    owner_index(grid, [p[0] >> 8, p[1] >> 8, p[2] >> 8])
                });
                Slot {
                    pixel,
                    ray,
                    st,
                    next,
                    done: false,
                }
            })
            .collect();
        if cancel.load(Ordering::Relaxed) {
            return Err(ExecError::Interrupted);
        }
        times.rays += slots.len() as u64;
        let mut remaining = slots.len();
        loop {
            // Sweep: advance every ray whose next brick is resident.
            let t = Instant::now();
            times.batches += 1;
            let res_now: &Residency = res;
            // One task per chunk: see `data_driven.rs`'s `chunk_len`.
            slots.par_chunks_mut(256).with_max_len(1).for_each(|chunk| {
                // A cancelled frame stops within a chunk: the rays left stay unfinished.
                if cancel.load(Ordering::Relaxed) {
                    return;
                }
                // A ray's first brick may be transparent (never read): advancing skips it.
                let ready = |s: &Slot| {
                    s.next
                        .is_some_and(|b| res_now.is_resident(b) || res_now.transparent(b))
                };
                let mut items: Vec<Tracked> = chunk
                    .iter()
                    .filter(|s| ready(s))
                    .map(|s| Tracked::resume(s.ray, s.st))
                    .collect();
                advance_all(
                    &mut items,
                    grid,
                    &Leaping::with_runs(res_now, &plan.runs),
                    classifier,
                    &plan.kernel,
                    &mut Scratch::default(),
                );
                for (s, t) in chunk.iter_mut().filter(|s| ready(s)).zip(&items) {
                    s.st = t.st;
                    s.next = t.next;
                }
            });
            for s in slots.iter_mut().filter(|s| s.next.is_none() && !s.done) {
                s.done = true;
                remaining -= 1;
                times.samples += s.st.samples as u64;
                finish_pixel(image, s.pixel, &s.st, classifier);
                occ.finished(&s.ray, &s.st);
            }
            times.render_busy += t.elapsed();
            occ.update(plan, h);
            if remaining == 0 {
                break;
            }
            if cancel.load(Ordering::Relaxed) {
                return Err(ExecError::Interrupted);
            }
            let waiting: Vec<u64> = slots.iter().filter_map(|s| s.next).collect();
            sync(h, res, &waiting, &mut occ);
            // A sweep advances every ray as far as resident bricks allow, so another sweep can
            // only progress once a brick arrives: take arrivals, waiting if there are none.
            batch += 1;
            take_arrivals(rx, h, res, batch, times, cancel)?;
        }
    }
    times.reach = occ.time;
    Ok(())
}

/// Occlusion marks and releases, FIFO release, demand requests for every brick a ray waits on, and — only if a reader is
/// still stuck after that — release of resident bricks no ray waits on.
fn sync(h: &FetchHandle<'_>, res: &mut Residency, waiting: &[u64], occ: &mut Occlusion) {
    {
        let mut st = h.lock();
        // Bricks no live ray can reach: no ray waits on them, so releasing them is safe.
        occ.sync(h, &mut st, res);
        // After a sweep every ray waits on a brick that is not resident (a sweep advances rays
        // through every resident brick), which is what makes FIFO release sound here.
        if waiting.iter().all(|&b| !res.is_resident(b)) {
            res.release_fifo(h, &mut st);
        }
        for &b in waiting {
            if !res.is_resident(b) {
                h.request(&mut st, b);
            }
        }
        let (need, retired_only) = h.pressure(&st);
        if need > 0 {
            let mut needed = vec![false; st.status.len()];
            for &b in waiting {
                needed[b as usize] = true;
            }
            res.release_for(h, &mut st, need, retired_only, |b| needed[b as usize]);
        }
    }
    h.notify();
}
