//! Read-only memory mappings of store files, and the opt-in that permits them.
//!
//! Mapping a page-cached store and reading bricks in place costs the CPU far less than copying
//! them into fresh memory (docs/performance.md § The I/O path's CPU cost, stage by stage), but
//! it is only sound while nobody modifies or truncates the file: the mapped bytes would change
//! under the `&[T]` the renderer reads, and a truncated file's pages fault with `SIGBUS`. As in
//! ripgrep's `grep-searcher`, the library therefore offers no safe way to map: the caller opts
//! in with the `unsafe` [`MmapChoice::auto`], stating that the file stays as it is.

use std::fmt;
use std::fs::File;
use std::sync::{Arc, OnceLock};

/// Whether [`crate::FileStorage::open_with`] may memory-map a store file: [`MmapChoice::never`]
/// (the default) or, on the caller's promise that the file is not changed while open,
/// [`MmapChoice::auto`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MmapChoice {
    auto: bool,
}

impl MmapChoice {
    /// Never map: every brick is read with `pread` into memory of its own.
    pub fn never() -> MmapChoice {
        MmapChoice { auto: false }
    }

    /// Map store files read-only where possible (a non-empty local file, a little-endian
    /// machine, a mapping the system grants), reading bricks in place; otherwise read as
    /// [`MmapChoice::never`] does.
    ///
    /// # Safety
    ///
    /// Every file opened with this choice must not be modified or truncated, by this process
    /// or another, while it is open (while any [`crate::Store`] or brick read from it lives):
    /// bricks read from a mapping are views of the file's pages, so a change would alter
    /// voxels behind shared references, and a truncation makes reading them fault (`SIGBUS`).
    /// brickcast's own writers never change a store in place (they write a new file and rename
    /// it over the old one, which leaves an open mapping on the old file's data).
    pub unsafe fn auto() -> MmapChoice {
        MmapChoice { auto: true }
    }

    /// Whether this choice permits mapping.
    pub fn is_auto(&self) -> bool {
        self.auto
    }

    /// A read-only shared mapping of the whole of `file`, if this choice permits it and the
    /// system grants it; `None` otherwise (the caller then reads with `pread`).
    pub(crate) fn map(&self, file: &File) -> Option<Arc<Mapping>> {
        // Voxels are stored little-endian: a big-endian machine must decode them.
        if !self.auto || cfg!(target_endian = "big") {
            return None;
        }
        let len = file.metadata().ok()?.len();
        if len == 0 || usize::try_from(len).is_err() {
            return None;
        }
        // SAFETY: the mapping is read-only (`PROT_READ`, `MAP_SHARED`), and whoever made this
        // choice with `MmapChoice::auto` promised that the file is neither modified nor
        // truncated while it is open, so the mapped bytes stay the file's and stay readable.
        let map = unsafe { memmap2::MmapOptions::new().map(file) }.ok()?;
        // No access advice: `MADV_RANDOM` made the mapped path slower on a warm page cache
        // (0.107 against 0.099 core-s/GB, `brickcast bench io`) and `MADV_SEQUENTIAL` does
        // not describe the readers' order; the default keeps the kernel's read-ahead for
        // cold files.
        Some(Arc::new(Mapping { map }))
    }
}

/// A read-only shared mapping of a whole store file (made only through [`MmapChoice::auto`]).
pub struct Mapping {
    map: memmap2::Mmap,
}

impl fmt::Debug for Mapping {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Mapping")
            .field("len", &self.map.len())
            .finish()
    }
}

/// The system's page size (4096 where it cannot be asked).
fn page_size() -> usize {
    static PAGE: OnceLock<usize> = OnceLock::new();
    *PAGE.get_or_init(|| {
        #[cfg(unix)]
        {
            // SAFETY: sysconf only reads a system constant.
            let p = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
            if p > 0 {
                return p as usize;
            }
        }
        4096
    })
}

impl Mapping {
    /// The file's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.map
    }

    /// Length of the mapping in bytes.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// Whether the mapping is empty (never: empty files are not mapped).
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// Drops this process's page-table entries for the pages lying wholly inside
    /// `start..start + len` (the bytes of a brick no longer used), so that resident memory
    /// follows the bricks in use rather than every page ever read. The page cache keeps the
    /// file's pages; a later access maps them again.
    pub(crate) fn release(&self, start: usize, len: usize) {
        #[cfg(unix)]
        {
            let page = page_size();
            let first = start.div_ceil(page) * page;
            let end = (start.saturating_add(len).min(self.map.len()) / page) * page;
            if end > first {
                // SAFETY: `MADV_DONTNEED` on a read-only shared file mapping only drops page-
                // table entries: a later access refaults the same file bytes from the page
                // cache (the file is not modified while open: `MmapChoice::auto`'s contract),
                // so every slice over the mapping keeps reading what it read before. The range
                // is page-aligned (the mapping starts on a page) and inside the mapping.
                // Failure only leaves the pages mapped.
                let _ = unsafe {
                    self.map.unchecked_advise_range(
                        memmap2::UncheckedAdvice::DontNeed,
                        first,
                        end - first,
                    )
                };
            }
        }
        #[cfg(not(unix))]
        let _ = (start, len);
    }
}
