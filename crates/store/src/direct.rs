//! A file read with `O_DIRECT`: bypasses the page cache, so reads measure the device rather than
//! memory, and a renderer streaming a volume larger than RAM does not evict everything else.
//!
//! `O_DIRECT` requires the file offset, the transfer length and the memory address to be aligned
//! (to the device's logical block size; [`DIRECT_ALIGN`] = 4096 covers 512- and 4096-byte
//! devices). [`DirectFileStorage::read_exact_at`] accepts any offset and length: it reads the
//! covering aligned range into an aligned bounce buffer taken from a small pool, then copies the
//! requested bytes out. When the caller's buffer, offset and length are all aligned it reads
//! straight into the caller's buffer. [`DirectFileStorage::read_direct_into`] skips the copy by
//! reading into a caller-owned [`AlignedBuf`].
//!
//! `O_DIRECT` is Linux-only here; elsewhere [`DirectFileStorage::open`] fails with
//! [`io::ErrorKind::Unsupported`].

use std::alloc::{self, Layout};
use std::fs::File;
use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::ptr::NonNull;
use std::sync::Mutex;

use crate::storage::Storage;

/// Alignment of offsets, lengths and buffer addresses for `O_DIRECT` transfers.
pub const DIRECT_ALIGN: usize = 4096;

/// Largest single transfer; longer reads are split into requests of this size.
pub const MAX_DIRECT_REQUEST: usize = 8 << 20;

/// Bounce buffers kept for reuse (first touch of fresh memory is slow; reuse avoids it).
const POOL_MAX: usize = 8;

/// Smallest bounce buffer allocated (so small reads of different sizes share buffers).
const MIN_BOUNCE: usize = 64 << 10;

fn align_down(x: u64) -> u64 {
    x & !(DIRECT_ALIGN as u64 - 1)
}

fn align_up(x: u64) -> u64 {
    x.div_ceil(DIRECT_ALIGN as u64) * DIRECT_ALIGN as u64
}

/// A heap buffer whose address and capacity are multiples of [`DIRECT_ALIGN`], zero-initialised
/// on allocation. It has a length (`0..=capacity`) like a `Vec`; [`as_slice`](Self::as_slice)
/// is the first `len` bytes.
pub struct AlignedBuf {
    ptr: NonNull<u8>,
    cap: usize,
    len: usize,
}

// SAFETY: `AlignedBuf` owns its allocation exclusively (like `Vec<u8>`); no interior
// mutability or shared ownership, so moving it to or sharing `&` between threads is sound.
unsafe impl Send for AlignedBuf {}
// SAFETY: see `Send`; `&AlignedBuf` only gives read access to the bytes.
unsafe impl Sync for AlignedBuf {}

impl AlignedBuf {
    /// A buffer of at least `capacity` bytes (rounded up to [`DIRECT_ALIGN`], at least one
    /// block), zero-filled, with length 0.
    pub fn with_capacity(capacity: usize) -> AlignedBuf {
        let cap = align_up(capacity.max(1) as u64) as usize;
        let layout = Layout::from_size_align(cap, DIRECT_ALIGN).expect("AlignedBuf: size overflow");
        // SAFETY: `layout` has a non-zero size (cap >= DIRECT_ALIGN).
        let raw = unsafe { alloc::alloc_zeroed(layout) };
        let ptr = NonNull::new(raw).unwrap_or_else(|| alloc::handle_alloc_error(layout));
        AlignedBuf { ptr, cap, len: 0 }
    }

    pub fn capacity(&self) -> usize {
        self.cap
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Sets the length; panics past the capacity. The bytes are always initialised (zeroed on
    /// allocation), so any length up to the capacity is sound.
    pub fn set_len(&mut self, len: usize) {
        assert!(
            len <= self.cap,
            "AlignedBuf::set_len: {len} > capacity {}",
            self.cap
        );
        self.len = len;
    }

    pub fn as_slice(&self) -> &[u8] {
        // SAFETY: `ptr` is valid for `cap` initialised bytes, `len <= cap`, and `&self`
        // guarantees no mutable alias exists.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }

    pub fn as_mut_slice(&mut self) -> &mut [u8] {
        // SAFETY: as in `as_slice`; `&mut self` guarantees exclusive access.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }

    /// The whole capacity as a mutable slice (length unchanged).
    fn spare_full(&mut self) -> &mut [u8] {
        // SAFETY: `ptr` is valid for `cap` initialised bytes; `&mut self` is exclusive.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.cap) }
    }

    /// Grows the buffer to at least `capacity` bytes (contents not preserved).
    fn reserve_exact_discard(&mut self, capacity: usize) {
        if self.cap < capacity {
            *self = AlignedBuf::with_capacity(capacity);
        }
    }
}

impl Drop for AlignedBuf {
    fn drop(&mut self) {
        let layout = Layout::from_size_align(self.cap, DIRECT_ALIGN).expect("valid at allocation");
        // SAFETY: `ptr` was returned by `alloc_zeroed` with exactly this layout and is freed
        // only here, once.
        unsafe { alloc::dealloc(self.ptr.as_ptr(), layout) }
    }
}

impl std::fmt::Debug for AlignedBuf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AlignedBuf")
            .field("len", &self.len)
            .field("capacity", &self.cap)
            .finish()
    }
}

/// A file read with `O_DIRECT` positioned reads, shareable between threads.
///
/// The file length is taken once at open (stores are immutable once renamed into place).
pub struct DirectFileStorage {
    path: PathBuf,
    file: File,
    len: u64,
    pool: Mutex<Vec<AlignedBuf>>,
}

impl std::fmt::Debug for DirectFileStorage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DirectFileStorage")
            .field("path", &self.path)
            .field("len", &self.len)
            .finish()
    }
}

fn refused(path: &Path, e: &io::Error) -> io::Error {
    io::Error::new(
        io::ErrorKind::Unsupported,
        format!(
            "{}: the filesystem refuses O_DIRECT ({e}); tmpfs and some network or FUSE \
             filesystems do not support direct I/O — use buffered reads (FileStorage) instead",
            path.display()
        ),
    )
}

impl DirectFileStorage {
    /// Opens `path` for `O_DIRECT` reads and probes one aligned read, so that a filesystem
    /// that accepts the flag but refuses the transfer is reported here, not on the first brick.
    ///
    /// Errors: [`io::ErrorKind::Unsupported`] with an explanatory message if the filesystem (or
    /// the platform) does not support direct I/O; otherwise the open error.
    pub fn open(path: impl AsRef<Path>) -> io::Result<DirectFileStorage> {
        let path = path.as_ref().to_path_buf();
        let file = open_direct(&path)?;
        let meta = file.metadata()?;
        if meta.is_dir() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "is a directory",
            ));
        }
        let s = DirectFileStorage {
            path,
            file,
            len: meta.len(),
            pool: Mutex::new(Vec::new()),
        };
        if s.len > 0 {
            let mut probe = AlignedBuf::with_capacity(DIRECT_ALIGN);
            if let Err(e) = s.read_aligned(0, DIRECT_ALIGN, &mut probe, false) {
                return Err(if e.raw_os_error() == Some(einval()) {
                    refused(&s.path, &e)
                } else {
                    e
                });
            }
            s.put_buf(probe);
        }
        Ok(s)
    }

    pub fn file(&self) -> &File {
        &self.file
    }

    /// Reads `offset..offset+len` into `out` without the copy out of a bounce buffer: `out`
    /// receives the covering aligned range (grown if needed) and the returned range locates
    /// the requested bytes within `out.as_slice()`.
    ///
    /// Reads past the end of the file fail with `UnexpectedEof`.
    pub fn read_direct_into(
        &self,
        offset: u64,
        len: usize,
        out: &mut AlignedBuf,
    ) -> io::Result<Range<usize>> {
        let end = self.check_range(offset, len)?;
        let start_a = align_down(offset);
        let end_a = align_up(end);
        let span = (end_a - start_a) as usize;
        out.reserve_exact_discard(span);
        out.set_len(0);
        let mut pos = 0usize;
        while pos < span {
            let n = (span - pos).min(MAX_DIRECT_REQUEST);
            let want = ((end - start_a) as usize - pos).min(n);
            let got = self.read_aligned_slice(
                start_a + pos as u64,
                &mut out.spare_full()[pos..pos + n],
                want,
            )?;
            pos += got.min(n);
            if got < n {
                break;
            }
        }
        out.set_len(pos);
        let lo = (offset - start_a) as usize;
        Ok(lo..lo + len)
    }

    fn check_range(&self, offset: u64, len: usize) -> io::Result<u64> {
        let end = offset
            .checked_add(len as u64)
            .filter(|&e| e <= self.len)
            .ok_or_else(|| {
                io::Error::new(
                    io::ErrorKind::UnexpectedEof,
                    format!(
                        "read of {len} bytes at {offset} runs past the end ({} bytes)",
                        self.len
                    ),
                )
            })?;
        Ok(end)
    }

    /// One aligned request into `buf[..]` (aligned address, aligned length) at aligned
    /// `offset`, repeated until at least `need` bytes arrived or EOF. Returns bytes read.
    fn read_aligned_slice(&self, offset: u64, buf: &mut [u8], need: usize) -> io::Result<usize> {
        debug_assert_eq!(offset % DIRECT_ALIGN as u64, 0);
        debug_assert_eq!(buf.len() % DIRECT_ALIGN, 0);
        debug_assert_eq!(buf.as_ptr() as usize % DIRECT_ALIGN, 0);
        let mut done = 0usize;
        while done < need {
            match pread(&self.file, &mut buf[done..], offset + done as u64) {
                Ok(0) => {
                    return Err(io::Error::new(
                        io::ErrorKind::UnexpectedEof,
                        format!("short read: {} bytes at {offset}, needed {need}", done),
                    ))
                }
                Ok(n) => {
                    done += n;
                    // A short read not at a block boundary means EOF; the next aligned request
                    // would be misaligned, so stop here.
                    if !done.is_multiple_of(DIRECT_ALIGN) {
                        break;
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        if done < need {
            return Err(io::Error::new(
                io::ErrorKind::UnexpectedEof,
                format!("short read: {done} bytes at {offset}, needed {need}"),
            ));
        }
        Ok(done)
    }

    /// Aligned read of `span` bytes at aligned `offset` into `buf` (grown if needed).
    fn read_aligned(
        &self,
        offset: u64,
        span: usize,
        buf: &mut AlignedBuf,
        need_all: bool,
    ) -> io::Result<usize> {
        buf.reserve_exact_discard(span);
        let need = if need_all { span } else { 1 };
        let n = self.read_aligned_slice(offset, &mut buf.spare_full()[..span], need)?;
        buf.set_len(n);
        Ok(n)
    }

    fn take_buf(&self, size: usize) -> AlignedBuf {
        let mut pool = self.pool.lock().unwrap_or_else(|p| p.into_inner());
        // The smallest pooled buffer that fits.
        let best = pool
            .iter()
            .enumerate()
            .filter(|(_, b)| b.capacity() >= size)
            .min_by_key(|(_, b)| b.capacity())
            .map(|(i, _)| i);
        match best {
            Some(i) => pool.swap_remove(i),
            None => {
                drop(pool);
                AlignedBuf::with_capacity(size.next_power_of_two().max(MIN_BOUNCE))
            }
        }
    }

    fn put_buf(&self, buf: AlignedBuf) {
        let mut pool = self.pool.lock().unwrap_or_else(|p| p.into_inner());
        if pool.len() < POOL_MAX {
            pool.push(buf);
        } else if let Some((i, _)) = pool
            .iter()
            .enumerate()
            .min_by_key(|(_, b)| b.capacity())
            .filter(|(_, b)| b.capacity() < buf.capacity())
        {
            // Keep the larger buffers: they serve every smaller request.
            pool[i] = buf;
        }
    }
}

impl Storage for DirectFileStorage {
    fn name(&self) -> &Path {
        &self.path
    }
    fn len(&self) -> io::Result<u64> {
        Ok(self.len)
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        if buf.is_empty() {
            return Ok(());
        }
        let end = self.check_range(offset, buf.len())?;
        let aligned = offset.is_multiple_of(DIRECT_ALIGN as u64)
            && buf.len().is_multiple_of(DIRECT_ALIGN)
            && (buf.as_ptr() as usize).is_multiple_of(DIRECT_ALIGN);
        if aligned {
            // Straight into the caller's buffer, in requests of at most MAX_DIRECT_REQUEST.
            for (i, chunk) in buf.chunks_mut(MAX_DIRECT_REQUEST).enumerate() {
                let at = offset + (i * MAX_DIRECT_REQUEST) as u64;
                let need = chunk.len();
                self.read_aligned_slice(at, chunk, need)?;
            }
            return Ok(());
        }
        let start_a = align_down(offset);
        let end_a = align_up(end);
        let span = ((end_a - start_a) as usize).min(MAX_DIRECT_REQUEST);
        let mut bounce = self.take_buf(span);
        let result = (|| {
            let mut filled = 0usize; // bytes of `buf` filled
            let mut at = start_a;
            while filled < buf.len() {
                let chunk = ((end_a - at) as usize).min(MAX_DIRECT_REQUEST);
                let skip = if filled == 0 {
                    (offset - start_a) as usize
                } else {
                    0
                };
                let want = (buf.len() - filled).min(chunk - skip);
                let n =
                    self.read_aligned_slice(at, &mut bounce.spare_full()[..chunk], skip + want)?;
                debug_assert!(n >= skip + want);
                buf[filled..filled + want].copy_from_slice(&bounce.spare_full()[skip..skip + want]);
                filled += want;
                at += chunk as u64;
            }
            Ok(())
        })();
        self.put_buf(bounce);
        result
    }
}

#[cfg(target_os = "linux")]
fn open_direct(path: &Path) -> io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_DIRECT)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::EINVAL) {
                refused(path, &e)
            } else {
                e
            }
        })
}

#[cfg(not(target_os = "linux"))]
fn open_direct(path: &Path) -> io::Result<File> {
    Err(io::Error::new(
        io::ErrorKind::Unsupported,
        format!(
            "{}: O_DIRECT reads are only supported on Linux in this build",
            path.display()
        ),
    ))
}

#[cfg(target_os = "linux")]
fn einval() -> i32 {
    libc::EINVAL
}

#[cfg(not(target_os = "linux"))]
fn einval() -> i32 {
    22
}

#[cfg(unix)]
fn pread(file: &File, buf: &mut [u8], offset: u64) -> io::Result<usize> {
    use std::os::unix::fs::FileExt;
    file.read_at(buf, offset)
}

#[cfg(not(unix))]
fn pread(_file: &File, _buf: &mut [u8], _offset: u64) -> io::Result<usize> {
    // Unreachable: `open_direct` never succeeds off Linux.
    Err(io::Error::new(
        io::ErrorKind::Unsupported,
        "O_DIRECT reads are only supported on Linux",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_buf_is_aligned_and_zeroed() {
        for cap in [0, 1, 4095, 4096, 4097, 1 << 20] {
            let mut b = AlignedBuf::with_capacity(cap);
            assert_eq!(b.ptr.as_ptr() as usize % DIRECT_ALIGN, 0);
            assert!(b.capacity() >= cap.max(1));
            assert_eq!(b.capacity() % DIRECT_ALIGN, 0);
            b.set_len(b.capacity());
            assert!(b.as_slice().iter().all(|&x| x == 0));
            b.as_mut_slice()[0] = 7;
            assert_eq!(b.as_slice()[0], 7);
        }
    }

    #[test]
    fn alignment_helpers() {
        assert_eq!(align_down(4097), 4096);
        assert_eq!(align_up(4097), 8192);
        assert_eq!(align_up(0), 0);
        assert_eq!(align_up(4096), 4096);
    }
}
