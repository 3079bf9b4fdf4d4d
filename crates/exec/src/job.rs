//! Opening what the user names (a store, or a volume to brick in memory) and running a render.

use std::io::Cursor;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use brickcast_render::Image;
use brickcast_store::input::{self, InputFormat, RawOptions};
use brickcast_store::{write_store, MemStorage, Storage, Store, StoreError, WriteOptions, MAGIC};

use crate::conventional;
use crate::error::ExecError;
use crate::options::{Mode, RenderOptions};
use crate::stats::RenderStats;

/// A store over any storage: a file, or a volume bricked in memory.
pub type AnyStore = Store<Box<dyn Storage>>;

/// Whether `path` should be read as an input volume rather than a store: a recognised volume
/// extension, or raw options given, and no store magic.
pub fn is_volume_input(path: &Path, raw: &RawOptions) -> bool {
    let mut magic = [0u8; 8];
    let has_magic = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic))
        .is_ok()
        && magic == MAGIC;
    !has_magic && (InputFormat::from_path(path) != InputFormat::Raw || raw.dims.is_some())
}

/// Opens a store file, or reads a volume file and bricks it in memory with `write`.
pub fn open_any(path: &Path, raw: &RawOptions, write: WriteOptions) -> Result<AnyStore, ExecError> {
    if is_volume_input(path, raw) {
        let mut src = input::open(path, raw)?;
        let mut out = Cursor::new(Vec::new());
        write_store(
            &mut out,
            path,
            &mut src,
            write,
            &mut |_, _| {},
            &AtomicBool::new(false),
        )?;
        let storage: Box<dyn Storage> = Box::new(MemStorage::new(path, out.into_inner()));
        Ok(Store::from_storage(storage)?)
    } else {
        let file = brickcast_store::FileStorage::open(path).map_err(|e| StoreError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        let storage: Box<dyn Storage> = Box::new(file);
        Ok(Store::from_storage(storage)?)
    }
}

/// Renders an open store as `opts` asks, on `opts.threads` threads. `started` is when the job
/// began (so `total_s` and `load_s` can include opening the store).
pub fn render<S: Storage>(
    store: &Store<S>,
    opts: &RenderOptions,
    started: Instant,
) -> Result<(Image, RenderStats), ExecError> {
    let threads = opts.thread_count();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("brickcast-render-{i}"))
        .build()
        .map_err(|e| ExecError::Threads {
            threads,
            what: e.to_string(),
        })?;
    pool.install(|| match opts.mode {
        Mode::Conventional => conventional::render(store, opts, started),
    })
}
