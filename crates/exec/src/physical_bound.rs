//! The physical bound of a frame: what no schedule can beat on this machine.
//!
//! A frame cannot finish before its rays are cast, nor before the bytes it reads have come off
//! the device. The **physical bound** is the larger of the two, each measured in the same run:
//!
//! - the **memory-resident render**: the same frame rendered conventionally with every brick
//!   it needs already in memory (the renderer's own cache, or loaded first and not timed):
//!   the `render_s` of [`Mode::Conventional`], median of [`BOUND_RUNS`] renders;
//! - the **read time**: the frame's `bytes_read` over the store's **sequential bandwidth**,
//!   the whole file read front to back in [`SEQUENTIAL_CHUNK`] requests into one reused
//!   buffer (what `dd bs=16M` measures), through the frame's own storage (so an emulated slow
//!   device or an HTTP store is measured as it is).
//!
//! The paper's "optimal bound" in [`RenderStats::bound_s`] is built from the frame's own busy
//! times and so hides any overhead the overlapped scheduler adds to rendering or to reading;
//! this one does not. Both are measured after the frame, with the page cache as the frame left
//! it: for a `--cold` frame the read time uses the warm bandwidth, so the bound is then an
//! under-estimate (the comparison is only meaningful on a warm cache or a throttled device).

use std::time::Instant;

use brickcast_store::{Storage, StoreError};
use serde::Serialize;

use crate::cancel::CancelToken;
use crate::error::ExecError;
use crate::frame::FrameRequest;
use crate::mode::Mode;
use crate::renderer::Renderer;

/// Memory-resident renders whose median is the render part of the bound.
pub const BOUND_RUNS: usize = 3;

/// Bytes per request of the sequential-bandwidth read.
pub const SEQUENTIAL_CHUNK: usize = 16 << 20;

/// The physical bound of one frame (module documentation). Times in seconds. Its fields
/// appear among the frame's stats (flattened into `--stats-json`).
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct PhysicalBound {
    /// Median `render_s` of [`BOUND_RUNS`] conventional renders from resident bricks.
    pub resident_render_s: f64,
    /// The store file's sequential read bandwidth, bytes per second.
    pub sequential_bytes_per_s: f64,
    /// The frame's bytes read at that bandwidth.
    pub sequential_read_s: f64,
    /// `max(resident_render_s, sequential_read_s)`.
    pub physical_bound_s: f64,
    /// The frame itself (its own mode) rendered once more right after the renders from memory,
    /// from the bricks the renderer's cache kept — all it needs when the memory is unbounded:
    /// the long-lived renderer's second frame. Median of [`BOUND_RUNS`] `total_s`.
    pub warm_frame_s: f64,
}

impl<S: Storage> Renderer<S> {
    /// Measures the physical bound of `frame` (module documentation), which read
    /// `bytes_read` bytes: renders it [`BOUND_RUNS`] times more, conventionally, and reads the
    /// whole store file once, then renders `frame` itself [`BOUND_RUNS`] times again from the
    /// cache ([`PhysicalBound::warm_frame_s`]). Takes a few times the frame's own time.
    pub fn physical_bound(
        &self,
        frame: &FrameRequest,
        bytes_read: u64,
        cancel: &CancelToken,
    ) -> Result<PhysicalBound, ExecError> {
        if self.store().source().is_some() {
            return Err(ExecError::Invalid(format!(
                "{}: --physical-bound measures a store file's sequential bandwidth; an image read \
                 in place has none (convert it to compare)",
                self.store().path().display()
            )));
        }
        let mut conventional = frame.clone();
        conventional.mode = Mode::Conventional;
        let mut renders = Vec::with_capacity(BOUND_RUNS);
        for _ in 0..BOUND_RUNS {
            renders.push(self.render(&conventional, cancel)?.1.render_s);
        }
        let resident_render_s = median(&mut renders);
        let mut warm = Vec::with_capacity(BOUND_RUNS);
        for _ in 0..BOUND_RUNS {
            warm.push(self.render(frame, cancel)?.1.total_s);
        }
        let warm_frame_s = median(&mut warm);
        let sequential_bytes_per_s =
            sequential_bandwidth(self.store().storage(), cancel).map_err(|source| {
                ExecError::Store(StoreError::Io {
                    path: self.store().path().to_path_buf(),
                    source,
                })
            })?;
        let sequential_read_s = bytes_read as f64 / sequential_bytes_per_s.max(1.0);
        Ok(PhysicalBound {
            resident_render_s,
            sequential_bytes_per_s,
            sequential_read_s,
            physical_bound_s: resident_render_s.max(sequential_read_s),
            warm_frame_s,
        })
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Reads all of `storage` front to back in [`SEQUENTIAL_CHUNK`] requests into one buffer;
/// returns bytes per second. Stops early (with what it measured) when `cancel` is set.
pub fn sequential_bandwidth(
    storage: &(impl Storage + ?Sized),
    cancel: &CancelToken,
) -> std::io::Result<f64> {
    let len = storage.len()?;
    let mut buf = vec![0u8; SEQUENTIAL_CHUNK.min(len as usize)];
    let t = Instant::now();
    let mut done = 0u64;
    while done < len && !cancel.is_cancelled() {
        let n = (len - done).min(buf.len() as u64) as usize;
        storage.read_exact_at(done, &mut buf[..n])?;
        done += n as u64;
    }
    Ok(done as f64 / t.elapsed().as_secs_f64().max(1e-9))
}

#[cfg(test)]
mod tests {
    use super::*;
    use brickcast_store::{MemStorage, ThrottledStorage};

    #[test]
    fn sequential_bandwidth_sees_a_throttled_device() {
        let storage = ThrottledStorage::new(MemStorage::new("t", vec![7u8; 4 << 20]))
            .with_params(Some(20_000_000), None);
        let bw = sequential_bandwidth(&storage, &CancelToken::new()).unwrap();
        // 4 MiB at 20 MB/s takes about 0.2 s: the measure follows the device, not memory.
        assert!(bw < 30e6 && bw > 5e6, "{bw}");
    }
}
