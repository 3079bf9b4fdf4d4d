//! One dataset of an image read in place (module `bricks`), opened as a level: its array,
//! how its cache units are read (chunks, or inner chunks through the shard indexes), which
//! array axes are x, y, z and which are fixed; a unit's decoded bytes cut to the selection and
//! widened into a [`Chunk`]; its fingerprint; and the counting store under every level.

use std::cell::Cell;
use std::num::NonZeroU64;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use brickcast_store::sample::SampleType;
use brickcast_store::{InputError, SourceLevel, VoxelType};
use serde_json::{json, Value};
use zarrs::array::{
    Array, ArrayMetadata, ArrayShardedExt, ArrayShardedReadableExtCache, ChunkGrid, CodecChain,
};
use zarrs::metadata::v3::MetadataV3;
use zarrs::storage::byte_range::ByteRangeIterator;
use zarrs::storage::{MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey};

use super::bounded::{is_metadata, stored_bound, KeyBounds, MAX_METADATA_BYTES};
use super::chunk_cache::{Chunk, Voxels};
use super::metadata::Image;
use super::MAX_CHUNK_BYTES;
use super::{describe, format_err, unsupported, unsupported_or_format, Described, Element};
use crate::InputOptions;

/// Shard indexes kept per stripe of the shard-index caches before the stripe is cleared (an
/// index is 16 bytes per inner chunk).
pub(super) const SHARD_INDEXES_PER_STRIPE: usize = 256;
pub(super) const STRIPES: usize = 16;

/// A chunk store the in-place reader can read: the filesystem's or HTTP's, with the bounds
/// its reads are checked against.
pub(super) trait ChunkStore: ReadableStorageTraits {
    fn bounds(&self) -> &KeyBounds;
}

impl ChunkStore for super::bounded::BoundedStore {
    fn bounds(&self) -> &KeyBounds {
        super::bounded::BoundedStore::bounds(self)
    }
}

thread_local! {
    /// Bytes this thread fetched through any [`Counting`] store.
    pub(super) static FETCHED: Cell<u64> = const { Cell::new(0) };
}

/// A store that counts the bytes fetched through it (in total, and per thread so that a
/// loader knows what its chunk cost).
pub(super) struct Counting {
    pub(super) inner: Arc<dyn ChunkStore>,
    pub(super) total: AtomicU64,
}

impl ReadableStorageTraits for Counting {
    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        let Some(parts) = self.inner.get_partial_many(key, byte_ranges)? else {
            return Ok(None);
        };
        let parts: Vec<_> = parts.collect::<Result<_, _>>()?;
        let n: u64 = parts.iter().map(|b| b.len() as u64).sum();
        self.total.fetch_add(n, Ordering::Relaxed);
        FETCHED.with(|f| f.set(f.get() + n));
        Ok(Some(Box::new(parts.into_iter().map(Ok))))
    }
    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        self.inner.size_key(key)
    }
    fn supports_get_partial(&self) -> bool {
        self.inner.supports_get_partial()
    }
}

pub(super) type Storage = dyn ReadableStorageTraits;

/// How a level's cache units (chunks, or inner chunks of shards) are read.
pub(super) enum Unit {
    Chunk,
    /// Inner chunks of shards, through the shard indexes (striped caches of them) and, when
    /// the sharding codec is the array's only codec, decoded here with the inner codecs.
    Inner {
        indexes: Vec<ArrayShardedReadableExtCache>,
        inner: Option<CodecChain>,
        shape: Vec<NonZeroU64>,
        /// The most bytes one encoded inner chunk may take.
        bound: u64,
    },
}

/// One level: a dataset of the image.
pub(super) struct Level {
    /// The dataset's path in the group (`0`; `/` for a plain array), for messages.
    pub(super) dataset: String,
    pub(super) array: Array<Storage>,
    pub(super) unit: Unit,
    /// The grid of cache units (the inner-chunk grid of a sharded array).
    pub(super) grid: ChunkGrid,
    pub(super) xyz: [usize; 3],
    /// Per array axis: the index read on a fixed (channel, time, length-1) axis.
    pub(super) fixed: Vec<Option<u64>>,
    pub(super) dims: [u64; 3],
    /// The directory of the array, for [`ZarrBricks::content_stamp`] (local images only).
    pub(super) dir: Option<PathBuf>,
    /// The codecs a unit is decoded with (`zstd`, `blosc`, …), for messages.
    pub(super) codecs: String,
}

/// The largest chunk of `grid` along each axis (a regular grid's chunk shape; for a
/// rectangular grid the largest extent on each axis, whose product bounds every chunk).
pub(super) fn largest_chunk(grid: &ChunkGrid) -> Vec<u64> {
    let n = grid.dimensionality();
    let gs = grid.grid_shape().to_vec();
    let mut most = vec![0u64; n];
    for a in 0..n {
        let mut idx = vec![0u64; n];
        for i in 0..gs[a].min(1 << 16) {
            idx[a] = i;
            if let Ok(Some(s)) = grid.chunk_shape_u64(&idx) {
                most[a] = most[a].max(s[a]);
            }
        }
    }
    most
}

pub(super) fn product_bytes(shape: &[u64], size: u64) -> u64 {
    shape
        .iter()
        .try_fold(size, |b, &n| b.checked_mul(n))
        .unwrap_or(u64::MAX)
}

impl Level {
    /// The part of unit (`origin`, `shape`) inside the array: its x, y, z origin and extent.
    fn extent(&self, origin: &[u64], shape: &[u64]) -> ([u64; 3], [u64; 3]) {
        let o = self.xyz.map(|a| origin[a]);
        let mut e = [0u64; 3];
        for (i, &a) in self.xyz.iter().enumerate() {
            e[i] = (origin[a] + shape[a]).min(self.array.shape()[a]) - origin[a];
        }
        (o, e)
    }

    /// A missing unit: the fill value at every voxel.
    pub(super) fn fill_chunk(
        &self,
        element: Element,
        ty: VoxelType,
        origin: &[u64],
        shape: &[u64],
    ) -> Chunk {
        let (o, e) = self.extent(origin, shape);
        let mut v = Vec::new();
        widen(element, ty, self.array.fill_value().as_ne_bytes(), &mut v);
        Chunk {
            origin: o,
            extent: e,
            voxels: Voxels::Fill(v),
        }
    }

    /// Decoded unit bytes (native order, C order over `shape`) cut to the selected channel
    /// and time and the array's bounds, x fastest, as delivered voxels.
    pub(super) fn to_chunk(
        &self,
        element: Element,
        ty: VoxelType,
        bytes: Vec<u8>,
        origin: &[u64],
        shape: &[u64],
    ) -> Result<Chunk, String> {
        let es = element.bytes();
        let n = shape.len();
        let total = product_bytes(shape, es as u64);
        if bytes.len() as u64 != total {
            return Err(format!(
                "decoded to {} bytes for {total} element bytes",
                bytes.len()
            ));
        }
        let mut strides = vec![1usize; n];
        for a in (0..n.saturating_sub(1)).rev() {
            strides[a] = strides[a + 1] * shape[a + 1] as usize;
        }
        let mut base = 0usize;
        for a in 0..n {
            if let Some(i) = self.fixed[a] {
                base += (i - origin[a]) as usize * strides[a];
            }
        }
        let (o, e) = self.extent(origin, shape);
        let [ax, ay, az] = self.xyz;
        let (sx, sy, sz) = (strides[ax], strides[ay], strides[az]);
        let [ex, ey, ez] = e.map(|v| v as usize);
        let plain = matches!(element, Element::Plain(t) if t != SampleType::I8);
        let voxels = if plain
            && cfg!(target_endian = "little")
            && base == 0
            && sx == 1
            && ex as u64 == shape[ax]
            && sy == ex
            && ey as u64 == shape[ay]
            && sz == ex * ey
        {
            // The unit is the selection already (a 3-D chunk inside the array, x last).
            let mut bytes = bytes;
            bytes.truncate(ex * ey * ez * es);
            bytes
        } else {
            let mut out = Vec::with_capacity(ex * ey * ez * ty.size());
            let mut elem = Vec::new();
            for z in 0..ez {
                for y in 0..ey {
                    let row = base + z * sz + y * sy;
                    if sx == 1 {
                        widen(element, ty, &bytes[row * es..(row + ex) * es], &mut out);
                    } else {
                        elem.clear();
                        for x in 0..ex {
                            let i = (row + x * sx) * es;
                            elem.extend_from_slice(&bytes[i..i + es]);
                        }
                        widen(element, ty, &elem, &mut out);
                    }
                }
            }
            out
        };
        Ok(Chunk {
            origin: o,
            extent: e,
            voxels: Voxels::Data(voxels),
        })
    }
}

/// Element bytes `src` (native order) appended to `out` as delivered voxels.
pub(super) fn widen(element: Element, ty: VoxelType, src: &[u8], out: &mut Vec<u8>) {
    match element {
        Element::Plain(SampleType::I8) => {
            for &b in src {
                out.extend_from_slice(&i16::from(b as i8).to_le_bytes());
            }
        }
        Element::F16 => {
            for h in src.chunks_exact(2) {
                let f = crate::tiff::f16_to_f32(u16::from_ne_bytes([h[0], h[1]]));
                out.extend_from_slice(&f.to_le_bytes());
            }
        }
        Element::Plain(_) => {
            let at = out.len();
            out.extend_from_slice(src);
            if cfg!(target_endian = "big") {
                let n = ty.size();
                for v in out[at..].chunks_exact_mut(n) {
                    v.reverse();
                }
            }
        }
    }
}

/// The shard-index cache of the shard holding the unit at `origin`: one of [`STRIPES`], by
/// the shard's indices (so that every unit of a shard finds its index in the same one, and
/// readers of different shards mostly lock different ones), cleared when it holds more than
/// [`SHARD_INDEXES_PER_STRIPE`] indexes.
pub(super) fn index_cache<'a>(
    array: &Array<Storage>,
    indexes: &'a [ArrayShardedReadableExtCache],
    origin: &[u64],
) -> &'a ArrayShardedReadableExtCache {
    let shard = array
        .chunk_grid()
        .chunk_indices(origin)
        .ok()
        .flatten()
        .unwrap_or_default();
    let h = shard.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &i| {
        (h ^ i).wrapping_mul(0x100_0000_01b3)
    });
    let cache = &indexes[(h % STRIPES as u64) as usize];
    if cache.len() > SHARD_INDEXES_PER_STRIPE {
        cache.clear();
    }
    cache
}

/// The key of unit `idx` relative to the array (`c/0/1/2`; for an inner chunk its shard's
/// key and where in the shard it is).
pub(super) fn unit_key(lv: &Level, idx: &[u64]) -> String {
    let a = &lv.array;
    let rel = |k: StoreKey| -> String {
        let prefix = a.path().as_str().trim_start_matches('/');
        k.as_str()
            .strip_prefix(prefix)
            .unwrap_or(k.as_str())
            .trim_start_matches('/')
            .to_string()
    };
    match &lv.unit {
        Unit::Chunk => rel(a.chunk_key(idx)),
        Unit::Inner { .. } => {
            let origin = lv.grid.chunk_origin(idx).ok().flatten();
            let shard = origin
                .as_ref()
                .and_then(|o| a.chunk_grid().chunk_indices(o).ok().flatten());
            match (origin, shard) {
                (Some(o), Some(s)) => {
                    let so = a.chunk_origin(&s).unwrap_or_else(|_| vec![0; s.len()]);
                    let inner: Vec<u64> = (0..o.len())
                        .map(|i| {
                            let d = lv
                                .grid
                                .chunk_shape_u64(idx)
                                .ok()
                                .flatten()
                                .map_or(1, |c| c[i].max(1));
                            (o[i] - so[i]) / d
                        })
                        .collect();
                    format!("{} (inner chunk {inner:?})", rel(a.chunk_key(&s)))
                }
                _ => format!("{idx:?}"),
            }
        }
    }
}

pub(super) fn check_spacing(name: &Path, dataset: &str, s: [f64; 3]) -> Result<(), InputError> {
    if s.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Ok(());
    }
    Err(format_err(
        name,
        format!(
            "dataset \"{dataset}\": spacing {},{},{}: every spacing must be finite and positive",
            s[0], s[1], s[2]
        ),
    ))
}

/// A coarser dataset's level: its dims, its spacing (its scale; with a spacing given, level
/// 0's times the ratio of the scales), and its offset from level 0 (the translations'
/// difference, else NGFF's voxel-centre convention; see the module).
pub(super) fn coarser_level(
    l0: &SourceLevel,
    d0: &Described,
    i0: &Image,
    d: &Described,
    image: &Image,
    level: &Level,
) -> SourceLevel {
    let factor: [f64; 3] = std::array::from_fn(|a| match (&image.scale, &i0.scale) {
        (Some(_), Some(_)) => d.spacing[a] / d0.spacing[a],
        _ => l0.dims[a] as f64 / level.dims[a] as f64,
    });
    let spacing: [f64; 3] = std::array::from_fn(|a| l0.spacing[a] * factor[a]);
    let offset: [f64; 3] = match (&image.translation, &i0.translation) {
        (None, None) => std::array::from_fn(|a| (factor[a] - 1.0) / 2.0 * l0.spacing[a]),
        _ => std::array::from_fn(|a| {
            // In level 0's voxels, then in the level's world units.
            let t = d.origin[a] - d0.origin[a];
            t / d0.spacing[a] * l0.spacing[a]
        }),
    };
    SourceLevel {
        dims: level.dims,
        spacing,
        offset,
    }
}

/// Opens one dataset as a level.
pub(super) fn open_level(
    store: &Arc<Counting>,
    image: &Image,
    input: &InputOptions,
    local: bool,
) -> Result<(Level, Described), InputError> {
    let rel = image.array_path.trim_start_matches('/');
    let dir = if rel.is_empty() {
        image.root.clone()
    } else {
        image.root.join(rel)
    };
    let storage: Arc<Storage> = store.clone();
    let array = Array::open(storage, &image.array_path)
        .map_err(|e| unsupported_or_format(&dir, &e.to_string()))?;
    let meta_path = dir.join(match array.metadata() {
        ArrayMetadata::V3(_) => "zarr.json",
        ArrayMetadata::V2(_) => ".zarray",
    });
    let described = describe(&meta_path, &array, image, input)?;
    let es = described.element.bytes() as u64;
    let grid = array.subchunk_grid();
    let unit_shape = largest_chunk(&grid);
    let unit_bytes = product_bytes(&unit_shape, es);
    if unit_bytes > MAX_CHUNK_BYTES {
        return Err(unsupported(
            &meta_path,
            format!(
                "chunks of {unit_shape:?} ({unit_bytes} bytes decoded) are larger than the {} \
                 MiB this reader decodes at once",
                MAX_CHUNK_BYTES >> 20
            ),
        ));
    }
    // Every chunk (shard) file of this array is bounded by its largest chunk's.
    let outer = largest_chunk(array.chunk_grid());
    let outer_bytes = product_bytes(&outer, es);
    let unit = if array.is_sharded() {
        let inner_shape = array.subchunk_shape().unwrap_or_default();
        let parts = outer
            .iter()
            .zip(inner_shape.iter())
            .map(|(&n, d)| n.div_ceil(d.get()))
            .try_fold(1u64, |a, n| a.checked_mul(n))
            .unwrap_or(u64::MAX);
        if parts.saturating_mul(16) > MAX_METADATA_BYTES {
            return Err(unsupported(
                &meta_path,
                format!(
                    "shards of {parts} inner chunks: their index would take more than the {} \
                     MiB this reader reads of one",
                    MAX_METADATA_BYTES >> 20
                ),
            ));
        }
        store.inner.bounds().set_prefix(
            &key_prefix(rel),
            (outer_bytes, stored_bound(outer_bytes, parts)),
        );
        let inner = if array.is_exclusively_sharded() {
            inner_codecs(&array).map_err(|e| format_err(&meta_path, e))?
        } else {
            None
        };
        Unit::Inner {
            indexes: (0..STRIPES)
                .map(|_| ArrayShardedReadableExtCache::new(&array))
                .collect(),
            inner,
            shape: inner_shape.to_vec(),
            bound: stored_bound(unit_bytes, 1),
        }
    } else {
        store.inner.bounds().set_prefix(
            &key_prefix(rel),
            (outer_bytes, stored_bound(outer_bytes, 1)),
        );
        Unit::Chunk
    };
    let level = Level {
        codecs: codec_names(&array),
        dataset: if rel.is_empty() {
            "/".into()
        } else {
            rel.into()
        },
        dims: described.dims,
        xyz: described.layout.xyz,
        fixed: described.layout.fixed.clone(),
        grid,
        unit,
        array,
        dir: local.then_some(dir),
    };
    Ok((level, described))
}

/// The key prefix of the chunks of the array at `rel` (`0/`; empty for the root array).
fn key_prefix(rel: &str) -> String {
    if rel.is_empty() {
        String::new()
    } else {
        format!("{}/", rel.trim_end_matches('/'))
    }
}

/// The inner codec chain of an exclusively sharded v3 array, from its metadata.
fn inner_codecs(array: &Array<Storage>) -> Result<Option<CodecChain>, String> {
    let ArrayMetadata::V3(m) = array.metadata() else {
        return Ok(None);
    };
    let Some(sharding) = m.codecs.iter().find(|c| c.name() == "sharding_indexed") else {
        return Ok(None);
    };
    let config = serde_json::to_value(sharding).map_err(|e| e.to_string())?;
    let codecs = config
        .get("configuration")
        .and_then(|c| c.get("codecs"))
        .cloned()
        .ok_or("the sharding codec has no inner `codecs`")?;
    let codecs: Vec<MetadataV3> = serde_json::from_value(codecs).map_err(|e| e.to_string())?;
    CodecChain::from_metadata(&codecs)
        .map(Some)
        .map_err(|e| format!("the sharding codec's inner codecs: {e}"))
}

/// The names of the codecs a unit of `array` is decoded with (a sharded array's inner ones),
/// `bytes` left out when there are others: `zstd`, `transpose+blosc`.
fn codec_names(array: &Array<Storage>) -> String {
    let meta = serde_json::to_value(array.metadata()).unwrap_or(Value::Null);
    let names = |list: Option<&Value>, key: &str| -> Vec<String> {
        list.and_then(Value::as_array)
            .map(|l| {
                l.iter()
                    .filter_map(|c| c.get(key).and_then(Value::as_str))
                    .map(str::to_string)
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut list = match array.metadata() {
        ArrayMetadata::V3(_) => {
            let mut l = names(meta.get("codecs"), "name");
            if let Some(i) = l.iter().position(|n| n == "sharding_indexed") {
                let inner = meta["codecs"][i]
                    .get("configuration")
                    .and_then(|c| c.get("codecs"));
                let mut n = names(inner, "name");
                n.extend(l.drain(i + 1..));
                l = n;
            }
            l
        }
        ArrayMetadata::V2(_) => {
            let mut l = names(meta.get("filters"), "id");
            if let Some(c) = meta
                .get("compressor")
                .and_then(|c| c.get("id"))
                .and_then(Value::as_str)
            {
                l.push(c.to_string());
            }
            l
        }
    };
    if list.len() > 1 {
        list.retain(|n| n != "bytes");
    }
    if list.is_empty() {
        "bytes".into()
    } else {
        list.join("+")
    }
}

pub(super) fn level_fingerprint(lv: &Level) -> Value {
    let mut meta = serde_json::to_value(lv.array.metadata()).unwrap_or(Value::Null);
    if let Some(o) = meta.as_object_mut() {
        o.remove("attributes");
    }
    let zero = vec![0u64; lv.grid.dimensionality()];
    json!({
        "dataset": lv.dataset,
        "shape": lv.array.shape(),
        "chunk_shape": lv.grid.chunk_shape_u64(&zero).ok().flatten(),
        "data_type": lv.array.data_type().to_string(),
        "fill_value": lv.array.fill_value().as_ne_bytes(),
        "metadata": meta,
    })
}

/// Calls `f` with the metadata of every regular file under `dir` that is not Zarr metadata
/// (links to files followed, links to directories not).
pub(super) fn walk(dir: &Path, f: &mut dyn FnMut(&std::fs::Metadata)) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let p = e.path();
        let lm = std::fs::symlink_metadata(&p)?;
        if lm.is_dir() {
            walk(&p, f)?;
            continue;
        }
        let name = e.file_name();
        if is_metadata(&name.to_string_lossy()) {
            continue;
        }
        if let Ok(m) = std::fs::metadata(&p) {
            if m.is_file() {
                f(&m);
            }
        }
    }
    Ok(())
}
