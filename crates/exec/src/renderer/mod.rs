//! The long-lived renderer: one store, opened once, rendering frame after frame from one brick
//! cache, with the session's thread pool and reader pool.
//!
//! # Semantics
//!
//! * **Lifetime.** A [`Renderer`] owns its store, a rayon pool of render threads, a pool of
//!   reader threads and a brick cache; dropping it joins the threads. Nothing is global: two
//!   renderers share nothing.
//! * **Frames.** [`Renderer::render`] renders one [`FrameRequest`]: any camera, transfer
//!   function, compositing, shading, size, level and execution mode. The image is bit-identical
//!   to a one-shot [`crate::render`] of the same request, whatever earlier frames were (the
//!   cache only decides which bricks must be read).
//! * **The cache.** Bricks stay between frames while they fit the session's budget
//!   ([`SessionOptions::memory`]), least recently used out first. Within a frame the usual
//!   release rules decide when a brick is no longer needed (FIFO behind a front-to-back front,
//!   occlusion), but such a brick is kept for later frames, and it is the first to go when the
//!   frame needs room. The conventional mode holds every brick of the frame at once, whatever
//!   the budget; the cache is trimmed to the budget after it.
//! * **Threads.** `Renderer` is `Send + Sync`: any thread may submit frames. Frames are
//!   serialised (one renders at a time, on the renderer's pools). With
//!   [`SessionOptions::supersede`] (the default) a newly submitted frame cancels the running
//!   one and every older frame still waiting: the newest request wins, the others return
//!   [`ExecError::Interrupted`].
//! * **Cancellation.** A [`CancelToken`] stops the frames rendering with it within
//!   milliseconds; a cancelled frame returns [`ExecError::Interrupted`], never a partial image.
//!   Its reads stay in the cache, and the next frame is exact.

mod cache;
pub(crate) mod pools;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use brickcast_render::{Image, SampleGrid};
use brickcast_store::{Storage, Store};

use crate::buffer_pool::BufferPool;
use crate::cancel::CancelToken;
use crate::error::ExecError;
use crate::frame::{FrameRequest, LevelChoice};
use crate::frame_context::{DataScratch, FrameContext, FrameOutcome};
use crate::mode::Mode;
use crate::session::SessionOptions;
use crate::stats::{PassStats, RenderStats};
use crate::{conventional, data_driven, program_driven};

use cache::BrickCache;

/// Progressive passes above the target level whose level holds at most this many bytes
/// are rendered conventionally (loaded whole).
const COARSE_PASS_BYTES: u64 = 64 << 20;

/// A renderer that stays open on one store (see the module documentation).
pub struct Renderer<S: Storage = Box<dyn Storage>> {
    store: Store<S>,
    session: SessionOptions,
    pool: rayon::ThreadPool,
    readers: rayon::ThreadPool,
    /// The brick cache; locked for the whole of a frame, which is what serialises frames.
    frames: Mutex<BrickCache>,
    /// Number of the newest frame submitted.
    latest: AtomicU64,
    /// The stop flag of the frame rendering now, for a newer frame to set.
    running: Mutex<Option<Arc<AtomicBool>>>,
    /// Per-ray buffers reused from frame to frame (only the frame holding `frames` uses them).
    scratch: Mutex<DataScratch>,
    /// Voxel buffers of evicted bricks, for the readers to decode into.
    buffers: Arc<BufferPool>,
    /// The part of the session's budget given to the source's chunk cache (an image read in
    /// place; 0 for a store file): the bricks get the rest.
    chunk_share: u64,
}

/// The chunk cache of an image read in place when the session has no memory budget (whose
/// bricks are then all kept too): 2 GiB, so that the decoded chunks of a 1–2 GiB level fit
/// whatever their shape (plane chunks, which every brick of a slab needs, thrash a smaller
/// cache under a view that crosses them).
pub const DEFAULT_CHUNK_CACHE: u64 = 2 << 30;

/// The part of a budget of `memory` bytes that an image read in place keeps as decoded chunks
/// (a quarter; [`DEFAULT_CHUNK_CACHE`] without a budget). Bricks get the rest.
pub fn chunk_share(memory: Option<u64>) -> u64 {
    match memory {
        Some(m) => m / 4,
        None => DEFAULT_CHUNK_CACHE,
    }
}

impl<S: Storage> std::fmt::Debug for Renderer<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("store", &self.store.path())
            .field("session", &self.session)
            .finish_non_exhaustive()
    }
}

impl<S: Storage> Renderer<S> {
    /// A renderer on `store` with `session`'s budget and threads. Fails if the budget is below
    /// the largest brick or the threads cannot be started.
    pub fn new(store: Store<S>, session: SessionOptions) -> Result<Renderer<S>, ExecError> {
        let chunk_share = match store.source() {
            Some(source) => {
                let share = chunk_share(session.memory);
                source.set_cache_budget(share);
                // Without a budget the bricks' is unlimited: nothing to take the share from.
                session.memory.map_or(0, |_| share)
            }
            None => 0,
        };
        // With a chunk share m/4 the bricks get m − m/4: the smallest m giving them b bytes.
        let total_for = |b: u64| {
            if chunk_share == 0 {
                b
            } else {
                let mut m = (b.saturating_mul(4) / 3).saturating_sub(2);
                while m - m / 4 < b {
                    m += 1;
                }
                m
            }
        };
        crate::overlapped::check_session_budget(
            &store,
            session.budget(),
            session.budget() - chunk_share,
            total_for,
        )?;
        let pool = pools::thread_pool(session.thread_count())?;
        let readers = pools::reader_pool(session.readers.max(1))?;
        // A few reads' worth per reader: enough to absorb one round of evictions.
        let buffers = Arc::new(BufferPool::new(8 * session.readers.max(1)));
        Ok(Renderer {
            store,
            session,
            pool,
            readers,
            frames: Mutex::new(BrickCache::default()),
            latest: AtomicU64::new(0),
            running: Mutex::new(None),
            scratch: Mutex::new(DataScratch::default()),
            buffers,
            chunk_share,
        })
    }

    /// The store (its level 0).
    pub fn store(&self) -> &Store<S> {
        &self.store
    }

    /// The session options.
    pub fn session(&self) -> &SessionOptions {
        &self.session
    }

    /// Number of frames submitted so far ([`Renderer::render`] and
    /// [`Renderer::render_progressive`] calls that have taken their place in line, whether they
    /// rendered, were superseded or are still waiting). A frame counts from the moment it can
    /// supersede older ones, so a caller can order submissions without timing them.
    pub fn frames_submitted(&self) -> u64 {
        self.latest.load(Ordering::SeqCst)
    }

    /// Bytes of bricks the cache holds between frames.
    pub fn cache_bytes(&self) -> u64 {
        self.lock_frames().bytes()
    }

    /// Renders one frame (see the module documentation for threads and cancellation).
    pub fn render(
        &self,
        frame: &FrameRequest,
        cancel: &CancelToken,
    ) -> Result<(Image, RenderStats), ExecError> {
        self.render_from(frame, cancel, Instant::now())
    }

    /// [`Renderer::render`] whose times count from `started` (e.g. when opening the store
    /// began, for a one-shot job).
    pub fn render_from(
        &self,
        frame: &FrameRequest,
        cancel: &CancelToken,
        started: Instant,
    ) -> Result<(Image, RenderStats), ExecError> {
        self.exclusive(cancel, |stop, cache| {
            self.frame(frame, stop, started, cache)
        })
    }

    /// Renders `frame` progressively: a pass at every level from the coarsest down to the
    /// frame's own (its fixed level, or the one [`LevelChoice::Auto`] picks), each a complete
    /// image of the same size handed to `on_pass` as soon as it is done (coarse levels have few,
    /// small bricks, so the first image comes fast on any volume). The last pass — the one
    /// returned — is bit-identical to [`Renderer::render`] of `frame`. Its stats carry
    /// `first_image_s` and `passes`. Cancelling stops between or inside passes.
    pub fn render_progressive(
        &self,
        frame: &FrameRequest,
        cancel: &CancelToken,
        mut on_pass: impl FnMut(u32, &Image, &RenderStats) + Send,
    ) -> Result<(Image, RenderStats), ExecError> {
        let started = Instant::now();
        self.exclusive(cancel, |stop, cache| {
            let target = self.resolve_level(frame)?;
            let coarsest = self.store.level_count() - 1;
            let mut passes = Vec::new();
            let mut first_image_s = None;
            let mut last = None;
            for level in (target..=coarsest).rev() {
                if stop.load(Ordering::Relaxed) {
                    return Err(ExecError::Interrupted);
                }
                // Coarse levels are small: load them whole (no per-ray queues to set up, which
                // is what a pass of a one-brick level would spend its time on); the image is
                // the same in every mode.
                let small = self.store.levels()[level as usize].bytes
                    <= (self.brick_budget() / 4).min(COARSE_PASS_BYTES);
                let pass = FrameRequest {
                    level: LevelChoice::Fixed(level),
                    mode: if level > target && small {
                        Mode::Conventional
                    } else {
                        frame.mode
                    },
                    ..frame.clone()
                };
                let (image, stats) = self.frame(&pass, stop, started, cache)?;
                // The pass's own end (its total time counts from `started` too), so that
                // `first_image_s ≤ total_s` and the passes' times are those of their images.
                let s = stats.total_s;
                first_image_s.get_or_insert(s);
                passes.push(PassStats {
                    level,
                    s,
                    bytes_read: stats.bytes_read,
                });
                on_pass(level, &image, &stats);
                last = Some((image, stats));
            }
            let (image, mut stats) = last.expect("at least the target level is rendered");
            stats.first_image_s = first_image_s;
            stats.passes = passes;
            Ok((image, stats))
        })
    }

    /// Runs `work` as the one frame rendering now (see the module documentation): supersedes
    /// the running frame if the session says so, waits for it, links `cancel` to the frame's
    /// stop flag, and runs `work` on the render pool with the cache.
    fn exclusive<T: Send>(
        &self,
        cancel: &CancelToken,
        work: impl FnOnce(&AtomicBool, &mut BrickCache) -> Result<T, ExecError> + Send,
    ) -> Result<T, ExecError> {
        let me = self.latest.fetch_add(1, Ordering::SeqCst) + 1;
        let stop = Arc::new(AtomicBool::new(false));
        cancel.link(&stop);
        if self.session.supersede {
            if let Some(running) = self.lock_running().as_ref() {
                running.store(true, Ordering::SeqCst);
            }
        }
        let mut cache = self.lock_frames();
        if self.session.supersede && self.latest.load(Ordering::SeqCst) != me {
            // A newer frame is waiting: this one is superseded before it starts.
            return Err(ExecError::Interrupted);
        }
        *self.lock_running() = Some(stop.clone());
        let cache: &mut BrickCache = &mut cache;
        let result = self.pool.install(|| work(&stop, cache));
        *self.lock_running() = None;
        result
    }

    /// Renders `frame` at its level with the cache locked.
    fn frame(
        &self,
        frame: &FrameRequest,
        stop: &AtomicBool,
        started: Instant,
        cache: &mut BrickCache,
    ) -> Result<(Image, RenderStats), ExecError> {
        frame.check_store(&self.store)?;
        // The camera's own checks (image size, step, …) come first: they name the option.
        let h0 = self.store.header();
        frame.camera.view(h0.dims, h0.spacing)?;
        frame.check_image_memory_for(crate::image_channels(frame, self.store.channels()))?;
        let level = self.resolve_level(frame)?;
        let level_store;
        let store = if level == 0 {
            &self.store
        } else {
            level_store = self.store.level(level)?;
            &level_store
        };
        let info = store.level_info();
        let grid = SampleGrid {
            dims: info.dims,
            spacing: info.spacing,
            origin: info.offset,
            factor: sample_factor(&self.store.levels()[0], info),
        };
        let view = frame.camera.view_of(h0.dims, h0.spacing, &grid)?;
        let classifier = crate::channels::classifier(frame, store, grid.factor)?;
        let sizes: Vec<u64> = store.decoded_sizes();
        let budget = self.brick_budget();
        let fetched_before = store.source().map(|s| s.bytes_fetched());
        let taken = cache.take(level as usize, &sizes, budget);
        let frame_budget = budget.saturating_sub(taken.others);
        let ctx = FrameContext {
            store,
            frame,
            level,
            view,
            classifier,
            kernel: frame.kernel_options(),
            threads: self.pool.current_num_threads(),
            readers: self.session.readers.max(1),
            reader_pool: &self.readers,
            budget: frame_budget,
            memory: self.session.memory,
            started,
            cancel: stop,
            scratch: &self.scratch,
            pool: self.buffers.clone(),
        };
        let FrameOutcome { result, bricks } = match frame.mode {
            Mode::Conventional => conventional::render(&ctx, taken.bricks),
            Mode::Data => data_driven::render(&ctx, taken.bricks),
            Mode::Program => program_driven::render(&ctx, taken.bricks),
        };
        cache.give_back(level as usize, bricks);
        cache.trim(budget, &self.buffers);
        let (image, mut stats) = result?;
        stats.bytes_fetched = match (fetched_before, store.source()) {
            (Some(before), Some(s)) => s.bytes_fetched() - before,
            _ => stats.bytes_read,
        };
        stats.cache_hits = taken.hits;
        stats.cache_bytes = cache.bytes();
        Ok((image, stats))
    }

    /// The bricks' part of the session's budget: all of it for a store file, all but the
    /// chunk cache's share ([`chunk_share`]) for an image read in place.
    fn brick_budget(&self) -> u64 {
        self.session.budget() - self.chunk_share
    }

    /// The level `frame` asks for: the fixed one, which must exist, or for
    /// [`LevelChoice::Auto`] the finest level whose voxels are at least `bias` pixels on
    /// screen (`docs/rendering.md` § Levels).
    pub fn resolve_level(&self, frame: &FrameRequest) -> Result<u32, ExecError> {
        let count = self.store.level_count();
        match frame.level {
            LevelChoice::Fixed(l) if l < count => Ok(l),
            LevelChoice::Fixed(l) => Err(ExecError::Invalid(format!(
                "{}: level {l} does not exist (the store has {count} level{}: 0{})",
                self.store.path().display(),
                if count == 1 { "" } else { "s" },
                if count > 1 {
                    format!("..={}", count - 1)
                } else {
                    String::new()
                }
            ))),
            LevelChoice::Auto { bias } => {
                if !(bias.is_finite() && bias > 0.0) {
                    return Err(ExecError::Invalid(format!(
                        "level of detail bias {bias:.3e} must be positive"
                    )));
                }
                let h0 = self.store.header();
                let view = frame.camera.view(h0.dims, h0.spacing)?;
                let footprint = pixel_footprint(&view);
                let levels = self.store.levels();
                let fits = |l: &brickcast_store::LevelInfo| {
                    let s = l.spacing[0].min(l.spacing[1]).min(l.spacing[2]);
                    s >= bias * footprint * (1.0 - 1e-9)
                };
                Ok(levels
                    .iter()
                    .find(|l| fits(l))
                    .map_or(count - 1, |l| l.level))
            }
        }
    }

    fn lock_frames(&self) -> std::sync::MutexGuard<'_, BrickCache> {
        // A frame that panicked leaves the cache consistent (bricks are whole or absent).
        self.frames.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn lock_running(&self) -> std::sync::MutexGuard<'_, Option<Arc<AtomicBool>>> {
        self.running.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The world size of a pixel at the focus: the orthographic pixel, or for a perspective view
/// the tangent step times the eye's distance from the focus.
pub(crate) fn pixel_footprint(view: &brickcast_render::View) -> f64 {
    match view.eye {
        None => view.pixel,
        Some(e) => {
            let d: f64 = (0..3).map(|a| (view.centre[a] - e[a]).powi(2)).sum();
            view.pixel * d.sqrt()
        }
    }
}

/// How many of the camera's steps apart a level's samples are: its voxel spacing over level
/// 0's on the axis where the ratio is smallest, rounded, at least 1 — `2^l` for a store's
/// level `l`; for an image's own levels whatever its scales say (factors that are not 2, or
/// differ per axis; `docs/rendering.md` § Levels).
pub fn sample_factor(
    level0: &brickcast_store::LevelInfo,
    level: &brickcast_store::LevelInfo,
) -> u32 {
    let ratio = (0..3)
        .map(|a| level.spacing[a] / level0.spacing[a])
        .fold(f64::INFINITY, f64::min);
    if ratio.is_finite() && ratio >= 1.0 {
        ratio.round().min(u32::MAX as f64) as u32
    } else {
        1
    }
}
