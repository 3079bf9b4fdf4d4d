//! The cold measurements of Tables 2, 5 and 6: a load pass with no rendering, and a render
//! with one option changed.

use std::path::Path;
use std::time::Instant;

use brickcast_exec::RenderStats;
use brickcast_exec::{open_store, prefetch_order, render, IoOptions, PrefetchOrder, RenderOptions};
use brickcast_render::Camera;
use brickcast_store::{pagecache, Store};

use crate::BenchError;

/// One cold load pass (Table 2).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct LoadPass {
    /// Open the store, then read, verify and decode every brick.
    pub total_s: f64,
    /// Open the store and read the first brick of the order (the start-up overhead).
    pub first_s: f64,
    pub bytes: u64,
    pub reads: u64,
    /// Page-cache residency of the store file after eviction, in percent.
    pub resident_after_percent: f64,
}

/// Evicts `path` from the page cache, then opens it (with `io`'s throttle and latency) and
/// reads every brick, one at a time on this thread, in the prefetch order `order` for
/// `camera` — the prefetcher's reads with no rendering. The order is computed before the
/// clock starts.
pub fn load_pass(
    path: &Path,
    camera: &Camera,
    order: PrefetchOrder,
    io: &IoOptions,
) -> Result<LoadPass, BenchError> {
    let ids = {
        let store = Store::open(path)?;
        let h = store.header();
        let view = camera.view(h.dims, h.spacing)?;
        prefetch_order(order, store.grid(), &view)
    };
    let residency = pagecache::evict(path).map_err(BenchError::io(path))?;
    let io = IoOptions {
        cold: false,
        ..io.clone()
    };
    let t = Instant::now();
    let (store, _) = open_store(path, &io)?;
    let mut buf = Vec::new();
    let mut first_s = None;
    let mut bytes = 0;
    for &i in &ids {
        let b = store.read_brick_buffered(i, &mut buf)?;
        std::hint::black_box(&b);
        bytes += buf.len() as u64;
        if first_s.is_none() {
            first_s = Some(t.elapsed().as_secs_f64());
        }
    }
    Ok(LoadPass {
        total_s: t.elapsed().as_secs_f64(),
        first_s: first_s.unwrap_or(0.0),
        bytes,
        reads: ids.len() as u64,
        resident_after_percent: residency.after_percent(),
    })
}

/// Evicts `path`, opens it with `io` (throttle, latency) and renders it with `opts`; the
/// clock starts before opening, as in `brickcast render --cold`.
pub fn cold_render(
    path: &Path,
    opts: &RenderOptions,
    io: &IoOptions,
) -> Result<RenderStats, BenchError> {
    let io = IoOptions {
        cold: true,
        ..io.clone()
    };
    let started = Instant::now();
    let (store, _) = open_store(path, &io)?;
    let (_, stats) = render(&store, opts, started)?;
    Ok(stats)
}
