//! Multiresolution levels (format version 2): every voxel of every level against an
//! independent implementation of the level rule (`brickcast_testkit::levels`), the level table and the views
//! of `Store::level`, which levels `Levels` adds, the file layout (bricks of all levels
//! interleaved in completion order), and version-1 stores (a checked-in file written by an
//! earlier build, and stores rewritten to the version-1 layout here).

use std::io::Cursor;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use brickcast_store::{
    level_dims, max_coarser_levels, write_store, GeometryError, Header, IndexEntry, LevelInfo,
    Levels, MemSource, MemStorage, Phantom, Store, StoreError, VolumeMeta, VolumeSource, VoxelType,
    WriteError, WriteOptions, FLAG_CONSTANT, FLAG_NO_FINITE, HEADER_BYTES, INDEX_ENTRY_BYTES,
};

use brickcast_testkit::levels::{levels_of, same_voxel, RefVolume};

/// splitmix64.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

const TYPES: [VoxelType; 4] = [
    VoxelType::U8,
    VoxelType::U16,
    VoxelType::I16,
    VoxelType::F32,
];

/// Random little-endian voxels of `ty`: the type's extremes included (sums at the edges of
/// the integer range, rounding of negative means), and for f32 some NaN and ±∞ (`bad` in
/// percent) and, when `hole`, a slab of x with no finite voxel at all.
fn random_voxels(ty: VoxelType, dims: [u64; 3], seed: u64, bad: u64, hole: bool) -> Vec<u8> {
    let mut rng = Rng(seed);
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let mut out = Vec::with_capacity(n * ty.size());
    for i in 0..n {
        let r = rng.next();
        let x = i as u64 % dims[0];
        match ty {
            VoxelType::U8 => out.push(if r.is_multiple_of(7) { 255 } else { r as u8 }),
            VoxelType::U16 => out.extend(
                if r.is_multiple_of(7) {
                    u16::MAX
                } else {
                    r as u16
                }
                .to_le_bytes(),
            ),
            VoxelType::I16 => out.extend(
                match r % 9 {
                    0 => i16::MIN,
                    1 => i16::MAX,
                    2 => -1,
                    _ => r as i16,
                }
                .to_le_bytes(),
            ),
            VoxelType::F32 => {
                let v = if (hole && 2 * x < dims[0]) || (r >> 8) % 100 < bad {
                    [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][(r >> 40) as usize % 3]
                } else if r.is_multiple_of(13) {
                    // Magnitudes far apart: the f64 sum is not exact, so order matters.
                    [3.0e38f32, -3.0e38, 1.0e-38, -0.0][(r >> 20) as usize % 4]
                } else {
                    ((r >> 16) as u16 as f32 - 30000.0) * 0.37
                };
                out.extend(v.to_le_bytes());
            }
        }
    }
    out
}

fn write(meta: VolumeMeta, le: Vec<u8>, opts: WriteOptions) -> Result<Vec<u8>, WriteError> {
    let mut out = Cursor::new(Vec::new());
    write_store(
        &mut out,
        Path::new("levels.bcs"),
        &mut MemSource::new(meta, le),
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )?;
    Ok(out.into_inner())
}

fn open(bytes: Vec<u8>) -> Store<MemStorage> {
    Store::from_storage(MemStorage::new("levels.bcs", bytes)).expect("the store opens")
}

fn meta(dims: [u64; 3], ty: VoxelType, spacing: [f64; 3]) -> VolumeMeta {
    VolumeMeta {
        dims,
        voxel_type: ty,
        spacing,
        origin: [0.5, 0.0, -1.0],
    }
}

/// Every brick of every level of `store` holds exactly the reference voxels (core and halo,
/// edge replication at the level's own faces), with the index ranges and flags of its stored
/// voxels; the level table says what the rule says.
fn check_levels(what: &str, store: &Store<MemStorage>, reference: &[RefVolume]) {
    let file = store.file_header().clone();
    assert_eq!(store.level_count() as usize, reference.len(), "{what}");
    assert_eq!(file.level_count as usize, reference.len(), "{what}");
    let s0 = file.spacing;
    let mut first = 0u64;
    let mut total = 0u64;
    for (l, want) in reference.iter().enumerate() {
        let info: &LevelInfo = &store.levels()[l];
        let view = store.level(l as u32).unwrap();
        let w = format!("{what}, level {l}");
        assert_eq!(view.level_index(), l as u32, "{w}");
        assert_eq!(view.level_info(), info, "{w}");
        assert_eq!(info.level, l as u32, "{w}");
        assert_eq!(info.dims, want.dims, "{w}: dims");
        assert_eq!(info.dims, level_dims(file.dims, l as u32), "{w}");
        let f = (1u64 << l) as f64;
        assert_eq!(info.spacing, s0.map(|s| s * f), "{w}: spacing");
        assert_eq!(info.offset, s0.map(|s| (f - 1.0) / 2.0 * s), "{w}: offset");
        assert_eq!(info.first_brick, first, "{w}: first brick");
        let k = file.brick as u64;
        assert_eq!(
            info.brick_count,
            want.dims.iter().map(|d| d.div_ceil(k)).product::<u64>(),
            "{w}: brick count"
        );
        first += info.brick_count;
        // The view looks like a store of this level alone.
        let h = view.header();
        assert_eq!(h.dims, info.dims, "{w}");
        assert_eq!(h.spacing, info.spacing, "{w}");
        assert_eq!(h.brick_count, info.brick_count, "{w}");
        assert_eq!(
            Header {
                dims: file.dims,
                spacing: file.spacing,
                brick_count: file.brick_count,
                ..h.clone()
            },
            file,
            "{w}: the rest of the view's header is the file's"
        );
        assert_eq!(view.grid(), &info.grid, "{w}");
        assert_eq!(view.index().len() as u64, info.brick_count, "{w}");
        assert!(
            std::ptr::eq(view.storage(), store.storage()),
            "{w}: shared storage"
        );
        let mut bytes = 0;
        let mut constant = 0;
        let hw = file.halo as i64;
        for i in 0..info.brick_count {
            let b = view
                .read_brick(i)
                .unwrap_or_else(|e| panic!("{w}: brick {i}: {e}"));
            assert_eq!(b.index(), i, "{w}: brick indices are the level's own");
            assert_eq!(*b.bbox(), info.grid.brick_box(i), "{w}");
            let o = b.bbox().core_origin.map(|v| v as i64);
            let p = b.bbox().padded.map(|v| v as i64);
            let (mut lo, mut hi, mut all_finite) = (f64::INFINITY, f64::NEG_INFINITY, true);
            for z in 0..p[2] {
                for y in 0..p[1] {
                    for x in 0..p[0] {
                        let v = [o[0] - hw + x, o[1] - hw + y, o[2] - hw + z];
                        let got = b.voxel(v).unwrap();
                        let exp = want.at(v);
                        assert!(
                            same_voxel(want.ty, got, exp),
                            "{w}: brick {i} voxel {v:?}: stored {got}, the rule gives {exp}"
                        );
                        if exp.is_finite() {
                            lo = lo.min(exp);
                            hi = hi.max(exp);
                        } else {
                            all_finite = false;
                        }
                    }
                }
            }
            let e = view.entry(i);
            if lo > hi {
                assert_eq!(
                    (e.min, e.max, e.flags),
                    (0.0, 0.0, FLAG_NO_FINITE),
                    "{w}: {i}"
                );
            } else {
                assert_eq!((e.min, e.max), (lo, hi), "{w}: brick {i} range");
                let c = lo == hi && all_finite;
                assert_eq!(e.flags, if c { FLAG_CONSTANT } else { 0 }, "{w}: {i}");
                constant += c as u64;
            }
            bytes += e.length;
        }
        assert_eq!(info.bytes, bytes, "{w}: bytes");
        assert_eq!(view.constant_bricks(), constant, "{w}");
        total += bytes;
    }
    assert_eq!(
        first, file.brick_count,
        "{what}: the header counts every level"
    );
    assert_eq!(
        total, file.data_bytes,
        "{what}: the bricks fill the data area"
    );
    // The header's range is that of level 0's finite voxels.
    let fin: Vec<f64> = reference[0]
        .vals
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let range = if fin.is_empty() {
        (0.0, 0.0)
    } else {
        (
            fin.iter().copied().fold(f64::INFINITY, f64::min),
            fin.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    assert_eq!(
        (file.value_min, file.value_max),
        range,
        "{what}: header range"
    );
}

/// Writes `dims` of `ty` with every level the volume has, and checks them all.
fn round_trip(ty: VoxelType, dims: [u64; 3], brick: u32, halo: u32, seed: u64, levels: Levels) {
    let le = random_voxels(ty, dims, seed, 15, seed.is_multiple_of(3));
    let spacing = [0.5, 1.25, 3.0];
    let bytes = write(
        meta(dims, ty, spacing),
        le.clone(),
        WriteOptions {
            brick,
            halo,
            levels,
            ..WriteOptions::default()
        },
    )
    .unwrap();
    let store = open(bytes);
    let coarser = levels.resolve(dims, brick).unwrap();
    let reference = levels_of(RefVolume::from_le(dims, ty, &le), coarser as usize);
    check_levels(
        &format!("{ty} {dims:?} K={brick} h={halo} {levels}"),
        &store,
        &reference,
    );
}

#[test]
fn every_level_of_every_type_and_shape_follows_the_rule() {
    let dims_list: [[u64; 3]; 12] = [
        [1, 1, 1],
        [2, 1, 1],
        [1, 7, 1],
        [3, 2, 2],
        [5, 1, 9],
        [9, 6, 5],
        [16, 16, 16],
        [17, 3, 33],
        [2, 31, 7],
        [13, 13, 13],
        [40, 1, 5],
        [33, 20, 9],
    ];
    let mut runs = 0u64;
    for ty in TYPES {
        for dims in dims_list {
            for (brick, halo) in [(4u32, 1u32), (5, 2), (7, 3), (16, 1), (32, 2)] {
                // Every level the volume has (down to 1×1×1), so small K and large K alike
                // reach the smallest levels.
                round_trip(
                    ty,
                    dims,
                    brick,
                    halo,
                    runs,
                    Levels::Count(max_coarser_levels(dims)),
                );
                runs += 1;
            }
        }
    }
    assert_eq!(runs, 4 * 12 * 5);
}

#[test]
fn auto_levels_stop_at_one_brick() {
    for ty in TYPES {
        for (dims, brick) in [([9u64, 6, 5], 4u32), ([33, 20, 9], 8), ([16, 16, 16], 16)] {
            round_trip(ty, dims, brick, 1, 7, Levels::Auto);
            let bytes = write(
                meta(dims, ty, [1.0; 3]),
                random_voxels(ty, dims, 1, 0, false),
                WriteOptions {
                    brick,
                    halo: 1,
                    levels: Levels::Auto,
                    ..WriteOptions::default()
                },
            )
            .unwrap();
            let store = open(bytes);
            let last = store.levels().last().unwrap();
            assert!(
                last.dims.iter().all(|&d| d <= brick as u64),
                "{dims:?} K={brick}: the last level fits one brick: {:?}",
                last.dims
            );
            assert_eq!(last.brick_count, 1);
            if store.level_count() > 1 {
                let before = &store.levels()[store.level_count() as usize - 2];
                assert!(before.dims.iter().any(|&d| d > brick as u64), "{dims:?}");
            }
        }
    }
}

#[test]
fn level_counts_are_exact_and_bounded() {
    let dims = [20u64, 9, 3];
    assert_eq!(max_coarser_levels(dims), 5); // 20 → 10 → 5 → 3 → 2 → 1
    for n in 0..=5 {
        let bytes = write(
            meta(dims, VoxelType::U8, [1.0; 3]),
            random_voxels(VoxelType::U8, dims, n as u64, 0, false),
            WriteOptions {
                brick: 4,
                halo: 1,
                levels: Levels::Count(n),
                ..WriteOptions::default()
            },
        )
        .unwrap();
        let store = open(bytes);
        assert_eq!(store.level_count(), n + 1);
        assert_eq!(store.file_header().version, 2);
    }
    // A level past 1×1×1 is refused, naming what the volume allows.
    let e = write(
        meta(dims, VoxelType::U8, [1.0; 3]),
        random_voxels(VoxelType::U8, dims, 0, 0, false),
        WriteOptions {
            brick: 4,
            halo: 1,
            levels: Levels::Count(6),
            ..WriteOptions::default()
        },
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            WriteError::Geometry(GeometryError::Levels {
                requested: 6,
                max: 5,
                ..
            })
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "6 coarser levels: a 20x9x3 volume has at most 5 (level 5 is 1x1x1)"
    );
    // Auto on a volume that fits one brick: level 0 only, but still version 2.
    let store = open(
        write(
            meta([4, 4, 4], VoxelType::U8, [1.0; 3]),
            vec![7; 64],
            WriteOptions {
                brick: 4,
                halo: 1,
                levels: Levels::Auto,
                ..WriteOptions::default()
            },
        )
        .unwrap(),
    );
    assert_eq!(store.level_count(), 1);
    assert_eq!(store.levels()[0].brick_count, 1);
}

#[test]
fn f32_blocks_without_a_finite_voxel_are_the_quiet_nan() {
    // x < 4 all NaN or infinite: level 1's x < 2 has no finite member, its voxels are NaN
    // (0x7FC00000 exactly); x = 2 averages one finite pair with one all-NaN pair.
    let dims = [8u64, 2, 2];
    let vals: Vec<f32> = (0..32)
        .map(|i| match i % 8 {
            0 => f32::INFINITY,
            1..=3 => f32::from_bits(0x7fa0_0001), // a signalling NaN payload
            4 => 1.0,
            5 => 2.0,
            _ => 10.0,
        })
        .collect();
    let le: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let bytes = write(
        meta(dims, VoxelType::F32, [1.0; 3]),
        le,
        WriteOptions {
            brick: 4,
            halo: 1,
            levels: Levels::Count(1),
            ..WriteOptions::default()
        },
    )
    .unwrap();
    let store = open(bytes.clone());
    let l1 = store.level(1).unwrap();
    assert_eq!(l1.header().dims, [4, 1, 1]);
    let e = *l1.entry(0);
    let raw = &bytes[e.offset as usize..(e.offset + e.length) as usize];
    // Stored box: x in -1..=4 (clamped to 0..=3), y and z in -1..=1 (all 0): row of x = 0,0,1,2,3,3.
    let row: Vec<u32> = raw[..24]
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let nan = 0x7fc0_0000;
    assert_eq!(
        row,
        [
            nan,
            nan,
            nan,
            1.5f32.to_bits(),
            10.0f32.to_bits(),
            10.0f32.to_bits()
        ]
    );
    assert_eq!((e.min, e.max, e.flags), (1.5, 10.0, 0));
}

#[test]
fn integer_means_round_half_up_and_floor_negative_sums() {
    // One block per case: 2×2×2 voxels → one voxel of level 1.
    let cases: [(VoxelType, [f64; 8], f64); 6] = [
        (VoxelType::U8, [0., 0., 0., 0., 0., 0., 0., 4.], 1.0), // 4/8 = 0.5 rounds up
        (VoxelType::U8, [0., 0., 0., 0., 0., 0., 0., 3.], 0.0),
        (VoxelType::U8, [255.; 8], 255.0),
        (
            VoxelType::U16,
            [
                65535., 65535., 65535., 65535., 65535., 65535., 65535., 65534.,
            ],
            65535.0,
        ),
        (VoxelType::I16, [0., 0., 0., 0., 0., 0., 0., -5.], -1.0), // floor(-1/8) = -1
        (VoxelType::I16, [0., 0., 0., 0., 0., 0., 0., -4.], 0.0),  // floor(0/8): -0.5 rounds up
    ];
    for (ty, vals, want) in cases {
        let le: Vec<u8> = vals
            .iter()
            .flat_map(|&v| match ty {
                VoxelType::U8 => vec![v as u8],
                VoxelType::U16 => (v as u16).to_le_bytes().to_vec(),
                _ => (v as i16).to_le_bytes().to_vec(),
            })
            .collect();
        let store = open(
            write(
                meta([2, 2, 2], ty, [1.0; 3]),
                le,
                WriteOptions {
                    brick: 4,
                    halo: 1,
                    levels: Levels::Count(1),
                    ..WriteOptions::default()
                },
            )
            .unwrap(),
        );
        let got = store
            .level(1)
            .unwrap()
            .read_brick(0)
            .unwrap()
            .voxel([0, 0, 0]);
        assert_eq!(got, Some(want), "{ty} {vals:?}");
    }
}

#[test]
fn views_refuse_levels_the_store_does_not_have() {
    let store = open(
        write(
            meta([9, 6, 5], VoxelType::U16, [1.0; 3]),
            random_voxels(VoxelType::U16, [9, 6, 5], 3, 0, false),
            WriteOptions {
                brick: 4,
                halo: 1,
                levels: Levels::Count(2),
                ..WriteOptions::default()
            },
        )
        .unwrap(),
    );
    assert_eq!(store.level_count(), 3);
    match store.level(3) {
        Err(
            e @ StoreError::NoSuchLevel {
                level: 3, count: 3, ..
            },
        ) => {
            assert_eq!(
                e.to_string(),
                "levels.bcs: no level 3 (the store has 3 levels: 0..=2)"
            )
        }
        Err(e) => panic!("{e:?}"),
        Ok(_) => panic!("level 3 of 3 opened"),
    }
    assert!(store.level(u32::MAX).is_err());
    // A view of a view is a view of the file.
    let l2 = store.level(1).unwrap().level(2).unwrap();
    assert_eq!(l2.level_index(), 2);
    assert_eq!(l2.header().dims, [3, 2, 2]);
    assert_eq!(store.level(0).unwrap().header(), store.header());
}

#[test]
fn bricks_of_all_levels_are_interleaved_in_completion_order() {
    // 64×64×64 with K = 8: level 1 (32³) completes a layer every two layers of level 0, so its
    // bricks lie between level 0's; each level's bricks are in index order in the file.
    let dims = [64u64, 64, 64];
    let mut src = Phantom::new(dims, VoxelType::U8, 2);
    let mut out = Cursor::new(Vec::new());
    write_store(
        &mut out,
        Path::new("p.bcs"),
        &mut src,
        WriteOptions {
            brick: 8,
            halo: 1,
            levels: Levels::Auto,
            ..WriteOptions::default()
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .unwrap();
    let store = open(out.into_inner());
    assert_eq!(store.level_count(), 4); // 64, 32, 16, 8
    let l0 = store.level(0).unwrap();
    let l1 = store.level(1).unwrap();
    for view in [&l0, &l1] {
        let offsets: Vec<u64> = view.index().iter().map(|e| e.offset).collect();
        assert!(
            offsets.windows(2).all(|w| w[0] < w[1]),
            "index order is file order"
        );
    }
    let first_l1 = l1.entry(0).offset;
    let last_l0 = l0.index().last().unwrap().offset;
    assert!(
        first_l1 < last_l0,
        "level 1's first brick ({first_l1}) is written before level 0 is done ({last_l0})"
    );
    // Level 1's first layer (z 0..8 plus halo 1 → level-0 slices 0..18) completes after
    // level 0's second layer (slices up to 17) and before its third.
    let per_layer = l0.grid().counts[0] * l0.grid().counts[1];
    let end_of_layer = |bz: u64| {
        let e = l0.entry((bz + 1) * per_layer - 1);
        e.offset + e.length
    };
    assert!(first_l1 >= end_of_layer(1) && first_l1 < l0.entry(3 * per_layer).offset);
    let _ = end_of_layer(0);
}

// ---------------------------------------------------------------- version 1

/// Rewrites a version-2 store of one level into the version-1 layout: no level table, the
/// index at 256, the data at the version-1 offset.
fn to_v1(v2: &[u8]) -> Vec<u8> {
    let h = Header::decode(v2[..HEADER_BYTES].try_into().unwrap()).unwrap();
    assert_eq!((h.version, h.level_count), (2, 1));
    let n = h.brick_count as usize;
    let d1 = Header::data_offset_for(h.brick_count);
    let mut index = vec![0u8; n * INDEX_ENTRY_BYTES];
    for (i, chunk) in index.chunks_exact_mut(INDEX_ENTRY_BYTES).enumerate() {
        let at = h.index_offset as usize + i * INDEX_ENTRY_BYTES;
        let mut e = IndexEntry::decode(&v2[at..at + INDEX_ENTRY_BYTES]);
        e.offset = e.offset - h.data_offset + d1;
        e.encode(chunk);
    }
    let v1 = Header {
        version: 1,
        index_offset: HEADER_BYTES as u64,
        data_offset: d1,
        index_crc: crc32fast::hash(&index),
        level_count: 1,
        level_crc: 0,
        ..h.clone()
    };
    let mut out = v1.encode().to_vec();
    out.extend(&index);
    out.resize(d1 as usize, 0);
    out.extend(&v2[h.data_offset as usize..]);
    out
}

#[test]
fn version_1_stores_open_as_one_level() {
    for ty in TYPES {
        for dims in [[1u64, 1, 1], [9, 6, 5], [17, 3, 33]] {
            let le = random_voxels(ty, dims, 5, 10, false);
            let v2 = write(
                meta(dims, ty, [1.0, 2.0, 0.5]),
                le.clone(),
                WriteOptions {
                    brick: 4,
                    halo: 2,
                    levels: Levels::Count(0),
                    ..WriteOptions::default()
                },
            )
            .unwrap();
            let a = open(v2.clone());
            let b = open(to_v1(&v2));
            assert_eq!(b.header().version, 1);
            assert_eq!(b.level_count(), 1);
            assert_eq!(b.levels().len(), 1);
            assert_eq!(b.levels()[0].first_brick, 0);
            assert_eq!(b.levels()[0].offset, [0.0; 3]);
            assert_eq!(b.file_header(), b.header());
            check_levels(
                &format!("v1 {ty} {dims:?}"),
                &b,
                &[RefVolume::from_le(dims, ty, &le)],
            );
            // The same bricks, byte for byte, as the version-2 store of one level.
            for i in 0..a.grid().brick_count() {
                let (mut x, mut y) = (Vec::new(), Vec::new());
                a.read_brick_bytes(i, &mut x).unwrap();
                b.read_brick_bytes(i, &mut y).unwrap();
                assert_eq!(x, y, "{ty} {dims:?}: brick {i}");
            }
            // The version-1 rules stay: a codec byte is an unknown flag there.
            let mut bad = to_v1(&v2);
            let at = HEADER_BYTES + 36;
            bad[at + 1] = 1;
            let crc = crc32fast::hash(&bad[HEADER_BYTES..HEADER_BYTES + b.index().len() * 40]);
            bad[144..148].copy_from_slice(&crc.to_le_bytes());
            let crc = crc32fast::hash(&bad[..252]);
            bad[252..256].copy_from_slice(&crc.to_le_bytes());
            let e = Store::from_storage(MemStorage::new("v1.bcs", bad))
                .err()
                .expect("a version-1 entry with bit 8 set is refused");
            assert!(e.to_string().contains("unknown flag bits 0x100"), "{e}");
        }
    }
}

/// A store written by an earlier build (format version 1):
/// `brickcast generate -o v1-phantom-11x9x7-u16.bcs --dims 11,9,7 --dtype u16 --brick 4`.
const V1_FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/v1-phantom-11x9x7-u16.bcs"
);

#[test]
fn a_version_1_file_from_an_earlier_build_reads_exactly() {
    let store = Store::open(V1_FIXTURE).expect("the version-1 fixture opens");
    let h = store.header();
    assert_eq!(h.version, 1);
    assert_eq!((h.dims, h.brick, h.halo), ([11, 9, 7], 4, 1));
    assert_eq!(store.level_count(), 1);
    assert_eq!(store.levels()[0].brick_count, 18);
    assert!(store.level(1).is_err());
    // Its voxels are the phantom's, which this build generates the same way.
    let mut src = Phantom::new([11, 9, 7], VoxelType::U16, 1);
    let mut le = Vec::new();
    let mut slice = vec![0u8; src.meta().slice_bytes()];
    for _ in 0..7 {
        src.read_slice(&mut slice).unwrap();
        le.extend(&slice);
    }
    let vol = RefVolume::from_le([11, 9, 7], VoxelType::U16, &le);
    let hw = 1i64;
    for i in 0..18 {
        let b = store.read_brick(i).unwrap();
        let o = b.bbox().core_origin.map(|v| v as i64);
        let p = b.bbox().padded.map(|v| v as i64);
        for z in 0..p[2] {
            for y in 0..p[1] {
                for x in 0..p[0] {
                    let v = [o[0] - hw + x, o[1] - hw + y, o[2] - hw + z];
                    assert_eq!(b.voxel(v), Some(vol.at(v)), "brick {i} voxel {v:?}");
                }
            }
        }
    }
}
