//! The scheduler's side of brick memory: which bricks are resident, and when to release them.
//!
//! Owned by the scheduler thread alone (readers never touch it), so the kernel can read
//! resident bricks during a batch without locks; every insert and release happens between
//! batches, mirrored into the fetcher's shared state.
//!
//! In a long-lived renderer the resident set starts with the bricks of earlier frames
//! ([`Residency::seed`]) and keeps what it releases: a brick the frame no longer needs is
//! **retired** (still resident, counted idle in the fetcher) instead of dropped, retired bricks
//! are the first to be evicted when readers need room, and whatever is resident at the end of
//! the frame goes back to the renderer's cache ([`Residency::into_bricks`]).

use std::sync::Arc;

use brickcast_render::BrickSet;
use brickcast_store::Brick;

use crate::buffer_pool::BufferPool;
use crate::fetcher::{FetchHandle, FetchState};

/// Resident bricks and their bookkeeping.
pub(crate) struct Residency {
    bricks: Vec<Option<Arc<Brick>>>,
    /// Batch number of the last use (arrival or processing), for least-recently-used release.
    last_use: Vec<u64>,
    /// FIFO release: with a visibility order and the whole image as one ray group, a brick no
    /// ray can need again is released once every brick before it in the order has arrived.
    fifo: Option<Fifo>,
    /// Position of each brick in the prefetch order (victims under pressure: furthest first).
    order_pos: Vec<u32>,
    transparent: Vec<bool>,
    resident_count: usize,
    /// Retired bricks (resident; no ray of this frame needs them).
    retired: Vec<bool>,
    /// Where evicted bricks' voxel buffers go, for the readers to reuse.
    pool: Arc<BufferPool>,
}

struct Fifo {
    order: Vec<u64>,
    arrived: Vec<bool>,
    prefix: usize,
}

impl BrickSet for Residency {
    #[inline]
    fn brick(&self, index: u64) -> Option<&Brick> {
        self.bricks[index as usize].as_deref()
    }
    #[inline]
    fn transparent(&self, index: u64) -> bool {
        self.transparent[index as usize]
    }
}

impl Residency {
    /// `order`: the prefetch order; `fifo`: whether it is a visibility order for which FIFO
    /// release applies. Released bricks are retired (kept for later frames), not dropped.
    pub fn new(
        brick_count: usize,
        order: &[u64],
        fifo: bool,
        transparent: Vec<bool>,
        pool: Arc<BufferPool>,
    ) -> Residency {
        let mut order_pos = vec![0u32; brick_count];
        for (i, &b) in order.iter().enumerate() {
            order_pos[b as usize] = i as u32;
        }
        let fifo_order = fifo.then_some(order);
        Residency {
            order_pos,
            transparent,
            bricks: vec![None; brick_count],
            last_use: vec![0; brick_count],
            fifo: fifo_order.map(|o| Fifo {
                order: o.to_vec(),
                arrived: vec![false; brick_count],
                prefix: 0,
            }),
            resident_count: 0,
            retired: vec![false; brick_count],
            pool,
        }
    }

    /// Installs bricks carried over from earlier frames (the fetcher's state starts with them
    /// resident: `FetchConfig::resident`). They count as arrived at batch 0.
    pub fn seed(&mut self, bricks: impl IntoIterator<Item = Arc<Brick>>) {
        for b in bricks {
            self.insert(b, 0);
        }
    }

    /// The resident bricks, by index, for the renderer's cache.
    pub fn into_bricks(self) -> Vec<Option<Arc<Brick>>> {
        self.bricks
    }

    pub fn is_resident(&self, b: u64) -> bool {
        self.bricks[b as usize].is_some()
    }

    pub fn insert(&mut self, brick: Arc<Brick>, batch: u64) {
        let i = brick.index() as usize;
        self.last_use[i] = batch;
        if self.bricks[i].is_none() {
            self.resident_count += 1;
        }
        if let Some(f) = &mut self.fifo {
            f.arrived[i] = true;
        }
        self.bricks[i] = Some(brick);
    }

    /// Frees brick `b`'s memory (eviction).
    fn drop_brick(&mut self, h: &FetchHandle<'_>, st: &mut FetchState, b: u64) {
        if let Some(brick) = self.bricks[b as usize].take() {
            self.resident_count -= 1;
            let retired = std::mem::take(&mut self.retired[b as usize]);
            h.release(st, b, retired);
            self.pool.recycle(brick);
        }
    }

    /// Brick `b` is no longer needed by this frame: retired (kept for later frames; evicted
    /// only under pressure).
    fn let_go(&mut self, h: &FetchHandle<'_>, st: &mut FetchState, b: u64) {
        if self.bricks[b as usize].is_some() && !self.retired[b as usize] {
            self.retired[b as usize] = true;
            h.retire(st, b);
        }
    }

    /// Releases resident brick `b` (one no ray can need again). Returns whether it was resident.
    pub fn release_one(&mut self, h: &FetchHandle<'_>, st: &mut FetchState, b: u64) -> bool {
        let was = self.is_resident(b);
        self.let_go(h, st, b);
        was
    }

    /// FIFO release (after a batch whose waiting rays have all been advanced): releases every
    /// resident brick in the order's arrived prefix. Sound because rays visit bricks in
    /// increasing order position and wait on the first non-resident one, so no ray waits on or
    /// will enter a brick in a prefix that has fully arrived and been processed.
    pub fn release_fifo(&mut self, h: &FetchHandle<'_>, st: &mut FetchState) -> usize {
        let Some(mut f) = self.fifo.take() else {
            return 0;
        };
        let mut released = 0;
        // A brick the order skipped as unreachable (occlusion) will not arrive, and no ray will
        // enter it: it counts as processed.
        while f.prefix < f.order.len()
            && (f.arrived[f.order[f.prefix] as usize] || st.occluded(f.order[f.prefix]))
        {
            let b = f.order[f.prefix];
            if self.bricks[b as usize].is_some() {
                self.let_go(h, st, b);
                released += 1;
            }
            f.prefix += 1;
        }
        self.fifo = Some(f);
        released
    }

    /// Evicts resident bricks until at least `need` bytes are free, skipping those `keep`
    /// says are needed (and, with `retired_only`, every brick not retired). Retired bricks go
    /// first, least recently used first; then the others, furthest-in-the-order first (they
    /// are needed last, if at all), least recently used among equals. Returns the bytes
    /// released.
    pub fn release_for(
        &mut self,
        h: &FetchHandle<'_>,
        st: &mut FetchState,
        need: u64,
        retired_only: bool,
        keep: impl Fn(u64) -> bool,
    ) -> u64 {
        if need == 0 || self.resident_count == 0 {
            return 0;
        }
        #[allow(clippy::type_complexity)]
        let mut candidates: Vec<(bool, std::cmp::Reverse<u32>, u64, u64)> = self
            .bricks
            .iter()
            .enumerate()
            .filter(|(i, b)| b.is_some() && !keep(*i as u64) && (!retired_only || self.retired[*i]))
            .map(|(i, _)| {
                if self.retired[i] {
                    (false, std::cmp::Reverse(0), self.last_use[i], i as u64)
                } else {
                    (
                        true,
                        std::cmp::Reverse(self.order_pos[i]),
                        self.last_use[i],
                        i as u64,
                    )
                }
            })
            .collect();
        candidates.sort_unstable();
        let mut freed = 0;
        for (_, _, _, b) in candidates {
            if freed >= need {
                break;
            }
            freed += self.bricks[b as usize]
                .as_ref()
                .map_or(0, |x| x.data().bytes() as u64);
            self.drop_brick(h, st, b);
        }
        freed
    }
}
