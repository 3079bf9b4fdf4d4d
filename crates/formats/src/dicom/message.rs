//! What every part of the DICOM reader says in its messages: errors naming the file, tag
//! names, numbers without float noise, the series list.

use std::collections::BTreeMap;
use std::path::Path;

use brickcast_store::InputError;
use dicom_dictionary_std::tags;
use dicom_object::Tag;

pub(super) fn format_err(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Format {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

pub(super) fn unsupported(path: &Path, what: impl Into<String>) -> InputError {
    InputError::Unsupported {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

/// An error and its sources on one line (`a: b: c`), repeated messages said once.
pub(super) fn chain(e: &dyn std::error::Error) -> String {
    let mut parts: Vec<String> = vec![e.to_string()];
    let mut cur = e.source();
    while let Some(s) = cur {
        let m = s.to_string();
        if !parts.iter().any(|p| p.contains(&m)) {
            parts.push(m);
        }
        cur = s.source();
    }
    one_line(&parts.join(": "))
}

/// Text on one line: line breaks become spaces.
pub(super) fn one_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ")
}

/// A tag's keyword and number, `Rows (0028,0010)`, for the tags the reader reads.
pub(super) fn tag_name(tag: Tag) -> String {
    let name = match tag {
        tags::ROWS => "Rows",
        tags::COLUMNS => "Columns",
        tags::BITS_ALLOCATED => "BitsAllocated",
        tags::BITS_STORED => "BitsStored",
        tags::HIGH_BIT => "HighBit",
        tags::PIXEL_REPRESENTATION => "PixelRepresentation",
        tags::SAMPLES_PER_PIXEL => "SamplesPerPixel",
        tags::NUMBER_OF_FRAMES => "NumberOfFrames",
        tags::IMAGE_POSITION_PATIENT => "ImagePositionPatient",
        tags::IMAGE_ORIENTATION_PATIENT => "ImageOrientationPatient",
        tags::PIXEL_SPACING => "PixelSpacing",
        tags::RESCALE_SLOPE => "RescaleSlope",
        tags::RESCALE_INTERCEPT => "RescaleIntercept",
        tags::SERIES_INSTANCE_UID => "SeriesInstanceUID",
        tags::SLICE_THICKNESS => "SliceThickness",
        tags::SPACING_BETWEEN_SLICES => "SpacingBetweenSlices",
        tags::GRID_FRAME_OFFSET_VECTOR => "GridFrameOffsetVector",
        tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE => "PerFrameFunctionalGroupsSequence",
        tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE => "SharedFunctionalGroupsSequence",
        tags::PLANE_POSITION_SEQUENCE => "PlanePositionSequence",
        tags::PLANE_ORIENTATION_SEQUENCE => "PlaneOrientationSequence",
        tags::PIXEL_MEASURES_SEQUENCE => "PixelMeasuresSequence",
        tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE => "PixelValueTransformationSequence",
        tags::MODALITY_LUT_SEQUENCE => "ModalityLUTSequence",
        tags::LUT_DESCRIPTOR => "LUTDescriptor",
        tags::LUT_DATA => "LUTData",
        tags::PIXEL_DATA => "PixelData",
        tags::DOSE_GRID_SCALING => "DoseGridScaling",
        _ => "",
    };
    format!("{name} ({:04X},{:04X})", tag.group(), tag.element())
}

/// One line listing the series found: UID, description and file count of each.
pub(super) fn list_series(series: &BTreeMap<String, (String, usize)>) -> String {
    series
        .iter()
        .map(|(uid, (d, n))| {
            let files = if *n == 1 { "file" } else { "files" };
            let uid = if uid.is_empty() {
                "(no SeriesInstanceUID)"
            } else {
                uid.as_str()
            };
            if d.is_empty() {
                format!("{uid} ({n} {files})")
            } else {
                format!("{uid} (\"{d}\", {n} {files})")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Number formatting for messages: short, without float noise.
pub(super) fn mm(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e9 || v.abs() < 1e-6) {
        return format!("{v:e}");
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// `1 file` / `2 files`.
pub(super) fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}
