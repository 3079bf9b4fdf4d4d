//! `export`: a store written as OME-Zarr 0.5 reads back (through the Zarr reader) as the same
//! voxels at every level, with the store's spacing and origin; failures and interruptions
//! leave nothing behind; an existing output is refused.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use brickcast_formats::export::{export_store, ExportCodec, ExportError, ExportOptions};
use brickcast_formats::{open, InputOptions};
use brickcast_store::{
    level_offset, level_spacing, store_in_memory, MemStorage, Store, VolumeSource, VoxelType,
    WriteOptions,
};
use brickcast_testkit::{Content, RawVolume};
use serde_json::Value;

fn opts(brick: u32) -> WriteOptions {
    WriteOptions {
        brick,
        halo: 1,
        ..WriteOptions::default()
    }
}

fn store_of(v: &RawVolume, brick: u32) -> Store<MemStorage> {
    store_in_memory(Path::new("orig"), &mut v.source(), opts(brick)).unwrap()
}

/// Every voxel of a level (cores of its bricks), little-endian, x fastest.
fn level_voxels(s: &Store<MemStorage>) -> Vec<u8> {
    let h = s.header();
    let [nx, ny, nz] = h.dims;
    let vs = h.voxel_type.size();
    let mut out = Vec::with_capacity((nx * ny * nz) as usize * vs);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let g = s.grid();
                let b = s.read_brick(g.index(g.owner([x, y, z]))).unwrap();
                let v = b.voxel([x as i64, y as i64, z as i64]).unwrap();
                brickcast_testkit::put_value(&mut out, h.voxel_type, v);
            }
        }
    }
    out
}

/// All slices of a source.
fn read_all(src: &mut dyn VolumeSource) -> Vec<u8> {
    let n = src.meta().slice_bytes();
    let nz = src.meta().dims[2];
    let mut out = vec![0u8; n * nz as usize];
    for z in 0..nz as usize {
        src.read_slice(&mut out[z * n..(z + 1) * n]).unwrap();
    }
    out
}

fn export(s: &Store<MemStorage>, out: &Path, o: ExportOptions) -> Result<(), ExportError> {
    export_store(s, out, o, &mut |_, _| {}, &AtomicBool::new(false)).map(|_| ())
}

#[test]
fn every_level_reads_back_with_the_same_voxels_spacing_and_origin() {
    let cases = [
        (VoxelType::U8, [20, 17, 9], 8, ExportOptions::default()),
        (
            VoxelType::U16,
            [33, 10, 21],
            8,
            ExportOptions {
                codec: ExportCodec::None,
                chunk: Some(5),
            },
        ),
        (
            VoxelType::I16,
            [9, 30, 12],
            4,
            ExportOptions {
                codec: ExportCodec::Zstd(19),
                chunk: Some(16),
            },
        ),
        (VoxelType::F32, [16, 16, 16], 16, ExportOptions::default()),
    ];
    for (i, (ty, dims, brick, o)) in cases.into_iter().enumerate() {
        let v = RawVolume::random(dims, ty, Content::Shapes, 40 + i as u64)
            .with_spacing([0.5, 1.25, 3.0])
            .with_origin([-4.0, 2.5, 100.0]);
        let s = store_of(&v, brick);
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("out.zarr");
        export(&s, &out, o).unwrap();
        for l in 0..s.level_count() {
            let view = s.level(l).unwrap();
            let mut src = open(
                &out,
                &InputOptions {
                    zarr_level: l,
                    ..InputOptions::default()
                },
            )
            .unwrap();
            let m = src.meta().clone();
            assert_eq!(m.dims, view.header().dims, "{ty} level {l}");
            assert_eq!(m.voxel_type, ty);
            assert_eq!(
                m.spacing,
                level_spacing(v.meta.spacing, l),
                "{ty} level {l}"
            );
            let off = level_offset(v.meta.spacing, l);
            let want_origin = [0, 1, 2].map(|a| v.meta.origin[a] + off[a]);
            assert_eq!(m.origin, want_origin, "{ty} level {l}");
            assert!(
                read_all(&mut src) == level_voxels(&view),
                "{ty} level {l}: voxels differ"
            );
        }
        // The round trip: convert → export → convert gives the same store, byte for byte.
        let mut src = open(&out, &InputOptions::default()).unwrap();
        let again = store_in_memory(Path::new("again"), &mut src, opts(brick)).unwrap();
        assert!(
            again.storage().bytes() == s.storage().bytes(),
            "{ty}: the round trip changed the store"
        );
    }
}

#[test]
fn the_metadata_is_ome_zarr_0_5() {
    let v = RawVolume::random([40, 20, 10], VoxelType::U16, Content::Shapes, 3)
        .with_spacing([0.5, 0.5, 2.0])
        .with_origin([1.0, 2.0, 3.0]);
    let s = store_of(&v, 8);
    assert_eq!(s.level_count(), 4);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("img.zarr");
    export(&s, &out, ExportOptions::default()).unwrap();
    let root: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("zarr.json")).unwrap()).unwrap();
    assert_eq!(root["zarr_format"], 3);
    assert_eq!(root["node_type"], "group");
    let ome = &root["attributes"]["ome"];
    assert_eq!(ome["version"], "0.5");
    let ms = &ome["multiscales"][0];
    let names: Vec<&str> = ms["axes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["z", "y", "x"]);
    let ds = ms["datasets"].as_array().unwrap();
    assert_eq!(ds.len(), 4);
    assert_eq!(ds[1]["path"], "1");
    assert_eq!(
        ds[1]["coordinateTransformations"][0]["scale"],
        serde_json::json!([4.0, 1.0, 1.0])
    );
    assert_eq!(
        ds[1]["coordinateTransformations"][1]["translation"],
        serde_json::json!([4.0, 2.25, 1.25])
    );
    let a0: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("0/zarr.json")).unwrap()).unwrap();
    assert_eq!(a0["shape"], serde_json::json!([10, 20, 40]));
    assert_eq!(a0["data_type"], "uint16");
    assert_eq!(a0["dimension_names"], serde_json::json!(["z", "y", "x"]));
    assert_eq!(
        a0["chunk_grid"]["configuration"]["chunk_shape"],
        serde_json::json!([64, 64, 64])
    );
    let codecs: Vec<&str> = a0["codecs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(codecs, ["bytes", "zstd"]);
    // Nothing else beside the output.
    let left: Vec<_> = std::fs::read_dir(d.path()).unwrap().flatten().collect();
    assert_eq!(left.len(), 1);
}

#[test]
fn an_existing_output_is_refused_and_left_alone() {
    let v = RawVolume::random([8, 8, 8], VoxelType::U8, Content::Shapes, 1);
    let s = store_of(&v, 8);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out.zarr");
    std::fs::create_dir(&out).unwrap();
    let e = export(&s, &out, ExportOptions::default()).unwrap_err();
    assert!(matches!(e, ExportError::Exists { .. }), "{e}");
    assert!(e.to_string().contains("already exists"), "{e}");
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
    let file = d.path().join("file.zarr");
    std::fs::write(&file, b"keep").unwrap();
    export(&s, &file, ExportOptions::default()).unwrap_err();
    assert_eq!(std::fs::read(&file).unwrap(), b"keep");
    let e = export(
        &s,
        &d.path().join("no/such/out.zarr"),
        ExportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("does not exist"), "{e}");
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 2);
}

#[test]
fn an_interrupted_or_failed_export_leaves_nothing() {
    let v = RawVolume::random([30, 30, 30], VoxelType::U16, Content::Shapes, 2);
    let s = store_of(&v, 8);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out.zarr");
    let e = export_store(
        &s,
        &out,
        ExportOptions::default(),
        &mut |_, _| {},
        &AtomicBool::new(true),
    )
    .unwrap_err();
    assert!(matches!(e, ExportError::Interrupted), "{e}");
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    // Cancelled part-way, from the progress callback.
    let cancel = AtomicBool::new(false);
    let mut calls = 0;
    let e = export_store(
        &s,
        &out,
        ExportOptions {
            chunk: Some(8),
            ..ExportOptions::default()
        },
        &mut |done, _| {
            calls += 1;
            if done > 0 {
                cancel.store(true, std::sync::atomic::Ordering::SeqCst);
            }
        },
        &cancel,
    )
    .unwrap_err();
    assert!(matches!(e, ExportError::Interrupted), "{e}");
    assert!(calls >= 2);
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    // A bad chunk size.
    let e = export(
        &s,
        &out,
        ExportOptions {
            chunk: Some(0),
            ..ExportOptions::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("chunk size 0"), "{e}");
    assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
}

#[test]
fn codec_names_parse() {
    assert_eq!("zstd".parse::<ExportCodec>(), Ok(ExportCodec::Zstd(3)));
    assert_eq!("ZSTD:7".parse::<ExportCodec>(), Ok(ExportCodec::Zstd(7)));
    assert_eq!("none".parse::<ExportCodec>(), Ok(ExportCodec::None));
    assert!("zstd:0".parse::<ExportCodec>().is_err());
    assert!("zstd:23".parse::<ExportCodec>().is_err());
    assert!("lz4".parse::<ExportCodec>().is_err());
    assert_eq!(ExportCodec::Zstd(5).to_string(), "zstd:5");
}
