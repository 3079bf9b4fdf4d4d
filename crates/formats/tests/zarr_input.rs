//! OME-Zarr and plain Zarr inputs, built with zarrs itself: converting them gives the same
//! store, byte for byte, as converting the same voxels from memory (the raw path), across
//! Zarr versions, codecs, sharding, data types, chunkings, axis orders, channels and time
//! points; malformed inputs are refused with one line naming the file.

use std::path::Path;
use std::sync::Arc;

use brickcast_formats::{open, InputOptions};
use brickcast_store::{store_in_memory, VoxelType, WriteOptions};
use brickcast_testkit::{Content, RawVolume};
use serde_json::{json, Value};
use zarrs::array::codec::{BloscCodec, GzipCodec, ZstdCodec};
use zarrs::array::{data_type, Array, ArrayBuilder, ArrayBytes, BytesToBytesCodecTraits};
use zarrs::filesystem::FilesystemStore;
use zarrs::group::GroupBuilder;

const OPTS: WriteOptions = WriteOptions {
    brick: 8,
    halo: 1,
    levels: brickcast_store::Levels::Auto,
    compression: brickcast_store::Compression::None,
};

/// The store bytes of an opened input.
fn converted(path: &Path, opts: &InputOptions) -> Vec<u8> {
    let mut src = open(path, opts).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    store_in_memory(path, &mut src, OPTS)
        .unwrap_or_else(|e| panic!("convert {}: {e}", path.display()))
        .storage()
        .bytes()
        .to_vec()
}

fn expected(v: &RawVolume) -> Vec<u8> {
    store_in_memory(Path::new("raw"), &mut v.source(), OPTS)
        .unwrap()
        .storage()
        .bytes()
        .to_vec()
}

fn zarrs_type(t: VoxelType) -> zarrs::array::DataType {
    match t {
        VoxelType::U8 => data_type::uint8(),
        VoxelType::U16 => data_type::uint16(),
        VoxelType::I16 => data_type::int16(),
        VoxelType::F32 => data_type::float32(),
    }
}

/// The bytes of an array of axes `order` (letters of `tczyx`) whose (t, c) volume is
/// `vols[t][c]`, C order.
fn nd_bytes(order: &str, vols: &[Vec<RawVolume>]) -> (Vec<u64>, Vec<u8>) {
    let v0 = &vols[0][0];
    let [nx, ny, nz] = v0.dims();
    let vs = v0.voxel_type().size();
    let len = |a: char| match a {
        't' => vols.len() as u64,
        'c' => vols[0].len() as u64,
        'z' => nz,
        'y' => ny,
        'x' => nx,
        _ => 1,
    };
    let shape: Vec<u64> = order.chars().map(len).collect();
    let total: u64 = shape.iter().product();
    let mut out = Vec::with_capacity(total as usize * vs);
    for i in 0..total {
        let mut r = i;
        let mut pos = [0u64; 5]; // t c z y x
        for (a, ch) in order
            .chars()
            .collect::<Vec<_>>()
            .into_iter()
            .enumerate()
            .rev()
        {
            let n = shape[a];
            let p = r % n;
            r /= n;
            pos["tczyx".find(ch).unwrap()] = p;
        }
        let v = &vols[pos[0] as usize][pos[1] as usize];
        let j = ((pos[2] * ny + pos[3]) * nx + pos[4]) as usize * vs;
        out.extend_from_slice(&v.bytes[j..j + vs]);
    }
    (shape, out)
}

struct V3 {
    chunk: Vec<u64>,
    shard: Option<Vec<u64>>,
    codec: Option<Arc<dyn BytesToBytesCodecTraits>>,
    names: Option<Vec<String>>,
}

fn write_v3(root: &Path, path: &str, shape: &[u64], ty: VoxelType, bytes: Vec<u8>, o: V3) {
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    let fill = zarrs::array::FillValue::from(vec![0u8; ty.size()]);
    let mut b = ArrayBuilder::new(shape.to_vec(), o.chunk.clone(), zarrs_type(ty), fill);
    if let Some(s) = o.shard {
        // The chunk is the shard; `s` the subchunks inside it.
        b.subchunk_shape(s);
    }
    if let Some(c) = o.codec {
        b.bytes_to_bytes_codecs(vec![c]);
    }
    if let Some(n) = o.names {
        b.dimension_names(Some(n));
    }
    let a = b.build(store, path).unwrap();
    a.store_metadata().unwrap();
    a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(bytes))
        .unwrap();
}

/// Writes a Zarr v2 array at `root/path` (metadata by hand, chunks through zarrs).
fn write_v2(
    root: &Path,
    path: &str,
    shape: &[u64],
    chunks: &[u64],
    dtype: &str,
    compressor: Value,
    bytes: Vec<u8>,
) {
    let dir = root.join(path.trim_start_matches('/'));
    std::fs::create_dir_all(&dir).unwrap();
    let meta = json!({
        "zarr_format": 2, "shape": shape, "chunks": chunks, "dtype": dtype,
        "compressor": compressor, "fill_value": 0, "order": "C", "filters": null,
        "dimension_separator": "/",
    });
    std::fs::write(dir.join(".zarray"), meta.to_string()).unwrap();
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    let a = Array::open(store, path).unwrap();
    a.store_array_subset(&a.subset_all(), ArrayBytes::new_flen(bytes))
        .unwrap();
}

fn axes_json(order: &str) -> Value {
    Value::Array(
        order
            .chars()
            .map(|c| {
                let ty = match c {
                    't' => "time",
                    'c' => "channel",
                    _ => "space",
                };
                let mut o = json!({"name": c.to_string(), "type": ty});
                if ty == "space" {
                    o["unit"] = json!("micrometer");
                }
                o
            })
            .collect(),
    )
}

/// Multiscales metadata for datasets `0..levels` with per-level scale `scale·2^l` and
/// translation `trans` (both in `order`'s axes).
fn multiscales(order: &str, levels: u32, scale: &[f64], trans: &[f64]) -> Value {
    let datasets: Vec<Value> = (0..levels)
        .map(|l| {
            let f = (1u64 << l) as f64;
            let s: Vec<f64> = order
                .chars()
                .zip(scale)
                .map(|(c, s)| if "zyx".contains(c) { s * f } else { *s })
                .collect();
            json!({"path": l.to_string(), "coordinateTransformations": [
                {"type": "scale", "scale": s}, {"type": "translation", "translation": trans}]})
        })
        .collect();
    json!([{"name": "test", "axes": axes_json(order), "datasets": datasets}])
}

fn write_group_v3(root: &Path, ms: Value) {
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

fn write_group_v2(root: &Path, ms: Value) {
    std::fs::create_dir_all(root).unwrap();
    std::fs::write(root.join(".zgroup"), r#"{"zarr_format": 2}"#).unwrap();
    let mut ms = ms;
    ms[0]["version"] = json!("0.4");
    std::fs::write(root.join(".zattrs"), json!({"multiscales": ms}).to_string()).unwrap();
}

fn vol(dims: [u64; 3], ty: VoxelType, seed: u64) -> RawVolume {
    RawVolume::random(dims, ty, Content::Shapes, seed)
}

/// A (t, c) grid of different volumes.
fn vols(t: usize, c: usize, dims: [u64; 3], ty: VoxelType) -> Vec<Vec<RawVolume>> {
    (0..t)
        .map(|ti| {
            (0..c)
                .map(|ci| vol(dims, ty, 100 + (ti * 10 + ci) as u64))
                .collect()
        })
        .collect()
}

#[test]
fn ome_v3_matches_raw_for_every_type_codec_and_sharding() {
    let dims = [13, 11, 9];
    let codecs: Vec<(&str, Option<Arc<dyn BytesToBytesCodecTraits>>)> = vec![
        ("none", None),
        ("zstd", Some(Arc::new(ZstdCodec::new(3, false)))),
        ("gzip", Some(Arc::new(GzipCodec::new(5).unwrap()))),
        (
            "blosc",
            Some(Arc::new(
                BloscCodec::new(
                    zarrs::array::codec::BloscCompressor::LZ4,
                    5.try_into().unwrap(),
                    None,
                    zarrs::array::codec::BloscShuffleMode::Shuffle,
                    Some(2),
                )
                .unwrap(),
            )),
        ),
    ];
    for (ti, ty) in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ]
    .into_iter()
    .enumerate()
    {
        for (name, codec) in &codecs {
            for sharded in [false, true] {
                let d = tempfile::tempdir().unwrap();
                let root = d.path().join("img.zarr");
                let v = vol(dims, ty, ti as u64)
                    .with_spacing([0.5, 0.75, 2.0])
                    .with_origin([1.0, -2.0, 3.5]);
                let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
                write_group_v3(
                    &root,
                    multiscales("zyx", 1, &[2.0, 0.75, 0.5], &[3.5, -2.0, 1.0]),
                );
                let (chunk, shard) = if sharded {
                    (vec![8, 8, 8], Some(vec![4, 4, 4]))
                } else {
                    (vec![4, 5, 6], None)
                };
                write_v3(
                    &root,
                    "/0",
                    &shape,
                    ty,
                    bytes,
                    V3 {
                        chunk,
                        shard,
                        codec: codec.clone(),
                        names: None,
                    },
                );
                assert_eq!(
                    converted(&root, &InputOptions::default()),
                    expected(&v),
                    "{ty} {name} sharded={sharded}"
                );
            }
        }
    }
}

#[test]
fn ome_v2_matches_raw_for_every_compressor_and_type() {
    let dims = [10, 7, 12];
    let compressors = [
        json!(null),
        json!({"id": "zstd", "level": 3}),
        json!({"id": "gzip", "level": 5}),
        json!({"id": "blosc", "cname": "zstd", "clevel": 5, "shuffle": 1, "blocksize": 0}),
    ];
    let types = [
        (VoxelType::U8, "|u1"),
        (VoxelType::U16, "<u2"),
        (VoxelType::U16, ">u2"),
        (VoxelType::I16, "<i2"),
        (VoxelType::F32, "<f4"),
    ];
    for (i, (ty, dtype)) in types.into_iter().enumerate() {
        for comp in &compressors {
            let d = tempfile::tempdir().unwrap();
            let root = d.path().join("img.zarr");
            let v = vol(dims, ty, 7 + i as u64).with_spacing([0.25, 0.25, 1.5]);
            write_group_v2(
                &root,
                multiscales("zyx", 1, &[1.5, 0.25, 0.25], &[0.0, 0.0, 0.0]),
            );
            let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
            write_v2(&root, "/0", &shape, &[5, 4, 3], dtype, comp.clone(), bytes);
            assert_eq!(
                converted(&root, &InputOptions::default()),
                expected(&v),
                "{dtype} {comp}"
            );
        }
    }
}

#[test]
fn axis_orders_channels_and_time_points_pick_the_right_volume() {
    let dims = [9, 8, 7];
    let ty = VoxelType::U16;
    for (order, t, c) in [
        ("czyx", 1, 3),
        ("tczyx", 2, 3),
        ("tzyx", 3, 1),
        ("zyxc", 1, 2),
        ("xyz", 1, 1),
    ] {
        let grid = vols(t, c, dims, ty);
        let (shape, bytes) = nd_bytes(order, &grid);
        for v3 in [true, false] {
            let d = tempfile::tempdir().unwrap();
            let root = d.path().join("img.zarr");
            let scale: Vec<f64> = order
                .chars()
                .map(|ch| match ch {
                    'x' => 0.5,
                    'y' => 0.6,
                    'z' => 0.7,
                    _ => 1.0,
                })
                .collect();
            let trans: Vec<f64> = order
                .chars()
                .map(|ch| match ch {
                    'x' => 10.0,
                    'y' => 20.0,
                    'z' => 30.0,
                    _ => 0.0,
                })
                .collect();
            let ms = multiscales(order, 1, &scale, &trans);
            // Chunks of 2 along the non-spatial axes, so that picks cross chunks.
            let chunk: Vec<u64> = order
                .chars()
                .map(|ch| if "tc".contains(ch) { 2 } else { 4 })
                .collect();
            if v3 {
                write_group_v3(&root, ms);
                let o = V3 {
                    chunk,
                    shard: None,
                    codec: None,
                    names: None,
                };
                write_v3(&root, "/0", &shape, ty, bytes.clone(), o);
            } else {
                write_group_v2(&root, ms);
                write_v2(
                    &root,
                    "/0",
                    &shape,
                    &chunk,
                    "<u2",
                    json!(null),
                    bytes.clone(),
                );
            }
            for (ti, row) in grid.iter().enumerate() {
                for (ci, picked) in row.iter().enumerate() {
                    let opts = InputOptions {
                        channel: order.contains('c').then_some(ci as u64),
                        time: order.contains('t').then_some(ti as u64),
                        ..InputOptions::default()
                    };
                    let want = picked
                        .clone()
                        .with_spacing([0.5, 0.6, 0.7])
                        .with_origin([10.0, 20.0, 30.0]);
                    assert_eq!(
                        converted(&root, &opts),
                        expected(&want),
                        "{order} v3={v3} t={ti} c={ci}"
                    );
                }
            }
        }
    }
}

#[test]
fn zarr_level_picks_a_dataset_and_its_scale() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("img.zarr");
    write_group_v3(
        &root,
        multiscales("zyx", 2, &[1.0, 2.0, 3.0], &[0.5, 0.5, 0.5]),
    );
    let fine = vol([16, 12, 10], VoxelType::U8, 1);
    let coarse = vol([8, 6, 5], VoxelType::U8, 2);
    for (l, v) in [(0, &fine), (1, &coarse)] {
        let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
        let o = V3 {
            chunk: vec![3, 3, 3],
            shard: None,
            codec: None,
            names: None,
        };
        write_v3(&root, &format!("/{l}"), &shape, VoxelType::U8, bytes, o);
    }
    let f = (1u64 << 1) as f64;
    let want = coarse
        .clone()
        .with_spacing([3.0 * f, 2.0 * f, 1.0 * f])
        .with_origin([0.5; 3]);
    let opts = InputOptions {
        zarr_level: 1,
        ..InputOptions::default()
    };
    assert_eq!(converted(&root, &opts), expected(&want));
    let want0 = fine.with_spacing([3.0, 2.0, 1.0]).with_origin([0.5; 3]);
    assert_eq!(converted(&root, &InputOptions::default()), expected(&want0));
    let e = error_of(
        &root,
        &InputOptions {
            zarr_level: 2,
            ..InputOptions::default()
        },
    );
    assert!(
        e.contains("--zarr-level 2: the image has 2 levels (0..=1)"),
        "{e}"
    );
    assert!(e.contains("zarr.json"), "{e}");
}

#[test]
fn multiscale_level_transformations_compose_with_the_dataset_ones() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("img.zarr");
    let mut ms = multiscales("zyx", 1, &[1.0, 2.0, 4.0], &[1.0, 1.0, 1.0]);
    ms[0]["coordinateTransformations"] = json!([
        {"type": "scale", "scale": [0.5, 0.5, 0.5]},
        {"type": "translation", "translation": [10.0, 20.0, 30.0]}]);
    write_group_v3(&root, ms);
    let v = vol([6, 5, 4], VoxelType::I16, 3);
    let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
    let o = V3 {
        chunk: vec![2, 2, 2],
        shard: None,
        codec: None,
        names: None,
    };
    write_v3(&root, "/0", &shape, VoxelType::I16, bytes, o);
    // x: scale 4·0.5 = 2, origin 1·0.5 + 30 = 30.5; z: 1·0.5, 0.5 + 10.
    let want = v
        .with_spacing([2.0, 1.0, 0.5])
        .with_origin([30.5, 20.5, 10.5]);
    assert_eq!(converted(&root, &InputOptions::default()), expected(&want));
}

#[test]
fn plain_arrays_v2_and_v3_read_with_spacing() {
    let v = vol([7, 6, 5], VoxelType::F32, 9);
    let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
    let opts = InputOptions {
        raw: brickcast_store::input::RawOptions {
            spacing: Some([0.1, 0.2, 0.3]),
            ..Default::default()
        },
        ..InputOptions::default()
    };
    let want = v.clone().with_spacing([0.1, 0.2, 0.3]);
    let d = tempfile::tempdir().unwrap();
    let a3 = d.path().join("a3.zarr");
    let o = V3 {
        chunk: vec![2, 3, 4],
        shard: None,
        codec: Some(Arc::new(ZstdCodec::new(1, true))),
        names: None,
    };
    write_v3(&a3, "/", &shape, VoxelType::F32, bytes.clone(), o);
    assert_eq!(converted(&a3, &opts), expected(&want));
    let a2 = d.path().join("a2.zarr");
    write_v2(&a2, "/", &shape, &[3, 3, 3], "<f4", json!(null), bytes);
    assert_eq!(converted(&a2, &opts), expected(&want));
    // Without --spacing, 1,1,1.
    assert_eq!(converted(&a2, &InputOptions::default()), expected(&v));
}

#[test]
fn plain_v3_array_with_dimension_names_picks_the_channel() {
    let grid = vols(1, 2, [5, 4, 3], VoxelType::U8);
    let (shape, bytes) = nd_bytes("czyx", &grid);
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.zarr");
    let o = V3 {
        chunk: vec![1, 2, 2, 2],
        shard: None,
        codec: None,
        names: Some(vec!["c".into(), "z".into(), "y".into(), "x".into()]),
    };
    write_v3(&a, "/", &shape, VoxelType::U8, bytes, o);
    let opts = InputOptions {
        channel: Some(1),
        ..InputOptions::default()
    };
    assert_eq!(converted(&a, &opts), expected(&grid[0][1]));
}

#[test]
fn missing_chunks_read_as_the_fill_value() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("img.zarr");
    write_group_v3(&root, multiscales("zyx", 1, &[1.0; 3], &[0.0; 3]));
    let v = RawVolume::from_fn(
        [8, 8, 8],
        |[x, y, z]| if z < 4 { (x + y + 1) as u16 } else { 0 },
    );
    let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
    let o = V3 {
        chunk: vec![4, 4, 4],
        shard: None,
        codec: None,
        names: None,
    };
    write_v3(&root, "/0", &shape, VoxelType::U16, bytes, o);
    // zarrs leaves all-fill chunks out: z 4..8 has no chunk files.
    assert!(!root.join("0/c/1").exists());
    assert_eq!(converted(&root, &InputOptions::default()), expected(&v));
}

/// The error of opening and converting `path` (one line, naming a file under `path`).
fn error_of(path: &Path, opts: &InputOptions) -> String {
    let e = match open(path, opts) {
        Err(e) => e.to_string(),
        Ok(mut src) => match store_in_memory(path, &mut src, OPTS) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{} was accepted", path.display()),
        },
    };
    assert!(!e.contains('\n'), "not one line: {e}");
    assert!(e.contains(&*path.to_string_lossy()), "names no file: {e}");
    e
}

/// A valid 3-D u16 OME-Zarr v3 image at `root` with chunks of 4.
fn good_image(root: &Path) {
    write_group_v3(root, multiscales("zyx", 1, &[1.0; 3], &[0.0; 3]));
    let v = vol([8, 8, 8], VoxelType::U16, 5);
    let (shape, bytes) = nd_bytes("zyx", &[vec![v]]);
    let o = V3 {
        chunk: vec![4, 4, 4],
        shard: None,
        codec: Some(Arc::new(ZstdCodec::new(3, false))),
        names: None,
    };
    write_v3(root, "/0", &shape, VoxelType::U16, bytes, o);
}

fn edit_json(file: &Path, f: impl FnOnce(&mut Value)) {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(file, v.to_string()).unwrap();
}

#[test]
fn malformed_inputs_are_refused_with_one_line_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let def = InputOptions::default();
    let case = |name: &str| {
        let r = d.path().join(name);
        good_image(&r);
        r
    };

    let r = case("truncated.zarr");
    let chunk = r.join("0/c/0/0/1");
    let b = std::fs::read(&chunk).unwrap();
    std::fs::write(&chunk, &b[..b.len() / 2]).unwrap();
    let e = error_of(&r, &def);
    assert!(e.contains("0/c/0/0/1"), "{e}");

    let r = case("garbage-chunk.zarr");
    std::fs::write(r.join("0/c/1/1/1"), b"not zstd at all").unwrap();
    let e = error_of(&r, &def);
    assert!(e.contains("0/c/1/1/1") && e.contains("chunk"), "{e}");

    let r = case("bad-json.zarr");
    std::fs::write(r.join("zarr.json"), b"{ not json").unwrap();
    let e = error_of(&r, &def);
    assert!(e.contains("invalid JSON"), "{e}");

    let r = case("no-multiscales.zarr");
    edit_json(&r.join("zarr.json"), |v| v["attributes"] = json!({}));
    let e = error_of(&r, &def);
    assert!(e.contains("without OME multiscales"), "{e}");

    let r = case("no-datasets.zarr");
    edit_json(&r.join("zarr.json"), |v| {
        v["attributes"]["ome"]["multiscales"][0]["datasets"] = json!([])
    });
    let e = error_of(&r, &def);
    assert!(e.contains("`datasets` is empty"), "{e}");

    let r = case("escaping-path.zarr");
    edit_json(&r.join("zarr.json"), |v| {
        v["attributes"]["ome"]["multiscales"][0]["datasets"][0]["path"] = json!("../x")
    });
    let e = error_of(&r, &def);
    assert!(e.contains("not a relative path"), "{e}");

    let r = case("missing-array.zarr");
    std::fs::remove_file(r.join("0/zarr.json")).unwrap();
    let e = error_of(&r, &def);
    assert!(e.contains("no array here"), "{e}");

    let r = case("axes-count.zarr");
    edit_json(&r.join("zarr.json"), |v| {
        let ms = &mut v["attributes"]["ome"]["multiscales"][0];
        ms["axes"] = axes_json("czyx");
        ms["datasets"][0]["coordinateTransformations"] =
            json!([{"type": "scale", "scale": [1, 1, 1, 1]}]);
    });
    let e = error_of(&r, &def);
    assert!(
        e.contains("3 dimensions but the metadata names 4 axes"),
        "{e}"
    );

    let r = case("scale-length.zarr");
    edit_json(&r.join("zarr.json"), |v| {
        v["attributes"]["ome"]["multiscales"][0]["datasets"][0]["coordinateTransformations"] =
            json!([{"type": "scale", "scale": [1, 1]}])
    });
    let e = error_of(&r, &def);
    assert!(e.contains("has 2 values for 3 axes"), "{e}");

    let r = case("zero-scale.zarr");
    edit_json(&r.join("zarr.json"), |v| {
        v["attributes"]["ome"]["multiscales"][0]["datasets"][0]["coordinateTransformations"] =
            json!([{"type": "scale", "scale": [1, 0, 1]}])
    });
    let e = error_of(&r, &def);
    assert!(e.contains("finite and positive"), "{e}");

    let r = case("path-transform.zarr");
    edit_json(&r.join("zarr.json"), |v| {
        v["attributes"]["ome"]["multiscales"][0]["datasets"][0]["coordinateTransformations"] =
            json!([{"type": "scale", "path": "scale.bin"}])
    });
    let e = error_of(&r, &def);
    assert!(e.contains("unsupported") && e.contains("`path`"), "{e}");

    let r = case("channel-without-axis.zarr");
    let e = error_of(
        &r,
        &InputOptions {
            channel: Some(1),
            ..InputOptions::default()
        },
    );
    assert!(
        e.contains("--channel 1: the array has no channel axis (axes z,y,x)"),
        "{e}"
    );
    let e = error_of(
        &r,
        &InputOptions {
            time: Some(0),
            ..InputOptions::default()
        },
    );
    assert!(e.contains("--time 0: the array has no time axis"), "{e}");

    let r = case("codec.zarr");
    edit_json(&r.join("0/zarr.json"), |v| {
        v["codecs"][1] = json!({"name": "lzma_unknown", "configuration": {}})
    });
    let e = error_of(&r, &def);
    assert!(e.contains("0/zarr.json"), "{e}");

    let r = case("dtype.zarr");
    edit_json(&r.join("0/zarr.json"), |v| {
        v["data_type"] = json!("bool");
        v["fill_value"] = json!(false);
    });
    let e = error_of(&r, &def);
    assert!(e.contains("unsupported: data type bool"), "{e}");

    // int32 is read now: u16 chunks relabelled as int32 decode to the wrong size, refused
    // naming the chunk's file.
    let r = case("dtype-int32.zarr");
    edit_json(&r.join("0/zarr.json"), |v| v["data_type"] = json!("int32"));
    let e = error_of(&r, &def);
    assert!(
        e.contains("dtype-int32.zarr/0/c/") && e.contains("chunk"),
        "{e}"
    );

    let r = case("plain-group.zarr");
    std::fs::remove_dir_all(&r).unwrap();
    std::fs::create_dir_all(&r).unwrap();
    std::fs::write(r.join(".zgroup"), r#"{"zarr_format": 2}"#).unwrap();
    let e = error_of(&r, &def);
    assert!(e.contains(".zgroup"), "{e}");
}

#[test]
fn two_d_and_out_of_range_picks_are_refused() {
    let d = tempfile::tempdir().unwrap();
    // A 2-D image.
    let r = d.path().join("2d.zarr");
    let mut ms = multiscales("yx", 1, &[1.0, 1.0], &[0.0, 0.0]);
    ms[0]["axes"] = axes_json("yx");
    write_group_v3(&r, ms);
    let o = V3 {
        chunk: vec![4, 4],
        shard: None,
        codec: None,
        names: None,
    };
    write_v3(&r, "/0", &[4, 4], VoxelType::U8, vec![0; 16], o);
    let e = error_of(&r, &InputOptions::default());
    assert!(e.contains("2 spatial axes (y,x)"), "{e}");
    // A plain 2-D array.
    let p = d.path().join("plain2d.zarr");
    let o = V3 {
        chunk: vec![4, 4],
        shard: None,
        codec: None,
        names: None,
    };
    write_v3(&p, "/", &[4, 4], VoxelType::U8, vec![0; 16], o);
    let e = error_of(&p, &InputOptions::default());
    assert!(e.contains("2-D Zarr array"), "{e}");
    // Channel and time out of range.
    let r = d.path().join("tczyx.zarr");
    let grid = vols(2, 3, [4, 4, 4], VoxelType::U8);
    let (shape, bytes) = nd_bytes("tczyx", &grid);
    write_group_v3(&r, multiscales("tczyx", 1, &[1.0; 5], &[0.0; 5]));
    let o = V3 {
        chunk: vec![1, 1, 4, 4, 4],
        shard: None,
        codec: None,
        names: None,
    };
    write_v3(&r, "/0", &shape, VoxelType::U8, bytes, o);
    let e = error_of(
        &r,
        &InputOptions {
            channel: Some(3),
            ..InputOptions::default()
        },
    );
    assert!(
        e.contains("--channel 3: channel axis `c` has 3 (0..=2)"),
        "{e}"
    );
    let e = error_of(
        &r,
        &InputOptions {
            time: Some(2),
            ..InputOptions::default()
        },
    );
    assert!(e.contains("--time 2: time axis `t` has 2 (0..=1)"), "{e}");
}

#[test]
fn a_chunk_row_over_the_budget_is_read_in_thinner_slabs() {
    // One chunk holds the whole depth; a budget of 3 slices reads it 3 slices at a time.
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("deep.zarr");
    let v = vol([6, 5, 40], VoxelType::U16, 11);
    let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
    let o = V3 {
        chunk: vec![64, 2, 2],
        shard: None,
        codec: Some(Arc::new(GzipCodec::new(1).unwrap())),
        names: None,
    };
    write_v3(&root, "/", &shape, VoxelType::U16, bytes, o);
    for budget in [1, 3 * 6 * 5 * 2, 7 * 6 * 5 * 2 + 1, u64::MAX] {
        let mut src = brickcast_formats::zarr::open_zarr(&root, &InputOptions::default()).unwrap();
        src.set_slab_budget(budget);
        let got = store_in_memory(&root, &mut src, OPTS).unwrap();
        assert!(
            got.storage().bytes() == expected(&v).as_slice(),
            "budget {budget}"
        );
    }
}

#[test]
fn a_bioformats2raw_layout_reads_its_first_image() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("b2r.zarr");
    std::fs::create_dir_all(&root).unwrap();
    std::fs::write(root.join(".zgroup"), r#"{"zarr_format": 2}"#).unwrap();
    std::fs::write(root.join(".zattrs"), r#"{"bioformats2raw.layout": 3}"#).unwrap();
    let image = root.join("0");
    write_group_v2(&image, multiscales("zyx", 1, &[2.0, 1.0, 1.0], &[0.0; 3]));
    let v = vol([6, 5, 4], VoxelType::U8, 21);
    let (shape, bytes) = nd_bytes("zyx", &[vec![v.clone()]]);
    write_v2(&image, "/0", &shape, &[2, 2, 2], "|u1", json!(null), bytes);
    let want = v.with_spacing([1.0, 1.0, 2.0]);
    assert_eq!(converted(&root, &InputOptions::default()), expected(&want));
}
