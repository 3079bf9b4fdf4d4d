//! The brickcast brick store.
//!
//! A store is one file holding a volume cut into bricks of `K³` voxels, each stored with a halo
//! of voxels duplicated from its neighbours, so that a brick alone suffices to interpolate every
//! sample inside it. This crate has four roles:
//!
//! * **format** — [`Header`], [`LevelEntry`], [`IndexEntry`] and [`BrickGrid`] describe the
//!   file byte for byte (`docs/format.md`); [`Levels`] and [`LevelInfo`] its coarser levels;
//! * **writing** — [`write_store`] / [`write_store_file`] stream any [`VolumeSource`] into a
//!   store slab by slab, in bounded memory, and only rename a complete file into place;
//!   [`store_in_memory`] bricks one into memory and opens it (what rendering a volume file
//!   directly does);
//! * **reading** — [`Store`] checks header, index and per-brick checksums over any
//!   [`Storage`] (a file, memory, or a test double that fails on purpose);
//! * **inputs** — [`input`] reads raw, NRRD, NIfTI-1 and MetaImage volumes; [`Phantom`]
//!   generates a head phantom.
//!
//! ```
//! use brickcast_store::{store_in_memory, MemSource, VolumeMeta, VoxelType, WriteOptions};
//!
//! // A 5×4×3 u8 ramp, bricked with K = 4 into memory, then read back.
//! let meta = VolumeMeta { dims: [5, 4, 3], voxel_type: VoxelType::U8, spacing: [1.0; 3], origin: [0.0; 3] };
//! let voxels: Vec<u8> = (0..60).collect();
//! let store = store_in_memory("ramp".as_ref(), &mut MemSource::new(meta, voxels),
//!                             WriteOptions { brick: 4, halo: 1, ..WriteOptions::default() }).unwrap();
//! assert_eq!(store.grid().brick_count(), 2);
//! let b = store.read_brick(1).unwrap();
//! assert_eq!(b.voxel([4, 3, 2]), Some(59.0));
//! // 5×4×3 does not fit one 4³ brick: a coarser level of 3×2×2 voxels was added.
//! assert_eq!(store.level_count(), 2);
//! let coarse = store.level(1).unwrap();
//! assert_eq!(coarse.header().dims, [3, 2, 2]);
//! // Voxel (0,0,0) of level 1 averages x, y, z in {0, 1}: floor((0+1+5+6+20+21+25+26 + 4) / 8).
//! assert_eq!(coarse.read_brick(0).unwrap().voxel([0, 0, 0]), Some(13.0));
//! ```

mod atomic_file;
mod brick;
mod brick_source;
mod channels;
mod codec;
mod converted;
mod direct;
mod error;
mod faulty;
mod grid;
mod header;
#[cfg(feature = "http")]
pub mod http;
pub mod input;
mod level;
mod mapping;
mod output;
pub mod pagecache;
mod phantom;
mod read_stages;
mod reader;
mod region;
pub mod sample;
mod source;
mod source_store;
mod storage;
mod throttle;
mod voxel;
mod voxels;
mod writer;

pub use atomic_file::{creation_mode, remove_stale_partials, AtomicFile};
pub use brick::{Brick, BrickData, BrickError, CELL, MAX_BRICK_VOXELS};
pub use brick_source::{BrickRange, BrickSource, SourceLayout, SourceLevel};
pub use codec::{
    codec_known, codec_name, Compression, DecodeProblem, CODEC_LZ4, CODEC_PREFIX, CODEC_ZSTD,
    DEFAULT_ZSTD_LEVEL,
};
pub use converted::{Converted, SampleMeta, SampleSource};
pub use direct::{AlignedBuf, DirectFileStorage, DIRECT_ALIGN, MAX_DIRECT_REQUEST};
pub use error::{GeometryError, InputError, StoreError, WriteError};
pub use faulty::FaultyStorage;
pub use grid::{BrickBox, BrickGrid, MAX_BRICK, MAX_DIM, MAX_HALO, MIN_BRICK};
pub use header::{
    Header, IndexEntry, CODEC_MASK, CODEC_NONE, DATA_ALIGN, FLAG_CONSTANT, FLAG_NO_FINITE,
    FORMAT_VERSION, HEADER_BYTES, INDEX_ENTRY_BYTES, KNOWN_FLAGS, MAGIC, MAX_CHANNELS,
    MIN_FORMAT_VERSION, SINGLE_CHANNEL_VERSION,
};
#[cfg(feature = "http")]
pub use http::{is_url, HttpOptions, HttpStorage};
pub use level::{
    coarser, level_dims, level_offset, level_spacing, level_table, max_coarser_levels, LevelEntry,
    LevelInfo, Levels, LEVEL_ENTRY_BYTES, MAX_LEVELS,
};
pub use mapping::{Mapping, MmapChoice};
pub use output::{check_output, file_kind, OutputError, OutputProblem};
pub use pagecache::CacheResidency;
pub use phantom::Phantom;
pub use read_stages::{thread_cpu_time, ReadStages};
pub use reader::Store;
pub use region::RegionError;
pub use source::{MemSource, VolumeMeta, VolumeSource};
pub use storage::{FileStorage, MemStorage, Storage};
pub use throttle::{ThrottleStats, ThrottledStorage};
pub use voxel::{ValueStats, VoxelType};
pub use voxels::Voxels;
pub use writer::{
    memory_bound, memory_bound_channels, store_in_memory, store_in_memory_channels, write_store,
    write_store_channels, write_store_file, write_store_file_channels, WriteOptions, WriteSummary,
    DEFAULT_BRICK, DEFAULT_HALO,
};
