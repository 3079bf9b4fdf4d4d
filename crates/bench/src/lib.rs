//! brickcast benchmarks: everything behind `brickcast bench …`.
//!
//! Roles:
//!
//! * **datasets** — [`datasets`] finds the shared data (`../shared/data` and its
//!   `volumes.json`), opens benchmark volumes by name (`cthead`, `embryo`, any other shared
//!   volume, or a generated `phantomN`) and makes or reuses their stores;
//! * **kernel** — [`kernel::run`] measures memory-resident ray casting (`bench kernel`);
//! * **end to end** — [`e2e::run`] measures cold renders of every mode against the paper's
//!   optimal bound (`bench e2e`);
//! * **the renderer** — [`session::run`] measures the long-lived renderer on a large store:
//!   a turntable against the memory-resident render, memory under a budget, the first
//!   progressive image from a cold store, cancel latency (`bench session`);
//! * **the I/O path's CPU cost** — [`io_cost::run`] times read, CRC and decode of every brick
//!   from the page cache, in core-seconds per GB (`bench io`);
//! * **the paper** — [`paper::run`] regenerates the paper's Tables 1–6 (`bench paper`):
//!   measurements, raw results (JSON, CSV), plots (SVG) and the report with verdicts.
//!
//! Every run takes a plain, typed options struct; the binary only parses arguments into one.
//! Results are printed to the writer the caller passes; notes on preparing stores go to
//! standard error.

pub mod datasets;
pub mod e2e;
mod error;
mod format;
pub mod in_place;
pub mod io_cost;
pub mod kernel;
pub mod machine;
mod output;
pub mod paper;
pub mod session;
mod summary;
#[cfg(test)]
mod test_data;

pub use error::BenchError;
pub use summary::Summary;
