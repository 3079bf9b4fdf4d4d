//! OME-Zarr images and plain Zarr arrays as a [`VolumeSource`], through `zarrs`.
//!
//! What is read:
//!
//! * **OME-Zarr** (NGFF 0.4 on Zarr v2: `multiscales` in the group's `.zattrs`; NGFF 0.5 on
//!   Zarr v3: `ome.multiscales` in the group's `zarr.json` attributes; a `bioformats2raw`
//!   layout's image `0` too). The first multiscale image is read; its `axes` say which array
//!   axis is x, y, z (type `space`, by name when they are named `x`, `y`, `z`, else in order
//!   z, y, x), channel (type `channel`) and time (type `time`); `--zarr-level N` picks dataset
//!   `N`, `--channel C` / `--time T` an index of those axes (0 by default). The spacing is the
//!   product of the dataset's and the multiscale's `scale` transformations, the origin their
//!   composed `translation`s (voxel 0's centre), both given z, y, x in the metadata and
//!   turned into brickcast's x, y, z. `--spacing`, when given, replaces the spacing.
//! * **Plain Zarr arrays** (v2 `.zarray`, v3 `zarr.json` of node type `array`): three axes
//!   taken as z, y, x (numpy's order), or, for a v3 array, named by its `dimension_names`
//!   (`t`, `c`, `z`, `y`, `x`); spacing from `--spacing` (default 1).
//!
//! Codecs: whatever `zarrs` decodes with the features enabled here — v3 `bytes` (either
//! endianness), `transpose`, `gzip`, `zstd`, `blosc`, `crc32c`, `sharding_indexed`; v2
//! (numcodecs) `zlib`, `gzip`, `zstd`, `blosc`, no compressor. Any other codec is refused by
//! name when the array is opened.
//!
//! Data types: `uint8`, `int8`, `uint16`, `int16`, `uint32`, `int32`, `uint64`, `int64`,
//! `float16`, `float32`, `float64` (v2: `|u1`, `|i1`, `<u2`, `>i4`, `<f8`, …). The samples
//! become stored voxels by the one rule of [`brickcast_store::sample`] (through
//! [`Converted`]): uint8, uint16, int16 and float32 as they are; int8 as int16; the 32- and
//! 64-bit integers as the first of int16, uint16 that holds every value (a first pass over
//! the array finds the range), else float32 when every value is an integer within ±2^24,
//! else refused unless `--dtype f32` accepts the rounding; float16 widened to float32
//! (exact); float64 as float32 when every value survives the rounding (a first pass checks),
//! else refused unless `--dtype f32` accepts it. Every other type (bool, complex, strings,
//! raw bits) is refused by name; a `--dtype` other than f32 is ignored.
//!
//! Voxels stream chunk row by chunk row: all chunks (for a sharded array, subchunks) that
//! intersect one chunk depth of z are decoded together (by zarrs, in parallel) into a slab
//! that is kept until the slices in it have been delivered; the slab is the only voxel memory
//! held. A slab larger than [`SLAB_BUDGET`] is cut into thinner ones (decoding the chunks once
//! per piece) so that memory stays bounded for any chunking. Missing chunks read as the
//! array's fill value, as the Zarr specification says.
//!
//! Nothing is allocated from an untrusted size (`bounded.rs`): a decoded chunk (subchunk) may
//! hold at most [`MAX_CHUNK_BYTES`]; before zarrs reads a chunk or shard file, its length is
//! checked against [`stored_bound`] of its decoded size (twice it plus 1 MiB), every byte
//! range a shard index names must lie inside the file, and metadata files may hold at most
//! [`MAX_METADATA_BYTES`]. A chunk file that is not a regular file (a FIFO, a directory, a
//! dangling link) is an error; an error reading a chunk names the chunk's file. A panic inside
//! zarrs is caught and becomes an error naming the array.
//!
//! **In place** ([`ZarrBricks`], `bricks.rs`): the same image, found and laid out by the same
//! code (metadata, axes, selection, spacing, origin), read without converting it — a
//! [`brickcast_store::BrickSource`] whose bricks are assembled on demand from the chunks (for
//! a sharded array the inner chunks) they overlap, every coarser dataset a level, decoded
//! chunks kept in a chunk cache shared by the renderer's readers (`chunk_cache.rs`), each
//! dataset's array and its units in `dataset.rs`. Only the types a store holds (uint8,
//! uint16, int16, float32) and those widened exactly (int8, float16) render in place; the
//! others must be converted. The metadata files are read through a small key reader
//! (`metadata::MetaKeys`): a directory, or for an image at an `http://` URL
//! ([`ZarrBricks::open_url`]) the HTTP store of `http_store.rs`, which also fetches its chunks
//! by key and its shards' inner chunks by byte range.

mod bounded;
mod bricks;
mod chunk_cache;
mod dataset;
mod http_store;
mod metadata;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use brickcast_store::input::HeaderOptions;
use brickcast_store::sample::{SampleType, Scaling};
use brickcast_store::{Converted, InputError, SampleMeta, SampleSource, VolumeMeta, VolumeSource};
use zarrs::array::data_type::{
    Float16DataType, Float32DataType, Float64DataType, Int16DataType, Int32DataType, Int64DataType,
    Int8DataType, UInt16DataType, UInt32DataType, UInt64DataType, UInt8DataType,
};
use zarrs::array::{Array, ArrayShardedExt, ArraySubset};
use zarrs::filesystem::FilesystemStore;

use bounded::BoundedStore;
pub use bounded::{stored_bound, MAX_METADATA_BYTES};
pub use bricks::{InPlaceOptions, ZarrBricks, DEFAULT_CHUNK_CACHE};
use metadata::{find_image, layout, Axis, AxisKind, Image, Layout};

use crate::InputOptions;

/// Most bytes of decoded voxels one slab may hold (1 GiB).
pub const SLAB_BUDGET: u64 = 1 << 30;

/// Most bytes one decoded chunk (subchunk, for a sharded array) may hold: zarrs decodes a
/// whole chunk to read any part of it (1 GiB).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;

fn format_err(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Format {
        path: path.to_path_buf(),
        what: one_line(&what.into()),
    }
}

fn unsupported(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Unsupported {
        path: path.to_path_buf(),
        what: one_line(&what.into()),
    }
}

/// A message from a library squeezed onto one line (and cut at 400 characters).
fn one_line(s: &str) -> String {
    let l = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if l.chars().count() > 400 {
        format!("{}…", l.chars().take(400).collect::<String>())
    } else {
        l
    }
}

/// How the array's elements are decoded: as one of the input sample types, or as IEEE half
/// floats, widened to f32 here (exactly).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Element {
    Plain(SampleType),
    F16,
}

impl Element {
    fn bytes(self) -> usize {
        match self {
            Element::Plain(t) => t.size(),
            Element::F16 => 2,
        }
    }
    fn sample(self) -> SampleType {
        match self {
            Element::Plain(t) => t,
            Element::F16 => SampleType::F32,
        }
    }
}

/// An open OME-Zarr image or Zarr array as raw samples, before conversion.
pub struct ZarrArray {
    /// The array's directory (named in errors).
    dir: PathBuf,
    store: Arc<BoundedStore>,
    array: Array<BoundedStore>,
    meta: SampleMeta,
    element: Element,
    layout: Layout,
    /// Decoded elements of slices `slab_z .. slab_z + slab_n`, native byte order, in the
    /// array's C order over the slab's subset.
    slab: Vec<u8>,
    slab_z: u64,
    slab_n: u64,
    /// Most bytes of one slab ([`SLAB_BUDGET`] unless set), shared with the [`ZarrSource`].
    slab_budget: Arc<AtomicU64>,
    /// Element strides of the slab's subset per array axis.
    strides: Vec<usize>,
    next: u64,
}

/// An open OME-Zarr image or Zarr array, streamed slice by slice and converted to stored
/// voxels by the rule of [`brickcast_store::sample`].
pub struct ZarrSource {
    dir: PathBuf,
    inner: Converted<ZarrArray>,
    slab_budget: Arc<AtomicU64>,
}

impl std::fmt::Debug for ZarrSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZarrSource")
            .field("dir", &self.dir)
            .field("meta", self.inner.meta())
            .finish_non_exhaustive()
    }
}

/// Runs `f`, which calls into zarrs, turning a panic inside it (or inside one of its rayon
/// tasks, which rayon hands back to the caller) into an error naming `path`.
fn guarded<T>(path: &Path, f: impl FnOnce() -> Result<T, InputError>) -> Result<T, InputError> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        let msg: String = one_line(&msg).chars().take(120).collect();
        Err(format_err(
            path,
            format!("the Zarr decoder failed on this array (it panicked: {msg})"),
        ))
    })
}

/// Opens the OME-Zarr image or Zarr array at `path`.
pub fn open_zarr(path: &Path, opts: &InputOptions) -> Result<ZarrSource, InputError> {
    let rounding = HeaderOptions::from_raw(&opts.raw).rounding;
    let budget = Arc::new(AtomicU64::new(SLAB_BUDGET));
    let b = budget.clone();
    let inner = Converted::open(
        path,
        || guarded(path, || open_array(path, opts, b.clone())),
        Scaling::IDENTITY,
        rounding,
    )?;
    Ok(ZarrSource {
        dir: path.to_path_buf(),
        inner,
        slab_budget: budget,
    })
}

impl ZarrSource {
    /// Sets the most bytes one slab may hold (at least one slice is always read): a smaller
    /// budget reads a chunk row in thinner slabs, decoding its chunks once per slab.
    pub fn set_slab_budget(&mut self, bytes: u64) {
        self.slab_budget.store(bytes, Ordering::Relaxed);
    }

    /// The type of the array's samples (before conversion).
    pub fn sample_type(&self) -> SampleType {
        self.inner.conversion().from
    }
}

impl VolumeSource for ZarrSource {
    fn meta(&self) -> &VolumeMeta {
        self.inner.meta()
    }

    fn read_slice(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        self.inner.read_slice(buf)
    }
}

fn open_array(
    path: &Path,
    opts: &InputOptions,
    slab_budget: Arc<AtomicU64>,
) -> Result<ZarrArray, InputError> {
    let image = find_image(path, opts.zarr_level)?;
    let dir = image.root.join(image.array_path.trim_start_matches('/'));
    let fs = FilesystemStore::new(&image.root)
        .map_err(|e| format_err(&image.root, format!("cannot open as a Zarr store: {e}")))?;
    let store = Arc::new(BoundedStore::new(image.root.clone(), fs));
    let meta_path = if dir.join("zarr.json").exists() {
        dir.join("zarr.json")
    } else if dir.join(".zarray").exists() {
        dir.join(".zarray")
    } else {
        return Err(format_err(&dir, "no array here (no zarr.json or .zarray)"));
    };
    let array = Array::open(store.clone(), &image.array_path)
        .map_err(|e| unsupported_or_format(&meta_path, &e.to_string()))?;
    let Described {
        element,
        layout,
        dims,
        spacing,
        origin,
    } = describe(&meta_path, &array, &image, opts)?;
    Ok(ZarrArray {
        dir,
        store,
        array,
        meta: SampleMeta {
            dims,
            sample: element.sample(),
            spacing,
            origin,
        },
        element,
        layout,
        slab: Vec::new(),
        slab_z: 0,
        slab_n: 0,
        slab_budget,
        strides: Vec::new(),
        next: 0,
    })
}

/// What the converter and the in-place reader both take from an array's metadata.
struct Described {
    element: Element,
    layout: Layout,
    /// Voxels along x, y, z.
    dims: [u64; 3],
    /// From the scale transformations (or `--spacing`), x, y, z.
    spacing: [f64; 3],
    /// From the translations, x, y, z.
    origin: [f64; 3],
}

/// The element type, axes, dimensions, spacing and origin of `array` (whose metadata file is
/// `meta_path`) as `image` and `opts` say; refused when a decoded chunk (subchunk) would
/// exceed [`MAX_CHUNK_BYTES`].
fn describe<S: ?Sized>(
    meta_path: &Path,
    array: &Array<S>,
    image: &Image,
    opts: &InputOptions,
) -> Result<Described, InputError> {
    let shape = array.shape().to_vec();
    let axes = match &image.axes {
        Some(a) => a.clone(),
        None => default_axes(meta_path, array, &shape)?,
    };
    let layout = layout(meta_path, &shape, &axes, opts)?;
    let dt = array.data_type();
    let element = if dt.is::<UInt8DataType>() {
        Element::Plain(SampleType::U8)
    } else if dt.is::<Int8DataType>() {
        Element::Plain(SampleType::I8)
    } else if dt.is::<UInt16DataType>() {
        Element::Plain(SampleType::U16)
    } else if dt.is::<Int16DataType>() {
        Element::Plain(SampleType::I16)
    } else if dt.is::<UInt32DataType>() {
        Element::Plain(SampleType::U32)
    } else if dt.is::<Int32DataType>() {
        Element::Plain(SampleType::I32)
    } else if dt.is::<UInt64DataType>() {
        Element::Plain(SampleType::U64)
    } else if dt.is::<Int64DataType>() {
        Element::Plain(SampleType::I64)
    } else if dt.is::<Float16DataType>() {
        Element::F16
    } else if dt.is::<Float32DataType>() {
        Element::Plain(SampleType::F32)
    } else if dt.is::<Float64DataType>() {
        Element::Plain(SampleType::F64)
    } else {
        return Err(unsupported(
            meta_path,
            format!(
                "data type {dt} (brickcast reads uint8, int8, uint16, int16, uint32, int32, \
                 uint64, int64, float16, float32 and float64)"
            ),
        ));
    };
    let dims = layout.xyz.map(|a| shape[a]);
    if dims.contains(&0) {
        return Err(format_err(
            meta_path,
            format!("array shape {shape:?} has an empty spatial axis"),
        ));
    }
    if let Some(&d) = dims.iter().find(|&&d| d > brickcast_store::MAX_DIM) {
        return Err(InputError::Geometry {
            path: meta_path.to_path_buf(),
            source: brickcast_store::GeometryError::TooLarge(d),
        });
    }
    let mut spacing = match &image.scale {
        Some(s) => layout.xyz.map(|a| s[a]),
        None => [1.0; 3],
    };
    if let Some(s) = opts.raw.spacing {
        spacing = s;
    }
    if spacing.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(format_err(
            meta_path,
            format!(
                "spacing {},{},{} (from the scale transformation): every spacing must be \
                 finite and positive",
                spacing[0], spacing[1], spacing[2]
            ),
        ));
    }
    let origin = match &image.translation {
        Some(t) => layout.xyz.map(|a| t[a]),
        None => [0.0; 3],
    };
    // A whole chunk is decoded to read any of it: refuse chunks too large to decode.
    let grid = array.subchunk_grid();
    let zero = vec![0u64; shape.len()];
    if let Ok(Some(cs)) = grid.chunk_shape_u64(&zero) {
        let bytes = cs
            .iter()
            .try_fold(element.bytes() as u64, |b, &n| b.checked_mul(n))
            .unwrap_or(u64::MAX);
        if bytes > MAX_CHUNK_BYTES {
            return Err(unsupported(
                meta_path,
                format!(
                    "chunks of {cs:?} ({bytes} bytes decoded) are larger than the {} MiB this \
                     reader decodes at once",
                    MAX_CHUNK_BYTES >> 20
                ),
            ));
        }
    }
    Ok(Described {
        element,
        layout,
        dims,
        spacing,
        origin,
    })
}

/// Errors from zarrs opening an array: an unknown codec or data type is "unsupported", the
/// rest are format errors.
fn unsupported_or_format(path: &Path, msg: &str) -> InputError {
    let m = msg.to_ascii_lowercase();
    if m.contains("unsupported") || m.contains("not supported") || m.contains("unknown") {
        unsupported(path, msg)
    } else {
        format_err(path, format!("invalid array metadata: {msg}"))
    }
}

/// The axes of a plain array: its v3 `dimension_names` when they name t, c, z, y, x; else, for
/// three dimensions, z, y, x.
fn default_axes<S: ?Sized>(
    meta_path: &Path,
    array: &Array<S>,
    shape: &[u64],
) -> Result<Vec<Axis>, InputError> {
    if let Some(names) = array.dimension_names() {
        if names.iter().all(Option::is_some) {
            let axes: Vec<Axis> = names
                .iter()
                .map(|n| Axis::from_name(n.as_deref().unwrap_or("")))
                .collect();
            if axes.iter().filter(|a| a.kind == AxisKind::Space).count() == 3 {
                return Ok(axes);
            }
        }
    }
    match shape.len() {
        3 => Ok(["z", "y", "x"].iter().map(|n| Axis::from_name(n)).collect()),
        n => Err(unsupported(
            meta_path,
            format!(
                "a {n}-D Zarr array without OME axes metadata or dimension names: brickcast \
                 reads 3-D arrays (z, y, x), or OME-Zarr images whose axes say which is which"
            ),
        )),
    }
}

impl ZarrArray {
    /// Elements in one z-slice.
    fn slice_elements(&self) -> u64 {
        self.meta.dims[0] * self.meta.dims[1]
    }

    /// Tells the store the bound of every chunk (shard) file the read of `subset` may touch:
    /// [`stored_bound`] of its decoded size. A chunk whose decoded size exceeds
    /// [`MAX_CHUNK_BYTES`] (irregular grids can hold some) is refused here.
    fn set_bounds(&self, subset: &ArraySubset) -> Result<(), InputError> {
        let grid = self.array.chunk_grid();
        let chunks = match grid.chunks_in_array_subset(subset) {
            Ok(Some(c)) => c,
            _ => return Ok(()),
        };
        // A regular grid gives every chunk the same bound: one number, not a key per chunk
        // (a slab of a finely chunked array touches millions).
        let mut uniform: Option<Option<(u64, u64)>> = None;
        for c in chunks.indices().iter() {
            let b = self.chunk_bound(&c)?;
            match uniform {
                None => uniform = Some(b),
                Some(u) if u == b => {}
                Some(_) => {
                    uniform = None;
                    break;
                }
            }
        }
        if let Some(Some(b)) = uniform {
            self.store.set_uniform_bound(b);
            return Ok(());
        }
        let mut bounds = Vec::new();
        for c in chunks.indices().iter() {
            if let Some((decoded, bound)) = self.chunk_bound(&c)? {
                let key = self.array.chunk_key(&c);
                bounds.push((key.as_str().to_string(), decoded, bound));
            }
        }
        self.store.set_bounds(bounds);
        Ok(())
    }

    /// The decoded size of chunk (shard) `c` and the most bytes its file may hold; an error
    /// when it is a chunk too large to decode at once.
    fn chunk_bound(&self, c: &[u64]) -> Result<Option<(u64, u64)>, InputError> {
        let grid = self.array.chunk_grid();
        let Ok(Some(shape)) = grid.chunk_shape_u64(c) else {
            return Ok(None);
        };
        let decoded = shape
            .iter()
            .try_fold(self.element.bytes() as u64, |b, &n| b.checked_mul(n))
            .unwrap_or(u64::MAX);
        let parts = match self.array.subchunk_shape() {
            Some(s) => shape
                .iter()
                .zip(s.iter())
                .map(|(&n, d)| n.div_ceil(d.get()))
                .try_fold(1u64, |a, n| a.checked_mul(n))
                .unwrap_or(u64::MAX),
            None if decoded > MAX_CHUNK_BYTES => {
                let key = self.array.chunk_key(c);
                let file = chunk_file(&self.dir, &self.array, key.as_str());
                return Err(unsupported(
                    &file,
                    format!(
                        "chunk {c:?} of {shape:?} ({decoded} bytes decoded) is larger than the \
                         {} MiB this reader decodes at once",
                        MAX_CHUNK_BYTES >> 20
                    ),
                ));
            }
            None => 1,
        };
        Ok(Some((decoded, stored_bound(decoded, parts))))
    }

    /// The z range of the chunk row that holds slice `z`, cut to the slab budget.
    fn slab_range(&self, z: u64) -> (u64, u64) {
        let nz = self.meta.dims[2];
        let za = self.layout.xyz[2];
        let grid = self.array.subchunk_grid();
        let mut idx: Vec<u64> = self.layout.fixed.iter().map(|f| f.unwrap_or(0)).collect();
        idx[za] = z;
        // Slices are read in order, so a slab starts at `z` (a chunk's first slice, or the
        // first after the budget cut the chunk row short) and ends with the chunk.
        let mut end = z + 1;
        if let Ok(Some(c)) = grid.chunk_indices(&idx) {
            if let Ok(Some(s)) = grid.subset(&c) {
                end = end.max(s.start()[za] + s.shape()[za]);
            }
        }
        let slice = self.slice_elements() * self.element.bytes() as u64;
        let most = (self.slab_budget.load(Ordering::Relaxed) / slice.max(1)).max(1);
        (z, end.min(nz).min(z + most))
    }

    fn load_slab(&mut self, z: u64) -> Result<(), InputError> {
        let (z0, z1) = self.slab_range(z);
        let shape = self.array.shape();
        let ranges: Vec<std::ops::Range<u64>> = (0..shape.len())
            .map(|a| {
                if a == self.layout.xyz[2] {
                    z0..z1
                } else if let Some(i) = self.layout.fixed[a] {
                    i..i + 1
                } else {
                    0..shape[a]
                }
            })
            .collect();
        let subset = ArraySubset::new_with_ranges(&ranges);
        self.slab = Vec::new();
        self.set_bounds(&subset)?;
        let bytes: zarrs::array::ArrayBytes<'static> =
            match self.array.retrieve_array_subset(&subset) {
                Ok(b) => b,
                Err(e) => return Err(self.chunk_error(&subset, e)),
            };
        let raw = bytes
            .into_fixed()
            .map_err(|e| format_err(&self.dir, e.to_string()))?;
        let want = (z1 - z0) * self.slice_elements() * self.element.bytes() as u64;
        if raw.len() as u64 != want {
            return Err(format_err(
                &self.dir,
                format!("decoded {} bytes for {want} voxel bytes", raw.len()),
            ));
        }
        self.slab = raw.into_owned();
        let sub_shape: Vec<u64> = ranges.iter().map(|r| r.end - r.start).collect();
        let mut strides = vec![1usize; sub_shape.len()];
        for a in (0..sub_shape.len().saturating_sub(1)).rev() {
            strides[a] = strides[a + 1] * sub_shape[a + 1] as usize;
        }
        self.strides = strides;
        self.slab_z = z0;
        self.slab_n = z1 - z0;
        Ok(())
    }

    /// The error of a failed slab read, naming the first chunk of it that fails to decode
    /// (each is read again alone to find it).
    fn chunk_error(&self, subset: &ArraySubset, e: zarrs::array::ArrayError) -> InputError {
        let grid = self.array.chunk_grid();
        if let Ok(Some(chunks)) = grid.chunks_in_array_subset(subset) {
            for c in chunks.indices().iter() {
                let c: Vec<u64> = c.to_vec();
                if let Err(ce) = self
                    .array
                    .retrieve_chunk::<zarrs::array::ArrayBytes<'static>>(&c)
                {
                    let key = self.array.chunk_key(&c);
                    let file = chunk_file(&self.dir, &self.array, key.as_str());
                    return format_err(&file, format!("cannot read chunk {c:?}: {ce}"));
                }
            }
        }
        format_err(
            &self.dir,
            format!(
                "cannot read z {}..: {e}",
                subset.start()[self.layout.xyz[2]]
            ),
        )
    }
}

/// The file of chunk key `key` (relative to the store root) of the array at `dir`.
fn chunk_file(dir: &Path, array: &Array<BoundedStore>, key: &str) -> PathBuf {
    // The key is relative to the store root; the array path is its prefix.
    let prefix = array.path().as_str().trim_start_matches('/');
    let rel = key
        .strip_prefix(prefix)
        .unwrap_or(key)
        .trim_start_matches('/');
    dir.join(rel)
}

impl SampleSource for ZarrArray {
    fn sample_meta(&self) -> &SampleMeta {
        &self.meta
    }

    fn read_samples(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        // Guarded here, not only in `ZarrSource::read_slice`: the conversion's first pass
        // reads through this too.
        let dir = self.dir.clone();
        guarded(&dir, || self.read_samples_unguarded(buf))
    }
}

impl ZarrArray {
    fn read_samples_unguarded(&mut self, buf: &mut [u8]) -> Result<(), InputError> {
        let z = self.next;
        if z >= self.meta.dims[2] {
            return Err(format_err(
                &self.dir,
                format!("slice {z} read past the last"),
            ));
        }
        if !(self.slab_z..self.slab_z + self.slab_n).contains(&z) || self.slab.is_empty() {
            self.load_slab(z)?;
        }
        let es = self.element.bytes();
        let os = self.meta.sample.size();
        let [nx, ny, _] = self.meta.dims.map(|d| d as usize);
        let [ax, ay, az] = self.layout.xyz;
        let (sx, sy, sz) = (self.strides[ax], self.strides[ay], self.strides[az]);
        let base = (z - self.slab_z) as usize * sz;
        for y in 0..ny {
            let row = base + y * sy;
            let out = &mut buf[y * nx * os..(y + 1) * nx * os];
            match self.element {
                Element::Plain(_) if sx == 1 => {
                    out.copy_from_slice(&self.slab[row * es..(row + nx) * es]);
                }
                Element::Plain(_) => {
                    for x in 0..nx {
                        let i = (row + x * sx) * es;
                        out[x * es..(x + 1) * es].copy_from_slice(&self.slab[i..i + es]);
                    }
                }
                Element::F16 => {
                    for x in 0..nx {
                        let i = (row + x * sx) * es;
                        let h = u16::from_ne_bytes([self.slab[i], self.slab[i + 1]]);
                        let f = crate::tiff::f16_to_f32(h);
                        out[x * 4..x * 4 + 4].copy_from_slice(&f.to_ne_bytes());
                    }
                }
            }
        }
        // zarrs decodes to native byte order; the source delivers little-endian.
        if cfg!(target_endian = "big") && os > 1 {
            for v in buf.chunks_exact_mut(os) {
                v.reverse();
            }
        }
        self.next += 1;
        if self.next >= self.slab_z + self.slab_n {
            self.slab = Vec::new();
        }
        Ok(())
    }
}
