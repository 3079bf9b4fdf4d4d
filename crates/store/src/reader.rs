//! The checked store reader: validates header and index on open, verifies every brick's
//! checksum on read.

use std::path::Path;

use crate::brick::{Brick, BrickData};
use crate::error::{Num, StoreError};
use crate::grid::BrickGrid;
use crate::header::{
    Header, HeaderProblem, IndexEntry, FORMAT_VERSION, HEADER_BYTES, INDEX_ENTRY_BYTES, MAGIC,
};
use crate::storage::{FileStorage, Storage};

/// An open store. Opening reads and checks the header and the whole index (a few bytes per
/// brick); brick data is read on demand.
pub struct Store<S: Storage = FileStorage> {
    storage: S,
    header: Header,
    grid: BrickGrid,
    index: Vec<IndexEntry>,
    file_size: u64,
}

impl Store<FileStorage> {
    /// Opens a store file.
    pub fn open(path: impl AsRef<Path>) -> Result<Store<FileStorage>, StoreError> {
        let path = path.as_ref();
        let storage = FileStorage::open(path).map_err(|e| StoreError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        Store::from_storage(storage)
    }
}

impl<S: Storage> Store<S> {
    /// Opens a store over any storage.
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
        let grid = header.grid().map_err(|e| StoreError::BadHeader {
            path: path.clone(),
            what: e.to_string(),
        })?;
        let index_len = header.brick_count * INDEX_ENTRY_BYTES as u64;
        if file_size < header.index_offset + index_len {
            return Err(StoreError::Truncated {
                path,
                what: "the brick index",
                needed: header.index_offset + index_len,
                actual: file_size,
            });
        }
        let mut ib = vec![0u8; index_len as usize];
        storage
            .read_exact_at(header.index_offset, &mut ib)
            .map_err(io)?;
        if crc32fast::hash(&ib) != header.index_crc {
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
        let mut expect = header.data_offset;
        for (i, chunk) in ib.chunks_exact(INDEX_ENTRY_BYTES).enumerate() {
            let e = IndexEntry::decode(chunk);
            let brick = i as u64;
            if e.offset
                .checked_add(e.length)
                .is_none_or(|end| end > file_size)
            {
                return Err(StoreError::IndexOutOfBounds {
                    path,
                    brick,
                    offset: e.offset,
                    length: e.length,
                    file_size,
                });
            }
            let want_len = grid.brick_bytes(brick, header.voxel_type);
            let bad = |what: String| StoreError::BadIndexEntry {
                path: path.clone(),
                brick,
                what,
            };
            if e.length != want_len {
                return Err(bad(format!(
                    "length {} (geometry needs {want_len})",
                    e.length
                )));
            }
            if e.offset != expect {
                return Err(bad(format!(
                    "offset {} (bricks are contiguous; expected {expect})",
                    e.offset
                )));
            }
            e.check_values(header.voxel_type).map_err(bad)?;
            expect += e.length;
            index.push(e);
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
        Ok(Store {
            storage,
            header,
            grid,
            index,
            file_size,
        })
    }

    pub fn header(&self) -> &Header {
        &self.header
    }
    pub fn grid(&self) -> &BrickGrid {
        &self.grid
    }
    pub fn index(&self) -> &[IndexEntry] {
        &self.index
    }
    pub fn entry(&self, brick: u64) -> &IndexEntry {
        &self.index[brick as usize]
    }
    pub fn storage(&self) -> &S {
        &self.storage
    }
    /// The storage, giving up the open store (e.g. to wrap it and open it again).
    pub fn into_storage(self) -> S {
        self.storage
    }
    pub fn path(&self) -> &Path {
        self.storage.name()
    }
    pub fn file_size(&self) -> u64 {
        self.file_size
    }
    /// Number of bricks whose every voxel has one value.
    pub fn constant_bricks(&self) -> u64 {
        self.index.iter().filter(|e| e.is_constant()).count() as u64
    }

    /// Reads brick `i`'s bytes into `buf` (resized) and verifies its checksum.
    pub fn read_brick_bytes(&self, brick: u64, buf: &mut Vec<u8>) -> Result<(), StoreError> {
        let e = *self.entry(brick);
        buf.resize(e.length as usize, 0);
        self.storage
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
        let e = self.entry(brick);
        let computed = crc32fast::hash(bytes);
        if computed != e.crc || bytes.len() as u64 != e.length {
            return Err(StoreError::BrickChecksum {
                path: self.path().to_path_buf(),
                brick,
                offset: e.offset,
                stored: e.crc,
                computed,
            });
        }
        Ok(())
    }

    /// Verifies and decodes brick `i` from its bytes.
    pub fn decode_brick(&self, brick: u64, bytes: &[u8]) -> Result<Brick, StoreError> {
        self.verify(brick, bytes)?;
        let b = Brick::new(
            brick,
            self.grid.brick_box(brick),
            self.header.halo,
            BrickData::from_le_bytes(self.header.voxel_type, bytes),
        )
        .map_err(|e| StoreError::BadIndexEntry {
            path: self.path().to_path_buf(),
            brick,
            what: e.to_string(),
        })?;
        let e = self.entry(brick);
        // A brick without a finite voxel has no smallest value: "unknown".
        let min = if e.has_finite() {
            e.min
        } else {
            f64::NEG_INFINITY
        };
        Ok(b.with_min(min))
    }

    /// Reads brick `i` into `buf` (reused between calls), verifies it once and decodes it.
    pub fn read_brick_buffered(&self, brick: u64, buf: &mut Vec<u8>) -> Result<Brick, StoreError> {
        let e = *self.entry(brick);
        buf.resize(e.length as usize, 0);
        self.storage
            .read_exact_at(e.offset, buf)
            .map_err(|source| StoreError::BrickRead {
                path: self.path().to_path_buf(),
                brick,
                offset: e.offset,
                source,
            })?;
        self.decode_brick(brick, buf)
    }

    /// Reads, verifies and decodes brick `i`.
    pub fn read_brick(&self, brick: u64) -> Result<Brick, StoreError> {
        self.read_brick_buffered(brick, &mut Vec::new())
    }
}
