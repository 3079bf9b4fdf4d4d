//! The streaming store writer: reads a [`VolumeSource`] slice by slice and writes bricks layer
//! by layer, holding at most `K + 2·halo` slices and one brick in memory.

use std::collections::VecDeque;
use std::fs;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{GeometryError, WriteError};
use crate::grid::BrickGrid;
use crate::header::{
    Header, IndexEntry, FLAG_CONSTANT, FLAG_NO_FINITE, FORMAT_VERSION, HEADER_BYTES,
    INDEX_ENTRY_BYTES, ORDER_ZYX,
};
use crate::source::VolumeSource;

/// Brick size used when none is given. Chosen by measurement (`docs/performance.md`): 32³ and
/// 64³ render at the same speed memory-resident; 32³ halves the time to the first brick.
pub const DEFAULT_BRICK: u32 = 32;
/// Halo width used when none is given: one voxel, the paper's `(K+2)³` layout.
pub const DEFAULT_HALO: u32 = 1;

/// How to cut the volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WriteOptions {
    pub brick: u32,
    pub halo: u32,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            brick: DEFAULT_BRICK,
            halo: DEFAULT_HALO,
        }
    }
}

/// What was written.
#[derive(Clone, Debug)]
pub struct WriteSummary {
    pub header: Header,
    pub file_bytes: u64,
    pub constant_bricks: u64,
}

/// Upper bound, in bytes, of the memory the writer holds for `meta` and `opts`: `K + 2·halo`
/// z-slices plus one brick (and a small write buffer).
pub fn memory_bound(dims: [u64; 3], voxel_bytes: usize, opts: WriteOptions) -> u64 {
    let k = opts.brick as u64;
    let h = opts.halo as u64;
    let slices = (k + 2 * h).min(dims[2]);
    let slab = slices * dims[0] * dims[1] * voxel_bytes as u64;
    let brick = (k + 2 * h).pow(3) * voxel_bytes as u64;
    slab + brick + (1 << 20)
}

/// Writes a store to `out` (any seekable sink), calling `progress(slices_done, slices_total)`
/// and stopping with [`WriteError::Interrupted`] once `cancel` is set.
pub fn write_store<W: Write + Seek>(
    out: &mut W,
    out_name: &Path,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
    progress: &mut dyn FnMut(u64, u64),
    cancel: &AtomicBool,
) -> Result<WriteSummary, WriteError> {
    let meta = source.meta().clone();
    let s = meta.spacing;
    if s.iter().any(|v| !v.is_finite() || *v <= 0.0) {
        return Err(GeometryError::Spacing(s[0], s[1], s[2]).into());
    }
    let grid = BrickGrid::new(meta.dims, opts.brick, opts.halo)?;
    let ty = meta.voxel_type;
    let vs = ty.size();
    let [nx, ny, nz] = meta.dims.map(|d| d as usize);
    let k = opts.brick as usize;
    let h = opts.halo as usize;
    let count = grid.brick_count();
    let data_offset = Header::data_offset_for(count);
    let io_err = |e: io::Error| WriteError::Io {
        path: out_name.to_path_buf(),
        source: e,
    };

    out.seek(SeekFrom::Start(data_offset)).map_err(io_err)?;
    let mut index: Vec<IndexEntry> = Vec::new();
    index
        .try_reserve_exact(count as usize)
        .map_err(|_| WriteError::Alloc {
            path: out_name.to_path_buf(),
            bytes: count.saturating_mul(std::mem::size_of::<IndexEntry>() as u64),
            what: format!("the index of {count} bricks of the {nx}x{ny}x{nz} {ty} input"),
        })?;
    let mut offset = data_offset;
    let mut vmin = f64::INFINITY;
    let mut vmax = f64::NEG_INFINITY;
    let mut constant = 0u64;

    // Slices [slab_z0, slab_z0 + slab.len()) are resident; spare buffers are reused because
    // first touch of fresh memory is slow.
    let slice_bytes = meta.slice_bytes();
    let mut slab: VecDeque<Vec<u8>> = VecDeque::new();
    let mut spare: Vec<Vec<u8>> = Vec::new();
    let mut slab_z0 = 0usize;
    let mut read_z = 0usize;
    let mut brick_buf: Vec<u8> = Vec::new();

    for bz in 0..grid.counts[2] as usize {
        let lo = (bz * k).saturating_sub(h);
        let hi = ((bz * k + k).min(nz) + h).min(nz); // exclusive
        while slab_z0 < lo && !slab.is_empty() {
            spare.push(slab.pop_front().expect("non-empty"));
            slab_z0 += 1;
        }
        if slab.is_empty() {
            slab_z0 = read_z;
        }
        while read_z < hi {
            if cancel.load(Ordering::Relaxed) {
                return Err(WriteError::Interrupted);
            }
            let mut buf = match spare.pop() {
                Some(b) => b,
                None => alloc_slice(slice_bytes).ok_or_else(|| WriteError::Alloc {
                    path: out_name.to_path_buf(),
                    bytes: slice_bytes as u64,
                    what: format!("one z-slice of the {nx}x{ny}x{nz} {ty} input"),
                })?,
            };
            source.read_slice(&mut buf)?;
            slab.push_back(buf);
            read_z += 1;
            progress(read_z as u64, nz as u64);
        }
        for by in 0..grid.counts[1] as usize {
            for bx in 0..grid.counts[0] as usize {
                let i = grid.index([bx as u64, by as u64, bz as u64]);
                let bb = grid.brick_box(i);
                let [px, py, pz] = bb.padded.map(|v| v as usize);
                brick_buf.resize(px * py * pz * vs, 0);
                let ox = bx * k;
                let mut dst = 0usize;
                for lz in 0..pz {
                    let z = clamp(bz * k + lz, h, nz);
                    let slice = &slab[z - slab_z0];
                    for ly in 0..py {
                        let y = clamp(by * k + ly, h, ny);
                        let row = &slice[y * nx * vs..(y + 1) * nx * vs];
                        // Left edge replication, the contiguous run, right edge replication.
                        let left = h.saturating_sub(ox).min(px);
                        let x0 = (ox + left) - h;
                        let run = (nx - x0).min(px - left);
                        for _ in 0..left {
                            brick_buf[dst..dst + vs].copy_from_slice(&row[..vs]);
                            dst += vs;
                        }
                        brick_buf[dst..dst + run * vs]
                            .copy_from_slice(&row[x0 * vs..(x0 + run) * vs]);
                        dst += run * vs;
                        for _ in left + run..px {
                            brick_buf[dst..dst + vs].copy_from_slice(&row[(nx - 1) * vs..]);
                            dst += vs;
                        }
                    }
                }
                // Non-finite voxels (f32 NaN, ±inf) are not counted in any range; a brick with
                // no finite voxel records [0, 0] and FLAG_NO_FINITE, and is left out of the
                // header's range (docs/format.md § Non-finite voxels).
                let st = ty.stats(&brick_buf);
                let (lo_v, hi_v, flags) = if !st.any_finite() {
                    (0.0, 0.0, FLAG_NO_FINITE)
                } else {
                    vmin = vmin.min(st.min);
                    vmax = vmax.max(st.max);
                    let constant = st.min == st.max && st.all_finite;
                    (st.min, st.max, if constant { FLAG_CONSTANT } else { 0 })
                };
                constant += (flags == FLAG_CONSTANT) as u64;
                let crc = crc32fast::hash(&brick_buf);
                out.write_all(&brick_buf).map_err(io_err)?;
                index.push(IndexEntry {
                    offset,
                    length: brick_buf.len() as u64,
                    min: lo_v,
                    max: hi_v,
                    crc,
                    flags,
                });
                offset += brick_buf.len() as u64;
            }
        }
    }
    if cancel.load(Ordering::Relaxed) {
        return Err(WriteError::Interrupted);
    }
    if vmin > vmax {
        // No finite voxel at all: the documented range [0, 0].
        vmin = 0.0;
        vmax = 0.0;
    }

    let mut index_bytes = vec![0u8; index.len() * INDEX_ENTRY_BYTES];
    for (e, chunk) in index
        .iter()
        .zip(index_bytes.chunks_exact_mut(INDEX_ENTRY_BYTES))
    {
        e.encode(chunk);
    }
    let header = Header {
        version: FORMAT_VERSION,
        dims: meta.dims,
        voxel_type: ty,
        halo: opts.halo,
        brick: opts.brick,
        spacing: meta.spacing,
        origin: meta.origin,
        value_min: vmin,
        value_max: vmax,
        brick_count: count,
        index_offset: HEADER_BYTES as u64,
        data_offset,
        data_bytes: offset - data_offset,
        index_crc: crc32fast::hash(&index_bytes),
        order: ORDER_ZYX,
    };
    out.seek(SeekFrom::Start(0)).map_err(io_err)?;
    out.write_all(&header.encode()).map_err(io_err)?;
    out.write_all(&index_bytes).map_err(io_err)?;
    let pad = data_offset as usize - HEADER_BYTES - index_bytes.len();
    out.write_all(&vec![0u8; pad]).map_err(io_err)?;
    out.flush().map_err(io_err)?;
    Ok(WriteSummary {
        file_bytes: header.file_size(),
        header,
        constant_bricks: constant,
    })
}

/// A zeroed slice buffer, or `None` when the memory cannot be had (a header claiming huge
/// dimensions over compressed data, whose size says nothing about them). Zeroed allocation
/// maps fresh pages without touching them, so a claim the data cannot back fails on its
/// first short read instead of filling memory with zeros first.
fn alloc_slice(bytes: usize) -> Option<Vec<u8>> {
    if bytes == 0 {
        return Some(Vec::new());
    }
    let layout = std::alloc::Layout::array::<u8>(bytes).ok()?;
    // SAFETY: `layout` has a non-zero size; a non-null pointer from `alloc_zeroed` is `bytes`
    // initialised (zero) bytes allocated by the global allocator with `u8`'s alignment, which
    // is what `Vec::from_raw_parts` requires for length and capacity `bytes`.
    unsafe {
        let p = std::alloc::alloc_zeroed(layout);
        if p.is_null() {
            None
        } else {
            Some(Vec::from_raw_parts(p, bytes, bytes))
        }
    }
}

/// Padded-box coordinate `b·K + l − halo` clamped into `[0, n)`.
#[inline]
fn clamp(pos_plus_halo: usize, h: usize, n: usize) -> usize {
    pos_plus_halo.saturating_sub(h).min(n - 1)
}

/// Writes a store file. The bytes go to a hidden temporary file beside `path` that is synced and
/// renamed over `path` only when complete, so an interrupted or failed write leaves nothing that
/// looks like a store.
pub fn write_store_file(
    path: &Path,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
    progress: &mut dyn FnMut(u64, u64),
    cancel: &AtomicBool,
) -> Result<WriteSummary, WriteError> {
    let io_err = |e: io::Error| WriteError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    // The rename below would replace a device or FIFO named as the output.
    crate::check_output(path, "store").map_err(|e| io_err(e.into_io()))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "store".into());
    let tmp = tempfile::Builder::new()
        .prefix(&format!(".{file_name}."))
        .suffix(".partial")
        .tempfile_in(&dir)
        .map_err(io_err)?;
    let summary = {
        let mut w = BufWriter::with_capacity(1 << 20, tmp.as_file());
        let s = write_store(&mut w, path, source, opts, progress, cancel)?;
        w.flush().map_err(io_err)?;
        s
    };
    tmp.as_file().sync_all().map_err(io_err)?;
    // Last chance to stop: after the rename the store exists.
    if cancel.load(Ordering::Relaxed) {
        return Err(WriteError::Interrupted);
    }
    // Temporary files are created 0600; a finished store is an ordinary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(fs::Permissions::from_mode(0o644))
            .map_err(io_err)?;
    }
    crate::check_output(path, "store").map_err(|e| io_err(e.into_io()))?;
    tmp.persist(path).map_err(|e| io_err(e.error))?;
    if let Ok(d) = fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(summary)
}

/// Bricks a volume into a store held in memory and opens it: what rendering a volume file
/// directly does (no store file is written). The store is named `name` (in its errors too).
pub fn store_in_memory(
    name: &Path,
    source: &mut dyn VolumeSource,
    opts: WriteOptions,
) -> Result<crate::Store<crate::MemStorage>, WriteError> {
    let mut out = io::Cursor::new(Vec::new());
    write_store(
        &mut out,
        name,
        source,
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )?;
    crate::Store::from_storage(crate::MemStorage::new(name, out.into_inner()))
        .map_err(WriteError::Reopen)
}
