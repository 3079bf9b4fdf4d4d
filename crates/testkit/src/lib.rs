//! Test support for the brickcast workspace: what the tests of every crate share, one concept
//! per module. A dev-dependency only (`publish = false`); it depends on `brickcast-store` alone,
//! so that the render and exec crates' unit tests can use it too (the store crate's own unit
//! tests cannot: that would be a dependency cycle).
//!
//! * [`rng`] — [`Rng`], the one seeded generator (splitmix64): a case is reproducible from its
//!   seed.
//! * [`volume`] — [`RawVolume`], the volume builder: typed voxels (u8, u16, i16, f32) from a
//!   function of `(x, y, z)` or from a random [`Content`] kind, as a [`VolumeMeta`] plus
//!   little-endian bytes.
//! * [`levels`] — an independent implementation of the multiresolution level rule
//!   (`docs/format.md` § Levels), voxel by voxel, for the store's level tests and the exec
//!   crate's reference renderer.
//! * [`store`] — in-memory stores of a volume, through [`brickcast_store::store_in_memory`]
//!   (what rendering a volume file directly does).
//! * [`http`] — [`http::RangeServer`], a tiny HTTP/1.1 server of range requests on
//!   127.0.0.1 that can add latency and fail on purpose (the tests of stores over HTTP).
//! * [`shared`] — the locator of the shared data sets (`../shared/data`, a sibling of the
//!   workspace, listed in `volumes.json`): a test that needs them skips with a printed
//!   `skipped: …` line when they are absent, and fails instead when the environment variable
//!   `CI` is set (non-empty), so that CI never passes without having run it.
//! * [`untested`] — [`not_tested`]: what a test could not check on this machine (a kernel,
//!   ffmpeg, `O_DIRECT`), printed in CI's output and failing under CI where CI must have it.
//!
//! ```
//! use brickcast_store::VoxelType;
//! use brickcast_testkit::{Content, RawVolume, Rng};
//!
//! // A 6×5×4 u16 ramp along x, and a random volume of mostly empty shapes.
//! let ramp = RawVolume::from_fn([6, 5, 4], |[x, _, _]| (x * 100) as u16);
//! assert_eq!(ramp.value(5), 500.0);
//! let shapes = RawVolume::random([9, 8, 7], VoxelType::F32, Content::Shapes, 42);
//! let store = shapes.store(4, 1);
//! assert_eq!(store.grid().brick_count(), 3 * 2 * 2);
//! assert!(Rng::new(1).unit() < 1.0);
//! ```
//!
//! [`VolumeMeta`]: brickcast_store::VolumeMeta

pub mod bricks;
pub mod errors;
pub mod http;
pub mod levels;
pub mod rng;
pub mod shared;
pub mod store;
pub mod untested;
pub mod volume;

pub use errors::one_line_error;
pub use rng::Rng;
pub use shared::{
    shared_data_dir, shared_data_or_skip, shared_datasets_or_skip, shared_files_or_skip, Dataset,
};
pub use store::{memory_store, store_bytes};
pub use untested::{not_tested, Expected};
pub use volume::{put_value, type_range, Content, RawVolume, Voxel, CONTENTS, VOXEL_TYPES};
