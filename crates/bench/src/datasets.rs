//! The benchmark volumes: where the shared data lives, which volumes it holds, and the stores
//! the benchmarks render.
//!
//! A volume is named either `phantomN` (a generated N³ `u8` head phantom; `phantomN-u16`
//! and the like for other voxel types) or by the prefix of a file of the shared data's
//! `volumes.json` before its first `_` (`cthead` for `raw/cthead_256x256x113_uint16.raw`,
//! `embryo`, `mni152`, …). [`DataDir::locate`] is the one place that looks for the shared data.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use brickcast_store::input::{self, RawOptions};
use brickcast_store::{
    write_store_file, BrickGrid, Header, Levels, Phantom, Store, VolumeSource, VoxelType,
    WriteOptions, DEFAULT_BRICK, DEFAULT_HALO,
};
use serde::Deserialize;

use crate::error::from_write;
use crate::BenchError;

/// Where the shared data is looked for when none is given, relative to the working directory
/// (a checkout sits beside `shared/`, or one level deeper in a worktree).
pub const DATA_SEARCH: [&str; 2] = ["../shared/data", "../../shared/data"];

/// One entry of `volumes.json`: a headerless raw volume under the data directory.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct VolumeEntry {
    /// Path relative to the data directory, e.g. `raw/cthead_256x256x113_uint16.raw`.
    pub file: String,
    pub dims: [u64; 3],
    /// `uint8`, `uint16`, `int16` or `float32` (any name [`VoxelType`] parses).
    pub dtype: String,
    pub spacing: [f64; 3],
    /// `little` (the default) or `big`.
    #[serde(default)]
    pub byteorder: Option<String>,
}

impl VolumeEntry {
    /// The volume's benchmark name: its file name up to the first `_`.
    pub fn name(&self) -> &str {
        let base = self.file.rsplit('/').next().unwrap_or(&self.file);
        base.split('_').next().unwrap_or(base)
    }
}

/// The shared data directory: `volumes.json` and the raw files it lists.
#[derive(Clone, Debug)]
pub struct DataDir {
    root: PathBuf,
    volumes: Vec<VolumeEntry>,
}

impl DataDir {
    /// Reads `root/volumes.json`.
    pub fn open(root: &Path) -> Result<DataDir, BenchError> {
        let list = root.join("volumes.json");
        if !list.is_file() {
            return Err(BenchError::NotDataDir {
                path: root.to_path_buf(),
            });
        }
        let text = std::fs::read_to_string(&list).map_err(BenchError::io(&list))?;
        let volumes = serde_json::from_str(&text).map_err(|e| BenchError::Volumes {
            path: list.clone(),
            what: format!("not a list of volumes: {e}"),
        })?;
        Ok(DataDir {
            root: root.to_path_buf(),
            volumes,
        })
    }

    /// `explicit` if given (it must hold `volumes.json`), else the first of [`DATA_SEARCH`]
    /// that holds one; `None` when there is none.
    pub fn locate(explicit: Option<&Path>) -> Result<Option<DataDir>, BenchError> {
        match explicit {
            Some(d) => DataDir::open(d).map(Some),
            None => DATA_SEARCH
                .iter()
                .map(Path::new)
                .find(|p| p.join("volumes.json").is_file())
                .map(DataDir::open)
                .transpose(),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn volumes(&self) -> &[VolumeEntry] {
        &self.volumes
    }

    /// The entry named `name` (see [`VolumeEntry::name`]).
    pub fn entry(&self, name: &str) -> Option<&VolumeEntry> {
        self.volumes.iter().find(|e| e.name() == name)
    }

    /// Opens the raw volume of `entry`.
    fn open_entry(&self, e: &VolumeEntry) -> Result<Box<dyn VolumeSource>, BenchError> {
        let bad = |what: String| BenchError::Volumes {
            path: self.root.join("volumes.json"),
            what: format!("{}: {what}", e.file),
        };
        let ty: VoxelType = e.dtype.parse().map_err(bad)?;
        let byte_order = match &e.byteorder {
            Some(b) => b.parse().map_err(bad)?,
            None => Default::default(),
        };
        let raw = RawOptions {
            dims: Some(e.dims),
            voxel_type: Some(ty),
            spacing: Some(e.spacing),
            byte_order,
        };
        Ok(Box::new(input::open_raw(&self.root.join(&e.file), &raw)?))
    }
}

/// A generated phantom's name: `phantomN` for `u8`, `phantomN-TYPE` otherwise.
pub fn phantom_name(size: u64, ty: VoxelType) -> String {
    if ty == VoxelType::U8 {
        format!("phantom{size}")
    } else {
        format!("phantom{size}-{ty}")
    }
}

/// The size and voxel type a `phantomN[-TYPE]` name asks for; `None` for other names.
pub fn phantom_spec(name: &str) -> Option<Result<(u64, VoxelType), BenchError>> {
    let rest = name.strip_prefix("phantom")?;
    let (n, ty) = match rest.split_once('-') {
        Some((n, t)) => (n, t.parse::<VoxelType>().ok()),
        None => (rest, Some(VoxelType::U8)),
    };
    Some(match (n.parse::<u64>(), ty) {
        (Ok(n), Some(ty)) if n > 0 => Ok((n, ty)),
        _ => Err(BenchError::UnknownVolume {
            name: name.into(),
            expected: "expected phantomN or phantomN-TYPE, e.g. phantom1024 or phantom256-u16"
                .into(),
        }),
    })
}

/// Opens the benchmark volume `name`: a generated phantom, or a volume of the shared data.
pub fn source(name: &str, data: Option<&DataDir>) -> Result<Box<dyn VolumeSource>, BenchError> {
    if let Some(spec) = phantom_spec(name) {
        let (n, ty) = spec?;
        return Ok(Box::new(Phantom::new([n; 3], ty, 1)));
    }
    let data = data.ok_or_else(|| BenchError::NoData {
        volume: name.into(),
    })?;
    match data.entry(name) {
        Some(e) => data.open_entry(e),
        None => Err(BenchError::UnknownVolume {
            name: name.into(),
            expected: format!(
                "phantomN, or one of {}'s volumes: {}",
                data.root.join("volumes.json").display(),
                data.volumes
                    .iter()
                    .map(VolumeEntry::name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }),
    }
}

/// Where the store of `name` with `brick`³ bricks lives in `dir`: `<name>.bcs` for the default
/// brick size, `<name>_k<K>.bcs` otherwise.
pub fn store_path(name: &str, brick: u32, dir: &Path) -> PathBuf {
    if brick == DEFAULT_BRICK {
        dir.join(format!("{name}.bcs"))
    } else {
        dir.join(format!("{name}_k{brick}.bcs"))
    }
}

/// The store of `name` with `brick`³ bricks (default halo) in `dir`: reused when a readable
/// store with that brick size is there, else written (with a note on standard error). Stops
/// with [`BenchError::Interrupted`], leaving no partial store, when `cancel` is set.
pub fn prepare_store(
    name: &str,
    brick: u32,
    dir: &Path,
    data: Option<&DataDir>,
    cancel: &AtomicBool,
) -> Result<PathBuf, BenchError> {
    let path = store_path(name, brick, dir);
    if let Ok(s) = Store::open(&path) {
        if s.header().brick == brick && s.level_count() == 1 {
            return Ok(path);
        }
    }
    let mut src = source(name, data)?;
    let t = Instant::now();
    eprintln!("preparing {} ...", path.display());
    // Level 0 only, as the paper's stores: the benchmarks measure full resolution.
    let opts = WriteOptions {
        brick,
        levels: Levels::Count(0),
        ..WriteOptions::default()
    };
    write_store_file(&path, &mut *src, opts, &mut |_, _| {}, cancel).map_err(from_write)?;
    eprintln!("  done in {:.1} s", t.elapsed().as_secs_f64());
    Ok(path)
}

/// The size in bytes of the store of `source` written with `opts`, from its geometry alone:
/// header and index, then every brick with its halo. Along each axis the bricks' padded
/// extents add up to the dimension plus two halos per brick, so the bricks hold
/// `Π (dims[a] + 2·halo·counts[a])` voxels together.
pub fn store_bytes(
    name: &str,
    source: &dyn VolumeSource,
    opts: WriteOptions,
) -> Result<u64, BenchError> {
    let m = source.meta();
    let geometry = |e| BenchError::Geometry {
        volume: name.into(),
        source: e,
    };
    let grid = BrickGrid::new(m.dims, opts.brick, opts.halo).map_err(geometry)?;
    let halo = opts.halo as u64;
    (0..3)
        .try_fold(m.voxel_type.size() as u64, |bytes, a| {
            let extent = halo
                .checked_mul(2 * grid.counts[a])?
                .checked_add(m.dims[a])?;
            bytes.checked_mul(extent)
        })
        .and_then(|b| b.checked_add(Header::data_offset_for(grid.brick_count())))
        .ok_or_else(|| {
            geometry(brickcast_store::GeometryError::Overflow(
                m.dims[0], m.dims[1], m.dims[2],
            ))
        })
}

/// [`store_bytes`] of the default-brick store of the benchmark volume `name`.
pub fn default_store_bytes(name: &str, data: Option<&DataDir>) -> Result<u64, BenchError> {
    let src = source(name, data)?;
    store_bytes(
        name,
        &*src,
        // Level 0 only, as the paper's stores: the benchmarks measure full resolution.
        WriteOptions {
            brick: DEFAULT_BRICK,
            halo: DEFAULT_HALO,
            levels: Levels::Count(0),
            ..WriteOptions::default()
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data_dir(json: &str) -> (tempfile::TempDir, Result<DataDir, BenchError>) {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("volumes.json"), json).unwrap();
        let r = DataDir::open(d.path());
        (d, r)
    }

    #[test]
    fn names() {
        assert_eq!(
            phantom_spec("phantom64").unwrap().unwrap(),
            (64, VoxelType::U8)
        );
        assert_eq!(
            phantom_spec("phantom32-u16").unwrap().unwrap(),
            (32, VoxelType::U16)
        );
        assert_eq!(phantom_name(32, VoxelType::U16), "phantom32-u16");
        assert_eq!(phantom_name(32, VoxelType::U8), "phantom32");
        for bad in ["phantom", "phantom0", "phantomx", "phantom8-u7"] {
            let e = phantom_spec(bad).unwrap().unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("phantomN"), "{e}");
        }
        assert!(phantom_spec("cthead").is_none());
        assert_eq!(
            store_path("a", DEFAULT_BRICK, Path::new("d")),
            Path::new("d/a.bcs")
        );
        assert_eq!(store_path("a", 8, Path::new("d")), Path::new("d/a_k8.bcs"));
    }

    #[test]
    fn volumes_json_entries_are_found_by_name_and_opened() {
        let (d, r) = data_dir(
            r#"[{"file": "raw/tiny_2x2x2_uint8.raw", "dims": [2, 2, 2], "dtype": "uint8",
                 "spacing": [1, 1, 2], "note": "ignored"}]"#,
        );
        let data = r.unwrap();
        std::fs::create_dir(d.path().join("raw")).unwrap();
        std::fs::write(d.path().join("raw/tiny_2x2x2_uint8.raw"), [0u8; 8]).unwrap();
        assert_eq!(data.entry("tiny").unwrap().dims, [2, 2, 2]);
        let src = source("tiny", Some(&data)).unwrap();
        assert_eq!(src.meta().spacing, [1.0, 1.0, 2.0]);
        let e = source("cthead", Some(&data)).err().unwrap().to_string();
        assert!(
            e.contains("unknown benchmark volume `cthead`") && e.contains("tiny"),
            "{e}"
        );
        let e = source("cthead", None).err().unwrap().to_string();
        assert!(e.contains("give --data"), "{e}");
    }

    /// Regression: a volumes.json entry with too few dims or spacings used to panic on
    /// indexing (`bench paper`); now it is an error naming the file, as are other malformations.
    #[test]
    fn malformed_volumes_json_is_an_error() {
        for (json, what) in [
            (
                r#"[{"file": "raw/a_1.raw", "dims": [2, 2], "dtype": "uint8", "spacing": [1, 1, 1]}]"#,
                "not a list of volumes",
            ),
            (
                r#"[{"file": "raw/a_1.raw", "dims": [2, 2, 2], "dtype": "uint8", "spacing": [1, 1]}]"#,
                "not a list of volumes",
            ),
            (
                r#"[{"file": "raw/a_1.raw", "dims": [2, 2, 2], "dtype": "uint8"}]"#,
                "spacing",
            ),
            (r#"{"file": 1}"#, "not a list of volumes"),
            ("not json", "not a list of volumes"),
        ] {
            let (_d, r) = data_dir(json);
            let e = r.unwrap_err().to_string();
            assert!(
                e.contains("volumes.json") && e.contains(what),
                "{json}: {e}"
            );
        }
        let (_d, r) = data_dir(
            r#"[{"file": "raw/a_1.raw", "dims": [2, 2, 2], "dtype": "uint7", "spacing": [1, 1, 1]}]"#,
        );
        let e = source("a", Some(&r.unwrap())).err().unwrap().to_string();
        assert!(e.contains("volumes.json") && e.contains("uint7"), "{e}");
        let d = tempfile::tempdir().unwrap();
        let e = DataDir::locate(Some(d.path())).unwrap_err().to_string();
        assert!(e.contains("no volumes.json"), "{e}");
    }

    #[test]
    fn store_bytes_match_the_written_store() {
        let d = tempfile::tempdir().unwrap();
        for (name, brick) in [("phantom40", 16), ("phantom33-u16", 32), ("phantom20", 4)] {
            let path = prepare_store(name, brick, d.path(), None, &AtomicBool::new(false)).unwrap();
            let src = source(name, None).unwrap();
            let opts = WriteOptions {
                brick,
                halo: DEFAULT_HALO,
                levels: Levels::Count(0),
                ..WriteOptions::default()
            };
            assert_eq!(
                store_bytes(name, &*src, opts).unwrap(),
                std::fs::metadata(&path).unwrap().len(),
                "{name} K={brick}"
            );
        }
        // A wider halo, written in memory.
        let opts = WriteOptions {
            brick: 8,
            halo: 2,
            levels: Levels::Count(0),
            ..WriteOptions::default()
        };
        let mut out = std::io::Cursor::new(Vec::new());
        let mut src = source("phantom21", None).unwrap();
        brickcast_store::write_store(
            &mut out,
            "p".as_ref(),
            &mut *src,
            opts,
            &mut |_, _| {},
            &AtomicBool::new(false),
        )
        .unwrap();
        assert_eq!(
            store_bytes("phantom21", &*src, opts).unwrap(),
            out.into_inner().len() as u64
        );
        // A store that is already there is reused, not rewritten.
        let p = store_path("phantom40", 16, d.path());
        let before = std::fs::metadata(&p).unwrap().modified().unwrap();
        prepare_store("phantom40", 16, d.path(), None, &AtomicBool::new(true)).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().modified().unwrap(), before);
    }

    #[test]
    fn a_cancelled_store_leaves_nothing_behind() {
        let d = tempfile::tempdir().unwrap();
        let e = prepare_store("phantom64", 16, d.path(), None, &AtomicBool::new(true));
        assert!(matches!(e, Err(BenchError::Interrupted)), "{e:?}");
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    }
}
