//! Compressed bricks (docs/format.md § Compressed bricks): every codec gives back exactly the
//! voxels of the uncompressed store, on every level and voxel type; corrupt compressed bricks
//! are refused with one line naming the brick, never a wrong brick.

use brickcast_store::{
    Compression, Header, IndexEntry, Levels, MemStorage, Store, StoreError, VoxelType,
    WriteOptions, CODEC_LZ4, CODEC_NONE, CODEC_ZSTD, HEADER_BYTES, INDEX_ENTRY_BYTES,
};
use brickcast_testkit::{Content, RawVolume, CONTENTS};

const CODECS: [Compression; 3] = [
    Compression::Lz4,
    Compression::Zstd(3),
    Compression::Zstd(19),
];

fn opts(compression: Compression) -> WriteOptions {
    WriteOptions {
        brick: 8,
        halo: 2,
        levels: Levels::Auto,
        compression,
    }
}

/// Every brick of every level of `a` and `b` holds the same voxels, bit for bit.
fn same_voxels(a: &Store<MemStorage>, b: &Store<MemStorage>, what: &str) {
    assert_eq!(a.level_count(), b.level_count(), "{what}");
    for l in 0..a.level_count() {
        let (a, b) = (a.level(l).unwrap(), b.level(l).unwrap());
        assert_eq!(a.index().len(), b.index().len());
        for i in 0..a.grid().brick_count() {
            let (x, y) = (a.read_brick(i).unwrap(), b.read_brick(i).unwrap());
            let (x, y) = (x.data(), y.data());
            assert_eq!(x.len(), y.len(), "{what}: level {l} brick {i}");
            for v in 0..x.len() {
                assert_eq!(
                    x.get(v).to_bits(),
                    y.get(v).to_bits(),
                    "{what}: level {l} brick {i} voxel {v}"
                );
            }
            // Ranges and flags (but the codec) are the codec's business of no one.
            let (ea, eb) = (a.entry(i), b.entry(i));
            assert_eq!((ea.min, ea.max), (eb.min, eb.max));
            assert_eq!(ea.flags & !0xff00, eb.flags & !0xff00);
        }
    }
}

#[test]
fn every_codec_gives_back_the_voxels_of_every_level_and_type() {
    let mut seed = 1;
    for ty in [
        VoxelType::U8,
        VoxelType::U16,
        VoxelType::I16,
        VoxelType::F32,
    ] {
        for content in CONTENTS {
            seed += 1;
            let v = RawVolume::random([21, 17, 13], ty, content, seed);
            let plain = v.store_named("plain", opts(Compression::None));
            assert!(plain.index().iter().all(|e| e.codec() == CODEC_NONE));
            for c in CODECS {
                let what = format!("{ty} {content:?} {c}");
                let packed = v.store_named("packed", opts(c));
                same_voxels(&plain, &packed, &what);
                // Bricks the codec shrinks are stored with it, the others as is.
                let full = packed.file_header().data_bytes;
                assert!(full <= plain.file_header().data_bytes, "{what}");
                for l in 0..packed.level_count() {
                    let s = packed.level(l).unwrap();
                    for (i, e) in s.index().iter().enumerate() {
                        let geometry = s.decoded_bytes(i as u64);
                        match e.codec() {
                            CODEC_NONE => assert_eq!(e.length, geometry),
                            k => {
                                assert_eq!(k, c.codec(), "{what}");
                                assert!(e.length < geometry, "{what}");
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn compressible_volumes_shrink_and_levels_compress_too() {
    let v = RawVolume::random([40, 36, 30], VoxelType::U16, Content::Blocks, 7);
    let plain = v.store_named("plain", opts(Compression::None));
    for c in CODECS {
        let packed = v.store_named("packed", opts(c));
        let (p, q) = (
            plain.file_header().data_bytes,
            packed.file_header().data_bytes,
        );
        assert!(q * 2 < p, "{c}: {q} of {p} bytes");
        assert!(packed.level_count() > 1);
        for l in 0..packed.level_count() {
            let n = packed.level(l).unwrap().codec_counts();
            assert!(
                n[c.codec() as usize] > 0,
                "{c}: level {l} has no compressed brick"
            );
        }
    }
}

fn header_of(b: &[u8]) -> Header {
    Header::decode(b[..HEADER_BYTES].try_into().unwrap()).unwrap()
}

fn entry_pos(b: &[u8], i: usize) -> usize {
    header_of(b).index_offset as usize + i * INDEX_ENTRY_BYTES
}

fn entry_at(b: &[u8], i: usize) -> IndexEntry {
    let o = entry_pos(b, i);
    IndexEntry::decode(&b[o..o + INDEX_ENTRY_BYTES])
}

fn put_entry(b: &mut [u8], i: usize, e: &IndexEntry) {
    let o = entry_pos(b, i);
    e.encode(&mut b[o..o + INDEX_ENTRY_BYTES]);
    let mut h = header_of(b);
    let start = h.index_offset as usize;
    let end = start + h.brick_count as usize * INDEX_ENTRY_BYTES;
    h.index_crc = crc32fast::hash(&b[start..end]);
    b[..HEADER_BYTES].copy_from_slice(&h.encode());
}

fn packed_bytes(c: Compression) -> (RawVolume, Vec<u8>) {
    let v = RawVolume::random([20, 16, 12], VoxelType::U16, Content::Blocks, 3);
    let b = brickcast_testkit::store::store_bytes("packed.bcs".as_ref(), &mut v.source(), opts(c));
    (v, b)
}

/// The first brick stored compressed.
fn first_compressed(b: &[u8]) -> (usize, IndexEntry) {
    let n = header_of(b).brick_count as usize;
    (0..n)
        .map(|i| (i, entry_at(b, i)))
        .find(|(_, e)| e.codec() != CODEC_NONE)
        .expect("a compressed brick")
}

/// Reads brick `brick` of store bytes `b`: its voxels, or the one-line error.
fn read(b: Vec<u8>, brick: u64) -> Result<Vec<u64>, StoreError> {
    let s = Store::from_storage(MemStorage::new("packed.bcs", b)).expect("opens");
    let d = s.read_brick(brick)?;
    let d = d.data();
    Ok((0..d.len()).map(|i| d.get(i).to_bits()).collect())
}

fn read_err(b: Vec<u8>, brick: u64) -> StoreError {
    let Err(e) = read(b, brick) else {
        panic!("a corrupt brick decoded")
    };
    let msg = e.to_string();
    assert!(
        !msg.contains('\n') && msg.starts_with("packed.bcs: brick "),
        "{msg}"
    );
    e
}

#[test]
fn corrupt_payloads_with_valid_outer_checksums_are_refused() {
    for c in [Compression::Lz4, Compression::Zstd(3)] {
        let (_, good) = packed_bytes(c);
        let (i, e) = first_compressed(&good);
        let (o, n) = (e.offset as usize, e.length as usize);
        // Every single-byte change of the stored bytes, with the index CRC fixed up to match:
        // the decoder or the inner checksum refuses it, or (a byte the decoder ignores, such as
        // an optional frame-header field) it still decodes to the right voxels; never a wrong
        // brick.
        let want = read(good.clone(), i as u64).unwrap();
        let mut refused = 0;
        for at in 0..n {
            let mut b = good.clone();
            b[o + at] ^= 0x5a;
            let mut e2 = e;
            e2.crc = crc32fast::hash(&b[o..o + n]);
            put_entry(&mut b, i, &e2);
            match read(b, i as u64) {
                Ok(v) => assert!(v == want, "{c} byte {at}: a wrong brick decoded"),
                Err(err) => {
                    assert!(
                        matches!(err, StoreError::BrickDecode { .. }),
                        "{c} byte {at}: {err}"
                    );
                    refused += 1;
                }
            }
        }
        assert!(
            refused * 10 >= n * 9,
            "{c}: only {refused} of {n} changes refused"
        );
        // A wrong inner checksum is named as such.
        let mut b = good.clone();
        b[o] ^= 1;
        let mut e2 = e;
        e2.crc = crc32fast::hash(&b[o..o + n]);
        put_entry(&mut b, i, &e2);
        let msg = read_err(b, i as u64).to_string();
        assert!(msg.contains("decoded voxels fail their checksum"), "{msg}");
        // Without the fix-up, the outer checksum catches it first, as for stored bricks.
        let mut b = good.clone();
        b[o + n - 1] ^= 1;
        assert!(matches!(
            read_err(b, i as u64),
            StoreError::BrickChecksum { .. }
        ));
    }
}

#[test]
fn codec_swaps_are_refused() {
    // An LZ4 brick labelled zstd (index CRC fixed): the zstd decoder refuses it.
    let (_, good) = packed_bytes(Compression::Lz4);
    let (i, mut e) = first_compressed(&good);
    assert_eq!(e.codec(), CODEC_LZ4);
    e.flags = (e.flags & !0xff00) | (CODEC_ZSTD as u32) << 8;
    let mut b = good.clone();
    put_entry(&mut b, i, &e);
    let msg = read_err(b, i as u64).to_string();
    assert!(msg.contains("zstd"), "{msg}");
}

#[test]
fn compressed_lengths_are_checked_on_open() {
    let (_, good) = packed_bytes(Compression::Zstd(3));
    let (i, e) = first_compressed(&good);
    // A compressed brick of 4 bytes or fewer has no payload.
    for bad in [0u64, 4] {
        let mut b = good.clone();
        let mut e2 = e;
        e2.length = bad;
        put_entry(&mut b, i, &e2);
        let err = Store::from_storage(MemStorage::new("packed.bcs", b))
            .err()
            .expect("a bad length opened");
        assert!(
            err.to_string().contains("compressed bricks hold 5.."),
            "{err}"
        );
    }
    // A stored (codec 0) brick labelled compressed: its length is the geometry's, which a
    // compressed brick never has.
    let (_, plain) = packed_bytes(Compression::None);
    let mut b = plain.clone();
    let mut e = entry_at(&b, 0);
    e.flags |= (CODEC_LZ4 as u32) << 8;
    put_entry(&mut b, 0, &e);
    let err = Store::from_storage(MemStorage::new("packed.bcs", b))
        .err()
        .expect("opened");
    assert!(err.to_string().contains("of a lz4 brick"), "{err}");
}
