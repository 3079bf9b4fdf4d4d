//! The checked store reader: validates header, level table and index on open, verifies every
//! brick's checksum on read.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use crate::brick::{Brick, BrickData};
use crate::brick_source::{BrickSource, Learned};
use crate::codec::{codec_known, codec_name, decode_with, CODEC_PREFIX};
use crate::error::{Num, StoreError};
use crate::grid::BrickGrid;
use crate::header::{
    Header, HeaderProblem, IndexEntry, CODEC_MASK, CODEC_NONE, FORMAT_VERSION, HEADER_BYTES,
    INDEX_ENTRY_BYTES, MAGIC,
};
use crate::level::{level_offset, level_table, LevelEntry, LevelInfo, LEVEL_ENTRY_BYTES};
use crate::mapping::MmapChoice;
use crate::read_stages::ReadStages;
use crate::storage::{FileStorage, Storage};

/// What every view of one store file (or source) shares.
pub(crate) struct File<S> {
    pub storage: S,
    /// The file's header (level 0's dims and spacing, every level's bricks).
    pub header: Header,
    pub levels: Vec<LevelInfo>,
    /// Every level's index entries, level 0's first: one per brick. In a store of several
    /// channels, the brick's planes taken together (`docs/format.md` § Channels): the first
    /// plane's offset, the planes' summed length, the union of their ranges.
    pub index: Vec<IndexEntry>,
    /// In a store of several channels, the index as stored: C entries per brick, channel after
    /// channel (empty for one channel: `index` is the stored index then).
    pub planes: Vec<IndexEntry>,
    /// Per channel, level 0's value range (the union of its bricks' finite ranges; `[0, 0]`
    /// when none is finite).
    pub channel_ranges: Vec<(f64, f64)>,
    pub file_size: u64,
    /// Where bricks come from when this is not a store file ([`Store::from_source`]), with
    /// the ranges learned from the bricks read (indexed as `index`).
    pub source: Option<(Arc<dyn BrickSource>, Learned)>,
}

/// An open store, viewed at one of its levels (level 0, the volume, unless
/// [`Store::level`] chose another). Opening reads and checks the header, the level table and
/// the whole index (a few bytes per brick); brick data is read on demand.
///
/// Every accessor describes the viewed level alone: [`Store::header`] has the level's dims,
/// spacing and brick count, [`Store::grid`] and [`Store::index`] are the level's, and brick
/// numbers are the level's own (0 .. its brick count). Views share the storage, so
/// [`Store::level`] and `clone` are cheap.
pub struct Store<S: Storage = FileStorage> {
    pub(crate) file: Arc<File<S>>,
    pub(crate) level: u32,
    /// The file's header with this level's dims, spacing and brick count.
    pub(crate) header: Header,
    pub(crate) grid: BrickGrid,
    /// This level's entries: `file.index[first..first + count]`.
    pub(crate) first: usize,
    count: usize,
}

impl<S: Storage> Clone for Store<S> {
    fn clone(&self) -> Self {
        Store {
            file: self.file.clone(),
            level: self.level,
            header: self.header.clone(),
            grid: self.grid.clone(),
            first: self.first,
            count: self.count,
        }
    }
}

impl Store<FileStorage> {
    /// Opens a store file.
    pub fn open(path: impl AsRef<Path>) -> Result<Store<FileStorage>, StoreError> {
        Store::open_with(path, MmapChoice::never())
    }

    /// Opens a store file, mapped where `choice` permits ([`FileStorage::open_with`]).
    pub fn open_with(
        path: impl AsRef<Path>,
        choice: MmapChoice,
    ) -> Result<Store<FileStorage>, StoreError> {
        let path = path.as_ref();
        let storage = FileStorage::open_with(path, choice).map_err(|e| StoreError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        Store::from_storage(storage)
    }
}

/// Checks the level table of a version-2 store, `tb` (a version-1 store has one level, level
/// 0, and no table).
fn check_levels(
    path: &Path,
    header: &Header,
    tb: &[u8],
) -> Result<Vec<(LevelEntry, BrickGrid)>, StoreError> {
    let path = path.to_path_buf();
    let want = level_table(
        header.dims,
        header.spacing,
        header.brick,
        header.halo,
        header.level_count,
    )
    .map_err(|e| StoreError::BadHeader {
        path: path.clone(),
        what: e.to_string(),
    })?;
    if header.version == 1 {
        return Ok(want);
    }
    if crc32fast::hash(tb) != header.level_crc {
        return Err(StoreError::LevelChecksum { path });
    }
    for (l, (chunk, (w, _))) in tb.chunks_exact(LEVEL_ENTRY_BYTES).zip(&want).enumerate() {
        let e = LevelEntry::decode(chunk);
        let bad = |what: String| StoreError::BadLevel {
            path: path.clone(),
            level: l as u32,
            what,
        };
        let d = |v: [u64; 3]| format!("{}x{}x{}", v[0], v[1], v[2]);
        let f = |v: [f64; 3]| format!("{},{},{}", Num(v[0]), Num(v[1]), Num(v[2]));
        if e.dims != w.dims {
            return Err(bad(format!(
                "dims {} (the level rule gives {})",
                d(e.dims),
                d(w.dims)
            )));
        }
        // Bit for bit: 2^l·s₀ is exact.
        if e.spacing.map(f64::to_bits) != w.spacing.map(f64::to_bits) {
            return Err(bad(format!(
                "spacing {} (2^{l} times level 0's is {})",
                f(e.spacing),
                f(w.spacing)
            )));
        }
        if e.brick_count != w.brick_count {
            return Err(bad(format!(
                "brick count {} (its dims and brick size give {})",
                e.brick_count, w.brick_count
            )));
        }
        if e.first_brick != w.first_brick {
            return Err(bad(format!(
                "first brick {} (levels follow each other in the index: expected {})",
                e.first_brick, w.first_brick
            )));
        }
    }
    Ok(want)
}

impl<S: Storage> Store<S> {
    /// Opens a store over any storage, viewed at level 0.
    pub fn from_storage(storage: S) -> Result<Store<S>, StoreError> {
        let path = storage.name().to_path_buf();
        let io = |e| StoreError::Io {
            path: path.clone(),
            source: e,
        };
        let file_size = storage.len().map_err(io)?;
        let mut hb = [0u8; HEADER_BYTES];
        if file_size < HEADER_BYTES as u64 {
            let n = file_size as usize;
            storage.read_exact_at(0, &mut hb[..n]).map_err(io)?;
            if n < MAGIC.len() || hb[..MAGIC.len()] != MAGIC {
                return Err(StoreError::NotAStore { path });
            }
            return Err(StoreError::Truncated {
                path,
                what: "the header",
                needed: HEADER_BYTES as u64,
                actual: file_size,
            });
        }
        storage.read_exact_at(0, &mut hb).map_err(io)?;
        let header = match Header::decode(&hb) {
            Ok(h) => h,
            Err(HeaderProblem::Magic) => return Err(StoreError::NotAStore { path }),
            Err(HeaderProblem::Version(v)) => {
                return Err(StoreError::Version {
                    path,
                    found: v,
                    supported: FORMAT_VERSION,
                })
            }
            Err(HeaderProblem::Checksum) => return Err(StoreError::HeaderChecksum { path }),
            Err(HeaderProblem::Field(what)) => return Err(StoreError::BadHeader { path, what }),
        };
        // The level table and the index follow the header: one read for both (as much of
        // them as the file holds, so that a short file is diagnosed by what it lacks).
        if file_size < header.index_offset {
            return Err(StoreError::Truncated {
                path,
                what: "the level table",
                needed: header.index_offset,
                actual: file_size,
            });
        }
        let v1 = header.version == 1;
        let channels = header.channels.max(1) as usize;
        let index_len = header.index_entries() * INDEX_ENTRY_BYTES as u64;
        let index_end = header.index_offset + index_len;
        let mut tib = vec![0u8; (index_end.min(file_size) - HEADER_BYTES as u64) as usize];
        storage
            .read_exact_at(HEADER_BYTES as u64, &mut tib)
            .map_err(io)?;
        let (tb, ib) = tib.split_at((header.index_offset - HEADER_BYTES as u64) as usize);
        let table = check_levels(&path, &header, tb)?;
        if file_size < index_end {
            return Err(StoreError::Truncated {
                path,
                what: "the brick index",
                needed: index_end,
                actual: file_size,
            });
        }
        if crc32fast::hash(ib) != header.index_crc {
            return Err(StoreError::IndexChecksum { path });
        }
        // Before the entries: in a truncated file the last entries point past its end, and
        // "truncated" is the diagnosis, not a bad index.
        if file_size < header.file_size() {
            return Err(StoreError::Truncated {
                path,
                what: "the brick data",
                needed: header.file_size(),
                actual: file_size,
            });
        }
        let mut index = Vec::with_capacity(header.brick_count as usize);
        let mut planes = Vec::new();
        let mut channel_ranges: Vec<Option<(f64, f64)>> = vec![None; channels];
        let mut levels = Vec::with_capacity(table.len());
        let mut chunks = ib.chunks_exact(INDEX_ENTRY_BYTES);
        // Version 1: bricks lie in index order, each where the previous one ends.
        let mut expect = header.data_offset;
        for (l, (entry, grid)) in table.into_iter().enumerate() {
            let level = l as u32;
            let mut bytes = 0u64;
            for brick in 0..entry.brick_count {
                // `ch` names the plane in messages and indexes the channel's range.
                #[allow(clippy::needless_range_loop)]
                for ch in 0..channels {
                    let e = IndexEntry::decode(chunks.next().expect("the index has every level"));
                    if e.offset
                        .checked_add(e.length)
                        .is_none_or(|end| end > file_size)
                    {
                        return Err(StoreError::IndexOutOfBounds {
                            path,
                            brick,
                            level,
                            offset: e.offset,
                            length: e.length,
                            file_size,
                        });
                    }
                    let bad = |what: String| StoreError::BadIndexEntry {
                        path: path.clone(),
                        brick,
                        level,
                        what: if channels > 1 {
                            format!("channel {ch}: {what}")
                        } else {
                            what
                        },
                    };
                    // Version 2: the codec first (a brick of an unknown codec has a length this
                    // build cannot check), then the flags without it.
                    let mut plain = e;
                    if !v1 {
                        if !codec_known(e.codec()) {
                            return Err(bad(format!(
                                "codec {} is not supported by this build",
                                e.codec()
                            )));
                        }
                        plain.flags &= !CODEC_MASK;
                    }
                    let want_len = grid.brick_bytes(brick, header.voxel_type);
                    if v1 || e.codec() == CODEC_NONE {
                        if e.length != want_len {
                            return Err(bad(format!(
                                "length {} (geometry needs {want_len})",
                                e.length
                            )));
                        }
                    } else if e.length <= CODEC_PREFIX || e.length >= want_len {
                        // A compressed brick is stored only where it is shorter than the voxels,
                        // and holds at least its 4-byte checksum and one payload byte.
                        return Err(bad(format!(
                            "length {} of a {} brick (compressed bricks hold {}..{want_len} bytes)",
                            e.length,
                            codec_name(e.codec()),
                            CODEC_PREFIX + 1
                        )));
                    }
                    if v1 {
                        if e.offset != expect {
                            return Err(bad(format!(
                                "offset {} (bricks are contiguous; expected {expect})",
                                e.offset
                            )));
                        }
                        expect += e.length;
                    }
                    plain.check_values(header.voxel_type).map_err(bad)?;
                    bytes += e.length;
                    if channels == 1 {
                        index.push(e);
                        continue;
                    }
                    if level == 0 && e.has_finite() {
                        let r = &mut channel_ranges[ch];
                        *r = Some(r.map_or((e.min, e.max), |(a, b)| (a.min(e.min), b.max(e.max))));
                    }
                    // A brick's planes lie one after another, channel 0 first: the brick is one
                    // contiguous range of the file, read in one request.
                    if let Some(prev) = planes.last().filter(|_| ch > 0) {
                        let prev: &IndexEntry = prev;
                        if e.offset != prev.offset + prev.length {
                            return Err(bad(format!(
                                "offset {} (a brick's planes are contiguous; expected {})",
                                e.offset,
                                prev.offset + prev.length
                            )));
                        }
                    }
                    planes.push(e);
                }
                if channels > 1 {
                    index.push(IndexEntry::whole(&planes[planes.len() - channels..]));
                }
            }
            levels.push(LevelInfo {
                level,
                dims: entry.dims,
                spacing: entry.spacing,
                offset: level_offset(header.spacing, level),
                grid,
                first_brick: entry.first_brick,
                brick_count: entry.brick_count,
                bytes,
            });
        }
        if !v1 {
            expect = check_coverage(&path, &header, &levels, &index)?;
        }
        if expect != header.file_size() {
            return Err(StoreError::BadHeader {
                path,
                what: format!(
                    "data size {} does not match the index ({} bytes)",
                    header.data_bytes,
                    expect - header.data_offset
                ),
            });
        }
        // The header's value range is the union of the ranges of the bricks that hold a finite
        // voxel, or [0, 0] when none does.
        let union = index
            .iter()
            .filter(|e| e.has_finite())
            .map(|e| (e.min, e.max))
            .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
            .unwrap_or((0.0, 0.0));
        if union != (header.value_min, header.value_max) {
            return Err(StoreError::BadHeader {
                path,
                what: format!(
                    "value range [{}, {}] does not match the bricks' index ranges ([{}, {}])",
                    Num(header.value_min),
                    Num(header.value_max),
                    Num(union.0),
                    Num(union.1)
                ),
            });
        }
        if file_size > header.file_size() {
            return Err(StoreError::BadHeader {
                path,
                what: format!(
                    "{} unexpected bytes after the last brick",
                    file_size - header.file_size()
                ),
            });
        }
        let channel_ranges = channel_ranges
            .into_iter()
            .map(|r| r.unwrap_or((0.0, 0.0)))
            .collect();
        let file = Arc::new(File {
            storage,
            header,
            levels,
            index,
            planes,
            channel_ranges,
            file_size,
            source: None,
        });
        Ok(Store::view(file, 0))
    }

    pub(crate) fn view(file: Arc<File<S>>, level: u32) -> Store<S> {
        let info = &file.levels[level as usize];
        let header = Header {
            dims: info.dims,
            spacing: info.spacing,
            brick_count: info.brick_count,
            ..file.header.clone()
        };
        Store {
            level,
            header,
            grid: info.grid.clone(),
            first: info.first_brick as usize,
            count: info.brick_count as usize,
            file,
        }
    }

    /// Every level of the file, level 0 first.
    pub fn levels(&self) -> &[LevelInfo] {
        &self.file.levels
    }

    /// How many levels the file has (1 for a store without coarser levels).
    pub fn level_count(&self) -> u32 {
        self.file.levels.len() as u32
    }

    /// A view of level `level` that behaves like a store of that level alone, sharing this
    /// store's storage.
    pub fn level(&self, level: u32) -> Result<Store<S>, StoreError> {
        if level >= self.level_count() {
            return Err(StoreError::NoSuchLevel {
                path: self.path().to_path_buf(),
                level,
                count: self.level_count(),
            });
        }
        Ok(Store::view(self.file.clone(), level))
    }

    /// Which level this view shows.
    pub fn level_index(&self) -> u32 {
        self.level
    }

    /// This level's description (the entry of [`Store::levels`] it views).
    pub fn level_info(&self) -> &LevelInfo {
        &self.file.levels[self.level as usize]
    }

    /// This view's header: the file's, with this level's dims, spacing and brick count.
    pub fn header(&self) -> &Header {
        &self.header
    }
    /// The file's header as stored: level 0's dims and spacing, the brick count of every
    /// level.
    pub fn file_header(&self) -> &Header {
        &self.file.header
    }
    pub fn grid(&self) -> &BrickGrid {
        &self.grid
    }
    /// This level's index entries, in brick-index order.
    pub fn index(&self) -> &[IndexEntry] {
        &self.file.index[self.first..self.first + self.count]
    }
    pub fn entry(&self, brick: u64) -> &IndexEntry {
        &self.index()[brick as usize]
    }
    pub fn storage(&self) -> &S {
        &self.file.storage
    }
    /// The storage, giving up the open store (e.g. to wrap it and open it again); `None` when
    /// other views of the store (clones, levels) still share it.
    pub fn into_storage(self) -> Option<S> {
        Arc::try_unwrap(self.file).ok().map(|f| f.storage)
    }
    pub fn path(&self) -> &Path {
        self.file.storage.name()
    }
    pub fn file_size(&self) -> u64 {
        self.file.file_size
    }
    /// The bytes brick `brick` of this level takes once decoded (its geometry's: what it
    /// costs in memory, whatever its stored length).
    pub fn decoded_bytes(&self, brick: u64) -> u64 {
        self.grid.brick_bytes(brick, self.header.voxel_type) * self.channels() as u64
    }

    /// [`Store::decoded_bytes`] of every brick of this level, in brick-index order.
    pub fn decoded_sizes(&self) -> Vec<u64> {
        (0..self.count as u64)
            .map(|b| self.decoded_bytes(b))
            .collect()
    }

    /// How many of this level's bricks each codec stores, indexed by codec code (0 none,
    /// 1 lz4, 2 zstd).
    pub fn codec_counts(&self) -> [u64; 3] {
        let mut n = [0u64; 3];
        for e in self.index() {
            n[(e.codec() as usize).min(2)] += 1;
        }
        n
    }

    /// Number of this level's bricks whose every voxel has one value.
    pub fn constant_bricks(&self) -> u64 {
        self.index().iter().filter(|e| e.is_constant()).count() as u64
    }

    /// Reads brick `i`'s bytes into `buf` (resized) and verifies its checksum.
    pub fn read_brick_bytes(&self, brick: u64, buf: &mut Vec<u8>) -> Result<(), StoreError> {
        let e = *self.entry(brick);
        buf.resize(e.length as usize, 0);
        self.storage()
            .read_exact_at(e.offset, buf)
            .map_err(|source| StoreError::BrickRead {
                path: self.path().to_path_buf(),
                brick,
                offset: e.offset,
                source,
            })?;
        self.verify(brick, buf)
    }

    /// Checks `bytes` against brick `i`'s checksum.
    pub fn verify(&self, brick: u64, bytes: &[u8]) -> Result<(), StoreError> {
        if self.channels() > 1 {
            return self.verify_planes(brick, bytes);
        }
        let e = self.entry(brick);
        let computed = crc32fast::hash(bytes);
        if computed != e.crc || bytes.len() as u64 != e.length {
            return Err(self.checksum_error(brick, e, computed));
        }
        Ok(())
    }

    /// The error of brick `brick` (or one of its planes, `e`) whose bytes hash to `computed`.
    pub(crate) fn checksum_error(&self, brick: u64, e: &IndexEntry, computed: u32) -> StoreError {
        StoreError::BrickChecksum {
            path: self.path().to_path_buf(),
            brick,
            level: self.level,
            offset: e.offset,
            stored: e.crc,
            computed,
        }
    }

    /// Verifies and decodes brick `i` from its bytes.
    pub fn decode_brick(&self, brick: u64, bytes: &[u8]) -> Result<Brick, StoreError> {
        self.decode_brick_reusing(brick, bytes, None)
    }

    /// [`Store::decode_brick`] decoding into `spare`'s allocation (the voxels of a brick no
    /// longer needed) where it fits.
    pub fn decode_brick_reusing(
        &self,
        brick: u64,
        bytes: &[u8],
        spare: Option<BrickData>,
    ) -> Result<Brick, StoreError> {
        self.decode_brick_staged(brick, bytes, spare, &mut ReadStages::default())
    }

    /// [`Store::decode_brick_reusing`] adding the time of verifying and decoding to `stages`.
    pub fn decode_brick_staged(
        &self,
        brick: u64,
        bytes: &[u8],
        spare: Option<BrickData>,
        stages: &mut ReadStages,
    ) -> Result<Brick, StoreError> {
        let t = Instant::now();
        self.verify(brick, bytes)?;
        stages.verify += t.elapsed();
        let t = Instant::now();
        let r = self.decode_verified(brick, bytes, spare);
        stages.decode += t.elapsed();
        r
    }

    /// Decodes brick `i` from its bytes, already verified.
    fn decode_verified(
        &self,
        brick: u64,
        bytes: &[u8],
        spare: Option<BrickData>,
    ) -> Result<Brick, StoreError> {
        if self.channels() > 1 {
            return self.decode_planes(brick, bytes, spare);
        }
        let e = *self.entry(brick);
        let ty = self.header.voxel_type;
        let data = if self.header.version == 1 || e.codec() == CODEC_NONE {
            BrickData::from_le_bytes_reusing(ty, bytes, spare)
        } else {
            let expected = self.grid.brick_bytes(brick, ty);
            decode_with(e.codec(), bytes, expected, |v| {
                BrickData::from_le_bytes_reusing(ty, v, spare)
            })
            .map_err(|p| StoreError::BrickDecode {
                path: self.path().to_path_buf(),
                brick,
                level: self.level,
                offset: e.offset,
                codec: codec_name(e.codec()),
                what: p.to_string(),
            })?
        };
        self.brick_of(brick, data)
    }

    /// Brick `i` from its voxels, checked against its geometry, with the index's minimum.
    pub(crate) fn brick_of(&self, brick: u64, data: BrickData) -> Result<Brick, StoreError> {
        let e = self.entry(brick);
        let (bbox, halo) = (self.grid.brick_box(brick), self.header.halo);
        let b = Brick::with_planes(brick, bbox, halo, self.channels(), data).map_err(|err| {
            StoreError::BadIndexEntry {
                path: self.path().to_path_buf(),
                brick,
                level: self.level,
                what: err.to_string(),
            }
        })?;
        // A brick without a finite voxel has no smallest value: "unknown".
        let min = if e.has_finite() {
            e.min
        } else {
            f64::NEG_INFINITY
        };
        Ok(b.with_min(min))
    }

    /// Whether the storage is mapped ([`Storage::mapping`]): bricks are then verified in place
    /// and, where uncompressed and aligned, viewed without a copy.
    pub fn is_mapped(&self) -> bool {
        self.storage().mapping().is_some()
    }

    /// Brick `i` from the storage's mapping, if it has one covering the brick (`None`
    /// otherwise: the caller reads it). The checksum is verified over the mapped bytes; an
    /// uncompressed brick whose bytes are aligned to its voxel type becomes a view of them (no
    /// read, no copy), any other is decoded straight from them (into `spare` where it fits).
    fn mapped_brick(
        &self,
        brick: u64,
        spare: &mut Option<BrickData>,
        stages: &mut ReadStages,
    ) -> Option<Result<Brick, StoreError>> {
        let map = self.storage().mapping()?;
        let e = *self.entry(brick);
        let start = usize::try_from(e.offset).ok()?;
        let len = usize::try_from(e.length).ok()?;
        let bytes = map.bytes().get(start..start.checked_add(len)?)?;
        let t = Instant::now();
        let verified = self.verify(brick, bytes);
        stages.verify += t.elapsed();
        if let Err(err) = verified {
            return Some(Err(err));
        }
        let t = Instant::now();
        let ty = self.header.voxel_type;
        let view = (self.header.version == 1 || e.codec() == CODEC_NONE)
            .then(|| BrickData::mapped(ty, map, start, len))
            .flatten();
        let r = match view {
            Some(data) => self.brick_of(brick, data),
            None => self.decode_verified(brick, bytes, spare.take()),
        };
        stages.decode += t.elapsed();
        Some(r)
    }

    /// Reads brick `i` into `buf` (reused between calls), verifies it once and decodes it.
    pub fn read_brick_buffered(&self, brick: u64, buf: &mut Vec<u8>) -> Result<Brick, StoreError> {
        self.read_brick_reusing(brick, buf, None)
    }

    /// [`Store::read_brick_buffered`] decoding into `spare`'s allocation where it fits. Over a
    /// mapped storage ([`Store::is_mapped`]) the brick is taken from the mapping instead, and
    /// `buf` is left alone.
    pub fn read_brick_reusing(
        &self,
        brick: u64,
        buf: &mut Vec<u8>,
        spare: Option<BrickData>,
    ) -> Result<Brick, StoreError> {
        self.read_brick_staged(brick, buf, spare, &mut ReadStages::default())
    }

    /// [`Store::read_brick_reusing`] adding the time of each stage to `stages`.
    pub fn read_brick_staged(
        &self,
        brick: u64,
        buf: &mut Vec<u8>,
        mut spare: Option<BrickData>,
        stages: &mut ReadStages,
    ) -> Result<Brick, StoreError> {
        if self.file.source.is_some() {
            return self.source_brick(brick, buf, spare, stages);
        }
        if let Some(r) = self.mapped_brick(brick, &mut spare, stages) {
            return r;
        }
        let e = *self.entry(brick);
        let t = Instant::now();
        buf.resize(e.length as usize, 0);
        self.storage()
            .read_exact_at(e.offset, buf)
            .map_err(|source| StoreError::BrickRead {
                path: self.path().to_path_buf(),
                brick,
                offset: e.offset,
                source,
            })?;
        stages.read += t.elapsed();
        self.decode_brick_staged(brick, buf, spare, stages)
    }

    /// Reads, verifies and decodes brick `i`.
    pub fn read_brick(&self, brick: u64) -> Result<Brick, StoreError> {
        self.read_brick_buffered(brick, &mut Vec::new())
    }
}

/// Version 2: the bricks of every level lie in the data area without overlapping and cover it
/// exactly. Returns where the last one ends.
fn check_coverage(
    path: &Path,
    header: &Header,
    levels: &[LevelInfo],
    index: &[IndexEntry],
) -> Result<u64, StoreError> {
    // (offset, level, brick): sorted by offset, ties in index order.
    let mut order: Vec<(u64, u32, u64)> = Vec::with_capacity(index.len());
    for lv in levels {
        for b in 0..lv.brick_count {
            order.push((index[(lv.first_brick + b) as usize].offset, lv.level, b));
        }
    }
    order.sort_unstable();
    let mut expect = header.data_offset;
    let mut before: Option<(u32, u64)> = None;
    for (offset, level, brick) in order {
        let bad = |what: String| StoreError::BadIndexEntry {
            path: path.to_path_buf(),
            brick,
            level,
            what,
        };
        let name = |(l, b): (u32, u64)| match l {
            0 => format!("brick {b}"),
            l => format!("brick {b} of level {l}"),
        };
        if offset < expect {
            return Err(bad(match before {
                Some(p) => format!(
                    "offset {offset} overlaps {}, which ends at {expect}",
                    name(p)
                ),
                None => format!("offset {offset} lies before the data area (data offset {expect})"),
            }));
        }
        if offset > expect {
            return Err(bad(format!(
                "offset {offset} leaves bytes {expect}..{offset} to no brick (bricks cover \
                 the data area without gaps)"
            )));
        }
        let length = index[(levels[level as usize].first_brick + brick) as usize].length;
        expect = offset + length;
        before = Some((level, brick));
    }
    Ok(expect)
}
