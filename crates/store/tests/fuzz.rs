//! Structured fuzzing of the store reader and of every input format.
//!
//! Each case builds a valid file from a random small volume (stores with the project's own
//! writer; raw, NRRD raw and gzip, attached and detached, NIfTI-1 `.nii` / `.nii.gz`, MetaImage
//! `.mha` / `.mhd` raw, zlib and gzip, written here), applies random mutations (bit flips, byte
//! sets, truncations, insertions, deletions, and field-aware edits of store headers and index
//! entries and version-2 level-table entries with their checksums fixed, of text header lines
//! and of NIfTI header fields), and
//! reads the result to the end. A case must end in
//!
//! * `Ok` with exactly the original voxels, or a clean error (one line naming the file) —
//!   where every mutated byte is covered by a checksum (store bricks, header and index; gzip
//!   and zlib streams), or where the mutation changed the length of uncompressed voxel data
//!   (which must then be refused);
//! * `Ok` with any voxels, or a clean error, where it is not (a flipped byte of raw voxels or a
//!   header edit that says something else, validly);
//!
//! and never in a panic (caught, and reported with the case's seed) or a hang (a watchdog
//! reports the case). The default run has a fixed seed and a budget of a few seconds;
//! `cargo test -p brickcast-store --test fuzz -- --ignored` runs longer, with
//! `BRICKCAST_FUZZ_CASES` cases (default 200000) from `BRICKCAST_FUZZ_SEED` (default 1), and
//! `BRICKCAST_FUZZ_SEED=S BRICKCAST_FUZZ_CASES=1` replays the case a failure names.

use std::fs;
use std::io::{Cursor, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::Duration;

use brickcast_store::input::{self, ByteOrder, RawOptions};
use brickcast_store::{
    max_coarser_levels, write_store, Header, IndexEntry, LevelEntry, Levels, MemSource, MemStorage,
    Store, VolumeMeta, VolumeSource, VoxelType, WriteOptions, HEADER_BYTES, INDEX_ENTRY_BYTES,
    LEVEL_ENTRY_BYTES,
};
use brickcast_testkit::Rng;
use flate2::write::{GzEncoder, ZlibEncoder};
use flate2::Compression;

use brickcast_testkit::levels as levels_ref;

// ---------------------------------------------------------------- volumes

const TYPES: [VoxelType; 4] = [
    VoxelType::U8,
    VoxelType::U16,
    VoxelType::I16,
    VoxelType::F32,
];

/// A random small volume as little-endian bytes.
#[derive(Clone, Debug)]
struct Vol {
    dims: [u64; 3],
    ty: VoxelType,
    le: Vec<u8>,
}

impl Vol {
    fn random(rng: &mut Rng) -> Vol {
        let ty = *rng.pick(&TYPES);
        let dims = [rng.range(1, 9), rng.range(1, 8), rng.range(1, 7)];
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let constant = rng.chance(15);
        let base = rng.next_u64();
        let nonfinite = ty == VoxelType::F32 && rng.chance(40);
        let mut le = Vec::with_capacity(n * ty.size());
        for _ in 0..n {
            let r = if constant { base } else { rng.next_u64() };
            match ty {
                VoxelType::U8 => le.push(r as u8),
                VoxelType::U16 => le.extend((r as u16).to_le_bytes()),
                VoxelType::I16 => le.extend((r as i16).to_le_bytes()),
                VoxelType::F32 => {
                    let v = if nonfinite && (r >> 20) % 6 == 0 {
                        [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][(r >> 30) as usize % 3]
                    } else {
                        ((r >> 8) % 20001) as f32 * 0.25 - 2500.0
                    };
                    le.extend(v.to_le_bytes());
                }
            }
        }
        Vol { dims, ty, le }
    }

    fn bytes(&self, order: ByteOrder) -> Vec<u8> {
        let mut b = self.le.clone();
        if order == ByteOrder::Big {
            for c in b.chunks_exact_mut(self.ty.size()) {
                c.reverse();
            }
        }
        b
    }

    fn meta(&self) -> VolumeMeta {
        VolumeMeta {
            dims: self.dims,
            voxel_type: self.ty,
            spacing: [1.0, 0.5, 2.0],
            origin: [0.0; 3],
        }
    }
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a == b)
}

// ---------------------------------------------------------------- checks shared by both halves

/// A clean error: one line, naming one of `names`.
fn check_message(msg: &str, names: &[&Path]) -> Result<(), String> {
    if msg.contains('\n') || msg.contains('\r') {
        return Err(format!("error message is not one line: {msg:?}"));
    }
    if msg.chars().count() > 400 {
        return Err(format!(
            "error message is {} characters: {msg}",
            msg.chars().count()
        ));
    }
    let named = names.iter().any(|p| {
        p.file_name()
            .is_some_and(|n| msg.contains(&*n.to_string_lossy()))
    });
    if !named {
        return Err(format!("error message names none of {names:?}: {msg}"));
    }
    Ok(())
}

/// Interesting integers for field edits.
fn interesting_u64(rng: &mut Rng, was: u64) -> u64 {
    match rng.below(12) {
        0 => 0,
        1 => 1,
        2 => was.wrapping_add(1),
        3 => was.wrapping_sub(1),
        4 => u64::MAX,
        5 => u32::MAX as u64,
        6 => 1 << 20,
        7 => (1 << 20) + 1,
        8 => 1 << 40,
        9 => was.wrapping_mul(2),
        10 => rng.below(300),
        _ => rng.next_u64(),
    }
}

fn interesting_f64(rng: &mut Rng, was: f64) -> f64 {
    match rng.below(14) {
        0 => 0.0,
        1 => -0.0,
        2 => f64::NAN,
        3 => f64::INFINITY,
        4 => f64::NEG_INFINITY,
        5 => 1e300,
        6 => -1e300,
        7 => 5e-324,
        8 => was * 2.0,
        9 => was + 1.0,
        10 => was - 1.0,
        11 => -was,
        12 => was + 0.5,
        _ => f64::from_bits(rng.next_u64()),
    }
}

/// A byte-level mutation of `b` within `region`; returns where, and whether it changed the
/// length.
fn mutate_bytes(rng: &mut Rng, b: &mut Vec<u8>, region: std::ops::Range<usize>) -> (usize, bool) {
    let before = b.len();
    let at = mutate_at(rng, b, region);
    (at, b.len() != before)
}

fn mutate_at(rng: &mut Rng, b: &mut Vec<u8>, region: std::ops::Range<usize>) -> usize {
    let lo = region.start.min(b.len());
    let hi = region.end.min(b.len());
    let at = if hi > lo {
        rng.range(lo as u64, hi as u64 - 1) as usize
    } else {
        lo
    };
    match rng.below(7) {
        0 | 1 if at < b.len() => {
            // Flip 1 to 3 bits of one byte.
            for _ in 0..rng.range(1, 3) {
                b[at] ^= 1 << rng.below(8);
            }
            at
        }
        2 if at < b.len() => {
            b[at] = *rng.pick(&[0u8, 0xff, 0x7f, 0x80, b'\n', b' ', b'-', b'9', 0x1f, 0x8b]);
            at
        }
        3 => {
            b.truncate(at);
            at
        }
        4 => {
            let n = rng.range(1, 9) as usize;
            let ins: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            b.splice(at..at, ins);
            at
        }
        5 if at < b.len() => {
            let n = rng.range(1, 9) as usize;
            let end = (at + n).min(b.len());
            b.drain(at..end);
            at
        }
        _ => {
            // Duplicate a short run.
            let end = (at + rng.range(1, 16) as usize).min(b.len());
            let run = b[at..end].to_vec();
            b.splice(at..at, run);
            at
        }
    }
}

// ---------------------------------------------------------------- stores

const STORE: &str = "fuzz-store.bcs";

fn make_store(rng: &mut Rng, vol: &Vol) -> Vec<u8> {
    let max = max_coarser_levels(vol.dims);
    let opts = WriteOptions {
        brick: rng.range(4, 6) as u32,
        halo: rng.range(1, 3) as u32,
        levels: if rng.chance(30) {
            Levels::Auto
        } else {
            Levels::Count(rng.below(max as u64 + 1) as u32)
        },
    };
    let mut out = Cursor::new(Vec::new());
    write_store(
        &mut out,
        Path::new(STORE),
        &mut MemSource::new(vol.meta(), vol.le.clone()),
        opts,
        &mut |_, _| {},
        &AtomicBool::new(false),
    )
    .expect("writing a valid store");
    out.into_inner()
}

fn fix_header_crc(b: &mut [u8]) {
    let crc = crc32fast::hash(&b[..252]);
    b[252..256].copy_from_slice(&crc.to_le_bytes());
}

/// A field-aware edit of the header (checksum fixed), or `None` when the header is not there.
fn edit_header(rng: &mut Rng, b: &mut [u8]) -> Option<String> {
    let mut h = Header::decode(b.get(..HEADER_BYTES)?.try_into().ok()?).ok()?;
    let what = match rng.below(18) {
        0 => {
            let a = rng.below(3) as usize;
            h.dims[a] = interesting_u64(rng, h.dims[a]);
            format!("dims[{a}]")
        }
        1 => {
            h.brick = interesting_u64(rng, h.brick as u64) as u32;
            "brick".into()
        }
        2 => {
            h.halo = rng.below(6) as u32;
            "halo".into()
        }
        3 => {
            let a = rng.below(3) as usize;
            h.spacing[a] = interesting_f64(rng, h.spacing[a]);
            format!("spacing[{a}]")
        }
        4 => {
            let a = rng.below(3) as usize;
            h.origin[a] = interesting_f64(rng, h.origin[a]);
            format!("origin[{a}]")
        }
        5 => {
            h.value_min = interesting_f64(rng, h.value_min);
            "value_min".into()
        }
        6 => {
            h.value_max = interesting_f64(rng, h.value_max);
            "value_max".into()
        }
        7 => {
            h.brick_count = interesting_u64(rng, h.brick_count);
            "brick_count".into()
        }
        8 => {
            h.index_offset = interesting_u64(rng, h.index_offset);
            "index_offset".into()
        }
        9 => {
            h.data_offset = interesting_u64(rng, h.data_offset);
            "data_offset".into()
        }
        10 => {
            h.data_bytes = interesting_u64(rng, h.data_bytes);
            "data_bytes".into()
        }
        11 => {
            h.order = interesting_u64(rng, h.order as u64) as u32;
            "order".into()
        }
        12 => {
            h.index_crc = rng.next_u64() as u32;
            "index_crc".into()
        }
        13 => {
            h.level_count = interesting_u64(rng, h.level_count as u64) as u32;
            "level_count".into()
        }
        14 => {
            h.level_crc = rng.next_u64() as u32;
            "level_crc".into()
        }
        15 => {
            h.version = *rng.pick(&[0u32, 1, 3, u32::MAX]);
            "version".into()
        }
        _ => {
            // A raw byte the struct cannot express (voxel type, halo byte, reserved bytes),
            // with the checksum fixed.
            let at = *rng.pick(&[40usize, 41, 42, 43, 152, 156, 160, 200, 251]);
            let v = *rng.pick(&[0u8, 1, 2, 3, 4, 5, 0xff]);
            b[at] = v;
            fix_header_crc(b);
            return Some(format!("header byte {at} = {v}"));
        }
    };
    b[..HEADER_BYTES].copy_from_slice(&h.encode());
    Some(format!("header field {what}"))
}

/// A field-aware edit of one index entry (index and header checksums fixed).
fn edit_index(rng: &mut Rng, b: &mut [u8]) -> Option<String> {
    let h = Header::decode(b.get(..HEADER_BYTES)?.try_into().ok()?).ok()?;
    let i = rng.below(h.brick_count) as usize;
    let index = h.index_offset as usize;
    let o = index + i * INDEX_ENTRY_BYTES;
    let mut e = IndexEntry::decode(b.get(o..o + INDEX_ENTRY_BYTES)?);
    let what = match rng.below(8) {
        0 => {
            e.offset = interesting_u64(rng, e.offset);
            "offset"
        }
        1 => {
            e.length = interesting_u64(rng, e.length);
            "length"
        }
        2 => {
            e.min = interesting_f64(rng, e.min);
            "min"
        }
        3 => {
            e.max = interesting_f64(rng, e.max);
            "max"
        }
        4 => {
            e.crc = rng.next_u64() as u32;
            "crc"
        }
        5 => {
            // A codec (flag bits 8..15).
            e.flags |= (rng.range(1, 255) as u32) << 8;
            "codec"
        }
        6 => {
            // Swap offsets with another brick (same lengths: a permutation of the layout).
            let j = rng.below(h.brick_count) as usize;
            let oj = index + j * INDEX_ENTRY_BYTES;
            let mut f = IndexEntry::decode(b.get(oj..oj + INDEX_ENTRY_BYTES)?);
            std::mem::swap(&mut e.offset, &mut f.offset);
            f.encode(&mut b[oj..oj + INDEX_ENTRY_BYTES]);
            "offset swapped"
        }
        _ => {
            e.flags = *rng.pick(&[0u32, 1, 2, 3, 4, 1 << 31]);
            "flags"
        }
    };
    e.encode(&mut b[o..o + INDEX_ENTRY_BYTES]);
    let end = index + h.brick_count as usize * INDEX_ENTRY_BYTES;
    let mut h2 = h;
    h2.index_crc = crc32fast::hash(b.get(index..end)?);
    b[..HEADER_BYTES].copy_from_slice(&h2.encode());
    Some(format!("index entry {i} field {what}"))
}

/// A field-aware edit of one level-table entry of a version-2 store (level-table and header
/// checksums fixed).
fn edit_levels(rng: &mut Rng, b: &mut [u8]) -> Option<String> {
    let h = Header::decode(b.get(..HEADER_BYTES)?.try_into().ok()?).ok()?;
    if h.version < 2 {
        return None;
    }
    let l = rng.below(h.level_count as u64) as usize;
    let o = HEADER_BYTES + l * LEVEL_ENTRY_BYTES;
    let mut e = LevelEntry::decode(b.get(o..o + LEVEL_ENTRY_BYTES)?);
    let what = match rng.below(4) {
        0 => {
            let a = rng.below(3) as usize;
            e.dims[a] = interesting_u64(rng, e.dims[a]);
            format!("dims[{a}]")
        }
        1 => {
            let a = rng.below(3) as usize;
            e.spacing[a] = interesting_f64(rng, e.spacing[a]);
            format!("spacing[{a}]")
        }
        2 => {
            e.first_brick = interesting_u64(rng, e.first_brick);
            "first_brick".into()
        }
        _ => {
            e.brick_count = interesting_u64(rng, e.brick_count);
            "brick_count".into()
        }
    };
    e.encode(&mut b[o..o + LEVEL_ENTRY_BYTES]);
    let end = HEADER_BYTES + h.level_count as usize * LEVEL_ENTRY_BYTES;
    let mut h2 = h;
    h2.level_crc = crc32fast::hash(b.get(HEADER_BYTES..end)?);
    b[..HEADER_BYTES].copy_from_slice(&h2.encode());
    Some(format!("level {l} field {what}"))
}

/// Opens a mutated store and reads every brick; every brick read must be exact.
fn check_store(vol: &Vol, bytes: Vec<u8>) -> Result<&'static str, String> {
    let name = Path::new(STORE);
    let store = match Store::from_storage(MemStorage::new(STORE, bytes)) {
        Ok(s) => s,
        Err(e) => {
            check_message(&e.to_string(), &[name])?;
            return Ok("refused on open");
        }
    };
    let h = store.header();
    if h.dims != vol.dims || h.voxel_type.size() != vol.ty.size() {
        return Err(format!(
            "opened as {:?} {} (was {:?} {})",
            h.dims, h.voxel_type, vol.dims, vol.ty
        ));
    }
    // Every level, against the independent implementation of the level rule.
    let reference = levels_ref::levels_of(
        levels_ref::RefVolume::from_le(vol.dims, vol.ty, &vol.le),
        store.level_count() as usize - 1,
    );
    let mut refused = false;
    for (l, want) in reference.iter().enumerate() {
        let level = store
            .level(l as u32)
            .map_err(|e| format!("level {l} of {}: {e}", store.level_count()))?;
        if level.header().dims != want.dims {
            return Err(format!(
                "level {l} opened as {:?} (the rule gives {:?})",
                level.header().dims,
                want.dims
            ));
        }
        for i in 0..level.grid().brick_count() {
            let b = match level.read_brick(i) {
                Ok(b) => b,
                Err(e) => {
                    check_message(&e.to_string(), &[name])?;
                    refused = true;
                    continue;
                }
            };
            let o = b.bbox().core_origin.map(|v| v as i64);
            let p = b.bbox().padded.map(|v| v as i64);
            let hw = b.halo() as i64;
            for z in 0..p[2] {
                for y in 0..p[1] {
                    for x in 0..p[0] {
                        let v = [o[0] - hw + x, o[1] - hw + y, o[2] - hw + z];
                        let got = b.voxel(v).expect("inside the stored box");
                        let w = want.at(v);
                        if !same(got, w) {
                            return Err(format!(
                                "level {l} brick {i} read Ok with voxel {v:?} = {got}, the \
                                 rule gives {w}"
                            ));
                        }
                    }
                }
            }
        }
    }
    Ok(if refused {
        "refused a brick"
    } else {
        "read exactly"
    })
}

fn store_case(seed: u64) -> Result<String, String> {
    let mut rng = Rng::new(seed);
    let vol = Vol::random(&mut rng);
    let mut b = make_store(&mut rng, &vol);
    let mut what = Vec::new();
    for _ in 0..rng.range(1, 3) {
        let len = b.len();
        let w = match rng.below(12) {
            0..=1 => edit_header(&mut rng, &mut b),
            2..=3 => edit_index(&mut rng, &mut b),
            4..=5 => edit_levels(&mut rng, &mut b),
            6 => Some(format!(
                "header bytes: {:?}",
                mutate_bytes(&mut rng, &mut b, 0..HEADER_BYTES)
            )),
            7 => Some(format!(
                "level table and index bytes: {:?}",
                mutate_bytes(&mut rng, &mut b, HEADER_BYTES..HEADER_BYTES + 400)
            )),
            _ => Some(format!(
                "bytes: {:?}",
                mutate_bytes(&mut rng, &mut b, 0..len)
            )),
        };
        what.extend(w);
    }
    let outcome = check_store(&vol, b).map_err(|e| format!("{what:?}: {e}"))?;
    Ok(format!("{what:?} -> {outcome}"))
}

// ---------------------------------------------------------------- inputs

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Raw,
    NrrdRaw,
    NrrdGzip,
    NhdrRaw,
    NhdrGzip,
    Nii,
    NiiGz,
    MhaRaw,
    MhaZlib,
    MhaGzip,
    MhdRaw,
    MhdZlib,
}

const FORMATS: [Format; 12] = [
    Format::Raw,
    Format::NrrdRaw,
    Format::NrrdGzip,
    Format::NhdrRaw,
    Format::NhdrGzip,
    Format::Nii,
    Format::NiiGz,
    Format::MhaRaw,
    Format::MhaZlib,
    Format::MhaGzip,
    Format::MhdRaw,
    Format::MhdZlib,
];

/// The files of one input: the file to open, an optional detached data file, and where the
/// voxel data starts in the file that holds it.
struct Files {
    main: Vec<u8>,
    data: Option<Vec<u8>>,
    /// Offset of the voxel data (compressed or not) in the file holding it.
    data_start: usize,
    /// The voxel data is one checksummed stream (gzip or zlib).
    compressed: bool,
    /// The whole main file is one checksummed stream (`.nii.gz`).
    all_compressed: bool,
}

fn gzip(b: &[u8], rng: &mut Rng) -> Vec<u8> {
    let level = *rng.pick(&[0u32, 1, 6, 9]);
    if rng.chance(20) && b.len() > 4 {
        // Two members.
        let cut = rng.range(1, b.len() as u64 - 1) as usize;
        let mut out = Vec::new();
        for part in [&b[..cut], &b[cut..]] {
            let mut e = GzEncoder::new(Vec::new(), Compression::new(level));
            e.write_all(part).unwrap();
            out.extend(e.finish().unwrap());
        }
        return out;
    }
    let mut e = GzEncoder::new(Vec::new(), Compression::new(level));
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn zlib(b: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut e = ZlibEncoder::new(Vec::new(), Compression::new(*rng.pick(&[0u32, 1, 6, 9])));
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn type_name(f: Format, ty: VoxelType) -> &'static str {
    let nrrd = matches!(
        f,
        Format::NrrdRaw | Format::NrrdGzip | Format::NhdrRaw | Format::NhdrGzip
    );
    match (nrrd, ty) {
        (true, VoxelType::U8) => "uchar",
        (true, VoxelType::U16) => "ushort",
        (true, VoxelType::I16) => "short",
        (true, VoxelType::F32) => "float",
        (false, VoxelType::U8) => "MET_UCHAR",
        (false, VoxelType::U16) => "MET_USHORT",
        (false, VoxelType::I16) => "MET_SHORT",
        (false, VoxelType::F32) => "MET_FLOAT",
    }
}

/// A NIfTI-1 header (348 bytes, 4 extension bytes) for `vol`.
fn nii_header(vol: &Vol, order: ByteOrder) -> Vec<u8> {
    let big = order == ByteOrder::Big;
    let mut b = vec![0u8; 352];
    let put16 = |b: &mut Vec<u8>, o: usize, v: i16| {
        b[o..o + 2].copy_from_slice(&if big {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        })
    };
    let put32 = |b: &mut Vec<u8>, o: usize, v: [u8; 4]| {
        let mut v = v;
        if big {
            v.reverse();
        }
        b[o..o + 4].copy_from_slice(&v);
    };
    put32(&mut b, 0, 348i32.to_le_bytes());
    let dims = [
        3i16,
        vol.dims[0] as i16,
        vol.dims[1] as i16,
        vol.dims[2] as i16,
        1,
        1,
        1,
        1,
    ];
    for (i, d) in dims.iter().enumerate() {
        put16(&mut b, 40 + 2 * i, *d);
    }
    let (code, bits) = match vol.ty {
        VoxelType::U8 => (2, 8),
        VoxelType::U16 => (512, 16),
        VoxelType::I16 => (4, 16),
        VoxelType::F32 => (16, 32),
    };
    put16(&mut b, 70, code);
    put16(&mut b, 72, bits);
    for (i, p) in [1.0f32, 1.0, 0.5, 2.0, 1.0, 1.0, 1.0, 1.0]
        .iter()
        .enumerate()
    {
        put32(&mut b, 76 + 4 * i, p.to_le_bytes());
    }
    put32(&mut b, 108, 352f32.to_le_bytes());
    put32(&mut b, 112, 1f32.to_le_bytes());
    put16(&mut b, 252, 1);
    b[344..348].copy_from_slice(b"n+1\0");
    b
}

/// Field-aware edit of a NIfTI header: one field set to an interesting value.
fn edit_nii(rng: &mut Rng, h: &mut [u8], order: ByteOrder) -> String {
    let big = order == ByteOrder::Big;
    let i16_fields: [(&str, usize); 11] = [
        ("dim[0]", 40),
        ("dim[1]", 42),
        ("dim[2]", 44),
        ("dim[3]", 46),
        ("dim[4]", 48),
        ("datatype", 70),
        ("bitpix", 72),
        ("qform_code", 252),
        ("sform_code", 254),
        ("dim[7]", 54),
        ("dim[5]", 50),
    ];
    let f32_fields: [(&str, usize); 7] = [
        ("pixdim[1]", 80),
        ("pixdim[3]", 88),
        ("vox_offset", 108),
        ("scl_slope", 112),
        ("scl_inter", 116),
        ("qoffset_x", 268),
        ("srow_x[3]", 292),
    ];
    match rng.below(10) {
        0..=5 => {
            let (name, o) = *rng.pick(&i16_fields);
            let v = *rng.pick(&[
                0i16,
                1,
                2,
                3,
                4,
                5,
                7,
                8,
                9,
                -1,
                -4,
                16,
                32,
                64,
                128,
                256,
                512,
                768,
                300,
                i16::MAX,
                i16::MIN,
            ]);
            h[o..o + 2].copy_from_slice(&if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
            format!("{name} = {v}")
        }
        6..=8 => {
            let (name, o) = *rng.pick(&f32_fields);
            let v = *rng.pick(&[
                0f32,
                -0.0,
                1.0,
                2.0,
                -1.0,
                0.5,
                348.0,
                351.0,
                356.0,
                352.5,
                1e30,
                3e38,
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::MIN_POSITIVE,
            ]);
            let b = if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            h[o..o + 4].copy_from_slice(&b);
            format!("{name} = {v}")
        }
        _ => {
            let (what, o, v): (&str, usize, &[u8]) = *rng.pick(&[
                ("magic", 344usize, &b"ni1\0"[..]),
                ("magic", 344, b"n+2\0"),
                ("sizeof_hdr", 0, &[0x1c, 0x02, 0, 0]),
                ("sizeof_hdr", 0, &[0, 0, 1, 0x5c]),
            ]);
            h[o..o + v.len()].copy_from_slice(v);
            format!("{what} = {v:?}")
        }
    }
}

fn nrrd_header(f: Format, vol: &Vol, order: ByteOrder, rng: &mut Rng) -> String {
    let enc = if matches!(f, Format::NrrdGzip | Format::NhdrGzip) {
        "gzip"
    } else {
        "raw"
    };
    let endian = if order == ByteOrder::Big {
        "big"
    } else {
        "little"
    };
    let geometry = if rng.chance(50) {
        "spacings: 1 0.5 2\n".to_string()
    } else {
        "space dimension: 3\nspace directions: (1,0,0) (0,-0.5,0) (0,0,2)\nspace origin: (1,2,3)\n"
            .to_string()
    };
    format!(
        "NRRD0004\n# fuzz\ntype: {}\ndimension: 3\nsizes: {} {} {}\nendian: {endian}\nencoding: {enc}\n{geometry}",
        type_name(f, vol.ty),
        vol.dims[0],
        vol.dims[1],
        vol.dims[2]
    )
}

fn mhd_header(f: Format, vol: &Vol, order: ByteOrder) -> String {
    let compressed = matches!(f, Format::MhaZlib | Format::MhaGzip | Format::MhdZlib);
    format!(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = {}\nCompressedData = {}\nTransformMatrix = 1 0 0 0 1 0 0 0 1\nOffset = 0 0 0\nElementSpacing = 1 0.5 2\nDimSize = {} {} {}\nElementType = {}\n",
        if order == ByteOrder::Big { "True" } else { "False" },
        if compressed { "True" } else { "False" },
        vol.dims[0],
        vol.dims[1],
        vol.dims[2],
        type_name(f, vol.ty)
    )
}

/// Interesting replacement values for a text header line's value.
const TOKENS: &[&str] = &[
    "0",
    "1",
    "2",
    "3",
    "4",
    "-1",
    "-2",
    "65536",
    "1048577",
    "4294967296",
    "18446744073709551616",
    "1e300",
    "-1e300",
    "1e-300",
    "nan",
    "inf",
    "",
    " ",
    "x",
    "raw",
    "gzip",
    "gz",
    "bzip2",
    "big",
    "little",
    "none",
    "LOCAL",
    "True",
    "False",
    "ushort",
    "short",
    "float",
    "uchar",
    "double",
    "MET_SHORT",
    "MET_FLOAT",
    "MET_DOUBLE",
    "(1,0,0) (0,1,0) (0,0,1)",
    "(0.7,0.7,0) (0,1,0) (0,0,1)",
    "none (1,0,0) (0,1,0) (0,0,1)",
    "1 1 1",
    "2 2 2",
    "1 2",
    "1 2 3 4",
    "data.raw",
    "/",
    ".",
    "LIST",
    "%d 1 2 1",
];

/// Keys worth inserting into a text header.
const KEYS: &[&str] = &[
    "byte skip: 3",
    "byte skip: -1",
    "line skip: 1",
    "data file: nowhere.raw",
    "dimension: 4",
    "kinds: domain domain domain",
    "HeaderSize = 4",
    "HeaderSize = -1",
    "ElementNumberOfChannels = 2",
    "CompressedData = True",
    "CompressedDataSize = 12",
    "ElementDataFile = LOCAL",
    "NDims = 4",
];

/// A text-aware edit of the header text `t` (lines ending in `\n`, up to `end`).
fn edit_text(rng: &mut Rng, t: &mut Vec<u8>, end: usize) -> String {
    let text = String::from_utf8_lossy(&t[..end]).into_owned();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return "empty header".into();
    }
    // Keep the magic and the blank line of attached NRRD in place most of the time.
    let i = rng.range(0, lines.len() as u64 - 1) as usize;
    let what = match rng.below(8) {
        0..=3 => {
            let line = &lines[i];
            let sep = line.find(['=', ':']).map_or(line.len(), |s| s + 1);
            let tok = *rng.pick(TOKENS);
            let new = format!("{} {tok}", &line[..sep]);
            let w = format!("line {i} `{line}` -> `{new}`");
            lines[i] = new;
            w
        }
        4 => {
            let w = format!("deleted line {i} `{}`", lines[i]);
            lines.remove(i);
            w
        }
        5 => {
            let w = format!("duplicated line {i} `{}`", lines[i]);
            let l = lines[i].clone();
            lines.insert(i, l);
            w
        }
        6 => {
            let j = rng.range(0, lines.len() as u64 - 1) as usize;
            lines.swap(i, j);
            format!("swapped lines {i} and {j}")
        }
        _ => {
            let k = rng.pick(KEYS).to_string();
            let w = format!("inserted `{k}` at line {i}");
            lines.insert(i, k);
            w
        }
    };
    let mut new = lines.join("\n");
    new.push('\n');
    if text.ends_with("\n\n") {
        new.push('\n');
    }
    t.splice(..end, new.into_bytes());
    what
}

fn build_input(rng: &mut Rng, f: Format, vol: &Vol, order: ByteOrder) -> Files {
    let data = vol.bytes(order);
    let plain = |main: Vec<u8>, start: usize| Files {
        main,
        data: None,
        data_start: start,
        compressed: false,
        all_compressed: false,
    };
    match f {
        Format::Raw => plain(data, 0),
        Format::NrrdRaw | Format::NrrdGzip => {
            let head = nrrd_header(f, vol, order, rng) + "\n";
            let body = if f == Format::NrrdGzip {
                gzip(&data, rng)
            } else {
                data
            };
            Files {
                main: [head.as_bytes(), &body].concat(),
                data: None,
                data_start: head.len(),
                compressed: f == Format::NrrdGzip,
                all_compressed: false,
            }
        }
        Format::NhdrRaw | Format::NhdrGzip => {
            let head = nrrd_header(f, vol, order, rng) + "data file: fuzz-data.bin\n";
            let gz = f == Format::NhdrGzip;
            Files {
                main: head.into_bytes(),
                data: Some(if gz { gzip(&data, rng) } else { data }),
                data_start: 0,
                compressed: gz,
                all_compressed: false,
            }
        }
        Format::Nii | Format::NiiGz => {
            let file = [nii_header(vol, order), data].concat();
            if f == Format::NiiGz {
                Files {
                    main: gzip(&file, rng),
                    data: None,
                    data_start: 0,
                    compressed: true,
                    all_compressed: true,
                }
            } else {
                plain(file, 352)
            }
        }
        Format::MhaRaw | Format::MhaZlib | Format::MhaGzip => {
            let head = mhd_header(f, vol, order) + "ElementDataFile = LOCAL\n";
            let body = match f {
                Format::MhaZlib => zlib(&data, rng),
                Format::MhaGzip => gzip(&data, rng),
                _ => data,
            };
            Files {
                main: [head.as_bytes(), &body].concat(),
                data: None,
                data_start: head.len(),
                compressed: f != Format::MhaRaw,
                all_compressed: false,
            }
        }
        Format::MhdRaw | Format::MhdZlib => {
            let head = mhd_header(f, vol, order) + "ElementDataFile = fuzz-data.bin\n";
            let z = f == Format::MhdZlib;
            Files {
                main: head.into_bytes(),
                data: Some(if z { zlib(&data, rng) } else { data }),
                data_start: 0,
                compressed: z,
                all_compressed: false,
            }
        }
    }
}

fn file_name(f: Format) -> &'static str {
    match f {
        Format::Raw => "fuzz.raw",
        Format::NrrdRaw | Format::NrrdGzip => "fuzz.nrrd",
        Format::NhdrRaw | Format::NhdrGzip => "fuzz.nhdr",
        Format::Nii => "fuzz.nii",
        Format::NiiGz => "fuzz.nii.gz",
        Format::MhaRaw | Format::MhaZlib | Format::MhaGzip => "fuzz.mha",
        Format::MhdRaw | Format::MhdZlib => "fuzz.mhd",
    }
}

/// What the mutations may do to an `Ok` result.
#[derive(Debug, PartialEq, Eq)]
enum Expect {
    /// Every mutated byte is covered by a checksum: `Ok` must give the original voxels.
    Exact,
    /// Uncompressed voxel data changed length: it must be refused.
    Error,
    /// Anything but a panic, a hang or an unclean error.
    Any,
}

/// Reads every slice of `path` (skipping absurd claims this harness would have to allocate).
fn read_input(path: &Path, raw: &RawOptions) -> Result<Option<(VolumeMeta, Vec<u8>)>, String> {
    let mut src = input::open(path, raw).map_err(|e| e.to_string())?;
    let m = src.meta().clone();
    let total = m.slice_bytes() as u64 * m.dims[2];
    if m.slice_bytes() > 64 << 20 || total > 1 << 30 {
        return Ok(None);
    }
    let mut out = vec![0u8; total as usize];
    for s in out.chunks_exact_mut(m.slice_bytes()) {
        src.read_slice(s).map_err(|e| e.to_string())?;
    }
    Ok(Some((m, out)))
}

fn input_case(seed: u64, dir: &Path) -> Result<String, String> {
    let mut rng = Rng::new(seed);
    let vol = Vol::random(&mut rng);
    let f = *rng.pick(&FORMATS);
    let order = if vol.ty.size() > 1 && rng.chance(40) {
        ByteOrder::Big
    } else {
        ByteOrder::Little
    };
    let mut files = build_input(&mut rng, f, &vol, order);
    let mut expect = Expect::Exact;
    let mut what = Vec::new();
    for _ in 0..rng.range(1, 2) {
        let detached = files.data.is_some();
        // Which file and which part of it.
        let in_data = rng.chance(55);
        let header_len = if detached {
            files.main.len()
        } else {
            files.data_start
        };
        let (e, w) = if detached && in_data {
            let d = files.data.as_mut().expect("data file");
            let len = d.len();
            let (at, resized) = mutate_bytes(&mut rng, d, 0..len);
            let e = match (files.compressed, resized) {
                (true, _) => Expect::Exact,
                (false, true) => Expect::Error,
                (false, false) => Expect::Any,
            };
            (e, format!("data file at {at} (resized {resized})"))
        } else if files.all_compressed {
            // Edit a header field, then compress again: a valid stream that says something
            // else (only while the stream is still the one built here).
            let plain = {
                use std::io::Read;
                let mut d = flate2::read::MultiGzDecoder::new(&files.main[..]);
                let mut v = Vec::new();
                d.read_to_end(&mut v)
                    .ok()
                    .filter(|_| v.len() >= 348)
                    .map(|_| v)
            };
            if let (Some(mut plain), true) = (plain, rng.chance(30)) {
                let w = edit_nii(&mut rng, &mut plain[..348], order);
                files.main = gzip(&plain, &mut rng);
                (Expect::Any, format!("nii field {w}"))
            } else {
                let len = files.main.len();
                let (at, resized) = mutate_bytes(&mut rng, &mut files.main, 0..len);
                (
                    Expect::Exact,
                    format!("compressed file at {at} (resized {resized})"),
                )
            }
        } else if in_data && f != Format::Raw && header_len < files.main.len() {
            let len = files.main.len();
            let (at, resized) = mutate_bytes(&mut rng, &mut files.main, header_len..len);
            let e = match (files.compressed, resized) {
                (true, _) => Expect::Exact,
                (false, true) => Expect::Error,
                (false, false) => Expect::Any,
            };
            (e, format!("data at {at} (resized {resized})"))
        } else if f == Format::Raw {
            let len = files.main.len();
            let (at, resized) = mutate_bytes(&mut rng, &mut files.main, 0..len);
            let e = if resized { Expect::Error } else { Expect::Any };
            (e, format!("raw at {at} (resized {resized})"))
        } else if matches!(f, Format::Nii) {
            if rng.chance(60) {
                let w = edit_nii(&mut rng, &mut files.main[..348], order);
                (Expect::Any, format!("nii field {w}"))
            } else {
                let (at, r) = mutate_bytes(&mut rng, &mut files.main, 0..352);
                (Expect::Any, format!("nii header at {at} (resized {r})"))
            }
        } else if rng.chance(60) {
            let w = edit_text(&mut rng, &mut files.main, header_len);
            (Expect::Any, format!("text: {w}"))
        } else {
            let (at, r) = mutate_bytes(&mut rng, &mut files.main, 0..header_len);
            (Expect::Any, format!("header bytes at {at} (resized {r})"))
        };
        // The weakest expectation of all mutations holds.
        expect = match (expect, e) {
            (Expect::Any, _) | (_, Expect::Any) => Expect::Any,
            (Expect::Error, _) | (_, Expect::Error) => Expect::Error,
            _ => Expect::Exact,
        };
        what.push(w);
        // Only the first mutation's position bookkeeping is reliable.
        if !matches!(expect, Expect::Exact) {
            break;
        }
    }
    let main = dir.join(file_name(f));
    let data = dir.join("fuzz-data.bin");
    fs::write(&main, &files.main).unwrap();
    match &files.data {
        Some(d) => fs::write(&data, d).unwrap(),
        None => {
            let _ = fs::remove_file(&data);
        }
    }
    let raw = RawOptions {
        dims: Some(vol.dims),
        voxel_type: Some(vol.ty),
        spacing: None,
        byte_order: order,
    };
    let label = format!("{f:?} {order:?} {:?} {}: {what:?}", vol.dims, vol.ty);
    let r = read_input(&main, &raw);
    match (r, &expect) {
        (Err(msg), _) => {
            check_message(&msg, &[&main, &data]).map_err(|e| format!("{label}: {e}"))?;
            Ok(format!("{label} -> refused"))
        }
        (Ok(None), _) => Ok(format!("{label} -> absurd claim, not read")),
        (Ok(Some(_)), Expect::Error) => Err(format!(
            "{label}: uncompressed data of another length read without error"
        )),
        (Ok(Some((m, got))), Expect::Exact) => {
            if m.dims != vol.dims || m.voxel_type != vol.ty || got != vol.le {
                return Err(format!(
                    "{label}: read Ok with other voxels ({:?} {}) though a checksum covers every change",
                    m.dims, m.voxel_type
                ));
            }
            Ok(format!("{label} -> read exactly"))
        }
        (Ok(Some(_)), Expect::Any) => Ok(format!("{label} -> read")),
    }
}

// ---------------------------------------------------------------- driver

/// Runs `cases` cases of each half from `seed`, each under `catch_unwind`, with a watchdog.
fn run(seed: u64, cases: u64) {
    let (tx, rx) = mpsc::channel::<(u64, Option<String>)>();
    let worker = std::thread::spawn(move || {
        let dir = tempfile::tempdir().unwrap();
        let mut failures = Vec::new();
        let mut outcomes = std::collections::BTreeMap::<String, u64>::new();
        for i in 0..cases {
            let case_seed = seed.wrapping_add(i.wrapping_mul(0x2545_f491_4f6c_dd1d));
            tx.send((case_seed, None)).ok();
            for (half, r) in [
                (
                    "store",
                    catch_unwind(AssertUnwindSafe(|| store_case(case_seed))),
                ),
                (
                    "input",
                    catch_unwind(AssertUnwindSafe(|| input_case(case_seed, dir.path()))),
                ),
            ] {
                match r {
                    Ok(Ok(o)) => {
                        let kind = o.rsplit("-> ").next().unwrap_or("").to_string();
                        *outcomes.entry(format!("{half}: {kind}")).or_default() += 1;
                    }
                    Ok(Err(e)) => failures.push(format!("{half} case seed {case_seed}: {e}")),
                    Err(p) => {
                        let msg = p
                            .downcast_ref::<String>()
                            .cloned()
                            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                            .unwrap_or_default();
                        failures.push(format!("{half} case seed {case_seed}: PANIC {msg}"));
                    }
                }
            }
        }
        tx.send((0, Some(format!("{outcomes:#?}")))).ok();
        failures
    });
    loop {
        match rx.recv_timeout(Duration::from_secs(30)) {
            Ok((_, Some(summary))) => {
                eprintln!("fuzz outcomes: {summary}");
                break;
            }
            Ok(_) => {}
            Err(mpsc::RecvTimeoutError::Timeout) => {
                panic!("a fuzz case hung (see the last seed sent); rerun with BRICKCAST_FUZZ_SEED")
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    let failures = worker
        .join()
        .expect("the fuzz driver itself does not panic");
    assert!(
        failures.is_empty(),
        "{} failing cases (replay one with BRICKCAST_FUZZ_SEED=<seed> BRICKCAST_FUZZ_CASES=1 \
         cargo test -p brickcast-store --test fuzz -- --ignored):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn fuzz_stores_and_inputs() {
    run(0x5eed_b41c_ca57, 4000);
}

#[test]
#[ignore = "long fuzzing run: BRICKCAST_FUZZ_CASES, BRICKCAST_FUZZ_SEED"]
fn fuzz_long() {
    run(
        env_u64("BRICKCAST_FUZZ_SEED", 1),
        env_u64("BRICKCAST_FUZZ_CASES", 200_000),
    );
}

/// The harness finds what it is meant to find: a reader that accepted wrong voxels, or a
/// message that is not one line, is reported.
#[test]
fn the_oracle_is_not_blind() {
    let mut rng = Rng::new(3);
    let vol = Vol::random(&mut rng);
    let good = make_store(&mut rng, &vol);
    assert_eq!(check_store(&vol, good.clone()), Ok("read exactly"));
    let mut other = vol.clone();
    other.le[0] ^= 1;
    assert!(
        check_store(&other, good).is_err(),
        "wrong voxels must be reported"
    );
    assert!(check_message("a.bcs: two\nlines", &[Path::new("a.bcs")]).is_err());
    assert!(check_message("no name here", &[Path::new("a.bcs")]).is_err());
    assert!(check_message(
        &format!("a.bcs: {}", "9".repeat(400)),
        &[Path::new("a.bcs")]
    )
    .is_err());
}
