//! Zarr input beyond the store's own voxel types and codecs, and the hostile cases that once
//! aborted: int8, int32, uint32, int64, uint64, float16 and float64 arrays (v2 and v3)
//! converted by the one rule of `brickcast_store::sample`, numcodecs `zlib`, and chunk or
//! metadata files far larger than their array can need, or not regular files, refused naming
//! the file before anything is read from them.

use std::path::Path;
use std::sync::Arc;

use brickcast_formats::zarr::open_zarr;
use brickcast_formats::{open, InputOptions, RawOptions, VolumeSource};
use brickcast_store::sample::SampleType;
use brickcast_store::VoxelType;
use serde_json::{json, Value};
use zarrs::array::{data_type, Array, ArrayBuilder, ArrayBytes};
use zarrs::filesystem::FilesystemStore;

const SHAPE: [u64; 3] = [3, 5, 7]; // z, y, x
const N: usize = 3 * 5 * 7;

fn read_all(src: &mut dyn VolumeSource) -> Vec<u8> {
    let n = src.meta().slice_bytes();
    let mut out = vec![0u8; n * src.meta().dims[2] as usize];
    for s in out.chunks_exact_mut(n) {
        src.read_slice(s).expect("slice reads");
    }
    out
}

fn error_of(path: &Path, opts: &InputOptions) -> String {
    let e = match open(path, opts) {
        Err(e) => e.to_string(),
        Ok(mut src) => {
            let n = src.meta().slice_bytes();
            let mut buf = vec![0u8; n];
            let mut r = Ok(());
            for _ in 0..src.meta().dims[2] {
                r = src.read_slice(&mut buf);
                if r.is_err() {
                    break;
                }
            }
            match r {
                Err(e) => e.to_string(),
                Ok(()) => panic!("{} was accepted", path.display()),
            }
        }
    };
    assert!(!e.contains('\n'), "not one line: {e}");
    assert!(e.contains(&*path.to_string_lossy()), "names no file: {e}");
    e
}

fn f32_opts() -> InputOptions {
    InputOptions::from(RawOptions {
        voxel_type: Some(VoxelType::F32),
        ..RawOptions::default()
    })
}

/// A Zarr v2 array (metadata by hand, chunks through zarrs) of numpy dtype `dtype`, chunks of
/// 2×3×4, holding `bytes` (native order for zarrs to encode).
fn write_v2(root: &Path, dtype: &str, compressor: Value, bytes: Vec<u8>) {
    std::fs::create_dir_all(root).unwrap();
    let meta = json!({
        "zarr_format": 2, "shape": SHAPE, "chunks": [2, 3, 4], "dtype": dtype,
        "compressor": compressor, "fill_value": 0, "order": "C", "filters": null,
    });
    std::fs::write(root.join(".zarray"), meta.to_string()).unwrap();
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    let a = Array::open(store, "/").unwrap();
    a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(bytes))
        .unwrap();
}

/// A Zarr v3 array of `ty` with chunks of 2×3×4 (sharded in 1×3×2 subchunks when `shard`).
fn write_v3(root: &Path, ty: zarrs::array::DataType, size: usize, bytes: Vec<u8>, shard: bool) {
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    let fill = zarrs::array::FillValue::from(vec![0u8; size]);
    let mut b = ArrayBuilder::new(SHAPE.to_vec(), vec![2, 3, 4], ty, fill);
    if shard {
        b.subchunk_shape(vec![1, 3, 2]);
    }
    let a = b.build(store, "/").unwrap();
    a.store_metadata().unwrap();
    a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(bytes))
        .unwrap();
}

fn ne<T: Copy>(v: &[T], f: impl Fn(T) -> Vec<u8>) -> Vec<u8> {
    v.iter().flat_map(|&x| f(x)).collect()
}

struct Case {
    name: &'static str,
    v2: &'static str,
    v3: zarrs::array::DataType,
    size: usize,
    /// The array's elements in native byte order.
    bytes: Vec<u8>,
    /// What the converted volume holds (little endian), or `None` when refused without
    /// `--dtype f32`, and then what it holds with it.
    want: Option<(VoxelType, Vec<u8>)>,
    rounded: Option<(VoxelType, Vec<u8>)>,
}

fn cases() -> Vec<Case> {
    let idx: Vec<i64> = (0..N as i64).collect();
    let i8s: Vec<i8> = idx.iter().map(|&i| (i * 37 % 256 - 128) as i8).collect();
    let i32s: Vec<i32> = idx.iter().map(|&i| (i * 311 - 16000) as i32).collect();
    let u32s: Vec<u32> = idx.iter().map(|&i| (i * 613) as u32).collect();
    let i64s: Vec<i64> = idx.iter().map(|&i| (i - 50) * 160_000).collect();
    let u64s: Vec<u64> = idx.iter().map(|&i| (1u64 << 40) + i as u64).collect();
    let f64s: Vec<f64> = idx.iter().map(|&i| i as f64 * 0.125 - 2.0).collect();
    let f64r: Vec<f64> = idx.iter().map(|&i| i as f64 * 0.1).collect();
    let le16 = |v: Vec<i64>| ne(&v, |x| (x as i16).to_le_bytes().to_vec());
    let leu16 = |v: Vec<i64>| ne(&v, |x| (x as u16).to_le_bytes().to_vec());
    vec![
        Case {
            name: "int8",
            v2: "|i1",
            v3: data_type::int8(),
            size: 1,
            bytes: ne(&i8s, |x| x.to_ne_bytes().to_vec()),
            want: Some((
                VoxelType::I16,
                le16(i8s.iter().map(|&x| x as i64).collect()),
            )),
            rounded: None,
        },
        Case {
            name: "int32",
            v2: ">i4",
            v3: data_type::int32(),
            size: 4,
            bytes: ne(&i32s, |x| x.to_ne_bytes().to_vec()),
            want: Some((
                VoxelType::I16,
                le16(i32s.iter().map(|&x| x as i64).collect()),
            )),
            rounded: None,
        },
        Case {
            name: "uint32",
            v2: "<u4",
            v3: data_type::uint32(),
            size: 4,
            bytes: ne(&u32s, |x| x.to_ne_bytes().to_vec()),
            want: Some((
                VoxelType::U16,
                leu16(u32s.iter().map(|&x| x as i64).collect()),
            )),
            rounded: None,
        },
        Case {
            name: "int64",
            v2: "<i8",
            v3: data_type::int64(),
            size: 8,
            bytes: ne(&i64s, |x| x.to_ne_bytes().to_vec()),
            want: Some((
                VoxelType::F32,
                ne(&i64s, |x| (x as f32).to_le_bytes().to_vec()),
            )),
            rounded: None,
        },
        Case {
            name: "uint64",
            v2: ">u8",
            v3: data_type::uint64(),
            size: 8,
            bytes: ne(&u64s, |x| x.to_ne_bytes().to_vec()),
            want: None,
            rounded: Some((
                VoxelType::F32,
                ne(&u64s, |x| (x as f32).to_le_bytes().to_vec()),
            )),
        },
        Case {
            name: "float64",
            v2: "<f8",
            v3: data_type::float64(),
            size: 8,
            bytes: ne(&f64s, |x| x.to_ne_bytes().to_vec()),
            want: Some((
                VoxelType::F32,
                ne(&f64s, |x| (x as f32).to_le_bytes().to_vec()),
            )),
            rounded: None,
        },
        Case {
            name: "float64-inexact",
            v2: ">f8",
            v3: data_type::float64(),
            size: 8,
            bytes: ne(&f64r, |x| x.to_ne_bytes().to_vec()),
            want: None,
            rounded: Some((
                VoxelType::F32,
                ne(&f64r, |x| (x as f32).to_le_bytes().to_vec()),
            )),
        },
    ]
}

fn check(root: &Path, c: &Case, what: &str) {
    match &c.want {
        Some((t, bytes)) => {
            let mut s =
                open(root, &InputOptions::default()).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(s.meta().voxel_type, *t, "{what}");
            assert!(read_all(&mut *s) == *bytes, "{what}: voxels differ");
        }
        None => {
            let e = error_of(root, &InputOptions::default());
            assert!(e.contains("--dtype f32"), "{what}: {e}");
        }
    }
    if let Some((t, bytes)) = &c.rounded {
        let mut s = open(root, &f32_opts()).unwrap();
        assert_eq!(s.meta().voxel_type, *t, "{what}");
        assert!(read_all(&mut *s) == *bytes, "{what}: rounded voxels differ");
    }
}

#[test]
fn wide_and_signed_types_convert_by_the_rule_in_v2_and_v3() {
    let d = tempfile::tempdir().unwrap();
    for c in cases() {
        let r = d.path().join(format!("{}-v2.zarr", c.name));
        write_v2(&r, c.v2, Value::Null, c.bytes.clone());
        check(&r, &c, &format!("v2 {}", c.v2));
        for shard in [false, true] {
            let r = d.path().join(format!("{}-v3-{shard}.zarr", c.name));
            write_v3(&r, c.v3.clone(), c.size, c.bytes.clone(), shard);
            check(&r, &c, &format!("v3 {} sharded {shard}", c.name));
        }
    }
    // The sample type is reported before conversion.
    let r = d.path().join("int32-v2.zarr");
    let s = open_zarr(&r, &InputOptions::default()).unwrap();
    assert_eq!(s.sample_type(), SampleType::I32);
}

#[test]
fn float16_widens_to_float32() {
    let d = tempfile::tempdir().unwrap();
    let halves: Vec<u16> = (0..N as u16).map(|i| 0x3c00 + i * 3).collect();
    let want: Vec<u8> = halves
        .iter()
        .flat_map(|&h| {
            {
                // 1 + m/1024 for m = 3i, with the exponent carried: compute exactly in f64.
                let e = ((h >> 10) & 0x1f) as i32 - 15;
                let m = (h & 0x3ff) as f64 / 1024.0;
                ((1.0 + m) * 2f64.powi(e)) as f32
            }
            .to_le_bytes()
        })
        .collect();
    let r = d.path().join("f16.zarr");
    write_v2(
        &r,
        "<f2",
        Value::Null,
        ne(&halves, |x| x.to_ne_bytes().to_vec()),
    );
    let mut s = open(&r, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().voxel_type, VoxelType::F32);
    assert!(read_all(&mut *s) == want);
}

#[test]
fn numcodecs_zlib_is_read() {
    let d = tempfile::tempdir().unwrap();
    let v: Vec<u16> = (0..N as u16).map(|i| i * 17).collect();
    let r = d.path().join("zlib.zarr");
    write_v2(
        &r,
        "<u2",
        json!({"id": "zlib", "level": 6}),
        ne(&v, |x| x.to_ne_bytes().to_vec()),
    );
    // The chunks really are zlib streams (0x78 header).
    assert_eq!(std::fs::read(r.join("0.0.0")).unwrap()[0], 0x78);
    let mut s = open(&r, &InputOptions::default()).unwrap();
    assert_eq!(s.meta().voxel_type, VoxelType::U16);
    assert!(read_all(&mut *s) == ne(&v, |x| x.to_le_bytes().to_vec()));
}

fn good(root: &Path, shard: bool) {
    let v: Vec<u16> = (0..N as u16).collect();
    write_v3(
        root,
        data_type::uint16(),
        2,
        ne(&v, |x| x.to_ne_bytes().to_vec()),
        shard,
    );
}

#[test]
fn a_chunk_file_far_larger_than_its_chunk_is_refused_before_it_is_read() {
    let d = tempfile::tempdir().unwrap();
    for shard in [false, true] {
        let r = d.path().join(format!("huge-{shard}.zarr"));
        good(&r, shard);
        // 8 GiB where 48 bytes (a 2×3×4 chunk of u16) are expected: a sparse file, so no
        // disk is used; reading it whole would abort the process.
        let chunk = r.join("c/0/1/0");
        std::fs::OpenOptions::new()
            .write(true)
            .open(&chunk)
            .unwrap()
            .set_len(8 << 30)
            .unwrap();
        let e = error_of(&r, &InputOptions::default());
        assert!(e.contains("c/0/1/0"), "names the chunk file: {e}");
        assert!(e.contains("8589934592 bytes, more than the"), "{e}");
    }
}

#[test]
fn metadata_files_too_large_or_not_regular_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let r = d.path().join("meta.zarr");
    good(&r, false);
    let meta = r.join("zarr.json");
    std::fs::OpenOptions::new()
        .write(true)
        .open(&meta)
        .unwrap()
        .set_len(1 << 33)
        .unwrap();
    let e = error_of(&r, &InputOptions::default());
    assert!(e.contains("zarr.json") && e.contains("64 MiB"), "{e}");

    let r = d.path().join("dir-meta.zarr");
    good(&r, false);
    std::fs::remove_file(r.join("zarr.json")).unwrap();
    std::fs::create_dir(r.join("zarr.json")).unwrap();
    let e = error_of(&r, &InputOptions::default());
    assert!(
        e.contains("zarr.json") && e.contains("not a regular file"),
        "{e}"
    );
}

#[test]
fn a_chunk_that_is_not_a_regular_file_is_named() {
    let d = tempfile::tempdir().unwrap();
    let r = d.path().join("dir-chunk.zarr");
    good(&r, false);
    let chunk = r.join("c/1/0/1");
    std::fs::remove_file(&chunk).unwrap();
    std::fs::create_dir(&chunk).unwrap();
    let e = error_of(&r, &InputOptions::default());
    assert!(
        e.contains("c/1/0/1") && e.contains("not a regular file"),
        "{e}"
    );

    let r = d.path().join("link-chunk.zarr");
    good(&r, false);
    let chunk = r.join("c/1/0/1");
    std::fs::remove_file(&chunk).unwrap();
    std::os::unix::fs::symlink(r.join("nowhere"), &chunk).unwrap();
    let e = error_of(&r, &InputOptions::default());
    assert!(e.contains("c/1/0/1") && e.contains("dangling"), "{e}");

    let r = d.path().join("fifo-chunk.zarr");
    good(&r, false);
    let chunk = r.join("c/1/0/1");
    std::fs::remove_file(&chunk).unwrap();
    if std::process::Command::new("mkfifo")
        .arg(&chunk)
        .status()
        .is_ok_and(|s| s.success())
    {
        let e = error_of(&r, &InputOptions::default());
        assert!(
            e.contains("c/1/0/1") && e.contains("not a regular file"),
            "{e}"
        );
    } else {
        brickcast_testkit::not_tested(
            "zarr_types",
            "a FIFO as a chunk file",
            "mkfifo is not available",
            brickcast_testkit::Expected::Maybe,
        );
    }
}

#[test]
fn a_shard_index_naming_bytes_beyond_its_file_is_refused_before_reading() {
    let d = tempfile::tempdir().unwrap();
    let r = d.path().join("index.zarr");
    std::fs::create_dir_all(&r).unwrap();
    // A shard of 2×3×4 in four gzip-compressed subchunks of 1×3×2 (compressed, so zarrs
    // takes their sizes from the index), its index without a checksum, so that an edited
    // index is taken at its word.
    let meta = json!({
        "zarr_format": 3, "node_type": "array", "shape": SHAPE, "data_type": "uint16",
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": [2, 3, 4]}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
        "fill_value": 0,
        "codecs": [{"name": "sharding_indexed", "configuration": {
            "chunk_shape": [1, 3, 2],
            "codecs": [{"name": "bytes", "configuration": {"endian": "little"}},
                       {"name": "gzip", "configuration": {"level": 1}}],
            "index_codecs": [{"name": "bytes", "configuration": {"endian": "little"}}],
            "index_location": "end"}}],
    });
    std::fs::write(r.join("zarr.json"), meta.to_string()).unwrap();
    let v: Vec<u16> = (0..N as u16).collect();
    let store = Arc::new(FilesystemStore::new(&r).unwrap());
    let a = Array::open(store, "/").unwrap();
    a.store_array_subset(
        &a.subset_all(),
        ArrayBytes::new_flen(ne(&v, |x| x.to_ne_bytes().to_vec())),
    )
    .unwrap();
    let mut s = open(&r, &InputOptions::default()).unwrap();
    assert!(read_all(&mut *s) == ne(&v, |x| x.to_le_bytes().to_vec()));
    // The first subchunk's entry: offset 0, 2^40 bytes (zarrs' filesystem store would reserve
    // them before reading).
    let shard = r.join("c/0/0/0");
    let mut b = std::fs::read(&shard).unwrap();
    let at = b.len() - 4 * 16;
    b[at..at + 8].copy_from_slice(&0u64.to_le_bytes());
    b[at + 8..at + 16].copy_from_slice(&(1u64 << 40).to_le_bytes());
    std::fs::write(&shard, &b).unwrap();
    let e = error_of(&r, &InputOptions::default());
    // zarrs checks the index against the shard's size itself; the store's range check
    // (`bounded.rs`) stands behind it.
    assert!(
        e.contains("c/0/0/0") && (e.contains("out-of-bounds") || e.contains("beyond the end")),
        "{e}"
    );
}

#[test]
fn chunks_of_an_irregular_grid_are_bounded_one_by_one() {
    let d = tempfile::tempdir().unwrap();
    let r = d.path().join("rect.zarr");
    std::fs::create_dir_all(&r).unwrap();
    // z chunks of 1 and 2 slices: two chunk shapes, so every chunk key gets its own bound.
    let meta = json!({
        "zarr_format": 3, "node_type": "array", "shape": SHAPE, "data_type": "uint16",
        "chunk_grid": {"name": "rectangular", "configuration": {"chunk_shape": [[1, 2], 5, 7]}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
        "fill_value": 0,
        "codecs": [{"name": "bytes", "configuration": {"endian": "little"}}],
    });
    std::fs::write(r.join("zarr.json"), meta.to_string()).unwrap();
    let v: Vec<u16> = (0..N as u16).map(|i| i * 3).collect();
    let store = Arc::new(FilesystemStore::new(&r).unwrap());
    let a = Array::open(store, "/").unwrap();
    a.store_array_subset(
        &a.subset_all(),
        ArrayBytes::new_flen(ne(&v, |x| x.to_ne_bytes().to_vec())),
    )
    .unwrap();
    let mut s = open(&r, &InputOptions::default()).unwrap();
    assert!(read_all(&mut *s) == ne(&v, |x| x.to_le_bytes().to_vec()));
    // The second chunk (2×5×7 u16, 140 bytes) grown to 8 GiB: refused naming it.
    std::fs::OpenOptions::new()
        .write(true)
        .open(r.join("c/1/0/0"))
        .unwrap()
        .set_len(8 << 30)
        .unwrap();
    let e = error_of(&r, &InputOptions::default());
    assert!(
        e.contains("c/1/0/0") && e.contains("of 140 decoded bytes"),
        "{e}"
    );
}
