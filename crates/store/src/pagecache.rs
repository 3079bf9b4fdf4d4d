//! Page-cache control for honest cold-read measurements: drop a file's pages from the (guest)
//! page cache and measure how much of it is resident.
//!
//! [`evict`] syncs the file (dirty pages cannot be dropped), asks the kernel to drop its cached
//! pages with `posix_fadvise(POSIX_FADV_DONTNEED)`, and measures residency before and after
//! with `mmap` + `mincore`. `DONTNEED` is advice: the kernel may keep pages that are mapped or
//! locked by another process, and some filesystems ignore it — the returned counts say what
//! actually happened. Only this kernel's cache is affected: on a virtual machine the host may
//! still cache the file, so "cold" reads can be faster than the physical device.
//!
//! Linux only; elsewhere both functions fail with [`io::ErrorKind::Unsupported`].

use std::fmt;
use std::io;
use std::path::Path;

/// Page-cache residency of one file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheResidency {
    /// Page size used for counting, in bytes.
    pub page_size: u64,
    /// Pages spanned by the file (`ceil(len / page_size)`).
    pub total_pages: u64,
    /// Resident pages before eviction (for [`residency`], the only measurement).
    pub resident_before: u64,
    /// Resident pages after eviction (for [`residency`], equal to `resident_before`).
    pub resident_after: u64,
}

impl CacheResidency {
    fn percent(pages: u64, total: u64) -> f64 {
        if total == 0 {
            0.0
        } else {
            100.0 * pages as f64 / total as f64
        }
    }
    /// Percentage of the file resident before (0 for an empty file).
    pub fn before_percent(&self) -> f64 {
        Self::percent(self.resident_before, self.total_pages)
    }
    /// Percentage of the file resident after (0 for an empty file).
    pub fn after_percent(&self) -> f64 {
        Self::percent(self.resident_after, self.total_pages)
    }
}

impl fmt::Display for CacheResidency {
    /// `100.0% → 0.0% resident (65536 → 0 of 65536 pages)`
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:.1}% → {:.1}% resident ({} → {} of {} pages)",
            self.before_percent(),
            self.after_percent(),
            self.resident_before,
            self.resident_after,
            self.total_pages
        )
    }
}

/// Syncs `path`, drops its pages from the page cache, and reports residency before and after.
pub fn evict(path: impl AsRef<Path>) -> io::Result<CacheResidency> {
    imp::evict(path.as_ref())
}

/// Measures how much of `path` is in the page cache (`resident_before == resident_after`).
pub fn residency(path: impl AsRef<Path>) -> io::Result<CacheResidency> {
    imp::residency(path.as_ref())
}

#[cfg(target_os = "linux")]
mod imp {
    use super::CacheResidency;
    use std::fs::File;
    use std::io;
    use std::os::unix::io::AsRawFd;
    use std::path::Path;

    /// Bytes mapped at a time by `mincore` counting (bounds address-space use on 32-bit).
    const WINDOW: u64 = 1 << 30;

    fn with_path(path: &Path, what: &str, e: io::Error) -> io::Error {
        io::Error::new(e.kind(), format!("{}: {what}: {e}", path.display()))
    }

    fn page_size() -> u64 {
        // SAFETY: sysconf has no memory-safety preconditions.
        let ps = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
        if ps > 0 {
            ps as u64
        } else {
            4096
        }
    }

    /// Resident pages of `file` (`len` bytes) by mapping windows and calling `mincore`.
    fn count_resident(file: &File, len: u64, ps: u64) -> io::Result<u64> {
        let fd = file.as_raw_fd();
        let mut resident = 0u64;
        let mut vec: Vec<u8> = Vec::new();
        let mut off = 0u64;
        while off < len {
            let map_len = (len - off).min(WINDOW) as usize;
            let pages = (map_len as u64).div_ceil(ps) as usize;
            // SAFETY: a fresh read-only shared mapping of `map_len` (> 0) bytes of `fd` at a
            // page-aligned offset (`off` is a multiple of WINDOW, itself a multiple of any page
            // size); the kernel picks the address. We never dereference it.
            let addr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    map_len,
                    libc::PROT_READ,
                    libc::MAP_SHARED,
                    fd,
                    off as libc::off_t,
                )
            };
            if addr == libc::MAP_FAILED {
                return Err(io::Error::last_os_error());
            }
            vec.clear();
            vec.resize(pages, 0);
            // SAFETY: `addr` is a live mapping of `map_len` bytes (page aligned, as returned by
            // mmap) and `vec` has room for one byte per page of it.
            let rc = unsafe { libc::mincore(addr, map_len, vec.as_mut_ptr()) };
            let err = (rc != 0).then(io::Error::last_os_error);
            // SAFETY: unmapping exactly the mapping created above, which nothing else uses.
            unsafe { libc::munmap(addr, map_len) };
            if let Some(e) = err {
                return Err(e);
            }
            resident += vec.iter().filter(|&&b| b & 1 != 0).count() as u64;
            off += map_len as u64;
        }
        Ok(resident)
    }

    fn measure(path: &Path, file: &File) -> io::Result<(u64, u64, u64)> {
        let len = file
            .metadata()
            .map_err(|e| with_path(path, "stat", e))?
            .len();
        let ps = page_size();
        let resident = count_resident(file, len, ps).map_err(|e| with_path(path, "mincore", e))?;
        Ok((ps, len.div_ceil(ps), resident))
    }

    pub(super) fn residency(path: &Path) -> io::Result<CacheResidency> {
        let file = File::open(path).map_err(|e| with_path(path, "open", e))?;
        let (page_size, total_pages, r) = measure(path, &file)?;
        Ok(CacheResidency {
            page_size,
            total_pages,
            resident_before: r,
            resident_after: r,
        })
    }

    /// Writes back dirty pages so that DONTNEED can drop them. Best effort: a failure to sync
    /// is not an error (clean pages are still dropped).
    fn sync(path: &Path, file: &File) {
        match file.sync_data() {
            Ok(()) => {}
            Err(e) if matches!(e.raw_os_error(), Some(libc::EBADF) | Some(libc::EINVAL)) => {
                // Some systems refuse fdatasync on a read-only descriptor: retry read-write if
                // we may open it so; otherwise go on without syncing.
                if let Ok(rw) = std::fs::OpenOptions::new()
                    .read(true)
                    .write(true)
                    .open(path)
                {
                    let _ = rw.sync_data();
                }
            }
            Err(_) => {}
        }
    }

    pub(super) fn evict(path: &Path) -> io::Result<CacheResidency> {
        let file = File::open(path).map_err(|e| with_path(path, "open", e))?;
        let (page_size, total_pages, before) = measure(path, &file)?;
        sync(path, &file);
        // SAFETY: posix_fadvise only reads its integer arguments; `file` keeps the fd open.
        let rc = unsafe { libc::posix_fadvise(file.as_raw_fd(), 0, 0, libc::POSIX_FADV_DONTNEED) };
        if rc != 0 {
            return Err(with_path(
                path,
                "posix_fadvise(DONTNEED)",
                io::Error::from_raw_os_error(rc),
            ));
        }
        let (_, _, after) = measure(path, &file)?;
        Ok(CacheResidency {
            page_size,
            total_pages,
            resident_before: before,
            resident_after: after,
        })
    }
}

#[cfg(not(target_os = "linux"))]
mod imp {
    use super::CacheResidency;
    use std::io;
    use std::path::Path;

    fn unsupported(path: &Path) -> io::Error {
        io::Error::new(
            io::ErrorKind::Unsupported,
            format!(
                "{}: page-cache eviction and residency are only supported on Linux",
                path.display()
            ),
        )
    }
    pub(super) fn residency(path: &Path) -> io::Result<CacheResidency> {
        Err(unsupported(path))
    }
    pub(super) fn evict(path: &Path) -> io::Result<CacheResidency> {
        Err(unsupported(path))
    }
}
