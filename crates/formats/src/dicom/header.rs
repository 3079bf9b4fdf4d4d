//! One file's header (up to its pixel data, never the pixels): what kind of file it is, its
//! pixel layout, and the planes it holds — one for a single-frame image, one per frame for a
//! multi-frame one.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use brickcast_store::{GeometryError, InputError, MAX_DIM};
use dicom_core::dictionary::UidDictionary;
use dicom_dictionary_std::{tags, StandardSopClassDictionary};
use dicom_object::{DefaultDicomObject, FileMetaTable, OpenFileOptions};

use super::element::{finite_n, one, text, u16_of};
use super::frames::{frame_planes, Plane};
use super::lengths::check_lengths;
use super::message::{chain, format_err, tag_name, unsupported};
use super::syntax::{check_syntax, family, syntax_name, Family};
use super::values::value_map;

/// The pixel layout of an image: every slice of a series must have the same.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Layout {
    pub rows: u16,
    pub cols: u16,
    pub bits_allocated: u16,
    pub bits_stored: u16,
    pub high_bit: u16,
    pub signed: bool,
}

impl Layout {
    /// The smallest and largest stored value BitsStored allows.
    pub(super) fn stored_range(&self) -> (f64, f64) {
        let b = self.bits_stored as i32;
        if self.signed {
            (-(2f64.powi(b - 1)), 2f64.powi(b - 1) - 1.0)
        } else {
            (0.0, 2f64.powi(b) - 1.0)
        }
    }

    pub(super) fn bytes_per_sample(&self) -> usize {
        self.bits_allocated as usize / 8
    }

    pub(super) fn frame_bytes(&self) -> usize {
        self.rows as usize * self.cols as usize * self.bytes_per_sample()
    }

    pub(super) fn describe(&self) -> String {
        format!(
            "{}x{} pixels of {} bits ({}, {} stored)",
            self.cols,
            self.rows,
            self.bits_allocated,
            if self.signed { "signed" } else { "unsigned" },
            self.bits_stored
        )
    }
}

/// One image file of a series.
#[derive(Debug)]
pub(super) struct ImageFile {
    pub path: PathBuf,
    /// SeriesInstanceUID; empty when the file has none.
    pub series: String,
    pub description: String,
    /// Modality (0008,0060): `CT`, `MR`, `PT`, …; empty when the file has none.
    pub modality: String,
    pub layout: Layout,
    pub syntax: String,
    pub family: Family,
    /// NumberOfFrames (1 when absent).
    pub frames: u32,
    /// What the reader notes about this file for the user (a scaling it does not apply).
    pub notes: Vec<String>,
}

/// What a file in the directory is.
pub(super) enum Scanned {
    Image(Box<ImageFile>, Vec<Plane>),
    /// A file without the DICOM preamble.
    NotDicom,
    /// A DICOM file without an image (no Rows): a DICOMDIR, a report, a plan.
    NoImage,
    /// A DICOM file whose header does not read, of a storage class without images (a
    /// truncated RT plan): the reason.
    Unreadable(Box<InputError>),
    /// An image of a series other than the one asked for (its header not checked further).
    Other {
        series: String,
        description: String,
    },
}

/// Whether the file starts with the 128-byte preamble and `DICM`.
fn has_preamble(path: &Path) -> bool {
    let mut head = [0u8; 132];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head[128..] == b"DICM"
}

/// The SOP class of a file from its file meta group alone, when that reads.
fn meta_sop_class(path: &Path) -> Option<String> {
    let mut f = File::open(path).ok()?;
    f.seek(SeekFrom::Start(128)).ok()?;
    let meta = FileMetaTable::from_reader(std::io::BufReader::new(f)).ok()?;
    Some(meta.media_storage_sop_class_uid().to_string())
}

/// Whether a storage SOP class is one that holds no image (plans, structure sets, reports…).
fn holds_no_image(sop_class: &str) -> bool {
    let Some(entry) = StandardSopClassDictionary.by_uid(sop_class) else {
        return false;
    };
    let name = entry.name;
    name.ends_with("Storage")
        && !["Image", "Dose", "Segmentation", "Parametric Map", "Volume"]
            .iter()
            .any(|w| name.contains(w))
}

pub(super) fn open_header(path: &Path) -> Result<DefaultDicomObject, InputError> {
    check_lengths(path)?;
    OpenFileOptions::new()
        .read_until(tags::PIXEL_DATA)
        .open_file(path)
        .map_err(|e| format_err(path, format!("not a readable DICOM file: {}", chain(&e))))
}

/// Reads the header of one file (up to its pixel data); a file of a series other than `wanted`
/// (when given) is not checked further. `Some("")` wants the files without SeriesInstanceUID.
pub(super) fn scan(path: &Path, wanted: Option<&str>) -> Result<Scanned, InputError> {
    if !has_preamble(path) {
        return Ok(Scanned::NotDicom);
    }
    let obj = match open_header(path) {
        Ok(o) => o,
        Err(err) => {
            return match meta_sop_class(path) {
                Some(c) if holds_no_image(&c) => Ok(Scanned::Unreadable(Box::new(err))),
                _ => Err(err),
            }
        }
    };
    let ts = obj.meta().transfer_syntax().to_string();
    if obj.element_opt(tags::ROWS).ok().flatten().is_none() {
        return Ok(Scanned::NoImage);
    }
    let e = |what: String| format_err(path, what);
    let missing = |tag| e(format!("missing {}", tag_name(tag)));
    let req_u16 = |tag| u16_of(&obj, tag).map_err(e)?.ok_or_else(|| missing(tag));
    let series = text(&obj, tags::SERIES_INSTANCE_UID).unwrap_or_default();
    let description = text(&obj, tags::SERIES_DESCRIPTION).unwrap_or_default();
    if wanted.is_some_and(|w| w != series) {
        return Ok(Scanned::Other {
            series,
            description,
        });
    }
    let samples = u16_of(&obj, tags::SAMPLES_PER_PIXEL)
        .map_err(e)?
        .unwrap_or(1);
    if samples != 1 {
        return Err(unsupported(
            path,
            format!("{samples} samples per pixel (colour): brickcast reads grey images"),
        ));
    }
    if let Some(pi) = text(&obj, tags::PHOTOMETRIC_INTERPRETATION) {
        if pi != "MONOCHROME1" && pi != "MONOCHROME2" {
            return Err(unsupported(
                path,
                format!("PhotometricInterpretation {pi}: brickcast reads grey images"),
            ));
        }
    }
    let rows = req_u16(tags::ROWS)?;
    let cols = req_u16(tags::COLUMNS)?;
    let bits_allocated = req_u16(tags::BITS_ALLOCATED)?;
    let bits_stored = u16_of(&obj, tags::BITS_STORED)
        .map_err(e)?
        .unwrap_or(bits_allocated);
    let high_bit = u16_of(&obj, tags::HIGH_BIT)
        .map_err(e)?
        .unwrap_or(bits_stored.saturating_sub(1));
    let signed = match u16_of(&obj, tags::PIXEL_REPRESENTATION).map_err(e)? {
        None | Some(0) => false,
        Some(1) => true,
        Some(v) => return Err(e(format!("PixelRepresentation {v} is neither 0 nor 1"))),
    };
    if rows == 0 || cols == 0 {
        return Err(InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::ZeroDim(cols as u64, rows as u64, 1),
        });
    }
    let family = family(&ts);
    if !matches!(bits_allocated, 8 | 16 | 32) {
        return Err(unsupported(
            path,
            format!("BitsAllocated {bits_allocated} (brickcast reads 8, 16 and 32)"),
        ));
    }
    if bits_allocated == 32 && !matches!(family, Family::Native | Family::Rle) {
        return Err(unsupported(
            path,
            format!(
                "BitsAllocated 32 under {} (brickcast reads 32-bit pixels uncompressed or RLE only)",
                syntax_name(&ts)
            ),
        ));
    }
    if bits_stored == 0
        || bits_stored > bits_allocated
        || high_bit >= bits_allocated
        || high_bit + 1 < bits_stored
    {
        return Err(e(format!(
            "BitsStored {bits_stored} and HighBit {high_bit} do not fit BitsAllocated \
             {bits_allocated}"
        )));
    }
    check_syntax(path, &ts, bits_stored)?;
    let layout = Layout {
        rows,
        cols,
        bits_allocated,
        bits_stored,
        high_bit,
        signed,
    };
    let frames = number_of_frames(path, &obj, layout, family)?;
    let map = value_map(path, &obj, Some(&obj), signed)?;
    let mut notes = Vec::new();
    if let Some(g) = one(&obj, tags::DOSE_GRID_SCALING).ok().flatten() {
        if g != 1.0 {
            notes.push(format!(
                "{}: DoseGridScaling {g} is not applied: voxels are the stored dose values \
                 (Gy = voxel × {g})",
                path.display()
            ));
        }
    }
    let planes = if frames == 1 && !is_enhanced(&obj) {
        vec![Plane {
            frame: 0,
            position: finite_n(&obj, tags::IMAGE_POSITION_PATIENT, 3)
                .map_err(e)?
                .map(|v| [v[0], v[1], v[2]]),
            orientation: finite_n(&obj, tags::IMAGE_ORIENTATION_PATIENT, 6)
                .map_err(e)?
                .map(|v| [v[0], v[1], v[2], v[3], v[4], v[5]]),
            pixel_spacing: pixel_spacing(path, &obj)?,
            thickness: one(&obj, tags::SLICE_THICKNESS).ok().flatten(),
            between: one(&obj, tags::SPACING_BETWEEN_SLICES).ok().flatten(),
            map,
        }]
    } else {
        frame_planes(path, &obj, frames, &map)?
    };
    let file = ImageFile {
        path: path.to_path_buf(),
        series,
        description,
        modality: text(&obj, tags::MODALITY).unwrap_or_default(),
        layout,
        syntax: ts,
        family,
        frames,
        notes,
    };
    Ok(Scanned::Image(Box::new(file), planes))
}

/// Whether the data set uses functional groups (enhanced multi-frame IODs) for its geometry.
fn is_enhanced(obj: &DefaultDicomObject) -> bool {
    obj.element_opt(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE)
        .ok()
        .flatten()
        .is_some()
        || obj
            .element_opt(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE)
            .ok()
            .flatten()
            .is_some()
}

/// PixelSpacing of a data set (the file or a PixelMeasuresSequence item); positive is checked
/// with the series (a single image without a usable one gets a default).
pub(super) fn pixel_spacing(
    path: &Path,
    obj: &dicom_object::InMemDicomObject,
) -> Result<Option<[f64; 2]>, InputError> {
    let ps = finite_n(obj, tags::PIXEL_SPACING, 2).map_err(|w| format_err(path, w))?;
    Ok(ps.map(|ps| [ps[0], ps[1]]))
}

/// NumberOfFrames (1 when absent), bounded by what the file can hold: a native frame takes
/// its bytes, an encapsulated one at least an 8-byte item header.
fn number_of_frames(
    path: &Path,
    obj: &DefaultDicomObject,
    layout: Layout,
    family: Family,
) -> Result<u32, InputError> {
    let Some(s) = text(obj, tags::NUMBER_OF_FRAMES) else {
        return Ok(1);
    };
    let frames = match s.parse::<u64>() {
        Ok(n) if n >= 1 => n,
        _ => {
            return Err(format_err(
                path,
                format!(
                    "{} {s:?} is not a positive integer",
                    tag_name(tags::NUMBER_OF_FRAMES)
                ),
            ))
        }
    };
    if frames > MAX_DIM {
        return Err(InputError::Geometry {
            path: path.to_path_buf(),
            source: GeometryError::TooLarge(frames),
        });
    }
    let len = std::fs::metadata(path)
        .map_err(|source| InputError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let per_frame = if family == Family::Native {
        layout.frame_bytes() as u64
    } else {
        8
    };
    if frames * per_frame > len && obj.meta().transfer_syntax() != "1.2.840.10008.1.2.1.99" {
        return Err(InputError::Truncated {
            path: path.to_path_buf(),
            expected: frames * per_frame,
            found: len,
        });
    }
    Ok(frames as u32)
}
