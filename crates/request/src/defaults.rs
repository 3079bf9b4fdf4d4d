//! [`StoreDefaults`]: what a store gives the frames that leave things to it — the histogram
//! and the automatic range, computed once when the store is opened.

use std::time::{Duration, Instant};

use brickcast_exec::FrameRequest;
use brickcast_store::{Header, Storage, Store, StoreError};
use serde::Serialize;

use crate::auto_range::{auto_range, AutoRange, RangeHints};
use crate::histogram::{store_histogram, Histogram};

/// A store's histogram and automatic range ([`crate::auto_range`]).
#[derive(Clone, Debug)]
pub struct StoreDefaults {
    pub histogram: Histogram,
    pub auto: AutoRange,
    /// How long the histogram and the range took.
    pub elapsed: Duration,
}

impl StoreDefaults {
    /// Reads `store`'s coarsest level and chooses the automatic range, with what the input's
    /// metadata says (`hints`).
    pub fn of<S: Storage>(store: &Store<S>, hints: &RangeHints) -> Result<Self, StoreError> {
        let started = Instant::now();
        let histogram = store_histogram(store)?;
        let auto = auto_range(&histogram, hints);
        Ok(StoreDefaults {
            histogram,
            auto,
            elapsed: started.elapsed(),
        })
    }

    /// The automatic range, what [`crate::FrameSpec::build_for`] takes.
    pub fn tf_range(&self) -> [f64; 2] {
        self.auto.range
    }

    /// What `info --json` and the viewer show: the display histogram, its range, the automatic
    /// range and the preset with its reason.
    pub fn summary(&self) -> DefaultsSummary {
        DefaultsSummary {
            histogram: self.histogram.display.clone(),
            histogram_range: self.histogram.range,
            histogram_level: self.histogram.level,
            tf_range: self.auto.range,
            tf_preset: self.auto.preset,
            tf_reason: self.auto.reason.clone(),
        }
    }
}

/// [`StoreDefaults::summary`].
#[derive(Clone, Debug, Serialize)]
pub struct DefaultsSummary {
    pub histogram: Vec<u64>,
    pub histogram_range: [f64; 2],
    pub histogram_level: u32,
    pub tf_range: [f64; 2],
    pub tf_preset: &'static str,
    pub tf_reason: String,
}

/// The range `frame` renders with on a store (or level) with header `h`: its own, else the
/// engine's default `[min(0, vmin), vmax]` — what `--stats-json`'s `tf_range` reports.
pub fn range_used(frame: &FrameRequest, h: &Header) -> [f64; 2] {
    let r = frame.range_for(h);
    [r.lo, r.hi]
}
