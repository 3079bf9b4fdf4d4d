//! OME-Zarr rendered in place (`ZarrBricks`): every brick assembled from the image's chunks
//! equals, byte for byte, the brick of the store converted from the same image, across chunk
//! layouts (cubes, planes, anisotropic, sharded, missing chunks), voxel types, brick sizes
//! and halos; coarser datasets are levels of their own; a corrupt chunk is a one-line error
//! naming it; concurrent readers decode each chunk once; the cache keeps to its budget.

mod in_place_common;

use std::path::Path;
use std::sync::{Arc, Barrier};

use brickcast_formats::{open, InPlaceOptions, InputOptions, ZarrBricks};
use brickcast_store::{BrickSource, Store};
use brickcast_testkit::one_line_error;
use in_place_common::*;
use serde_json::{json, Value};
use zarrs::array::{data_type, Array, ArrayBuilder, ArraySubset};
use zarrs::filesystem::FilesystemStore;

/// Checks that every level-0 brick of the image read in place equals the converted one.
fn same_as_converted(path: &Path, brick: u32, halo: u32) {
    let want = converted(path, brick, halo);
    let h = want.header();
    let got = in_place(path, &opts(brick, halo), [h.value_min, h.value_max]);
    let g = got.header();
    let what = format!("{} brick {brick} halo {halo}", path.display());
    assert_eq!(g.dims, h.dims, "{what}");
    assert_eq!(g.voxel_type, h.voxel_type, "{what}");
    assert_eq!(g.spacing, h.spacing, "{what}");
    assert_eq!(g.origin, h.origin, "{what}");
    assert_eq!(
        got.header().brick_count,
        want.header().brick_count,
        "{what}"
    );
    for i in 0..want.header().brick_count {
        let (a, b) = (got.read_brick(i).unwrap(), want.read_brick(i).unwrap());
        assert_eq!(a.bbox(), b.bbox(), "{what}: brick {i}");
        assert!(bits(&a) == bits(&b), "{what}: brick {i} differs");
    }
    let src = got.source().unwrap();
    assert!(src.bytes_fetched() > 0);
}

#[test]
fn every_brick_equals_the_converted_stores_for_every_layout_and_type() {
    let d = tempfile::tempdir().unwrap();
    for c in chunkings() {
        for ty in TYPES {
            let root = image_v3(d.path(), ty, &c);
            let src = open(&root, &InputOptions::default()).unwrap();
            assert_eq!(src.meta().voxel_type, ty.delivered(), "{}", c.name);
            let b = ZarrBricks::open(&root, &opts(8, 1)).unwrap();
            assert_eq!(b.layout().voxel_type, ty.delivered());
            for (brick, halo) in [(8, 1), (16, 2), (32, 1)] {
                same_as_converted(&root, brick, halo);
            }
        }
    }
}

#[test]
fn zarr_v2_images_and_large_cubes_equal_the_converted_store() {
    let d = tempfile::tempdir().unwrap();
    for ty in [Ty::U16, Ty::F16, Ty::I8] {
        let root = image_v2(d.path(), ty, [5, 11, 64]);
        for (brick, halo) in [(8, 2), (16, 1)] {
            same_as_converted(&root, brick, halo);
        }
    }
    // One image of 64³ chunks, larger than one chunk on every axis.
    let dims = [70, 66, 65];
    let root = d.path().join("big.ome.zarr");
    write_group_v3(&root, multiscales(1, [1.0; 3], None));
    let c = Chunking {
        name: "big",
        chunk: vec![64, 64, 64],
        inner: None,
        missing: vec![],
        outer_crc: false,
    };
    write_v3(&root, "/0", Ty::U8, dims, volume(Ty::U8, dims, 3), &c);
    same_as_converted(&root, 32, 1);
}

/// The voxels of dataset `path` of `root` read by zarrs directly, x fastest (u16).
fn direct(root: &Path, path: &str) -> (Vec<u16>, [u64; 3]) {
    let store = Arc::new(FilesystemStore::new(root).unwrap());
    let a = Array::open(store, path).unwrap();
    let s = a.shape().to_vec();
    let v: Vec<u16> = a
        .retrieve_array_subset::<Vec<u16>>(&ArraySubset::new_with_shape(s.clone()))
        .unwrap();
    (v, [s[2], s[1], s[0]])
}

#[test]
fn coarser_datasets_are_levels_with_their_own_voxels_spacing_and_offset() {
    let d = tempfile::tempdir().unwrap();
    let c = Chunking {
        name: "levels",
        chunk: vec![4, 8, 8],
        inner: None,
        missing: vec![],
        outer_crc: false,
    };
    let dims = |l: u32| DIMS.map(|n| n.div_ceil(1 << l));
    for translated in [false, true] {
        let root = d.path().join(format!("levels-{translated}.ome.zarr"));
        let t = |l: u32| [10.0 + f64::from(l), 20.0, 30.0 - 2.0 * f64::from(l)];
        let tf: Option<&dyn Fn(u32) -> [f64; 3]> = if translated { Some(&t) } else { None };
        write_group_v3(&root, multiscales(3, [2.0, 1.0, 0.5], tf));
        for l in 0..3u32 {
            let v = volume(Ty::U16, dims(l), 10 + u64::from(l));
            write_v3(&root, &format!("/{l}"), Ty::U16, dims(l), v, &c);
        }
        let b = ZarrBricks::open(&root, &opts(8, 2)).unwrap();
        let layout = b.layout();
        assert_eq!(layout.levels.len(), 3);
        assert!(layout.value_range.iter().all(|v| v.is_nan()));
        assert!(layout.ranges.is_none());
        for l in 0..3u32 {
            let lv = &layout.levels[l as usize];
            let f = f64::from(1u32 << l);
            assert_eq!(lv.dims, dims(l));
            assert_eq!(lv.spacing, [0.5 * f, 1.0 * f, 2.0 * f]);
            let want = if translated {
                // x, y, z of the translations' difference (given z, y, x).
                [-2.0 * f64::from(l), 0.0, f64::from(l)]
            } else {
                [0.5, 1.0, 2.0].map(|s| (f - 1.0) / 2.0 * s)
            };
            assert_eq!(lv.offset, want, "level {l}, translated {translated}");
        }
        // `first_level` 1: dataset 1 is level 0.
        let b1 = ZarrBricks::open(
            &root,
            &InPlaceOptions {
                first_level: 1,
                ..opts(8, 1)
            },
        )
        .unwrap();
        let l1 = b1.layout();
        assert_eq!(l1.levels.len(), 2);
        assert_eq!(l1.levels[0].dims, dims(1));
        assert_eq!(l1.levels[0].offset, [0.0; 3]);
        assert_eq!(l1.levels[1].spacing, [2.0, 4.0, 8.0]);
        let mut layout = b.layout();
        layout.value_range = [0.0, 65535.0];
        let store = Store::from_source(layout, Arc::new(b)).unwrap();
        for l in 1..3u32 {
            let (vox, n) = direct(&root, &format!("/{l}"));
            let lvl = store.level(l).unwrap();
            for i in 0..lvl.header().brick_count {
                let brick = lvl.read_brick(i).unwrap();
                let bb = brick.bbox();
                let data = brick.data();
                let mut k = 0;
                for pz in 0..bb.padded[2] {
                    for py in 0..bb.padded[1] {
                        for px in 0..bb.padded[0] {
                            let c = |p: u64, a: usize| {
                                (p + bb.core_origin[a]).saturating_sub(2).min(n[a] - 1)
                            };
                            let (x, y, z) = (c(px, 0), c(py, 1), c(pz, 2));
                            let want = vox[((z * n[1] + y) * n[0] + x) as usize];
                            assert_eq!(data.get(k), f64::from(want), "level {l} brick {i}");
                            k += 1;
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn a_corrupt_chunk_is_one_line_naming_it_and_a_missing_one_is_fill() {
    let d = tempfile::tempdir().unwrap();
    let c = Chunking {
        name: "corrupt",
        chunk: vec![8, 8, 8],
        inner: None,
        missing: vec!["c/0/0/0"],
        outer_crc: false,
    };
    let root = image_v3(d.path(), Ty::U16, &c);
    std::fs::write(root.join("0/c/1/2/3"), b"this is not zstd at all").unwrap();
    let store = in_place(&root, &opts(8, 1), [0.0, 65535.0]);
    // Brick 0 lies in the missing chunk (and its neighbours): the fill value where missing.
    let b0 = store.read_brick(0).unwrap();
    assert_eq!(b0.data().get(0), f64::from(u16::from_ne_bytes([7, 7])));
    let grid_x = DIMS[0].div_ceil(8);
    let grid_y = DIMS[1].div_ceil(8);
    let bad = (grid_y + 2) * grid_x + 3;
    let e = one_line_error(store.read_brick(bad), &root, "chunk c/1/2/3: zstd: ");
    assert!(e.contains("level 0 (dataset \"0\")"), "{e}");
    // A chunk file far longer than its chunk can need is not read.
    std::fs::write(root.join("0/c/1/2/3"), vec![0u8; 3 << 20]).unwrap();
    let store = in_place(&root, &opts(8, 1), [0.0, 65535.0]);
    let e = one_line_error(store.read_brick(bad), &root, "chunk c/1/2/3");
    assert!(e.contains("more than the"), "{e}");
    // Sharded: a shard whose inner chunk bytes are garbage names the shard and the inner chunk.
    let c = Chunking {
        name: "corrupt-shard",
        chunk: vec![16, 16, 16],
        inner: Some(vec![8, 8, 8]),
        missing: vec![],
        outer_crc: false,
    };
    let root = image_v3(d.path(), Ty::U8, &c);
    let shard = root.join("0/c/0/0/0");
    let mut bytes = std::fs::read(&shard).unwrap();
    let n = bytes.len();
    // The index (8 inner chunks × 16 bytes + crc) is at the end; break the index's checksum.
    bytes[n - 1] ^= 0xff;
    std::fs::write(&shard, bytes).unwrap();
    let store = in_place(&root, &opts(8, 1), [0.0, 255.0]);
    let e = one_line_error(store.read_brick(0), &root, "chunk c/0/0/0 (inner chunk");
    assert!(e.contains("shard index"), "{e}");
}

#[test]
fn concurrent_readers_get_identical_bricks_and_decode_each_chunk_once() {
    let d = tempfile::tempdir().unwrap();
    for c in [&chunkings()[0], &chunkings()[3]] {
        let root = image_v3(d.path(), Ty::U16, c);
        let b = Arc::new(ZarrBricks::open(&root, &opts(8, 1)).unwrap());
        let mut layout = b.layout();
        layout.value_range = [0.0, 65535.0];
        let store = Store::from_source(layout, b.clone()).unwrap();
        let barrier = Arc::new(Barrier::new(4));
        let all: Vec<Vec<Vec<u64>>> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|t| {
                    let (store, barrier) = (store.clone(), barrier.clone());
                    s.spawn(move || {
                        barrier.wait();
                        let n = store.header().brick_count;
                        let mut out = vec![Vec::new(); n as usize];
                        // Each thread in its own order.
                        for k in 0..n {
                            let r = (k + t * 7) % n;
                            let i = if t % 2 == 0 { r } else { n - 1 - r };
                            out[i as usize] = bits(&store.read_brick(i).unwrap());
                        }
                        out
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert!(all.iter().all(|a| *a == all[0]), "{}", c.name);
        let unit = c.inner.as_ref().unwrap_or(&c.chunk);
        let units: u64 = (0..3)
            .map(|a| [DIMS[2], DIMS[1], DIMS[0]][a].div_ceil(unit[a]))
            .product();
        assert_eq!(b.chunks_decoded(), units, "{}", c.name);
        assert!(b.bytes_fetched() > 0);
        assert!(b.cached_bytes() > 0);
    }
}

#[test]
fn a_brick_of_a_sharded_array_reads_inner_chunks_not_whole_shards() {
    let d = tempfile::tempdir().unwrap();
    let c = Chunking {
        name: "one-shard",
        chunk: vec![24, 32, 40],
        inner: Some(vec![4, 4, 4]),
        missing: vec![],
        outer_crc: false,
    };
    let root = image_v3(d.path(), Ty::F32, &c);
    let shard = std::fs::metadata(root.join("0/c/0/0/0")).unwrap().len();
    let store = in_place(&root, &opts(8, 1), [-1e4, 1e4]);
    store.read_brick(0).unwrap();
    let fetched = store.source().unwrap().bytes_fetched();
    // Brick 0's padded box (10³) overlaps 3³ inner chunks of 4³ f32 (256 bytes each): their
    // bytes and the shard's index, a small part of the shard.
    assert!(fetched > 0 && fetched * 4 < shard, "{fetched} of {shard}");
}

#[test]
fn an_inner_chunk_of_fill_values_inside_a_shard_is_the_fill_value() {
    let d = tempfile::tempdir().unwrap();
    let c = chunkings()[3].clone(); // shards of 16×16×32, inner chunks of 8×4×8
    let root = d.path().join("empty-inner.ome.zarr");
    write_group_v3(&root, multiscales(1, [1.0; 3], None));
    let mut v = volume(Ty::U16, DIMS, 4);
    // Inner chunk (0, 0, 0) of shard (0, 0, 0) all fill: zarrs leaves it out of the shard.
    for z in 0..8u64 {
        for y in 0..4u64 {
            for x in 0..8u64 {
                let i = (((z * DIMS[1] + y) * DIMS[0] + x) * 2) as usize;
                v[i..i + 2].copy_from_slice(&fill(Ty::U16));
            }
        }
    }
    write_v3(&root, "/0", Ty::U16, DIMS, v, &c);
    let shard = std::fs::read(root.join("0/c/0/0/0")).unwrap();
    let index = &shard[shard.len() - (32 * 16 + 4)..];
    assert_eq!(
        index[..16],
        [0xff; 16],
        "the inner chunk's entry is the empty marker"
    );
    for (brick, halo) in [(8, 1), (16, 2)] {
        same_as_converted(&root, brick, halo);
    }
}

#[test]
fn the_chunk_cache_stays_within_its_budget() {
    let d = tempfile::tempdir().unwrap();
    let root = image_v3(d.path(), Ty::F32, &chunkings()[0]);
    let want = converted(&root, 8, 1);
    let b = Arc::new(ZarrBricks::open(&root, &opts(8, 1)).unwrap());
    let budget = 40_000; // about two decoded 16³ f32 chunks
    b.set_cache_budget(budget);
    let mut layout = b.layout();
    layout.value_range = [want.header().value_min, want.header().value_max];
    let store = Store::from_source(layout, b.clone()).unwrap();
    for i in 0..want.header().brick_count {
        let got = store.read_brick(i).unwrap();
        assert!(
            bits(&got) == bits(&want.read_brick(i).unwrap()),
            "brick {i}"
        );
        assert!(b.cached_bytes() <= budget, "{} kept", b.cached_bytes());
    }
    let decoded = b.chunks_decoded();
    assert!(
        decoded > 18,
        "chunks were evicted and decoded again: {decoded}"
    );
    b.set_cache_budget(0);
    assert_eq!(b.cached_bytes(), 0);
}

#[test]
fn types_that_cannot_be_rendered_in_place_are_refused_in_one_line() {
    let d = tempfile::tempdir().unwrap();
    for (name, dt, size) in [
        ("uint32", data_type::uint32(), 4),
        ("float64", data_type::float64(), 8),
        ("int64", data_type::int64(), 8),
    ] {
        let root = d.path().join(format!("{name}.zarr"));
        let store = Arc::new(FilesystemStore::new(&root).unwrap());
        let fillv = zarrs::array::FillValue::from(vec![0u8; size]);
        let a = ArrayBuilder::new(vec![3, 4, 5], vec![3, 4, 5], dt, fillv)
            .build(store, "/")
            .unwrap();
        a.store_metadata().unwrap();
        let e = one_line_error(
            ZarrBricks::open(&root, &opts(8, 1)),
            &root,
            "cannot be rendered in place",
        );
        assert!(e.contains(name) && e.contains("brickcast convert"), "{e}");
    }
}

#[test]
fn fingerprints_are_stable_and_stamps_count_the_chunk_files() {
    let d = tempfile::tempdir().unwrap();
    let root = image_v3(d.path(), Ty::U8, &chunkings()[2]);
    let a = ZarrBricks::open(&root, &opts(8, 1)).unwrap();
    let b = ZarrBricks::open(&root, &opts(8, 1)).unwrap();
    assert_eq!(a.fingerprint(), b.fingerprint());
    let f: Value = serde_json::from_str(&a.fingerprint()).unwrap();
    assert_eq!(f["levels"][0]["chunk_shape"], json!([7, 13, 29]));
    assert_eq!(f["levels"][0]["dataset"], json!("0"));
    assert_ne!(
        a.fingerprint(),
        ZarrBricks::open(&root, &opts(16, 1)).unwrap().fingerprint()
    );
    let stamp = a.content_stamp().unwrap();
    let files = (0..3)
        .map(|a| [DIMS[2], DIMS[1], DIMS[0]][a].div_ceil([7, 13, 29][a]))
        .product::<u64>();
    assert!(
        stamp.starts_with(&format!("level 0 (dataset \"0\"): {files} files, ")),
        "{stamp}"
    );
    assert_eq!(stamp, b.content_stamp().unwrap());
    std::fs::remove_file(root.join("0/c/0/0/0")).unwrap();
    assert_ne!(stamp, a.content_stamp().unwrap());
}

/// Time to read every brick in place against the converted store's (a 192³ uint16 image in
/// 64³ zstd chunks, 32³ bricks): printed, not asserted (timings on a shared machine are no
/// test). `cargo test -p brickcast-formats --test zarr_in_place -- --ignored --nocapture`.
#[test]
#[ignore]
fn timing_in_place_against_converted() {
    let d = tempfile::tempdir().unwrap();
    let dims = [192, 192, 192];
    let root = d.path().join("timing.ome.zarr");
    write_group_v3(&root, multiscales(1, [1.0; 3], None));
    let c = Chunking {
        name: "timing",
        chunk: vec![64, 64, 64],
        inner: None,
        missing: vec![],
        outer_crc: false,
    };
    // Smooth content (zstd compresses it as it would an image).
    let mut bytes = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                let v = ((x * x + 3 * y + z * 2) / 7 + (value(x, y, z, 0) % 16) as u64) as u16;
                bytes.extend(v.to_ne_bytes());
            }
        }
    }
    write_v3(&root, "/0", Ty::U16, dims, bytes, &c);
    let file = d.path().join("timing.bcs");
    {
        let mem = converted(&root, 32, 1);
        std::fs::write(&file, mem.storage().bytes()).unwrap();
    }
    let want = Store::open(&file).unwrap();
    let n = want.header().brick_count;
    let time = |f: &dyn Fn(u64)| {
        let t = std::time::Instant::now();
        for i in 0..n {
            f(i);
        }
        t.elapsed()
    };
    let store_t = time(&|i| {
        want.read_brick(i).unwrap();
    });
    let got = in_place(&root, &opts(32, 1), [0.0, 65535.0]);
    let cold = time(&|i| {
        got.read_brick(i).unwrap();
    });
    let warm = time(&|i| {
        got.read_brick(i).unwrap();
    });
    let src = ZarrBricks::open(&root, &opts(32, 1)).unwrap();
    let grid = brickcast_store::BrickGrid::new(dims, 32, 1).unwrap();
    let mut buf = Vec::new();
    let mut st = brickcast_store::ReadStages::default();
    for i in 0..n {
        src.read_brick(0, i, &grid.brick_box(i), &mut buf, &mut st)
            .unwrap();
    }
    let buf = std::cell::RefCell::new(buf);
    let src_warm = time(&|i| {
        let mut st = brickcast_store::ReadStages::default();
        let mut b = buf.borrow_mut();
        src.read_brick(0, i, &grid.brick_box(i), &mut b, &mut st)
            .unwrap();
    });
    eprintln!("source alone, warm: {src_warm:?}");
    eprintln!(
        "{n} bricks: store {store_t:?}, in place cold {cold:?} ({:.2}×), warm {warm:?} ({:.2}×)",
        cold.as_secs_f64() / store_t.as_secs_f64(),
        warm.as_secs_f64() / store_t.as_secs_f64()
    );
}
