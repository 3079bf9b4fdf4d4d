//! Storage as a small trait: where a store's bytes come from.
//!
//! The reader only ever asks for "these bytes at this offset", so tests can substitute storage
//! that fails on chosen ranges ([`crate::FaultyStorage`]), and the job can wrap it with slow-device
//! emulation ([`crate::ThrottledStorage`]).

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::mapping::{Mapping, MmapChoice};

/// Random-access, read-only bytes.
pub trait Storage: Send + Sync {
    /// Name used in error messages (usually the file path).
    fn name(&self) -> &Path;
    /// Total length in bytes.
    fn len(&self) -> io::Result<u64>;
    /// Whether the storage holds no bytes.
    fn is_empty(&self) -> io::Result<bool> {
        Ok(self.len()? == 0)
    }
    /// Fills `buf` with the bytes at `offset..offset+buf.len()`; a short read is an error
    /// (`UnexpectedEof`).
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()>;
    /// A read-only mapping of all of the storage's bytes, if it has one: the reader then
    /// verifies and views uncompressed bricks in place instead of reading them. Only a
    /// [`FileStorage`] opened with [`MmapChoice::auto`] has one; storage that emulates a device
    /// or reads otherwise (throttled, direct, faulty, HTTP, memory) has none, so that every
    /// byte goes through its [`Storage::read_exact_at`].
    fn mapping(&self) -> Option<&Arc<Mapping>> {
        None
    }
}

/// A file read with positioned reads (`pread`), shareable between threads; with
/// [`FileStorage::open_with`] and [`MmapChoice::auto`], also mapped read-only.
#[derive(Debug)]
pub struct FileStorage {
    path: PathBuf,
    file: File,
    map: Option<Arc<Mapping>>,
}

impl FileStorage {
    /// Opens a file to read with `pread` (never mapped).
    pub fn open(path: impl AsRef<Path>) -> io::Result<FileStorage> {
        FileStorage::open_with(path, MmapChoice::never())
    }

    /// Opens a file, mapping it read-only as well when `choice` permits and the file is not
    /// empty; when mapping fails the storage silently reads with `pread` alone.
    pub fn open_with(path: impl AsRef<Path>, choice: MmapChoice) -> io::Result<FileStorage> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path)?;
        if file.metadata()?.is_dir() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "is a directory",
            ));
        }
        let map = choice.map(&file);
        Ok(FileStorage { path, file, map })
    }

    /// Whether the file is mapped.
    pub fn is_mapped(&self) -> bool {
        self.map.is_some()
    }

    pub fn file(&self) -> &File {
        &self.file
    }
}

impl Storage for FileStorage {
    fn name(&self) -> &Path {
        &self.path
    }
    fn len(&self) -> io::Result<u64> {
        Ok(self.file.metadata()?.len())
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileExt;
            self.file.read_exact_at(buf, offset)
        }
        #[cfg(not(unix))]
        {
            use std::io::{Read, Seek, SeekFrom};
            let mut f = &self.file;
            f.seek(SeekFrom::Start(offset))?;
            f.read_exact(buf)
        }
    }
    fn mapping(&self) -> Option<&Arc<Mapping>> {
        self.map.as_ref()
    }
}

/// Bytes held in memory: a store bricked on the fly, or test data.
#[derive(Debug, Clone)]
pub struct MemStorage {
    name: PathBuf,
    bytes: Vec<u8>,
}

impl MemStorage {
    pub fn new(name: impl Into<PathBuf>, bytes: Vec<u8>) -> MemStorage {
        MemStorage {
            name: name.into(),
            bytes,
        }
    }
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
    pub fn bytes_mut(&mut self) -> &mut Vec<u8> {
        &mut self.bytes
    }
}

impl Storage for MemStorage {
    fn name(&self) -> &Path {
        &self.name
    }
    fn len(&self) -> io::Result<u64> {
        Ok(self.bytes.len() as u64)
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        let start = usize::try_from(offset).map_err(|_| eof())?;
        let end = start.checked_add(buf.len()).ok_or_else(eof)?;
        let src = self.bytes.get(start..end).ok_or_else(eof)?;
        buf.copy_from_slice(src);
        Ok(())
    }
}

fn eof() -> io::Error {
    io::Error::new(io::ErrorKind::UnexpectedEof, "read past the end")
}

impl<S: Storage + ?Sized> Storage for Arc<S> {
    fn name(&self) -> &Path {
        (**self).name()
    }
    fn len(&self) -> io::Result<u64> {
        (**self).len()
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        (**self).read_exact_at(offset, buf)
    }
    fn mapping(&self) -> Option<&Arc<Mapping>> {
        (**self).mapping()
    }
}

impl<S: Storage + ?Sized> Storage for Box<S> {
    fn name(&self) -> &Path {
        (**self).name()
    }
    fn len(&self) -> io::Result<u64> {
        (**self).len()
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        (**self).read_exact_at(offset, buf)
    }
    fn mapping(&self) -> Option<&Arc<Mapping>> {
        (**self).mapping()
    }
}
