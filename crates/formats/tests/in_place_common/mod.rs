//! What the in-place tests share: OME-Zarr images written with zarrs (v3 with NGFF 0.5
//! attributes, v2 with NGFF 0.4 `.zattrs`), of every element type and chunking, and the
//! stores they are compared with.
#![allow(dead_code)]

use std::num::NonZeroU64;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use brickcast_formats::{open, InPlaceOptions, InputOptions, ZarrBricks};
use brickcast_store::{
    store_in_memory, Compression, Levels, MemStorage, Storage, Store, VoxelType, WriteOptions,
};
use serde_json::{json, Value};
use zarrs::array::codec::{Crc32cCodec, ShardingCodecBuilder, ZstdCodec};
use zarrs::array::{data_type, Array, ArrayBuilder, ArrayBytes, BytesToBytesCodecTraits};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::GroupBuilder;

/// An element type of the test images.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ty {
    U8,
    U16,
    I16,
    F32,
    I8,
    F16,
}

pub const TYPES: [Ty; 6] = [Ty::U8, Ty::U16, Ty::I16, Ty::F32, Ty::I8, Ty::F16];

impl Ty {
    pub fn zarrs(self) -> zarrs::array::DataType {
        match self {
            Ty::U8 => data_type::uint8(),
            Ty::U16 => data_type::uint16(),
            Ty::I16 => data_type::int16(),
            Ty::F32 => data_type::float32(),
            Ty::I8 => data_type::int8(),
            Ty::F16 => data_type::float16(),
        }
    }
    pub fn v2(self) -> &'static str {
        match self {
            Ty::U8 => "|u1",
            Ty::U16 => "<u2",
            Ty::I16 => "<i2",
            Ty::F32 => "<f4",
            Ty::I8 => "|i1",
            Ty::F16 => "<f2",
        }
    }
    /// What the converter delivers.
    pub fn delivered(self) -> VoxelType {
        match self {
            Ty::U8 => VoxelType::U8,
            Ty::U16 => VoxelType::U16,
            Ty::I16 | Ty::I8 => VoxelType::I16,
            Ty::F32 | Ty::F16 => VoxelType::F32,
        }
    }
    /// Element `v` (a small integer, or a multiple of 1/4 for floats) in native order.
    pub fn encode(self, v: i64) -> Vec<u8> {
        match self {
            Ty::U8 => vec![v.rem_euclid(256) as u8],
            Ty::I8 => (((v.rem_euclid(256)) - 128) as i8).to_ne_bytes().to_vec(),
            Ty::U16 => ((v * 257).rem_euclid(65536) as u16).to_ne_bytes().to_vec(),
            Ty::I16 => (((v * 131).rem_euclid(65536) - 32768) as i16)
                .to_ne_bytes()
                .to_vec(),
            Ty::F32 => ((v.rem_euclid(4001) - 2000) as f32 * 0.37)
                .to_ne_bytes()
                .to_vec(),
            Ty::F16 => f16_bits((v.rem_euclid(400) - 200) as f32 / 4.0)
                .to_ne_bytes()
                .to_vec(),
        }
    }
}

/// IEEE half bits of `v`, exact for the multiples of 1/4 below 512 used here.
pub fn f16_bits(v: f32) -> u16 {
    if v == 0.0 {
        return 0;
    }
    let sign = if v < 0.0 { 0x8000 } else { 0 };
    let a = v.abs();
    let e = a.log2().floor() as i32;
    let m = (a / 2f32.powi(e) - 1.0) * 1024.0;
    assert_eq!(m.fract(), 0.0, "{v} is not exact in f16");
    sign | (((e + 15) as u16) << 10) | m as u16
}

/// A value per voxel that looks random.
pub fn value(x: u64, y: u64, z: u64, seed: u64) -> i64 {
    let h = (x.wrapping_mul(73_856_093) ^ y.wrapping_mul(19_349_663) ^ z.wrapping_mul(83_492_791))
        .wrapping_add(seed.wrapping_mul(2_654_435_761));
    ((h >> 3) % 100_000) as i64
}

/// C-order bytes of a z, y, x volume of `dims` (x, y, z).
pub fn volume(ty: Ty, dims: [u64; 3], seed: u64) -> Vec<u8> {
    let mut out = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                out.extend(ty.encode(value(x, y, z, seed)));
            }
        }
    }
    out
}

/// How the array of a test image is chunked.
#[derive(Clone, Debug)]
pub struct Chunking {
    pub name: &'static str,
    /// z, y, x.
    pub chunk: Vec<u64>,
    /// Inner chunks of each chunk (then a shard).
    pub inner: Option<Vec<u64>>,
    /// Chunk keys (relative to the array) deleted after writing.
    pub missing: Vec<&'static str>,
    /// A `crc32c` codec after the sharding codec (so that it is not the only codec).
    pub outer_crc: bool,
}

pub fn chunkings() -> Vec<Chunking> {
    vec![
        Chunking {
            name: "cubes",
            chunk: vec![16, 16, 16],
            inner: None,
            missing: vec![],
            outer_crc: false,
        },
        Chunking {
            name: "planes",
            chunk: vec![1, 29, 37],
            inner: None,
            missing: vec![],
            outer_crc: false,
        },
        Chunking {
            name: "anisotropic",
            chunk: vec![7, 13, 29],
            inner: None,
            missing: vec![],
            outer_crc: false,
        },
        Chunking {
            name: "sharded",
            chunk: vec![16, 16, 32],
            inner: Some(vec![8, 4, 8]),
            missing: vec!["c/1/0/0"],
            outer_crc: false,
        },
        Chunking {
            name: "missing",
            chunk: vec![8, 16, 16],
            inner: None,
            missing: vec!["c/1/0/1", "c/2/1/0"],
            outer_crc: false,
        },
        Chunking {
            name: "sharded-crc",
            chunk: vec![8, 16, 16],
            inner: Some(vec![4, 8, 16]),
            missing: vec!["c/0/1/1"],
            outer_crc: true,
        },
    ]
}

pub const DIMS: [u64; 3] = [37, 29, 23];

/// The fill value of the test arrays (not 0, so that a missing chunk shows).
pub fn fill(ty: Ty) -> Vec<u8> {
    ty.encode(7)
}

/// Writes a v3 array at `root/path` (z, y, x) holding `bytes`.
pub fn write_v3(root: &Path, path: &str, ty: Ty, dims: [u64; 3], bytes: Vec<u8>, c: &Chunking) {
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    let shape = vec![dims[2], dims[1], dims[0]];
    let fillv = zarrs::array::FillValue::from(fill(ty));
    let mut b = ArrayBuilder::new(shape, c.chunk.clone(), ty.zarrs(), fillv);
    let zstd: Arc<dyn BytesToBytesCodecTraits> = Arc::new(ZstdCodec::new(3, false));
    match &c.inner {
        Some(s) if c.outer_crc => {
            let inner: Vec<NonZeroU64> = s.iter().map(|&n| NonZeroU64::new(n).unwrap()).collect();
            let sharding = ShardingCodecBuilder::new(inner, &ty.zarrs())
                .bytes_to_bytes_codecs(vec![zstd])
                .build_arc();
            b.array_to_bytes_codec(sharding);
            b.bytes_to_bytes_codecs(vec![Arc::new(Crc32cCodec::new())]);
        }
        Some(s) => {
            // The inner chunks are compressed.
            b.subchunk_shape(s.clone());
            b.bytes_to_bytes_codecs(vec![zstd]);
        }
        None => {
            b.bytes_to_bytes_codecs(vec![zstd]);
        }
    }
    b.dimension_names(Some(["z", "y", "x"]));
    let a = b.build(store, path).unwrap();
    a.store_metadata().unwrap();
    a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(bytes))
        .unwrap();
    let dir = root.join(path.trim_start_matches('/'));
    for k in &c.missing {
        std::fs::remove_file(dir.join(k)).unwrap();
    }
}

/// NGFF multiscales of `n` datasets `0..n`, scale `2^l · s` per axis, translations `t(l)`.
pub fn multiscales(n: u32, s: [f64; 3], t: Option<&dyn Fn(u32) -> [f64; 3]>) -> Value {
    let datasets: Vec<Value> = (0..n)
        .map(|l| {
            let f = f64::from(1u32 << l);
            let mut tr = vec![json!({"type": "scale", "scale": [s[0] * f, s[1] * f, s[2] * f]})];
            if let Some(t) = t {
                tr.push(json!({"type": "translation", "translation": t(l)}));
            }
            json!({"path": l.to_string(), "coordinateTransformations": tr})
        })
        .collect();
    let axes: Vec<Value> = ["z", "y", "x"]
        .iter()
        .map(|a| json!({"name": a, "type": "space", "unit": "micrometer"}))
        .collect();
    json!([{"name": "test", "axes": axes, "datasets": datasets}])
}

pub fn write_group_v3(root: &Path, ms: Value) {
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    let mut attrs = serde_json::Map::new();
    attrs.insert("ome".into(), json!({"version": "0.5", "multiscales": ms}));
    GroupBuilder::new()
        .attributes(attrs)
        .build(store, "/")
        .unwrap()
        .store_metadata()
        .unwrap();
}

/// An NGFF 0.5 image of one dataset of `ty` chunked as `c`.
pub fn image_v3(dir: &Path, ty: Ty, c: &Chunking) -> PathBuf {
    let root = dir.join(format!("{}-{ty:?}.ome.zarr", c.name));
    write_group_v3(&root, multiscales(1, [0.5, 0.75, 2.0], None));
    write_v3(&root, "/0", ty, DIMS, volume(ty, DIMS, 1), c);
    root
}

/// An NGFF 0.4 image on Zarr v2 (metadata by hand, chunks through zarrs).
pub fn image_v2(dir: &Path, ty: Ty, chunks: [u64; 3]) -> PathBuf {
    let root = dir.join(format!("v2-{ty:?}.ome.zarr"));
    std::fs::create_dir_all(root.join("0")).unwrap();
    std::fs::write(root.join(".zgroup"), r#"{"zarr_format": 2}"#).unwrap();
    let mut ms = multiscales(1, [1.5, 1.0, 0.5], Some(&|_| [3.0, -2.0, 1.0]));
    ms[0]["version"] = json!("0.4");
    std::fs::write(root.join(".zattrs"), json!({"multiscales": ms}).to_string()).unwrap();
    let meta = json!({
        "zarr_format": 2, "shape": [DIMS[2], DIMS[1], DIMS[0]], "chunks": chunks,
        "dtype": ty.v2(), "compressor": {"id": "zstd", "level": 1}, "fill_value": 0,
        "order": "C", "filters": null, "dimension_separator": "/",
    });
    std::fs::write(root.join("0/.zarray"), meta.to_string()).unwrap();
    let store = Arc::new(FilesystemStore::new(&root).unwrap());
    let a = Array::open(store, "/0").unwrap();
    a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(volume(ty, DIMS, 2)))
        .unwrap();
    root
}

pub fn converted(path: &Path, brick: u32, halo: u32) -> Store<MemStorage> {
    let mut src = open(path, &InputOptions::default()).unwrap();
    let opts = WriteOptions {
        brick,
        halo,
        levels: Levels::Count(0),
        compression: Compression::None,
    };
    store_in_memory(path, &mut src, opts).unwrap()
}

pub fn in_place(
    path: &Path,
    opts: &InPlaceOptions,
    value_range: [f64; 2],
) -> Store<Box<dyn Storage>> {
    let b = ZarrBricks::open(path, opts).unwrap_or_else(|e| panic!("{e}"));
    let mut layout = b.layout();
    layout.value_range = value_range;
    Store::from_source(layout, Arc::new(b)).unwrap()
}

pub fn opts(brick: u32, halo: u32) -> InPlaceOptions {
    InPlaceOptions {
        brick,
        halo,
        ..InPlaceOptions::default()
    }
}

/// Every voxel of a brick, as bits.
pub fn bits(b: &brickcast_store::Brick) -> Vec<u64> {
    let d = b.data();
    (0..d.len()).map(|i| d.get(i).to_bits()).collect()
}
