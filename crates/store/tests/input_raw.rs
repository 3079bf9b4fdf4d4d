//! Raw volumes through `input::open`, and, where the shared data set is present, the converted
//! reference files (MetaImage, NIfTI-1) against their raw originals.

use std::fs;
use std::path::Path;

use brickcast_store::input::{self, ByteOrder, RawOptions};
use brickcast_store::{VolumeSource, VoxelType};
use brickcast_testkit::shared_files_or_skip;

mod inputs;

use inputs::*;

// ---------------------------------------------------------------- shared reference data

fn compare_with_raw(header: &Path, raw: &Path, ty: VoxelType, dims: [u64; 3], spacing: [f64; 3]) {
    let (src, slices) = read_all(header).unwrap_or_else(|e| panic!("{e}"));
    let m = src.meta();
    assert_eq!(
        (m.dims, m.voxel_type, m.spacing),
        (dims, ty, spacing),
        "{}",
        header.display()
    );
    let raw_bytes = fs::read(raw).unwrap();
    let got = slices.concat();
    assert_eq!(got.len(), raw_bytes.len(), "{}: size", header.display());
    if let Some(i) = got.iter().zip(&raw_bytes).position(|(a, b)| a != b) {
        let d = got.iter().zip(&raw_bytes).filter(|(a, b)| a != b).count();
        panic!(
            "{} differs from {} at byte {i} ({d} bytes differ)",
            header.display(),
            raw.display()
        );
    }
}

#[test]
fn shared_reference_files_match_raw() {
    let Some(d) = shared_files_or_skip(
        "shared_reference_files_match_raw",
        &[
            "formats/HeadMRVolume.mhd",
            "formats/HeadMRVolume.raw",
            "raw/headmr_48x62x42_uint8.raw",
            "formats/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz",
            "raw/mni152_2009a_t1_197x233x189_uint8.raw",
        ],
    ) else {
        return;
    };
    compare_with_raw(
        &d.join("formats/HeadMRVolume.mhd"),
        &d.join("raw/headmr_48x62x42_uint8.raw"),
        VoxelType::U8,
        [48, 62, 42],
        [4.0; 3],
    );
    compare_with_raw(
        &d.join("formats/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz"),
        &d.join("raw/mni152_2009a_t1_197x233x189_uint8.raw"),
        VoxelType::U8,
        [197, 233, 189],
        [1.0; 3],
    );
}

#[test]
fn raw_still_works() {
    let dir = tempfile::tempdir().unwrap();
    let v = vol(VoxelType::F32, [3, 3, 3], [1.0, 1.0, 2.0], 5);
    let p = dir.path().join("v.raw");
    fs::write(&p, v.bytes_in(ByteOrder::Big)).unwrap();
    let raw = RawOptions {
        dims: Some(v.meta.dims),
        voxel_type: Some(v.voxel_type()),
        spacing: Some(v.meta.spacing),
        byte_order: ByteOrder::Big,
    };
    let mut src = input::open(&p, &raw).unwrap();
    let mut got = vec![0u8; v.bytes.len()];
    let sb = src.meta().slice_bytes();
    for z in 0..3 {
        src.read_slice(&mut got[z * sb..(z + 1) * sb]).unwrap();
    }
    assert_eq!(got, v.bytes);
    let e = input::open(&p, &RawOptions::default())
        .err()
        .expect("raw needs dims");
    assert!(e.to_string().contains("v.raw"), "{e}");
}
