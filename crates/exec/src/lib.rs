//! brickcast execution: how bricks get from storage to the kernel, frame after frame.
//!
//! Roles:
//!
//! * **the renderer** — [`Renderer`] stays open on one store with the [`SessionOptions`]
//!   (memory budget, threads) and renders [`FrameRequest`]s one after another from a brick
//!   cache shared by all frames; [`CancelToken`] stops a frame;
//! * **jobs** — [`open_store`] opens a store (a file or a URL; volume files are the request
//!   layer's, `brickcast-request`, so the engine builds without any format crate); [`render`]
//!   renders one frame of a [`RenderOptions`] job (a session and its frame) through a
//!   renderer opened for it, and returns the image and [`RenderStats`];
//! * **orbits** — [`Orbit`] turns one request about an axis through the focus into N frames
//!   (turntables), and [`render_orbit`] renders them through one renderer (`orbit.rs`);
//! * **modes** — [`Mode::Data`] (rays wait on the brick they need next), [`Mode::Program`]
//!   (the renderer sweeps its rays) and [`Mode::Conventional`] (load, then render;
//!   [`load_all`]), all with the same kernel and the same images.
//!
//! The library holds no global state: thread pools belong to renderers.
//!
//! ```
//! use brickcast_store::*;
//! use brickcast_exec::{CancelToken, FrameRequest, Renderer, SessionOptions};
//!
//! let store = store_in_memory("phantom".as_ref(), &mut Phantom::new([32; 3], VoxelType::U8, 1),
//!                             WriteOptions::default()).unwrap();
//! let renderer = Renderer::new(store, SessionOptions::default()).unwrap();
//! let mut frame = FrameRequest::default();
//! frame.camera.width = 64;
//! frame.camera.height = 64;
//! let (image, stats) = renderer.render(&frame, &CancelToken::new()).unwrap();
//! assert_eq!(image.data.len(), 64 * 64);
//! assert_eq!(stats.bricks_read, stats.bricks);
//! // A second view reads nothing: every brick it needs is still resident.
//! frame.camera.view = [1.0, 1.0, 1.0];
//! let (_, stats) = renderer.render(&frame, &CancelToken::new()).unwrap();
//! assert_eq!(stats.bricks_read, 0);
//! assert!(stats.cache_hits > 0);
//! ```

mod buffer_pool;
mod byte_size;
mod cancel;
mod channels;
mod conventional;
mod data_driven;
mod error;
mod fetcher;
mod frame;
mod frame_context;
mod job;
mod mode;
mod occlusion;
mod options;
mod orbit;
pub mod order;
mod overlapped;
mod physical_bound;
mod program_driven;
mod renderer;
mod residency;
mod session;
mod stats;

pub use byte_size::{human_bytes, parse_byte_size};
pub use cancel::CancelToken;
pub use channels::{classifier, image_channels, shown_channels};
pub use conventional::{load_all, LOAD_CHUNK};
pub use error::{ExecError, ImageMemory};
pub use frame::ChannelTransfer;
pub use frame::{
    outside_sample_box, FrameRequest, LevelChoice, MAX_IMAGE_MEMORY, MIN_SHADING_HALO,
    OUTPUT_BYTES_PER_SAMPLE, RAY_STATE_BYTES,
};
pub use job::{
    default_readers, open_store, render, render_cancellable, AnyStore, IoOptions, HTTP_READERS,
};
pub use mode::Mode;
pub use options::RenderOptions;
pub use orbit::{orbit_requests, render_orbit, rotate, Orbit, OrbitAxis, OrbitError, OrbitFrame};
pub use order::{prefetch_order, PrefetchOrder};
pub use overlapped::minimum_budget;
pub use physical_bound::{sequential_bandwidth, PhysicalBound, BOUND_RUNS, SEQUENTIAL_CHUNK};
pub use renderer::pools::thread_pool;
pub use renderer::{chunk_share, sample_factor, Renderer, DEFAULT_CHUNK_CACHE};
pub use session::{SessionOptions, DEFAULT_READERS};
pub use stats::{PassStats, RenderStats};
