//! Store round trips in memory: write a volume with `write_store`, read it back with
//! `Store::from_storage`, and check every stored voxel (core and halo), the index ranges and
//! constant flags, and the header.

use std::io::Cursor;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use brickcast_store::{
    store_in_memory, write_store, GeometryError, MemStorage, Store, VoxelType, WriteError,
    WriteOptions, FLAG_NO_FINITE,
};
use brickcast_testkit::{Content, RawVolume, Rng, VOXEL_TYPES};
use proptest::prelude::*;

/// How the voxel values are chosen.
#[derive(Clone, Copy, Debug)]
enum Fill {
    /// Random over the type's whole range; the first voxels are the extremes.
    Random,
    /// One value everywhere.
    Constant,
    /// Constant for z < nz/2, random above (some constant bricks, some not).
    HalfConstant,
}

/// `n` voxels of `ty` as f64 (exactly representable in the type).
fn values(ty: VoxelType, n: usize, seed: u64, fill: Fill, nx_ny: usize) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    let extremes: &[f64] = match ty {
        VoxelType::U8 => &[0.0, 255.0],
        VoxelType::U16 => &[0.0, 65535.0],
        VoxelType::I16 => &[-32768.0, 32767.0, -1.0, 0.0],
        VoxelType::F32 => &[-3.4e38, 3.4e38, -1.0e-30, 0.0, 1.5e-45],
    };
    let mut random = |i: usize| -> f64 {
        if i < extremes.len() {
            // Through the type, so the value is exactly what is stored (f32 rounding).
            return if ty == VoxelType::F32 {
                extremes[i] as f32 as f64
            } else {
                extremes[i]
            };
        }
        let r = rng.next_u64();
        match ty {
            VoxelType::U8 => (r & 0xff) as f64,
            VoxelType::U16 => (r & 0xffff) as f64,
            VoxelType::I16 => (r as u16 as i16) as f64,
            VoxelType::F32 => {
                // Random finite f32 of any magnitude and sign (never NaN or infinite).
                let mut bits = r as u32;
                if (bits >> 23) & 0xff == 0xff {
                    bits &= !(1 << 30);
                }
                f32::from_bits(bits) as f64
            }
        }
    };
    let constant = match ty {
        VoxelType::I16 => -1234.0,
        VoxelType::F32 => -0.125,
        _ => 77.0,
    };
    (0..n)
        .map(|i| match fill {
            Fill::Random => random(i),
            Fill::Constant => constant,
            Fill::HalfConstant => {
                let z = i / nx_ny;
                let nz = n / nx_ny;
                if z < nz / 2 {
                    constant
                } else {
                    random(i)
                }
            }
        })
        .collect()
}

#[derive(Clone, Debug)]
struct Case {
    ty: VoxelType,
    dims: [u64; 3],
    spacing: [f64; 3],
    brick: u32,
    halo: u32,
    fill: Fill,
    seed: u64,
}

fn store_of(c: &Case, vals: &[f64]) -> Store<MemStorage> {
    let vol = RawVolume::from_values(c.dims, c.ty, vals)
        .with_spacing(c.spacing)
        .with_origin([1.0, -2.0, 3.5]);
    let mut out = Cursor::new(Vec::new());
    let mut last_progress = (0, 0);
    let summary = write_store(
        &mut out,
        Path::new("roundtrip.bcs"),
        &mut vol.source(),
        WriteOptions {
            brick: c.brick,
            halo: c.halo,
            ..WriteOptions::default()
        },
        &mut |done, total| last_progress = (done, total),
        &AtomicBool::new(false),
    )
    .unwrap_or_else(|e| panic!("{c:?}: write failed: {e}"));
    assert_eq!(last_progress, (c.dims[2], c.dims[2]), "{c:?}: progress");
    let bytes = out.into_inner();
    assert_eq!(
        summary.file_bytes,
        bytes.len() as u64,
        "{c:?}: summary file size"
    );
    let store = Store::from_storage(MemStorage::new("roundtrip.bcs", bytes))
        .unwrap_or_else(|e| panic!("{c:?}: open failed: {e}"));
    let constant: u64 = (0..store.level_count())
        .map(|l| store.level(l).unwrap().constant_bricks())
        .sum();
    assert_eq!(summary.constant_bricks, constant, "{c:?}: constant count");
    assert_eq!(&summary.header, store.file_header(), "{c:?}: header");
    store
}

/// Writes and reads back `c`, checking everything; returns the number of constant bricks.
fn check(c: &Case) -> u64 {
    let [nx, ny, nz] = c.dims;
    let n = (nx * ny * nz) as usize;
    let vals = values(c.ty, n, c.seed, c.fill, (nx * ny) as usize);
    let store = store_of(c, &vals);
    let h = store.header();
    assert_eq!(h.dims, c.dims, "{c:?}");
    assert_eq!(h.voxel_type, c.ty, "{c:?}");
    assert_eq!(h.spacing, c.spacing, "{c:?}");
    assert_eq!(h.origin, [1.0, -2.0, 3.5], "{c:?}");
    assert_eq!((h.brick, h.halo), (c.brick, c.halo), "{c:?}");
    let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(
        (h.value_min, h.value_max),
        (lo, hi),
        "{c:?}: header value range"
    );

    let grid = store.grid().clone();
    let k = c.brick as u64;
    assert_eq!(
        grid.counts,
        [nx.div_ceil(k), ny.div_ceil(k), nz.div_ceil(k)],
        "{c:?}"
    );
    let at = |x: i64, y: i64, z: i64| -> f64 {
        let cl = |v: i64, n: u64| v.clamp(0, n as i64 - 1) as u64;
        vals[((cl(z, nz) * ny + cl(y, ny)) * nx + cl(x, nx)) as usize]
    };
    let h = c.halo as i64;
    let mut covered = vec![0u8; n];
    let mut constant = 0;
    for i in 0..grid.brick_count() {
        let b = store
            .read_brick(i)
            .unwrap_or_else(|e| panic!("{c:?}: brick {i}: {e}"));
        assert_eq!(b.index(), i);
        assert_eq!(b.halo(), c.halo);
        let bb = *b.bbox();
        assert_eq!(bb, grid.brick_box(i), "{c:?}: brick {i} box");
        assert_eq!(
            b.data().len() as u64,
            bb.voxel_count(),
            "{c:?}: brick {i} voxel count"
        );
        let o = bb.core_origin.map(|v| v as i64);
        let p = bb.padded.map(|v| v as i64);
        let (mut bmin, mut bmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for lz in 0..p[2] {
            for ly in 0..p[1] {
                for lx in 0..p[0] {
                    let v = [o[0] - h + lx, o[1] - h + ly, o[2] - h + lz];
                    let want = at(v[0], v[1], v[2]);
                    let got = b.voxel(v);
                    assert_eq!(
                        got,
                        Some(want),
                        "{c:?}: brick {i} voxel {v:?} (core origin {o:?})"
                    );
                    bmin = bmin.min(want);
                    bmax = bmax.max(want);
                    let l = [lx, ly, lz];
                    let core = (0..3).all(|a| l[a] >= h && l[a] - h < bb.core[a] as i64);
                    if core {
                        let idx = ((v[2] as u64 * ny + v[1] as u64) * nx + v[0] as u64) as usize;
                        covered[idx] += 1;
                    }
                }
            }
        }
        // Just outside the stored box.
        assert_eq!(b.voxel([o[0] - h - 1, o[1], o[2]]), None);
        assert_eq!(b.voxel([o[0] + p[0] - h, o[1], o[2]]), None);
        assert_eq!(b.voxel([o[0], o[1], o[2] + p[2] - h]), None);
        let e = store.entry(i);
        assert_eq!((e.min, e.max), (bmin, bmax), "{c:?}: brick {i} index range");
        assert_eq!(
            e.is_constant(),
            bmin == bmax,
            "{c:?}: brick {i} constant flag"
        );
        constant += e.is_constant() as u64;
    }
    assert!(
        covered.iter().all(|&c| c == 1),
        "{c:?}: every voxel is in exactly one brick core"
    );
    assert_eq!(store.constant_bricks(), constant);
    constant
}

#[test]
fn every_type_and_shape() {
    let dims_list: [[u64; 3]; 9] = [
        [1, 1, 1],
        [1, 7, 1],
        [3, 2, 2],
        [4, 4, 4],
        [5, 1, 9],
        [9, 6, 5],
        [16, 16, 16],
        [17, 3, 33],
        [2, 31, 7],
    ];
    let mut seed = 0;
    for ty in VOXEL_TYPES {
        for dims in dims_list {
            for brick in [4u32, 5, 7, 16] {
                for halo in [1u32, 2] {
                    let constant = check(&Case {
                        ty,
                        dims,
                        spacing: [0.5, 1.25, 3.0],
                        brick,
                        halo,
                        fill: Fill::Random,
                        seed,
                    });
                    if dims == [1, 1, 1] {
                        // One voxel, replicated into the halo: one constant brick.
                        assert_eq!(constant, 1, "{ty} 1x1x1 K={brick} halo {halo}");
                    }
                    seed += 1;
                }
            }
        }
    }
}

#[test]
fn largest_halo() {
    for ty in VOXEL_TYPES {
        for dims in [[1, 1, 1], [10, 9, 11]] {
            check(&Case {
                ty,
                dims,
                spacing: [1.0; 3],
                brick: 4,
                halo: 4,
                fill: Fill::Random,
                seed: 9,
            });
        }
    }
}

#[test]
fn constant_flags() {
    for ty in VOXEL_TYPES {
        // Everything constant: every brick is.
        let c = Case {
            ty,
            dims: [9, 10, 11],
            spacing: [1.0; 3],
            brick: 4,
            halo: 1,
            fill: Fill::Constant,
            seed: 1,
        };
        assert_eq!(check(&c), 3 * 3 * 3, "{ty}: all bricks constant");
        // The lower half constant: bz = 0 (z in -1..5 clamped, all < 8) is constant, the rest not.
        let c = Case {
            ty,
            dims: [9, 10, 16],
            spacing: [1.0; 3],
            brick: 4,
            halo: 1,
            fill: Fill::HalfConstant,
            seed: 2,
        };
        assert_eq!(check(&c), 3 * 3, "{ty}: one layer of constant bricks");
    }
}

/// Writes f32 voxels (x fastest) into a store in memory with K = 4, halo 1, and opens it.
fn f32_store(dims: [u64; 3], vals: &[f32]) -> Store<MemStorage> {
    RawVolume::from_slice(dims, vals).store_named(
        "nan.bcs",
        WriteOptions {
            brick: 4,
            halo: 1,
            ..WriteOptions::default()
        },
    )
}

/// `store_in_memory` is `write_store` into memory and `Store::from_storage` under the name
/// given, and passes the writer's errors on.
#[test]
fn store_in_memory_is_write_store_then_open() {
    let vol = RawVolume::random([11, 6, 5], VoxelType::I16, Content::Shapes, 4);
    let opts = WriteOptions {
        brick: 4,
        halo: 2,
        ..WriteOptions::default()
    };
    let store = store_in_memory(Path::new("mem.bcs"), &mut vol.source(), opts).unwrap();
    let mut out = Cursor::new(Vec::new());
    let summary = write_store(
        &mut out,
        Path::new("other-name.bcs"),
        &mut vol.source(),
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(store.storage().bytes(), &out.into_inner()[..]);
    assert_eq!(store.path(), Path::new("mem.bcs"));
    assert_eq!(store.file_header(), &summary.header);
    let bad = WriteOptions {
        brick: 4,
        halo: 0,
        ..WriteOptions::default()
    };
    match store_in_memory(Path::new("mem.bcs"), &mut vol.source(), bad) {
        Err(WriteError::Geometry(GeometryError::Halo(0))) => {}
        Err(e) => panic!("expected the halo error, got {e:?}"),
        Ok(_) => panic!("a halo of 0 was accepted"),
    }
}

fn range(store: &Store<MemStorage>) -> (f64, f64) {
    (store.header().value_min, store.header().value_max)
}

#[test]
fn f32_nan_and_infinity() {
    // Non-finite voxels are left out of every range; a brick without a finite voxel records
    // [0, 0] with FLAG_NO_FINITE and is left out of the header's range.
    let dims = [8u64, 4, 4];
    let mut vals = vec![f32::NAN; 128];
    for (i, v) in vals.iter_mut().enumerate() {
        let x = i % 8;
        if x >= 6 {
            *v = if i % 2 == 0 { f32::INFINITY } else { -2.5 };
        }
    }
    let store = f32_store(dims, &vals);
    assert_eq!(range(&store), (-2.5, -2.5));
    // Brick 0 (x in -1..5) is all NaN; brick 1 (x in 3..9) sees NaN, -2.5 and +inf.
    let b0 = store.read_brick(0).unwrap();
    assert!(b0.voxel([0, 0, 0]).unwrap().is_nan());
    let e0 = store.entry(0);
    assert!(!e0.has_finite() && !e0.is_constant(), "{e0:?}");
    assert_eq!((e0.min, e0.max, e0.flags), (0.0, 0.0, FLAG_NO_FINITE));
    let e1 = store.entry(1);
    assert_eq!((e1.min, e1.max), (-2.5, -2.5));
    assert!(
        e1.has_finite() && !e1.is_constant(),
        "one finite value among non-finite ones is not constant: {e1:?}"
    );
}

#[test]
fn f32_one_infinite_voxel_leaves_the_range_alone() {
    // Before: one -inf made the header's range [0, 0] (a black default render), one +inf made
    // it [lo, inf] (every render without --tf-range failed).
    let dims = [9u64, 5, 6];
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let ramp: Vec<f32> = (0..n).map(|i| 10.0 + i as f32 * 0.5).collect();
    let (lo, hi) = (10.0, 10.0 + (n - 1) as f64 * 0.5);
    for bad in [f32::NEG_INFINITY, f32::INFINITY, f32::NAN, -f32::NAN] {
        for at in [0, n / 2, n - 1] {
            let mut v = ramp.clone();
            v[at] = bad;
            let store = f32_store(dims, &v);
            let (mut wlo, mut whi) = (f64::INFINITY, f64::NEG_INFINITY);
            for x in v.iter().filter(|x| x.is_finite()) {
                wlo = wlo.min(*x as f64);
                whi = whi.max(*x as f64);
            }
            assert_eq!(range(&store), (wlo, whi), "{bad} at {at}");
            assert!(wlo >= lo && whi <= hi);
            assert!(store.index().iter().all(|e| e.has_finite()));
        }
    }
}

#[test]
fn f32_no_finite_voxel_at_all() {
    for fill in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let dims = [6u64, 5, 4];
        let mut v = vec![fill; 120];
        v[7] = f32::NAN;
        v[8] = f32::NEG_INFINITY;
        let store = f32_store(dims, &v);
        assert_eq!(range(&store), (0.0, 0.0), "{fill}");
        assert_eq!(store.constant_bricks(), 0, "{fill}");
        for e in store.index() {
            assert_eq!(
                (e.min, e.max, e.flags),
                (0.0, 0.0, FLAG_NO_FINITE),
                "{fill}"
            );
        }
    }
}

#[test]
fn header_range_is_the_union_of_the_bricks_ranges() {
    // Random f32 volumes with random non-finite voxels, some whole regions non-finite.
    let mut rng = Rng::new(77);
    for case in 0..60 {
        let dims = [
            1 + rng.next_u64() % 13,
            1 + rng.next_u64() % 11,
            1 + rng.next_u64() % 9,
        ];
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let p_bad = rng.next_u64() % 5; // 0: none, 4: most
        let hole = rng.next_u64() & 1 == 0; // x < nx/2 all non-finite
        let v: Vec<f32> = (0..n)
            .map(|i| {
                let x = i as u64 % dims[0];
                let r = rng.next_u64();
                if (hole && 2 * x < dims[0]) || r % 5 < p_bad {
                    [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][(r >> 8) as usize % 3]
                } else {
                    (r >> 16) as u16 as f32 * 0.25 - 3000.0
                }
            })
            .collect();
        let store = f32_store(dims, &v);
        let union = store
            .index()
            .iter()
            .filter(|e| e.has_finite())
            .map(|e| (e.min, e.max))
            .reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
            .unwrap_or((0.0, 0.0));
        assert_eq!(range(&store), union, "case {case} {dims:?}");
        let finite: Vec<f64> = v
            .iter()
            .filter(|x| x.is_finite())
            .map(|&x| x as f64)
            .collect();
        let want = if finite.is_empty() {
            (0.0, 0.0)
        } else {
            (
                finite.iter().cloned().fold(f64::INFINITY, f64::min),
                finite.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        assert_eq!(range(&store), want, "case {case} {dims:?}");
        // Every brick: its range is that of its finite voxels, its flags say the rest.
        for i in 0..store.grid().brick_count() {
            let b = store.read_brick(i).unwrap();
            let vals: Vec<f64> = (0..b.data().len()).map(|j| b.data().get(j)).collect();
            let fin: Vec<f64> = vals.iter().cloned().filter(|x| x.is_finite()).collect();
            let e = store.entry(i);
            if fin.is_empty() {
                assert_eq!((e.min, e.max, e.flags), (0.0, 0.0, FLAG_NO_FINITE));
            } else {
                let lo = fin.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = fin.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                assert_eq!((e.min, e.max), (lo, hi), "case {case} brick {i}");
                let constant = lo == hi && fin.len() == vals.len();
                assert_eq!(e.flags, constant as u32, "case {case} brick {i}");
            }
        }
    }
}

fn voxel_type() -> impl Strategy<Value = VoxelType> {
    prop_oneof![
        Just(VoxelType::U8),
        Just(VoxelType::U16),
        Just(VoxelType::I16),
        Just(VoxelType::F32)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn random_small_volumes(
        ty in voxel_type(),
        nx in 1u64..=20, ny in 1u64..=20, nz in 1u64..=20,
        brick in 4u32..=9,
        halo in 1u32..=4,
        constant in prop::bool::weighted(0.15),
        seed in any::<u64>(),
        sx in 0.1f64..10.0, sz in 0.1f64..10.0,
    ) {
        check(&Case {
            ty,
            dims: [nx, ny, nz],
            spacing: [sx, 1.0, sz],
            brick,
            halo,
            fill: if constant { Fill::HalfConstant } else { Fill::Random },
            seed,
        });
    }
}
