//! DICOM input: series written here with dicom-object (files named in shuffled order, mixed
//! transfer syntaxes, RLE), sorted by position along the slice normal, rescaled into the
//! documented output type, several series told apart, non-DICOM files counted, and every
//! malformed case refused with a one-line error naming the file. The voxels read must equal
//! the voxels written, and the store from DICOM must equal the store from the same voxels raw.

use std::path::{Path, PathBuf};

use brickcast_formats::dicom::{dicom_modality, open_dicom};
use brickcast_formats::{detect, open_noted, InputError, InputKind, InputOptions, VolumeSource};
use brickcast_store::{VoxelType, WriteOptions};
use brickcast_testkit::one_line_error;
use brickcast_testkit::{store_bytes, RawVolume, Rng};
use dicom_core::value::PixelFragmentSequence;
use dicom_core::{DataElement, PrimitiveValue, Tag, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};

/// One file of a test series.
#[derive(Clone)]
struct Dcm {
    series: String,
    desc: String,
    rows: u16,
    cols: u16,
    bits: u16,
    stored: u16,
    signed: bool,
    pos: [f64; 3],
    iop: [f64; 6],
    ps: [f64; 2],
    slope: Option<String>,
    intercept: Option<String>,
    ts: &'static str,
    /// Stored values, x fastest (as raw bit patterns of `bits` bits).
    pixels: Vec<u16>,
    omit: Vec<Tag>,
    instance: u32,
}

fn ds(v: &[f64]) -> PrimitiveValue {
    PrimitiveValue::from(
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join("\\"),
    )
}

/// RLE Lossless (PS3.5 Annex G) of one frame: one segment per byte of the sample, most
/// significant first, each as literal runs of up to 128 bytes.
fn rle(d: &Dcm) -> Vec<u8> {
    let nseg = (d.bits / 8) as usize;
    let mut segs: Vec<Vec<u8>> = Vec::new();
    for s in 0..nseg {
        let shift = 8 * (nseg - 1 - s);
        let bytes: Vec<u8> = d.pixels.iter().map(|&v| (v >> shift) as u8).collect();
        let mut out = Vec::new();
        for run in bytes.chunks(128) {
            out.push((run.len() - 1) as u8);
            out.extend_from_slice(run);
        }
        if out.len() % 2 == 1 {
            out.push(0x80); // a no-op control byte pads to even length
        }
        segs.push(out);
    }
    let mut head = vec![0u8; 64];
    head[..4].copy_from_slice(&(nseg as u32).to_le_bytes());
    let mut off = 64u32;
    for (i, s) in segs.iter().enumerate() {
        head[4 + 4 * i..8 + 4 * i].copy_from_slice(&off.to_le_bytes());
        off += s.len() as u32;
    }
    let mut frame = head;
    for s in segs {
        frame.extend(s);
    }
    frame
}

fn write_dcm(path: &Path, d: &Dcm) {
    let mut o = InMemDicomObject::new_empty();
    let sop = format!("{}.{}", d.series, d.instance);
    let mut put = |tag: Tag, vr: VR, v: PrimitiveValue| {
        if !d.omit.contains(&tag) {
            o.put(DataElement::new(tag, vr, v));
        }
    };
    put(
        tags::SOP_CLASS_UID,
        VR::UI,
        PrimitiveValue::from(uids::CT_IMAGE_STORAGE),
    );
    put(
        tags::SOP_INSTANCE_UID,
        VR::UI,
        PrimitiveValue::from(sop.as_str()),
    );
    put(tags::MODALITY, VR::CS, PrimitiveValue::from("CT"));
    put(
        tags::SERIES_DESCRIPTION,
        VR::LO,
        PrimitiveValue::from(d.desc.as_str()),
    );
    put(
        tags::SERIES_INSTANCE_UID,
        VR::UI,
        PrimitiveValue::from(d.series.as_str()),
    );
    put(
        tags::INSTANCE_NUMBER,
        VR::IS,
        PrimitiveValue::from(format!("{}", d.instance)),
    );
    put(tags::IMAGE_POSITION_PATIENT, VR::DS, ds(&d.pos));
    put(tags::IMAGE_ORIENTATION_PATIENT, VR::DS, ds(&d.iop));
    put(tags::SLICE_THICKNESS, VR::DS, ds(&[99.0]));
    put(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16));
    put(
        tags::PHOTOMETRIC_INTERPRETATION,
        VR::CS,
        PrimitiveValue::from("MONOCHROME2"),
    );
    put(tags::ROWS, VR::US, PrimitiveValue::from(d.rows));
    put(tags::COLUMNS, VR::US, PrimitiveValue::from(d.cols));
    put(tags::PIXEL_SPACING, VR::DS, ds(&d.ps));
    put(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(d.bits));
    put(tags::BITS_STORED, VR::US, PrimitiveValue::from(d.stored));
    put(tags::HIGH_BIT, VR::US, PrimitiveValue::from(d.stored - 1));
    put(
        tags::PIXEL_REPRESENTATION,
        VR::US,
        PrimitiveValue::from(d.signed as u16),
    );
    if let Some(s) = &d.slope {
        put(
            tags::RESCALE_SLOPE,
            VR::DS,
            PrimitiveValue::from(s.as_str()),
        );
    }
    if let Some(s) = &d.intercept {
        put(
            tags::RESCALE_INTERCEPT,
            VR::DS,
            PrimitiveValue::from(s.as_str()),
        );
    }
    if !d.omit.contains(&tags::PIXEL_DATA) {
        if d.ts == uids::RLE_LOSSLESS {
            let seq = PixelFragmentSequence::new(Vec::<u32>::new(), vec![rle(d)]);
            o.put(DataElement::new(tags::PIXEL_DATA, VR::OB, seq));
        } else if d.bits == 8 {
            let b: Vec<u8> = d.pixels.iter().map(|&v| v as u8).collect();
            o.put(DataElement::new(
                tags::PIXEL_DATA,
                VR::OB,
                PrimitiveValue::U8(b.into()),
            ));
        } else {
            o.put(DataElement::new(
                tags::PIXEL_DATA,
                VR::OW,
                PrimitiveValue::U16(d.pixels.clone().into()),
            ));
        }
    }
    let f = o
        .with_meta(FileMetaTableBuilder::new().transfer_syntax(d.ts))
        .unwrap();
    f.write_to_file(path).unwrap();
}

/// Explicit VR Big Endian: retired from the standard (so deprecated in the dictionary), still
/// found in old archives, and read.
const EXPLICIT_VR_BIG_ENDIAN: &str = "1.2.840.10008.1.2.2";

const AXIAL: [f64; 6] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];

/// A CT-like series of `vol` (i16 Hounsfield units): stored as 12-bit unsigned with
/// intercept −1024, slices at z = 10 + 2.5·k, written under shuffled names (`f_<random>.dcm`)
/// in turn in each uncompressed transfer syntax (explicit and implicit VR little endian,
/// deflated, explicit VR big endian).
fn ct_series(vol: &RawVolume, series: &str) -> Vec<Dcm> {
    let [nx, ny, nz] = vol.meta.dims;
    let n = (nx * ny) as usize;
    (0..nz as usize)
        .map(|k| Dcm {
            series: series.into(),
            desc: "CT head".into(),
            rows: ny as u16,
            cols: nx as u16,
            bits: 16,
            stored: 12,
            signed: false,
            pos: [-50.0, -60.0, 10.0 + 2.5 * k as f64],
            iop: AXIAL,
            ps: [0.7, 0.6],
            slope: Some("1".into()),
            intercept: Some("-1024".into()),
            ts: [
                uids::EXPLICIT_VR_LITTLE_ENDIAN,
                uids::IMPLICIT_VR_LITTLE_ENDIAN,
                uids::DEFLATED_EXPLICIT_VR_LITTLE_ENDIAN,
                EXPLICIT_VR_BIG_ENDIAN,
            ][k % 4],
            pixels: (0..n)
                .map(|i| (vol.value(k * n + i) + 1024.0) as u16)
                .collect(),
            omit: vec![],
            instance: k as u32 + 1,
        })
        .collect()
}

fn hu_volume(dims: [u64; 3], seed: u64) -> RawVolume {
    let mut r = Rng::new(seed);
    RawVolume::from_fn(dims, |[x, y, z]| {
        if (x + y + z) % 5 == 0 {
            -1024
        } else {
            (r.below(3000) as i16) - 1000
        }
    })
}

/// Writes the files under names in an order unrelated to their position; returns the paths.
fn write_shuffled(dir: &Path, files: &[Dcm], seed: u64) -> Vec<PathBuf> {
    let mut r = Rng::new(seed);
    files
        .iter()
        .map(|d| {
            let p = dir.join(format!("f_{:016x}.dcm", r.next_u64()));
            write_dcm(&p, d);
            p
        })
        .collect()
}

fn read_all(src: &mut dyn VolumeSource) -> Vec<u8> {
    let n = src.meta().slice_bytes();
    let mut out = vec![0u8; n * src.meta().dims[2] as usize];
    for s in out.chunks_exact_mut(n) {
        src.read_slice(s).expect("slice reads");
    }
    out
}

fn same_store_as_raw(src: &mut dyn VolumeSource, vol: &RawVolume) {
    let o = || WriteOptions {
        brick: 16,
        halo: 1,
        ..WriteOptions::default()
    };
    let a = store_bytes(Path::new("input"), src, o());
    let b = store_bytes(Path::new("input"), &mut vol.source(), o());
    assert!(
        a == b,
        "store from DICOM differs from the store from raw voxels"
    );
}

fn open_default(p: &Path) -> Result<brickcast_formats::dicom::DicomSource, InputError> {
    open_dicom(p, &InputOptions::default())
}

#[test]
fn shuffled_ct_series_becomes_i16_hounsfield_in_position_order() {
    let dir = tempfile::tempdir().unwrap();
    let vol = hu_volume([19, 14, 7], 1);
    write_shuffled(dir.path(), &ct_series(&vol, "1.2.826.0.1.7"), 3);
    assert_eq!(detect(dir.path()), Some(InputKind::Dicom));
    let mut src = open_default(dir.path()).unwrap();
    let m = src.meta().clone();
    assert_eq!(m.dims, [19, 14, 7]);
    assert_eq!(m.voxel_type, VoxelType::I16);
    // PixelSpacing is (row spacing, column spacing) = (y, x); z from the positions (the
    // files' SliceThickness of 99 is not used).
    assert_eq!(m.spacing, [0.6, 0.7, 2.5]);
    assert_eq!(m.origin, [-50.0, -60.0, 10.0]);
    assert!(src.notes().is_empty(), "{:?}", src.notes());
    assert!(read_all(&mut src) == vol.bytes, "voxels differ");
    let want = vol
        .clone()
        .with_spacing([0.6, 0.7, 2.5])
        .with_origin([-50.0, -60.0, 10.0]);
    let (mut src, notes) = open_noted(dir.path(), &InputOptions::default()).unwrap();
    assert!(notes.is_empty());
    same_store_as_raw(&mut *src, &want);
}

#[test]
fn the_series_modality_is_read_for_the_automatic_range() {
    // Modality (0008,0060) is a hint of the automatic range (docs/rendering.md § The default
    // range): the series', from one file's header, for the directory and for a file of it.
    let dir = tempfile::tempdir().unwrap();
    let vol = hu_volume([9, 8, 4], 2);
    let files = write_shuffled(dir.path(), &ct_series(&vol, "1.2.826.0.1.9"), 5);
    std::fs::write(dir.path().join("README.txt"), "not DICOM").unwrap();
    let src = open_default(dir.path()).unwrap();
    assert_eq!(src.modality(), Some("CT"));
    let opts = InputOptions::default();
    assert_eq!(dicom_modality(dir.path(), &opts).as_deref(), Some("CT"));
    assert_eq!(dicom_modality(&files[2], &opts).as_deref(), Some("CT"));
    // Without the element: no modality, and the series still opens.
    let bare = tempfile::tempdir().unwrap();
    let series: Vec<Dcm> = ct_series(&vol, "1.2.826.0.1.10")
        .into_iter()
        .map(|d| Dcm {
            omit: vec![tags::MODALITY],
            ..d
        })
        .collect();
    write_shuffled(bare.path(), &series, 6);
    assert_eq!(open_default(bare.path()).unwrap().modality(), None);
    assert_eq!(dicom_modality(bare.path(), &opts), None);
    assert_eq!(dicom_modality(&dir.path().join("README.txt"), &opts), None);
}

#[test]
fn slices_sort_along_the_normal_not_along_z() {
    // Row direction +y, column direction +x: the normal (row × column) is −z, so the slice
    // with the largest z comes first.
    let dir = tempfile::tempdir().unwrap();
    let vol = hu_volume([8, 6, 5], 2);
    let mut files = ct_series(&vol, "1.2.3");
    let nz = files.len();
    for (k, f) in files.iter_mut().enumerate() {
        f.iop = [0.0, 1.0, 0.0, 1.0, 0.0, 0.0];
        f.pos = [0.0, 0.0, 100.0 - 1.25 * k as f64];
    }
    // File k is at z = 100 − 1.25k, i.e. at 1.25k − 100 along the normal: it stays slice k.
    write_shuffled(dir.path(), &files, 9);
    let mut src = open_default(dir.path()).unwrap();
    assert_eq!(src.meta().spacing[2], 1.25);
    assert_eq!(src.meta().origin, [0.0, 0.0, 100.0]);
    assert!(read_all(&mut src) == vol.bytes);
    // Flipping the normal (row +x, column +y, normal +z) reverses the order.
    let dir2 = tempfile::tempdir().unwrap();
    for f in files.iter_mut() {
        f.iop = AXIAL;
    }
    write_shuffled(dir2.path(), &files, 10);
    let mut src = open_default(dir2.path()).unwrap();
    assert_eq!(
        src.meta().origin,
        [0.0, 0.0, 100.0 - 1.25 * (nz - 1) as f64]
    );
    let got = read_all(&mut src);
    let n = src.meta().slice_bytes();
    for k in 0..nz {
        assert!(
            got[k * n..(k + 1) * n] == vol.bytes[(nz - 1 - k) * n..(nz - k) * n],
            "slice {k}"
        );
    }
}

#[test]
fn rescale_chooses_i16_u16_or_f32() {
    let dims = [6u64, 5, 4];
    let n = 30usize;
    let base = |vals: &dyn Fn(usize) -> u16| -> Vec<Dcm> {
        let vol = hu_volume(dims, 4);
        ct_series(&vol, "1.9")
            .into_iter()
            .enumerate()
            .map(|(k, mut d)| {
                d.pixels = (0..n).map(|i| vals(k * n + i)).collect();
                d
            })
            .collect()
    };
    // Non-integer slope: f32, slope·v + intercept.
    let dir = tempfile::tempdir().unwrap();
    let mut f = base(&|i| (i * 37 % 4096) as u16);
    for d in f.iter_mut() {
        d.slope = Some("0.5".into());
        d.intercept = Some("-10.25".into());
    }
    write_shuffled(dir.path(), &f, 1);
    let mut src = open_default(dir.path()).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::F32);
    let want = RawVolume::from_fn(dims, {
        let mut i = 0;
        move |_| {
            let v = (i * 37 % 4096) as f64 * 0.5 - 10.25;
            i += 1;
            v as f32
        }
    });
    assert!(read_all(&mut src) == want.bytes);

    // 16-bit unsigned, no rescale, values past i16: u16.
    let dir = tempfile::tempdir().unwrap();
    let mut f = base(&|i| (i * 2011 % 65536) as u16);
    for d in f.iter_mut() {
        d.stored = 16;
        d.slope = None;
        d.intercept = None;
    }
    write_shuffled(dir.path(), &f, 2);
    let mut src = open_default(dir.path()).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::U16);
    let want = RawVolume::from_fn(dims, {
        let mut i = 0;
        move |_| {
            i += 1;
            ((i - 1) * 2011 % 65536) as u16
        }
    });
    assert!(read_all(&mut src) == want.bytes);

    // 16-bit signed with intercept −1024: BitsStored allows values past i16, the pixels do
    // not (a pass over them decides): i16.
    let dir = tempfile::tempdir().unwrap();
    let vals = |i: usize| ((i * 131 % 5000) as i16 - 1000) as u16;
    let mut f = base(&vals);
    for d in f.iter_mut() {
        d.stored = 16;
        d.signed = true;
    }
    write_shuffled(dir.path(), &f, 3);
    let mut src = open_default(dir.path()).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::I16);
    let want = RawVolume::from_fn(dims, {
        let mut i = 0;
        move |_| {
            i += 1;
            vals(i - 1) as i16 - 1024
        }
    });
    assert!(read_all(&mut src) == want.bytes);
    // ... and when one value does lie past i16 after rescaling: f32.
    let dir = tempfile::tempdir().unwrap();
    f[2].pixels[3] = (-32000i16) as u16;
    write_shuffled(dir.path(), &f, 4);
    assert_eq!(
        open_default(dir.path()).unwrap().meta().voxel_type,
        VoxelType::F32
    );

    // 8-bit data, no rescale: i16.
    let dir = tempfile::tempdir().unwrap();
    let mut f = base(&|i| (i % 256) as u16);
    for d in f.iter_mut() {
        d.bits = 8;
        d.stored = 8;
        d.slope = None;
        d.intercept = None;
    }
    write_shuffled(dir.path(), &f, 5);
    let mut src = open_default(dir.path()).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::I16);
    let want = RawVolume::from_fn(dims, {
        let mut i = 0;
        move |_| {
            i += 1;
            ((i - 1) % 256) as i16
        }
    });
    assert!(read_all(&mut src) == want.bytes);
}

#[test]
fn rle_compressed_series_reads_like_uncompressed() {
    let dir = tempfile::tempdir().unwrap();
    let vol = hu_volume([23, 9, 4], 6);
    let mut files = ct_series(&vol, "1.5.5");
    for d in files.iter_mut() {
        d.ts = uids::RLE_LOSSLESS;
    }
    write_shuffled(dir.path(), &files, 6);
    let mut src = open_default(dir.path()).unwrap();
    assert!(read_all(&mut src) == vol.bytes);
}

#[test]
fn several_series_are_listed_unless_one_is_picked() {
    let dir = tempfile::tempdir().unwrap();
    let a = hu_volume([8, 8, 3], 7);
    let b = hu_volume([8, 8, 4], 8);
    write_shuffled(dir.path(), &ct_series(&a, "1.2.840.1"), 1);
    let mut sb = ct_series(&b, "1.2.840.2");
    for d in sb.iter_mut() {
        d.desc = "scout".into();
    }
    write_shuffled(dir.path(), &sb, 2);
    std::fs::write(dir.path().join("README.txt"), "not dicom").unwrap();
    std::fs::write(dir.path().join(".DS_Store"), [0u8; 300]).unwrap();
    let m = one_line_error(
        open_default(dir.path()),
        dir.path(),
        "holds 2 series; pick one with --series UID",
    );
    assert!(
        m.contains("1.2.840.1 (\"CT head\", 3 files)")
            && m.contains("1.2.840.2 (\"scout\", 4 files)"),
        "{m}"
    );
    let o = InputOptions {
        series: Some("1.2.840.2".into()),
        ..InputOptions::default()
    };
    let (mut src, notes) = open_noted(dir.path(), &o).unwrap();
    assert_eq!(src.meta().dims, [8, 8, 4]);
    assert!(read_all(&mut *src) == b.bytes);
    assert!(
        notes
            .iter()
            .any(|n| n.contains("ignored 2 non-DICOM files")),
        "{notes:?}"
    );
    assert!(
        notes.iter().any(|n| n.contains("ignored 1 other series")),
        "{notes:?}"
    );
    let o = InputOptions {
        series: Some("9.9".into()),
        ..InputOptions::default()
    };
    one_line_error(
        open_dicom(dir.path(), &o),
        dir.path(),
        "holds no series 9.9; it holds 1.2.840.1",
    );
    // A broken file of a third series: refused unless another series is picked, whose files
    // alone are checked.
    let mut bad = ct_series(&hu_volume([8, 8, 1], 9), "1.2.840.3").remove(0);
    bad.omit.push(tags::COLUMNS);
    let bad_path = dir.path().join("bad.dcm");
    write_dcm(&bad_path, &bad);
    one_line_error(open_default(dir.path()), &bad_path, "missing Columns");
    let o = InputOptions {
        series: Some("1.2.840.2".into()),
        ..InputOptions::default()
    };
    let (_, notes) = open_noted(dir.path(), &o).unwrap();
    assert!(
        notes.iter().any(|n| n.contains("ignored 2 other series")),
        "{notes:?}"
    );
}

#[test]
fn a_file_of_the_series_opens_its_series() {
    let dir = tempfile::tempdir().unwrap();
    let a = hu_volume([8, 8, 3], 7);
    let b = hu_volume([8, 8, 4], 8);
    write_shuffled(dir.path(), &ct_series(&a, "1.2.840.1"), 1);
    let pb = write_shuffled(dir.path(), &ct_series(&b, "1.2.840.2"), 2);
    assert_eq!(detect(&pb[0]), Some(InputKind::Dicom));
    let mut src = open_default(&pb[2]).unwrap();
    assert!(read_all(&mut src) == b.bytes);
}

#[test]
fn uneven_and_duplicate_positions_are_refused_with_the_gap() {
    let vol = hu_volume([6, 6, 6], 9);
    let dir = tempfile::tempdir().unwrap();
    let mut f = ct_series(&vol, "1.1");
    for (k, d) in f.iter_mut().enumerate().skip(4) {
        d.pos[2] = 10.0 + 2.5 * k as f64 + 0.5;
    }
    let paths = write_shuffled(dir.path(), &f, 1);
    let m = one_line_error(
        open_default(dir.path()),
        &paths[4],
        "uneven slice spacing: gap of 3 mm from",
    );
    assert!(m.contains(&paths[3].display().to_string()), "{m}");
    // Within the tolerance (1%): accepted, spacing the mean gap.
    let dir = tempfile::tempdir().unwrap();
    let mut f = ct_series(&vol, "1.1");
    f[3].pos[2] += 0.004;
    write_shuffled(dir.path(), &f, 1);
    assert!((open_default(dir.path()).unwrap().meta().spacing[2] - 2.5).abs() < 1e-9);
    // Two slices at one position.
    let dir = tempfile::tempdir().unwrap();
    let mut f = ct_series(&vol, "1.1");
    f[2].pos = f[1].pos;
    write_shuffled(dir.path(), &f, 1);
    one_line_error(
        open_default(dir.path()),
        dir.path(),
        "at the same position as",
    );
    // Slices shifted in their plane (a tilted gantry).
    let dir = tempfile::tempdir().unwrap();
    let mut f = ct_series(&vol, "1.1");
    f[5].pos[1] += 1.0;
    let paths = write_shuffled(dir.path(), &f, 1);
    one_line_error(open_default(dir.path()), &paths[5], "do not stack");
}

#[test]
fn malformed_files_are_refused_naming_the_file() {
    let vol = hu_volume([6, 5, 4], 10);
    type Edit = Box<dyn Fn(&mut Dcm)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "no position",
            Box::new(|d| d.omit.push(tags::IMAGE_POSITION_PATIENT)),
            "missing ImagePositionPatient (0020,0032)",
        ),
        (
            "no orientation",
            Box::new(|d| d.omit.push(tags::IMAGE_ORIENTATION_PATIENT)),
            "missing ImageOrientationPatient (0020,0037)",
        ),
        (
            "no spacing",
            Box::new(|d| d.omit.push(tags::PIXEL_SPACING)),
            "missing PixelSpacing (0028,0030)",
        ),
        (
            "no rows",
            Box::new(|d| d.omit.push(tags::COLUMNS)),
            "missing Columns (0028,0011)",
        ),
        (
            "other size",
            Box::new(|d| {
                d.cols = 5;
                d.pixels.truncate(25);
            }),
            "5x5 pixels of 16 bits (unsigned, 12 stored), but",
        ),
        (
            "not parallel",
            Box::new(|d| d.iop = [1.0, 0.0, 0.0, 0.0, 0.8, 0.6]),
            "not parallel",
        ),
        (
            "jpeg-ls",
            Box::new(|d| d.ts = uids::JPEGLS_LOSSLESS),
            "JPEG-LS Lossless Image Compression (1.2.840.10008.1.2.4.80): brickcast has no \
             JPEG-LS decoder",
        ),
        (
            "12-bit jpeg",
            Box::new(|d| d.ts = uids::JPEG_EXTENDED12_BIT),
            "12-bit JPEG",
        ),
        ("12 bits", Box::new(|d| d.bits = 12), "BitsAllocated 12"),
        (
            "zero slope",
            Box::new(|d| d.slope = Some("0".into())),
            "RescaleSlope is 0",
        ),
        (
            "bad slope",
            Box::new(|d| d.slope = Some("abc".into())),
            "RescaleSlope",
        ),
    ];
    for (name, edit, want) in cases {
        let dir = tempfile::tempdir().unwrap();
        let mut f = ct_series(&vol, "1.4");
        edit(&mut f[2]);
        let paths = write_shuffled(dir.path(), &f, 1);
        let r = open_default(dir.path());
        let m = match r {
            Ok(_) => panic!("{name}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(!m.contains('\n'), "{name}: {m}");
        assert!(m.contains(want), "{name}: `{want}` missing from {m}");
        // The message names the edited file (or, for a geometry mismatch, names it beside
        // the first file).
        assert!(
            m.contains(&paths[2].display().to_string()),
            "{name}: does not name the file: {m}"
        );
    }
}

#[test]
fn truncated_pixel_data_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let vol = hu_volume([16, 16, 3], 11);
    let paths = write_shuffled(dir.path(), &ct_series(&vol, "1.6"), 1);
    let bytes = std::fs::read(&paths[1]).unwrap();
    std::fs::write(&paths[1], &bytes[..bytes.len() - 100]).unwrap();
    let r = open_default(dir.path()).and_then(|mut s| {
        let mut buf = vec![0; s.meta().slice_bytes()];
        for _ in 0..3 {
            s.read_slice(&mut buf)?;
        }
        Ok(())
    });
    one_line_error(r, &paths[1], "");
    // A file cut inside its header.
    std::fs::write(&paths[1], &bytes[..200]).unwrap();
    one_line_error(
        open_default(dir.path()),
        &paths[1],
        "not a readable DICOM file",
    );
}

#[test]
fn directories_without_images_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a.dcm"), b"not really").unwrap();
    one_line_error(
        open_default(dir.path()),
        dir.path(),
        "holds no DICOM image files",
    );
}
