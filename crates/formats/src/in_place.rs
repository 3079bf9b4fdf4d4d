//! OME-Zarr images rendered where they lie: a [`Store`] over the image's chunked arrays
//! ([`ZarrBricks`]), its sidecar index found and checked, the default value range decided;
//! and `brickcast index`, which computes that index in one streaming pass.
//!
//! The value range a render defaults to (`docs/rendering.md` § Value range) is the data's:
//! from the index when there is one (level 0's smallest and largest finite value, what a
//! converted store's header records, so that default images are bit-identical to the
//! converted store's). Without an index it is the coarsest level's range, read at open when
//! that level holds at most [`RANGE_SCAN_BYTES`] (a note says so: coarser levels are averages,
//! so the range can be narrower than level 0's); an integer image without such a level takes
//! its type's range, and a float image without one is refused (its range is unknown).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use brickcast_store::{
    AtomicFile, BrickRange, BrickSource, InputError, ReadStages, Storage, Store, StoreError,
    VoxelType,
};

use crate::bcindex::{index_locations, BrickIndex, Selection};
use crate::zarr::{InPlaceOptions, ZarrBricks};

/// The largest coarsest level (decoded bytes) read at open to find the default value range of
/// an image without an index (256 MiB).
pub const RANGE_SCAN_BYTES: u64 = 256 << 20;

/// Chunk cache while computing an index: enough for a z-slab of chunks of most images.
pub const INDEX_CHUNK_CACHE: u64 = 2 << 30;

/// Why an image could not be opened in place or indexed.
#[derive(Debug, thiserror::Error)]
pub enum InPlaceError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Store(#[from] StoreError),
    /// `brickcast index` was interrupted (nothing was written).
    #[error("interrupted")]
    Interrupted,
}

/// Which channels of an image with a channel axis make the store ([`OpenOptions::channels`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Channels {
    /// Every channel, 0 first (at most [`brickcast_store::MAX_CHANNELS`]).
    All,
    /// These, in this order (each once).
    These(Vec<u64>),
}

/// How to open an image in place.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenOptions {
    /// The bricks' geometry (the index must have been made with the same).
    pub brick: u32,
    pub halo: u32,
    /// Dataset N of the multiscale is level 0 (`--zarr-level`).
    pub first_level: u32,
    pub channel: Option<u64>,
    pub time: Option<u64>,
    /// Replaces the image's level-0 spacing (`--spacing`); coarser levels keep their ratios.
    pub spacing: Option<[f64; 3]>,
    /// An index at this path instead of the usual places ([`index_locations`]).
    pub index: Option<PathBuf>,
    /// Do not look for an index.
    pub no_index: bool,
    /// Several channels in one store (`--channels all|C,C,…`; docs/format.md § Channels):
    /// each channel's bricks a plane of the store's (`crate::in_place_channels`). `None`:
    /// one channel, [`OpenOptions::channel`].
    pub channels: Option<Channels>,
}

impl Default for OpenOptions {
    fn default() -> Self {
        let w = brickcast_store::WriteOptions::default();
        OpenOptions {
            brick: w.brick,
            halo: w.halo,
            first_level: 0,
            channel: None,
            time: None,
            spacing: None,
            index: None,
            no_index: false,
            channels: None,
        }
    }
}

impl OpenOptions {
    fn selection(&self) -> Selection {
        Selection {
            first_level: self.first_level,
            channel: self.channel.unwrap_or(0),
            time: self.time.unwrap_or(0),
        }
    }

    fn zarr(&self) -> InPlaceOptions {
        InPlaceOptions {
            brick: self.brick,
            halo: self.halo,
            first_level: self.first_level,
            channel: self.channel,
            time: self.time,
            spacing: self.spacing,
        }
    }
}

/// Whether `path` is an image that is rendered in place: a local Zarr directory (an OME-Zarr
/// image or a plain array), or a URL whose path ends in `.zarr` (`x.ome.zarr`, `x.zarr/`).
pub fn is_in_place(path: &Path) -> bool {
    match path.to_str() {
        Some(s) if brickcast_store::is_url(s) => {
            let s = s.split(['?', '#']).next().unwrap_or(s);
            s.trim_end_matches('/')
                .to_ascii_lowercase()
                .ends_with(".zarr")
        }
        _ => path.is_dir() && crate::detect(path) == Some(crate::InputKind::Zarr),
    }
}

pub(crate) fn open_bricks(path: &Path, opts: &OpenOptions) -> Result<ZarrBricks, InputError> {
    match path.to_str() {
        Some(s) if brickcast_store::is_url(s) => ZarrBricks::open_url(
            s,
            &opts.zarr(),
            brickcast_store::http::HttpOptions::default(),
        ),
        _ => ZarrBricks::open(path, &opts.zarr()),
    }
}

/// The bricks of an image with the notes its opening produced.
struct Noted {
    inner: Arc<ZarrBricks>,
    notes: Vec<String>,
}

impl BrickSource for Noted {
    fn read_brick(
        &self,
        level: u32,
        brick: u64,
        bbox: &brickcast_store::BrickBox,
        out: &mut Vec<u8>,
        stages: &mut ReadStages,
    ) -> Result<u64, StoreError> {
        self.inner.read_brick(level, brick, bbox, out, stages)
    }
    fn set_cache_budget(&self, bytes: u64) {
        self.inner.set_cache_budget(bytes)
    }
    fn cached_bytes(&self) -> u64 {
        self.inner.cached_bytes()
    }
    fn bytes_fetched(&self) -> u64 {
        self.inner.bytes_fetched()
    }
    fn notes(&self) -> Vec<String> {
        let mut n = self.inner.notes();
        n.extend(self.notes.iter().cloned());
        n
    }
}

/// The index that applies to `bricks`, if one is found and matches; a found index that does
/// not match (or cannot be read) adds a note saying why it is ignored.
pub(crate) fn find_index(
    path: &Path,
    bricks: &ZarrBricks,
    opts: &OpenOptions,
    notes: &mut Vec<String>,
) -> Option<BrickIndex> {
    if opts.no_index {
        return None;
    }
    let image = path.to_string_lossy();
    let candidates = match &opts.index {
        Some(p) => vec![p.clone()],
        None => index_locations(&image, opts.selection()),
    };
    let layout = bricks.layout();
    for file in candidates {
        let Ok(bytes) = std::fs::read(&file) else {
            if opts.index.is_some() {
                notes.push(format!("{}: cannot be read: index ignored", file.display()));
            }
            continue;
        };
        let ignored = |why: String| {
            format!(
                "{}: {why}: index ignored (run `brickcast index {image}` again)",
                file.display()
            )
        };
        let index = match BrickIndex::decode(&bytes) {
            Ok(i) => i,
            Err(e) => {
                notes.push(ignored(e));
                continue;
            }
        };
        let why = if (index.brick, index.halo) != (opts.brick, opts.halo) {
            Some(format!(
                "made for bricks of {}³ with halo {}, not {}³ with halo {}",
                index.brick, index.halo, opts.brick, opts.halo
            ))
        } else if index.voxel_type != layout.voxel_type || index.fingerprint != bricks.fingerprint()
        {
            Some("the image's arrays have changed since it was made".to_string())
        } else if index.stamp.is_some() && index.stamp != bricks.content_stamp() {
            Some("the image's chunk files have changed since it was made".to_string())
        } else {
            let counts: Vec<usize> = index.ranges.iter().map(Vec::len).collect();
            let want: Vec<usize> = layout
                .levels
                .iter()
                .map(|l| {
                    brickcast_store::BrickGrid::new(l.dims, opts.brick, opts.halo)
                        .map_or(0, |g| g.brick_count() as usize)
                })
                .collect();
            (counts != want).then(|| "its brick counts do not match the image".to_string())
        };
        match why {
            Some(w) => notes.push(ignored(w)),
            None => return Some(index),
        }
    }
    None
}

/// Opens `path` (a local OME-Zarr image or Zarr array, or a URL of one) as a store of one
/// channel ([`OpenOptions::channel`]) whose bricks are assembled from its chunks, with its
/// index when one matches. Notes (an index ignored, a guessed value range) are the source's
/// ([`BrickSource::notes`]). [`crate::open_in_place`] opens several channels too.
pub fn open_channel_in_place(
    path: &Path,
    opts: &OpenOptions,
) -> Result<Store<Box<dyn Storage>>, InPlaceError> {
    let bricks = Arc::new(open_bricks(path, opts)?);
    let mut notes = Vec::new();
    let index = find_index(path, &bricks, opts, &mut notes);
    let mut layout = bricks.layout();
    match index {
        Some(i) => {
            layout.value_range = i.value_range;
            layout.ranges = Some(i.ranges);
        }
        None => {
            layout.value_range = default_range(path, &bricks, &mut notes)?;
        }
    }
    let source = Arc::new(Noted {
        inner: bricks,
        notes,
    });
    Ok(Store::from_source(layout, source)?)
}

/// The value range of an image without an index (see the module documentation).
pub(crate) fn default_range(
    path: &Path,
    bricks: &Arc<ZarrBricks>,
    notes: &mut Vec<String>,
) -> Result<[f64; 2], InPlaceError> {
    let mut layout = bricks.layout();
    let ty = layout.voxel_type;
    let last = layout.levels.len() - 1;
    let coarse = &layout.levels[last];
    let bytes = coarse.dims.iter().product::<u64>() * ty.size() as u64;
    if bytes <= RANGE_SCAN_BYTES {
        layout.value_range = [0.0, 0.0];
        let store = Store::from_source(layout, bricks.clone())?.level(last as u32)?;
        let ranges = read_ranges(&store, &AtomicBool::new(false), &mut |_| {})?;
        let r = union(&ranges);
        if last > 0 {
            notes.push(format!(
                "{}: no brickcast index: the default value range [{}, {}] is level {last}'s \
                 (run `brickcast index {}` for level 0's, or give --tf-range)",
                path.display(),
                r[0],
                r[1],
                path.display()
            ));
        }
        return Ok(if r[0].is_nan() { [0.0, 0.0] } else { r });
    }
    match ty.integer_range() {
        Some((lo, hi)) => {
            notes.push(format!(
                "{}: no brickcast index: the default value range is the {} type's, [{lo}, {hi}] \
                 (run `brickcast index {}` for the data's, or give --tf-range)",
                path.display(),
                ty.name(),
                path.display()
            ));
            Ok([lo, hi])
        }
        None => Err(InputError::Format {
            path: path.to_path_buf(),
            what: format!(
                "a {} image without a brickcast index and without a level small enough to scan: \
                 its value range is unknown; run `brickcast index {}` first",
                ty.name(),
                path.display()
            ),
        }
        .into()),
    }
}

/// Smallest and largest finite value over `ranges` (NaN, NaN when none is finite).
fn union(ranges: &[BrickRange]) -> [f64; 2] {
    ranges
        .iter()
        .filter(|r| r.finite)
        .fold([f64::NAN, f64::NAN], |[lo, hi], r| {
            [lo.min(r.min), hi.max(r.max)]
        })
}

/// Every brick of `store`'s level read (a z-slab of bricks at a time, in parallel) and its
/// range returned; `progress` gets the bricks done after each slab.
fn read_ranges<S: Storage>(
    store: &Store<S>,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64),
) -> Result<Vec<BrickRange>, InPlaceError> {
    use rayon::prelude::*;
    let n = store.index().len() as u64;
    let counts = store.grid().counts;
    let slab = (counts[0] * counts[1]).max(1);
    let mut out = Vec::with_capacity(n as usize);
    let mut i = 0;
    while i < n {
        if cancel.load(Ordering::Relaxed) {
            return Err(InPlaceError::Interrupted);
        }
        let j = (i + slab).min(n);
        let got: Vec<Result<BrickRange, StoreError>> = (i..j)
            .into_par_iter()
            .map_init(Vec::new, |buf, b| {
                store.read_brick_staged(b, buf, None, &mut ReadStages::default())?;
                Ok(store
                    .brick_range(b)
                    .expect("a brick read has its range learned"))
            })
            .collect();
        for r in got {
            out.push(r?);
        }
        progress(j - i);
        i = j;
    }
    Ok(out)
}

/// What `brickcast index` wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct IndexReport {
    pub path: PathBuf,
    pub bytes: u64,
    pub bricks: u64,
    pub levels: u32,
    pub value_range: [f64; 2],
    pub seconds: f64,
    /// Bytes fetched from the image's storage.
    pub fetched: u64,
}

/// The bricks of every level of `path`, for a progress bar before [`build_index`] runs.
pub fn index_bricks(path: &Path, opts: &OpenOptions) -> Result<u64, InPlaceError> {
    let bricks = open_bricks(path, opts)?;
    let mut total = 0;
    for l in bricks.layout().levels {
        total += brickcast_store::BrickGrid::new(l.dims, opts.brick, opts.halo)
            .map_err(|e| InputError::Geometry {
                path: path.to_path_buf(),
                source: e,
            })?
            .brick_count();
    }
    Ok(total)
}

/// Computes the index of `path` (every brick of every level read once, through a chunk cache
/// of `cache` bytes) and writes it to `out`, or to the first place [`index_locations`] gives
/// that can be written (beside the image, else the cache directory). Written whole or not at
/// all ([`AtomicFile`]).
pub fn build_index(
    path: &Path,
    opts: &OpenOptions,
    out: Option<&Path>,
    cache: u64,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64),
) -> Result<IndexReport, InPlaceError> {
    let started = Instant::now();
    let bricks = Arc::new(open_bricks(path, opts)?);
    bricks.set_cache_budget(cache);
    let mut layout = bricks.layout();
    layout.value_range = [0.0, 0.0];
    let ty: VoxelType = layout.voxel_type;
    let levels = layout.levels.len() as u32;
    let store = Store::from_source(layout, bricks.clone())?;
    let mut ranges = Vec::with_capacity(levels as usize);
    for l in 0..levels {
        ranges.push(read_ranges(&store.level(l)?, cancel, progress)?);
    }
    let value_range = union(&ranges[0]);
    let index = BrickIndex {
        voxel_type: ty,
        brick: opts.brick,
        halo: opts.halo,
        value_range,
        fingerprint: bricks.fingerprint(),
        stamp: bricks.content_stamp(),
        ranges,
    };
    let bytes = index.encode();
    let targets = match out {
        Some(p) => vec![p.to_path_buf()],
        None => index_locations(&path.to_string_lossy(), opts.selection()),
    };
    let mut last_err = None;
    for target in &targets {
        if out.is_none() {
            if let Some(dir) = target.parent() {
                let _ = std::fs::create_dir_all(dir);
            }
        }
        match AtomicFile::write_all_and_commit(target, &bytes) {
            Ok(()) => {
                return Ok(IndexReport {
                    path: target.clone(),
                    bytes: bytes.len() as u64,
                    bricks: index.ranges.iter().map(|r| r.len() as u64).sum(),
                    levels,
                    value_range,
                    seconds: started.elapsed().as_secs_f64(),
                    fetched: bricks.bytes_fetched(),
                })
            }
            Err(e) => last_err = Some((target.clone(), e)),
        }
    }
    let (path, source) = last_err.unwrap_or_else(|| {
        (
            path.to_path_buf(),
            std::io::Error::other("no place to write the index (no HOME or XDG_CACHE_HOME)"),
        )
    });
    Err(InputError::Io { path, source }.into())
}
