//! Checks on output paths: an output (a store, an image) is written to a temporary file beside
//! its path and renamed over it, which would turn a device, a FIFO or a socket named as the
//! output into a regular file. So an output path must not exist, or be a regular file (a
//! symbolic link is followed: one to a regular file, or a dangling one, is fine), and its
//! directory must exist.

use std::fmt;
use std::fs::{self, FileType};
use std::io;
use std::path::{Path, PathBuf};

/// What kind of file `ft` is, as a message says it: "a regular file", "a directory", "a FIFO",
/// "a character device", …
pub fn file_kind(ft: &FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_file() {
        "a regular file"
    } else if ft.is_dir() {
        "a directory"
    } else if ft.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

/// Why a path cannot take an output.
#[derive(Debug)]
pub enum OutputProblem {
    /// The directory the output would go to does not exist.
    NoDirectory(PathBuf),
    /// The path exists and is not a regular file (its kind, from [`file_kind`]).
    NotRegular(&'static str),
    /// The path could not be examined (e.g. permission denied on its directory).
    Stat(io::Error),
}

impl fmt::Display for OutputProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputProblem::NoDirectory(dir) => {
                write!(f, "directory {} does not exist (os error 2)", dir.display())
            }
            OutputProblem::NotRegular(kind) => write!(
                f,
                "it is {kind}, not a regular file (outputs replace only regular files)"
            ),
            OutputProblem::Stat(e) => write!(f, "{e}"),
        }
    }
}

/// An output path that cannot be written: `{path}: cannot write the {what}: {problem}`.
#[derive(Debug)]
pub struct OutputError {
    pub path: PathBuf,
    /// What the output is ("store", "image", ".npy image").
    pub what: String,
    pub problem: OutputProblem,
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.without_path())
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.problem {
            OutputProblem::Stat(e) => Some(e),
            _ => None,
        }
    }
}

impl OutputError {
    /// The message without the path, for errors that print the path themselves.
    pub fn without_path(&self) -> String {
        format!("cannot write the {}: {}", self.what, self.problem)
    }

    /// As an `io::Error` (without the path), for error types that wrap one with the path.
    pub fn into_io(self) -> io::Error {
        let kind = match &self.problem {
            OutputProblem::NoDirectory(_) => io::ErrorKind::NotFound,
            OutputProblem::NotRegular(_) => io::ErrorKind::InvalidInput,
            OutputProblem::Stat(e) => e.kind(),
        };
        io::Error::new(kind, self.without_path())
    }
}

/// Checks that `path` can take an output (the `what`, for the message): its directory exists,
/// and the path does not exist or is a regular file (after following symbolic links).
pub fn check_output(path: &Path, what: &str) -> Result<(), OutputError> {
    let err = |problem| OutputError {
        path: path.to_path_buf(),
        what: what.to_string(),
        problem,
    };
    match fs::metadata(path) {
        Ok(m) if m.is_file() => return Ok(()),
        Ok(m) => return Err(err(OutputProblem::NotRegular(file_kind(&m.file_type())))),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(err(OutputProblem::Stat(e))),
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(err(OutputProblem::NoDirectory(dir.to_path_buf())));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_and_new_paths_pass() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("a.bcs");
        check_output(&f, "store").unwrap();
        fs::write(&f, b"x").unwrap();
        check_output(&f, "store").unwrap();
    }

    #[test]
    fn special_files_and_missing_directories_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let e = check_output(d.path(), "store").unwrap_err();
        assert!(e.to_string().contains("it is a directory"), "{e}");
        let e = check_output(Path::new("/dev/null"), "image").unwrap_err();
        assert_eq!(
            e.to_string(),
            "/dev/null: cannot write the image: it is a character device, not a regular file \
             (outputs replace only regular files)"
        );
        let missing = d.path().join("no/such/x.png");
        let e = check_output(&missing, "image").unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        assert_eq!(e.into_io().kind(), io::ErrorKind::NotFound);
    }

    #[cfg(unix)]
    #[test]
    fn a_link_to_a_device_is_refused_and_a_dangling_link_is_not() {
        let d = tempfile::tempdir().unwrap();
        let link = d.path().join("null.png");
        std::os::unix::fs::symlink("/dev/null", &link).unwrap();
        let e = check_output(&link, "image").unwrap_err();
        assert!(e.to_string().contains("character device"), "{e}");
        let dangling = d.path().join("dangling.png");
        std::os::unix::fs::symlink(d.path().join("nothing"), &dangling).unwrap();
        check_output(&dangling, "image").unwrap();
    }
}
