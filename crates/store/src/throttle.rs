//! Emulation of a slower storage device on top of any [`Storage`].
//!
//! This is an **emulation**, not a measurement: [`ThrottledStorage`] performs the real read
//! through the wrapped storage (which may well be served from the page cache in microseconds)
//! and then sleeps until the moment a device with the configured characteristics would have
//! completed the request. It lets the prefetcher and the renderer be exercised against, say, a
//! 100 MB/s disk with 5 ms latency on a machine whose real disk (or page cache) is far faster.
//!
//! The model, for a request of `n` bytes issued at time `t`:
//!
//! * **latency** `L` (per request): the request's data cannot start transferring before
//!   `t + L`. Latencies of concurrent requests overlap — like a device with unlimited queue
//!   depth — so `N` threads each waiting `L` take `L`, not `N·L`.
//! * **bandwidth** `R` bytes/s (shared by all threads): the device transfers one request at a
//!   time; the transfer occupies `[start, start + n/R)` with `start = max(t + L, free_at)`,
//!   where `free_at` is the end of the previous reservation (kept under a mutex), and the
//!   request completes at the end of its transfer.
//!
//! Without a rate the request completes at `t + L`. A request never completes earlier than the
//! real read did: the sleep only covers what remains of the emulated time. Because deadlines
//! are absolute, sleep overshoot does not accumulate in the bandwidth model across threads,
//! though a single thread issuing back-to-back reads loses its oversleep (tens of µs) per read.

use std::io;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::storage::Storage;

/// Counters of a [`ThrottledStorage`], totals since creation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ThrottleStats {
    /// Read requests (successful or not).
    pub reads: u64,
    /// Bytes returned by successful reads.
    pub bytes: u64,
    /// Time spent sleeping to emulate the device, summed over all threads.
    pub waited: Duration,
}

/// A [`Storage`] that emulates a slower device (the model is in `throttle.rs`: per-request latency, shared bandwidth).
pub struct ThrottledStorage<S: Storage> {
    inner: S,
    bytes_per_second: Option<u64>,
    latency: Option<Duration>,
    /// End of the last bandwidth reservation.
    free_at: Mutex<Option<Instant>>,
    reads: AtomicU64,
    bytes: AtomicU64,
    waited_ns: AtomicU64,
}

impl<S: Storage> ThrottledStorage<S> {
    /// Wraps `inner` with no throttling; configure with [`with_rate`](Self::with_rate) and
    /// [`with_latency`](Self::with_latency).
    pub fn new(inner: S) -> ThrottledStorage<S> {
        ThrottledStorage {
            inner,
            bytes_per_second: None,
            latency: None,
            free_at: Mutex::new(None),
            reads: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
            waited_ns: AtomicU64::new(0),
        }
    }

    /// Limits the emulated bandwidth to `bytes_per_second`, shared by all threads.
    ///
    /// Panics if `bytes_per_second` is 0.
    pub fn with_rate(mut self, bytes_per_second: u64) -> Self {
        assert!(
            bytes_per_second > 0,
            "ThrottledStorage: rate must be positive"
        );
        self.bytes_per_second = Some(bytes_per_second);
        self
    }

    /// Adds `latency` to every request (overlapping between concurrent requests).
    pub fn with_latency(mut self, latency: Duration) -> Self {
        self.latency = Some(latency);
        self
    }

    /// Sets both parameters at once (`None` = unlimited / no latency).
    pub fn with_params(mut self, bytes_per_second: Option<u64>, latency: Option<Duration>) -> Self {
        if let Some(r) = bytes_per_second {
            assert!(r > 0, "ThrottledStorage: rate must be positive");
        }
        self.bytes_per_second = bytes_per_second;
        self.latency = latency;
        self
    }

    pub fn bytes_per_second(&self) -> Option<u64> {
        self.bytes_per_second
    }
    pub fn latency(&self) -> Option<Duration> {
        self.latency
    }
    pub fn inner(&self) -> &S {
        &self.inner
    }
    pub fn into_inner(self) -> S {
        self.inner
    }

    pub fn stats(&self) -> ThrottleStats {
        ThrottleStats {
            reads: self.reads.load(Ordering::Relaxed),
            bytes: self.bytes.load(Ordering::Relaxed),
            waited: Duration::from_nanos(self.waited_ns.load(Ordering::Relaxed)),
        }
    }

    /// Emulated transfer time of `n` bytes.
    fn transfer_time(&self, n: usize) -> Duration {
        match self.bytes_per_second {
            Some(rate) => {
                let ns = (n as u128 * 1_000_000_000).div_ceil(rate as u128);
                Duration::from_nanos(ns.min(u64::MAX as u128) as u64)
            }
            None => Duration::ZERO,
        }
    }

    /// Reserves device time for a request of `n` bytes issued at `now`; returns its
    /// emulated completion instant.
    fn reserve(&self, now: Instant, n: usize) -> Instant {
        let ready = now + self.latency.unwrap_or(Duration::ZERO);
        if self.bytes_per_second.is_none() {
            return ready;
        }
        let t = self.transfer_time(n);
        let mut free_at = self.free_at.lock().unwrap_or_else(|p| p.into_inner());
        let start = match *free_at {
            Some(f) if f > ready => f,
            _ => ready,
        };
        let end = start + t;
        *free_at = Some(end);
        end
    }
}

impl<S: Storage> Storage for ThrottledStorage<S> {
    fn name(&self) -> &Path {
        self.inner.name()
    }
    fn len(&self) -> io::Result<u64> {
        self.inner.len()
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        self.reads.fetch_add(1, Ordering::Relaxed);
        let throttled = self.bytes_per_second.is_some() || self.latency.is_some();
        let deadline = throttled.then(|| self.reserve(Instant::now(), buf.len()));
        let result = self.inner.read_exact_at(offset, buf);
        if let Some(deadline) = deadline {
            let now = Instant::now();
            if deadline > now {
                let d = deadline - now;
                std::thread::sleep(d);
                self.waited_ns
                    .fetch_add(d.as_nanos().min(u64::MAX as u128) as u64, Ordering::Relaxed);
            }
        }
        if result.is_ok() {
            self.bytes.fetch_add(buf.len() as u64, Ordering::Relaxed);
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::storage::MemStorage;

    #[test]
    fn reservations_serialize_bandwidth_and_overlap_latency() {
        let s = ThrottledStorage::new(MemStorage::new("m", vec![0; 16]))
            .with_rate(1000)
            .with_latency(Duration::from_millis(10));
        let t0 = Instant::now();
        // Two requests issued together: latencies overlap, transfers queue.
        let a = s.reserve(t0, 100); // ready t0+10ms, transfer 100 ms
        let b = s.reserve(t0, 100);
        assert_eq!(a - t0, Duration::from_millis(110));
        assert_eq!(b - t0, Duration::from_millis(210));
        // Latency only: no queueing.
        let l = ThrottledStorage::new(MemStorage::new("m", vec![0; 16]))
            .with_latency(Duration::from_millis(5));
        assert_eq!(l.reserve(t0, 1 << 20) - t0, Duration::from_millis(5));
        assert_eq!(l.reserve(t0, 1 << 20) - t0, Duration::from_millis(5));
    }

    #[test]
    fn unthrottled_passes_through() {
        let s = ThrottledStorage::new(MemStorage::new("m", (0..16).collect()));
        let mut b = [0u8; 4];
        s.read_exact_at(4, &mut b).unwrap();
        assert_eq!(b, [4, 5, 6, 7]);
        assert!(s.read_exact_at(14, &mut b).is_err());
        let st = s.stats();
        assert_eq!((st.reads, st.bytes, st.waited), (2, 4, Duration::ZERO));
    }
}
