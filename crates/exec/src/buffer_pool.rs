//! Voxel buffers of evicted bricks, handed back to the readers to decode new bricks into.
//!
//! Decoded bricks are the renderer's largest and most frequent allocations. Under a memory
//! budget every read replaces an evicted brick; freeing one buffer on the scheduler thread
//! while a reader allocates the next in its own allocator arena makes resident memory grow
//! well past the budget (measured: about 80 MiB over a 36-frame turntable), and fresh pages
//! are slow to touch. Recycling the buffers avoids both.

use std::sync::{Arc, Mutex};

use brickcast_store::{Brick, BrickData};

/// A small, bounded stack of spare voxel buffers. Thread-safe.
#[derive(Debug)]
pub(crate) struct BufferPool {
    bufs: Mutex<Vec<BrickData>>,
    max: usize,
}

impl BufferPool {
    /// A pool keeping at most `max` buffers (the rest are freed).
    pub fn new(max: usize) -> BufferPool {
        BufferPool {
            bufs: Mutex::new(Vec::new()),
            max,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<BrickData>> {
        self.bufs.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A spare buffer, if any.
    pub fn take(&self) -> Option<BrickData> {
        self.lock().pop()
    }

    /// Keeps the voxels of an evicted brick for reuse, if nothing else holds the brick and
    /// they are memory of their own (a view of a mapped store is let go, releasing its pages).
    pub fn recycle(&self, brick: Arc<Brick>) {
        if let Ok(b) = Arc::try_unwrap(brick) {
            if b.data().is_mapped() {
                return;
            }
            let mut bufs = self.lock();
            if bufs.len() < self.max {
                bufs.push(b.into_data());
            }
        }
    }
}
