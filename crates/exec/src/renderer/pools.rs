//! The thread pools a renderer owns: render threads and the prefetcher's reader threads.

use crate::error::ExecError;

/// A rayon pool of `threads` render threads (named `brickcast-render-N`), as every render job
/// builds one: the library holds no global pool, so a caller that drives the kernel itself
/// (e.g. `render_resident` on resident bricks) installs its work in one of these.
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool, ExecError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("brickcast-render-{i}"))
        .build()
        .map_err(|e| ExecError::Threads {
            threads,
            what: e.to_string(),
        })
}

/// A pool of `readers` reader threads (the prefetcher's readers run as its tasks).
pub fn reader_pool(readers: usize) -> Result<rayon::ThreadPool, ExecError> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(readers.max(1))
        .thread_name(|i| format!("brickcast-reader-{i}"))
        .build()
        .map_err(|e| ExecError::Threads {
            threads: readers,
            what: e.to_string(),
        })
}
