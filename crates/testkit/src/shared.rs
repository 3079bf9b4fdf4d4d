//! The shared data sets: `shared/data` beside the workspace (`../shared/data` from its root),
//! with `volumes.json` listing raw volumes. They are not part of the repository, so a test
//! that needs them skips when they are absent — printing a `skipped: …` line — except under CI
//! (the environment variable `CI` set to anything non-empty), where a missing data set fails
//! the test: a CI run must never pass without having run it.
//!
//! Every test that needs the shared data goes through [`shared_data_or_skip`],
//! [`shared_files_or_skip`] or [`shared_datasets_or_skip`].

use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use brickcast_store::{VolumeMeta, VoxelType};

use crate::volume::RawVolume;

/// The environment variable that marks a CI run.
pub const CI_VAR: &str = "CI";

/// The file that marks the shared data directory.
pub const INDEX_FILE: &str = "volumes.json";

/// Where the shared data directory is expected: `shared/data` beside the workspace root
/// (whether or not it exists).
pub fn shared_data_dir() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")); // <root>/crates/testkit
    let root = manifest
        .parent()
        .and_then(Path::parent)
        .expect("the testkit lives at <workspace>/crates/testkit");
    match root.parent() {
        Some(beside) => beside.join("shared").join("data"),
        None => root.join("..").join("shared").join("data"),
    }
}

/// The shared data directory, when it holds `volumes.json`. Otherwise: under CI, panics
/// naming `test` and the missing path; elsewhere prints `skipped: …` and returns `None`.
pub fn shared_data_or_skip(test: &str) -> Option<PathBuf> {
    shared_files_or_skip(test, &[])
}

/// [`shared_data_or_skip`] that also requires each of `files` (paths relative to the shared
/// data directory).
pub fn shared_files_or_skip(test: &str, files: &[&str]) -> Option<PathBuf> {
    locate(
        test,
        &shared_data_dir(),
        files,
        under_ci(std::env::var_os(CI_VAR).as_deref()),
    )
}

/// The data sets of `volumes.json`, or `None` (after printing why) where
/// [`shared_data_or_skip`] skips. A `volumes.json` that is present but unreadable, or that
/// names a missing file, fails the test (under CI or not).
pub fn shared_datasets_or_skip(test: &str) -> Option<Vec<Dataset>> {
    let dir = shared_data_or_skip(test)?;
    Some(datasets_in(&dir).unwrap_or_else(|e| panic!("{test}: {e}")))
}

/// Whether a value of `CI` marks a CI run: set and non-empty.
fn under_ci(value: Option<&OsStr>) -> bool {
    value.is_some_and(|v| !v.is_empty())
}

/// `dir` when it holds `volumes.json` and each of `files`; else the first missing path fails
/// the test when `ci`, or is printed as the reason for skipping.
fn locate(test: &str, dir: &Path, files: &[&str], ci: bool) -> Option<PathBuf> {
    let missing = std::iter::once(INDEX_FILE)
        .chain(files.iter().copied())
        .map(|f| dir.join(f))
        .find(|p| !p.is_file());
    let Some(missing) = missing else {
        return Some(dir.to_path_buf());
    };
    if ci {
        panic!(
            "{test}: needs the shared data sets, but {} is missing; under CI (the environment \
             variable {CI_VAR} is set) a missing data set fails the test instead of skipping it: \
             provide shared/data beside the workspace, or unset {CI_VAR}",
            missing.display()
        );
    }
    eprintln!(
        "skipped: {test}: {} not found (the shared data sets are absent)",
        missing.display()
    );
    None
}

/// One entry of `volumes.json`: a raw little-endian volume.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The file name up to its first `_` (e.g. `cthead` for `cthead_256x256x113_uint16.raw`).
    pub name: String,
    pub file: PathBuf,
    pub dims: [u64; 3],
    pub voxel_type: VoxelType,
    pub spacing: [f64; 3],
}

impl Dataset {
    /// The volume's meta (origin 0).
    pub fn meta(&self) -> VolumeMeta {
        VolumeMeta {
            dims: self.dims,
            voxel_type: self.voxel_type,
            spacing: self.spacing,
            origin: [0.0; 3],
        }
    }

    /// Reads the volume; panics when the file cannot be read or its size does not match.
    pub fn load(&self) -> RawVolume {
        let bytes = std::fs::read(&self.file)
            .unwrap_or_else(|e| panic!("reading {}: {e}", self.file.display()));
        let want = self.dims.iter().product::<u64>() * self.voxel_type.size() as u64;
        assert_eq!(
            bytes.len() as u64,
            want,
            "{}: {} bytes, but {:?} {} voxels need {want}",
            self.file.display(),
            bytes.len(),
            self.dims,
            self.voxel_type
        );
        RawVolume::new(self.meta(), bytes)
    }
}

/// The data sets listed in `dir/volumes.json`, or what is wrong with it.
pub fn datasets_in(dir: &Path) -> Result<Vec<Dataset>, String> {
    let index = dir.join(INDEX_FILE);
    let fail = |what: String| format!("{}: {what}", index.display());
    let text = std::fs::read_to_string(&index).map_err(|e| fail(e.to_string()))?;
    let json: serde_json::Value = serde_json::from_str(&text).map_err(|e| fail(e.to_string()))?;
    let entries = json.as_array().ok_or_else(|| fail("not an array".into()))?;
    let mut out = Vec::new();
    for e in entries {
        let file = e["file"]
            .as_str()
            .ok_or_else(|| fail("an entry without \"file\"".into()))?;
        let arr3 = |key: &str| -> Result<[f64; 3], String> {
            let a = e[key]
                .as_array()
                .ok_or_else(|| fail(format!("{file}: no {key}")))?;
            let v: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
            v.try_into()
                .map_err(|_| fail(format!("{file}: {key} needs three numbers")))
        };
        let dims = arr3("dims")?.map(|d| d as u64);
        let spacing = arr3("spacing")?;
        let voxel_type: VoxelType = e["dtype"]
            .as_str()
            .ok_or_else(|| fail(format!("{file}: no dtype")))?
            .parse()
            .map_err(|e| fail(format!("{file}: {e}")))?;
        if e["byteorder"].as_str().is_some_and(|b| b != "little") {
            return Err(fail(format!(
                "{file}: only little-endian raw files are supported"
            )));
        }
        let path = dir.join(file);
        if !path.is_file() {
            return Err(fail(format!("lists {file}, which is missing")));
        }
        let name = Path::new(file)
            .file_stem()
            .map(|s| {
                s.to_string_lossy()
                    .split('_')
                    .next()
                    .unwrap_or("")
                    .to_string()
            })
            .unwrap_or_default();
        out.push(Dataset {
            name,
            file: path,
            dims,
            voxel_type,
            spacing,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsString;
    use std::panic::{catch_unwind, AssertUnwindSafe};

    fn panic_message(f: impl FnOnce() -> Option<PathBuf>) -> Option<String> {
        let p = catch_unwind(AssertUnwindSafe(f)).err()?;
        Some(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default(),
        )
    }

    #[test]
    fn ci_is_any_non_empty_value() {
        assert!(!under_ci(None));
        assert!(!under_ci(Some(OsStr::new(""))));
        assert!(under_ci(Some(OsStr::new("1"))));
        assert!(under_ci(Some(OsStr::new("true"))));
        assert!(under_ci(Some(&OsString::from("yes"))));
    }

    #[test]
    fn missing_data_skips_outside_ci_and_fails_under_ci() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("no-such-data");
        assert_eq!(locate("t", &dir, &[], false), None);
        let msg = panic_message(|| locate("the_test", &dir, &[], true))
            .expect("under CI, missing shared data must fail the test");
        assert!(msg.contains("the_test"), "{msg}");
        assert!(
            msg.contains(&dir.join(INDEX_FILE).display().to_string()),
            "{msg}"
        );
        assert!(msg.contains("CI"), "{msg}");
    }

    #[test]
    fn present_data_is_found_and_each_required_file_checked() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        std::fs::write(dir.join(INDEX_FILE), "[]").unwrap();
        for ci in [false, true] {
            assert_eq!(locate("t", dir, &[], ci), Some(dir.to_path_buf()));
        }
        let files = ["raw/a.raw"];
        assert_eq!(locate("t", dir, &files, false), None);
        let msg = panic_message(|| locate("t", dir, &files, true)).expect("a missing file fails");
        assert!(msg.contains("a.raw"), "{msg}");
        std::fs::create_dir(dir.join("raw")).unwrap();
        std::fs::write(dir.join("raw/a.raw"), [0u8; 4]).unwrap();
        assert_eq!(locate("t", dir, &files, true), Some(dir.to_path_buf()));
    }

    #[test]
    fn the_expected_place_is_beside_the_workspace() {
        let dir = shared_data_dir();
        assert!(dir.ends_with("shared/data"), "{}", dir.display());
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let root = root.canonicalize().unwrap();
        assert_eq!(
            dir.parent().unwrap().parent().unwrap(),
            root.parent().unwrap()
        );
    }

    #[test]
    fn volumes_json_is_parsed_and_checked() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let entry = r#"{"file": "blob_3x2x2_uint16.raw", "dims": [3, 2, 2], "dtype": "u16",
                        "spacing": [1, 1, 2.5], "byteorder": "little"}"#;
        std::fs::write(dir.join(INDEX_FILE), format!("[{entry}]")).unwrap();
        let e = datasets_in(dir).unwrap_err();
        assert!(
            e.contains("blob_3x2x2_uint16.raw") && e.contains("missing"),
            "{e}"
        );
        let bytes: Vec<u8> = (0..12u16).flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(dir.join("blob_3x2x2_uint16.raw"), &bytes).unwrap();
        let sets = datasets_in(dir).unwrap();
        assert_eq!(sets.len(), 1);
        let d = &sets[0];
        assert_eq!(d.name, "blob");
        assert_eq!(
            (d.dims, d.voxel_type, d.spacing),
            ([3, 2, 2], VoxelType::U16, [1.0, 1.0, 2.5])
        );
        let v = d.load();
        assert_eq!(v.bytes, bytes);
        assert_eq!(v.at([2, 1, 1]), 11.0);
        std::fs::write(dir.join(INDEX_FILE), "{}").unwrap();
        assert!(datasets_in(dir).unwrap_err().contains("not an array"));
    }
}
