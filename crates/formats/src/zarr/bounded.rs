//! The filesystem store seen through size checks: no value is read into memory before its
//! file is known to be a regular file of a plausible size.
//!
//! `zarrs`' filesystem store allocates a value's whole length (a whole chunk file, or a byte
//! range a shard index names) before reading it, so a chunk file of 8 GiB where 1 KiB is
//! expected, or a shard index naming a range of terabytes, would abort the process. Here,
//! before any read:
//!
//! * the key's file must be a regular file (after following links): a FIFO would block, a
//!   directory is no chunk; a dangling link is an error, not a missing chunk;
//! * its length must be at most the key's bound: for the chunks of the slab being read,
//!   [`stored_bound`] of the chunk's decoded size (twice it, plus 64 bytes per subchunk of a
//!   shard, plus 1 MiB: more than any codec's worst-case expansion) — one bound for every
//!   chunk when the grid gives them all one shape, else one per chunk key (the in-place
//!   reader sets one per array, by key prefix, from its largest chunk or shard); for
//!   metadata files and any key without a bound, [`MAX_METADATA_BYTES`];
//! * every byte range asked for must lie inside the file.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::RwLock;

use zarrs::filesystem::FilesystemStore;
use zarrs::storage::byte_range::{ByteRange, ByteRangeIterator};
use zarrs::storage::{MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey};

/// Most bytes of a metadata file (`zarr.json`, `.zarray`, `.zattrs`, `.zgroup`), and of any
/// key that is not a chunk of the slab being read (64 MiB).
pub const MAX_METADATA_BYTES: u64 = 64 << 20;

/// The most bytes a stored chunk (or shard) of `decoded` bytes in `parts` subchunks may
/// take: twice its decoded size, plus 64 bytes per subchunk, plus 1 MiB.
pub fn stored_bound(decoded: u64, parts: u64) -> u64 {
    decoded
        .saturating_mul(2)
        .saturating_add(parts.saturating_mul(64))
        .saturating_add(1 << 20)
}

/// A [`FilesystemStore`] whose reads are checked first (see the module).
pub struct BoundedStore {
    root: PathBuf,
    inner: FilesystemStore,
    bounds: KeyBounds,
}

/// The bounds of chunk keys: the decoded size each comes from and the most bytes its stored
/// value may hold. Shared by the filesystem store and the HTTP store.
#[derive(Default)]
pub struct KeyBounds {
    inner: RwLock<Bounds>,
}

#[derive(Default)]
struct Bounds {
    /// The same for every key that is not metadata (a regular grid).
    uniform: Option<(u64, u64)>,
    by_key: HashMap<String, (u64, u64)>,
    /// Per key prefix (an array's path followed by `/`): the bound of its every chunk,
    /// longest prefix first.
    by_prefix: Vec<(String, (u64, u64))>,
}

/// Whether `key` names a metadata file rather than a chunk.
pub(super) fn is_metadata(key: &str) -> bool {
    let name = key.rsplit('/').next().unwrap_or(key);
    matches!(
        name,
        "zarr.json" | ".zarray" | ".zattrs" | ".zgroup" | ".zmetadata"
    )
}

impl KeyBounds {
    /// Sets the bounds of the chunk keys about to be read: `(key, decoded bytes, bound)`.
    pub fn set(&self, bounds: impl IntoIterator<Item = (String, u64, u64)>) {
        let mut m = self.inner.write().unwrap_or_else(|p| p.into_inner());
        m.uniform = None;
        m.by_key.clear();
        m.by_key
            .extend(bounds.into_iter().map(|(k, d, b)| (k, (d, b))));
    }

    /// Sets one bound, `(decoded bytes, bound)`, for every key that is not metadata.
    pub fn set_uniform(&self, bound: (u64, u64)) {
        let mut m = self.inner.write().unwrap_or_else(|p| p.into_inner());
        m.uniform = Some(bound);
        m.by_key.clear();
    }

    /// Sets the bound of every chunk key under `prefix` (the longest matching prefix counts;
    /// a key's own bound, then the uniform one, come first).
    pub fn set_prefix(&self, prefix: &str, bound: (u64, u64)) {
        let mut m = self.inner.write().unwrap_or_else(|p| p.into_inner());
        m.by_prefix.retain(|(p, _)| p != prefix);
        m.by_prefix.push((prefix.to_string(), bound));
        m.by_prefix.sort_by_key(|(p, _)| std::cmp::Reverse(p.len()));
    }

    /// The bound of chunk key `key`: `None` for metadata and keys without one.
    pub fn of(&self, key: &str) -> Option<(u64, u64)> {
        if is_metadata(key) {
            return None;
        }
        let m = self.inner.read().unwrap_or_else(|p| p.into_inner());
        m.by_key.get(key).copied().or(m.uniform).or_else(|| {
            m.by_prefix
                .iter()
                .find(|(p, _)| key.starts_with(p.as_str()))
                .map(|&(_, b)| b)
        })
    }

    /// Why a value of `len` bytes under `key` may not be read (`None`: it may).
    pub fn refusal(&self, key: &str, len: u64) -> Option<String> {
        match self.of(key) {
            Some((decoded, bound)) if len > bound => Some(format!(
                "the file holds {len} bytes, more than the {bound} a chunk of {decoded} decoded \
                 bytes can take (twice its decoded size plus 1 MiB); not read"
            )),
            None if len > MAX_METADATA_BYTES => Some(format!(
                "{key} holds {len} bytes, more than the {} MiB a metadata file may; not read",
                MAX_METADATA_BYTES >> 20
            )),
            _ => None,
        }
    }
}

impl BoundedStore {
    pub fn new(root: PathBuf, inner: FilesystemStore) -> BoundedStore {
        BoundedStore {
            root,
            inner,
            bounds: KeyBounds::default(),
        }
    }

    /// The bounds its reads are checked against.
    pub fn bounds(&self) -> &KeyBounds {
        &self.bounds
    }

    /// Sets the bounds of the chunk keys about to be read: `(key, decoded bytes, bound)`.
    pub fn set_bounds(&self, bounds: impl IntoIterator<Item = (String, u64, u64)>) {
        self.bounds.set(bounds);
    }

    /// Sets one bound, `(decoded bytes, bound)`, for every key that is not metadata.
    pub fn set_uniform_bound(&self, bound: (u64, u64)) {
        self.bounds.set_uniform(bound);
    }

    /// The file's length, `None` when it does not exist, or why it may not be read.
    fn checked_len(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        let path = self.root.join(key.as_str());
        let m = match std::fs::metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                if std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_symlink()) {
                    return Err(StorageError::Other(format!(
                        "{} is a dangling symbolic link",
                        key.as_str()
                    )));
                }
                return Ok(None);
            }
            Err(e) => return Err(StorageError::Other(format!("{}: {e}", key.as_str()))),
        };
        if !m.is_file() {
            return Err(StorageError::Other(format!(
                "{} is not a regular file",
                key.as_str()
            )));
        }
        let len = m.len();
        match self.bounds.refusal(key.as_str(), len) {
            Some(why) => Err(StorageError::Other(why)),
            None => Ok(Some(len)),
        }
    }
}

/// Checks that every range of `ranges` lies inside a value of `len` bytes; the error says
/// which does not.
pub(super) fn check_ranges(ranges: &[ByteRange], len: u64) -> Result<(), StorageError> {
    for r in ranges {
        let inside = match *r {
            ByteRange::FromStart(o, None) => o <= len,
            ByteRange::FromStart(o, Some(l)) => o.checked_add(l).is_some_and(|e| e <= len),
            ByteRange::Suffix(l) => l <= len,
        };
        if !inside {
            // Not `ByteRange`'s own Display, which overflows on such ranges.
            let what = match *r {
                ByteRange::FromStart(o, None) => format!("from byte {o} on"),
                ByteRange::FromStart(o, Some(l)) => format!("{l} bytes from byte {o}"),
                ByteRange::Suffix(l) => format!("the last {l} bytes"),
            };
            return Err(StorageError::Other(format!(
                "{what} asked for, beyond the end of the file ({len} bytes)"
            )));
        }
    }
    Ok(())
}

impl ReadableStorageTraits for BoundedStore {
    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        let Some(len) = self.checked_len(key)? else {
            return Ok(None);
        };
        let ranges: Vec<ByteRange> = byte_ranges.collect();
        check_ranges(&ranges, len)?;
        self.inner
            .get_partial_many(key, Box::new(ranges.into_iter()))
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        self.checked_len(key)
    }

    fn supports_get_partial(&self) -> bool {
        self.inner.supports_get_partial()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn store(dir: &std::path::Path) -> BoundedStore {
        BoundedStore::new(dir.to_path_buf(), FilesystemStore::new(dir).unwrap())
    }

    #[test]
    fn ranges_outside_the_file_and_files_over_their_bound_are_refused() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("k"), [7u8; 100]).unwrap();
        let s = store(d.path());
        let key = StoreKey::new("k").unwrap();
        let get = |r: ByteRange| s.get_partial(&key, r).map(|b| b.map(|b| b.len()));
        assert_eq!(get(ByteRange::FromStart(10, Some(90))).unwrap(), Some(90));
        assert_eq!(get(ByteRange::Suffix(100)).unwrap(), Some(100));
        for r in [
            ByteRange::FromStart(0, Some(1 << 40)),
            ByteRange::FromStart(u64::MAX, Some(2)),
            ByteRange::FromStart(101, None),
            ByteRange::Suffix(101),
        ] {
            let e = get(r).unwrap_err().to_string();
            assert!(e.contains("beyond the end of the file (100 bytes)"), "{e}");
        }
        // A registered chunk key over its bound is not read at all.
        s.set_bounds([("k".to_string(), 10, 99)]);
        let e = get(ByteRange::FromStart(0, Some(1)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds 100 bytes, more than the 99"), "{e}");
        assert!(s.size_key(&key).is_err());
        // A uniform bound applies to every chunk key, not to metadata.
        s.set_uniform_bound((10, 99));
        assert!(get(ByteRange::FromStart(0, Some(1))).is_err());
        std::fs::write(d.path().join("zarr.json"), [b' '; 200]).unwrap();
        let meta = StoreKey::new("zarr.json").unwrap();
        assert_eq!(s.size_key(&meta).unwrap(), Some(200));
        // A missing key is a missing chunk; a dangling link is an error.
        let gone = StoreKey::new("gone").unwrap();
        assert!(s.get(&gone).unwrap().is_none());
        std::os::unix::fs::symlink(d.path().join("nowhere"), d.path().join("link")).unwrap();
        let link = StoreKey::new("link").unwrap();
        assert!(s.get(&link).unwrap_err().to_string().contains("dangling"));
        assert_eq!(stored_bound(48, 4), 96 + 256 + (1 << 20));
    }
}
