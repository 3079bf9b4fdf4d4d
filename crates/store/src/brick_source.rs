//! Sources of bricks other than a store file: an image read where it lies (an OME-Zarr's
//! chunked arrays), each brick assembled on demand.
//!
//! A [`BrickSource`] fills one brick's padded box — core plus halo, x fastest, voxels outside
//! the volume replicated from its edge, exactly as the store writer lays a brick out — from
//! whatever holds the voxels. [`Store::from_source`](crate::Store::from_source) wraps one in a [`Store`](crate::Store), so the renderer,
//! its cache, its readers, levels and every front end treat it as they treat a store file:
//!
//! * the **levels** are the source's own ([`SourceLevel`]: dims, spacing, where voxel 0 sits),
//!   not the store's halving rule; brick size and halo are the same at every level;
//! * the **index** is made up: no file offsets or checksums (a source checks its own data),
//!   `length` the brick's decoded bytes, `min`/`max` the source's [`BrickRange`]s when it has
//!   them (an index computed beforehand) and otherwise unknown (−∞, +∞: such a brick is never
//!   skipped as transparent before it is read);
//! * **ranges learned**: every brick read has its exact range computed and kept
//!   ([`Store::brick_range`](crate::Store::brick_range)), so later frames skip it when it is transparent.
//!
//! Thread safety: a source is shared by the renderer's reader threads (`Send + Sync`); any
//! caching it does must be safe under concurrent `read_brick` calls.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::StoreError;
use crate::grid::BrickBox;
use crate::read_stages::ReadStages;
use crate::storage::Storage;
use crate::voxel::VoxelType;

/// One level of a source: its voxel grid in world space.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceLevel {
    /// Voxels per axis (x, y, z).
    pub dims: [u64; 3],
    /// World distance between neighbouring voxels per axis.
    pub spacing: [f64; 3],
    /// World position of voxel 0 relative to level 0's voxel 0: voxel `i` sits at
    /// `offset + i·spacing`.
    pub offset: [f64; 3],
}

/// The smallest and largest value of one brick's stored box, when known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrickRange {
    /// Smallest finite value (meaningless when `finite` is false).
    pub min: f64,
    /// Largest finite value (meaningless when `finite` is false).
    pub max: f64,
    /// Whether the box holds any finite voxel.
    pub finite: bool,
}

/// What a source is, fixed when it opens.
#[derive(Clone, Debug)]
pub struct SourceLayout {
    /// The image's path or URL, for messages.
    pub name: PathBuf,
    /// Type of the voxels the source delivers.
    pub voxel_type: VoxelType,
    /// Core voxels per brick axis (K).
    pub brick: u32,
    /// Voxels duplicated around the core.
    pub halo: u32,
    /// World position of level 0's voxel 0 as the image states it (informational, as a
    /// store's header origin).
    pub origin: [f64; 3],
    /// Smallest and largest finite value of level 0, what the default value range is made
    /// of (`docs/rendering.md`).
    pub value_range: [f64; 2],
    /// Level 0 first; at least one.
    pub levels: Vec<SourceLevel>,
    /// Per level, per brick (in the level's brick order): known ranges. `None`: nothing is
    /// known before reading. One channel only.
    pub ranges: Option<Vec<Vec<BrickRange>>>,
    /// A source of several channels (2 ..= [`crate::MAX_CHANNELS`]): each channel's value
    /// range over level 0, channel 0 first; its bricks hold one plane per channel, one after
    /// another, channel 0 first (as a store of several channels, `docs/format.md`
    /// § Channels). Empty: one channel.
    pub channel_ranges: Vec<[f64; 2]>,
}

/// Bricks assembled on demand by [`Store::read_brick_staged`](crate::Store::read_brick_staged) and the renderer's readers.
pub trait BrickSource: Send + Sync {
    /// Fills `out` (resized to the padded box's voxels × the type's size, times the channels
    /// of a source of several) with brick `brick` of level `level`: the little-endian voxels
    /// of `bbox`'s padded box, x fastest, positions outside the level clamped to its nearest
    /// voxel (one such plane per channel, channel 0 first). Returns the bytes fetched from storage
    /// to do so (0 when everything came from the source's cache). Time spent goes to
    /// `stages` (`read`: fetching; `decode`: decompressing and assembling).
    fn read_brick(
        &self,
        level: u32,
        brick: u64,
        bbox: &BrickBox,
        out: &mut Vec<u8>,
        stages: &mut ReadStages,
    ) -> Result<u64, StoreError>;

    /// How many bytes of decoded data the source may keep between calls (its chunk cache);
    /// the renderer sets it from the session's memory budget. The default keeps nothing.
    fn set_cache_budget(&self, _bytes: u64) {}

    /// Bytes of decoded data the source keeps now.
    fn cached_bytes(&self) -> u64 {
        0
    }

    /// Bytes fetched from storage since the source opened.
    fn bytes_fetched(&self) -> u64 {
        0
    }

    /// Warnings found when the source opened (an index ignored, a default range guessed),
    /// for the front ends to print.
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
}

/// The storage of a source-backed store: it has a name and no bytes (bricks come from the
/// source, never from `read_exact_at`).
pub(crate) struct SourceStorage {
    pub name: PathBuf,
}

impl Storage for SourceStorage {
    fn name(&self) -> &Path {
        &self.name
    }
    fn len(&self) -> io::Result<u64> {
        Ok(0)
    }
    fn read_exact_at(&self, _offset: u64, _buf: &mut [u8]) -> io::Result<()> {
        Err(io::Error::new(
            io::ErrorKind::Unsupported,
            "an image read in place has no store bytes",
        ))
    }
}

/// Ranges learned from bricks read, two `f64`s per brick as bits (NaN: not yet known; a
/// brick without finite voxels records `+∞, −∞`).
pub(crate) struct Learned {
    bits: Vec<AtomicU64>,
}

const UNKNOWN: u64 = f64::NAN.to_bits();

impl Learned {
    pub fn new(bricks: usize) -> Learned {
        Learned {
            bits: (0..2 * bricks).map(|_| AtomicU64::new(UNKNOWN)).collect(),
        }
    }

    /// Records brick `i`'s range (relaxed: a reader of a stale value sees "unknown", which
    /// only skips less).
    pub fn set(&self, i: usize, r: BrickRange) {
        let (lo, hi) = if r.finite {
            (r.min, r.max)
        } else {
            (f64::INFINITY, f64::NEG_INFINITY)
        };
        self.bits[2 * i].store(lo.to_bits(), Ordering::Relaxed);
        self.bits[2 * i + 1].store(hi.to_bits(), Ordering::Relaxed);
    }

    /// Brick `i`'s range if it has been read.
    pub fn get(&self, i: usize) -> Option<BrickRange> {
        let lo = f64::from_bits(self.bits[2 * i].load(Ordering::Relaxed));
        let hi = f64::from_bits(self.bits[2 * i + 1].load(Ordering::Relaxed));
        if lo.is_nan() || hi.is_nan() {
            return None;
        }
        Some(if lo > hi {
            BrickRange {
                min: 0.0,
                max: 0.0,
                finite: false,
            }
        } else {
            BrickRange {
                min: lo,
                max: hi,
                finite: true,
            }
        })
    }
}
