//! Oblique DICOM slices follow the rule of every other format (docs/inputs.md § Orientation):
//! converted in their own index frame, with a note that names the rotation; axial slices,
//! flipped or not, need none.

mod dicom_common;
use brickcast_formats::VolumeSource;
use dicom_common::{open_default, read_all, u16s, Ds};
use dicom_dictionary_std::{tags, uids};

/// Two 2×2 slices with rows along `row`, columns along `col`, 3 mm apart along the normal.
fn series(dir: &std::path::Path, row: [f64; 3], col: [f64; 3]) {
    let n = [
        row[1] * col[2] - row[2] * col[1],
        row[2] * col[0] - row[0] * col[2],
        row[0] * col[1] - row[1] * col[0],
    ];
    for z in 0..2u16 {
        let pos = [
            3.0 * z as f64 * n[0],
            3.0 * z as f64 * n[1],
            3.0 * z as f64 * n[2],
        ];
        Ds::image("1.2.9", 2, 2, 16, 12, false)
            .str(
                tags::SOP_INSTANCE_UID,
                dicom_core::VR::UI,
                &format!("1.2.9.{z}"),
            )
            .ds(tags::IMAGE_POSITION_PATIENT, &pos)
            .ds(
                tags::IMAGE_ORIENTATION_PATIENT,
                &[row[0], row[1], row[2], col[0], col[1], col[2]],
            )
            .ds(tags::PIXEL_SPACING, &[0.5, 0.5])
            .pixels16(&[z, z + 1, z + 2, z + 3])
            .write(
                &dir.join(format!("s{z}.dcm")),
                uids::EXPLICIT_VR_LITTLE_ENDIAN,
            );
    }
}

#[test]
fn oblique_slices_convert_in_their_frame_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    series(dir.path(), [c, s, 0.0], [-s, c, 0.0]);
    let mut src = open_default(dir.path()).unwrap();
    let notes = src.notes().join(" | ");
    assert!(
        notes.contains("ImageOrientationPatient is rotated or sheared"),
        "{notes}"
    );
    assert_eq!(src.meta().dims, [2, 2, 2]);
    assert!(
        (src.meta().spacing[2] - 3.0).abs() < 1e-9,
        "{:?}",
        src.meta().spacing
    );
    let v = u16s(&read_all(&mut src).unwrap());
    assert_eq!(v, vec![0, 1, 2, 3, 1, 2, 3, 4]);
}

#[test]
fn axial_and_flipped_slices_need_no_note() {
    for (row, col) in [
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, -1.0]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        series(dir.path(), row, col);
        let src = open_default(dir.path()).unwrap();
        assert!(
            !src.notes().iter().any(|n| n.contains("rotated")),
            "{row:?} {col:?}: {:?}",
            src.notes()
        );
    }
}
