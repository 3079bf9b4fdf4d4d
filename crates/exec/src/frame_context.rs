//! Everything one frame needs, resolved before its first read: the level's store, the view,
//! the classifier, the session's threads and budget, and the bricks carried over.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use brickcast_render::{Classifier, KernelOptions, Tracked, View};
use brickcast_store::{Brick, Storage, Store};

use crate::buffer_pool::BufferPool;
use crate::frame::FrameRequest;

/// A frame being rendered (built by [`crate::Renderer`]; the modes take it).
pub(crate) struct FrameContext<'a, S: Storage> {
    /// The level rendered (a view of the store at that level).
    pub store: &'a Store<S>,
    pub frame: &'a FrameRequest,
    pub level: u32,
    pub view: View,
    pub classifier: Classifier,
    pub kernel: KernelOptions,
    /// Render threads (the size of the pool the frame runs in).
    pub threads: usize,
    /// Reader tasks of the prefetcher, on `reader_pool`.
    pub readers: usize,
    pub reader_pool: &'a rayon::ThreadPool,
    /// Bytes this frame's bricks may occupy (what the cache keeps of other levels is already
    /// subtracted; `u64::MAX` when unbounded).
    pub budget: u64,
    /// The session's budget as asked for (`None`: unbounded), for the stats.
    pub memory: Option<u64>,
    pub started: Instant,
    pub cancel: &'a AtomicBool,
    /// Buffers the data-driven mode reuses from frame to frame (fresh memory is slow to
    /// touch); the frame holds the renderer's frame lock, so nothing else uses them.
    pub scratch: &'a Mutex<DataScratch>,
    /// Voxel buffers of evicted bricks, for the readers to decode into.
    pub pool: Arc<BufferPool>,
}

/// The data-driven mode's per-ray buffers, kept between frames.
#[derive(Debug, Default)]
pub(crate) struct DataScratch {
    /// One ray of the current group per slot, in the group's pixel order (the group lists only
    /// the pixels whose rays may take a sample).
    pub slots: Vec<Tracked>,
    /// The slots of the rays waiting on each brick.
    pub queues: Vec<Vec<u32>>,
    /// For each pixel, its slot in the current group (`u32::MAX`: not in the group).
    pub slot_of: Vec<u32>,
}

/// What a mode returns: the image and stats (or why not), and every brick resident at the end
/// (carried over to the next frame; on failure too, so a cancelled frame's reads are kept).
pub(crate) struct FrameOutcome {
    pub result: Result<(brickcast_render::Image, crate::stats::RenderStats), crate::ExecError>,
    pub bricks: Vec<Option<Arc<Brick>>>,
}
