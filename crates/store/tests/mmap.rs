//! Stores opened with `MmapChoice::auto`: uncompressed, aligned bricks are views of the file's
//! mapping (no copy) holding exactly the voxels `pread` gives; misaligned ones (after a
//! compressed brick) and compressed ones are decoded from the mapped bytes; a corrupt brick
//! gives the same one-line error either way; storage that emulates a device is never mapped.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use brickcast_store::{
    Compression, FaultyStorage, FileStorage, Levels, MemStorage, MmapChoice, Storage, Store,
    StoreError, ThrottledStorage, VoxelType, WriteOptions, CODEC_NONE,
};
use brickcast_testkit::{Content, RawVolume};

/// Mapping permitted.
fn auto() -> MmapChoice {
    // SAFETY: every store of these tests is a temporary file that nothing changes while open.
    unsafe { MmapChoice::auto() }
}

fn opts(compression: Compression) -> WriteOptions {
    WriteOptions {
        brick: 8,
        halo: 2,
        levels: Levels::Auto,
        compression,
    }
}

/// The store file of `vol` written with `o` under `dir`.
fn write(dir: &Path, name: &str, vol: &RawVolume, o: WriteOptions) -> PathBuf {
    let path = dir.join(name);
    let bytes = brickcast_testkit::store_bytes(&path, &mut vol.source(), o);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Every brick of every level of `p` (read) and `m` (mapped) holds the same voxels, bit for
/// bit, and the same minimum. Returns how many of `m`'s bricks were views of the mapping.
fn same_bricks(p: &Store, m: &Store, what: &str) -> usize {
    let mut mapped = 0;
    for l in 0..p.level_count() {
        let (p, m) = (p.level(l).unwrap(), m.level(l).unwrap());
        let mut spare = None;
        for i in 0..p.grid().brick_count() {
            let a = p.read_brick(i).unwrap();
            // Through the readers' path too, with a spare buffer (of a mapped brick, after
            // the first: it cannot be reused, and must not be written into).
            let b = m
                .read_brick_reusing(i, &mut Vec::new(), spare.take())
                .unwrap();
            let (x, y) = (a.data(), b.data());
            assert_eq!(x.len(), y.len(), "{what}: level {l} brick {i}");
            for v in 0..x.len() {
                assert_eq!(
                    x.get(v).to_bits(),
                    y.get(v).to_bits(),
                    "{what}: level {l} brick {i} voxel {v}"
                );
            }
            assert_eq!(a.min().to_bits(), b.min().to_bits(), "{what}: brick {i}");
            assert!(
                !x.is_mapped(),
                "{what}: a store read with pread maps nothing"
            );
            mapped += y.is_mapped() as usize;
            spare = Some(b.into_data());
        }
    }
    mapped
}

#[test]
fn mapped_bricks_equal_read_bricks_for_every_voxel_type() {
    let d = tempfile::tempdir().unwrap();
    for (seed, ty) in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ]
    .into_iter()
    .enumerate()
    {
        let vol = RawVolume::random([21, 17, 13], ty, Content::Noise, seed as u64 + 1);
        let path = write(
            d.path(),
            &format!("{ty}.bcs"),
            &vol,
            opts(Compression::None),
        );
        let p = Store::open(&path).unwrap();
        let m = Store::open_with(&path, auto()).unwrap();
        assert!(!p.is_mapped());
        assert!(m.is_mapped(), "{ty}");
        let bricks: u64 = m.levels().iter().map(|l| l.brick_count).sum();
        // Uncompressed bricks lie contiguously from a 4096-aligned data offset, each a whole
        // number of voxels long: every one is aligned, so every one is a view.
        assert_eq!(same_bricks(&p, &m, &ty.to_string()) as u64, bricks, "{ty}");
    }
}

/// A volume whose brick 0 (with its halo) is constant, so that it compresses, and whose other
/// voxels are full-range noise that no codec shrinks, so that the bricks inside the volume
/// (away from its faces, where replicated halos compress) are stored as is: they lie at
/// offsets the compressed bricks' lengths shifted.
fn compressed_first(ty: VoxelType, seed: u64) -> RawVolume {
    RawVolume::from_f64([40, 34, 26], ty, |p| {
        if p.iter().all(|&c| c < 10) {
            return 7.0;
        }
        let mut x =
            seed ^ (((p[2] * 17 + p[1]) * 21 + p[0]) + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        x ^= x >> 31;
        x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x ^= x >> 29;
        let u = (x >> 11) as f64 / (1u64 << 53) as f64;
        match ty {
            VoxelType::U8 => (u * 255.0).floor(),
            VoxelType::U16 => (u * 65535.0).floor(),
            VoxelType::I16 => (u * 65535.0).floor() - 32768.0,
            VoxelType::F32 => u * 1.0e6,
        }
    })
}

#[test]
fn bricks_misaligned_by_a_compressed_brick_are_decoded_from_the_mapping() {
    let d = tempfile::tempdir().unwrap();
    let mut misaligned_seen = 0;
    for (ty, seed) in [
        (VoxelType::U16, 3),
        (VoxelType::F32, 4),
        (VoxelType::I16, 5),
    ] {
        let vol = compressed_first(ty, seed);
        let path = write(
            d.path(),
            &format!("c-{ty}.bcs"),
            &vol,
            opts(Compression::Lz4),
        );
        let (p, m) = (
            Store::open(&path).unwrap(),
            Store::open_with(&path, auto()).unwrap(),
        );
        assert!(m.is_mapped());
        assert_ne!(
            m.entry(0).codec(),
            CODEC_NONE,
            "{ty}: brick 0 is compressed"
        );
        let size = ty.size() as u64;
        let mut want_mapped = 0;
        for l in 0..m.level_count() {
            let s = m.level(l).unwrap();
            for (i, e) in s.index().iter().enumerate() {
                let aligned = e.offset % size == 0;
                let view = e.codec() == CODEC_NONE && aligned;
                want_mapped += view as usize;
                misaligned_seen += (e.codec() == CODEC_NONE && !aligned) as usize;
                let b = s.read_brick(i as u64).unwrap();
                assert_eq!(b.data().is_mapped(), view, "{ty}: level {l} brick {i}");
            }
        }
        assert_eq!(same_bricks(&p, &m, &format!("{ty}")), want_mapped, "{ty}");
    }
    // The test is about misaligned bricks: some must be (the compressed lengths are odd).
    assert!(misaligned_seen > 0, "no uncompressed brick was misaligned");
}

#[test]
fn a_corrupt_mapped_brick_gives_the_error_a_read_one_gives() {
    let d = tempfile::tempdir().unwrap();
    for (name, vol, c) in [
        (
            "plain.bcs",
            RawVolume::random([21, 17, 13], VoxelType::U16, Content::Noise, 9),
            Compression::None,
        ),
        (
            "packed.bcs",
            compressed_first(VoxelType::U16, 10),
            Compression::Lz4,
        ),
    ] {
        let path = write(d.path(), name, &vol, opts(c));
        // Brick 0 (compressed in the second store) and brick 5 (uncompressed in both).
        for brick in [0u64, 5] {
            let e = *Store::open(&path).unwrap().entry(brick);
            let mut bytes = std::fs::read(&path).unwrap();
            bytes[(e.offset + e.length / 2) as usize] ^= 0x5a;
            let bad = d.path().join(format!("bad-{brick}-{name}"));
            std::fs::write(&bad, &bytes).unwrap();
            let p = Store::open(&bad).unwrap().read_brick(brick).unwrap_err();
            let m = Store::open_with(&bad, auto()).unwrap();
            assert!(m.is_mapped());
            let q = m.read_brick(brick).unwrap_err();
            assert!(
                matches!(q, StoreError::BrickChecksum { brick: b, .. } if b == brick),
                "{q}"
            );
            assert_eq!(p.to_string(), q.to_string());
            let line = q.to_string();
            assert!(
                !line.contains('\n') && line.contains(&*bad.to_string_lossy()),
                "{line}"
            );
            assert!(line.contains(&format!("brick {brick}")), "{line}");
            // The other bricks still read.
            m.read_brick(brick + 1).unwrap();
        }
    }
}

#[test]
fn only_a_file_opened_with_auto_is_mapped_and_emulations_never_are() {
    let d = tempfile::tempdir().unwrap();
    let vol = RawVolume::random([12, 10, 9], VoxelType::U8, Content::Noise, 11);
    let path = write(d.path(), "s.bcs", &vol, opts(Compression::None));
    assert_eq!(MmapChoice::default(), MmapChoice::never());
    assert!(!MmapChoice::never().is_auto() && auto().is_auto());
    assert!(FileStorage::open(&path).unwrap().mapping().is_none());
    assert!(FileStorage::open_with(&path, MmapChoice::never())
        .unwrap()
        .mapping()
        .is_none());
    let mapped = FileStorage::open_with(&path, auto()).unwrap();
    let len = std::fs::metadata(&path).unwrap().len() as usize;
    assert_eq!(mapped.mapping().map(|m| m.len()), Some(len));
    // Forwarded through Arc and Box.
    let shared = Arc::new(mapped);
    assert!(shared.mapping().is_some());
    let boxed: Box<dyn Storage> = Box::new(FileStorage::open_with(&path, auto()).unwrap());
    assert!(boxed.mapping().is_some());
    // Emulations over a mapped file read every byte through the storage: no mapping.
    let t = ThrottledStorage::new(FileStorage::open_with(&path, auto()).unwrap());
    assert!(t.mapping().is_none());
    let f = FaultyStorage::new(FileStorage::open_with(&path, auto()).unwrap());
    assert!(f.mapping().is_none());
    assert!(MemStorage::new("m", std::fs::read(&path).unwrap())
        .mapping()
        .is_none());
    // A faulty storage over a mapped file still corrupts what the reader sees.
    let e = *Store::open(&path).unwrap().entry(3);
    let f =
        FaultyStorage::new(FileStorage::open_with(&path, auto()).unwrap()).flip_byte(e.offset + 1);
    let s = Store::from_storage(f).unwrap();
    assert!(matches!(
        s.read_brick(3),
        Err(StoreError::BrickChecksum { brick: 3, .. })
    ));
}

#[test]
fn an_empty_file_is_not_mapped_and_is_refused_as_before() {
    let d = tempfile::tempdir().unwrap();
    let path = d.path().join("empty.bcs");
    std::fs::write(&path, b"").unwrap();
    assert!(FileStorage::open_with(&path, auto())
        .unwrap()
        .mapping()
        .is_none());
    let a = Store::open(&path).err().unwrap().to_string();
    let b = Store::open_with(&path, auto()).err().unwrap().to_string();
    assert_eq!(a, b);
}

#[test]
fn mapped_bricks_outlive_their_store_and_clone_cheaply() {
    let d = tempfile::tempdir().unwrap();
    let vol = RawVolume::random([12, 10, 9], VoxelType::I16, Content::Noise, 12);
    let path = write(d.path(), "s.bcs", &vol, opts(Compression::None));
    let want = Store::open(&path).unwrap().read_brick(1).unwrap();
    let b = Store::open_with(&path, auto())
        .unwrap()
        .read_brick(1)
        .unwrap();
    // The store (and its storage) are gone: the brick keeps the mapping alive.
    assert!(b.data().is_mapped());
    let c = b.clone();
    assert!(c.data().is_mapped());
    drop(b);
    // Dropping one view released its pages' table entries: the other reads them again.
    assert_eq!(c.data(), want.data());
    let mut data = c.into_data();
    if let brickcast_store::BrickData::I16(v) = &mut data {
        v.make_mut()[0] = v[0].wrapping_add(1);
        assert!(!v.is_mapped());
    } else {
        panic!("an i16 store");
    }
    assert_ne!(&data, want.data());
}
