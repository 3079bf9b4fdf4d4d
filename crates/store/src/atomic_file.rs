//! [`AtomicFile`]: the one way brickcast writes a file that must appear whole or not at all —
//! stores, images, animations, exports' files and benchmark results.
//!
//! The bytes go to a temporary file in the destination's own directory (named
//! `.NAME.XXXXXX.partial`, so a rename cannot cross file systems); [`AtomicFile::commit`]
//! flushes and fsyncs it, gives it the permissions a newly created file would have under the
//! user's umask (`0666 & !umask`; temporary files are created `0600`), renames it over the
//! destination and fsyncs the directory, so that after a crash the destination is either the
//! old file or the whole new one. Dropped without a commit (an error, Ctrl-C), the temporary
//! file is removed: nothing half-written is left behind.
//!
//! Not guarded against: another process writing the destination at the same time (the last
//! rename wins), and file systems that do not honour `fsync` or `rename` atomically.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file being written in place of `path`, appearing there only on [`AtomicFile::commit`].
#[derive(Debug)]
pub struct AtomicFile {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
    dir: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path`: creates the temporary file beside it.
    pub fn create(path: &Path) -> io::Result<AtomicFile> {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "output".into());
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".partial")
            .tempfile_in(&dir)?;
        Ok(AtomicFile {
            tmp,
            path: path.to_path_buf(),
            dir,
        })
    }

    /// The temporary file, to write into (through a `BufWriter`, or positioned writes).
    pub fn file(&self) -> &fs::File {
        self.tmp.as_file()
    }

    /// Where the file will appear.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes all of `bytes`, then [`AtomicFile::commit`]s.
    pub fn write_all_and_commit(path: &Path, bytes: &[u8]) -> io::Result<()> {
        let f = AtomicFile::create(path)?;
        {
            let mut w = BufWriter::new(f.file());
            w.write_all(bytes)?;
            w.flush()?;
        }
        f.commit()
    }

    /// The temporary file's own path (for a program that writes it by name, such as ffmpeg).
    pub fn temp_path(&self) -> &Path {
        self.tmp.path()
    }

    /// Makes the file appear at its path: fsync, the umask's permissions, rename, fsync of the
    /// directory. `before_rename` runs last before the rename (a final check of the
    /// destination, a last chance to cancel); its error, or an I/O error (through `io_err`),
    /// leaves nothing behind.
    pub fn commit_with<E>(
        self,
        before_rename: impl FnOnce() -> Result<(), E>,
        io_err: impl Fn(io::Error) -> E,
    ) -> Result<(), E> {
        let file = self.tmp.as_file();
        file.sync_all().map_err(&io_err)?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            file.set_permissions(fs::Permissions::from_mode(creation_mode(0o666)))
                .map_err(&io_err)?;
        }
        before_rename()?;
        self.tmp.persist(&self.path).map_err(|e| io_err(e.error))?;
        // The rename is durable once the directory is: best effort (some file systems refuse
        // to open or fsync a directory).
        if let Ok(d) = fs::File::open(&self.dir) {
            let _ = d.sync_all();
        }
        Ok(())
    }

    /// [`AtomicFile::commit_with`] and no last check.
    pub fn commit(self) -> io::Result<()> {
        self.commit_with(|| Ok(()), |e| e)
    }
}

/// The permissions a file or directory created with `requested` (`0o666` for files, `0o777`
/// for directories) gets under this process's umask. The umask is read from
/// `/proc/self/status` (Linux 4.7 and later) rather than set and restored with `umask(2)`,
/// which would race with other threads creating files; where it cannot be read, the common
/// `022` is assumed.
pub fn creation_mode(requested: u32) -> u32 {
    requested & !umask().unwrap_or(0o022)
}

fn umask() -> Option<u32> {
    let status = fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("Umask:"))?;
    u32::from_str_radix(line["Umask:".len()..].trim(), 8).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_appears_whole_on_commit_and_never_otherwise() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        std::fs::write(&path, b"old").unwrap();
        let f = AtomicFile::create(&path).unwrap();
        f.file().write_all(b"new bytes").unwrap();
        // Not yet: the old file is there, the new one is a hidden partial file.
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        f.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new bytes");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out.bin")]);
        // Dropped, or refused at the last check: nothing is left and the old file stays.
        drop(AtomicFile::create(&path).unwrap());
        let f = AtomicFile::create(&path).unwrap();
        f.file().write_all(b"never").unwrap();
        let refused = f.commit_with(|| Err(io::Error::other("cancelled")), |e| e);
        assert!(refused.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"new bytes");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[cfg(unix)]
    #[test]
    fn a_committed_file_has_the_umasks_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.bin");
        AtomicFile::write_all_and_commit(&path, b"x").unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, creation_mode(0o666));
        // What the kernel would give a plain new file.
        let plain = dir.path().join("plain.bin");
        std::fs::write(&plain, b"x").unwrap();
        let want = std::fs::metadata(&plain).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, want);
    }
}
