//! What a long-lived renderer keeps for its lifetime: memory for bricks and threads.

/// Options fixed when a [`crate::Renderer`] opens: how much memory its bricks may take and
/// how many threads render and read. A plain value.
/// Reader threads used when none are given: enough to keep a few reads in flight.
pub const DEFAULT_READERS: usize = 4;

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SessionOptions {
    /// Bytes that bricks may occupy, across frames (the brick cache included); `None`:
    /// unbounded (every brick read stays). At least the largest brick of the store.
    pub memory: Option<u64>,
    /// Render threads; 0 uses every core.
    pub threads: usize,
    /// Reader threads of the prefetcher.
    pub readers: usize,
    /// A frame submitted while another runs cancels the running one (newest wins); with
    /// `false` frames simply run one after another.
    pub supersede: bool,
}

impl Default for SessionOptions {
    fn default() -> Self {
        SessionOptions {
            memory: None,
            threads: 0,
            readers: DEFAULT_READERS,
            supersede: true,
        }
    }
}

impl SessionOptions {
    /// Render threads to use: `threads`, or every available core for 0.
    pub fn thread_count(&self) -> usize {
        if self.threads > 0 {
            self.threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        }
    }

    /// The brick budget in bytes (`u64::MAX` when unbounded).
    pub fn budget(&self) -> u64 {
        self.memory.unwrap_or(u64::MAX)
    }
}
