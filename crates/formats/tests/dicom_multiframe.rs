//! Multi-frame DICOM images: an enhanced image's frames placed by their functional groups
//! (per-frame positions, shared or per-frame orientation, spacing and rescale), RT dose frames
//! by GridFrameOffsetVector, frames without positions stacked in file order, and the same
//! sorting and gap checks as for a series of single-frame files.

mod dicom_common;

use brickcast_formats::VolumeSource;
use brickcast_store::VoxelType;
use dicom_common::{f32s, i16s, one_line_error, open_default, read_all, rle16, Ds};
use dicom_dictionary_std::{tags, uids};

const ROWS: u16 = 4;
const COLS: u16 = 3;
const PX: usize = (ROWS as usize) * (COLS as usize);

/// Stored value of pixel i of frame f.
fn stored(f: usize, i: usize) -> u16 {
    (100 * f + 7 * i) as u16
}

/// Frame f of the file lies at z = 10 + 2 · place[f].
const PLACE: [usize; 5] = [3, 0, 4, 1, 2];

fn position_item(z: f64) -> Ds {
    Ds::new().seq(
        tags::PLANE_POSITION_SEQUENCE,
        vec![Ds::new().ds(tags::IMAGE_POSITION_PATIENT, &[-5.0, 7.0, z])],
    )
}

fn orientation() -> Ds {
    Ds::new().ds(
        tags::IMAGE_ORIENTATION_PATIENT,
        &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
    )
}

fn measures() -> Ds {
    Ds::new()
        .ds(tags::PIXEL_SPACING, &[0.5, 0.25])
        .ds(tags::SLICE_THICKNESS, &[2.0])
}

fn rescale(intercept: f64) -> Ds {
    Ds::new()
        .ds(tags::RESCALE_SLOPE, &[1.0])
        .ds(tags::RESCALE_INTERCEPT, &[intercept])
}

/// An enhanced image of five frames; `per_frame` edits frame f's functional group item.
fn enhanced(per_frame: impl Fn(usize, Ds) -> Ds, shared: Ds) -> Ds {
    let pixels: Vec<u16> = (0..5)
        .flat_map(|f| (0..PX).map(move |i| stored(f, i)))
        .collect();
    let items = (0..5)
        .map(|f| per_frame(f, position_item(10.0 + 2.0 * PLACE[f] as f64)))
        .collect();
    Ds::image("1.5.1", ROWS, COLS, 16, 12, false)
        .str(
            tags::SOP_CLASS_UID,
            dicom_core::VR::UI,
            uids::ENHANCED_MR_IMAGE_STORAGE,
        )
        .str(tags::NUMBER_OF_FRAMES, dicom_core::VR::IS, "5")
        .seq(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE, vec![shared])
        .seq(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE, items)
        .pixels16(&pixels)
}

/// The voxels expected: slice k is the frame placed k-th, each value rescaled by `intercept`.
fn expected(intercept: impl Fn(usize) -> i16) -> Vec<i16> {
    (0..5)
        .flat_map(|k| {
            let f = PLACE.iter().position(|&p| p == k).unwrap();
            let b = intercept(f);
            (0..PX).map(move |i| stored(f, i) as i16 + b)
        })
        .collect()
}

#[test]
fn enhanced_frames_become_slices_in_position_order() {
    // Orientation and spacing shared, rescale per frame (intercept −1000 − f).
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mr.dcm");
    let shared = Ds::new()
        .seq(tags::PLANE_ORIENTATION_SEQUENCE, vec![orientation()])
        .seq(tags::PIXEL_MEASURES_SEQUENCE, vec![measures()]);
    enhanced(
        |f, d| {
            d.seq(
                tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
                vec![rescale(-1000.0 - f as f64)],
            )
        },
        shared,
    )
    .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let mut src = open_default(dir.path()).unwrap();
    let m = src.meta().clone();
    assert_eq!(m.dims, [3, 4, 5]);
    assert_eq!(m.voxel_type, VoxelType::I16);
    assert_eq!(m.spacing, [0.25, 0.5, 2.0]);
    assert_eq!(m.origin, [-5.0, 7.0, 10.0]);
    assert_eq!(
        i16s(&read_all(&mut src).unwrap()),
        expected(|f| -1000 - f as i16)
    );
    // Everything per frame, rescale shared.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mr.dcm");
    let shared = Ds::new().seq(
        tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
        vec![rescale(-24.0)],
    );
    enhanced(
        |_, d| {
            d.seq(tags::PLANE_ORIENTATION_SEQUENCE, vec![orientation()])
                .seq(tags::PIXEL_MEASURES_SEQUENCE, vec![measures()])
        },
        shared,
    )
    .write(&p, EXPLICIT_VR_BIG_ENDIAN);
    let mut src = open_default(&p).unwrap();
    assert_eq!(src.meta().spacing, [0.25, 0.5, 2.0]);
    assert_eq!(i16s(&read_all(&mut src).unwrap()), expected(|_| -24));
}

const EXPLICIT_VR_BIG_ENDIAN: &str = "1.2.840.10008.1.2.2";

#[test]
fn enhanced_frames_are_checked_like_a_series() {
    let shared = || {
        Ds::new()
            .seq(tags::PLANE_ORIENTATION_SEQUENCE, vec![orientation()])
            .seq(tags::PIXEL_MEASURES_SEQUENCE, vec![measures()])
    };
    let case = |edit: &dyn Fn(usize, Ds) -> Ds, want: &str| {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("mr.dcm");
        enhanced(edit, shared()).write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
        let r = open_default(dir.path()).and_then(|mut s| read_all(&mut s));
        one_line_error(r, &p, want)
    };
    // Two frames at one position (say, two echoes): refused, naming both frames.
    let m = case(
        &|f, d| if f == 2 { position_item(16.0) } else { d },
        "at the same position as",
    );
    assert!(
        m.contains("frame 3 of 5: ") && m.contains("(frame 1 of 5)"),
        "{m}"
    );
    // A gap.
    case(
        &|f, d| if f == 2 { position_item(19.0) } else { d },
        "uneven slice spacing",
    );
    // A frame without a position among frames with one.
    case(
        &|f, d| if f == 3 { Ds::new() } else { d },
        "frame 4 of 5: missing ImagePositionPatient (0020,0032)",
    );
    // A frame of another pixel spacing.
    case(
        &|f, d| {
            if f == 1 {
                d.seq(
                    tags::PIXEL_MEASURES_SEQUENCE,
                    vec![Ds::new().ds(tags::PIXEL_SPACING, &[0.5, 0.3])],
                )
            } else {
                d
            }
        },
        "frame 2 of 5: PixelSpacing 0.5\\0.3 differs",
    );
    // As many per-frame items as frames.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mr.dcm");
    enhanced(|_, d| d, shared())
        .str(tags::NUMBER_OF_FRAMES, dicom_core::VR::IS, "4")
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    one_line_error(
        open_default(&p),
        &p,
        "PerFrameFunctionalGroupsSequence (5200,9230) has 5 items for 4 frames",
    );
    // More frames than the file holds: refused from the header, before anything is read.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mr.dcm");
    enhanced(|_, d| d, shared())
        .str(tags::NUMBER_OF_FRAMES, dicom_core::VR::IS, "1000000")
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    one_line_error(open_default(&p), &p, "truncated");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mr.dcm");
    enhanced(|_, d| d, shared())
        .str(tags::NUMBER_OF_FRAMES, dicom_core::VR::IS, "many")
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    one_line_error(open_default(&p), &p, "is not a positive integer");
}

#[test]
fn multi_frame_rle_decodes_frame_by_frame() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rle.dcm");
    let frames: Vec<Vec<u8>> = (0..5)
        .map(|f| rle16(&(0..PX).map(|i| stored(f, i)).collect::<Vec<_>>()))
        .collect();
    let mut d = enhanced(
        |_, d| d,
        Ds::new()
            .seq(tags::PLANE_ORIENTATION_SEQUENCE, vec![orientation()])
            .seq(tags::PIXEL_MEASURES_SEQUENCE, vec![measures()]),
    );
    d = d.without(tags::PIXEL_DATA).fragments(frames);
    d.write(&p, uids::RLE_LOSSLESS);
    let mut src = open_default(&p).unwrap();
    assert_eq!(i16s(&read_all(&mut src).unwrap()), expected(|_| 0));
    // One fragment short: refused naming the file.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rle.dcm");
    let frames: Vec<Vec<u8>> = (0..4)
        .map(|f| rle16(&(0..PX).map(|i| stored(f, i)).collect::<Vec<_>>()))
        .collect();
    enhanced(
        |_, d| d,
        Ds::new()
            .seq(tags::PLANE_ORIENTATION_SEQUENCE, vec![orientation()])
            .seq(tags::PIXEL_MEASURES_SEQUENCE, vec![measures()]),
    )
    .without(tags::PIXEL_DATA)
    .fragments(frames)
    .write(&p, uids::RLE_LOSSLESS);
    let r = open_default(&p).and_then(|mut s| read_all(&mut s));
    one_line_error(r, &p, "RLE pixel data holds 4 fragments for 5 frames");
}

/// An RT dose grid of three 2×2 frames of 32-bit stored doses.
fn dose(offsets: &[f64]) -> Ds {
    let vals: Vec<u32> = (0..12).map(|i| i * 100_000 + 3).collect();
    let words: Vec<u16> = vals
        .iter()
        .flat_map(|&v| [(v & 0xFFFF) as u16, (v >> 16) as u16])
        .collect();
    Ds::image("1.5.2", 2, 2, 32, 32, false)
        .str(
            tags::SOP_CLASS_UID,
            dicom_core::VR::UI,
            uids::RT_DOSE_STORAGE,
        )
        .str(tags::NUMBER_OF_FRAMES, dicom_core::VR::IS, "3")
        .axial([1.0, 2.0, 3.0], [4.0, 4.0])
        .ds(tags::GRID_FRAME_OFFSET_VECTOR, offsets)
        .ds(tags::DOSE_GRID_SCALING, &[1e-5])
        .pixels16(&words)
}

#[test]
fn rt_dose_frames_lie_at_grid_frame_offsets() {
    let want: Vec<f32> = (0..12).map(|i| (i * 100_000 + 3) as f32).collect();
    // Offsets from ImagePositionPatient (type a), and z coordinates (type b): the same grid.
    for offsets in [[0.0, 2.5, 5.0], [3.0, 5.5, 8.0]] {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("dose.dcm");
        dose(&offsets).write(&p, uids::IMPLICIT_VR_LITTLE_ENDIAN);
        let mut src = open_default(&p).unwrap();
        let m = src.meta().clone();
        assert_eq!(m.dims, [2, 2, 3]);
        assert_eq!(m.spacing, [4.0, 4.0, 2.5]);
        assert_eq!(m.origin, [1.0, 2.0, 3.0]);
        // Past u16: f32, every value exact (below 2^24).
        assert_eq!(m.voxel_type, VoxelType::F32);
        assert!(
            src.notes()
                .iter()
                .any(|n| n.contains("DoseGridScaling 0.00001 is not applied")),
            "{:?}",
            src.notes()
        );
        assert_eq!(f32s(&read_all(&mut src).unwrap()), want);
    }
    // Decreasing offsets: the frames are reversed into z order.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dose.dcm");
    dose(&[0.0, -2.5, -5.0]).write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let mut src = open_default(&p).unwrap();
    assert_eq!(src.meta().origin, [1.0, 2.0, -2.0]);
    let got = f32s(&read_all(&mut src).unwrap());
    assert_eq!(&got[..4], &want[8..]);
    // As many offsets as frames.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dose.dcm");
    dose(&[0.0, 2.5]).write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    one_line_error(
        open_default(&p),
        &p,
        "GridFrameOffsetVector (3004,000C) has 2 values for 3 frames",
    );
}

#[test]
fn frames_without_any_position_are_stacked_in_file_order() {
    // As pydicom's emri_small: an MR multi-frame without functional groups or positions.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("emri.dcm");
    let pixels: Vec<u16> = (0..5)
        .flat_map(|f| (0..PX).map(move |i| stored(f, i)))
        .collect();
    Ds::image("1.5.3", ROWS, COLS, 16, 12, false)
        .str(tags::NUMBER_OF_FRAMES, dicom_core::VR::IS, "5")
        .ds(tags::SPACING_BETWEEN_SLICES, &[1.5])
        .pixels16(&pixels)
        .write(&p, uids::EXPLICIT_VR_LITTLE_ENDIAN);
    let mut src = open_default(&p).unwrap();
    let m = src.meta().clone();
    assert_eq!(m.dims, [3, 4, 5]);
    assert_eq!(m.spacing, [1.0, 1.0, 1.5]);
    assert_eq!(m.origin, [0.0, 0.0, 0.0]);
    let notes = src.notes().join(" | ");
    assert!(
        notes.contains("no ImagePositionPatient (0020,0032) for its 5 frames: stacked in file order, 1.5 mm apart")
            && notes.contains("no PixelSpacing (0028,0030): spacing 1x1"),
        "{notes}"
    );
    let want: Vec<i16> = pixels.iter().map(|&v| v as i16).collect();
    assert_eq!(i16s(&read_all(&mut src).unwrap()), want);
}
