//! What the data- and program-driven modes share: setup (view, classifier, prefetch order, budget,
//! ray groups), the reader pool, and the stats of an overlapped render.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use brickcast_render::{
    projected_tiles, store_pixel, Classifier, Image, KernelOptions, Ray, RayState, TransparentRuns,
    View,
};
use brickcast_store::{Brick, Storage, Store};

use crate::byte_size::human_bytes;
use crate::error::ExecError;
use crate::fetcher::{with_readers, FetchConfig, FetchHandle, Msg};
use crate::frame_context::{FrameContext, FrameOutcome};
use crate::mode::Mode;
use crate::order::{prefetch_order, PrefetchOrder};
use crate::residency::Residency;
use crate::stats::RenderStats;
use crossbeam_channel::Receiver;

/// Everything a scheduler needs, fixed before the first read.
pub(crate) struct Plan<'a, S: Storage> {
    pub ctx: &'a FrameContext<'a, S>,
    pub store: &'a Store<S>,
    pub view: &'a View,
    pub classifier: &'a Classifier,
    pub kernel: KernelOptions,
    /// Ray groups, each a list of pixel indices (`py·W + px`). In the data-driven mode only the
    /// pixels whose rays may take a sample ([`Plan::covers`]) are listed: the others show
    /// `RayState::UNTOUCHED` and get no ray state.
    pub groups: Vec<Vec<u32>>,
    pub fifo: bool,
    pub order: Vec<u64>,
    /// Bricks rays skip (and that are never read).
    pub transparent: Vec<bool>,
    /// The runs of `transparent` bricks rays cross in one step (reach tables, built on first
    /// use per octant, shared by every batch of the frame).
    pub runs: TransparentRuns,
    /// Per tile of the image ([`projected_tiles`]): whether some ray of it may meet a brick that
    /// is not transparent, or any brick when none is (`None`: every tile may). The rays of the
    /// others take no sample and are not set up.
    pub covered: Option<Vec<bool>>,
    /// Whether bricks no live ray can reach are skipped (`occlusion.rs`): asked for, and rays
    /// can terminate early (not MIP).
    pub occlusion: bool,
    pub cfg: FetchConfig,
    pub started: Instant,
}

/// Measurements a scheduler takes.
#[derive(Default)]
pub(crate) struct SchedulerTimes {
    pub render_busy: Duration,
    pub stall: Duration,
    pub samples: u64,
    pub rays: u64,
    /// Scheduling steps: batches of arrivals (data-driven) or sweeps (program-driven).
    pub batches: u64,
    /// Computing and updating reach counts (occlusion), not included in `render_busy`.
    pub reach: Duration,
    /// Putting arrived bricks into the resident set.
    pub insert: Duration,
}

/// The smallest memory budget that guarantees progress: the largest brick.
pub fn minimum_budget<S: Storage>(store: &Store<S>) -> u64 {
    store.decoded_sizes().into_iter().max().unwrap_or(0)
}

/// Refuses a budget below [`minimum_budget`] (a frame could not make progress).
pub(crate) fn check_budget<S: Storage>(store: &Store<S>, budget: u64) -> Result<(), ExecError> {
    check_session_budget(store, budget, budget, |b| b)
}

/// Refuses a session budget `session` whose bricks' part, `bricks`, is below
/// [`minimum_budget`]; `total_for` gives the session budget whose bricks' part is a given
/// number of bytes (for an image read in place the chunk cache takes a share), so that the
/// message names what to pass as `--memory`.
pub(crate) fn check_session_budget<S: Storage>(
    store: &Store<S>,
    session: u64,
    bricks: u64,
    total_for: impl Fn(u64) -> u64,
) -> Result<(), ExecError> {
    let min = minimum_budget(store);
    if bricks < min {
        let need = total_for(min);
        let share = if need == min {
            " (the largest brick)".to_string()
        } else {
            format!(" (the largest brick, {min} bytes, once the chunk cache has its quarter)")
        };
        return Err(ExecError::Invalid(format!(
            "{}: memory budget {} bytes is below the minimum of {} bytes{share}; \
             use --memory {} or more, or a smaller brick size",
            store.path().display(),
            session,
            need,
            human_bytes(need)
        )));
    }
    Ok(())
}

impl<'a, S: Storage> Plan<'a, S> {
    /// Plans the frame; `seeded` lists the bricks resident from the start (carried over).
    pub fn new(ctx: &'a FrameContext<'a, S>, seeded: Vec<u64>) -> Result<Plan<'a, S>, ExecError> {
        let store = ctx.store;
        let opts = ctx.frame;
        let view = &ctx.view;
        check_budget(store, ctx.budget)?;
        if opts.group == 0 {
            return Err(ExecError::Invalid(
                "ray groups: --group must be at least 1".into(),
            ));
        }
        let transparent = opts.skipped_bricks(store, &ctx.classifier, view);
        // Transparent bricks are never read: rays move past them.
        let order: Vec<u64> = prefetch_order(opts.prefetch, store.grid(), view)
            .into_iter()
            .filter(|&b| !transparent[b as usize])
            .collect();
        let covered = projected_tiles(view, store.grid(), |i| {
            ctx.classifier.untouched_if_transparent() && transparent[i as usize]
        });
        let groups = if opts.mode == Mode::Data {
            // The data-driven mode gives a slot only to the rays that may take a sample.
            let tiles_x = view.width.div_ceil(brickcast_render::TILE);
            ray_groups_where(view.width, view.height, opts.group, |x, y| {
                covered.as_ref().is_none_or(|c| {
                    const T: u32 = brickcast_render::TILE;
                    c[((y / T) * tiles_x + x / T) as usize]
                })
            })
        } else {
            ray_groups(view.width, view.height, opts.group)
        };
        let fifo = opts.prefetch == PrefetchOrder::FrontToBack && groups.len() == 1;
        Ok(Plan {
            ctx,
            store,
            view,
            classifier: &ctx.classifier,
            kernel: ctx.kernel,
            groups,
            fifo,
            cfg: FetchConfig {
                readers: ctx.readers.max(1),
                budget: ctx.budget,
                order: order.clone(),
                resident: seeded,
            },
            order,
            runs: TransparentRuns::new(store.grid(), transparent.clone()),
            covered,
            transparent,
            // Only emission–absorption rays terminate early.
            occlusion: opts.skip_occluded && opts.compositing.terminates_early(),
            started: ctx.started,
        })
    }

    /// The frame's resident set, starting with the carried-over bricks `seed`.
    pub fn residency(&self, seed: Vec<Option<Arc<Brick>>>) -> Residency {
        let n = self.store.grid().brick_count() as usize;
        let mut res = Residency::new(
            n,
            &self.order,
            self.fifo,
            self.transparent.clone(),
            self.ctx.pool.clone(),
        );
        res.seed(seed.into_iter().flatten());
        res
    }

    /// The ray of pixel `p`.
    pub fn ray(&self, p: u32) -> Ray {
        self.view.ray(p % self.view.width, p / self.view.width)
    }

    /// Whether pixel `p`'s ray may meet a brick that is not transparent ([`Plan::covered`]).
    #[inline]
    pub fn covers(&self, p: u32) -> bool {
        const T: u32 = brickcast_render::TILE;
        self.covered.as_ref().is_none_or(|c| {
            let (x, y) = (p % self.view.width, p / self.view.width);
            c[((y / T) * self.view.width.div_ceil(T) + x / T) as usize]
        })
    }

    /// Runs a scheduler with the reader pool over the resident set seeded with `seed`, and
    /// assembles the stats.
    pub fn run(
        &self,
        mode: Mode,
        seed: Vec<Option<Arc<Brick>>>,
        scheduler: impl FnOnce(
            &FetchHandle<'_>,
            &Receiver<Msg>,
            &mut Residency,
            &mut Image,
            &mut SchedulerTimes,
        ) -> Result<(), ExecError>,
    ) -> FrameOutcome {
        let mut res = self.residency(seed);
        let result = self.run_with(mode, &mut res, scheduler);
        FrameOutcome {
            result,
            bricks: res.into_bricks(),
        }
    }

    fn run_with(
        &self,
        mode: Mode,
        res: &mut Residency,
        scheduler: impl FnOnce(
            &FetchHandle<'_>,
            &Receiver<Msg>,
            &mut Residency,
            &mut Image,
            &mut SchedulerTimes,
        ) -> Result<(), ExecError>,
    ) -> Result<(Image, RenderStats), ExecError> {
        let mut image = Image::try_new(
            self.view.width,
            self.view.height,
            self.classifier.channels(),
        )?;
        let mut times = SchedulerTimes::default();
        let cancel = self.ctx.cancel;
        let (result, fetch, leftovers) = with_readers(
            self.store,
            &self.cfg,
            cancel,
            self.ctx.reader_pool,
            &self.ctx.pool,
            |h, rx| scheduler(h, rx, res, &mut image, &mut times),
        );
        // Bricks read but delivered after the last batch join the resident set (and so the
        // renderer's cache, which trims to its budget): a brick read is never thrown away.
        for b in leftovers {
            if !res.is_resident(b.index()) {
                res.insert(b, times.batches + 1);
            }
        }
        result?;
        let total = self.started.elapsed().as_secs_f64();
        let first = fetch
            .first_done
            .map_or(0.0, |t| t.duration_since(self.started).as_secs_f64());
        let first_read = fetch.first_read.as_secs_f64();
        let render_busy = times.render_busy.as_secs_f64();
        let io_busy = fetch.io_busy.as_secs_f64();
        let opts = self.ctx.frame;
        Ok((
            image,
            RenderStats {
                mode: mode.name().into(),
                kernel: self
                    .kernel
                    .kernel(self.classifier, self.store.header().voxel_type)
                    .name()
                    .into(),
                threads: self.ctx.threads,
                width: self.view.width,
                height: self.view.height,
                total_s: total,
                load_s: io_busy,
                render_s: render_busy,
                rays: times.rays,
                samples: times.samples,
                samples_per_s: times.samples as f64 / render_busy.max(1e-9),
                bricks: self.store.grid().brick_count(),
                bricks_read: fetch.bricks_read,
                bytes_read: fetch.bytes_read,
                peak_brick_bytes: fetch.peak_bytes,
                first_brick_s: first,
                io_busy_s: io_busy,
                render_busy_s: render_busy,
                stall_s: times.stall.as_secs_f64(),
                first_read_s: first_read,
                bound_s: first_read + render_busy.max(io_busy - first_read),
                bricks_reread: fetch.rereads,
                bricks_skipped: self.transparent.iter().filter(|&&t| t).count() as u64,
                bricks_occluded: fetch.bricks_occluded,
                occlusion_misses: fetch.occlusion_misses,
                reach_s: times.reach.as_secs_f64(),
                io_read_s: fetch.stages.read.as_secs_f64(),
                io_verify_s: fetch.stages.verify.as_secs_f64(),
                io_decode_s: fetch.stages.decode.as_secs_f64(),
                io_insert_s: times.insert.as_secs_f64(),
                io_cpu_s: fetch.stages.cpu.as_secs_f64(),
                batches: times.batches,
                prefetch: opts.prefetch.name().into(),
                group: opts.group,
                memory_budget: self.ctx.memory.unwrap_or(0),
                level: self.ctx.level,
                ..RenderStats::default()
            },
        ))
    }
}

/// Splits a `w × h` image into `n × n` groups of pixels (near-equal rectangles, row-major).
/// Within a group, pixels are listed tile by tile ([`brickcast_render::TILE`]² tiles, each
/// row-major), so that rays next to each other in a queue are close on the image and share
/// bricks and cache lines.
pub fn ray_groups(w: u32, h: u32, n: u32) -> Vec<Vec<u32>> {
    ray_groups_where(w, h, n, |_, _| true)
}

/// [`ray_groups`] with only the pixels `(x, y)` for which `keep` holds, in the same order.
pub fn ray_groups_where(w: u32, h: u32, n: u32, keep: impl Fn(u32, u32) -> bool) -> Vec<Vec<u32>> {
    const T: u32 = brickcast_render::TILE;
    let n = n.max(1);
    let (gx, gy) = (n.min(w), n.min(h));
    let mut groups = Vec::with_capacity((gx * gy) as usize);
    for j in 0..gy {
        let (y0, y1) = (j * h / gy, (j + 1) * h / gy);
        for i in 0..gx {
            let (x0, x1) = (i * w / gx, (i + 1) * w / gx);
            let mut g = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
            for ty in (y0..y1).step_by(T as usize) {
                for tx in (x0..x1).step_by(T as usize) {
                    for y in ty..(ty + T).min(y1) {
                        for x in tx..(tx + T).min(x1) {
                            if keep(x, y) {
                                g.push(y * w + x);
                            }
                        }
                    }
                }
            }
            groups.push(g);
        }
    }
    groups
}

/// Writes a finished ray's pixel into the image.
pub(crate) fn finish_pixel(image: &mut Image, pixel: u32, st: &RayState, c: &Classifier) {
    let ch = image.channels;
    let o = pixel as usize * ch;
    store_pixel(&mut image.data[o..o + ch], st, c);
}

/// The error for a reader pool that went away: interrupted if cancelled, else a bug.
pub(crate) fn stopped(cancel: &AtomicBool) -> ExecError {
    if cancel.load(std::sync::atomic::Ordering::Relaxed) {
        ExecError::Interrupted
    } else {
        ExecError::ReadersStopped
    }
}

/// Waits for the next message, then takes every message already queued: inserts arrived bricks
/// into `res` (noting them arrived in the shared state) and returns their indices. Pressure
/// messages need no action here: the scheduler's next `sync` reads the shared state. The time
/// spent waiting is added to `times.stall`.
pub(crate) fn take_arrivals(
    rx: &Receiver<Msg>,
    h: &FetchHandle<'_>,
    res: &mut Residency,
    batch: u64,
    times: &mut SchedulerTimes,
    cancel: &AtomicBool,
) -> Result<Vec<u64>, ExecError> {
    let t = Instant::now();
    // Wait in short slices so that a cancel is seen within milliseconds even when no reader
    // has anything to deliver.
    let first = loop {
        match rx.recv_timeout(std::time::Duration::from_millis(2)) {
            Ok(m) => break m,
            Err(crossbeam_channel::RecvTimeoutError::Timeout) => {
                if cancel.load(std::sync::atomic::Ordering::Relaxed) {
                    times.stall += t.elapsed();
                    return Err(ExecError::Interrupted);
                }
            }
            Err(crossbeam_channel::RecvTimeoutError::Disconnected) => return Err(stopped(cancel)),
        }
    };
    times.stall += t.elapsed();
    let t = Instant::now();
    let mut arrived = Vec::new();
    for msg in std::iter::once(first).chain(rx.try_iter()) {
        match msg {
            Msg::Brick(b) => {
                arrived.push(b.index());
                res.insert(b, batch);
            }
            Msg::Error(e) => return Err(e.into()),
            Msg::Pressure => {}
        }
    }
    let mut st = h.lock();
    for &b in &arrived {
        h.arrived(&mut st, b);
    }
    times.insert += t.elapsed();
    Ok(arrived)
}
