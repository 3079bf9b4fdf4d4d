//! The store half of the structured fuzzing: stores written by the project's writer, mutated
//! byte by byte and field by field (header, index entries, level-table entries, checksums
//! fixed), read to the end and checked against the level rule.

use std::io::Cursor;
use std::path::Path;
use std::sync::atomic::AtomicBool;

use brickcast_store::{
    max_coarser_levels, write_store, Compression, Header, IndexEntry, LevelEntry, Levels,
    MemSource, MemStorage, Store, WriteOptions, HEADER_BYTES, INDEX_ENTRY_BYTES, LEVEL_ENTRY_BYTES,
};
use brickcast_testkit::Rng;

use super::{check_message, interesting_f64, interesting_u64, mutate_bytes, same, Vol};

// ---------------------------------------------------------------- stores

const STORE: &str = "fuzz-store.bcs";

pub fn make_store(rng: &mut Rng, vol: &Vol) -> Vec<u8> {
    let max = max_coarser_levels(vol.dims);
    let opts = WriteOptions {
        brick: rng.range(4, 6) as u32,
        halo: rng.range(1, 3) as u32,
        levels: if rng.chance(30) {
            Levels::Auto
        } else {
            Levels::Count(rng.below(max as u64 + 1) as u32)
        },
        // Compressed stores too (docs/format.md § Compressed bricks).
        compression: match rng.below(3) {
            0 => Compression::None,
            1 => Compression::Lz4,
            _ => Compression::Zstd(rng.range(1, 10) as i32),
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
pub fn check_store(vol: &Vol, bytes: Vec<u8>) -> Result<&'static str, String> {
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
    let reference = crate::levels_ref::levels_of(
        crate::levels_ref::RefVolume::from_le(vol.dims, vol.ty, &vol.le),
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

pub fn store_case(seed: u64) -> Result<String, String> {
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
