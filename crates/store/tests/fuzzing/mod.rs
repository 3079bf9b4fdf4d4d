//! What both halves of the structured fuzzing (`fuzz.rs`) share: the random small volumes, the
//! clean-error check, interesting field values and the byte-level mutations.

use std::path::Path;

use brickcast_store::input::ByteOrder;
use brickcast_store::{VolumeMeta, VoxelType};
use brickcast_testkit::Rng;

pub mod inputs;
pub mod stores;

// ---------------------------------------------------------------- volumes

const TYPES: [VoxelType; 4] = [
    VoxelType::U8,
    VoxelType::U16,
    VoxelType::I16,
    VoxelType::F32,
];

/// A random small volume as little-endian bytes.
#[derive(Clone, Debug)]
pub struct Vol {
    pub dims: [u64; 3],
    pub ty: VoxelType,
    pub le: Vec<u8>,
}

impl Vol {
    pub fn random(rng: &mut Rng) -> Vol {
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

    pub fn bytes(&self, order: ByteOrder) -> Vec<u8> {
        let mut b = self.le.clone();
        if order == ByteOrder::Big {
            for c in b.chunks_exact_mut(self.ty.size()) {
                c.reverse();
            }
        }
        b
    }

    pub fn meta(&self) -> VolumeMeta {
        VolumeMeta {
            dims: self.dims,
            voxel_type: self.ty,
            spacing: [1.0, 0.5, 2.0],
            origin: [0.0; 3],
        }
    }
}

pub fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a == b)
}

// ---------------------------------------------------------------- checks shared by both halves

/// A clean error: one line, naming one of `names`.
pub fn check_message(msg: &str, names: &[&Path]) -> Result<(), String> {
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
pub fn interesting_u64(rng: &mut Rng, was: u64) -> u64 {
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

pub fn interesting_f64(rng: &mut Rng, was: f64) -> f64 {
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
pub fn mutate_bytes(
    rng: &mut Rng,
    b: &mut Vec<u8>,
    region: std::ops::Range<usize>,
) -> (usize, bool) {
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
