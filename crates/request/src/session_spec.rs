//! [`SessionSpec`]: a renderer's session and how its store is read, in names and numbers.

use std::path::Path;
use std::time::Duration;

use brickcast_exec::{IoOptions, SessionOptions};
use brickcast_store::MmapChoice;
use serde::{Deserialize, Serialize};

/// How a store file is read.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IoSpec {
    /// Evict the file from the page cache first.
    pub cold: bool,
    /// Read with `O_DIRECT`.
    pub direct: bool,
    /// Emulate a device of this many bytes per second.
    pub throttle: Option<u64>,
    /// Emulate this much latency per read.
    pub latency: Option<Duration>,
    /// Whether the front end asks for the store file to be memory-mapped (see
    /// [`mmap_wanted`] for when it then is).
    pub mmap: bool,
}

/// A renderer's session: its memory budget, threads and readers, and how it reads its store.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SessionSpec {
    /// Bytes of bricks the renderer may hold (none: unbounded).
    pub memory: Option<u64>,
    /// Render threads (0: every core).
    pub threads: usize,
    /// Prefetcher reader threads (none: [`brickcast_exec::default_readers`] of the input).
    pub readers: Option<usize>,
    /// A newly submitted frame cancels the running one (interactive front ends).
    pub supersede: bool,
    pub io: IoSpec,
}

impl SessionSpec {
    /// The engine's session options for a renderer on `input`.
    pub fn session(&self, input: &Path) -> SessionOptions {
        SessionOptions {
            memory: self.memory,
            threads: self.threads,
            readers: self
                .readers
                .unwrap_or_else(|| brickcast_exec::default_readers(input)),
            supersede: self.supersede,
        }
    }

    /// The engine's I/O options for `input`, with `mmap` as the caller's mapping (see
    /// [`mmap_wanted`]: the caller constructs it, as only it can promise what mapping needs).
    pub fn io_options(&self, mmap: MmapChoice) -> IoOptions {
        IoOptions {
            cold: self.io.cold,
            direct: self.io.direct,
            throttle: self.io.throttle,
            latency: self.io.latency,
            mmap,
        }
    }
}

/// Whether the store files `paths` should be memory-mapped for a session that asks for it
/// (`requested`) under `budget`: not when a file is larger than the budget (mapped pages count
/// in the process's resident memory, and the pages around the bricks read stay mapped:
/// docs/performance.md § Mapped bricks; under such a budget bricks are read into recycled
/// buffers, the cheap path without mapping). The one place that decides; constructing the
/// [`MmapChoice`] stays the caller's `unsafe` promise that the file is not changed in place.
pub fn mmap_wanted(requested: bool, budget: Option<u64>, paths: &[&Path]) -> bool {
    let larger =
        |p: &&Path| budget.is_some_and(|b| std::fs::metadata(p).is_ok_and(|m| m.len() > b));
    requested && !paths.iter().any(larger)
}
