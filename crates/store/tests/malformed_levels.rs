//! Corrupt version-2 stores: level tables, level counts, codecs and brick layouts that break
//! the rules of `docs/format.md` are refused on open with one line naming the file, the level
//! and the brick, never a panic.

use std::io::Cursor;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use brickcast_store::{
    write_store, Header, IndexEntry, LevelEntry, Levels, MemSource, MemStorage, Store, StoreError,
    VolumeMeta, VoxelType, WriteOptions, HEADER_BYTES, INDEX_ENTRY_BYTES, LEVEL_ENTRY_BYTES,
};

const NAME: &str = "levels-corrupt.bcs";

/// A valid store of three levels: 9×6×5 u16 voxels, K = 4, halo 1 → 3×2×2 = 12 bricks of
/// level 0, 2×1×1 of level 1 (5×3×3), 1 of level 2 (3×2×2).
fn valid_store() -> Vec<u8> {
    let dims = [9u64, 6, 5];
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let bytes: Vec<u8> = (0..n)
        .flat_map(|i| ((i * 389) as u16).to_le_bytes())
        .collect();
    let meta = VolumeMeta {
        dims,
        voxel_type: VoxelType::U16,
        spacing: [1.0, 1.5, 2.0],
        origin: [0.0; 3],
    };
    let mut out = Cursor::new(Vec::new());
    write_store(
        &mut out,
        Path::new(NAME),
        &mut MemSource::new(meta, bytes),
        WriteOptions {
            brick: 4,
            halo: 1,
            levels: Levels::Auto,
            ..WriteOptions::default()
        },
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .expect("writing the valid store");
    out.into_inner()
}

fn header_of(b: &[u8]) -> Header {
    Header::decode(b[..HEADER_BYTES].try_into().unwrap()).expect("valid header")
}

fn put_header(b: &mut [u8], h: &Header) {
    b[..HEADER_BYTES].copy_from_slice(&h.encode());
}

fn level_at(b: &[u8], l: usize) -> LevelEntry {
    let o = HEADER_BYTES + l * LEVEL_ENTRY_BYTES;
    LevelEntry::decode(&b[o..o + LEVEL_ENTRY_BYTES])
}

/// Re-encodes level-table entry `l` and fixes the table's checksum in the header.
fn put_level(b: &mut [u8], l: usize, e: &LevelEntry) {
    let o = HEADER_BYTES + l * LEVEL_ENTRY_BYTES;
    e.encode(&mut b[o..o + LEVEL_ENTRY_BYTES]);
    let mut h = header_of(b);
    let end = HEADER_BYTES + h.level_count as usize * LEVEL_ENTRY_BYTES;
    h.level_crc = crc32fast::hash(&b[HEADER_BYTES..end]);
    put_header(b, &h);
}

/// Position of the index entry of file-index entry `i` (level 0's bricks first).
fn entry_pos(b: &[u8], i: usize) -> usize {
    header_of(b).index_offset as usize + i * INDEX_ENTRY_BYTES
}

fn entry_at(b: &[u8], i: usize) -> IndexEntry {
    let o = entry_pos(b, i);
    IndexEntry::decode(&b[o..o + INDEX_ENTRY_BYTES])
}

/// Re-encodes file-index entry `i` and fixes the index checksum.
fn put_entry(b: &mut [u8], i: usize, e: &IndexEntry) {
    let o = entry_pos(b, i);
    e.encode(&mut b[o..o + INDEX_ENTRY_BYTES]);
    let mut h = header_of(b);
    let start = h.index_offset as usize;
    let end = start + h.brick_count as usize * INDEX_ENTRY_BYTES;
    h.index_crc = crc32fast::hash(&b[start..end]);
    put_header(b, &h);
}

/// The error of opening `b`: one short line naming the file and every one of `parts`.
fn open_err(what: &str, b: Vec<u8>, parts: &[&str]) -> StoreError {
    let e = match Store::from_storage(MemStorage::new(NAME, b)) {
        Ok(_) => panic!("{what}: a corrupt store opened"),
        Err(e) => e,
    };
    let msg = e.to_string();
    assert!(
        !msg.contains('\n') && msg.len() < 240,
        "{what}: not one short line: {msg}"
    );
    for p in std::iter::once(&NAME).chain(parts) {
        assert!(msg.contains(p), "{what}: `{msg}` lacks `{p}`");
    }
    e
}

#[test]
fn the_valid_store_has_three_levels() {
    let b = valid_store();
    let h = header_of(&b);
    assert_eq!((h.version, h.level_count, h.brick_count), (2, 3, 15));
    assert_eq!(h.index_offset, 256 + 3 * 64);
    let s = Store::from_storage(MemStorage::new(NAME, b)).unwrap();
    let counts: Vec<u64> = s.levels().iter().map(|l| l.brick_count).collect();
    assert_eq!(counts, [12, 2, 1]);
}

#[test]
fn level_table_checksum() {
    for at in [HEADER_BYTES, HEADER_BYTES + 70, HEADER_BYTES + 3 * 64 - 1] {
        let mut b = valid_store();
        b[at] ^= 0x04;
        let e = open_err(&format!("byte {at}"), b, &["level table checksum"]);
        assert!(matches!(e, StoreError::LevelChecksum { .. }), "{e:?}");
    }
}

#[test]
fn level_table_entries_must_follow_the_rule() {
    type Edit = Box<dyn Fn(&mut LevelEntry)>;
    let cases: Vec<(usize, &str, Edit, &[&str])> = vec![
        (
            1,
            "dims",
            Box::new(|e: &mut LevelEntry| e.dims[0] = 4),
            &["level 1", "dims 4x3x3", "the level rule gives 5x3x3"],
        ),
        (
            0,
            "dims of level 0",
            Box::new(|e: &mut LevelEntry| e.dims[2] = 6),
            &["level 0", "dims 9x6x6"],
        ),
        (
            2,
            "spacing",
            Box::new(|e: &mut LevelEntry| e.spacing[1] = 6.000000000000001),
            &[
                "level 2",
                "spacing 4,6.000000000000001,8",
                "2^2 times level 0's is 4,6,8",
            ],
        ),
        (
            2,
            "NaN spacing",
            Box::new(|e: &mut LevelEntry| e.spacing[0] = f64::NAN),
            &["level 2", "spacing NaN"],
        ),
        (
            1,
            "brick count",
            Box::new(|e: &mut LevelEntry| e.brick_count = 3),
            &["level 1", "brick count 3", "give 2"],
        ),
        (
            2,
            "first brick",
            Box::new(|e: &mut LevelEntry| e.first_brick = 13),
            &["level 2", "first brick 13", "expected 14"],
        ),
        (
            1,
            "first brick overflowing",
            Box::new(|e: &mut LevelEntry| e.first_brick = u64::MAX),
            &["level 1", "first brick 18446744073709551615"],
        ),
    ];
    for (l, what, edit, parts) in cases {
        let mut b = valid_store();
        let mut e = level_at(&b, l);
        edit(&mut e);
        put_level(&mut b, l, &e);
        let err = open_err(what, b, parts);
        match err {
            StoreError::BadLevel { level, .. } => assert_eq!(level as usize, l, "{what}"),
            e => panic!("{what}: expected BadLevel, got {e:?}"),
        }
    }
}

#[test]
fn level_counts_in_the_header_are_checked() {
    for (count, parts) in [
        (0u32, vec!["level count 0", "1..=5 levels"]),
        (6, vec!["level count 6"]),
        (u32::MAX, vec!["level count 4294967295"]),
        // In range, but the bricks of two levels are not the header's count.
        (2, vec!["brick count 15", "2 levels (14 expected)"]),
    ] {
        let mut b = valid_store();
        let mut h = header_of(&b);
        h.level_count = count;
        put_header(&mut b, &h);
        let e = open_err(&format!("level count {count}"), b, &parts);
        assert!(matches!(e, StoreError::BadHeader { .. }), "{e:?}");
    }
    // A consistent header for four levels whose table and index are those of three: the index
    // offset moves by one entry, and the level table's checksum no longer matches.
    let mut b = valid_store();
    let mut h = header_of(&b);
    h.level_count = 4;
    h.brick_count = 16;
    h.index_offset += 64;
    put_header(&mut b, &h);
    let e = open_err("four levels", b, &["level table checksum"]);
    assert!(matches!(e, StoreError::LevelChecksum { .. }), "{e:?}");
}

#[test]
fn reserved_bytes_and_relabelled_versions() {
    for at in [160usize, 200, 251] {
        let mut b = valid_store();
        b[at] = 1;
        let crc = crc32fast::hash(&b[..252]);
        b[252..256].copy_from_slice(&crc.to_le_bytes());
        open_err(&format!("byte {at}"), b, &["reserved bytes 160..252"]);
    }
    // A version-2 store labelled version 1: it has more bricks than version 1's grid.
    let mut b = valid_store();
    b[8] = 1;
    let crc = crc32fast::hash(&b[..252]);
    b[252..256].copy_from_slice(&crc.to_le_bytes());
    open_err(
        "relabelled",
        b,
        &["brick count 15 does not match dims and brick size (12 expected)"],
    );
}

#[test]
fn truncated_inside_the_level_table() {
    let full = valid_store();
    for len in [HEADER_BYTES, HEADER_BYTES + 1, HEADER_BYTES + 3 * 64 - 1] {
        let mut b = full.clone();
        b.truncate(len);
        match open_err(
            &format!("{len} bytes"),
            b,
            &["truncated", "the level table"],
        ) {
            StoreError::Truncated { needed, actual, .. } => {
                assert_eq!((needed, actual), (256 + 3 * 64, len as u64))
            }
            e => panic!("{e:?}"),
        }
    }
}

#[test]
fn unknown_codecs_are_refused_naming_brick_and_level() {
    // File-index entry 14 is brick 0 of level 2; entry 13 brick 1 of level 1; 7 brick 7.
    for (i, codec, name) in [
        (14usize, 3u32, "brick 0 of level 2"),
        (13, 255, "brick 1 of level 1"),
        (7, 200, "brick 7:"),
    ] {
        let mut b = valid_store();
        let mut e = entry_at(&b, i);
        e.flags |= codec << 8;
        put_entry(&mut b, i, &e);
        let err = open_err(
            &format!("codec {codec}"),
            b,
            &[
                name,
                &format!("codec {codec} is not supported by this build"),
            ],
        );
        assert!(matches!(err, StoreError::BadIndexEntry { .. }), "{err:?}");
    }
    // Bits outside flags and codec are still unknown flags.
    let mut b = valid_store();
    let mut e = entry_at(&b, 13);
    e.flags |= 1 << 16;
    put_entry(&mut b, 13, &e);
    open_err(
        "bit 16",
        b,
        &["brick 1 of level 1", "unknown flag bits 0x10000"],
    );
}

#[test]
fn lengths_are_checked_per_level() {
    let mut b = valid_store();
    let mut e = entry_at(&b, 12); // brick 0 of level 1: x 0..4 of 5, 4+2 × 3+2 × 3+2 voxels
    assert_eq!(e.length, 6 * 5 * 5 * 2);
    e.length -= 2;
    put_entry(&mut b, 12, &e);
    open_err(
        "length",
        b,
        &["brick 0 of level 1", "length 298 (geometry needs 300)"],
    );
}

#[test]
fn bricks_must_cover_the_data_area_without_overlaps_or_gaps() {
    let full = valid_store();
    let h = header_of(&full);
    let s = Store::from_storage(MemStorage::new(NAME, full.clone())).unwrap();
    let l1 = s.level(1).unwrap();
    let (a, c) = (*l1.entry(0), *l1.entry(1));
    // Overlap: brick 1 of level 1 starts inside brick 0 of level 1.
    let mut b = full.clone();
    let mut e = entry_at(&b, 13);
    e.offset = a.offset + 2;
    put_entry(&mut b, 13, &e);
    let err = open_err(
        "overlap",
        b,
        &["brick 1 of level 1", "overlaps brick 0 of level 1"],
    );
    assert!(
        matches!(
            err,
            StoreError::BadIndexEntry {
                level: 1,
                brick: 1,
                ..
            }
        ),
        "{err:?}"
    );
    // Before the data area.
    let mut b = full.clone();
    let mut e = entry_at(&b, 0);
    e.offset = h.data_offset - 8;
    put_entry(&mut b, 0, &e);
    open_err("before", b, &["brick 0:", "lies before the data area"]);
    // Two bricks at one place (one of them is then missing elsewhere).
    let mut b = full.clone();
    let mut e = entry_at(&b, 13);
    e.offset = a.offset;
    put_entry(&mut b, 13, &e);
    open_err("duplicate", b, &["overlaps"]);
    // A gap: brick 1 of level 1 moved past its place, into the next brick.
    let mut b = full.clone();
    let mut e = entry_at(&b, 13);
    e.offset = c.offset + 4;
    put_entry(&mut b, 13, &e);
    open_err(
        "gap",
        b,
        &[
            &format!("leaves bytes {}..{}", c.offset, c.offset + 4),
            "without gaps",
        ],
    );
    // Offsets exchanged between two bricks of the same length: a valid layout, but each
    // brick then reads the other's bytes and fails its checksum.
    let l0 = s.level(0).unwrap();
    assert_eq!(l0.entry(0).length, l0.entry(1).length);
    let mut b = full.clone();
    let (mut x, mut y) = (entry_at(&b, 0), entry_at(&b, 1));
    std::mem::swap(&mut x.offset, &mut y.offset);
    put_entry(&mut b, 0, &x);
    put_entry(&mut b, 1, &y);
    let p = Store::from_storage(MemStorage::new(NAME, b)).expect("a permuted layout opens");
    assert!(matches!(
        p.read_brick(0),
        Err(StoreError::BrickChecksum {
            level: 0,
            brick: 0,
            ..
        })
    ));
    // A flipped byte in a coarser level's brick: its checksum names brick and level.
    let mut b = full.clone();
    b[(a.offset + 7) as usize] ^= 1;
    let p = Store::from_storage(MemStorage::new(NAME, b)).unwrap();
    let e = p.level(1).unwrap().read_brick(0).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(
            e,
            StoreError::BrickChecksum {
                level: 1,
                brick: 0,
                ..
            }
        ) && msg.contains(&format!("brick 0 of level 1 at offset {}", a.offset)),
        "{msg}"
    );
    p.level(1)
        .unwrap()
        .read_brick(1)
        .expect("the other bricks read");
    p.level(0)
        .unwrap()
        .read_brick(0)
        .expect("the other bricks read");
}
