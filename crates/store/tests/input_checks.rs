//! Holes found by fuzzing the inputs (issue 9), each with the case that found it: compressed
//! data whose checksum was never checked, data longer than the volume, NIfTI fields taken on
//! trust, rotated NRRD frames, directories, and messages that printed hundreds of digits.

use std::fs;
use std::io::Write;
use std::path::Path;

use brickcast_store::input::{self, RawOptions};
use brickcast_store::{InputError, VolumeSource, VoxelType};
use brickcast_testkit::RawVolume;
use flate2::write::{GzEncoder, ZlibEncoder};
use flate2::Compression as Level;

/// 4×3×2 u16 voxels, little endian.
fn voxels() -> Vec<u8> {
    RawVolume::from_fn([4, 3, 2], |[x, y, z]| (x + 4 * y + 12 * z) as u16 * 2731).bytes
}

fn gzip_level(b: &[u8], level: u32) -> Vec<u8> {
    let mut e = GzEncoder::new(Vec::new(), Level::new(level));
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

fn zlib_level(b: &[u8], level: u32) -> Vec<u8> {
    let mut e = ZlibEncoder::new(Vec::new(), Level::new(level));
    e.write_all(b).unwrap();
    e.finish().unwrap()
}

/// Opens `path` and reads every slice; returns the voxels.
fn read(path: &Path) -> Result<Vec<u8>, InputError> {
    read_with(path, &RawOptions::default())
}

fn read_with(path: &Path, raw: &RawOptions) -> Result<Vec<u8>, InputError> {
    let mut src = input::open(path, raw)?;
    let m = src.meta().clone();
    let mut out = vec![0u8; m.slice_bytes() * m.dims[2] as usize];
    for s in out.chunks_exact_mut(m.slice_bytes()) {
        src.read_slice(s)?;
    }
    Ok(out)
}

/// Expects an error: one short line naming `names`' file name and containing every part.
fn expect_err(what: &str, r: Result<Vec<u8>, InputError>, names: &Path, parts: &[&str]) {
    let msg = match r {
        Ok(_) => panic!("{what}: read without error"),
        Err(e) => e.to_string(),
    };
    let name = names.file_name().unwrap().to_string_lossy();
    assert!(
        msg.contains(&*name),
        "{what}: `{msg}` does not name `{name}`"
    );
    assert!(
        !msg.contains('\n') && msg.len() < 260,
        "{what}: not one short line ({} chars): {msg}",
        msg.len()
    );
    for p in parts {
        assert!(
            msg.to_lowercase().contains(&p.to_lowercase()),
            "{what}: `{msg}` does not mention `{p}`"
        );
    }
}

const NRRD_GZ: &str =
    "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: gzip\n\n";
const MHA: &str = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\nCompressedData = True\nElementDataFile = LOCAL\n";

/// A NIfTI-1 header for the 4×3×2 u16 volume (little endian, vox_offset 352).
fn nii_header() -> Vec<u8> {
    let mut b = vec![0u8; 352];
    b[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in [3i16, 4, 3, 2, 1, 1, 1, 1].iter().enumerate() {
        b[40 + 2 * i..42 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    b[70..72].copy_from_slice(&512i16.to_le_bytes()); // uint16
    b[72..74].copy_from_slice(&16i16.to_le_bytes());
    for i in 0..8 {
        b[76 + 4 * i..80 + 4 * i].copy_from_slice(&1f32.to_le_bytes());
    }
    b[108..112].copy_from_slice(&352f32.to_le_bytes());
    b[112..116].copy_from_slice(&1f32.to_le_bytes());
    b[344..348].copy_from_slice(b"n+1\0");
    b
}

/// Every compressed container, with the voxel data compressed by `f(bytes, zlib)`; the
/// NIfTI file is compressed whole (header and voxels).
fn build(f: &dyn Fn(&[u8], bool) -> Vec<u8>) -> Vec<(&'static str, Vec<u8>)> {
    let vox = voxels();
    let nii = [nii_header(), vox.clone()].concat();
    vec![
        ("v.nrrd", [NRRD_GZ.as_bytes(), &f(&vox, false)].concat()),
        ("v.mha", [MHA.as_bytes(), &f(&vox, true)].concat()),
        ("g.mha", [MHA.as_bytes(), &f(&vox, false)].concat()),
        ("v.nii.gz", f(&nii, false)),
    ]
}

#[test]
fn compressed_data_is_checked_against_its_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let want = voxels();
    // Stored (level 0) deflate blocks: a flipped byte inside decompresses without complaint;
    // only the trailer's CRC-32 (gzip) or Adler-32 (zlib) can tell.
    let stored = build(&|b, z| {
        if z {
            zlib_level(b, 0)
        } else {
            gzip_level(b, 0)
        }
    });
    for (name, bytes) in stored {
        let p = dir.path().join(name);
        fs::write(&p, &bytes).unwrap();
        assert_eq!(read(&p).unwrap(), want, "{name}: intact");
        // A byte of the stored block's payload: the last voxels, just before the trailer.
        let trailer = if name == "v.mha" { 4 } else { 8 };
        let flip = bytes.len() - trailer - 3;
        let mut bad = bytes.clone();
        bad[flip] ^= 0x01;
        fs::write(&p, &bad).unwrap();
        expect_err(&format!("{name}: flipped byte"), read(&p), &p, &["corrupt"]);
        // The checksum itself.
        let mut bad = bytes.clone();
        bad[bytes.len() - trailer] ^= 0x80;
        fs::write(&p, &bad).unwrap();
        expect_err(&format!("{name}: flipped checksum"), read(&p), &p, &[]);
        // The trailer cut (in part or whole): the voxels are all there, the check is not.
        for cut in [1, trailer / 2, trailer] {
            fs::write(&p, &bytes[..bytes.len() - cut]).unwrap();
            expect_err(&format!("{name}: trailer cut by {cut}"), read(&p), &p, &[]);
        }
    }
}

#[test]
fn compressed_data_must_end_with_the_voxels() {
    let dir = tempfile::tempdir().unwrap();
    let vox = voxels();
    // More decompressed data than the volume needs.
    let long = [vox.clone(), vec![7u8; 2]].concat();
    for (name, bytes) in [
        (
            "long.nrrd",
            [NRRD_GZ.as_bytes(), &gzip_level(&long, 6)].concat(),
        ),
        ("long.mha", [MHA.as_bytes(), &zlib_level(&long, 6)].concat()),
        (
            "long.nii.gz",
            gzip_level(&[nii_header(), long.clone()].concat(), 6),
        ),
    ] {
        let p = dir.path().join(name);
        fs::write(&p, bytes).unwrap();
        expect_err(name, read(&p), &p, &["more than", "48 bytes"]);
    }
    // Bytes after the compressed stream that are not another gzip member.
    for (name, bytes) in [
        (
            "tail.nrrd",
            [NRRD_GZ.as_bytes(), &gzip_level(&vox, 6), b"junk!"].concat(),
        ),
        (
            "tail.mha",
            [MHA.as_bytes(), &zlib_level(&vox, 6), b"junk!"].concat(),
        ),
        (
            "tail.nii.gz",
            [
                gzip_level(&[nii_header(), vox.clone()].concat(), 6),
                vec![0u8; 12],
            ]
            .concat(),
        ),
    ] {
        let p = dir.path().join(name);
        fs::write(&p, bytes).unwrap();
        expect_err(name, read(&p), &p, &["after the end of the"]);
    }
    // Several gzip members (as `pigz` and `cat a.gz b.gz` make) are one stream.
    let nii = [nii_header(), vox.clone()].concat();
    let p = dir.path().join("multi.nii.gz");
    fs::write(
        &p,
        [
            gzip_level(&nii[..100], 6),
            gzip_level(&nii[100..370], 1),
            gzip_level(&nii[370..], 0),
        ]
        .concat(),
    )
    .unwrap();
    assert_eq!(read(&p).unwrap(), vox, "multi-member .nii.gz");
    let p = dir.path().join("multi.nrrd");
    fs::write(
        &p,
        [
            NRRD_GZ.as_bytes(),
            &gzip_level(&vox[..10], 6),
            &gzip_level(&vox[10..], 6),
        ]
        .concat(),
    )
    .unwrap();
    assert_eq!(read(&p).unwrap(), vox, "multi-member gzip NRRD");
    // ... each checked: a bad CRC in the first member is found.
    let mut first = gzip_level(&nii[..100], 0);
    let n = first.len();
    first[n - 8] ^= 1;
    let p = dir.path().join("multibad.nii.gz");
    fs::write(&p, [first, gzip_level(&nii[100..], 6)].concat()).unwrap();
    expect_err("multi-member, first CRC bad", read(&p), &p, &["corrupt"]);
    // A second member cut inside its header.
    let p = dir.path().join("multicut.nrrd");
    fs::write(
        &p,
        [
            NRRD_GZ.as_bytes(),
            &gzip_level(&vox, 6),
            &[0x1f, 0x8b, 8][..],
        ]
        .concat(),
    )
    .unwrap();
    expect_err("second member cut", read(&p), &p, &["header"]);
}

#[test]
fn uncompressed_data_longer_than_the_volume_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let vox = voxels();
    let head = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\n";
    // MetaImage, detached and LOCAL (as raw input, which has always refused extra bytes).
    let data = dir.path().join("d.raw");
    fs::write(&data, [vox.clone(), vec![0u8; 3]].concat()).unwrap();
    let p = dir.path().join("d.mhd");
    fs::write(&p, format!("{head}ElementDataFile = d.raw\n")).unwrap();
    expect_err(".mhd", read(&p), &data, &["3 bytes too many"]);
    let p = dir.path().join("l.mha");
    fs::write(
        &p,
        [
            format!("{head}ElementDataFile = LOCAL\n").as_bytes(),
            &vox,
            b"\n",
        ]
        .concat(),
    )
    .unwrap();
    expect_err(".mha", read(&p), &p, &["1 bytes too many"]);
    // HeaderSize = -1 means the voxels are the last bytes: extra bytes before them are fine.
    let p = dir.path().join("end.mhd");
    fs::write(
        &p,
        format!("{head}HeaderSize = -1\nElementDataFile = d.raw\n"),
    )
    .unwrap();
    fs::write(&data, [vec![9u8; 5], vox.clone()].concat()).unwrap();
    assert_eq!(read(&p).unwrap(), vox);
    // NRRD and NIfTI the same way.
    let p = dir.path().join("long.nrrd");
    let nrrd =
        "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n\n";
    fs::write(&p, [nrrd.as_bytes(), &vox, b"xy"].concat()).unwrap();
    expect_err(".nrrd", read(&p), &p, &["2 bytes too many"]);
    let p = dir.path().join("long.nii");
    fs::write(&p, [nii_header(), vox.clone(), vec![0; 4]].concat()).unwrap();
    expect_err(".nii", read(&p), &p, &["4 bytes too many"]);
}

/// Writes a NIfTI header edited by `edit` with the voxels, and reads it.
fn nii_with(
    dir: &Path,
    name: &str,
    edit: &dyn Fn(&mut [u8]),
) -> (std::path::PathBuf, Result<Vec<u8>, InputError>) {
    let mut h = nii_header();
    edit(&mut h);
    let p = dir.join(name);
    fs::write(&p, [h, voxels()].concat()).unwrap();
    let r = read(&p);
    (p, r)
}

#[test]
fn nifti_fields_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let f32_at =
        |o: usize, v: f32| move |h: &mut [u8]| h[o..o + 4].copy_from_slice(&v.to_le_bytes());
    let i16_at =
        |o: usize, v: i16| move |h: &mut [u8]| h[o..o + 2].copy_from_slice(&v.to_le_bytes());
    // dim[0] out of range is reported as the file has it (the nifti crate would read a
    // little-endian 9 as big-endian 2304).
    for (v, want) in [
        (9i16, "dim[0] = 9"),
        (-1, "dim[0] = -1"),
        (300, "dim[0] = 300"),
        // dim[0] 2 is a 2-D image (dim[3] is then ignored, as nibabel reads it): the file
        // holds two slices' bytes for one.
        (2, "bytes too many"),
    ] {
        let (p, r) = nii_with(d, "dim0.nii", &i16_at(40, v));
        expect_err(&format!("dim[0] {v}"), r, &p, &[want]);
    }
    // The same in a big-endian file.
    let mut h = vec![0u8; 352];
    h[0..4].copy_from_slice(&348i32.to_be_bytes());
    h[40..42].copy_from_slice(&9i16.to_be_bytes());
    h[344..348].copy_from_slice(b"n+1\0");
    let p = d.join("dim0be.nii");
    fs::write(&p, h).unwrap();
    expect_err("big-endian dim[0] 9", read(&p), &p, &["dim[0] = 9"]);
    // bitpix must agree with the datatype.
    for bits in [8i16, 32, 0, -16] {
        let (p, r) = nii_with(d, "bitpix.nii", &i16_at(72, bits));
        expect_err(
            &format!("bitpix {bits}"),
            r,
            &p,
            &[&format!("bitpix {bits}"), "16 bits"],
        );
    }
    // An infinite scale factor, or a valid slope with a non-finite intercept, is refused; a
    // NaN slope is "no scaling", as nibabel writes and reads it.
    let (_, r) = nii_with(d, "sclnan.nii", &f32_at(112, f32::NAN));
    assert_eq!(r.unwrap(), voxels());
    for (what, o, v) in [
        ("scl_slope inf", 112, f32::INFINITY),
        ("scl_slope -inf", 112, f32::NEG_INFINITY),
        ("scl_inter NaN with slope 1", 116, f32::NAN),
        ("scl_inter inf with slope 1", 116, f32::INFINITY),
    ] {
        let (p, r) = nii_with(d, "scl.nii", &f32_at(o, v));
        expect_err(what, r, &p, &["scl_slope", "finite"]);
    }
    // scl_slope 0 is "no scaling", whatever scl_inter says.
    let (_, r) = nii_with(d, "scl0.nii", &|h: &mut [u8]| {
        h[112..116].copy_from_slice(&0f32.to_le_bytes());
        h[116..120].copy_from_slice(&f32::NAN.to_le_bytes());
    });
    assert_eq!(r.unwrap(), voxels());
    // A slope whose values no stored type holds is refused, naming the way out.
    let (p, r) = nii_with(d, "big.nii", &f32_at(112, 3e38));
    expect_err(
        "scl_slope 3e38",
        r,
        &p,
        &["unsupported", "fit neither i16 nor u16", "--dtype f32"],
    );
}

#[test]
fn nrrd_rotated_frames_are_read_in_the_index_frame_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let vox = voxels();
    let head =
        "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n";
    // Rotated and sheared frames (and two axes along one) convert as they are, in the index
    // frame, with spacing the vectors' norms and a note naming the directions.
    for (dirs, spacing) in [
        (
            "(0.7071,0.7071,0) (-0.7071,0.7071,0) (0,0,1)",
            [1.0, 1.0, 1.0],
        ),
        ("(1,0,0) (0,1,0.01) (0,0,1)", [1.0, 1.00005, 1.0]),
        ("(1,0,0) (2,0,0) (0,0,1)", [1.0, 2.0, 1.0]),
    ] {
        let p = dir.path().join("rot.nrrd");
        fs::write(
            &p,
            [
                format!("{head}space directions: {dirs}\n\n").as_bytes(),
                &vox,
            ]
            .concat(),
        )
        .unwrap();
        let src = input::open(&p, &RawOptions::default()).unwrap();
        let notes = src.notes().join(" ");
        assert!(notes.contains("rotated or sheared"), "{dirs}: {notes}");
        for (a, want) in src.meta().spacing.iter().zip(spacing) {
            assert!((a - want).abs() < 1e-4, "{dirs}: {:?}", src.meta().spacing);
        }
        assert_eq!(read(&p).unwrap(), vox);
    }
    // A norm that overflows is not a spacing.
    let p = dir.path().join("rot.nrrd");
    fs::write(
        &p,
        [
            format!("{head}space directions: (1e300,1e300,0) (0,1,0) (0,0,1)\n\n").as_bytes(),
            &vox,
        ]
        .concat(),
    )
    .unwrap();
    expect_err("overflowing norm", read(&p), &p, &["spacing"]);
    // Axis-aligned frames, flipped and permuted, and rounding noise, are fine.
    for dirs in [
        "(-1,0,0) (0,-2,0) (0,0,3)",
        "(0,2,0) (1,0,0) (0,0,3)",
        "(1,1e-17,0) (0,2,0) (0,0,3)",
    ] {
        let p = dir.path().join("ok.nrrd");
        fs::write(
            &p,
            [
                format!("{head}space directions: {dirs}\n\n").as_bytes(),
                &vox,
            ]
            .concat(),
        )
        .unwrap();
        assert_eq!(read(&p).unwrap_or_else(|e| panic!("{dirs}: {e}")), vox);
        let src = input::open(&p, &RawOptions::default()).unwrap();
        assert!(src.notes().is_empty(), "{dirs}: {:?}", src.notes());
    }
}

#[test]
fn a_directory_is_not_a_volume() {
    let dir = tempfile::tempdir().unwrap();
    let raw = RawOptions {
        dims: Some([4, 3, 2]),
        voxel_type: Some(VoxelType::U16),
        ..RawOptions::default()
    };
    for name in [
        "volume.raw",
        "volume.nrrd",
        "volume.nii",
        "volume.nii.gz",
        "volume.mhd",
    ] {
        let p = dir.path().join(name);
        fs::create_dir(&p).unwrap();
        expect_err(name, read_with(&p, &raw), &p, &["is a directory"]);
    }
    // Without --dims either: the directory is the problem.
    let p = dir.path().join("volume.raw");
    expect_err("raw without dims", read(&p), &p, &["is a directory"]);
}

#[test]
fn messages_stay_one_short_line() {
    let dir = tempfile::tempdir().unwrap();
    let vox = voxels();
    let long = "9".repeat(400);
    let nrrd = |extra: &str| {
        format!("NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n{extra}\n")
    };
    let mhd = |extra: &str| {
        format!("NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\n{extra}ElementDataFile = LOCAL\n")
    };
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "NRRD spacing -1e300",
            nrrd("spacings: -1e300 0 1\n"),
            &["1e300"],
        ),
        (
            "NRRD spacing 1e-300",
            nrrd("spacings: 1 0 1e-300\n"),
            &["1e-300"],
        ),
        (
            "NRRD long number",
            nrrd(&format!("spacings: 1 1 x{long}\n")),
            &["not a number", "…"],
        ),
        (
            "NRRD long line",
            nrrd(&format!("{long}\n")),
            &["malformed", "…"],
        ),
        (
            "NRRD long type",
            nrrd("").replace("ushort", &long),
            &["unknown NRRD type", "…"],
        ),
        (
            "NRRD long byte skip",
            nrrd(&format!("byte skip: {long}\n")),
            &["byte skip", "…"],
        ),
        (
            "NRRD control characters",
            nrrd("").replace("encoding: raw", "encoding: \u{1b}[2Jboom"),
            &["\\u{1b}"],
        ),
        (
            "MetaImage long line",
            mhd(&format!("{long}\n")),
            &["Key = Value", "…"],
        ),
        (
            "MetaImage long HeaderSize",
            mhd(&format!("HeaderSize = {long}\n")),
            &["HeaderSize", "…"],
        ),
        (
            "MetaImage long DimSize",
            mhd("").replace("4 3 2", &format!("4 3 {long}")),
            &["DimSize", "…"],
        ),
        (
            "MetaImage zero spacing",
            mhd("ElementSpacing = 1e300 0 1\n"),
            &["1e300"],
        ),
    ];
    for (i, (what, head, parts)) in cases.into_iter().enumerate() {
        let ext = if what.starts_with("NRRD") {
            "nrrd"
        } else {
            "mha"
        };
        let p = dir.path().join(format!("m{i}.{ext}"));
        fs::write(&p, [head.as_bytes(), &vox].concat()).unwrap();
        expect_err(what, read(&p), &p, parts);
    }
    // NIfTI: a pixdim that is not finite.
    let mut h = nii_header();
    h[80..84].copy_from_slice(&f32::NAN.to_le_bytes());
    let p = dir.path().join("pix.nii");
    fs::write(&p, [h, vox.clone()].concat()).unwrap();
    expect_err("pixdim NaN", read(&p), &p, &["pixdim[1] = NaN"]);
}

#[test]
fn a_huge_claim_over_compressed_data_is_a_clean_error() {
    use brickcast_store::{store_in_memory, WriteError, WriteOptions};
    // 2^20 × 2^20 × 1 u16: one z-slice would be 2 TiB, and the gzip stream's size says
    // nothing about it. The writer must not abort on the allocation.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.nrrd");
    let head = NRRD_GZ.replace("sizes: 4 3 2", "sizes: 1048576 1048576 1");
    fs::write(&p, [head.as_bytes(), &gzip_level(&voxels(), 6)].concat()).unwrap();
    let mut src = input::open(&p, &RawOptions::default()).unwrap();
    let r = store_in_memory(Path::new("huge.bcs"), &mut src, WriteOptions::default());
    match r {
        // Where the allocation fails (no overcommit of 2 TiB) ...
        Err(e @ WriteError::Alloc { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("cannot allocate"), "{msg}");
            assert!(msg.contains("1048576x1048576x1 u16"), "{msg}");
        }
        // ... or, where it is granted lazily, the data runs out.
        Err(WriteError::Input(e @ InputError::Truncated { .. })) => {
            assert!(e.to_string().contains("huge.nrrd"), "{e}");
        }
        Err(e) => panic!("unexpected error {e:?}"),
        Ok(_) => panic!("a 48-byte stream converted as 2^40 voxels"),
    }
}

#[test]
fn nrrd_vectors_with_multibyte_text() {
    // Found by the fuzzer: `none` was looked for by slicing four bytes, inside a multi-byte
    // character.
    let dir = tempfile::tempdir().unwrap();
    let head =
        "NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 3 2\nendian: little\nencoding: raw\n";
    for v in [
        "ab€ (1,0,0) (0,1,0) (0,0,1)",
        "€€",
        "non€",
        "(1,0,0) ü (0,1,0) (0,0,1)",
    ] {
        for key in ["space directions", "space origin"] {
            let p = dir.path().join("mb.nrrd");
            fs::write(
                &p,
                [format!("{head}{key}: {v}\n\n").as_bytes(), &voxels()].concat(),
            )
            .unwrap();
            expect_err(&format!("{key}: {v}"), read(&p), &p, &[key]);
        }
    }
}
