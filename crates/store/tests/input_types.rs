//! The voxel types and layouts beyond the store's own, through `input::open`: every sample
//! type converted by the one rule of `brickcast_store::sample` (docs/inputs.md), NIfTI
//! scaling, NIfTI-2, `.hdr`/`.img` pairs and Analyze 7.5, 4-D files with `--time`, NRRD bzip2
//! and ascii, MetaImage's wider types, and the note for a rotated frame.

use std::fs;
use std::io::Write;
use std::path::Path;

use brickcast_store::input::{self, HeaderOptions, InputFormat, RawOptions};
use brickcast_store::sample::Rounding;
use brickcast_store::{VolumeSource, VoxelType};

/// Reads every slice of `src`; returns the voxels as f64 and the stored type.
fn voxels(mut src: Box<dyn VolumeSource + Send>) -> (VoxelType, Vec<f64>) {
    let m = src.meta().clone();
    let mut out = Vec::new();
    let mut buf = vec![0u8; m.slice_bytes()];
    for _ in 0..m.dims[2] {
        src.read_slice(&mut buf).unwrap();
        let n = buf.len() / m.voxel_type.size();
        out.extend((0..n).map(|i| m.voxel_type.value_at(&buf, i)));
    }
    (m.voxel_type, out)
}

fn open(p: &Path) -> Result<Box<dyn VolumeSource + Send>, String> {
    input::open(p, &RawOptions::default()).map_err(|e| e.to_string())
}

/// The error of opening or reading `p` (some conversions survey the data when opened).
fn read_err(p: &Path) -> String {
    let mut s = match open(p) {
        Err(e) => return e,
        Ok(s) => s,
    };
    let mut b = vec![0u8; s.meta().slice_bytes()];
    for _ in 0..s.meta().dims[2] {
        if let Err(e) = s.read_slice(&mut b) {
            return e.to_string();
        }
    }
    panic!("{}: read without error", p.display())
}

fn open_with(
    p: &Path,
    time: Option<u64>,
    rounding: Rounding,
) -> Result<(VoxelType, Vec<f64>), String> {
    let opts = HeaderOptions { time, rounding };
    input::open_with(p, InputFormat::from_path(p), &opts)
        .map(voxels)
        .map_err(|e| e.to_string())
}

/// A NIfTI-1 header for `dims` (dim[0] = dims.len()) of `datatype`/`bitpix`.
fn nifti1(dims: &[i16], datatype: i16, bitpix: i16, magic: &[u8; 4], vox_offset: f32) -> Vec<u8> {
    let mut h = vec![0u8; 348];
    h[0..4].copy_from_slice(&348i32.to_le_bytes());
    h[40..42].copy_from_slice(&(dims.len() as i16).to_le_bytes());
    for (i, d) in dims.iter().enumerate() {
        h[42 + 2 * i..44 + 2 * i].copy_from_slice(&d.to_le_bytes());
    }
    h[70..72].copy_from_slice(&datatype.to_le_bytes());
    h[72..74].copy_from_slice(&bitpix.to_le_bytes());
    for i in 0..8 {
        h[76 + 4 * i..80 + 4 * i].copy_from_slice(&1f32.to_le_bytes());
    }
    h[108..112].copy_from_slice(&vox_offset.to_le_bytes());
    h[344..348].copy_from_slice(magic);
    h
}

fn set_f32(h: &mut [u8], at: usize, v: f32) {
    h[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

/// A single-file NIfTI-1 of `dims` holding `data`.
fn nii(dir: &Path, name: &str, dims: &[i16], code: (i16, i16), data: &[u8]) -> std::path::PathBuf {
    let mut f = nifti1(dims, code.0, code.1, b"n+1\0", 352.0);
    f.extend_from_slice(&[0; 4]);
    f.extend_from_slice(data);
    let p = dir.join(name);
    fs::write(&p, f).unwrap();
    p
}

fn le<T: Copy, const N: usize>(v: &[T], f: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    v.iter().flat_map(|&x| f(x)).collect()
}

#[test]
fn nifti_types_convert_by_the_rule() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dims = [2i16, 2, 1];
    // int8 → i16, exactly.
    let p = nii(
        d,
        "i8.nii",
        &dims,
        (256, 8),
        &le(&[-128i8, -1, 0, 127], |x| [x as u8]),
    );
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::I16, vec![-128.0, -1.0, 0.0, 127.0])
    );
    // int32 labels that fit u16 → u16; uint32 small → i16; int64 → i16.
    let p = nii(
        d,
        "i32.nii",
        &dims,
        (8, 32),
        &le(&[0i32, 7, 40000, 3], i32::to_le_bytes),
    );
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::U16, vec![0.0, 7.0, 40000.0, 3.0])
    );
    let p = nii(
        d,
        "u32.nii",
        &dims,
        (768, 32),
        &le(&[0u32, 1, 2, 300], u32::to_le_bytes),
    );
    assert_eq!(voxels(open(&p).unwrap()).0, VoxelType::I16);
    let p = nii(
        d,
        "i64.nii",
        &dims,
        (1024, 64),
        &le(&[-5i64, 1, 2, 3], i64::to_le_bytes),
    );
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::I16, vec![-5.0, 1.0, 2.0, 3.0])
    );
    // int32 beyond u16 but exact in f32 → f32; beyond 2^24 → refused, naming --dtype f32.
    let p = nii(
        d,
        "big.nii",
        &dims,
        (8, 32),
        &le(&[-1i32, 1 << 20, 0, 0], i32::to_le_bytes),
    );
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::F32, vec![-1.0, (1 << 20) as f64, 0.0, 0.0])
    );
    let p = nii(
        d,
        "huge.nii",
        &dims,
        (8, 32),
        &le(&[0i32, (1 << 24) + 1, 0, 0], i32::to_le_bytes),
    );
    let e = open(&p).err().unwrap();
    assert!(e.contains("huge.nii") && e.contains("--dtype f32"), "{e}");
    // float64: exact values → f32; 0.1 refused unless rounding is accepted.
    let p = nii(
        d,
        "f64.nii",
        &dims,
        (64, 64),
        &le(&[0.5f64, -2.0, 1e10, f64::NAN], f64::to_le_bytes),
    );
    let (t, v) = voxels(open(&p).unwrap());
    assert_eq!((t, &v[..3]), (VoxelType::F32, &[0.5, -2.0, 1e10][..]));
    assert!(v[3].is_nan());
    let p = nii(
        d,
        "f64r.nii",
        &dims,
        (64, 64),
        &le(&[0.1f64, 0.0, 0.0, 0.0], f64::to_le_bytes),
    );
    let e = open(&p).err().unwrap();
    assert!(
        e.contains("not all exact in f32") && e.contains("--dtype f32"),
        "{e}"
    );
    let (t, v) = open_with(&p, None, Rounding::Accept).unwrap();
    assert_eq!((t, v[0]), (VoxelType::F32, 0.1f32 as f64));
    // --dtype f32 on the command line means the same.
    let raw = RawOptions {
        voxel_type: Some(VoxelType::F32),
        ..RawOptions::default()
    };
    assert!(input::open(&p, &raw).is_ok());
}

#[test]
fn nifti_scaling_is_applied() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = le(&[0i16, 1000, 2000, 3000], i16::to_le_bytes);
    let scaled = |name: &str, slope: f32, inter: f32| {
        let mut f = nifti1(&[2, 2, 1], 4, 16, b"n+1\0", 352.0);
        set_f32(&mut f, 112, slope);
        set_f32(&mut f, 116, inter);
        f.extend_from_slice(&[0; 4]);
        f.extend_from_slice(&data);
        let p = d.join(name);
        fs::write(&p, f).unwrap();
        p
    };
    // Integer factors keep integers: CT with intercept −1024 is i16.
    let p = scaled("ct.nii", 1.0, -1024.0);
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::I16, vec![-1024.0, -24.0, 976.0, 1976.0])
    );
    // A fractional slope gives f32, computed in f64 and rounded.
    let p = scaled("frac.nii", 0.25, 0.5);
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::F32, vec![0.5, 250.5, 500.5, 750.5])
    );
    // The factors are applied as the file holds them (f32 values, exactly), as nibabel does,
    // not as their shortest decimal text: nibabel's functional.nii differs in 56 voxels else.
    let p = scaled("fine.nii", 0.075407, 3100.76);
    let want: Vec<f64> = [0i16, 1000, 2000, 3000]
        .iter()
        .map(|&x| (x as f64 * 0.075407f32 as f64 + 3100.76f32 as f64) as f32 as f64)
        .collect();
    assert_eq!(voxels(open(&p).unwrap()), (VoxelType::F32, want));
    // A slope whose values overflow f32 is refused, not stored as infinity.
    let p = scaled("inf.nii", 1e38, 0.5);
    let e = read_err(&p);
    assert!(
        e.contains("inf.nii") && e.contains("does not fit f32"),
        "{e}"
    );
}

#[test]
fn nifti2_pairs_and_analyze() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = le(&[1u16, 2, 3, 4, 5, 6], u16::to_le_bytes);
    // NIfTI-2: 540-byte header, 64-bit fields.
    let mut h = vec![0u8; 544];
    h[0..4].copy_from_slice(&540i32.to_le_bytes());
    h[4..12].copy_from_slice(b"n+2\0\r\n\x1a\n");
    h[12..14].copy_from_slice(&512i16.to_le_bytes());
    h[14..16].copy_from_slice(&16i16.to_le_bytes());
    for (i, v) in [3i64, 3, 2, 1].iter().enumerate() {
        h[16 + 8 * i..24 + 8 * i].copy_from_slice(&v.to_le_bytes());
    }
    for i in 0..8 {
        h[104 + 8 * i..112 + 8 * i]
            .copy_from_slice(&[1.0f64, 0.5, 0.75, 2.0, 1.0, 1.0, 1.0, 1.0][i].to_le_bytes());
    }
    h[168..176].copy_from_slice(&544i64.to_le_bytes());
    h.extend_from_slice(&data);
    let p = d.join("two.nii");
    fs::write(&p, &h).unwrap();
    let s = open(&p).unwrap();
    assert_eq!(s.meta().dims, [3, 2, 1]);
    assert_eq!(s.meta().spacing, [0.5, 0.75, 2.0]);
    assert_eq!(
        voxels(s),
        (VoxelType::U16, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    );
    // A NIfTI-1 pair, opened by its header or its image, gzipped image too.
    fs::write(
        d.join("pair.hdr"),
        nifti1(&[3, 2, 1], 512, 16, b"ni1\0", 0.0),
    )
    .unwrap();
    fs::write(d.join("pair.img"), &data).unwrap();
    for name in ["pair.hdr", "pair.img"] {
        assert_eq!(
            InputFormat::from_path(&d.join(name)),
            InputFormat::Nifti,
            "{name}"
        );
        assert_eq!(
            voxels(open(&d.join(name)).unwrap()).1,
            vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
    }
    fs::write(d.join("gz.hdr"), nifti1(&[3, 2, 1], 512, 16, b"ni1\0", 0.0)).unwrap();
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(&data).unwrap();
    fs::write(d.join("gz.img.gz"), e.finish().unwrap()).unwrap();
    assert_eq!(voxels(open(&d.join("gz.hdr")).unwrap()).1.len(), 6);
    // Analyze 7.5 (no magic) with SPM's scale factor in funused1.
    let mut a = nifti1(&[3, 2, 1], 4, 16, b"\0\0\0\0", 0.0);
    set_f32(&mut a, 112, 2.0);
    fs::write(d.join("spm.hdr"), a).unwrap();
    fs::write(
        d.join("spm.img"),
        le(&[1i16, 2, 3, 4, 5, 6], i16::to_le_bytes),
    )
    .unwrap();
    assert_eq!(
        voxels(open(&d.join("spm.hdr")).unwrap()),
        (VoxelType::I16, vec![2.0, 4.0, 6.0, 8.0, 10.0, 12.0])
    );
    // An image without its header stays raw (and needs --dims).
    fs::write(d.join("lone.img"), &data).unwrap();
    assert_eq!(
        InputFormat::from_path(&d.join("lone.img")),
        InputFormat::Raw
    );
    // A missing image file is named.
    fs::write(
        d.join("nodata.hdr"),
        nifti1(&[3, 2, 1], 512, 16, b"ni1\0", 0.0),
    )
    .unwrap();
    let e = open(&d.join("nodata.hdr")).err().unwrap();
    assert!(e.contains("nodata.img"), "{e}");
}

#[test]
fn four_d_files_pick_a_time_point() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let data = le(&[1u8, 2, 3, 4, 10, 20, 30, 40, 7, 7, 7, 7], |x| [x]);
    let p = nii(d, "t.nii", &[2, 2, 1, 3], (2, 8), &data);
    assert_eq!(
        open_with(&p, None, Rounding::Refuse).unwrap().1,
        vec![1.0, 2.0, 3.0, 4.0]
    );
    assert_eq!(
        open_with(&p, Some(1), Rounding::Refuse).unwrap().1,
        vec![10.0, 20.0, 30.0, 40.0]
    );
    assert_eq!(
        open_with(&p, Some(2), Rounding::Refuse).unwrap().1,
        vec![7.0; 4]
    );
    let e = open_with(&p, Some(3), Rounding::Refuse).unwrap_err();
    assert!(e.contains("--time 3") && e.contains("3 time points"), "{e}");
    // The same gzipped: the later volumes are read to the end of the stream.
    let mut f = fs::read(&p).unwrap();
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(&f).unwrap();
    f = e.finish().unwrap();
    let g = d.join("t.nii.gz");
    fs::write(&g, f).unwrap();
    assert_eq!(
        open_with(&g, Some(1), Rounding::Refuse).unwrap().1,
        vec![10.0, 20.0, 30.0, 40.0]
    );
    // NRRD and MetaImage: time is the last axis.
    let n = d.join("t.nrrd");
    let head = "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 2 2 1 3\nkinds: domain domain domain time\nencoding: raw\n\n";
    fs::write(&n, [head.as_bytes(), &data].concat()).unwrap();
    assert_eq!(
        open_with(&n, Some(2), Rounding::Refuse).unwrap().1,
        vec![7.0; 4]
    );
    let m = d.join("t.mha");
    let head = "NDims = 4\nDimSize = 2 2 1 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    fs::write(&m, [head.as_bytes(), &data].concat()).unwrap();
    assert_eq!(
        open_with(&m, Some(1), Rounding::Refuse).unwrap().1,
        vec![10.0, 20.0, 30.0, 40.0]
    );
}

#[test]
fn nrrd_encodings_and_types() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let head = |ty: &str, enc: &str| {
        format!(
            "NRRD0004\ntype: {ty}\ndimension: 3\nsizes: 2 2 1\nendian: little\nencoding: {enc}\n\n"
        )
    };
    let p = d.join("a.nrrd");
    fs::write(&p, head("double", "ascii") + "0.5 -1\n2 3e2\n").unwrap();
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::F32, vec![0.5, -1.0, 2.0, 300.0])
    );
    fs::write(&p, head("int", "ascii") + "1 2 3\n").unwrap();
    let e = read_err(&p);
    assert!(
        e.contains("a.nrrd") && e.contains("ends after 3 values"),
        "{e}"
    );
    fs::write(&p, head("short", "ascii") + "1 2 3 1.5\n").unwrap();
    let e = read_err(&p);
    assert!(e.contains("ascii value 3 (1.5) is not a i16"), "{e}");
    // bzip2, and int8 → i16.
    let raw = [0x80u8, 0xff, 0, 0x7f];
    let mut enc = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::default());
    enc.write_all(&raw).unwrap();
    fs::write(
        &p,
        [head("int8", "bzip2").into_bytes(), enc.finish().unwrap()].concat(),
    )
    .unwrap();
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::I16, vec![-128.0, -1.0, 0.0, 127.0])
    );
    // int32 raw.
    fs::write(
        &p,
        [
            head("int32", "raw").into_bytes(),
            le(&[1i32, -2, 3, 70000], i32::to_le_bytes),
        ]
        .concat(),
    )
    .unwrap();
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::F32, vec![1.0, -2.0, 3.0, 70000.0])
    );
}

#[test]
fn metaimage_types_and_rotation_note() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let p = d.join("m.mha");
    let head = |ty: &str, extra: &str| {
        format!("NDims = 3\nDimSize = 2 2 1\nElementType = {ty}\n{extra}ElementDataFile = LOCAL\n")
    };
    fs::write(
        &p,
        [head("MET_CHAR", "").into_bytes(), vec![0x80, 0xff, 0, 0x7f]].concat(),
    )
    .unwrap();
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::I16, vec![-128.0, -1.0, 0.0, 127.0])
    );
    fs::write(
        &p,
        [
            head("MET_INT", "").into_bytes(),
            le(&[1i32, 2, 3, 4], i32::to_le_bytes),
        ]
        .concat(),
    )
    .unwrap();
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::I16, vec![1.0, 2.0, 3.0, 4.0])
    );
    fs::write(
        &p,
        [
            head("MET_DOUBLE", "").into_bytes(),
            le(&[0.25f64, 2.0, 3.0, 4.0], f64::to_le_bytes),
        ]
        .concat(),
    )
    .unwrap();
    assert_eq!(
        voxels(open(&p).unwrap()),
        (VoxelType::F32, vec![0.25, 2.0, 3.0, 4.0])
    );
    // A rotated TransformMatrix converts in the index frame, with a note; a flip needs none.
    let rot = "TransformMatrix = 0.8 0.6 0 -0.6 0.8 0 0 0 1\n";
    fs::write(
        &p,
        [head("MET_UCHAR", rot).into_bytes(), vec![1, 2, 3, 4]].concat(),
    )
    .unwrap();
    let s = open(&p).unwrap();
    assert!(
        s.notes()
            .iter()
            .any(|n| n.contains("`TransformMatrix` is rotated")),
        "{:?}",
        s.notes()
    );
    assert_eq!(voxels(s).1, vec![1.0, 2.0, 3.0, 4.0]);
    let flip = "TransformMatrix = -1 0 0 0 1 0 0 0 -1\n";
    fs::write(
        &p,
        [head("MET_UCHAR", flip).into_bytes(), vec![1, 2, 3, 4]].concat(),
    )
    .unwrap();
    assert!(open(&p).unwrap().notes().is_empty());
}

#[test]
fn a_rotated_nifti_sform_is_noted() {
    let dir = tempfile::tempdir().unwrap();
    let mut f = nifti1(&[2, 2, 1], 2, 8, b"n+1\0", 352.0);
    f[254..256].copy_from_slice(&1i16.to_le_bytes()); // sform_code
    let rows = [
        [0.8f32, -0.6, 0.0, 1.0],
        [0.6, 0.8, 0.0, 2.0],
        [0.0, 0.0, 1.0, 3.0],
    ];
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            set_f32(&mut f, 280 + 16 * r + 4 * c, *v);
        }
    }
    f.extend_from_slice(&[0; 4]);
    f.extend_from_slice(&[1, 2, 3, 4]);
    let p = dir.path().join("rot.nii");
    fs::write(&p, f).unwrap();
    let s = open(&p).unwrap();
    assert!(
        s.notes().iter().any(|n| n.contains("the sform is rotated")),
        "{:?}",
        s.notes()
    );
}

#[test]
fn a_slice_too_large_to_allocate_is_an_error_not_an_abort() {
    // A few bytes of gzip claiming a 10^6 × 10^6 slice of doubles (8 TB): the survey's slice
    // buffer cannot be allocated, and that is one line, not "memory allocation failed".
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bomb.nrrd");
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(b"abc").unwrap();
    let head = "NRRD0004\ntype: double\ndimension: 3\nsizes: 1000000 1000000 1\nendian: little\nencoding: gzip\n\n";
    fs::write(&p, [head.as_bytes(), &e.finish().unwrap()].concat()).unwrap();
    let e = open(&p).err().unwrap();
    assert!(
        e.contains("bomb.nrrd") && e.contains("cannot allocate"),
        "{e}"
    );
}

#[test]
fn two_d_images_are_one_slice() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let n = d.join("flat.nrrd");
    let head =
        "NRRD0004\ntype: uchar\ndimension: 2\nsizes: 3 2\nspacings: 0.5 0.25\nencoding: raw\n\n";
    fs::write(&n, [head.as_bytes(), &[1, 2, 3, 4, 5, 6]].concat()).unwrap();
    let s = open(&n).unwrap();
    assert_eq!(
        (s.meta().dims, s.meta().spacing),
        ([3, 2, 1], [0.5, 0.25, 1.0])
    );
    assert_eq!(voxels(s).1, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    let m = d.join("flat.mha");
    let head = "NDims = 2\nDimSize = 3 2\nElementSpacing = 0.5 0.25\nTransformMatrix = 0.8 0.6 -0.6 0.8\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n";
    fs::write(&m, [head.as_bytes(), &[1, 2, 3, 4, 5, 6]].concat()).unwrap();
    let s = open(&m).unwrap();
    assert_eq!(
        (s.meta().dims, s.meta().spacing),
        ([3, 2, 1], [0.5, 0.25, 1.0])
    );
    assert!(
        s.notes().iter().any(|n| n.contains("rotated")),
        "{:?}",
        s.notes()
    );
    assert_eq!(voxels(s).1, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
}
