//! Opening a store (a file or a URL) and running a one-frame render.

use std::path::Path;
use std::time::Instant;

use brickcast_render::Image;
use brickcast_store::{
    pagecache, CacheResidency, DirectFileStorage, FileStorage, HttpStorage, MmapChoice, Storage,
    Store, StoreError, ThrottledStorage,
};

use crate::cancel::CancelToken;
use crate::error::ExecError;
use crate::options::RenderOptions;
use crate::renderer::Renderer;
use crate::stats::RenderStats;

/// A store over any storage: a file, or a volume bricked in memory.
pub type AnyStore = Store<Box<dyn Storage>>;

/// How to read a store file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IoOptions {
    /// Evict the file from the page cache before rendering (fsync + `POSIX_FADV_DONTNEED`,
    /// checked with `mincore`).
    pub cold: bool,
    /// Read with `O_DIRECT`.
    pub direct: bool,
    /// Emulate a device of this many bytes per second.
    pub throttle: Option<u64>,
    /// Emulate this much latency per request.
    pub latency: Option<std::time::Duration>,
    /// Whether a local store file may be memory-mapped (bricks then read in place, without a
    /// copy): [`MmapChoice::never`] by default; setting [`MmapChoice::auto`] is the caller's
    /// promise that the file is not changed while open. Ignored with `direct`, `throttle` or
    /// `latency` (they emulate or bypass the page cache), over HTTP and for volumes bricked in
    /// memory.
    pub mmap: MmapChoice,
}

/// Reader threads used for a store over HTTP when none are given: each read waits out the
/// network's latency, so many more must be in flight than for a disk (docs/performance.md §
/// Stores over HTTP: at 20 ms, 32 readers make the data-driven mode 2.7–5.1x faster than 4).
pub const HTTP_READERS: usize = 32;

/// The reader threads to use for `input` when none are given: [`HTTP_READERS`] for a store
/// over HTTP, [`crate::DEFAULT_READERS`] otherwise.
pub fn default_readers(input: &Path) -> usize {
    match input.to_str() {
        Some(s) if brickcast_store::is_url(s) => HTTP_READERS,
        _ => crate::DEFAULT_READERS,
    }
}

/// Opens a store: a file, or a URL (`http://`, `https://`) read with range requests, with
/// the I/O options `io`; returns the page-cache residency when `io.cold` evicted the file.
/// Volume files (NIfTI, TIFF, …) are the request layer's (`brickcast_request::open_input`
/// bricks them in memory): the engine knows only stores.
pub fn open_store(
    path: &Path,
    io: &IoOptions,
) -> Result<(AnyStore, Option<CacheResidency>), ExecError> {
    let io_err = |e: std::io::Error| StoreError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let url = path.to_str().filter(|s| brickcast_store::is_url(s));
    let (storage, residency): (Box<dyn Storage>, _) = if let Some(url) = url {
        if io.cold || io.direct {
            return Err(ExecError::Invalid(format!(
                "{url}: --cold and --direct apply to local store files"
            )));
        }
        (Box::new(HttpStorage::open(url).map_err(io_err)?), None)
    } else {
        let residency = if io.cold {
            Some(pagecache::evict(path).map_err(io_err)?)
        } else {
            None
        };
        let file: Box<dyn Storage> = if io.direct {
            Box::new(DirectFileStorage::open(path).map_err(io_err)?)
        } else {
            // A throttled or delayed device must see every read: no mapping under emulation.
            let emulated = io.throttle.is_some() || io.latency.is_some();
            let mmap = if emulated {
                MmapChoice::never()
            } else {
                io.mmap
            };
            Box::new(FileStorage::open_with(path, mmap).map_err(io_err)?)
        };
        (file, residency)
    };
    let storage: Box<dyn Storage> = if io.throttle.is_some() || io.latency.is_some() {
        Box::new(ThrottledStorage::new(storage).with_params(io.throttle, io.latency))
    } else {
        storage
    };
    Ok((Store::from_storage(storage)?, residency))
}

/// Renders one frame of an open store as `opts` asks: a [`Renderer`] opened on (a cheap
/// clone of) `store` for this one frame. `started` is when the job began (so `total_s` and
/// `load_s` can include opening the store).
pub fn render<S: Storage>(
    store: &Store<S>,
    opts: &RenderOptions,
    started: Instant,
) -> Result<(Image, RenderStats), ExecError> {
    render_cancellable(store, opts, started, &CancelToken::new())
}

/// [`render`] that stops with [`ExecError::Interrupted`] soon after `cancel` is cancelled.
pub fn render_cancellable<S: Storage>(
    store: &Store<S>,
    opts: &RenderOptions,
    started: Instant,
    cancel: &CancelToken,
) -> Result<(Image, RenderStats), ExecError> {
    let renderer = Renderer::new(store.clone(), opts.session.clone())?;
    renderer.render_from(&opts.frame, cancel, started)
}
