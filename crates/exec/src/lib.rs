//! brickcast execution: how bricks get from storage to the kernel.
//!
//! Roles:
//!
//! * **jobs** — [`open_any`] opens a store, or bricks an input volume in memory; [`render`]
//!   runs a [`RenderOptions`] request and returns the image and [`RenderStats`];
//! * **modes** — [`Mode::Conventional`] loads every brick with large sequential reads and then
//!   renders (the paper's load-and-render baseline; [`load_all`]).
//!
//! The library holds no global state: thread pools are built per job.
//!
//! ```
//! use std::time::Instant;
//! use brickcast_store::*;
//! use brickcast_exec::{render, RenderOptions};
//!
//! let store = store_in_memory("phantom".as_ref(), &mut Phantom::new([32; 3], VoxelType::U8, 1),
//!                             WriteOptions::default()).unwrap();
//! let mut opts = RenderOptions::default();
//! opts.camera.width = 64;
//! opts.camera.height = 64;
//! let (image, stats) = render(&store, &opts, Instant::now()).unwrap();
//! assert_eq!(image.data.len(), 64 * 64);
//! assert_eq!(stats.bricks_read, stats.bricks);
//! ```

mod conventional;
mod data_driven;
mod error;
mod fetcher;
mod job;
mod occlusion;
mod options;
pub mod order;
mod overlapped;
mod program_driven;
mod residency;
mod stats;

pub use conventional::{load_all, LOAD_CHUNK};
pub use error::ExecError;
pub use job::{
    is_volume_input, open_any, open_with, render, render_cancellable, thread_pool, AnyStore,
    IoOptions,
};
pub use options::{
    ImageMemory, Mode, RenderOptions, DEFAULT_READERS, MAX_IMAGE_MEMORY, MIN_SHADING_HALO,
    OUTPUT_BYTES_PER_SAMPLE, RAY_STATE_BYTES,
};
pub use order::{prefetch_order, PrefetchOrder};
pub use overlapped::{human_bytes, minimum_budget, ray_groups};
pub use stats::RenderStats;
