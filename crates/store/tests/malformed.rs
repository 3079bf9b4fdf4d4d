//! Corrupt stores at the library level: every defect must be reported as the right
//! `StoreError` variant, with the storage name in its message, and never as a panic.

use std::io;
use std::ops::Range;
use std::path::Path;

use brickcast_store::{
    Header, IndexEntry, MemStorage, Storage, Store, StoreError, WriteOptions, FLAG_CONSTANT,
    FLAG_NO_FINITE, HEADER_BYTES, INDEX_ENTRY_BYTES,
};
use brickcast_testkit::{store_bytes, RawVolume};

const NAME: &str = "corrupt-test.bcs";

/// A valid store: 9×6×5 u16 voxels, K = 4, halo 1 → 3×2×2 = 12 bricks.
fn valid_store() -> Vec<u8> {
    let dims = [9u64, 6, 5];
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let voxels: Vec<u16> = (0..n).map(|i| (i * 389) as u16).collect();
    let vol = RawVolume::from_slice(dims, &voxels).with_spacing([1.0, 1.5, 2.0]);
    store_bytes(
        Path::new(NAME),
        &mut vol.source(),
        WriteOptions {
            brick: 4,
            halo: 1,
            ..WriteOptions::default()
        },
    )
}

fn open(bytes: Vec<u8>) -> Result<Store<MemStorage>, StoreError> {
    Store::from_storage(MemStorage::new(NAME, bytes))
}

fn open_err(bytes: Vec<u8>) -> StoreError {
    match open(bytes) {
        Ok(_) => panic!("a corrupt store opened without error"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains(NAME), "error does not name the storage: {msg}");
            e
        }
    }
}

fn header_of(bytes: &[u8]) -> Header {
    Header::decode(bytes[..HEADER_BYTES].try_into().unwrap()).expect("valid header")
}

fn put_header(bytes: &mut [u8], h: &Header) {
    bytes[..HEADER_BYTES].copy_from_slice(&h.encode());
}

/// Where the index starts (after the level table of a version-2 store).
fn index_at(bytes: &[u8]) -> usize {
    header_of(bytes).index_offset as usize
}

fn entry_at(bytes: &[u8], brick: usize) -> IndexEntry {
    let o = index_at(bytes) + brick * INDEX_ENTRY_BYTES;
    IndexEntry::decode(&bytes[o..o + INDEX_ENTRY_BYTES])
}

/// Re-encodes entry `brick` and fixes the index checksum in the header, so that the entry's
/// own check is what fires.
fn put_entry(bytes: &mut [u8], brick: usize, e: &IndexEntry) {
    let index = index_at(bytes);
    let o = index + brick * INDEX_ENTRY_BYTES;
    e.encode(&mut bytes[o..o + INDEX_ENTRY_BYTES]);
    let mut h = header_of(bytes);
    let end = index + h.brick_count as usize * INDEX_ENTRY_BYTES;
    h.index_crc = crc32fast::hash(&bytes[index..end]);
    put_header(bytes, &h);
}

#[test]
fn valid_store_opens_and_every_brick_reads() {
    let s = open(valid_store()).expect("valid store");
    assert_eq!(s.grid().brick_count(), 12);
    for i in 0..12 {
        s.read_brick(i).unwrap_or_else(|e| panic!("brick {i}: {e}"));
    }
}

#[test]
fn bad_magic() {
    let mut b = valid_store();
    b[0] ^= 0xff;
    assert!(matches!(open_err(b), StoreError::NotAStore { .. }));
    assert!(matches!(
        open_err(b"hello, not a store at all".to_vec()),
        StoreError::NotAStore { .. }
    ));
    assert!(matches!(open_err(Vec::new()), StoreError::NotAStore { .. }));
}

#[test]
fn other_version() {
    // `Header::decode` checks magic, then version, then the checksum: a re-encoded header (valid
    // checksum) with another version must be reported as a version problem.
    let mut b = valid_store();
    let mut h = header_of(&b);
    h.version = 4;
    put_header(&mut b, &h);
    match open_err(b) {
        StoreError::Version {
            found: 4,
            supported: 3,
            ..
        } => {}
        e => panic!("expected Version, got {e:?}"),
    }
    // Version 3 is a store of several channels: one channel (or none) is refused.
    for channels in [0, 1, 17] {
        let mut b = valid_store();
        let mut h = header_of(&b);
        h.version = 3;
        h.channels = channels;
        put_header(&mut b, &h);
        let e = open_err(b).to_string();
        assert!(e.contains(&format!("channel count {channels}")), "{e}");
    }
    // Since the version is checked before the checksum, a raw edit of the version field is a
    // version error too (not a checksum error).
    let mut b = valid_store();
    b[8] = 7;
    assert!(matches!(open_err(b), StoreError::Version { found: 7, .. }));
}

#[test]
fn header_checksum() {
    for at in [16usize, 48, 112, 140, 251] {
        let mut b = valid_store();
        b[at] ^= 0x10;
        match open_err(b) {
            StoreError::HeaderChecksum { .. } => {}
            e => panic!("byte {at} flipped: expected HeaderChecksum, got {e:?}"),
        }
    }
}

#[test]
fn truncated_at_several_lengths() {
    let full = valid_store();
    let h = header_of(&full);
    let index = h.index_offset;
    let index_end = index + h.brick_count * INDEX_ENTRY_BYTES as u64;
    let cases: Vec<(u64, &str)> = vec![
        (8, "the header"),
        (100, "the header"),
        (HEADER_BYTES as u64 - 1, "the header"),
        (HEADER_BYTES as u64, "the level table"),
        (index - 1, "the level table"),
        (index, "the brick index"),
        (index + 39, "the brick index"),
        (index_end - 1, "the brick index"),
        (h.data_offset, "the brick data"),
        (h.data_offset + 1, "the brick data"),
        (h.data_offset + h.data_bytes / 2, "the brick data"),
        (h.file_size() - 1, "the brick data"),
    ];
    for (len, what_expected) in cases {
        let mut b = full.clone();
        b.truncate(len as usize);
        match open_err(b) {
            StoreError::Truncated { what, actual, .. } => {
                assert_eq!(what, what_expected, "truncated to {len} bytes");
                assert_eq!(actual, len);
            }
            e => panic!(
                "truncated to {len} bytes: expected Truncated({what_expected}), got {e:?}: {e}"
            ),
        }
    }
}

#[test]
fn index_checksum() {
    let mut b = valid_store();
    let at = index_at(&b) + 5 * INDEX_ENTRY_BYTES + 17; // brick 5's min
    b[at] ^= 1;
    assert!(matches!(open_err(b), StoreError::IndexChecksum { .. }));
}

#[test]
fn index_entry_outside_the_file() {
    let full = valid_store();
    let size = full.len() as u64;
    for (offset, length) in [(size, 8), (size - 4, 16), (u64::MAX - 3, 16), (0, u64::MAX)] {
        let mut b = full.clone();
        let mut e = entry_at(&b, 3);
        e.offset = offset;
        e.length = length;
        put_entry(&mut b, 3, &e);
        match open_err(b) {
            StoreError::IndexOutOfBounds {
                brick: 3,
                offset: o,
                length: l,
                file_size,
                ..
            } => {
                assert_eq!((o, l, file_size), (offset, length, size));
            }
            e => panic!("entry ({offset}, {length}): expected IndexOutOfBounds, got {e:?}"),
        }
    }
}

#[test]
fn index_entry_inconsistent() {
    let full = valid_store();
    // Wrong length (inside the file).
    let mut b = full.clone();
    let mut e = entry_at(&b, 2);
    e.length -= 2;
    put_entry(&mut b, 2, &e);
    assert!(matches!(
        open_err(b),
        StoreError::BadIndexEntry { brick: 2, .. }
    ));
    // Not contiguous.
    let mut b = full.clone();
    let mut e = entry_at(&b, 4);
    e.offset += 2;
    put_entry(&mut b, 4, &e);
    assert!(matches!(
        open_err(b),
        StoreError::BadIndexEntry { brick: 4, .. }
    ));
    // min > max, and NaN.
    for (min, max) in [(10.0, 1.0), (f64::NAN, 1.0)] {
        let mut b = full.clone();
        let mut e = entry_at(&b, 7);
        e.min = min;
        e.max = max;
        put_entry(&mut b, 7, &e);
        assert!(matches!(
            open_err(b),
            StoreError::BadIndexEntry { brick: 7, .. }
        ));
    }
}

#[test]
fn header_fields_out_of_range() {
    let full = valid_store();
    type Edit = Box<dyn Fn(&mut Header)>;
    let edits: Vec<(&str, Edit)> = vec![
        (
            "overflows",
            Box::new(|h: &mut Header| h.dims = [1 << 40, 1 << 40, 1 << 40]),
        ),
        (
            "overflows",
            Box::new(|h: &mut Header| h.dims = [u64::MAX, 2, 1]),
        ),
        ("at least 1", Box::new(|h: &mut Header| h.dims = [0, 6, 5])),
        (
            "exceeds",
            Box::new(|h: &mut Header| h.dims = [1 << 21, 1, 1]),
        ),
        ("brick size", Box::new(|h: &mut Header| h.brick = 3)),
        ("halo", Box::new(|h: &mut Header| h.halo = 0)),
        (
            "spacing",
            Box::new(|h: &mut Header| h.spacing = [1.0, 0.0, 1.0]),
        ),
        (
            "spacing",
            Box::new(|h: &mut Header| h.spacing = [1.0, f64::NAN, 1.0]),
        ),
        ("brick count", Box::new(|h: &mut Header| h.brick_count = 11)),
        (
            "brick count",
            Box::new(|h: &mut Header| h.dims = [13, 6, 5]),
        ),
        (
            "index offset",
            Box::new(|h: &mut Header| h.index_offset = 300),
        ),
        (
            "data offset",
            Box::new(|h: &mut Header| h.data_offset = 8192),
        ),
        ("NaN", Box::new(|h: &mut Header| h.value_max = f64::NAN)),
        ("order", Box::new(|h: &mut Header| h.order = 1)),
        ("data size", Box::new(|h: &mut Header| h.data_bytes -= 1)),
        (
            "data size",
            Box::new(|h: &mut Header| h.data_bytes = u64::MAX),
        ),
    ];
    for (want, edit) in edits {
        let mut b = full.clone();
        let mut h = header_of(&b);
        edit(&mut h);
        put_header(&mut b, &h);
        let e = open_err(b);
        let msg = e.to_string();
        assert!(
            matches!(e, StoreError::BadHeader { .. }) && msg.contains(want),
            "expected BadHeader mentioning `{want}`, got {e:?}: {msg}"
        );
    }
}

#[test]
fn unknown_voxel_type_code() {
    // The voxel type byte cannot be set through `Header`; patch it and fix the checksum.
    let mut b = valid_store();
    b[40] = 9;
    let crc = crc32fast::hash(&b[..252]);
    b[252..256].copy_from_slice(&crc.to_le_bytes());
    let e = open_err(b);
    assert!(
        matches!(e, StoreError::BadHeader { .. }) && e.to_string().contains("voxel type"),
        "{e}"
    );
}

#[test]
fn appended_bytes() {
    for extra in [1usize, 7, 4096] {
        let mut b = valid_store();
        b.extend(std::iter::repeat_n(0u8, extra));
        let e = open_err(b);
        assert!(
            matches!(e, StoreError::BadHeader { .. })
                && e.to_string().contains(&format!("{extra} unexpected bytes")),
            "{e:?}: {e}"
        );
    }
}

#[test]
fn flipped_data_byte_fails_that_brick_only() {
    let full = valid_store();
    let probe = open(full.clone()).unwrap();
    for brick in [0u64, 5, 11] {
        let e = *probe.entry(brick);
        for at in [e.offset, e.offset + e.length / 2, e.offset + e.length - 1] {
            let mut b = full.clone();
            b[at as usize] ^= 0x40;
            let s = open(b).expect("a data byte flip is only found when the brick is read");
            for other in (0..12).filter(|&o| o != brick) {
                s.read_brick(other)
                    .unwrap_or_else(|e| panic!("brick {other}: {e}"));
            }
            match s.read_brick(brick) {
                Err(err @ StoreError::BrickChecksum { .. }) => {
                    let msg = err.to_string();
                    let StoreError::BrickChecksum {
                        brick: b,
                        offset,
                        stored,
                        computed,
                        ..
                    } = err
                    else {
                        unreachable!()
                    };
                    assert_eq!((b, offset, stored), (brick, e.offset, e.crc));
                    assert_ne!(computed, stored);
                    for part in [
                        NAME.to_string(),
                        format!("brick {brick}"),
                        format!("offset {}", e.offset),
                    ] {
                        assert!(msg.contains(&part), "`{msg}` lacks `{part}`");
                    }
                }
                other => panic!(
                    "brick {brick}, byte {at} flipped: expected BrickChecksum, got {other:?}"
                ),
            }
        }
    }
}

/// Storage that fails every read touching `fail`.
struct FailingStorage {
    inner: MemStorage,
    fail: Range<u64>,
}

impl Storage for FailingStorage {
    fn name(&self) -> &Path {
        self.inner.name()
    }
    fn len(&self) -> io::Result<u64> {
        self.inner.len()
    }
    fn read_exact_at(&self, offset: u64, buf: &mut [u8]) -> io::Result<()> {
        let end = offset + buf.len() as u64;
        if offset < self.fail.end && self.fail.start < end {
            return Err(io::Error::other("injected read failure"));
        }
        self.inner.read_exact_at(offset, buf)
    }
}

#[test]
fn failing_reads() {
    let full = valid_store();
    let probe = open(full.clone()).unwrap();
    let e6 = *probe.entry(6);
    // A failure inside brick 6 surfaces as BrickRead on that brick only.
    let s = Store::from_storage(FailingStorage {
        inner: MemStorage::new(NAME, full.clone()),
        fail: e6.offset + 10..e6.offset + 11,
    })
    .expect("open does not read brick data");
    for other in (0..12).filter(|&o| o != 6) {
        s.read_brick(other)
            .unwrap_or_else(|e| panic!("brick {other}: {e}"));
    }
    let err = s.read_brick(6).expect_err("brick 6 read must fail");
    let msg = err.to_string();
    match err {
        StoreError::BrickRead {
            brick: 6,
            offset,
            ref source,
            ..
        } => {
            assert_eq!(offset, e6.offset);
            assert_eq!(source.to_string(), "injected read failure");
        }
        ref e => panic!("expected BrickRead, got {e:?}"),
    }
    for part in [
        NAME.to_string(),
        "brick 6".into(),
        format!("offset {}", e6.offset),
        "injected read failure".into(),
    ] {
        assert!(msg.contains(&part), "`{msg}` lacks `{part}`");
    }
    // A failure in the header or the index is an I/O error on open.
    for fail in [0..1, 300..301] {
        let r = Store::from_storage(FailingStorage {
            inner: MemStorage::new(NAME, full.clone()),
            fail: fail.clone(),
        });
        match r {
            Err(e @ StoreError::Io { .. }) => assert!(e.to_string().contains(NAME), "{e}"),
            Err(e) => panic!("failure at {fail:?}: expected Io, got {e:?}"),
            Ok(_) => panic!("failure at {fail:?}: opened"),
        }
    }
}

/// Patches header bytes and fixes the header checksum, so that the field check is what fires.
fn patch_header(bytes: &mut [u8], at: usize, v: &[u8]) {
    bytes[at..at + v.len()].copy_from_slice(v);
    let crc = crc32fast::hash(&bytes[..252]);
    bytes[252..256].copy_from_slice(&crc.to_le_bytes());
}

/// Expects `BadHeader` with a message of one short line containing every part.
fn expect_bad_header(what: &str, b: Vec<u8>, parts: &[&str]) {
    let e = open_err(b);
    let msg = e.to_string();
    assert!(
        matches!(e, StoreError::BadHeader { .. }),
        "{what}: expected BadHeader, got {e:?}: {msg}"
    );
    assert!(msg.len() < 240, "{what}: not a short line: {msg}");
    for p in parts {
        assert!(msg.contains(p), "{what}: `{msg}` lacks `{p}`");
    }
}

#[test]
fn reserved_header_bytes_must_be_zero() {
    for (at, range) in [
        (42, "42..44"),
        (43, "42..44"),
        (160, "160..252"),
        (251, "160..252"),
    ] {
        let mut b = valid_store();
        patch_header(&mut b, at, &[0x20]);
        expect_bad_header(
            &format!("byte {at}"),
            b,
            &["reserved", range, &format!("byte {at} is 0x20")],
        );
    }
}

#[test]
fn header_value_range_is_checked() {
    let full = valid_store();
    let h = header_of(&full);
    type Edit = Box<dyn Fn(&mut Header)>;
    let edits: Vec<(&str, Edit, &[&str])> = vec![
        (
            "min > max",
            Box::new(|h: &mut Header| (h.value_min, h.value_max) = (9.0, 1.0)),
            &["value_min is greater than value_max", "[9, 1]"],
        ),
        (
            "infinite max",
            Box::new(|h: &mut Header| h.value_max = f64::INFINITY),
            &["not finite", "inf"],
        ),
        (
            "infinite min",
            Box::new(|h: &mut Header| h.value_min = f64::NEG_INFINITY),
            &["not finite", "-inf"],
        ),
        (
            "huge and inverted",
            Box::new(|h: &mut Header| (h.value_min, h.value_max) = (1e300, -1e300)),
            &["[1e300, -1e300]"],
        ),
        // In range, well ordered, but not what the bricks say.
        (
            "wider than the bricks",
            Box::new(move |x: &mut Header| x.value_max = h.value_max + 1.0),
            &["does not match the bricks' index ranges"],
        ),
        (
            "narrower than the bricks",
            Box::new(move |x: &mut Header| x.value_min = h.value_min + 1.0),
            &["does not match the bricks' index ranges"],
        ),
    ];
    for (what, edit, parts) in edits {
        let mut b = full.clone();
        let mut h = header_of(&b);
        edit(&mut h);
        put_header(&mut b, &h);
        expect_bad_header(what, b, parts);
    }
}

#[test]
fn header_numbers_print_compactly() {
    let mut b = valid_store();
    let mut h = header_of(&b);
    h.spacing = [1.0, -1e300, 1e-300];
    put_header(&mut b, &h);
    expect_bad_header("spacing", b, &["spacing 1,-1e300,1e-300"]);
}

/// Expects `BadIndexEntry` for `brick`, one short line, with every part.
fn expect_bad_entry(what: &str, b: Vec<u8>, brick: u64, parts: &[&str]) {
    let e = open_err(b);
    let msg = e.to_string();
    match e {
        StoreError::BadIndexEntry { brick: got, .. } if got == brick => {}
        e => panic!("{what}: expected BadIndexEntry for brick {brick}, got {e:?}: {msg}"),
    }
    assert!(msg.contains(&format!("brick {brick}")), "{what}: {msg}");
    assert!(msg.len() < 240, "{what}: not a short line: {msg}");
    for p in parts {
        assert!(msg.contains(p), "{what}: `{msg}` lacks `{p}`");
    }
}

#[test]
fn index_flags_and_ranges_are_checked() {
    let full = valid_store();
    type Edit = Box<dyn Fn(&mut IndexEntry)>;
    let edits: Vec<(&str, Edit, &[&str])> = vec![
        (
            "unknown flag bit 2",
            Box::new(|e: &mut IndexEntry| e.flags |= 4),
            &["unknown flag bits 0x4"],
        ),
        (
            "unknown flag bit 31",
            Box::new(|e: &mut IndexEntry| e.flags |= 1 << 31),
            &["unknown flag bits 0x80000000"],
        ),
        (
            "no finite voxel in a u16 brick",
            Box::new(|e: &mut IndexEntry| (e.min, e.max, e.flags) = (0.0, 0.0, FLAG_NO_FINITE)),
            &["u16 voxels are always finite"],
        ),
        (
            "constant with two values",
            Box::new(|e: &mut IndexEntry| e.flags = FLAG_CONSTANT),
            &["flagged constant"],
        ),
        (
            "infinite max",
            Box::new(|e: &mut IndexEntry| e.max = f64::INFINITY),
            &["not finite"],
        ),
        (
            "beyond u16",
            Box::new(|e: &mut IndexEntry| e.max = 65536.0),
            &["not a range of u16 values"],
        ),
        (
            "below u16",
            Box::new(|e: &mut IndexEntry| e.min = -1.0),
            &["not a range of u16 values"],
        ),
        (
            "fractional",
            Box::new(|e: &mut IndexEntry| e.min += 0.5),
            &["not a range of u16 values"],
        ),
        (
            "huge min above max",
            Box::new(|e: &mut IndexEntry| e.min = 1e300),
            &["1e300", "min is greater than max"],
        ),
    ];
    for (what, edit, parts) in edits {
        let mut b = full.clone();
        let mut e = entry_at(&b, 6);
        edit(&mut e);
        put_entry(&mut b, 6, &e);
        expect_bad_entry(what, b, 6, parts);
    }
}

/// A valid f32 store (9×4×3, K = 4: 3 bricks along x) whose brick 0 (stored x in -1..=4,
/// halo included) is all NaN.
fn f32_store_with_nan_brick() -> Vec<u8> {
    let dims = [9u64, 4, 3];
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let voxels: Vec<f32> = (0..n)
        .map(|i| if i % 9 <= 4 { f32::NAN } else { i as f32 })
        .collect();
    let vol = RawVolume::from_slice(dims, &voxels);
    store_bytes(
        Path::new(NAME),
        &mut vol.source(),
        WriteOptions {
            brick: 4,
            halo: 1,
            ..WriteOptions::default()
        },
    )
}

#[test]
fn no_finite_flag_is_checked() {
    let full = f32_store_with_nan_brick();
    let s = open(full.clone()).expect("the f32 store opens");
    assert!(!s.entry(0).has_finite(), "{:?}", s.entry(0));
    assert!(s.entry(1).has_finite(), "{:?}", s.entry(1));
    type Edit = Box<dyn Fn(&mut IndexEntry)>;
    let edits: Vec<(&str, Edit, &[&str])> = vec![
        (
            "with a range",
            Box::new(|e: &mut IndexEntry| e.max = 1.0),
            &["not [0, 0]"],
        ),
        (
            "and constant",
            Box::new(|e: &mut IndexEntry| e.flags |= FLAG_CONSTANT),
            &["both constant"],
        ),
    ];
    for (what, edit, parts) in edits {
        let mut b = full.clone();
        let mut e = entry_at(&b, 0);
        edit(&mut e);
        put_entry(&mut b, 0, &e);
        expect_bad_entry(what, b, 0, parts);
    }
    // Clearing the flag makes brick 0's [0, 0] count: the header no longer matches.
    let mut b = full.clone();
    let mut e = entry_at(&b, 0);
    e.flags = 0;
    put_entry(&mut b, 0, &e);
    expect_bad_header("flag cleared", b, &["does not match"]);
}

#[test]
fn voxel_type_confusion_is_found_by_the_ranges() {
    // u16 and i16 bricks have the same lengths and checksums: a header that says i16 over u16
    // data above 32767 is found by the index ranges, which no i16 can have.
    let mut b = valid_store();
    assert!(header_of(&b).value_max > 32767.0);
    patch_header(&mut b, 40, &[3]);
    let e = open_err(b);
    assert!(
        matches!(e, StoreError::BadIndexEntry { .. })
            && e.to_string().contains("not a range of i16 values"),
        "{e:?}: {e}"
    );
}
