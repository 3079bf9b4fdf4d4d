//! What the input-format tests (`input_nrrd.rs`, `input_metaimage.rs`, `input_nifti.rs`,
//! `input_raw.rs`) share: test volumes, compressors, and reading a file through `input::open`
//! with the checks of its volume or its error.

#![allow(dead_code)]

use std::fs;
use std::io::Write;
use std::path::Path;

use brickcast_store::input::{self, ByteOrder, RawOptions};
use brickcast_store::{InputError, VolumeSource, VoxelType};
use brickcast_testkit::RawVolume;
use flate2::write::{GzEncoder, ZlibEncoder};
use flate2::Compression as Level;

pub const ORDERS: [ByteOrder; 2] = [ByteOrder::Little, ByteOrder::Big];

/// A test volume of hashed voxel values (a different one for each `seed`).
pub fn vol(ty: VoxelType, dims: [u64; 3], spacing: [f64; 3], seed: u32) -> RawVolume {
    let mut i = 0u32;
    RawVolume::from_f64(dims, ty, |_| {
        let r = i
            .wrapping_mul(2_654_435_761)
            .wrapping_add(seed.wrapping_mul(40_503))
            ^ (i << 7);
        i += 1;
        match ty {
            VoxelType::U8 => r as u8 as f64,
            VoxelType::U16 => r as u16 as f64,
            VoxelType::I16 => r as u16 as i16 as f64,
            VoxelType::F32 => ((r % 20001) as f32 * 0.37 - 3700.0) as f64,
        }
    })
    .with_spacing(spacing)
}

/// The dimensions as a header writes them: `nx ny nz`.
pub fn dims_str(v: &RawVolume) -> String {
    let [nx, ny, nz] = v.dims();
    format!("{nx} {ny} {nz}")
}

pub fn gzip(b: &[u8]) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Level::default());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

pub fn zlib(b: &[u8]) -> Vec<u8> {
    let mut e = ZlibEncoder::new(Vec::new(), Level::default());
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

pub fn write(path: &Path, parts: &[&[u8]]) {
    fs::write(path, parts.concat()).unwrap();
}

pub type Source = Box<dyn VolumeSource + Send>;

/// A header edit for a table of cases.
pub type Edit<T> = Box<dyn Fn(&mut T)>;

/// Opens `path` and reads every slice.
pub fn read_all(path: &Path) -> Result<(Source, Vec<Vec<u8>>), InputError> {
    let mut src = input::open(path, &RawOptions::default())?;
    let meta = src.meta().clone();
    let mut slices = Vec::new();
    for _ in 0..meta.dims[2] {
        let mut buf = vec![0u8; meta.slice_bytes()];
        src.read_slice(&mut buf)?;
        slices.push(buf);
    }
    Ok((src, slices))
}

/// Reads `path` and checks meta and every slice against `v`.
pub fn expect_volume(what: &str, path: &Path, v: &RawVolume) {
    let (src, slices) = read_all(path).unwrap_or_else(|e| panic!("{what}: {e}"));
    let m = src.meta();
    assert_eq!(m.dims, v.meta.dims, "{what}: dims");
    assert_eq!(m.voxel_type, v.voxel_type(), "{what}: voxel type");
    for a in 0..3 {
        assert!(
            (m.spacing[a] - v.meta.spacing[a]).abs() < 1e-9 * v.meta.spacing[a],
            "{what}: spacing {:?}, expected {:?}",
            m.spacing,
            v.meta.spacing
        );
    }
    let sb = m.slice_bytes();
    for (z, s) in slices.iter().enumerate() {
        let want = &v.bytes[z * sb..(z + 1) * sb];
        if s != want {
            let i = s.iter().zip(want).position(|(a, b)| a != b).unwrap();
            panic!(
                "{what}: slice {z} differs from byte {i} (voxel {}): got {:02x?}, expected {:02x?}",
                i / v.voxel_type().size(),
                &s[i..(i + 8).min(sb)],
                &want[i..(i + 8).min(sb)]
            );
        }
    }
}

/// Expects an error whose message contains the file name of `names` and every `parts`.
pub fn expect_error(what: &str, path: &Path, names: &Path, parts: &[&str]) -> InputError {
    let e = match read_all(path) {
        Ok(_) => panic!("{what}: opened and read without error"),
        Err(e) => e,
    };
    let msg = e.to_string();
    let name = names.file_name().unwrap().to_string_lossy();
    assert!(
        msg.contains(&*name),
        "{what}: `{msg}` does not name `{name}`"
    );
    for p in parts {
        assert!(
            msg.to_lowercase().contains(&p.to_lowercase()),
            "{what}: `{msg}` does not mention `{p}`"
        );
    }
    e
}
