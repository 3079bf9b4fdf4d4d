//! [`AtomicFile`]: the one way brickcast writes a file (or a directory) that must appear whole
//! or not at all — stores, images, animations, exports and benchmark results.
//!
//! The bytes go to a temporary file in the destination's own directory (named
//! `.NAME.XXXXXX.locked.partial`, so a rename cannot cross file systems); [`AtomicFile::commit`]
//! flushes and fsyncs it, gives it the permissions a newly created file would have under the
//! user's umask (`0666 & !umask`; temporary files are created `0600`), renames it over the
//! destination and fsyncs the directory, so that after a crash the destination is either the
//! old file or the whole new one. Dropped without a commit (an error, Ctrl-C, SIGTERM or
//! SIGHUP caught by the CLI), the temporary file is removed: nothing half-written is left
//! behind. [`AtomicFile::create_dir`] does the same for a directory written file by file (an
//! OME-Zarr export): a temporary directory of the same name form, `0777 & !umask` on commit,
//! renamed into place.
//!
//! # Leftovers of a killed writer
//!
//! A writer that cannot run its clean-up (SIGKILL, a crash, a power cut) leaves its temporary
//! behind. So the writer holds an advisory lock (`flock(2)`, exclusive) on its temporary —
//! the file itself, or the directory — from the moment it exists until it is renamed or
//! removed, and the kernel drops that lock when the process ends, however it ends. Before
//! creating its own temporary, [`AtomicFile::create`] (and `create_dir`) removes the
//! leftovers of its destination: every `.NAME.XXXXXX.locked.partial` (file or directory, with
//! `NAME` the destination's file name and `XXXXXX` six letters or digits) in the same directory
//! on which it can take that lock at once, that is, whose writer is gone
//! ([`remove_stale_partials`]). A running writer's temporary is never removed, whichever
//! process, PID namespace or container it runs in: its lock is held. A writer takes its lock
//! right after creating the temporary and then checks that the name still leads to the file it
//! locked, so a clean-up between the two cannot take a new writer's temporary either (the
//! writer then starts again with a new name). Only this name form is ever removed: other
//! hidden files, temporaries of other outputs and those written by builds before the lock
//! (`.NAME.XXXXXX.partial`) are left alone. Where the file system has no `flock` (some network
//! and FUSE file systems), nothing is locked and nothing is removed.
//!
//! Not guarded against: another process writing the destination at the same time (the last
//! rename wins), and file systems that do not honour `fsync` or `rename` atomically.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// What ends the name of every temporary, after `.NAME.` and six random letters or digits.
const SUFFIX: &str = ".locked.partial";
/// Random characters in a temporary's name.
const RANDOM: usize = 6;
/// Tries at a temporary that a concurrent clean-up removed before its lock was taken (one is
/// a coincidence already; each try has a new random name).
const TRIES: usize = 16;

/// A file (or directory) being written in place of `path`, appearing there only on
/// [`AtomicFile::commit`].
#[derive(Debug)]
pub struct AtomicFile {
    tmp: Temp,
    path: PathBuf,
    dir: PathBuf,
}

#[derive(Debug)]
enum Temp {
    /// A temporary file (locked through its own descriptor).
    File(tempfile::NamedTempFile),
    /// A temporary directory and the locked descriptor of it. Fields drop in order: the
    /// directory is removed while the lock is still held.
    Dir {
        dir: tempfile::TempDir,
        handle: fs::File,
    },
}

/// The directory a file at `path` goes in, and its file name.
fn split(path: &Path) -> (PathBuf, String) {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    (dir, name)
}

fn builder(prefix: &str) -> tempfile::Builder<'_, '_> {
    let mut b = tempfile::Builder::new();
    b.prefix(prefix).suffix(SUFFIX).rand_bytes(RANDOM);
    b
}

/// Takes the writer's lock on `file`, the temporary just created at `path`; `false` if the
/// name no longer leads to it (a concurrent clean-up removed it before the lock: start again).
/// A file system without `flock` leaves it unlocked (and its clean-ups remove nothing).
fn lock_ours(file: &fs::File, path: &Path) -> io::Result<bool> {
    if file.lock().is_err() {
        return Ok(true);
    }
    Ok(same_file(file, path))
}

/// Whether `path` (not followed if a link) is the file open as `file`.
#[cfg(unix)]
fn same_file(file: &fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::symlink_metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &fs::File, path: &Path) -> bool {
    fs::symlink_metadata(path).is_ok()
}

impl AtomicFile {
    /// Starts writing `path`: removes the leftovers of killed writers of `path`
    /// ([`remove_stale_partials`]) and creates the (locked) temporary file beside it.
    pub fn create(path: &Path) -> io::Result<AtomicFile> {
        let (dir, name) = split(path);
        remove_stale_partials(path);
        let prefix = format!(".{name}.");
        for _ in 0..TRIES {
            let tmp = builder(&prefix).tempfile_in(&dir)?;
            if lock_ours(tmp.as_file(), tmp.path())? {
                return Ok(AtomicFile {
                    tmp: Temp::File(tmp),
                    path: path.to_path_buf(),
                    dir,
                });
            }
            // Not ours to remove any more (the name may be someone else's by now).
            let _ = tmp.keep();
        }
        Err(io::Error::other(format!(
            "{}: no temporary file could be kept beside it",
            path.display()
        )))
    }

    /// Starts writing the directory `path` (which must not exist when committed): removes the
    /// leftovers of killed writers of `path` and creates the (locked) temporary directory
    /// beside it, to be filled through [`AtomicFile::temp_path`].
    pub fn create_dir(path: &Path) -> io::Result<AtomicFile> {
        let (dir, name) = split(path);
        remove_stale_partials(path);
        let prefix = format!(".{name}.");
        for _ in 0..TRIES {
            let tmp = builder(&prefix).tempdir_in(&dir)?;
            let handle = match fs::File::open(tmp.path()) {
                Ok(h) => h,
                Err(e) if e.kind() == io::ErrorKind::NotFound => {
                    let _ = tmp.keep();
                    continue;
                }
                Err(e) => return Err(e),
            };
            if lock_ours(&handle, tmp.path())? {
                return Ok(AtomicFile {
                    tmp: Temp::Dir { dir: tmp, handle },
                    path: path.to_path_buf(),
                    dir,
                });
            }
            let _ = tmp.keep();
        }
        Err(io::Error::other(format!(
            "{}: no temporary directory could be kept beside it",
            path.display()
        )))
    }

    /// The temporary file, to write into (through a `BufWriter`, or positioned writes); for a
    /// directory, the open directory.
    pub fn file(&self) -> &fs::File {
        match &self.tmp {
            Temp::File(t) => t.as_file(),
            Temp::Dir { handle, .. } => handle,
        }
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

    /// The temporary's own path (for a program that writes it by name, such as ffmpeg, or the
    /// files of a directory).
    pub fn temp_path(&self) -> &Path {
        match &self.tmp {
            Temp::File(t) => t.path(),
            Temp::Dir { dir, .. } => dir.path(),
        }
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
        let file = self.file();
        let is_dir = matches!(self.tmp, Temp::Dir { .. });
        if is_dir {
            // Best effort: some file systems refuse to fsync a directory.
            let _ = file.sync_all();
        } else {
            file.sync_all().map_err(&io_err)?;
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = creation_mode(if is_dir { 0o777 } else { 0o666 });
            file.set_permissions(fs::Permissions::from_mode(mode))
                .map_err(&io_err)?;
        }
        before_rename()?;
        match self.tmp {
            Temp::File(t) => {
                t.persist(&self.path).map_err(|e| io_err(e.error))?;
            }
            Temp::Dir { dir, handle } => {
                let tmp = dir.keep();
                if let Err(e) = fs::rename(&tmp, &self.path) {
                    let _ = fs::remove_dir_all(&tmp);
                    return Err(io_err(e));
                }
                drop(handle);
            }
        }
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

/// Removes the temporaries that killed writers of `path` left beside it: each
/// `.NAME.XXXXXX.locked.partial` file or directory whose writer's lock can be taken at once
/// (the module documentation gives the rule and why it never takes a running writer's).
/// Best effort: what cannot be read, locked or removed stays. Returns how many were removed.
/// [`AtomicFile::create`] and [`AtomicFile::create_dir`] call it; a writer that creates its
/// temporaries otherwise may call it too.
pub fn remove_stale_partials(path: &Path) -> usize {
    #[cfg(unix)]
    {
        let (dir, name) = split(path);
        let prefix = format!(".{name}.");
        let Ok(entries) = fs::read_dir(&dir) else {
            return 0;
        };
        let mut removed = 0;
        for e in entries.flatten() {
            let n = e.file_name();
            let n = n.to_string_lossy();
            let Some(random) = n.strip_prefix(&prefix).and_then(|r| r.strip_suffix(SUFFIX)) else {
                continue;
            };
            if random.len() != RANDOM || !random.bytes().all(|b| b.is_ascii_alphanumeric()) {
                continue;
            }
            if remove_if_unlocked(&e.path()) {
                removed += 1;
            }
        }
        removed
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        0
    }
}

/// Removes the file or directory `p` if no process holds its lock (links, FIFOs and other
/// special files are left alone and never opened for reading).
#[cfg(unix)]
fn remove_if_unlocked(p: &Path) -> bool {
    use std::os::unix::fs::OpenOptionsExt;
    let Ok(m) = fs::symlink_metadata(p) else {
        return false;
    };
    if !(m.is_file() || m.is_dir()) {
        return false;
    }
    let Ok(f) = fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(p)
    else {
        return false;
    };
    // Held: a writer is at work. An error: no locks here, so no way to tell.
    if f.try_lock().is_err() || !same_file(&f, p) {
        return false;
    }
    let gone = match fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => fs::remove_dir_all(p),
        Ok(_) => fs::remove_file(p),
        Err(e) => Err(e),
    };
    // The lock is dropped with `f`, after the removal.
    drop(f);
    gone.is_ok()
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

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_directory_appears_whole_on_commit_and_never_otherwise() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.zarr");
        let d = AtomicFile::create_dir(&path).unwrap();
        std::fs::write(d.temp_path().join("zarr.json"), b"{}").unwrap();
        assert!(!path.exists());
        d.commit().unwrap();
        assert_eq!(std::fs::read(path.join("zarr.json")).unwrap(), b"{}");
        assert_eq!(names(dir.path()), ["out.zarr"]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, creation_mode(0o777));
        }
        let other = dir.path().join("other.zarr");
        let d = AtomicFile::create_dir(&other).unwrap();
        std::fs::create_dir(d.temp_path().join("0")).unwrap();
        std::fs::write(d.temp_path().join("0/zarr.json"), b"{}").unwrap();
        drop(d);
        assert_eq!(names(dir.path()), ["out.zarr"]);
    }

    /// Leftovers of killed writers of the same output go; a running writer's temporary (its
    /// lock held), other outputs' temporaries, other names and links stay.
    #[cfg(unix)]
    #[test]
    fn only_unlocked_leftovers_of_the_same_output_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let path = d.join("out.bcs");
        // A running writer: another open file description holds the lock.
        let live = AtomicFile::create(&path).unwrap();
        live.file().write_all(b"live").unwrap();
        let live_dir = AtomicFile::create_dir(&path).unwrap();
        // Then what SIGKILL leaves: a temporary of each kind, nobody holding its lock.
        std::fs::write(d.join(".out.bcs.aB3dE9.locked.partial"), b"dead").unwrap();
        std::fs::create_dir(d.join(".out.bcs.Zz0000.locked.partial")).unwrap();
        std::fs::write(d.join(".out.bcs.Zz0000.locked.partial/0"), b"dead").unwrap();
        let keep = [
            ".out.bcs.abc123.partial",          // an older build's name form
            ".out.bcs.abc123.locked.partial.x", // not the name form
            ".out.bcs.ab.locked.partial",       // not six characters
            ".out.bcs.x.abc123.locked.partial", // out.bcs.x's
            ".other.bcs.abc123.locked.partial", // another output's
            "out.bcs.abc123.locked.partial",    // not hidden
        ];
        for k in keep {
            std::fs::write(d.join(k), b"keep").unwrap();
        }
        std::os::unix::fs::symlink(d.join("nowhere"), d.join(".out.bcs.lnk123.locked.partial"))
            .unwrap();
        assert_eq!(remove_stale_partials(&path), 2);
        let mut want: Vec<String> = keep.iter().map(|s| s.to_string()).collect();
        want.push(".out.bcs.lnk123.locked.partial".into());
        for t in [live.temp_path(), live_dir.temp_path()] {
            want.push(t.file_name().unwrap().to_string_lossy().into_owned());
        }
        want.sort();
        assert_eq!(names(d), want);
        // The next writer removes nothing of theirs either, and both still commit.
        let next = AtomicFile::create(&path).unwrap();
        assert!(live.temp_path().exists() && live_dir.temp_path().exists());
        drop(next);
        live.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"live");
        // Once its writer is gone (dropped here without its clean-up), a leftover goes too.
        let path2 = d.join("two.bcs");
        let orphan = AtomicFile::create(&path2).unwrap();
        let orphan_path = orphan.temp_path().to_path_buf();
        let Temp::File(t) = orphan.tmp else {
            unreachable!()
        };
        let _ = t.keep().unwrap();
        assert!(orphan_path.exists());
        AtomicFile::write_all_and_commit(&path2, b"2").unwrap();
        assert!(!orphan_path.exists());
        drop(live_dir);
    }
}
