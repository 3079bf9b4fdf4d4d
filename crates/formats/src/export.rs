//! `brickcast export`: a store as an OME-Zarr 0.5 image (Zarr v3), so that napari,
//! Neuroglancer or any NGFF reader can open it.
//!
//! Layout of `out.zarr`:
//!
//! * `zarr.json` — the root group; its attributes hold `ome.version = "0.5"` and one
//!   `ome.multiscales` image with axes `z`, `y`, `x` (type `space`, no unit: a store records
//!   none) and one dataset per store level;
//! * `0/`, `1/`, … — one array per store level (level 0 the finest), shape `[nz, ny, nx]`,
//!   `dimension_names` `["z", "y", "x"]`, the store's voxel type (`uint8`, `uint16`, `int16`,
//!   `float32`), fill value 0, regular chunks of `C³` voxels (`C` the smallest multiple of the
//!   brick size that is at least 64 unless chosen), chunk keys `c/z/y/x`, each chunk
//!   compressed with zstd (level 3 by default) or not at all. Dataset `l` has the
//!   transformations `scale` = `2^l · spacing` and `translation` = `origin + (2^l − 1)/2 ·
//!   spacing` (z, y, x order), the store's own placement of its levels (`docs/format.md` §
//!   Levels).
//!
//! Why zstd: it is a codec of the Zarr v3 specification that every v3 reader decodes
//! (zarr-python, tensorstore, zarrs, Neuroglancer), it decodes faster than gzip, and at level
//! 3 it is cheap to encode: CThead (256×256×113 u16, four levels) exports to 8.1 MB in 0.8 s
//! against 20.0 MB uncompressed. `none` remains for readers without it.
//!
//! The chunks are written chunk row by chunk row (all chunks of one z-range of a level), each
//! chunk assembled from the bricks that overlap it, the chunks of a row in parallel: memory
//! is a chunk and a few bricks per thread, never a level. Everything goes to a hidden
//! temporary directory beside the output that is renamed into place when complete, so a
//! failure, Ctrl-C or SIGTERM leaves nothing behind; the temporary is locked by this process,
//! and the leftover of an export that was killed (SIGKILL, a crash) is removed by the next
//! export of the same output ([`AtomicFile::create_dir`] gives the rule).

use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

use brickcast_store::{
    check_output, level_offset, level_spacing, AtomicFile, BrickData, OutputError, Storage, Store,
    StoreError, VoxelType,
};
use rayon::prelude::*;
use serde_json::{json, Value};
use zarrs::array::codec::ZstdCodec;
use zarrs::array::{data_type, ArrayBuilder, ArrayBytes};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::GroupBuilder;

/// How the exported chunks are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportCodec {
    /// Raw little-endian voxels.
    None,
    /// zstd at this level (1..=22).
    Zstd(i32),
}

/// The default: zstd level 3 (see the module documentation for why).
impl Default for ExportCodec {
    fn default() -> Self {
        ExportCodec::Zstd(3)
    }
}

impl fmt::Display for ExportCodec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExportCodec::None => f.write_str("none"),
            ExportCodec::Zstd(l) => write!(f, "zstd:{l}"),
        }
    }
}

impl FromStr for ExportCodec {
    type Err = String;
    /// `none`, `zstd` or `zstd:LEVEL` (1..=22).
    fn from_str(s: &str) -> Result<Self, String> {
        let t = s.trim().to_ascii_lowercase();
        match t.split_once(':') {
            None if t == "none" => Ok(ExportCodec::None),
            None if t == "zstd" => Ok(ExportCodec::default()),
            Some(("zstd", l)) => match l.parse::<i32>() {
                Ok(l) if (1..=22).contains(&l) => Ok(ExportCodec::Zstd(l)),
                _ => Err(format!("zstd level `{l}` is not a whole number in 1..=22")),
            },
            _ => Err("expected `none`, `zstd` or `zstd:LEVEL` (LEVEL 1..=22)".into()),
        }
    }
}

/// Most voxels per chunk edge.
pub const MAX_CHUNK: u32 = 512;

/// Options of [`export_store`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExportOptions {
    pub codec: ExportCodec,
    /// Chunk edge in voxels (1..=[`MAX_CHUNK`]); `None`: the smallest multiple of the brick
    /// size that is at least 64 (a multiple reads every brick once).
    pub chunk: Option<u32>,
}

/// What [`export_store`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExportSummary {
    /// Arrays written: the store's levels.
    pub levels: u32,
    /// Chunk edge used.
    pub chunk: u32,
    /// Chunks written over all levels (chunks equal to the fill value included; zarrs leaves
    /// those out of the output, as Zarr allows).
    pub chunks: u64,
}

/// An export that failed. Each message is one line naming the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Reading the store failed (a bad brick, an I/O error).
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The output path cannot take the export (its directory is missing, …).
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The output already exists; an export never replaces a directory tree.
    #[error("{path}: cannot write the OME-Zarr export: it already exists (remove it or choose another path)")]
    Exists { path: PathBuf },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// zarrs refused to create or write an array (the message says why).
    #[error("{path}: cannot write the OME-Zarr export: {what}")]
    Zarr { path: PathBuf, what: String },
    /// The chunk size is outside 1..=[`MAX_CHUNK`].
    #[error("chunk size {0} is outside 1..={MAX_CHUNK}")]
    Chunk(u32),
    #[error("interrupted")]
    Interrupted,
}

/// The default chunk edge for bricks of `k` voxels: the smallest multiple of `k` that is at
/// least 64.
pub fn default_chunk(k: u32) -> u32 {
    k * 64u32.div_ceil(k.max(1))
}

/// Exports every level of `store` to the OME-Zarr 0.5 image `out` (a directory that must not
/// exist). `progress(done, total)` counts chunks; `cancel` stops between chunks.
pub fn export_store<S: Storage + Sync>(
    store: &Store<S>,
    out: &Path,
    opts: ExportOptions,
    progress: &mut dyn FnMut(u64, u64),
    cancel: &AtomicBool,
) -> Result<ExportSummary, ExportError> {
    check_new_output(out)?;
    let k = store.header().brick;
    let chunk = opts.chunk.unwrap_or_else(|| default_chunk(k));
    if !(1..=MAX_CHUNK).contains(&chunk) {
        return Err(ExportError::Chunk(chunk));
    }
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "export".into());
    let io_err = |path: &Path, e: io::Error| ExportError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    // Removed on drop: a failed or interrupted export leaves nothing; locked while this
    // process lives, and leftovers of killed exports of `out` removed first (`AtomicFile`).
    let tmp = AtomicFile::create_dir(out).map_err(|e| io_err(out, e))?;
    let zerr = |what: String| ExportError::Zarr {
        path: out.to_path_buf(),
        what: what.split_whitespace().collect::<Vec<_>>().join(" "),
    };
    let fs_store = Arc::new(
        FilesystemStore::new(tmp.temp_path()).map_err(|e| zerr(format!("cannot create: {e}")))?,
    );

    let levels = store.level_count();
    let views: Vec<Store<S>> = (0..levels)
        .map(|l| store.level(l))
        .collect::<Result<_, _>>()?;
    let chunks_of = |d: [u64; 3]| d.map(|n| n.div_ceil(chunk as u64));
    let total: u64 = views
        .iter()
        .map(|v| chunks_of(v.header().dims).iter().product::<u64>())
        .sum();

    let h0 = store.header();
    let zyx = |v: [f64; 3]| json!([v[2], v[1], v[0]]);
    let datasets: Vec<Value> = (0..levels)
        .map(|l| {
            let s = level_spacing(h0.spacing, l);
            let off = level_offset(h0.spacing, l);
            let t = [0, 1, 2].map(|a| h0.origin[a] + off[a]);
            json!({
                "path": l.to_string(),
                "coordinateTransformations": [
                    {"type": "scale", "scale": zyx(s)},
                    {"type": "translation", "translation": zyx(t)},
                ],
            })
        })
        .collect();
    let ome = json!({
        "version": "0.5",
        "multiscales": [{
            "name": name.trim_end_matches(".zarr"),
            "axes": [
                {"name": "z", "type": "space"},
                {"name": "y", "type": "space"},
                {"name": "x", "type": "space"},
            ],
            "datasets": datasets,
        }],
    });
    let mut attrs = serde_json::Map::new();
    attrs.insert("ome".into(), ome);
    GroupBuilder::new()
        .attributes(attrs)
        .build(fs_store.clone(), "/")
        .map_err(|e| zerr(e.to_string()))?
        .store_metadata()
        .map_err(|e| zerr(e.to_string()))?;

    let done = AtomicU64::new(0);
    progress(0, total);
    for (l, view) in views.iter().enumerate() {
        let h = view.header();
        let dims = h.dims;
        let dt = match h.voxel_type {
            VoxelType::U8 => data_type::uint8(),
            VoxelType::U16 => data_type::uint16(),
            VoxelType::I16 => data_type::int16(),
            VoxelType::F32 => data_type::float32(),
        };
        let c = chunk as u64;
        let mut builder = ArrayBuilder::new(
            vec![dims[2], dims[1], dims[0]],
            vec![c, c, c],
            dt,
            zarrs::array::FillValue::from(vec![0u8; h.voxel_type.size()]),
        );
        builder.dimension_names(Some(["z", "y", "x"]));
        if let ExportCodec::Zstd(level) = opts.codec {
            builder.bytes_to_bytes_codecs(vec![Arc::new(ZstdCodec::new(level, false))]);
        }
        let array = builder
            .build(fs_store.clone(), &format!("/{l}"))
            .map_err(|e| zerr(format!("level {l}: {e}")))?;
        array
            .store_metadata()
            .map_err(|e| zerr(format!("level {l}: {e}")))?;
        let [ncx, ncy, ncz] = chunks_of(dims);
        for cz in 0..ncz {
            if cancel.load(Ordering::Relaxed) {
                return Err(ExportError::Interrupted);
            }
            let row: Vec<(u64, u64)> = (0..ncy)
                .flat_map(|cy| (0..ncx).map(move |cx| (cx, cy)))
                .collect();
            row.par_iter().try_for_each(|&(cx, cy)| {
                if cancel.load(Ordering::Relaxed) {
                    return Err(ExportError::Interrupted);
                }
                let bytes = assemble_chunk(view, [cx, cy, cz], c)?;
                array
                    .store_chunk(&[cz, cy, cx], ArrayBytes::new_flen(bytes))
                    .map_err(|e| zerr(format!("level {l} chunk [{cz}, {cy}, {cx}]: {e}")))?;
                done.fetch_add(1, Ordering::Relaxed);
                Ok(())
            })?;
            progress(done.load(Ordering::Relaxed), total);
        }
    }
    // Temporary directories are created 0700; a finished export is an ordinary directory (the
    // umask's permissions). Last chances before the rename: an interrupt, and an empty
    // directory made meanwhile (rename(2) would replace it).
    tmp.commit_with(
        || {
            if cancel.load(Ordering::Relaxed) {
                return Err(ExportError::Interrupted);
            }
            check_new_output(out)
        },
        |e| io_err(out, e),
    )?;
    Ok(ExportSummary {
        levels,
        chunk,
        chunks: total,
    })
}

/// An export's output must not exist (not even as a dangling link), and its directory must.
fn check_new_output(out: &Path) -> Result<(), ExportError> {
    if fs::symlink_metadata(out).is_ok() {
        return Err(ExportError::Exists {
            path: out.to_path_buf(),
        });
    }
    check_output(out, "OME-Zarr export")?;
    Ok(())
}

/// The voxels of chunk `cc` (chunk coordinates x, y, z; edge `c`) of a level, native byte
/// order, z-major and x fastest, the part past the volume's edge 0 (the fill value).
fn assemble_chunk<S: Storage>(
    view: &Store<S>,
    cc: [u64; 3],
    c: u64,
) -> Result<Vec<u8>, ExportError> {
    let h = view.header();
    let grid = view.grid();
    let vs = h.voxel_type.size();
    let cu = c as usize;
    let mut out = vec![0u8; cu * cu * cu * vs];
    let lo = cc.map(|i| i * c);
    let hi = [0, 1, 2].map(|a| ((cc[a] + 1) * c).min(h.dims[a]));
    let k = grid.brick as u64;
    let b_lo = lo.map(|v| v / k);
    let b_hi = [0, 1, 2].map(|a| (hi[a] - 1) / k);
    let mut buf = Vec::new();
    for bz in b_lo[2]..=b_hi[2] {
        for by in b_lo[1]..=b_hi[1] {
            for bx in b_lo[0]..=b_hi[0] {
                let brick = view.read_brick_buffered(grid.index([bx, by, bz]), &mut buf)?;
                let bb = *brick.bbox();
                let halo = brick.halo() as u64;
                let p = bb.padded;
                // The part of the brick's core inside the chunk.
                let r_lo = [0, 1, 2].map(|a| lo[a].max(bb.core_origin[a]));
                let r_hi = [0, 1, 2].map(|a| hi[a].min(bb.core_origin[a] + bb.core[a]));
                let n = (r_hi[0] - r_lo[0]) as usize;
                for z in r_lo[2]..r_hi[2] {
                    for y in r_lo[1]..r_hi[1] {
                        let src = (((z - bb.core_origin[2] + halo) * p[1]
                            + (y - bb.core_origin[1] + halo))
                            * p[0]
                            + (r_lo[0] - bb.core_origin[0] + halo))
                            as usize;
                        let dst = ((((z - lo[2]) * c + (y - lo[1])) * c) + (r_lo[0] - lo[0]))
                            as usize
                            * vs;
                        copy_ne(brick.data(), src, n, &mut out[dst..dst + n * vs]);
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Voxels `start .. start + n` of `data` as native-endian bytes into `out`.
fn copy_ne(data: &BrickData, start: usize, n: usize, out: &mut [u8]) {
    match data {
        BrickData::U8(v) => out.copy_from_slice(&v[start..start + n]),
        BrickData::U16(v) => {
            for (o, x) in out.chunks_exact_mut(2).zip(&v[start..start + n]) {
                o.copy_from_slice(&x.to_ne_bytes());
            }
        }
        BrickData::I16(v) => {
            for (o, x) in out.chunks_exact_mut(2).zip(&v[start..start + n]) {
                o.copy_from_slice(&x.to_ne_bytes());
            }
        }
        BrickData::F32(v) => {
            for (o, x) in out.chunks_exact_mut(4).zip(&v[start..start + n]) {
                o.copy_from_slice(&x.to_ne_bytes());
            }
        }
    }
}
