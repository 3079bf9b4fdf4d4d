//! Writing result files: checked before a benchmark starts, and written whole or not at all.

use std::path::Path;

use crate::BenchError;

/// Checks, before any measurement, that `path` can be written: its directory exists and it
/// is not itself a directory.
pub(crate) fn check_output(path: &Path, what: &'static str) -> Result<(), BenchError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let why = if !dir.is_dir() {
        format!("directory {} does not exist", dir.display())
    } else if path.is_dir() {
        "it is a directory".into()
    } else {
        return Ok(());
    };
    Err(BenchError::Output {
        path: path.to_path_buf(),
        what,
        why,
    })
}

/// Writes `bytes` to a temporary file beside `path` (`.NAME.*.partial`) and renames it into
/// place with mode 0644, as the store and image writers do, so a failed write leaves the old
/// file (or none) behind.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), BenchError> {
    brickcast_store::AtomicFile::write_all_and_commit(path, bytes).map_err(BenchError::io(path))
}

/// Writes `rows` as pretty JSON (one trailing newline).
pub(crate) fn write_json<T: serde::Serialize + ?Sized>(
    path: &Path,
    rows: &T,
) -> Result<(), BenchError> {
    let json = serde_json::to_string_pretty(rows).map_err(|e| BenchError::Io {
        path: path.to_path_buf(),
        source: e.into(),
    })?;
    write_file(path, (json + "\n").as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_checked_and_replaced_whole() {
        let d = tempfile::tempdir().unwrap();
        let missing = d.path().join("no/such/dir/rows.json");
        let e = check_output(&missing, "rows").unwrap_err().to_string();
        assert!(e.contains("does not exist"), "{e}");
        let e = check_output(d.path(), "rows").unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        let p = d.path().join("rows.json");
        check_output(&p, "rows").unwrap();
        write_json(&p, &[1, 2]).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "[\n  1,\n  2\n]\n");
        write_file(&p, b"x").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"x");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, brickcast_store::creation_mode(0o666));
        }
        // Only the file itself is left: no temporary files.
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
        assert!(write_file(&missing, b"x").is_err());
    }
}
