//! Stores of several channels (`docs/format.md` § Channels): written from one source per
//! channel, each channel's planes and index entries equal those of the one-channel store of
//! that channel, every level; one channel stays a version-2 store.

use std::path::Path;

use brickcast_store::{
    store_in_memory, store_in_memory_channels, Compression, MemSource, MemStorage, Store,
    StoreError, VolumeMeta, VolumeSource, VoxelType, WriteOptions,
};

fn meta(dims: [u64; 3], ty: VoxelType) -> VolumeMeta {
    VolumeMeta {
        dims,
        voxel_type: ty,
        spacing: [1.0, 1.5, 2.0],
        origin: [0.0; 3],
    }
}

/// Channel `c` of a small test volume: a different pattern per channel.
fn voxels(dims: [u64; 3], c: u64) -> Vec<u8> {
    let n = dims.iter().product::<u64>();
    (0..n)
        .flat_map(|i| {
            let v = ((i * (3 + 2 * c) + c * 17) % 1000) as u16;
            v.to_le_bytes()
        })
        .collect()
}

fn opts(compression: Compression) -> WriteOptions {
    WriteOptions {
        brick: 8,
        halo: 2,
        compression,
        ..WriteOptions::default()
    }
}

fn multi(dims: [u64; 3], c: u64, o: WriteOptions) -> Store<MemStorage> {
    let mut srcs: Vec<MemSource> = (0..c)
        .map(|k| MemSource::new(meta(dims, VoxelType::U16), voxels(dims, k)))
        .collect();
    let mut refs: Vec<&mut dyn VolumeSource> = srcs
        .iter_mut()
        .map(|s| s as &mut dyn VolumeSource)
        .collect();
    store_in_memory_channels(Path::new("multi"), &mut refs, o).unwrap()
}

fn single(dims: [u64; 3], c: u64, o: WriteOptions) -> Store<MemStorage> {
    let mut s = MemSource::new(meta(dims, VoxelType::U16), voxels(dims, c));
    store_in_memory(Path::new("single"), &mut s, o).unwrap()
}

#[test]
fn each_channel_is_the_one_channel_store_of_it_at_every_level() {
    let dims = [19, 13, 11];
    for comp in [Compression::None, Compression::Lz4, Compression::Zstd(3)] {
        let m = multi(dims, 3, opts(comp));
        assert_eq!(m.file_header().version, 3);
        assert_eq!(m.channels(), 3);
        let singles: Vec<_> = (0..3).map(|c| single(dims, c, opts(comp))).collect();
        assert_eq!(m.level_count(), singles[0].level_count());
        for l in 0..m.level_count() {
            let ml = m.level(l).unwrap();
            for b in 0..ml.grid().brick_count() {
                let brick = ml.read_brick(b).unwrap();
                assert_eq!(brick.channels(), 3);
                let n = brick.plane_len();
                for (c, s) in singles.iter().enumerate() {
                    let sl = s.level(l).unwrap();
                    let e = *ml.channel_entry(b, c as u32);
                    let se = *sl.entry(b);
                    assert_eq!(
                        (e.min, e.max, e.crc, e.length),
                        (se.min, se.max, se.crc, se.length)
                    );
                    assert_eq!(e.flags, se.flags, "level {l} brick {b} channel {c}");
                    let sb = sl.read_brick(b).unwrap();
                    for i in 0..n {
                        assert_eq!(brick.data().get(c * n + i), sb.data().get(i));
                    }
                }
            }
        }
        for (c, s) in singles.iter().enumerate() {
            let h = s.header();
            assert_eq!(m.channel_range(c as u32), (h.value_min, h.value_max));
        }
    }
}

#[test]
fn one_channel_is_still_version_2_byte_for_byte() {
    let dims = [9, 9, 9];
    let m = multi(dims, 1, opts(Compression::None));
    let s = single(dims, 0, opts(Compression::None));
    assert_eq!(m.file_header().version, 2);
    assert_eq!(m.channels(), 1);
    let (a, b) = (m.into_storage().unwrap(), s.into_storage().unwrap());
    assert_eq!(a.bytes(), b.bytes());
}

#[test]
fn a_corrupt_plane_is_named_and_disagreeing_channels_are_refused() {
    let dims = [9, 9, 9];
    let m = multi(dims, 2, opts(Compression::None));
    let e = *m.channel_entry(0, 1);
    let mut bytes = m.into_storage().unwrap().bytes().to_vec();
    bytes[e.offset as usize + 3] ^= 1;
    let m = Store::from_storage(MemStorage::new(Path::new("bad"), bytes)).unwrap();
    let err = m.read_brick(0).unwrap_err();
    assert!(matches!(err, StoreError::BrickChecksum { .. }), "{err}");
    assert!(!err.to_string().contains('\n'));

    let mut a = MemSource::new(meta(dims, VoxelType::U16), voxels(dims, 0));
    let d2 = [9, 9, 8];
    let mut b = MemSource::new(meta(d2, VoxelType::U16), voxels(d2, 1));
    let mut refs: Vec<&mut dyn VolumeSource> = vec![&mut a, &mut b];
    let err = store_in_memory_channels(Path::new("x"), &mut refs, opts(Compression::None))
        .err()
        .unwrap();
    assert!(err.to_string().contains("channel 1 is 9x9x8"), "{err}");
    let mut none: Vec<&mut dyn VolumeSource> = vec![];
    assert!(store_in_memory_channels(Path::new("x"), &mut none, opts(Compression::None)).is_err());
}
