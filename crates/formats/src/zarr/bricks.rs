//! OME-Zarr rendered in place: a [`BrickSource`] whose bricks are assembled from the image's
//! own chunks, without converting it to a store — from a directory ([`ZarrBricks::open`]) or
//! over HTTP ([`ZarrBricks::open_url`]: metadata and chunks fetched by key, 404 a missing
//! chunk, inner chunks of shards by range request; `http_store.rs`).
//!
//! What is read: the image the converter reads (module [`crate::zarr`]: the same discovery,
//! axes, channel and time selection, spacing and origin), and with it every coarser dataset
//! of its multiscale as a level of its own (`first_level` picks which dataset is level 0, as
//! `--zarr-level` does for the converter). Each level's voxels come from its chunks: a brick
//! is the padded box (core plus halo) of its [`BrickBox`], x fastest, every coordinate clamped
//! into the level (edge replication), assembled from every chunk that box overlaps — the halo
//! from the neighbouring chunks — row by row with `copy_from_slice`. For a **sharded** array
//! the unit is the inner chunk, read alone through the shard's index (the byte range of one
//! inner chunk, never the whole shard; the indexes are kept per shard). A missing chunk (or
//! inner chunk, or shard) is the array's fill value. Voxel types: uint8, uint16, int16 and
//! float32 as they are; int8 widened to int16 and float16 to float32 (exactly, as the
//! converter's sample rule does); every other type is refused at open.
//!
//! **Chunk cache.** Decoded chunks — already cut to the selected channel and time point,
//! laid out x fastest and widened to the delivered type — are kept in one [`ChunkCache`] of
//! the source, shared by the renderer's reader threads, least recently used first out, under
//! a budget of decoded bytes ([`BrickSource::set_cache_budget`]; [`DEFAULT_CHUNK_CACHE`]
//! before it is set). Per chunk key the cache holds a slot that is either *loading* (one
//! thread, the first to ask, fetches and decodes; the others that ask meanwhile wait on the
//! slot) or *ready*. The cache's lock is held only to look up, insert and evict, never while
//! fetching, decoding or waiting; a loader never waits for anything, and one that fails or
//! panics fills its slot with the error on the way out, so every waiter wakes: there is no
//! deadlock, and each chunk is decoded once however many readers want it (unless it was
//! evicted in between). The protocol is written out in `chunk_cache.rs`.
//!
//! **Errors.** A chunk that cannot be fetched or decoded is a [`StoreError`] of one line
//! naming the image, the level, its dataset and the chunk key (`img.ome.zarr: level 0
//! (dataset "0"): chunk c/0/1/2: …`); a panic inside zarrs is caught and becomes such an
//! error. Hostile sizes are refused before anything is allocated from them: a chunk file (or
//! shard) longer than twice its decoded size plus 1 MiB is not read (`bounded.rs`), an inner
//! chunk's byte range is checked against the same bound before it is fetched, a decoded
//! chunk may hold at most [`MAX_CHUNK_BYTES`](crate::zarr::MAX_CHUNK_BYTES), and a shard index at
//! most [`MAX_METADATA_BYTES`](crate::zarr::MAX_METADATA_BYTES).
//!
//! **Levels.** Each dataset's dims are its own; its spacing is its own scale (or, with a
//! spacing given, that spacing times the dataset's scale relative to level 0's); its offset —
//! where its voxel 0 lies relative to level 0's voxel 0 — is its translation minus level 0's.
//! When the datasets give no translation, NGFF's convention of voxel centres applies: a
//! dataset downsampled by `f` along an axis starts `(f − 1)/2` level-0 voxels in, so the
//! offset is `(f − 1)/2 · spacing₀`, `f` being its spacing over level 0's.

use std::borrow::Cow;
use std::cell::Cell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use brickcast_store::http::HttpOptions;
use brickcast_store::sample::SampleType;
use brickcast_store::{
    BrickBox, BrickGrid, BrickSource, InputError, ReadStages, SourceLayout, SourceLevel,
    StoreError, VoxelType,
};
use serde_json::json;
use zarrs::array::{
    ArrayBytes, ArrayShardedReadableExt, ArraySubset, ArrayToBytesCodecTraits, CodecOptions,
};
use zarrs::storage::byte_range::ByteRange;

use super::chunk_cache::{copy_unit, replicate, Chunk, ChunkCache, Voxels};
use super::dataset::{
    check_spacing, coarser_level, index_cache, level_fingerprint, open_level, unit_key, walk,
    ChunkStore, Counting, Level, Unit, FETCHED,
};
use super::http_store::{HttpKeys, HttpStore};
use super::metadata::{find_image_in, Image, MetaKeys};
use super::{format_err, one_line, unsupported, Described, Element};
use crate::InputOptions;

/// The chunk cache's budget before [`BrickSource::set_cache_budget`] sets one (256 MiB).
pub const DEFAULT_CHUNK_CACHE: u64 = 256 << 20;

/// How an image is read in place.
#[derive(Clone, Debug, PartialEq)]
pub struct InPlaceOptions {
    /// Core voxels per brick axis.
    pub brick: u32,
    /// Voxels duplicated around each brick's core.
    pub halo: u32,
    /// The dataset that is level 0 (`--zarr-level`); the coarser ones follow it.
    pub first_level: u32,
    /// The channel of an image with a channel axis (default 0).
    pub channel: Option<u64>,
    /// The time point of an image with a time axis (default 0).
    pub time: Option<u64>,
    /// Replaces level 0's spacing (the coarser levels keep their ratio to it).
    pub spacing: Option<[f64; 3]>,
}

impl Default for InPlaceOptions {
    fn default() -> Self {
        InPlaceOptions {
            brick: brickcast_store::DEFAULT_BRICK,
            halo: brickcast_store::DEFAULT_HALO,
            first_level: 0,
            channel: None,
            time: None,
            spacing: None,
        }
    }
}

type Key = (u32, Vec<u64>);

/// An OME-Zarr image (or plain Zarr array) whose bricks are assembled from its chunks.
pub struct ZarrBricks {
    name: PathBuf,
    ty: VoxelType,
    element: Element,
    brick: u32,
    halo: u32,
    origin: [f64; 3],
    source_levels: Vec<SourceLevel>,
    levels: Vec<Level>,
    store: Arc<Counting>,
    cache: ChunkCache<Key, Chunk>,
    decoded: AtomicU64,
    fingerprint: String,
    options: CodecOptions,
}

impl std::fmt::Debug for ZarrBricks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZarrBricks")
            .field("name", &self.name)
            .field("voxel_type", &self.ty)
            .field("levels", &self.source_levels)
            .finish_non_exhaustive()
    }
}

/// The voxel type an element is delivered as, or why it cannot be rendered in place.
fn delivered(element: Element) -> Option<VoxelType> {
    Some(match element {
        Element::Plain(SampleType::U8) => VoxelType::U8,
        Element::Plain(SampleType::U16) => VoxelType::U16,
        Element::Plain(SampleType::I16 | SampleType::I8) => VoxelType::I16,
        Element::Plain(SampleType::F32) | Element::F16 => VoxelType::F32,
        Element::Plain(_) => return None,
    })
}

fn element_name(e: Element) -> &'static str {
    match e {
        Element::F16 => "float16",
        Element::Plain(t) => match t {
            SampleType::U8 => "uint8",
            SampleType::I8 => "int8",
            SampleType::U16 => "uint16",
            SampleType::I16 => "int16",
            SampleType::U32 => "uint32",
            SampleType::I32 => "int32",
            SampleType::U64 => "uint64",
            SampleType::I64 => "int64",
            SampleType::F32 => "float32",
            SampleType::F64 => "float64",
        },
    }
}

impl ZarrBricks {
    /// Opens the OME-Zarr image or Zarr array at `path` to be rendered in place.
    pub fn open(path: &Path, opts: &InPlaceOptions) -> Result<ZarrBricks, InputError> {
        let keys = super::metadata::DirKeys(path);
        super::guarded(path, || {
            ZarrBricks::open_in(path.to_path_buf(), &keys, opts, |root| {
                let fs = zarrs::filesystem::FilesystemStore::new(root)
                    .map_err(|e| format_err(root, format!("cannot open as a Zarr store: {e}")))?;
                let store: Arc<dyn ChunkStore> =
                    Arc::new(super::bounded::BoundedStore::new(root.to_path_buf(), fs));
                Ok((store, true))
            })
        })
    }

    /// Opens the OME-Zarr image or Zarr array at `url` (`http://`) to be rendered in place:
    /// its metadata and chunks fetched by key, the inner chunks of shards by byte range
    /// (`http_store.rs`), with `http`'s timeouts and retries.
    pub fn open_url(
        url: &str,
        opts: &InPlaceOptions,
        http: HttpOptions,
    ) -> Result<ZarrBricks, InputError> {
        let name = PathBuf::from(url.trim_end_matches('/'));
        let top = HttpStore::new(url, http.clone()).map_err(|e| unsupported(&name, e))?;
        let keys = HttpKeys(&top);
        super::guarded(&name, || {
            ZarrBricks::open_in(name.clone(), &keys, opts, |root| {
                let root = root.to_string_lossy();
                let store = HttpStore::new(&root, http).map_err(|e| unsupported(&name, e))?;
                let store: Arc<dyn ChunkStore> = Arc::new(store);
                Ok((store, false))
            })
        })
    }

    /// Opens the image whose metadata `keys` reads; `store` makes the chunk store rooted at
    /// the image's root (and says whether it is a local directory).
    pub(super) fn open_in(
        name: PathBuf,
        keys: &dyn MetaKeys,
        opts: &InPlaceOptions,
        store: impl FnOnce(&Path) -> Result<(Arc<dyn ChunkStore>, bool), InputError>,
    ) -> Result<ZarrBricks, InputError> {
        let first = find_image_in(keys, "", opts.first_level)?;
        if first.array_path == "/" && opts.first_level > 0 {
            return Err(format_err(
                &name,
                format!(
                    "--zarr-level {}: a plain Zarr array has one level (0)",
                    opts.first_level
                ),
            ));
        }
        let (inner, local) = store(&first.root)?;
        let counting = Arc::new(Counting {
            inner,
            total: AtomicU64::new(0),
        });
        let input = InputOptions {
            channel: opts.channel,
            time: opts.time,
            ..InputOptions::default()
        };
        let mut levels = Vec::new();
        let mut source_levels: Vec<SourceLevel> = Vec::new();
        let mut fingerprint = Vec::new();
        let mut level0: Option<(Described, Image)> = None;
        let mut element0 = None;
        let (root, datasets) = (first.root.clone(), first.datasets.max(1));
        let mut first = Some(first);
        for l in opts.first_level as usize..datasets {
            let image = match first.take() {
                Some(i) => i,
                None => find_image_in(keys, "", l as u32)?,
            };
            if image.root != root {
                return Err(format_err(&name, "datasets under different roots"));
            }
            let (level, described) = open_level(&counting, &image, &input, local)?;
            let ty = delivered(described.element).ok_or_else(|| {
                unsupported(
                    &name,
                    format!(
                        "data type {} cannot be rendered in place (uint8, int8, uint16, int16, \
                         float16 and float32 can): `brickcast convert` it to a store first",
                        element_name(described.element)
                    ),
                )
            })?;
            match element0 {
                None => element0 = Some((described.element, ty)),
                Some((e, _)) if e != described.element => {
                    return Err(format_err(
                        &name,
                        format!(
                            "dataset \"{}\" holds {} but level 0 holds {}",
                            level.dataset,
                            element_name(described.element),
                            element_name(e)
                        ),
                    ));
                }
                Some(_) => {}
            }
            BrickGrid::new(level.dims, opts.brick, opts.halo).map_err(|e| {
                InputError::Geometry {
                    path: name.clone(),
                    source: e,
                }
            })?;
            fingerprint.push(level_fingerprint(&level));
            let sl = match &level0 {
                None => {
                    let mut spacing = described.spacing;
                    if let Some(s) = opts.spacing {
                        spacing = s;
                    }
                    check_spacing(&name, &level.dataset, spacing)?;
                    let sl = SourceLevel {
                        dims: level.dims,
                        spacing,
                        offset: [0.0; 3],
                    };
                    level0 = Some((described, image));
                    sl
                }
                Some((d0, i0)) => {
                    let sl = coarser_level(&source_levels[0], d0, i0, &described, &image, &level);
                    check_spacing(&name, &level.dataset, sl.spacing)?;
                    sl
                }
            };
            source_levels.push(sl);
            levels.push(level);
        }
        let (Some((element, ty)), Some((d0, _))) = (element0, level0) else {
            return Err(format_err(&name, "the image has no levels"));
        };
        let fingerprint = json!({
            "brickcast": "zarr in place 1",
            "brick": opts.brick,
            "halo": opts.halo,
            "selection": levels[0].fixed,
            "xyz": levels[0].xyz,
            "levels": fingerprint,
        })
        .to_string();
        Ok(ZarrBricks {
            name,
            ty,
            element,
            brick: opts.brick,
            halo: opts.halo,
            origin: d0.origin,
            source_levels,
            levels,
            store: counting,
            cache: ChunkCache::new(DEFAULT_CHUNK_CACHE),
            decoded: AtomicU64::new(0),
            fingerprint,
            options: CodecOptions::default().with_concurrent_target(1),
        })
    }

    /// What the source is: its levels (the image's datasets from `first_level` on; a plain
    /// array has one), voxel type, brick size and halo. `value_range` is `[NaN, NaN]` (the
    /// caller fills it) and no brick ranges are known.
    pub fn layout(&self) -> SourceLayout {
        SourceLayout {
            name: self.name.clone(),
            voxel_type: self.ty,
            brick: self.brick,
            halo: self.halo,
            origin: self.origin,
            value_range: [f64::NAN, f64::NAN],
            levels: self.source_levels.clone(),
            ranges: None,
            channel_ranges: Vec::new(),
        }
    }

    /// Stable text (JSON) of what an index of this image depends on: per level its dataset
    /// path, shape, cache-unit (inner) chunk shape and array metadata (data type, fill value,
    /// chunk grid, codecs; attributes left out); the channel and time selection; brick and
    /// halo. The same image opened the same way gives the same text.
    pub fn fingerprint(&self) -> String {
        self.fingerprint.clone()
    }

    /// For a local image: per level, the number of chunk (shard) files, their total bytes
    /// and the newest modification time (ns since the epoch), one line per level; `None`
    /// when the image is not local or cannot be listed.
    pub fn content_stamp(&self) -> Option<String> {
        let mut out = String::new();
        for (l, lv) in self.levels.iter().enumerate() {
            let dir = lv.dir.as_ref()?;
            let (mut files, mut bytes, mut newest) = (0u64, 0u64, 0u128);
            walk(dir, &mut |m| {
                files += 1;
                bytes += m.len();
                let t = m
                    .modified()
                    .ok()
                    .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                    .map_or(0, |d| d.as_nanos());
                newest = newest.max(t);
            })
            .ok()?;
            out += &format!(
                "level {l} (dataset \"{}\"): {files} files, {bytes} bytes, newest {newest} ns\n",
                lv.dataset
            );
        }
        Some(out)
    }

    /// Chunks (inner chunks) fetched and decoded since the image was opened (missing ones
    /// included): a test's check that concurrent readers decode each once.
    #[doc(hidden)]
    pub fn chunks_decoded(&self) -> u64 {
        self.decoded.load(Ordering::Relaxed)
    }

    /// The chunk error message: `level L (dataset "D"): chunk KEY: what`.
    fn chunk_message(&self, level: u32, lv: &Level, idx: &[u64], what: &str) -> String {
        format!(
            "level {level} (dataset \"{}\"): chunk {}: {}",
            lv.dataset,
            unit_key(lv, idx),
            one_line(what)
        )
    }

    fn store_error(&self, msg: String) -> StoreError {
        StoreError::Io {
            path: self.name.clone(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, msg),
        }
    }

    /// Cache unit `idx` of `level`: kept, or loaded (the fetch time and bytes added to
    /// `read` and `fetched`).
    fn unit(
        &self,
        level: u32,
        lv: &Level,
        idx: &[u64],
        read: &mut Duration,
        fetched: &mut u64,
    ) -> Result<Arc<Chunk>, StoreError> {
        let key = (level, idx.to_vec());
        let r = self.cache.get_or_load(&key, || {
            let before = FETCHED.with(Cell::get);
            let r = catch_unwind(AssertUnwindSafe(|| self.load(lv, idx, read)))
                .unwrap_or_else(|p| Err(format!("the Zarr decoder panicked: {}", panic_text(&p))));
            *fetched += FETCHED.with(Cell::get) - before;
            self.decoded.fetch_add(1, Ordering::Relaxed);
            let c = r.map_err(|e| self.chunk_message(level, lv, idx, &e))?;
            let bytes = match &c.voxels {
                Voxels::Data(d) => d.len() as u64,
                Voxels::Fill(v) => v.len() as u64,
            };
            Ok((c, bytes + 64))
        });
        r.map(|(c, _)| c).map_err(|e| self.store_error(e))
    }

    /// Fetches and decodes cache unit `idx` of `lv`.
    fn load(&self, lv: &Level, idx: &[u64], read: &mut Duration) -> Result<Chunk, String> {
        let a = &lv.array;
        let origin = lv
            .grid
            .chunk_origin(idx)
            .ok()
            .flatten()
            .ok_or("outside the chunk grid")?;
        let shape = lv
            .grid
            .chunk_shape_u64(idx)
            .ok()
            .flatten()
            .ok_or("outside the chunk grid")?;
        let t = Instant::now();
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let decoded: Option<Vec<u8>> = match &lv.unit {
            Unit::Chunk => {
                let enc = a.retrieve_encoded_chunk(idx).map_err(|x| e(&x))?;
                *read += t.elapsed();
                match enc {
                    None => None,
                    Some(enc) => {
                        let cs = a.chunk_shape(idx).map_err(|x| e(&x))?;
                        let b = a
                            .codecs()
                            .decode(
                                Cow::Owned(enc),
                                &cs,
                                a.data_type(),
                                a.fill_value(),
                                &self.options,
                            )
                            .map_err(|x| format!("{}: {x}", lv.codecs))?;
                        Some(fixed_bytes(b)?)
                    }
                }
            }
            Unit::Inner {
                indexes,
                inner: Some(inner),
                shape: inner_shape,
                bound,
            } => {
                let cache = index_cache(a, indexes, &origin);
                let range =
                    match catch_unwind(AssertUnwindSafe(|| a.subchunk_byte_range(cache, idx))) {
                        Ok(r) => r.map_err(|x| format!("shard index: {x}"))?,
                        Err(_) => {
                            // zarrs adds the empty marker's offset and size (both u64::MAX), which
                            // panics where it is built with overflow checks (this workspace builds
                            // it without): its partial decoder, which knows the marker, reads it.
                            let b: ArrayBytes<'static> = a
                                .retrieve_subchunk_opt(cache, idx, &self.options)
                                .map_err(|x| e(&x))?;
                            *read += t.elapsed() / 2;
                            return lv.to_chunk(
                                self.element,
                                self.ty,
                                fixed_bytes(b)?,
                                &origin,
                                &shape,
                            );
                        }
                    };
                let enc = match range {
                    None => None,
                    // Zarr's marker of an empty inner chunk (offset and size u64::MAX), as
                    // zarrs hands it over: wrapped (see the workspace's Cargo.toml). Fill value.
                    Some(ByteRange::FromStart(u64::MAX, _)) => None,
                    Some(ByteRange::FromStart(_, Some(len))) if len > *bound => {
                        return Err(format!(
                            "the shard index gives it {len} bytes, more than the {bound} an \
                             inner chunk of this array can take; not read"
                        ));
                    }
                    Some(_) => a.retrieve_encoded_subchunk(cache, idx).map_err(|x| e(&x))?,
                };
                *read += t.elapsed();
                match enc {
                    None => None,
                    Some(enc) => {
                        let b = inner
                            .decode(
                                Cow::Owned(enc),
                                inner_shape,
                                a.data_type(),
                                a.fill_value(),
                                &self.options,
                            )
                            .map_err(|x| format!("{}: {x}", lv.codecs))?;
                        Some(fixed_bytes(b)?)
                    }
                }
            }
            Unit::Inner {
                indexes,
                inner: None,
                ..
            } => {
                let cache = index_cache(a, indexes, &origin);
                let b: ArrayBytes<'static> = a
                    .retrieve_subchunk_opt(cache, idx, &self.options)
                    .map_err(|x| e(&x))?;
                *read += t.elapsed() / 2;
                Some(fixed_bytes(b)?)
            }
        };
        let c = match decoded {
            None => lv.fill_chunk(self.element, self.ty, &origin, &shape),
            Some(bytes) => lv.to_chunk(self.element, self.ty, bytes, &origin, &shape)?,
        };
        Ok(c)
    }
}

fn fixed_bytes(b: ArrayBytes<'_>) -> Result<Vec<u8>, String> {
    b.into_fixed()
        .map(Cow::into_owned)
        .map_err(|e| e.to_string())
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    let msg = p
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default();
    one_line(&msg).chars().take(120).collect()
}

impl BrickSource for ZarrBricks {
    fn read_brick(
        &self,
        level: u32,
        _brick: u64,
        bbox: &BrickBox,
        out: &mut Vec<u8>,
        stages: &mut ReadStages,
    ) -> Result<u64, StoreError> {
        let start = Instant::now();
        let lv = self.levels.get(level as usize).ok_or_else(|| {
            self.store_error(format!(
                "no level {level} (the image has {})",
                self.levels.len()
            ))
        })?;
        let vs = self.ty.size();
        let h = u64::from(self.halo);
        let [px, py, pz] = bbox.padded.map(|v| v as usize);
        // The box of source voxels: the padded box clamped into the level.
        let mut lo = [0u64; 3];
        let mut hi = [0u64; 3];
        let mut left = [0usize; 3];
        for a in 0..3 {
            let o = bbox.core_origin[a];
            lo[a] = o.saturating_sub(h);
            hi[a] = (o + bbox.core[a] + h).min(lv.dims[a]);
            left[a] = (lo[a] + h - o) as usize;
        }
        // Every byte is written below (the units tile the source box, replication fills the
        // rest), so a reused buffer of the right size is not cleared first.
        out.truncate(px * py * pz * vs);
        out.resize(px * py * pz * vs, 0);
        let shape = lv.array.shape();
        let ranges: Vec<std::ops::Range<u64>> = (0..shape.len())
            .map(|a| match lv.fixed[a] {
                Some(i) => i..i + 1,
                None => {
                    let s = lv.xyz.iter().position(|&x| x == a).unwrap_or(0);
                    lo[s]..hi[s]
                }
            })
            .collect();
        let units = lv
            .grid
            .chunks_in_array_subset(&ArraySubset::new_with_ranges(&ranges))
            .ok()
            .flatten()
            .ok_or_else(|| self.store_error(format!("level {level}: brick outside the grid")))?;
        let (mut read, mut fetched) = (Duration::ZERO, 0u64);
        for idx in units.indices().iter() {
            let c = self.unit(level, lv, &idx, &mut read, &mut fetched)?;
            copy_unit(&c, lo, hi, bbox, h, vs, out);
        }
        replicate(out, [px, py, pz], left, hi.map(|v| v as usize), lo, vs);
        stages.read += read;
        stages.decode += start.elapsed().saturating_sub(read);
        Ok(fetched)
    }

    fn set_cache_budget(&self, bytes: u64) {
        self.cache.set_budget(bytes);
    }

    fn cached_bytes(&self) -> u64 {
        self.cache.bytes()
    }

    fn bytes_fetched(&self) -> u64 {
        self.store.total.load(Ordering::Relaxed)
    }
}
