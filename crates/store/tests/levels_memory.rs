//! The writer's memory stays within `memory_bound` with every level: its peak heap use while
//! writing a generated volume, measured by a counting allocator (this test binary's global
//! allocator), against the bound.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::{self, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use brickcast_store::{memory_bound, write_store, Levels, Phantom, VoxelType, WriteOptions};

struct Counting;

static NOW: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded to `System` with the same layout; the counters only
// observe sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        // SAFETY: the caller's contract for `alloc` is passed on unchanged.
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            let now = NOW.fetch_add(l.size(), Ordering::SeqCst) + l.size();
            PEAK.fetch_max(now, Ordering::SeqCst);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            let now = NOW.fetch_add(l.size(), Ordering::SeqCst) + l.size();
            PEAK.fetch_max(now, Ordering::SeqCst);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` was allocated by `System` with layout `l` (above).
        unsafe { System.dealloc(p, l) };
        NOW.fetch_sub(l.size(), Ordering::SeqCst);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        // SAFETY: the caller's contract for `realloc` is passed on unchanged.
        let q = unsafe { System.realloc(p, l, new) };
        if !q.is_null() {
            if new >= l.size() {
                let now = NOW.fetch_add(new - l.size(), Ordering::SeqCst) + new - l.size();
                PEAK.fetch_max(now, Ordering::SeqCst);
            } else {
                NOW.fetch_sub(l.size() - new, Ordering::SeqCst);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Tests in this binary run one at a time, so one's allocations do not count in another's peak.
static SERIAL: Mutex<()> = Mutex::new(());

/// A sink that keeps nothing but its length.
struct Discard {
    pos: u64,
    len: u64,
}

impl Write for Discard {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        self.pos += b.len() as u64;
        self.len = self.len.max(self.pos);
        Ok(b.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Seek for Discard {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        match to {
            SeekFrom::Start(p) => self.pos = p,
            _ => return Err(io::Error::other("only absolute seeks")),
        }
        Ok(self.pos)
    }
}

/// Peak heap bytes above the level before the write, and the bound.
fn measure(dims: [u64; 3], ty: VoxelType, opts: WriteOptions) -> (u64, u64, u64) {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut src = Phantom::new(dims, ty, 3);
    let mut out = Discard { pos: 0, len: 0 };
    let base = NOW.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    let s = write_store(
        &mut out,
        Path::new("memory.bcs"),
        &mut src,
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(out.len, s.file_bytes);
    let peak = (PEAK.load(Ordering::SeqCst) - base) as u64;
    (peak, memory_bound(dims, ty.size(), opts), s.file_bytes)
}

#[test]
fn the_writer_stays_within_its_memory_bound_with_every_level() {
    for (dims, ty, brick, halo, levels) in [
        (
            [384u64, 320, 200],
            VoxelType::U16,
            32u32,
            1u32,
            Levels::Auto,
        ),
        ([300, 257, 90], VoxelType::F32, 16, 2, Levels::Auto),
        ([255, 511, 64], VoxelType::U8, 8, 3, Levels::Count(9)),
        ([384, 320, 200], VoxelType::U16, 32, 1, Levels::Count(0)),
    ] {
        let opts = WriteOptions {
            brick,
            halo,
            levels,
            ..WriteOptions::default()
        };
        let (peak, bound, file) = measure(dims, ty, opts);
        let slab0 = (brick + 2 * halo) as u64 * dims[0] * dims[1] * ty.size() as u64;
        eprintln!(
            "{dims:?} {ty} K={brick} h={halo} {levels}: peak {peak}, bound {bound}, level-0 \
             slab {slab0}, file {file}"
        );
        assert!(
            peak <= bound,
            "{dims:?} {ty} {levels}: peak {peak} bytes above the bound {bound}"
        );
        // The measurement sees the slabs: the peak is at least level 0's.
        assert!(
            peak >= slab0,
            "{dims:?}: peak {peak} below level 0's slab {slab0}"
        );
        // ... and the bound is not loose: within the slabs of the coarser levels and 1 MiB.
        assert!(
            bound - peak <= slab0 / 2 + (1 << 20),
            "{dims:?} {levels}: bound {bound} far above the peak {peak}"
        );
    }
}
