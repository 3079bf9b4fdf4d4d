//! End-to-end tests of `brickcast convert` from TIFF (a multi-page file, a stack directory, a
//! glob) and from a DICOM series: each gives the same store, and so the same image, as the
//! same voxels converted from raw; malformed inputs fail cleanly with one error line naming
//! the file.

mod common;

use std::fs::File;
use std::path::Path;

use brickcast_store::VoxelType;
use brickcast_testkit::{Content, RawVolume};
use common::*;
use dicom_core::{DataElement, PrimitiveValue, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
use tiff::encoder::{colortype, TiffEncoder};

/// Writes slices `zs` of a u16 volume as pages of one TIFF file.
fn write_pages(path: &Path, vol: &RawVolume, zs: std::ops::Range<u64>) {
    let [w, h, _] = vol.meta.dims;
    let n = (w * h) as usize;
    let mut e = TiffEncoder::new(File::create(path).unwrap()).unwrap();
    for z in zs {
        let v: Vec<u16> = (0..n)
            .map(|i| vol.value(z as usize * n + i) as u16)
            .collect();
        e.write_image::<colortype::Gray16>(w as u32, h as u32, &v)
            .unwrap();
    }
}

/// Converts `input` (with `extra` args) and the raw voxels of `vol`; both stores must be
/// byte-identical, and so must their renders.
fn same_as_raw(c: &Case, input: &Path, extra: &[&str], vol: &RawVolume, spacing: &str) -> Out {
    let raw = c.input.join("vol.raw");
    std::fs::write(&raw, &vol.bytes).unwrap();
    let a = c.out("from_input.bcs");
    let b = c.out("from_raw.bcs");
    let mut args = strings(&["convert", &s(input), "-o", &s(&a), "--brick", "8"]);
    args.extend(strings(extra));
    let out = run_ok(&args);
    let [x, y, z] = vol.meta.dims;
    convert_to(
        &raw,
        &b,
        &strings(&[
            "--dims",
            &format!("{x},{y},{z}"),
            "--dtype",
            vol.meta.voxel_type.name(),
            "--spacing",
            spacing,
        ]),
    );
    assert!(
        std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
        "stores differ\n{out}"
    );
    let ia = render_to(&a, &c.out("a.png"), &[]);
    let ib = render_to(&b, &c.out("b.png"), &[]);
    assert!(ia == ib, "renders differ");
    out
}

#[test]
fn tiff_file_stack_and_glob_convert_like_raw() {
    let c = Case::new();
    let vol = RawVolume::random([20, 14, 11], VoxelType::U16, Content::Shapes, 3);
    let file = c.input.join("vol.tif");
    write_pages(&file, &vol, 0..11);
    same_as_raw(&c, &file, &[], &vol, "1,1,1");
    std::fs::remove_dir_all(&c.output).unwrap();
    std::fs::create_dir(&c.output).unwrap();

    let stack = c.input.join("stack");
    std::fs::create_dir(&stack).unwrap();
    for z in 0..11 {
        write_pages(&stack.join(format!("img_{z}.tif")), &vol, z..z + 1);
    }
    same_as_raw(&c, &stack, &["--spacing", "0.5,0.5,2"], &vol, "0.5,0.5,2");
    std::fs::remove_dir_all(&c.output).unwrap();
    std::fs::create_dir(&c.output).unwrap();
    same_as_raw(&c, &stack.join("img_*.tif"), &[], &vol, "1,1,1");
    // Rendering the glob directly (bricked in memory) gives the store's image.
    let direct = render_to(&stack.join("img_*.tif"), &c.out("direct.png"), &[]);
    assert!(
        direct == std::fs::read(c.out("b.png")).unwrap(),
        "direct render differs"
    );
}

#[test]
fn tiff_stack_of_mixed_sizes_fails_cleanly_naming_the_file() {
    let c = Case::new();
    let vol = RawVolume::random([20, 14, 3], VoxelType::U16, Content::Shapes, 3);
    for z in 0..3 {
        write_pages(&c.input.join(format!("img_{z}.tif")), &vol, z..z + 1);
    }
    let other = RawVolume::random([20, 13, 1], VoxelType::U16, Content::Shapes, 3);
    write_pages(&c.input.join("img_10.tif"), &other, 0..1);
    let args = strings(&["convert", &s(&c.input), "-o", &s(&c.out("x.bcs"))]);
    expect_clean_failure(
        &c,
        &args,
        &["img_10.tif", "20x13 u16", "same size and type"],
    )
    .unwrap();
}

/// Writes a CT series of `vol` (i16 HU) as 12-bit unsigned with intercept −1024, in files
/// named in reverse position order.
fn write_ct(dir: &Path, vol: &RawVolume, series: &str) {
    let [nx, ny, nz] = vol.meta.dims;
    let n = (nx * ny) as usize;
    for k in 0..nz as usize {
        let mut o = InMemDicomObject::new_empty();
        let mut put = |tag, vr, v: PrimitiveValue| {
            o.put(DataElement::new(tag, vr, v));
        };
        put(
            tags::SOP_CLASS_UID,
            VR::UI,
            PrimitiveValue::from(uids::CT_IMAGE_STORAGE),
        );
        put(
            tags::SOP_INSTANCE_UID,
            VR::UI,
            PrimitiveValue::from(format!("{series}.{k}")),
        );
        put(
            tags::SERIES_INSTANCE_UID,
            VR::UI,
            PrimitiveValue::from(series),
        );
        put(
            tags::IMAGE_POSITION_PATIENT,
            VR::DS,
            PrimitiveValue::from(format!("0\\0\\{}", 3 * k)),
        );
        put(
            tags::IMAGE_ORIENTATION_PATIENT,
            VR::DS,
            PrimitiveValue::from("1\\0\\0\\0\\1\\0"),
        );
        put(
            tags::PIXEL_SPACING,
            VR::DS,
            PrimitiveValue::from("0.5\\0.75"),
        );
        put(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16));
        put(
            tags::PHOTOMETRIC_INTERPRETATION,
            VR::CS,
            PrimitiveValue::from("MONOCHROME2"),
        );
        put(tags::ROWS, VR::US, PrimitiveValue::from(ny as u16));
        put(tags::COLUMNS, VR::US, PrimitiveValue::from(nx as u16));
        put(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16));
        put(tags::BITS_STORED, VR::US, PrimitiveValue::from(12u16));
        put(tags::HIGH_BIT, VR::US, PrimitiveValue::from(11u16));
        put(
            tags::PIXEL_REPRESENTATION,
            VR::US,
            PrimitiveValue::from(0u16),
        );
        put(
            tags::RESCALE_INTERCEPT,
            VR::DS,
            PrimitiveValue::from("-1024"),
        );
        put(tags::RESCALE_SLOPE, VR::DS, PrimitiveValue::from("1"));
        let px: Vec<u16> = (0..n)
            .map(|i| (vol.value(k * n + i) + 1024.0) as u16)
            .collect();
        put(tags::PIXEL_DATA, VR::OW, PrimitiveValue::U16(px.into()));
        let f = o
            .with_meta(FileMetaTableBuilder::new().transfer_syntax(uids::EXPLICIT_VR_LITTLE_ENDIAN))
            .unwrap();
        f.write_to_file(dir.join(format!("{series}_{}.dcm", nz as usize - k)))
            .unwrap();
    }
}

fn ct_volume(dims: [u64; 3]) -> RawVolume {
    RawVolume::from_fn(dims, |[x, y, z]| {
        ((x * 97 + y * 31 + z * 7) % 3000) as i16 - 1000
    })
}

#[test]
fn dicom_series_converts_like_raw_and_notes_ignored_files() {
    let c = Case::new();
    let vol = ct_volume([18, 12, 9]);
    let dir = c.input.join("ct");
    std::fs::create_dir(&dir).unwrap();
    write_ct(&dir, &vol, "1.2.3.4");
    std::fs::write(dir.join("notes.txt"), "not DICOM").unwrap();
    let vol = vol.with_spacing([0.75, 0.5, 3.0]);
    let out = same_as_raw(&c, &dir, &[], &vol, "0.75,0.5,3");
    assert!(out.stderr.contains("ignored 1 non-DICOM file"), "{out}");
    let info = info_json(&c.out("from_input.bcs"));
    assert_eq!(info["voxel_type"], "i16");
    // Rendering the directory directly (bricked in memory) gives the store's image.
    let direct = render_to(&dir, &c.out("direct.png"), &[]);
    assert!(
        direct == std::fs::read(c.out("b.png")).unwrap(),
        "direct render differs"
    );
}

#[test]
fn dicom_directory_with_two_series_fails_cleanly_unless_one_is_picked() {
    let c = Case::new();
    write_ct(&c.input, &ct_volume([8, 8, 3]), "1.2.3.1");
    write_ct(&c.input, &ct_volume([8, 8, 4]), "1.2.3.2");
    let o = c.out("x.bcs");
    let args = strings(&["convert", &s(&c.input), "-o", &s(&o)]);
    expect_clean_failure(
        &c,
        &args,
        &[
            "2 series",
            "--series",
            "1.2.3.1 (3 files)",
            "1.2.3.2 (4 files)",
        ],
    )
    .unwrap();
    let args = strings(&["convert", &s(&c.input), "-o", &s(&o), "--series", "1.2.3.2"]);
    let out = run_ok(&args);
    assert_eq!(info_json(&o)["dims"], serde_json::json!([8, 8, 4]), "{out}");
}

/// Writes one enhanced multi-frame image of `nz` 8×6 frames (stored value `f·100 + i`, at
/// z = 2·(nz − 1 − f): the file's frame order is the reverse of z), or, with `bomb`, one
/// frame whose RLE fragment is a header of random bytes.
fn write_multiframe(path: &Path, nz: usize, bomb: bool) {
    use dicom_core::value::{DataSetSequence, PixelFragmentSequence};
    let el = |tag, vr, v: PrimitiveValue| DataElement::new(tag, vr, v);
    let item = |elems: Vec<DataElement<InMemDicomObject>>| {
        let mut o = InMemDicomObject::new_empty();
        for e in elems {
            o.put(e);
        }
        o
    };
    let seq = |tag, items: Vec<InMemDicomObject>| {
        DataElement::new(tag, VR::SQ, DataSetSequence::from(items))
    };
    let per_frame: Vec<InMemDicomObject> = (0..nz)
        .map(|f| {
            let z = 2 * (nz - 1 - f);
            item(vec![seq(
                tags::PLANE_POSITION_SEQUENCE,
                vec![item(vec![el(
                    tags::IMAGE_POSITION_PATIENT,
                    VR::DS,
                    PrimitiveValue::from(format!("0\\0\\{z}")),
                )])],
            )])
        })
        .collect();
    let shared = item(vec![
        seq(
            tags::PLANE_ORIENTATION_SEQUENCE,
            vec![item(vec![el(
                tags::IMAGE_ORIENTATION_PATIENT,
                VR::DS,
                PrimitiveValue::from("1\\0\\0\\0\\1\\0"),
            )])],
        ),
        seq(
            tags::PIXEL_MEASURES_SEQUENCE,
            vec![item(vec![el(
                tags::PIXEL_SPACING,
                VR::DS,
                PrimitiveValue::from("0.5\\0.5"),
            )])],
        ),
    ]);
    let mut o = item(vec![
        el(
            tags::SOP_CLASS_UID,
            VR::UI,
            PrimitiveValue::from(uids::ENHANCED_MR_IMAGE_STORAGE),
        ),
        el(
            tags::SOP_INSTANCE_UID,
            VR::UI,
            PrimitiveValue::from("1.9.9.1"),
        ),
        el(
            tags::SERIES_INSTANCE_UID,
            VR::UI,
            PrimitiveValue::from("1.9.9"),
        ),
        el(
            tags::NUMBER_OF_FRAMES,
            VR::IS,
            PrimitiveValue::from(format!("{nz}")),
        ),
        el(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16)),
        el(
            tags::PHOTOMETRIC_INTERPRETATION,
            VR::CS,
            PrimitiveValue::from("MONOCHROME2"),
        ),
        el(tags::ROWS, VR::US, PrimitiveValue::from(6u16)),
        el(tags::COLUMNS, VR::US, PrimitiveValue::from(8u16)),
        el(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16)),
        el(tags::BITS_STORED, VR::US, PrimitiveValue::from(12u16)),
        el(tags::HIGH_BIT, VR::US, PrimitiveValue::from(11u16)),
        el(
            tags::PIXEL_REPRESENTATION,
            VR::US,
            PrimitiveValue::from(0u16),
        ),
        seq(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE, vec![shared]),
        seq(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE, per_frame),
    ]);
    let ts = if bomb {
        let mut r = brickcast_testkit::Rng::new(13);
        let frag: Vec<u8> = (0..128).map(|_| r.next_u64() as u8).collect();
        let seq = PixelFragmentSequence::new(Vec::<u32>::new(), vec![frag]);
        o.put(DataElement::new(tags::PIXEL_DATA, VR::OB, seq));
        uids::RLE_LOSSLESS
    } else {
        let px: Vec<u16> = (0..nz * 48)
            .map(|i| ((i / 48) * 100 + i % 48) as u16)
            .collect();
        o.put(el(tags::PIXEL_DATA, VR::OW, PrimitiveValue::U16(px.into())));
        uids::EXPLICIT_VR_LITTLE_ENDIAN
    };
    o.with_meta(FileMetaTableBuilder::new().transfer_syntax(ts))
        .unwrap()
        .write_to_file(path)
        .unwrap();
}

#[test]
fn dicom_multiframe_converts_like_raw_and_an_rle_bomb_fails_cleanly() {
    let c = Case::new();
    let dir = c.input.join("mf");
    std::fs::create_dir(&dir).unwrap();
    write_multiframe(&dir.join("mr.dcm"), 5, false);
    // Slice k is frame 4 − k (frames lie in decreasing z).
    let vol = RawVolume::from_fn([8, 6, 5], |[x, y, z]| ((4 - z) * 100 + y * 8 + x) as i16)
        .with_spacing([0.5, 0.5, 2.0]);
    same_as_raw(&c, &dir, &[], &vol, "0.5,0.5,2");
    // A fragment header of random bytes once made dicom-rs allocate 13 GB and abort.
    let c = Case::new();
    let bomb = c.input.join("bomb");
    std::fs::create_dir(&bomb).unwrap();
    write_multiframe(&bomb.join("bomb.dcm"), 1, true);
    let args = strings(&["convert", &s(&bomb), "-o", &s(&c.out("bomb.bcs"))]);
    expect_clean_failure(&c, &args, &["bomb.dcm", "RLE header gives"]).unwrap();
}
