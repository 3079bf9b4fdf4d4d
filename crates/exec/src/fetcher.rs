//! The prefetcher: a small pool of reader threads that read bricks from storage in a given
//! order (and on demand), within a memory budget, and hand decoded bricks to the scheduler.
//!
//! # Concurrency protocol
//!
//! Participants: one **scheduler** (the render loop of the data- or program-driven mode, on the
//! calling thread) and `R` **reader** threads. They share [`FetchState`] under one mutex with
//! one condition variable, and a channel carries [`Msg`]s from readers to the scheduler.
//!
//! Brick states (in `FetchState::status`): `Absent → InFlight → Resident → Absent …`.
//! - A reader moves a brick `Absent → InFlight` under the lock, reserving its bytes in `used`
//!   (only if `used + bytes ≤ budget`), reads and decodes it without the lock, then sends
//!   `Msg::Brick` and, under the lock, decrements `in_flight`.
//! - The scheduler marks a brick `Resident` when it takes the brick from the channel, and
//!   `Absent` when it releases it ([`FetchHandle::release`]), returning its bytes to `used`.
//! - Which brick a reader takes: the oldest **demand** request (bricks rays wait on that are
//!   `Absent`), else the next brick of the **order** not fetched before; a brick in the order
//!   that was already fetched (by demand) is skipped, so the order is read at most once and
//!   later needs are met by demand.
//! - **Occlusion** (`occlusion.rs`): the scheduler marks a brick `unreachable` (under the lock,
//!   between batches) once no live ray can reach it; marks only ever get added. A reader that
//!   comes to an unreachable brick of the order — checked under the lock at the moment it would
//!   take the brick, so also after waiting for budget — skips it (marks it `occluded`) instead
//!   of reading it, unless a ray has waited on it (`waited`, set by `request`). A request for a
//!   brick the order skipped puts it on the demand queue (a reach miss, counted; never expected).
//!   So a brick a ray waits on is always read, whatever the marks say.
//!
//! Who blocks, and on what:
//! - The scheduler blocks only in `recv` on the channel.
//! - A reader blocks on the condition variable when it has nothing to read, or when the brick
//!   it should read does not fit the budget. In the second case, if no read is undelivered
//!   (in flight, or sent but not yet taken by the scheduler — so no arrival can free memory by
//!   itself through FIFO release), it sends one `Msg::Pressure` per episode; the
//!   scheduler answers by releasing idle bricks (resident, no ray waiting) until the waiting
//!   read fits ([`FetchHandle::pressure`] says how much).
//! - Every change that can unblock a reader (release, demand, shutdown, a finished read) is
//!   followed by `notify_all`.
//!
//! Why it cannot deadlock: a reader waits for budget only while `used + want > budget`. If a
//! read is undelivered, its arrival wakes the scheduler. If none is, the reader has sent
//! `Pressure`, which wakes the scheduler; every resident brick is then idle (the scheduler
//! processes a brick's waiting rays as soon as it arrives, and after processing no ray waits on
//! a resident brick), so releasing idle bricks brings `used` down to zero if needed, and
//! `want ≤ budget` holds because the budget is at least the largest brick (checked up front).
//! The scheduler waits in `recv` only while some ray is unfinished; every unfinished ray waits
//! on a brick that is `InFlight`, or `Absent` and requested (demand or order; the order never
//! skips a brick a ray has waited on, and a request for one it skipped goes to demand), so
//! some reader has work and the wait ends. Skipping unreachable bricks only removes reads, and
//! a reader blocked on budget re-checks its candidate when woken, so it adds no wait. Readers exit when `shutdown` is set (after the render, on error,
//! or when cancelled) or when the scheduler's receiver is gone.
//!
//! Shutdown: the scheduler sets `shutdown` and notifies; readers finish their current read (at
//! most one brick each) and return; the readers are tasks of the renderer's reader pool run in
//! a scope (`rayon::ThreadPool::in_place_scope`), all finished before the render returns, so
//! no reader touches a frame's state after it. The receiver outlives the scope (the channel is
//! unbounded, so no reader ever blocks on sending): bricks delivered after the scheduler's last
//! batch are handed back to the frame, which keeps them, so that every brick read reaches the
//! renderer's cache.
//!
//! # Bricks carried across frames
//!
//! A long-lived renderer starts a frame with the bricks its cache holds (`FetchConfig::resident`):
//! they begin `Resident` and count in `used`, and are marked fetched, so that once evicted a
//! ray's request for one goes to the demand queue. Bricks the frame no longer needs (FIFO
//! release, occlusion) are then **retired** rather than dropped: they stay resident for later
//! frames and count in `idle`. Retired bricks are the first victims under pressure, and they
//! can be evicted at any time without slowing this frame, so a reader that finds the budget
//! full sends `Pressure` whenever `idle > 0`, not only when no read is undelivered; the
//! scheduler then evicts retired bricks only ([`FetchHandle::pressure`] says how much, and
//! whether only retired bricks may go). The deadlock argument above is unchanged: with no
//! read undelivered every resident brick is idle or retired, and all may be evicted.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use brickcast_store::{thread_cpu_time, Brick, ReadStages, Storage, Store, StoreError};

use crate::buffer_pool::BufferPool;
use crossbeam_channel::{Receiver, Sender};

/// What a reader tells the scheduler.
pub(crate) enum Msg {
    /// A decoded brick, and when its read finished.
    Brick(Arc<Brick>),
    /// A read failed: the render must stop.
    Error(StoreError),
    /// A reader cannot proceed until bricks are released.
    Pressure,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Status {
    Absent,
    InFlight,
    Resident,
}

/// The shared state (see the protocol above).
pub(crate) struct FetchState {
    pub status: Vec<Status>,
    /// Set by the scheduler once no live ray can reach a brick (occlusion).
    unreachable: Vec<bool>,
    /// Set when the order skipped a brick as unreachable (cleared if it is requested anyway).
    occluded: Vec<bool>,
    /// Set when a ray has waited on a brick the order has not reached: never skipped then.
    waited: Vec<bool>,
    /// Requests for bricks the order skipped as unreachable (the reach was wrong).
    pub occlusion_misses: u64,
    /// The readers' time per stage, summed over the bricks read.
    pub stages: ReadStages,
    /// Set once a brick has been read (by order or demand): the order skips it afterwards.
    fetched: Vec<bool>,
    /// Set while a brick is in the demand queue (so it is queued once).
    queued: Vec<bool>,
    order: Vec<u64>,
    cursor: usize,
    demand: VecDeque<u64>,
    pub used: u64,
    /// Bytes of retired bricks (resident, no longer needed by this frame; see above).
    pub idle: u64,
    pub peak: u64,
    budget: u64,
    in_flight: usize,
    /// Reads started whose brick the scheduler has not yet taken from the channel. Memory is
    /// released under pressure only when this is zero: a delivered-but-unseen brick may be the
    /// one that lets FIFO release free memory.
    undelivered: usize,
    /// Bytes the blocked reader needs (0: nobody blocked on budget).
    want: u64,
    pressure_sent: bool,
    /// The frame started with bricks carried over from earlier frames.
    carried: bool,
    shutdown: bool,
    // I/O accounting: busy while at least one read is in flight.
    busy_since: Option<Instant>,
    pub io_busy: Duration,
    pub bricks_read: u64,
    pub bytes_read: u64,
    pub rereads: u64,
    /// When the first read completed, and how long that read took.
    first_done: Option<Instant>,
    first_read: Duration,
}

/// Shared between the scheduler and the readers.
pub(crate) struct Shared {
    state: Mutex<FetchState>,
    cond: Condvar,
}

/// What the scheduler uses to talk to the readers.
pub(crate) struct FetchHandle<'a> {
    shared: &'a Shared,
    sizes: &'a [u64],
}

/// Settings of one prefetcher.
#[derive(Clone, Debug)]
pub(crate) struct FetchConfig {
    pub readers: usize,
    pub budget: u64,
    pub order: Vec<u64>,
    /// Bricks resident from the start (carried over from earlier frames).
    pub resident: Vec<u64>,
}

impl Shared {
    pub fn new(brick_count: usize, cfg: &FetchConfig, sizes: &[u64]) -> Shared {
        let shared = Shared {
            state: Mutex::new(FetchState {
                status: vec![Status::Absent; brick_count],
                unreachable: vec![false; brick_count],
                occluded: vec![false; brick_count],
                waited: vec![false; brick_count],
                occlusion_misses: 0,
                stages: ReadStages::default(),
                fetched: vec![false; brick_count],
                queued: vec![false; brick_count],
                order: cfg.order.clone(),
                cursor: 0,
                demand: VecDeque::new(),
                used: 0,
                idle: 0,
                peak: 0,
                budget: cfg.budget,
                in_flight: 0,
                undelivered: 0,
                want: 0,
                pressure_sent: false,
                carried: !cfg.resident.is_empty(),
                shutdown: false,
                busy_since: None,
                io_busy: Duration::ZERO,
                bricks_read: 0,
                bytes_read: 0,
                rereads: 0,
                first_done: None,
                first_read: Duration::ZERO,
            }),
            cond: Condvar::new(),
        };
        {
            let mut st = shared.lock();
            for &b in &cfg.resident {
                let i = b as usize;
                st.status[i] = Status::Resident;
                st.fetched[i] = true;
                st.used += sizes[i];
            }
            st.peak = st.used;
        }
        shared
    }

    fn lock(&self) -> MutexGuard<'_, FetchState> {
        // A reader that panicked cannot leave the state half-updated in a way that matters
        // more than the panic itself, which the scope re-raises; keep going to shut down.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl FetchState {
    /// The next brick a reader should read, without taking it.
    fn candidate(&mut self) -> Option<(u64, bool)> {
        while let Some(&b) = self.demand.front() {
            if self.status[b as usize] == Status::Absent {
                return Some((b, true));
            }
            self.demand.pop_front();
            self.queued[b as usize] = false;
        }
        while self.cursor < self.order.len() {
            let b = self.order[self.cursor] as usize;
            if !self.fetched[b] && self.status[b] == Status::Absent {
                if !self.unreachable[b] || self.waited[b] {
                    return Some((b as u64, false));
                }
                // No live ray can reach it: not read.
                self.occluded[b] = true;
            }
            self.cursor += 1;
        }
        None
    }

    /// Whether the readers have taken (or skipped) every brick of the order.
    pub fn order_done(&self) -> bool {
        self.cursor >= self.order.len()
    }

    /// Whether the order skipped brick `b` as unreachable (it will not arrive).
    pub fn occluded(&self, b: u64) -> bool {
        self.occluded[b as usize]
    }
}

impl<'a> FetchHandle<'a> {
    pub fn new(shared: &'a Shared, sizes: &'a [u64]) -> FetchHandle<'a> {
        FetchHandle { shared, sizes }
    }

    /// Locks the state for a batch of updates.
    pub fn lock(&self) -> MutexGuard<'a, FetchState> {
        self.shared.lock()
    }

    /// Wakes readers after the caller changed the state.
    pub fn notify(&self) {
        self.shared.cond.notify_all();
    }

    /// Marks an arrived brick resident.
    pub fn arrived(&self, st: &mut FetchState, brick: u64) {
        st.status[brick as usize] = Status::Resident;
        st.undelivered -= 1;
    }

    /// Asks for `brick` to be read again as soon as possible, if it was read and released
    /// before, or skipped as unreachable; bricks the order has not reached yet will come
    /// through the order (and are no longer skipped as unreachable).
    pub fn request(&self, st: &mut FetchState, brick: u64) {
        let i = brick as usize;
        let skipped = st.occluded[i];
        if skipped {
            st.occluded[i] = false;
            st.occlusion_misses += 1;
        } else if !st.fetched[i] {
            st.waited[i] = true;
            return;
        }
        if st.status[i] == Status::Absent && !st.queued[i] {
            st.queued[i] = true;
            st.demand.push_back(brick);
        }
    }

    /// Marks `brick` as one no live ray can reach: the order will not read it.
    pub fn unreachable(&self, st: &mut FetchState, brick: u64) {
        st.unreachable[brick as usize] = true;
    }

    /// Releases a resident brick's memory (`retired`: it was counted in `idle`).
    pub fn release(&self, st: &mut FetchState, brick: u64, retired: bool) {
        debug_assert_eq!(st.status[brick as usize], Status::Resident);
        st.status[brick as usize] = Status::Absent;
        st.used -= self.sizes[brick as usize];
        if retired {
            st.idle -= self.sizes[brick as usize];
        }
    }

    /// Counts a resident brick this frame no longer needs as retired (kept for later frames).
    pub fn retire(&self, st: &mut FetchState, brick: u64) {
        st.idle += self.sizes[brick as usize];
    }

    /// What must be released for a blocked reader to proceed: the bytes (0 when nothing must)
    /// and whether only retired bricks may go. Non-zero when a reader is blocked on the budget
    /// and either no read is undelivered (an arrival would otherwise free memory by itself,
    /// through FIFO release, without evicting read-ahead bricks) or retired bricks can make
    /// room (they may always go).
    pub fn pressure(&self, st: &FetchState) -> (u64, bool) {
        if st.want == 0 || (st.undelivered > 0 && st.idle == 0) {
            return (0, false);
        }
        let need = (st.used + st.want).saturating_sub(st.budget);
        if st.undelivered > 0 {
            // Only retired bricks may go: make room for a few reads at once, so that readers
            // do not stop at every brick.
            (need.max(8 * st.want).min(st.idle), true)
        } else if st.carried {
            // The budget is full of bricks carried over from earlier frames, none retired yet
            // (the start of a frame): room for one read at a time would serialise the readers
            // with the scheduler, one brick per round trip. Make room for a few reads.
            (need.max(8 * st.want), false)
        } else {
            (need, false)
        }
    }

    /// Stops the readers.
    pub fn shutdown(&self) {
        self.lock().shutdown = true;
        self.notify();
    }
}

/// Runs `scheduler` with `cfg.readers` readers feeding it, each a task on `pool` (which has
/// at least that many threads). The scheduler receives messages on the receiver and talks
/// back through the handle; when it returns, the readers are shut down and have all returned
/// before this does. Bricks still in the channel then are returned, with the readers' summary.
pub(crate) fn with_readers<S: Storage, T>(
    store: &Store<S>,
    cfg: &FetchConfig,
    cancel: &AtomicBool,
    pool: &rayon::ThreadPool,
    buffers: &BufferPool,
    scheduler: impl FnOnce(&FetchHandle<'_>, &Receiver<Msg>) -> T,
) -> (T, FetchSummary, Vec<Arc<Brick>>) {
    let n = store.grid().brick_count() as usize;
    // Memory is counted in decoded bytes (a compressed brick is larger in memory than on disk).
    let sizes: Vec<u64> = store.decoded_sizes();
    let shared = Shared::new(n, cfg, &sizes);
    let (tx, rx) = crossbeam_channel::unbounded::<Msg>();
    let readers = cfg.readers.clamp(1, pool.current_num_threads().max(1));
    let result = pool.in_place_scope(|scope| {
        for _ in 0..readers {
            let tx = tx.clone();
            let shared = &shared;
            let sizes = &sizes;
            scope.spawn(move |_| reader(store, shared, sizes, buffers, tx, cancel));
        }
        drop(tx);
        let handle = FetchHandle::new(&shared, &sizes);
        let out = scheduler(&handle, &rx);
        handle.shutdown();
        out
    });
    // Bricks delivered after the scheduler's last batch (read ahead in the order while the
    // last rays finished): whole and verified, so the caller may keep them.
    let leftovers: Vec<Arc<Brick>> = rx
        .try_iter()
        .filter_map(|m| match m {
            Msg::Brick(b) => Some(b),
            _ => None,
        })
        .collect();
    drop(rx);
    let st = shared.lock();
    let summary = FetchSummary {
        first_done: st.first_done,
        first_read: st.first_read,
        io_busy: st.io_busy,
        bricks_read: st.bricks_read,
        bytes_read: st.bytes_read,
        rereads: st.rereads,
        peak_bytes: st.peak,
        bricks_occluded: st.occluded.iter().filter(|&&o| o).count() as u64,
        occlusion_misses: st.occlusion_misses,
        stages: st.stages,
    };
    (result, summary, leftovers)
}

/// What the readers did.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct FetchSummary {
    pub first_done: Option<Instant>,
    pub first_read: Duration,
    pub io_busy: Duration,
    pub bricks_read: u64,
    pub bytes_read: u64,
    pub rereads: u64,
    pub peak_bytes: u64,
    /// Bricks of the order never read because no live ray could reach them.
    pub bricks_occluded: u64,
    pub occlusion_misses: u64,
    /// The readers' time per stage.
    pub stages: ReadStages,
}

/// A reader task: [`read_bricks`], its CPU time added to the stats' stages.
fn reader<S: Storage>(
    store: &Store<S>,
    shared: &Shared,
    sizes: &[u64],
    buffers: &BufferPool,
    tx: Sender<Msg>,
    cancel: &AtomicBool,
) {
    let cpu = thread_cpu_time();
    read_bricks(store, shared, sizes, buffers, tx, cancel);
    let used = thread_cpu_time().saturating_sub(cpu);
    shared.lock().stages.cpu += used;
}

fn read_bricks<S: Storage>(
    store: &Store<S>,
    shared: &Shared,
    sizes: &[u64],
    buffers: &BufferPool,
    tx: Sender<Msg>,
    cancel: &AtomicBool,
) {
    let mut buf: Vec<u8> = Vec::new();
    loop {
        // Take a brick under the lock.
        let brick = {
            let mut st = shared.lock();
            loop {
                if st.shutdown || cancel.load(Ordering::Relaxed) {
                    return;
                }
                match st.candidate() {
                    None => {
                        st = shared.cond.wait(st).unwrap_or_else(|p| p.into_inner());
                    }
                    Some((b, from_demand)) => {
                        let size = sizes[b as usize];
                        if st.used + size <= st.budget {
                            if from_demand {
                                st.demand.pop_front();
                                st.queued[b as usize] = false;
                            } else {
                                st.cursor += 1;
                            }
                            if st.fetched[b as usize] {
                                st.rereads += 1;
                            }
                            st.fetched[b as usize] = true;
                            st.status[b as usize] = Status::InFlight;
                            st.used += size;
                            st.peak = st.peak.max(st.used);
                            if st.want != 0 {
                                st.want = 0;
                                st.pressure_sent = false;
                            }
                            if st.in_flight == 0 {
                                st.busy_since = Some(Instant::now());
                            }
                            st.in_flight += 1;
                            st.undelivered += 1;
                            break b;
                        }
                        st.want = size;
                        if (st.undelivered == 0 || st.idle > 0) && !st.pressure_sent {
                            st.pressure_sent = true;
                            if tx.send(Msg::Pressure).is_err() {
                                return;
                            }
                        }
                        st = shared
                            .cond
                            .wait_timeout(st, Duration::from_millis(50))
                            .unwrap_or_else(|p| p.into_inner())
                            .0;
                        // Re-send pressure after a timeout if still stuck (belt and braces).
                        st.pressure_sent = false;
                    }
                }
            }
        };
        // Read and decode without the lock.
        let t = Instant::now();
        let mut stages = ReadStages::default();
        let result = store.read_brick_staged(brick, &mut buf, buffers.take(), &mut stages);
        let ok = result.is_ok();
        {
            let mut st = shared.lock();
            st.stages.add(&stages);
            if ok && st.first_done.is_none() {
                st.first_done = Some(Instant::now());
                st.first_read = t.elapsed();
            }
            st.in_flight -= 1;
            if st.in_flight == 0 {
                if let Some(t) = st.busy_since.take() {
                    st.io_busy += t.elapsed();
                }
            }
            if ok {
                st.bricks_read += 1;
                st.bytes_read += store.entry(brick).length;
            }
        }
        shared.cond.notify_all();
        let msg = match result {
            Ok(b) => Msg::Brick(Arc::new(b)),
            Err(e) => {
                shared.lock().shutdown = true;
                shared.cond.notify_all();
                let _ = tx.send(Msg::Error(e));
                return;
            }
        };
        if tx.send(msg).is_err() {
            return;
        }
    }
}
