//! Decoded chunks shared by the renderer's reader threads: least recently used first out,
//! under a budget of decoded bytes, each chunk decoded once however many threads ask for it.
//!
//! An entry is **loading** (its slot empty: one thread, the loader, is decoding it) or
//! **ready** (its slot filled, its bytes counted and its place in the LRU order known). The
//! map and the order are behind one mutex, held only to look up, insert, touch, count and
//! evict — never while a chunk is fetched or decoded, nor while a thread waits:
//!
//! * a thread that finds no entry inserts a loading one and becomes its loader: it unlocks,
//!   loads, fills the slot (value or error), then locks again to count the bytes, place the
//!   entry in the order and evict the least recently used ready entries until the bytes are
//!   within the budget (the new entry too, when it alone exceeds it) — or, after an error, to
//!   remove the entry so that a later request tries again;
//! * a thread that finds a loading entry clones its slot, unlocks and waits on the slot;
//! * a thread that finds a ready entry touches it and takes its value.
//!
//! No deadlock: the lock is never held while waiting, and a loader never waits (loading a
//! chunk needs no other chunk), so every wait ends when one running loader fills its slot. A
//! loader that unwinds fills its slot with an error on the way out (the [`Filling`] guard),
//! so waiters never wait on a slot nobody will fill. Values are `Arc`s: an entry evicted while
//! a reader still copies from it stays alive until that reader drops it, so memory can exceed
//! the budget by what readers hold and what loaders are decoding.

use std::collections::{BTreeMap, HashMap};
use std::hash::Hash;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

use brickcast_store::BrickBox;

type Slot<V> = Arc<OnceLock<Result<Arc<V>, String>>>;

struct Entry<V> {
    slot: Slot<V>,
    /// Decoded bytes counted against the budget (0 while loading).
    bytes: u64,
    /// Place in the LRU order; `None` while loading.
    tick: Option<u64>,
}

struct Inner<K, V> {
    map: HashMap<K, Entry<V>>,
    /// Ready entries by last use, oldest first.
    order: BTreeMap<u64, K>,
    next_tick: u64,
    bytes: u64,
}

/// An LRU cache of decoded chunks shared between threads (see the module).
pub(crate) struct ChunkCache<K, V> {
    inner: Mutex<Inner<K, V>>,
    budget: AtomicU64,
}

/// A loader's promise: if it unwinds before it is done, its slot is filled with an error
/// (for the threads waiting on it) and its entry removed (so that a later request loads again).
struct Filling<'a, K: Hash + Eq + Clone, V> {
    cache: &'a ChunkCache<K, V>,
    key: &'a K,
    slot: &'a Slot<V>,
    done: bool,
}

impl<K: Hash + Eq + Clone, V> Drop for Filling<'_, K, V> {
    fn drop(&mut self) {
        if !self.done {
            let _ = self
                .slot
                .set(Err("the chunk's decoder failed (it panicked)".into()));
            self.cache.lock().map.remove(self.key);
        }
    }
}

impl<K: Hash + Eq + Clone, V> ChunkCache<K, V> {
    /// An empty cache keeping at most `budget` decoded bytes.
    pub(crate) fn new(budget: u64) -> Self {
        ChunkCache {
            inner: Mutex::new(Inner {
                map: HashMap::new(),
                order: BTreeMap::new(),
                next_tick: 0,
                bytes: 0,
            }),
            budget: AtomicU64::new(budget),
        }
    }

    fn lock(&self) -> MutexGuard<'_, Inner<K, V>> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Sets the budget and evicts down to it.
    pub(crate) fn set_budget(&self, bytes: u64) {
        self.budget.store(bytes, Ordering::Relaxed);
        let mut inner = self.lock();
        Self::trim(&mut inner, bytes);
    }

    /// Decoded bytes kept now.
    pub(crate) fn bytes(&self) -> u64 {
        self.lock().bytes
    }

    /// Chunks kept now (ready ones).
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) fn len(&self) -> usize {
        self.lock().order.len()
    }

    /// The value of `key`: kept, being loaded by another thread (waited for), or loaded here
    /// by `load`, which returns the value and its decoded bytes. The flag says whether this
    /// call loaded it. An error is the loader's, for every thread that waited on it.
    pub(crate) fn get_or_load(
        &self,
        key: &K,
        load: impl FnOnce() -> Result<(V, u64), String>,
    ) -> Result<(Arc<V>, bool), String> {
        let slot: Slot<V> = {
            let mut inner = self.lock();
            match inner.map.get(key).map(|e| (e.slot.clone(), e.tick)) {
                Some((slot, tick)) => {
                    if let Some(old) = tick {
                        // Ready: touch it.
                        let now = inner.next_tick;
                        inner.next_tick += 1;
                        inner.order.remove(&old);
                        inner.order.insert(now, key.clone());
                        if let Some(e) = inner.map.get_mut(key) {
                            e.tick = Some(now);
                        }
                    }
                    drop(inner);
                    // Ready: filled already; loading: filled when its loader is done.
                    return match slot.wait() {
                        Ok(v) => Ok((v.clone(), false)),
                        Err(e) => Err(e.clone()),
                    };
                }
                None => {
                    let slot: Slot<V> = Arc::new(OnceLock::new());
                    inner.map.insert(
                        key.clone(),
                        Entry {
                            slot: slot.clone(),
                            bytes: 0,
                            tick: None,
                        },
                    );
                    slot
                }
            }
        };
        // This thread is the loader; nothing is locked.
        let mut filling = Filling {
            cache: self,
            key,
            slot: &slot,
            done: false,
        };
        let loaded = load();
        filling.done = true;
        let mut inner = self.lock();
        match loaded {
            Ok((v, bytes)) => {
                let v = Arc::new(v);
                let _ = slot.set(Ok(v.clone()));
                let tick = inner.next_tick;
                inner.next_tick += 1;
                if let Some(e) = inner.map.get_mut(key) {
                    e.bytes = bytes;
                    e.tick = Some(tick);
                    inner.order.insert(tick, key.clone());
                    inner.bytes += bytes;
                }
                Self::trim(&mut inner, self.budget.load(Ordering::Relaxed));
                Ok((v, true))
            }
            Err(e) => {
                let _ = slot.set(Err(e.clone()));
                inner.map.remove(key);
                Err(e)
            }
        }
    }

    /// Evicts ready entries, least recently used first, until at most `budget` bytes are kept.
    fn trim(inner: &mut Inner<K, V>, budget: u64) {
        while inner.bytes > budget {
            let Some((_, key)) = inner.order.pop_first() else {
                break;
            };
            if let Some(e) = inner.map.remove(&key) {
                inner.bytes -= e.bytes;
            }
        }
    }
}

/// A decoded cache unit: its part inside the array, of the selected channel and time, x
/// fastest, in the delivered type, little endian.
pub(crate) struct Chunk {
    pub(crate) origin: [u64; 3],
    pub(crate) extent: [u64; 3],
    pub(crate) voxels: Voxels,
}

pub(crate) enum Voxels {
    Data(Vec<u8>),
    /// A missing chunk: every voxel is this one (the fill value).
    Fill(Vec<u8>),
}

/// Copies the part of unit `c` inside the source box `lo..hi` into the padded brick `out`.
pub(crate) fn copy_unit(
    c: &Chunk,
    lo: [u64; 3],
    hi: [u64; 3],
    bbox: &BrickBox,
    h: u64,
    vs: usize,
    out: &mut [u8],
) {
    let mut a0 = [0u64; 3];
    let mut a1 = [0u64; 3];
    for a in 0..3 {
        a0[a] = lo[a].max(c.origin[a]);
        a1[a] = hi[a].min(c.origin[a] + c.extent[a]);
        if a0[a] >= a1[a] {
            return;
        }
    }
    let [px, py, _] = bbox.padded.map(|v| v as usize);
    // Padded index of source coordinate v on axis a: v + h − core_origin.
    let pad = |a: usize, v: u64| (v + h - bbox.core_origin[a]) as usize;
    let run = (a1[0] - a0[0]) as usize * vs;
    let (rows, planes) = ((a1[1] - a0[1]) as usize, (a1[2] - a0[2]) as usize);
    let (d_row, d_plane) = (px * vs, py * px * vs);
    let mut d0 = ((pad(2, a0[2]) * py + pad(1, a0[1])) * px + pad(0, a0[0])) * vs;
    match &c.voxels {
        Voxels::Data(data) => {
            let [ex, ey, _] = c.extent.map(|v| v as usize);
            let (s_row, s_plane) = (ex * vs, ey * ex * vs);
            let [cx, cy, cz] = std::array::from_fn(|a| (a0[a] - c.origin[a]) as usize);
            let mut s0 = ((cz * ey + cy) * ex + cx) * vs;
            for _ in 0..planes {
                let (mut s, mut d) = (s0, d0);
                for _ in 0..rows {
                    out[d..d + run].copy_from_slice(&data[s..s + run]);
                    s += s_row;
                    d += d_row;
                }
                s0 += s_plane;
                d0 += d_plane;
            }
        }
        Voxels::Fill(v) => {
            for _ in 0..planes {
                let mut d = d0;
                for _ in 0..rows {
                    for o in out[d..d + run].chunks_exact_mut(vs) {
                        o.copy_from_slice(v);
                    }
                    d += d_row;
                }
                d0 += d_plane;
            }
        }
    }
}

/// Fills the padded brick's positions outside the source box by edge replication: x within
/// the box's rows, then whole rows along y, then whole planes along z.
pub(crate) fn replicate(
    out: &mut [u8],
    padded: [usize; 3],
    left: [usize; 3],
    hi: [usize; 3],
    lo: [u64; 3],
    vs: usize,
) {
    let [px, py, pz] = padded;
    let n: [usize; 3] = std::array::from_fn(|a| hi[a] - lo[a] as usize);
    let right: [usize; 3] = std::array::from_fn(|a| padded[a] - left[a] - n[a]);
    let row = px * vs;
    let plane = py * row;
    if left[0] > 0 || right[0] > 0 {
        for z in left[2]..left[2] + n[2] {
            for y in left[1]..left[1] + n[1] {
                let r = z * plane + y * row;
                let first = r + left[0] * vs;
                let last = r + (left[0] + n[0] - 1) * vs;
                for x in 0..left[0] {
                    out.copy_within(first..first + vs, r + x * vs);
                }
                for x in left[0] + n[0]..px {
                    out.copy_within(last..last + vs, r + x * vs);
                }
            }
        }
    }
    if left[1] > 0 || right[1] > 0 {
        for z in left[2]..left[2] + n[2] {
            let p = z * plane;
            let first = p + left[1] * row;
            let last = p + (left[1] + n[1] - 1) * row;
            for y in 0..left[1] {
                out.copy_within(first..first + row, p + y * row);
            }
            for y in left[1] + n[1]..py {
                out.copy_within(last..last + row, p + y * row);
            }
        }
    }
    let first = left[2] * plane;
    let last = (left[2] + n[2] - 1) * plane;
    for z in 0..left[2] {
        out.copy_within(first..first + plane, z * plane);
    }
    for z in left[2] + n[2]..pz {
        out.copy_within(last..last + plane, z * plane);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    #[test]
    fn least_recently_used_go_first_and_the_budget_holds() {
        let c: ChunkCache<u32, Vec<u8>> = ChunkCache::new(300);
        let load = |k: u32| move || Ok((vec![k as u8; 100], 100));
        for k in 0..3 {
            assert!(c.get_or_load(&k, load(k)).unwrap().1);
        }
        assert_eq!(c.bytes(), 300);
        // Touch 0, then load 3: 1 is the least recently used.
        assert!(!c.get_or_load(&0, load(0)).unwrap().1);
        c.get_or_load(&3, load(3)).unwrap();
        assert_eq!((c.bytes(), c.len()), (300, 3));
        assert!(!c.get_or_load(&0, load(0)).unwrap().1);
        assert!(c.get_or_load(&1, load(1)).unwrap().1, "1 was evicted");
        // A value larger than the budget is handed out, not kept.
        let (v, loaded) = c.get_or_load(&9, || Ok((vec![9; 1000], 1000))).unwrap();
        assert!(loaded && v.len() == 1000);
        assert!(c.bytes() <= 300);
        c.set_budget(100);
        assert!(c.bytes() <= 100 && c.len() <= 1);
        c.set_budget(0);
        assert_eq!((c.bytes(), c.len()), (0, 0));
    }

    #[test]
    fn errors_reach_every_waiter_and_are_not_kept() {
        let c: ChunkCache<u32, u32> = ChunkCache::new(1 << 20);
        assert_eq!(c.get_or_load(&1, || Err("bad".into())).unwrap_err(), "bad");
        assert_eq!(*c.get_or_load(&1, || Ok((5, 4))).unwrap().0, 5);
        // A loader that panics leaves an error, and the key can be loaded again.
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            c.get_or_load(&2, || panic!("boom"))
        }));
        assert!(r.is_err());
        assert_eq!(*c.get_or_load(&2, || Ok((7, 4))).unwrap().0, 7);
    }

    #[test]
    fn concurrent_requests_load_once() {
        let c: Arc<ChunkCache<u32, u64>> = Arc::new(ChunkCache::new(1 << 30));
        let loads = Arc::new(AtomicUsize::new(0));
        let threads: Vec<_> = (0..8)
            .map(|t| {
                let (c, loads) = (c.clone(), loads.clone());
                std::thread::spawn(move || {
                    for i in 0..200u32 {
                        let k = (i + t) % 50;
                        let v = c
                            .get_or_load(&k, || {
                                loads.fetch_add(1, Ordering::SeqCst);
                                std::thread::sleep(std::time::Duration::from_micros(200));
                                Ok((u64::from(k) * 3, 8))
                            })
                            .unwrap()
                            .0;
                        assert_eq!(*v, u64::from(k) * 3);
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert_eq!(loads.load(Ordering::SeqCst), 50);
        assert_eq!(c.bytes(), 400);
    }
}
