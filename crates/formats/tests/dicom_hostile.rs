//! DICOM files that are hostile, odd or incomplete: RLE fragments of random bytes (once a
//! 13 GB allocation inside dicom-rs) and of two bytes (once a panic), mutated fragments of
//! every codec, the Modality LUT and a RescaleSlope past f32, single images without geometry
//! or SeriesInstanceUID, and files that are not images of the series beside one that is —
//! each read right or refused in one line naming the file.

mod dicom_common;

use brickcast_formats::{open_noted, InputOptions, VolumeSource};
use brickcast_store::VoxelType;
use brickcast_testkit::Rng;
use dicom_common::{i16s, one_line_error, open_default, read_all, rle16, u16s, Ds};
use dicom_core::VR;
use dicom_dictionary_std::{tags, uids};

fn rle_image(frag: Vec<u8>) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rle.dcm");
    Ds::image("1.7.1", 64, 64, 16, 16, false)
        .axial([0.0; 3], [1.0, 1.0])
        .fragments(vec![frag])
        .write(&p, uids::RLE_LOSSLESS);
    (dir, p)
}

fn read(p: &std::path::Path) -> Result<Vec<u8>, brickcast_formats::InputError> {
    open_default(p).and_then(|mut s| read_all(&mut s))
}

#[test]
fn rle_headers_of_random_bytes_are_refused_without_allocating() {
    // The case that made dicom-rs allocate 13 GB: a segment count of 3.3 billion.
    let mut r = Rng::new(19);
    let mut bomb: Vec<u8> = (0..256).map(|_| r.next_u64() as u8).collect();
    bomb[..4].copy_from_slice(&0xC5A3_1F07u32.to_le_bytes());
    let (_d, p) = rle_image(bomb);
    one_line_error(read(&p), &p, "RLE header gives 3315801863 segments");
    // The case that made it panic: a fragment of two bytes.
    let (_d, p) = rle_image(vec![1, 0]);
    one_line_error(
        read(&p),
        &p,
        "RLE fragment of 2 bytes is shorter than its 64-byte header",
    );
    // Offsets past the fragment, and decreasing.
    let good = rle16(&[7u16; 64 * 64]);
    let mut past = good.clone();
    past[8..12].copy_from_slice(&100_000u32.to_le_bytes());
    let (_d, p) = rle_image(past);
    one_line_error(read(&p), &p, "offsets must increase inside the fragment");
    // A segment that decodes short of rows × cols.
    let mut short = good.clone();
    short.truncate(good.len() - 40);
    let (_d, p) = rle_image(short);
    one_line_error(read(&p), &p, "decodes to");
    // Three segments for 16-bit samples.
    let mut three = good;
    three[..4].copy_from_slice(&3u32.to_le_bytes());
    let (_d, p) = rle_image(three);
    one_line_error(
        read(&p),
        &p,
        "RLE header gives 3 segments, but 2 bytes per sample need 2",
    );
    // Random fragments of every size: refused or read, never a panic or an abort.
    for n in 0..200usize {
        let frag: Vec<u8> = (0..n * 7).map(|_| r.next_u64() as u8).collect();
        let (_d, p) = rle_image(frag);
        let _ = read(&p);
    }
}

#[test]
fn mutated_fragments_of_every_codec_never_panic() {
    let mut r = Rng::new(7);
    let px: Vec<u16> = (0..64 * 64).map(|i| (i % 4000) as u16).collect();
    let sources: Vec<(&str, Vec<u8>)> = vec![
        (uids::RLE_LOSSLESS, rle16(&px)),
        (
            uids::JPEG_BASELINE8_BIT,
            vec![
                0xFF, 0xD8, 0xFF, 0xC0, 0, 11, 8, 0, 64, 0, 64, 1, 1, 0x11, 0, 0xFF, 0xD9,
            ],
        ),
        (
            uids::JPEG_LOSSLESS_SV1,
            vec![
                0xFF, 0xD8, 0xFF, 0xC3, 0, 11, 16, 0, 64, 0, 64, 1, 1, 0x11, 0, 0xFF, 0xD9,
            ],
        ),
    ];
    for (ts, frag) in &sources {
        for _ in 0..60 {
            let mut f = frag.clone();
            for _ in 0..1 + r.below(6) {
                let i = r.below(f.len() as u64) as usize;
                f[i] = r.next_u64() as u8;
            }
            if r.below(4) == 0 {
                f.truncate(r.below(f.len() as u64) as usize);
            }
            let dir = tempfile::tempdir().unwrap();
            let p = dir.path().join("m.dcm");
            let bits = if *ts == uids::JPEG_BASELINE8_BIT {
                8
            } else {
                16
            };
            Ds::image("1.7.2", 64, 64, bits, bits, false)
                .axial([0.0; 3], [1.0, 1.0])
                .fragments(vec![f])
                .write(&p, ts);
            if let Err(e) = read(&p) {
                let m = e.to_string();
                assert!(
                    !m.contains('\n') && m.contains(&p.display().to_string()),
                    "{m}"
                );
            }
        }
    }
}

#[test]
fn the_modality_lut_replaces_the_rescale() {
    // As pydicom-data's mlut_18.dcm: 12-bit signed stored values −2048..2047, a 4096-entry
    // 16-bit LUT from −2048 to 0..65535.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mlut.dcm");
    let lut: Vec<u16> = (0..4096u32).map(|i| (i * 65535 / 4095) as u16).collect();
    let stored: Vec<i16> = (0..64)
        .map(|i| (i * 64 - 2048) as i16)
        .chain([2047])
        .collect();
    let n = stored.len() as u16;
    Ds::image("1.7.3", 1, n, 16, 12, true)
        .axial([0.0; 3], [1.0, 1.0])
        .ds(tags::RESCALE_SLOPE, &[3.0])
        .seq(
            tags::MODALITY_LUT_SEQUENCE,
            vec![Ds::new()
                .us_multi(tags::LUT_DESCRIPTOR, &[4096, (-2048i16) as u16, 16])
                .str(tags::MODALITY_LUT_TYPE, VR::LO, "US")
                .us_multi(tags::LUT_DATA, &lut)],
        )
        .pixels16(
            &stored
                .iter()
                .map(|&v| v as u16 & 0x0FFF)
                .collect::<Vec<_>>(),
        )
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let mut src = open_default(&p).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::U16);
    let want: Vec<u16> = stored
        .iter()
        .map(|&v| lut[(v as i32 + 2048) as usize])
        .collect();
    assert_eq!(*want.last().unwrap(), 65535);
    assert_eq!(u16s(&read_all(&mut src).unwrap()), want);
    // A LUT whose entries stay below 32768 is i16; values past its ends take the end entries.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mlut.dcm");
    Ds::image("1.7.4", 1, 4, 16, 16, false)
        .axial([0.0; 3], [1.0, 1.0])
        .seq(
            tags::MODALITY_LUT_SEQUENCE,
            vec![Ds::new()
                .us_multi(tags::LUT_DESCRIPTOR, &[3, 10, 16])
                .us_multi(tags::LUT_DATA, &[100, 200, 300])],
        )
        .pixels16(&[0, 10, 12, 60000])
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let mut src = open_default(&p).unwrap();
    assert_eq!(src.meta().voxel_type, VoxelType::I16);
    assert_eq!(i16s(&read_all(&mut src).unwrap()), [100, 100, 300, 300]);
    // A LUT shorter than its descriptor says.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mlut.dcm");
    Ds::image("1.7.5", 1, 4, 16, 16, false)
        .axial([0.0; 3], [1.0, 1.0])
        .seq(
            tags::MODALITY_LUT_SEQUENCE,
            vec![Ds::new()
                .us_multi(tags::LUT_DESCRIPTOR, &[4, 0, 16])
                .us_multi(tags::LUT_DATA, &[1, 2, 3])],
        )
        .pixels16(&[0, 1, 2, 3])
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    one_line_error(
        open_default(&p),
        &p,
        "Modality LUT Sequence: LUTData (0028,3006) holds 3 entries, but LUTDescriptor",
    );
}

#[test]
fn a_rescale_past_f32_is_refused() {
    for (slope, intercept) in [("1e300", "0"), ("0.5", "-1e39"), ("1e36", "0.5")] {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.dcm");
        Ds::image("1.7.6", 2, 2, 16, 12, false)
            .axial([0.0; 3], [1.0, 1.0])
            .str(tags::RESCALE_SLOPE, VR::DS, slope)
            .str(tags::RESCALE_INTERCEPT, VR::DS, intercept)
            .pixels16(&[0, 1, 2, 4095])
            .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
        one_line_error(
            open_default(&p),
            &p,
            "past the range of f32 (±3.4e38): refused rather than written as infinity",
        );
    }
}

#[test]
fn single_images_without_geometry_or_series_uid_read_as_one_slice() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sc.dcm");
    Ds::image("1.7.7", 2, 3, 8, 8, false)
        .without(tags::SERIES_INSTANCE_UID)
        .ds(tags::SLICE_THICKNESS, &[2.5])
        .pixel_bytes(&[1, 2, 3, 4, 5, 6])
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let (mut src, notes) = open_noted(dir.path(), &InputOptions::default()).unwrap();
    let m = src.meta().clone();
    assert_eq!(
        (m.dims, m.spacing, m.origin),
        ([3, 2, 1], [1.0, 1.0, 2.5], [0.0; 3])
    );
    assert_eq!(i16s(&read_all(&mut *src).unwrap()), [1, 2, 3, 4, 5, 6]);
    let notes = notes.join(" | ");
    assert!(
        notes.contains("no ImagePositionPatient (0020,0032): origin 0,0,0")
            && notes.contains("no PixelSpacing (0028,0030): spacing 1x1"),
        "{notes}"
    );
    // Two images without position: nothing orders them.
    let p2 = dir.path().join("sc2.dcm");
    Ds::image("1.7.7", 2, 3, 8, 8, false)
        .without(tags::SERIES_INSTANCE_UID)
        .pixel_bytes(&[1, 2, 3, 4, 5, 6])
        .write(&p2, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let m = one_line_error(
        open_default(dir.path()),
        dir.path(),
        "missing ImagePositionPatient (0020,0032): 2 images need it to make a volume",
    );
    assert!(m.contains("sc.dcm"), "{m}");
    // Without SeriesInstanceUID beside a series that has one: listed as a series of its own.
    std::fs::remove_file(&p2).unwrap();
    Ds::image("1.7.8", 2, 3, 8, 8, false)
        .axial([0.0; 3], [1.0, 1.0])
        .pixel_bytes(&[1, 2, 3, 4, 5, 6])
        .write(&p2, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    one_line_error(
        open_default(dir.path()),
        dir.path(),
        "holds 2 series; pick one with --series UID: (no SeriesInstanceUID) (1 file), 1.7.8 (1 file)",
    );
}

#[test]
fn files_that_are_not_images_of_the_series_are_skipped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let px: Vec<u16> = (0..6).collect();
    for k in 0..3 {
        Ds::image("1.7.9", 2, 3, 16, 16, false)
            .axial([0.0, 0.0, 2.0 * k as f64], [1.0, 1.0])
            .str(tags::SOP_INSTANCE_UID, VR::UI, &format!("1.7.9.{k}"))
            .pixels16(&px)
            .write(
                &dir.path().join(format!("ct{k}.dcm")),
                uids::EXPLICIT_VR_LITTLE_ENDIAN,
            );
    }
    // An RT plan (no image), and one cut in the middle of its data set.
    let plan = dir.path().join("plan.dcm");
    Ds::new()
        .str(tags::SOP_CLASS_UID, VR::UI, uids::RT_PLAN_STORAGE)
        .str(tags::SOP_INSTANCE_UID, VR::UI, "1.7.10.1")
        .str(tags::MODALITY, VR::CS, "RTPLAN")
        .str(tags::RT_PLAN_LABEL, VR::SH, "plan")
        .str(tags::PATIENT_NAME, VR::PN, &"x".repeat(300))
        .write(&plan, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let cut = dir.path().join("plan_cut.dcm");
    let bytes = std::fs::read(&plan).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let (mut src, notes) = open_noted(dir.path(), &InputOptions::default()).unwrap();
    assert_eq!(src.meta().dims, [3, 2, 3]);
    read_all(&mut *src).unwrap();
    let notes = notes.join(" | ");
    assert!(
        notes.contains("ignored 1 DICOM file without an image")
            && notes.contains("ignored 1 DICOM file of a class without images that do not read"),
        "{notes}"
    );
    // A truncated image of the series is still an error.
    let ct = dir.path().join("ct1.dcm");
    let bytes = std::fs::read(&ct).unwrap();
    std::fs::write(&ct, &bytes[..bytes.len() / 3]).unwrap();
    one_line_error(open_default(dir.path()), &ct, "not a readable DICOM file");
}

#[test]
fn element_lengths_past_the_file_are_refused_before_reading() {
    // A text value declaring 4 GiB in a file of a few hundred bytes: dicom-rs would reserve
    // and zero-fill it before the read fails.
    let marker = "MARKER-0123456789";
    for (ts, nested) in [
        (uids::EXPLICIT_VR_LITTLE_ENDIAN, false),
        (uids::IMPLICIT_VR_LITTLE_ENDIAN, false),
        (uids::EXPLICIT_VR_LITTLE_ENDIAN, true),
        ("1.2.840.10008.1.2.2", true),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("long.dcm");
        let mut d = Ds::image("1.7.11", 2, 2, 16, 16, false).axial([0.0; 3], [1.0, 1.0]);
        let text = Ds::new().str(tags::TEXT_VALUE, VR::UT, marker);
        d = if nested {
            d.seq(tags::CONTENT_SEQUENCE, vec![text])
        } else {
            d.str(tags::TEXT_VALUE, VR::UT, marker)
        };
        d.pixels16(&[1, 2, 3, 4]).write(&p, ts);
        let mut bytes = std::fs::read(&p).unwrap();
        let at = bytes
            .windows(marker.len())
            .position(|w| w == marker.as_bytes())
            .unwrap();
        let big = if ts == "1.2.840.10008.1.2.2" {
            0xFFFF_FF00u32.to_be_bytes()
        } else {
            0xFFFF_FF00u32.to_le_bytes()
        };
        bytes[at - 4..at].copy_from_slice(&big);
        std::fs::write(&p, &bytes).unwrap();
        one_line_error(
            open_default(&p),
            &p,
            "declares 4294967040 bytes, past the end",
        );
    }
}

#[test]
fn un_sequences_of_undefined_length_are_refused_before_dicom_rs_misreads_them() {
    // As pydicom's UN_sequence.dcm, which dicom-rs reads as a value of 3.7 GB.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("un.dcm");
    Ds::image("1.7.12", 2, 2, 16, 16, false)
        .axial([0.0; 3], [1.0, 1.0])
        .pixels16(&[1, 2, 3, 4])
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let mut bytes = std::fs::read(&p).unwrap();
    let pixel_tag = [0xE0, 0x7F, 0x10, 0x00, b'O', b'W'];
    let at = bytes.windows(6).rposition(|w| w == pixel_tag).unwrap();
    let mut un = vec![
        0x29, 0x00, 0x10, 0x10, b'U', b'N', 0, 0, 0xFF, 0xFF, 0xFF, 0xFF,
    ];
    un.extend([0xFE, 0xFF, 0x00, 0xE0, 0xFF, 0xFF, 0xFF, 0xFF]);
    un.extend([0xFE, 0xFF, 0x0D, 0xE0, 0, 0, 0, 0]);
    un.extend([0xFE, 0xFF, 0xDD, 0xE0, 0, 0, 0, 0]);
    bytes.splice(at..at, un);
    std::fs::write(&p, &bytes).unwrap();
    one_line_error(open_default(&p), &p, "element (0029,1010) at byte");
    let m = open_default(&p).err().unwrap().to_string();
    assert!(m.contains("unknown VR (UN) and undefined length"), "{m}");
}
