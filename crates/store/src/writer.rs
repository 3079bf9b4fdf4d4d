//! The streaming store writer: reads a [`VolumeSource`] slice by slice and writes bricks layer
//! by layer, level 0 and every coarser level at once. Each level holds at most `K + 2·halo` of
//! its own z-slices; every two slices a level receives make one slice of the next coarser
//! level (`docs/format.md` § Levels).

use std::collections::VecDeque;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::codec::{Compression, Encoder, CODEC_NONE};
use crate::error::{GeometryError, WriteError};
use crate::grid::BrickGrid;
use crate::header::{
    Header, IndexEntry, FLAG_CONSTANT, FLAG_NO_FINITE, FORMAT_VERSION, INDEX_ENTRY_BYTES,
    MAX_CHANNELS, ORDER_ZYX, SINGLE_CHANNEL_VERSION,
};
use crate::level::{level_table, rule, LevelEntry, Levels, LEVEL_ENTRY_BYTES};
use crate::source::VolumeSource;
use crate::voxel::VoxelType;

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
    /// Which coarser levels to add (default [`Levels::Auto`]).
    pub levels: Levels,
    /// How to store the bricks of every level (default [`Compression::None`]: as is).
    pub compression: Compression,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            brick: DEFAULT_BRICK,
            halo: DEFAULT_HALO,
            levels: Levels::Auto,
            compression: Compression::None,
        }
    }
}

/// What was written.
#[derive(Clone, Debug)]
pub struct WriteSummary {
    /// The file's header (level 0's dims and spacing, the bricks of every level).
    pub header: Header,
    pub file_bytes: u64,
    /// Constant bricks of every level.
    pub constant_bricks: u64,
    /// Bricks of every level stored compressed (the others are stored as is).
    pub compressed_bricks: u64,
    /// Bytes of every brick's voxels before compression (the data area's size uncompressed).
    pub voxel_bytes: u64,
}

/// Upper bound, in bytes, of the memory the writer holds for a volume of `dims` and `opts`:
/// per level, `K + 2·halo` of its z-slices (fewer when it has fewer), plus one brick, the
/// index (40 bytes per brick of every level), one row of sums for the level rule and 1 MiB
/// for small buffers. Levels that `opts` refuses count as if the most the volume has had been
/// asked for.
pub fn memory_bound(dims: [u64; 3], voxel_bytes: usize, opts: WriteOptions) -> u64 {
    memory_bound_channels(dims, voxel_bytes, 1, opts)
}

/// [`memory_bound`] for a store of `channels` channels: every slab, brick and index entry
/// `channels` times.
pub fn memory_bound_channels(
    dims: [u64; 3],
    voxel_bytes: usize,
    channels: u32,
    opts: WriteOptions,
) -> u64 {
    let voxel_bytes = voxel_bytes.saturating_mul(channels.max(1) as usize);
    let k = opts.brick as u64;
    let h = opts.halo as u64;
    let coarser = opts
        .levels
        .resolve(dims, opts.brick)
        .unwrap_or_else(|_| crate::level::max_coarser_levels(dims));
    let mut d = dims;
    let mut slabs = 0u64;
    let mut bricks = 0u64;
    for l in 0..=coarser {
        if l > 0 {
            d = crate::level::coarser(d);
        }
        let slab = [(k + 2 * h).min(d[2]), d[0], d[1], voxel_bytes as u64];
        slabs = slabs.saturating_add(slab.into_iter().fold(1, u64::saturating_mul));
        let grid = d.map(|n| n.div_ceil(k.max(1)));
        bricks = bricks.saturating_add(grid.into_iter().fold(1, u64::saturating_mul));
    }
    let brick = (k + 2 * h)
        .saturating_pow(3)
        .saturating_mul(voxel_bytes as u64);
    let index = bricks.saturating_mul(std::mem::size_of::<IndexEntry>() as u64);
    let sums = if coarser > 0 {
        dims[0].saturating_mul(4)
    } else {
        0
    };
    // Compressing: the encoder's output (at most a brick and its codec's bound) and the
    // codec's state, which Zstandard sizes from the brick (about 8 bricks at high levels).
    let codec = match opts.compression {
        Compression::None => 0,
        Compression::Lz4 => brick.saturating_add(brick / 255 + (64 << 10)),
        Compression::Zstd(_) => brick.saturating_mul(10).saturating_add(4 << 20),
    };
    [slabs, brick, index, sums, codec, 1 << 20]
        .into_iter()
        .fold(0, u64::saturating_add)
}

/// Bytes of encoded index the writer writes at a time.
const INDEX_CHUNK: usize = 64 << 10;

/// One level being cut: its last z-slices (each the C channels' planes one after another) and
/// its finished index entries (C per brick).
struct Level {
    grid: BrickGrid,
    dims: [usize; 3],
    /// Slices `[slab_z0, slab_z0 + slab.len())`; spare buffers are reused because first
    /// touch of fresh memory is slow.
    slab: VecDeque<Vec<u8>>,
    spare: Vec<Vec<u8>>,
    slab_z0: usize,
    /// Slices received so far.
    received: usize,
    /// The next layer of bricks (bz) to cut.
    next_layer: usize,
    index: Vec<IndexEntry>,
}

/// The writer's state shared by the levels.
struct Cutter<'a, W> {
    out: &'a mut W,
    out_name: &'a Path,
    ty: VoxelType,
    k: usize,
    h: usize,
    /// Channels C: each slice holds C planes, each brick C index entries.
    channels: usize,
    offset: u64,
    vmin: f64,
    vmax: f64,
    constant: u64,
    brick_buf: Vec<u8>,
    sums: Vec<i32>,
    encoder: Encoder,
    /// Bricks stored compressed (codec other than 0).
    compressed: u64,
    /// Bytes of every brick before encoding.
    raw_bytes: u64,
}

impl Level {
    /// A slice buffer: a spare one, or a fresh one.
    fn buffer(
        &mut self,
        out_name: &Path,
        ty: VoxelType,
        level: usize,
        channels: usize,
    ) -> Result<Vec<u8>, WriteError> {
        if let Some(b) = self.spare.pop() {
            return Ok(b);
        }
        let bytes = self.dims[0] * self.dims[1] * ty.size() * channels;
        let [nx, ny, nz] = self.dims;
        alloc_slice(bytes).ok_or_else(|| WriteError::Alloc {
            path: out_name.to_path_buf(),
            bytes: bytes as u64,
            what: if level == 0 {
                format!("one z-slice of the {nx}x{ny}x{nz} {ty} input")
            } else {
                format!("one z-slice of level {level} ({nx}x{ny}x{nz} {ty})")
            },
        })
    }

    /// Stored z range `[lo, hi)` of brick layer `bz`.
    fn layer_span(&self, bz: usize, k: usize, h: usize) -> (usize, usize) {
        let nz = self.dims[2];
        let lo = (bz * k).saturating_sub(h);
        let hi = ((bz * k + k).min(nz) + h).min(nz);
        (lo, hi)
    }
}

impl<W: Write + Seek> Cutter<'_, W> {
    /// Takes slice `received` of `levels[0]`, cuts every layer of bricks it completes, and
    /// passes the coarser slice it completes (if any) to the next level, and so on down.
    fn push(&mut self, levels: &mut [Level], mut buf: Vec<u8>) -> Result<(), WriteError> {
        for l in 0..levels.len() {
            let (this, rest) = levels[l..].split_first_mut().expect("level l exists");
            this.slab.push_back(buf);
            this.received += 1;
            while this.next_layer < this.grid.counts[2] as usize {
                let bz = this.next_layer;
                if this.layer_span(bz, self.k, self.h).1 > this.received {
                    break;
                }
                self.cut_layer(this, bz)?;
                this.next_layer += 1;
                if this.next_layer < this.grid.counts[2] as usize {
                    let lo = this.layer_span(this.next_layer, self.k, self.h).0;
                    while this.slab_z0 < lo {
                        this.spare
                            .push(this.slab.pop_front().expect("slab holds slices below lo"));
                        this.slab_z0 += 1;
                    }
                }
            }
            // Slices 2i and 2i+1 (or 2i alone at an odd upper edge) make slice i below.
            let Some(next) = rest.first_mut() else {
                return Ok(());
            };
            let z = this.received - 1;
            let [nx, ny, nz] = this.dims;
            if z % 2 == 0 && z + 1 < nz {
                return Ok(());
            }
            let mut coarse = next.buffer(self.out_name, self.ty, l + 1, self.channels)?;
            let b = &this.slab[z - this.slab_z0];
            let a = if z % 2 == 1 {
                &this.slab[z - 1 - this.slab_z0]
            } else {
                b
            };
            // Channel by channel: each plane is downsampled on its own.
            let (plane, coarse_plane) = (b.len() / self.channels, coarse.len() / self.channels);
            for c in 0..self.channels {
                let (pa, pb) = (
                    &a[c * plane..(c + 1) * plane],
                    &b[c * plane..(c + 1) * plane],
                );
                let out = &mut coarse[c * coarse_plane..(c + 1) * coarse_plane];
                rule::downsample(self.ty, nx, ny, pa, pb, out, &mut self.sums);
            }
            buf = coarse;
        }
        Ok(())
    }

    /// Cuts and writes the bricks of layer `bz` of `lev`: each brick's C planes one after
    /// another, channel 0 first.
    fn cut_layer(&mut self, lev: &mut Level, bz: usize) -> Result<(), WriteError> {
        let (k, h, vs) = (self.k, self.h, self.ty.size());
        let [nx, ny, nz] = lev.dims;
        let plane = nx * ny * vs;
        let grid = &lev.grid;
        for by in 0..grid.counts[1] as usize {
            for bx in 0..grid.counts[0] as usize {
                for ch in 0..self.channels {
                    let i = grid.index([bx as u64, by as u64, bz as u64]);
                    let bb = grid.brick_box(i);
                    let [px, py, pz] = bb.padded.map(|v| v as usize);
                    let brick_buf = &mut self.brick_buf;
                    brick_buf.resize(px * py * pz * vs, 0);
                    let ox = bx * k;
                    let mut dst = 0usize;
                    for lz in 0..pz {
                        let z = clamp(bz * k + lz, h, nz);
                        let slice = &lev.slab[z - lev.slab_z0][ch * plane..(ch + 1) * plane];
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
                    let st = self.ty.stats(brick_buf);
                    let (lo_v, hi_v, flags) = if !st.any_finite() {
                        (0.0, 0.0, FLAG_NO_FINITE)
                    } else {
                        self.vmin = self.vmin.min(st.min);
                        self.vmax = self.vmax.max(st.max);
                        let constant = st.min == st.max && st.all_finite;
                        (st.min, st.max, if constant { FLAG_CONSTANT } else { 0 })
                    };
                    self.constant += (flags == FLAG_CONSTANT) as u64;
                    self.raw_bytes += brick_buf.len() as u64;
                    let (codec, stored) = match self.encoder.encode(brick_buf) {
                        Ok(v) => v,
                        Err(e) => {
                            return Err(WriteError::Io {
                                path: self.out_name.to_path_buf(),
                                source: e,
                            })
                        }
                    };
                    let crc = crc32fast::hash(stored);
                    let len = stored.len() as u64;
                    if let Err(e) = self.out.write_all(stored) {
                        return Err(WriteError::Io {
                            path: self.out_name.to_path_buf(),
                            source: e,
                        });
                    }
                    lev.index.push(IndexEntry {
                        offset: self.offset,
                        length: len,
                        min: lo_v,
                        max: hi_v,
                        crc,
                        flags: flags | (codec as u32) << 8,
                    });
                    self.compressed += (codec != CODEC_NONE) as u64;
                    self.offset += len;
                }
            }
        }
        Ok(())
    }
}

/// Writes a store to `out` (any seekable sink), calling `progress(slices_done, slices_total)`
/// and stopping with [`WriteError::Interrupted`] once `cancel` is set.
pub fn write_store<W: Write + Seek>(
    out: &mut W,
    out_name: &Path,
    mut source: &mut dyn VolumeSource,
    opts: WriteOptions,
    progress: &mut dyn FnMut(u64, u64),
    cancel: &AtomicBool,
) -> Result<WriteSummary, WriteError> {
    write_store_channels(
        out,
        out_name,
        std::slice::from_mut(&mut source),
        opts,
        progress,
        cancel,
    )
}

/// [`write_store`] of several channels, one source each (`docs/format.md` § Channels): the
/// sources must agree on dims, voxel type and spacing (the first one's origin is recorded).
/// One source writes a version-2 store, byte for byte what [`write_store`] writes; two to
/// [`MAX_CHANNELS`] a version-3 store.
pub fn write_store_channels<W: Write + Seek>(
    out: &mut W,
    out_name: &Path,
    sources: &mut [&mut dyn VolumeSource],
    opts: WriteOptions,
    progress: &mut dyn FnMut(u64, u64),
    cancel: &AtomicBool,
) -> Result<WriteSummary, WriteError> {
    let channels = sources.len();
    if !(1..=MAX_CHANNELS as usize).contains(&channels) {
        return Err(WriteError::Channels(format!(
            "{channels} channels (a store holds 1..={MAX_CHANNELS})"
        )));
    }
    let meta = sources[0].meta().clone();
    for (c, src) in sources.iter().enumerate().skip(1) {
        let m = src.meta();
        if m.dims != meta.dims || m.voxel_type != meta.voxel_type || m.spacing != meta.spacing {
            let [x, y, z] = m.dims;
            let [x0, y0, z0] = meta.dims;
            return Err(WriteError::Channels(format!(
                "channel {c} is {x}x{y}x{z} {} with spacing {:?}, channel 0 {x0}x{y0}x{z0} {} \
                 with spacing {:?} (channels must agree on dims, voxel type and spacing)",
                m.voxel_type, m.spacing, meta.voxel_type, meta.spacing
            )));
        }
    }
    let s = meta.spacing;
    if s.iter().any(|v| !v.is_finite() || *v <= 0.0) {
        return Err(GeometryError::Spacing(s[0], s[1], s[2]).into());
    }
    BrickGrid::new(meta.dims, opts.brick, opts.halo)?;
    let coarser = opts.levels.resolve(meta.dims, opts.brick)?;
    let table = level_table(meta.dims, s, opts.brick, opts.halo, coarser + 1)?;
    let ty = meta.voxel_type;
    let nz = meta.dims[2] as usize;
    let count: u64 = table.iter().map(|(e, _)| e.brick_count).sum();
    let level_count = table.len() as u32;
    let index_offset = Header::index_offset_for(level_count);
    let entries_count = count * channels as u64;
    let data_offset = Header::data_offset_after(index_offset, entries_count);
    let alloc_err = |what: String| WriteError::Alloc {
        path: out_name.to_path_buf(),
        bytes: count.saturating_mul(std::mem::size_of::<IndexEntry>() as u64),
        what,
    };
    let mut levels = Vec::with_capacity(table.len());
    for (l, (e, grid)) in table.iter().enumerate() {
        let mut index: Vec<IndexEntry> = Vec::new();
        index
            .try_reserve_exact(e.brick_count as usize * channels)
            .map_err(|_| {
                let [nx, ny, nz] = meta.dims;
                alloc_err(format!(
                    "the index of {} bricks of level {l} of the {nx}x{ny}x{nz} {ty} input",
                    e.brick_count
                ))
            })?;
        levels.push(Level {
            grid: grid.clone(),
            dims: e.dims.map(|d| d as usize),
            slab: VecDeque::new(),
            spare: Vec::new(),
            slab_z0: 0,
            received: 0,
            next_layer: 0,
            index,
        });
    }

    out.seek(SeekFrom::Start(data_offset))
        .map_err(|e| WriteError::Io {
            path: out_name.to_path_buf(),
            source: e,
        })?;
    let mut cut = Cutter {
        out,
        out_name,
        ty,
        k: opts.brick as usize,
        h: opts.halo as usize,
        channels,
        offset: data_offset,
        vmin: f64::INFINITY,
        vmax: f64::NEG_INFINITY,
        constant: 0,
        brick_buf: Vec::new(),
        sums: Vec::new(),
        encoder: Encoder::new(opts.compression).map_err(|e| WriteError::Io {
            path: out_name.to_path_buf(),
            source: e,
        })?,
        raw_bytes: 0,
        compressed: 0,
    };
    for z in 0..nz {
        if cancel.load(Ordering::Relaxed) {
            return Err(WriteError::Interrupted);
        }
        let mut buf = levels[0].buffer(out_name, ty, 0, channels)?;
        let plane = buf.len() / channels;
        for (c, src) in sources.iter_mut().enumerate() {
            src.read_slice(&mut buf[c * plane..(c + 1) * plane])?;
        }
        cut.push(&mut levels, buf)?;
        progress(z as u64 + 1, nz as u64);
    }
    if cancel.load(Ordering::Relaxed) {
        return Err(WriteError::Interrupted);
    }
    let (mut vmin, mut vmax) = (cut.vmin, cut.vmax);
    if vmin > vmax {
        // No finite voxel at all: the documented range [0, 0].
        vmin = 0.0;
        vmax = 0.0;
    }
    let constant = cut.constant;
    let (compressed, voxel_bytes) = (cut.compressed, cut.raw_bytes);
    let end = cut.offset;

    let mut table_bytes = vec![0u8; table.len() * LEVEL_ENTRY_BYTES];
    for ((e, _), chunk) in table
        .iter()
        .zip(table_bytes.chunks_exact_mut(LEVEL_ENTRY_BYTES))
    {
        let e: &LevelEntry = e;
        e.encode(chunk);
    }
    // The index is encoded twice in small chunks, once for its checksum and once to write
    // it, rather than held encoded next to the entries.
    let entries = || levels.iter().flat_map(|l| &l.index);
    let mut index_crc = crc32fast::Hasher::new();
    let mut chunk = [0u8; INDEX_ENTRY_BYTES];
    for e in entries() {
        e.encode(&mut chunk);
        index_crc.update(&chunk);
    }
    let header = Header {
        version: if channels == 1 {
            SINGLE_CHANNEL_VERSION
        } else {
            FORMAT_VERSION
        },
        dims: meta.dims,
        voxel_type: ty,
        halo: opts.halo,
        brick: opts.brick,
        spacing: meta.spacing,
        origin: meta.origin,
        value_min: vmin,
        value_max: vmax,
        brick_count: count,
        index_offset,
        data_offset,
        data_bytes: end - data_offset,
        index_crc: index_crc.finalize(),
        order: ORDER_ZYX,
        level_count,
        level_crc: crc32fast::hash(&table_bytes),
        channels: channels as u32,
    };
    let io_err = |e: io::Error| WriteError::Io {
        path: out_name.to_path_buf(),
        source: e,
    };
    out.seek(SeekFrom::Start(0)).map_err(io_err)?;
    out.write_all(&header.encode()).map_err(io_err)?;
    out.write_all(&table_bytes).map_err(io_err)?;
    let mut buf = Vec::with_capacity(INDEX_CHUNK);
    for e in entries() {
        e.encode(&mut chunk);
        buf.extend_from_slice(&chunk);
        if buf.len() + INDEX_ENTRY_BYTES > INDEX_CHUNK {
            out.write_all(&buf).map_err(io_err)?;
            buf.clear();
        }
    }
    out.write_all(&buf).map_err(io_err)?;
    let pad = (data_offset - index_offset - entries_count * INDEX_ENTRY_BYTES as u64) as usize;
    out.write_all(&vec![0u8; pad]).map_err(io_err)?;
    out.flush().map_err(io_err)?;
    Ok(WriteSummary {
        file_bytes: header.file_size(),
        header,
        constant_bricks: constant,
        compressed_bricks: compressed,
        voxel_bytes,
    })
}

/// A zeroed slice buffer, or `None` when the memory cannot be had (a header claiming huge
/// dimensions over compressed data, whose size says nothing about them). Zeroed allocation
/// maps fresh pages without touching them, so a claim the data cannot back fails on its
/// first short read instead of filling memory with zeros first.
pub(crate) fn alloc_slice(bytes: usize) -> Option<Vec<u8>> {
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
    mut source: &mut dyn VolumeSource,
    opts: WriteOptions,
    progress: &mut dyn FnMut(u64, u64),
    cancel: &AtomicBool,
) -> Result<WriteSummary, WriteError> {
    write_store_file_channels(
        path,
        std::slice::from_mut(&mut source),
        opts,
        progress,
        cancel,
    )
}

/// [`write_store_file`] of several channels ([`write_store_channels`]).
pub fn write_store_file_channels(
    path: &Path,
    sources: &mut [&mut dyn VolumeSource],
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
    let tmp = crate::AtomicFile::create(path).map_err(io_err)?;
    let summary = {
        let mut w = BufWriter::with_capacity(1 << 20, tmp.file());
        let s = write_store_channels(&mut w, path, sources, opts, progress, cancel)?;
        w.flush().map_err(io_err)?;
        s
    };
    // Last chance to stop, and a last look at the destination: after the rename the store
    // exists.
    tmp.commit_with(
        || {
            if cancel.load(Ordering::Relaxed) {
                return Err(WriteError::Interrupted);
            }
            crate::check_output(path, "store").map_err(|e| io_err(e.into_io()))
        },
        io_err,
    )?;
    Ok(summary)
}

/// Bricks a volume into a store held in memory and opens it: what rendering a volume file
/// directly does (no store file is written). The store is named `name` (in its errors too).
pub fn store_in_memory(
    name: &Path,
    mut source: &mut dyn VolumeSource,
    opts: WriteOptions,
) -> Result<crate::Store<crate::MemStorage>, WriteError> {
    store_in_memory_channels(name, std::slice::from_mut(&mut source), opts)
}

/// [`store_in_memory`] of several channels ([`write_store_channels`]).
pub fn store_in_memory_channels(
    name: &Path,
    sources: &mut [&mut dyn VolumeSource],
    opts: WriteOptions,
) -> Result<crate::Store<crate::MemStorage>, WriteError> {
    let mut out = io::Cursor::new(Vec::new());
    write_store_channels(
        &mut out,
        name,
        sources,
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )?;
    crate::Store::from_storage(crate::MemStorage::new(name, out.into_inner()))
        .map_err(WriteError::Reopen)
}
