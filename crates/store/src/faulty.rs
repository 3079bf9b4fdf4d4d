//! A [`Storage`] test double that misbehaves on purpose: fails, shortens, corrupts or delays
//! chosen reads, for testing how readers, prefetchers and the renderer handle I/O faults.
//!
//! ```
//! use std::io::ErrorKind;
//! use brickcast_store::{FaultyStorage, MemStorage, Storage};
//!
//! let s = FaultyStorage::new(MemStorage::new("m", vec![0; 100]))
//!     .fail_range(10..20, ErrorKind::PermissionDenied)
//!     .flip_byte(50);
//! let mut b = [0u8; 10];
//! assert_eq!(s.read_exact_at(15, &mut b).unwrap_err().kind(), ErrorKind::PermissionDenied);
//! s.read_exact_at(45, &mut b).unwrap();
//! assert_eq!(b[5], 0xff);
//! assert_eq!(s.reads(), 2);
//! ```

use std::io;
use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Duration;

use crate::storage::Storage;

#[derive(Clone, Debug)]
enum Fault {
    Fail(Range<u64>, io::ErrorKind),
    Short(Range<u64>),
    Flip(u64, u8),
    Delay(Range<u64>, Duration),
    FailNth(u64, io::ErrorKind),
}

/// Wraps a storage and injects faults (builder methods); thread-safe.
///
/// A read of `len` bytes at `offset` *overlaps* a range `a..b` when
/// `offset < b && a < offset + len` (an empty read overlaps nothing). Faults apply in this
/// order: delays, then the Nth-read failure, range failures, short reads, the real read, and
/// finally byte flips on the returned data.
pub struct FaultyStorage<S: Storage> {
    inner: S,
    faults: Vec<Fault>,
    reads: AtomicU64,
    bytes: AtomicU64,
    log: Option<Mutex<Vec<(u64, usize)>>>,
}

fn overlaps(offset: u64, len: usize, r: &Range<u64>) -> bool {
    len > 0 && offset < r.end && r.start < offset.saturating_add(len as u64)
}

impl<S: Storage> FaultyStorage<S> {
    /// Wraps `inner` with no faults.
    pub fn new(inner: S) -> FaultyStorage<S> {
        FaultyStorage {
            inner,
            faults: Vec::new(),
            reads: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
            log: None,
        }
    }

    /// Reads overlapping `range` fail with an error of `kind`.
    pub fn fail_range(mut self, range: Range<u64>, kind: io::ErrorKind) -> Self {
        self.faults.push(Fault::Fail(range, kind));
        self
    }

    /// Reads overlapping `range` come back short: the bytes before `range.start` are filled
    /// and the read fails with `UnexpectedEof`, as a truncated file would.
    pub fn short_read(mut self, range: Range<u64>) -> Self {
        self.faults.push(Fault::Short(range));
        self
    }

    /// Reads covering byte `offset` return it inverted (`^ 0xff`): silent corruption.
    pub fn flip_byte(self, offset: u64) -> Self {
        self.xor_byte(offset, 0xff)
    }

    /// Reads covering byte `offset` return it XORed with `mask` (non-zero to corrupt).
    pub fn xor_byte(mut self, offset: u64, mask: u8) -> Self {
        self.faults.push(Fault::Flip(offset, mask));
        self
    }

    /// Reads overlapping `range` sleep `delay` before completing.
    pub fn delay_range(mut self, range: Range<u64>, delay: Duration) -> Self {
        self.faults.push(Fault::Delay(range, delay));
        self
    }

    /// The `n`-th read (counting from 1, across all threads, whatever its range) fails with
    /// an error of `kind`. May be given several times.
    pub fn fail_nth_read(mut self, n: u64, kind: io::ErrorKind) -> Self {
        self.faults.push(Fault::FailNth(n, kind));
        self
    }

    /// Records `(offset, len)` of every read, for [`recorded_reads`](Self::recorded_reads).
    pub fn record_reads(mut self) -> Self {
        self.log = Some(Mutex::new(Vec::new()));
        self
    }

    /// Read requests so far (including failed ones).
    pub fn reads(&self) -> u64 {
        self.reads.load(Ordering::Relaxed)
    }

    /// Bytes returned by successful reads so far.
    pub fn bytes_read(&self) -> u64 {
        self.bytes.load(Ordering::Relaxed)
    }

    /// `(offset, len)` of every read in issue order, if [`record_reads`](Self::record_reads)
    /// was set (empty otherwise).
    pub fn recorded_reads(&self) -> Vec<(u64, usize)> {
        match &self.log {
            Some(l) => l.lock().unwrap_or_else(|p| p.into_inner()).clone(),
            None => Vec::new(),
        }
    }

    pub fn inner(&self) -> &S {
        &self.inner
    }
    pub fn into_inner(self) -> S {
        self.inner
    }
}

impl<S: Storage> Storage for FaultyStorage<S> {
    fn name(&self) -> &Path {
        self.inner.name()
    }
    fn len(&self) -> io::Result<u64> {
        self.inner.len()
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        let n = self.reads.fetch_add(1, Ordering::Relaxed) + 1;
        let len = buf.len();
        if let Some(l) = &self.log {
            l.lock()
                .unwrap_or_else(|p| p.into_inner())
                .push((offset, len));
        }
        for f in &self.faults {
            if let Fault::Delay(r, d) = f {
                if overlaps(offset, len, r) {
                    std::thread::sleep(*d);
                }
            }
        }
        for f in &self.faults {
            if let Fault::FailNth(k, kind) = f {
                if *k == n {
                    return Err(io::Error::new(
                        *kind,
                        format!("injected fault: read #{n} ({len} bytes at {offset}) fails"),
                    ));
                }
            }
        }
        for f in &self.faults {
            if let Fault::Fail(r, kind) = f {
                if overlaps(offset, len, r) {
                    return Err(io::Error::new(
                        *kind,
                        format!(
                            "injected fault: read of {len} bytes at {offset} overlaps failing \
                             range {}..{}",
                            r.start, r.end
                        ),
                    ));
                }
            }
        }
        let short_at = self
            .faults
            .iter()
            .filter_map(|f| match f {
                Fault::Short(r) if overlaps(offset, len, r) => Some(r.start.max(offset)),
                _ => None,
            })
            .min();
        if let Some(at) = short_at {
            let got = (at - offset) as usize;
            self.inner.read_exact_at(offset, &mut buf[..got])?;
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!(
                    "injected fault: short read: {got} of {len} bytes at {offset} (ends at {at})"
                ),
            ));
        }
        self.inner.read_exact_at(offset, buf)?;
        for f in &self.faults {
            if let Fault::Flip(at, mask) = f {
                if overlaps(offset, len, &(*at..at.saturating_add(1))) {
                    buf[(at - offset) as usize] ^= mask;
                }
            }
        }
        self.bytes.fetch_add(len as u64, Ordering::Relaxed);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::storage::MemStorage;
    use io::ErrorKind;

    fn mem() -> MemStorage {
        MemStorage::new("m", (0..100u8).collect())
    }

    #[test]
    fn ranges_are_half_open() {
        let s = FaultyStorage::new(mem()).fail_range(10..20, ErrorKind::Other);
        let mut b = [0u8; 10];
        s.read_exact_at(0, &mut b).unwrap(); // 0..10 touches 10..20 only at its end
        s.read_exact_at(20, &mut b).unwrap();
        assert!(s.read_exact_at(19, &mut b[..1]).is_err());
        assert!(s.read_exact_at(5, &mut b).is_err());
        s.read_exact_at(15, &mut []).unwrap(); // empty reads overlap nothing
        assert_eq!(s.reads(), 5);
        assert_eq!(s.bytes_read(), 20);
    }

    #[test]
    fn short_read_fills_prefix() {
        let s = FaultyStorage::new(mem()).short_read(30..40);
        let mut b = [0u8; 10];
        let e = s.read_exact_at(25, &mut b).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::UnexpectedEof);
        assert_eq!(&b[..5], &[25, 26, 27, 28, 29]);
        assert_eq!(&b[5..], &[0; 5]);
    }

    #[test]
    fn nth_read_and_flip_and_log() {
        let s = FaultyStorage::new(mem())
            .fail_nth_read(2, ErrorKind::Interrupted)
            .xor_byte(3, 0x10)
            .record_reads();
        let mut b = [0u8; 4];
        s.read_exact_at(0, &mut b).unwrap();
        assert_eq!(b, [0, 1, 2, 3 ^ 0x10]);
        assert_eq!(
            s.read_exact_at(0, &mut b).unwrap_err().kind(),
            ErrorKind::Interrupted
        );
        s.read_exact_at(4, &mut b).unwrap();
        assert_eq!(b, [4, 5, 6, 7]);
        assert_eq!(s.recorded_reads(), vec![(0, 4), (0, 4), (4, 4)]);
    }
}
